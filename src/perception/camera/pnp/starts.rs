//! The closed-form candidate poses (planar, EPnP, P3P, by the points'
//! layout), each moved so that every point is in front of the camera.

use nalgebra::{Point3, Vector2, Vector3};

use super::epnp::epnp_starts;
use super::layout::Layout;
use super::p3p::p3p_starts;
use super::planar::planar_starts;
use super::{Pose, NONPLANAR_RATIO, P3P_MAX_POINTS, PLANAR_RATIO};
use crate::numeric::above;

/// A start with every point in front: if some are not, the camera is moved back
/// along its optical axis until they are (noise can make the closed-form
/// translations put near points behind the camera).
fn in_front(pose: Pose, world: &[Point3<f64>]) -> Pose {
    let depths: Vec<f64> = world
        .iter()
        .map(|p| (pose.rotation * p.coords + pose.translation).z)
        .collect();
    let (lo, hi) = depths
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &z| {
            (a.min(z), b.max(z))
        });
    if above(lo, 0.0) || !lo.is_finite() || !hi.is_finite() {
        return pose;
    }
    let shift = -lo + 0.1 * (hi - lo).max(1e-9);
    Pose {
        rotation: pose.rotation,
        translation: pose.translation + Vector3::new(0.0, 0.0, shift),
    }
}

/// Closed-form candidate poses for `world` seen at normalised image points `norm`,
/// each with every point in front of the camera.
pub(super) fn starts(world: &[Point3<f64>], norm: &[Vector2<f64>], lay: &Layout) -> Vec<Pose> {
    raw_starts(world, norm, lay)
        .into_iter()
        .map(|p| in_front(p, world))
        .collect()
}

/// The closed-form candidates of [`starts`], before the cheirality repair.
fn raw_starts(world: &[Point3<f64>], norm: &[Vector2<f64>], lay: &Layout) -> Vec<Pose> {
    let mut out = Vec::new();
    if lay.is_collinear() || world.len() < 4 {
        return out;
    }
    let p = lay.planarity();
    if p < NONPLANAR_RATIO {
        out.extend(planar_starts(world, norm, lay));
    }
    if p >= PLANAR_RATIO {
        out.extend(epnp_starts(world, norm, lay));
    }
    if world.len() <= P3P_MAX_POINTS {
        out.extend(p3p_starts(world, norm));
    }
    out
}
