//! Absolute orientation (Kabsch): the rigid motion between two point sets.

use nalgebra::{Matrix3, Point3, Rotation3, Vector3};

use super::{nearest_rotation, Pose};

/// The pose `(R, t)` minimising `Σ |R p_i + t − cam_i|²` (Kabsch).
pub(super) fn absolute_orientation(world: &[Point3<f64>], cam: &[Vector3<f64>]) -> Option<Pose> {
    let n = world.len() as f64;
    let cw = world.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let cc = cam.iter().fold(Vector3::zeros(), |s, p| s + p) / n;
    let mut h = Matrix3::zeros();
    for (p, q) in world.iter().zip(cam) {
        let (a, b) = (q - cc, p.coords - cw);
        for i in 0..3 {
            for j in 0..3 {
                h[(i, j)] += a[i] * b[j];
            }
        }
    }
    let r = nearest_rotation(&h)?;
    let t = cc - r * cw;
    t.iter().all(|v| v.is_finite()).then(|| Pose {
        rotation: Rotation3::from_matrix_unchecked(r),
        translation: t,
    })
}
