//! The geometry of the world points (principal axes, collinearity,
//! planarity) and the closed-form starts chosen from it.

use nalgebra::{Matrix3, Point3, Vector2, Vector3};

use super::epnp::epnp_starts;
use super::p3p::p3p_starts;
use super::planar::planar_starts;
use super::{Pose, COLLINEAR_RATIO, MAX_NITER, NONPLANAR_RATIO, P3P_MAX_POINTS, PLANAR_RATIO};
use crate::numeric::above;

/// Twice the area of a 3D triangle relative to its longest side squared.
pub(super) fn triangle_ratio(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> f64 {
    let (ab, ac, bc) = (b - a, c - a, c - b);
    let longest = ab
        .norm_squared()
        .max(ac.norm_squared())
        .max(bc.norm_squared());
    if longest > 0.0 {
        ab.cross(&ac).norm() / longest
    } else {
        0.0
    }
}

/// Principal axes of a point set.
pub(super) struct Layout {
    /// Centroid.
    pub(super) centroid: Vector3<f64>,
    /// Principal axes as columns, extents descending, right-handed.
    pub(super) axes: Matrix3<f64>,
    /// RMS extents along the axes, descending.
    pub(super) extent: [f64; 3],
}

impl Layout {
    /// The principal axes of `points`; `None` if empty, non-finite or the eigen-decomposition fails.
    pub(super) fn of(points: &[Point3<f64>]) -> Option<Layout> {
        if points.is_empty() {
            return None;
        }
        let n = points.len() as f64;
        let centroid = points.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
        let mut cov = Matrix3::<f64>::zeros();
        for p in points {
            let d = p.coords - centroid;
            for i in 0..3 {
                for j in 0..3 {
                    cov[(i, j)] += d[i] * d[j] / n;
                }
            }
        }
        if !cov.iter().all(|v| v.is_finite()) {
            return None;
        }
        let eig = cov.try_symmetric_eigen(f64::EPSILON, MAX_NITER)?;
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let e1 = eig
            .eigenvectors
            .column(order[0])
            .into_owned()
            .try_normalize(0.0)?;
        let e2 = eig.eigenvectors.column(order[1]).into_owned();
        let e2 = (e2 - e1 * e1.dot(&e2)).try_normalize(0.0)?;
        let e3 = e1.cross(&e2);
        let extent = order.map(|i| eig.eigenvalues[i].max(0.0).sqrt());
        Some(Layout {
            centroid,
            axes: Matrix3::from_columns(&[e1, e2, e3]),
            extent,
        })
    }

    /// Whether the second extent is negligible (collinear or coincident points).
    pub(super) fn is_collinear(&self) -> bool {
        !above(self.extent[0], 0.0) || !above(self.extent[1], COLLINEAR_RATIO * self.extent[0])
    }

    /// Third over first extent: 0 for coplanar points.
    fn planarity(&self) -> f64 {
        self.extent[2] / self.extent[0]
    }
}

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
