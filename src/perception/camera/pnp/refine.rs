//! Levenberg–Marquardt on the pixel reprojection error, absolute
//! orientation (Kabsch), the best refined start, and the input checks.

use nalgebra::{
    Matrix3, Matrix6, Point2, Point3, Rotation3, UnitQuaternion, Vector2, Vector3, Vector6,
};

use super::layout::Layout;
use super::starts::starts;
use super::{Intrinsics, PnpError, Pose};
use crate::numeric::above;

/// Sum of squared pixel reprojection errors; `None` if a point is not in front.
fn sum_sq(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    r: &Matrix3<f64>,
    t: &Vector3<f64>,
) -> Option<f64> {
    let mut s = 0.0;
    for (p, u) in world.iter().zip(image) {
        let x = r * p.coords + t;
        if !above(x.z, 0.0) {
            return None;
        }
        let du = k.fx * x.x / x.z + k.cx - u.x;
        let dv = k.fy * x.y / x.z + k.cy - u.y;
        s += du * du + dv * dv;
    }
    s.is_finite().then_some(s)
}

/// The Gauss–Newton normal equations of the reprojection error at `(r, t)`,
/// in the 6 parameters (rotation-vector increment, translation), with
/// equilibrated columns: `(JᵀJ scaled, Jᵀr scaled, scale)`; `None` if not finite.
fn normal_equations(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    r: &Matrix3<f64>,
    t: &Vector3<f64>,
) -> Option<(Matrix6<f64>, Vector6<f64>, Vector6<f64>)> {
    let mut jtj = Matrix6::<f64>::zeros();
    let mut jtr = Vector6::<f64>::zeros();
    for (p, u) in world.iter().zip(image) {
        let w = r * p.coords;
        let x = w + t;
        let (iz, px, py) = (1.0 / x.z, x.x / x.z, x.y / x.z);
        let res = [k.fx * px + k.cx - u.x, k.fy * py + k.cy - u.y];
        let grads = [
            Vector3::new(k.fx * iz, 0.0, -k.fx * px * iz),
            Vector3::new(0.0, k.fy * iz, -k.fy * py * iz),
        ];
        for (gx, e) in grads.iter().zip(res) {
            let jw = w.cross(gx);
            let row = [jw.x, jw.y, jw.z, gx.x, gx.y, gx.z];
            for i in 0..6 {
                jtr[i] += row[i] * e;
                for j in 0..6 {
                    jtj[(i, j)] += row[i] * row[j];
                }
            }
        }
    }
    let scale = Vector6::from_fn(|i, _| {
        let dii = jtj[(i, i)];
        if dii > 0.0 && dii.is_finite() {
            1.0 / dii.sqrt()
        } else {
            1.0
        }
    });
    let a = Matrix6::from_fn(|i, j| jtj[(i, j)] * scale[i] * scale[j]);
    let g = Vector6::from_fn(|i, _| jtr[i] * scale[i]);
    a.iter()
        .chain(g.iter())
        .all(|v| v.is_finite())
        .then_some((a, g, scale))
}

/// LM on the reprojection error from `start`; the refined pose and its sum of
/// squared errors, or `None` if the start puts a point behind the camera.
pub(super) fn lm(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    start: &Pose,
    iterations: usize,
) -> Option<(Pose, f64)> {
    let mut q = UnitQuaternion::from_rotation_matrix(&start.rotation);
    let mut r = q.to_rotation_matrix().into_inner();
    let mut t = start.translation;
    let mut cost = sum_sq(world, image, k, &r, &t)?;
    let floor = 1e-26 * world.len() as f64;
    let mut lambda: f64 = 1e-3;
    let mut normal: Option<(Matrix6<f64>, Vector6<f64>, Vector6<f64>)> = None;
    for _ in 0..iterations {
        if cost <= floor {
            break;
        }
        let (a, g, scale) = match normal {
            Some(v) => v,
            None => {
                let Some(v) = normal_equations(world, image, k, &r, &t) else {
                    break;
                };
                normal = Some(v);
                v
            }
        };
        let mut m = a;
        for i in 0..6 {
            m[(i, i)] += lambda;
        }
        let Some(ch) = m.cholesky() else {
            lambda *= 10.0;
            if lambda > 1e16 {
                break;
            }
            continue;
        };
        let y = ch.solve(&(-g));
        let delta = y.component_mul(&scale);
        let qn = UnitQuaternion::from_scaled_axis(Vector3::new(delta[0], delta[1], delta[2])) * q;
        let rn = qn.to_rotation_matrix().into_inner();
        let tn = t + Vector3::new(delta[3], delta[4], delta[5]);
        match sum_sq(world, image, k, &rn, &tn) {
            Some(c) if c < cost => {
                let rel = (cost - c) / cost;
                q = qn;
                r = rn;
                t = tn;
                cost = c;
                lambda = (lambda * 0.1).max(1e-15);
                normal = None;
                if rel < 1e-13 || y.norm() < 1e-15 {
                    break;
                }
            }
            _ => {
                lambda *= 10.0;
                if lambda > 1e16 {
                    break;
                }
            }
        }
    }
    Some((
        Pose {
            rotation: Rotation3::from_matrix_unchecked(r),
            translation: t,
        },
        cost,
    ))
}

/// The refined lowest-error pose over the closed-form starts and `extra`.
pub(super) fn best_fit(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    iterations: usize,
    extra: Option<Pose>,
) -> Option<(Pose, f64)> {
    let norm: Vec<Vector2<f64>> = image.iter().map(|p| k.normalise(p)).collect();
    let mut cands = Layout::of(world)
        .map(|lay| starts(world, &norm, &lay))
        .unwrap_or_default();
    cands.extend(extra);
    let mut best: Option<(Pose, f64)> = None;
    for c in &cands {
        if let Some((p, s)) = lm(world, image, k, c, iterations) {
            if best.as_ref().is_none_or(|(_, bs)| s < *bs) {
                best = Some((p, s));
            }
        }
    }
    best
}

/// Checks shared by the solvers: lengths, finiteness, focal lengths, count, collinearity.
pub(super) fn validate(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    need: usize,
) -> Result<(), PnpError> {
    if world.len() != image.len() {
        return Err(PnpError::LengthMismatch);
    }
    if world.len() < need {
        return Err(PnpError::TooFewPoints {
            got: world.len(),
            need,
        });
    }
    let finite = world.iter().all(|p| p.iter().all(|v| v.is_finite()))
        && image.iter().all(|p| p.iter().all(|v| v.is_finite()))
        && k.is_finite();
    if !finite {
        return Err(PnpError::NonFinite);
    }
    if !(k.fx > 0.0 && k.fy > 0.0) {
        return Err(PnpError::Degenerate);
    }
    match Layout::of(world) {
        Some(lay) if !lay.is_collinear() => Ok(()),
        _ => Err(PnpError::Degenerate),
    }
}
