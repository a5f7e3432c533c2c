//! Planar starts: a normalised DLT homography from plane to image, its
//! classical decomposition `H ∝ [r1 r2 t]`, and the two-fold (IPPE-style)
//! rotations from its Jacobian at the centroid and from a weak-perspective
//! affine fit.

use nalgebra::{Matrix2, Matrix3, Matrix3x2, Point3, Rotation3, Vector2, Vector3};

use super::layout::Layout;
use super::{nearest_rotation, Pose, MAX_NITER};
use crate::numeric::above;
use crate::numeric::svd::smallest_right_singular;

/// Hartley normalisation: centroid to the origin, mean distance √2.
fn hartley(pts: &[Vector2<f64>]) -> Option<(f64, Vector2<f64>)> {
    let n = pts.len() as f64;
    let mean = pts.iter().fold(Vector2::zeros(), |s, p| s + p) / n;
    let d = pts.iter().map(|p| (p - mean).norm()).sum::<f64>() / n;
    (d > 0.0 && d.is_finite()).then(|| (std::f64::consts::SQRT_2 / d, mean))
}

/// The homography `H` (Frobenius-normalised) with `dst ∝ H (src, 1)`, by normalised DLT.
fn homography(src: &[Vector2<f64>], dst: &[Vector2<f64>]) -> Option<Matrix3<f64>> {
    let (ss, sm) = hartley(src)?;
    let (ds, dm) = hartley(dst)?;
    let mut rows = Vec::with_capacity(2 * src.len());
    for (a, b) in src.iter().zip(dst) {
        let (x0, y0) = ((a.x - sm.x) * ss, (a.y - sm.y) * ss);
        let (x1, y1) = ((b.x - dm.x) * ds, (b.y - dm.y) * ds);
        rows.push([0.0, 0.0, 0.0, -x0, -y0, -1.0, y1 * x0, y1 * y0, y1]);
        rows.push([x0, y0, 1.0, 0.0, 0.0, 0.0, -x1 * x0, -x1 * y0, -x1]);
    }
    let h = smallest_right_singular(&rows)?;
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let t_src = Matrix3::new(ss, 0.0, -ss * sm.x, 0.0, ss, -ss * sm.y, 0.0, 0.0, 1.0);
    let t_dst_inv = Matrix3::new(1.0 / ds, 0.0, dm.x, 0.0, 1.0 / ds, dm.y, 0.0, 0.0, 1.0);
    let hm = t_dst_inv * hn * t_src;
    let norm = hm.norm();
    (norm > 0.0 && norm.is_finite()).then(|| hm / norm)
}

/// `H ∝ [r1 r2 t]`: the closest orthonormal pair to the first two columns, the
/// sign chosen so that the plane origin is in front of the camera.
fn decompose_classic(h: &Matrix3<f64>) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let m = Matrix3x2::from_columns(&[h.column(0).into_owned(), h.column(1).into_owned()]);
    let svd = m.try_svd(true, true, f64::EPSILON, MAX_NITER)?;
    let r12 = svd.u? * svd.v_t?;
    let s = 0.5 * (svd.singular_values[0] + svd.singular_values[1]);
    if !above(s, 0.0) {
        return None;
    }
    let mut r1 = r12.column(0).into_owned();
    let mut r2 = r12.column(1).into_owned();
    let mut t = h.column(2).into_owned() / s;
    if t.z < 0.0 {
        r1 = -r1;
        r2 = -r2;
        t = -t;
    }
    let r = nearest_rotation(&Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]))?;
    Some((r, t))
}

/// The image `v` of the plane origin and the Jacobian `J` of the homography there.
fn homography_jacobian(h: &Matrix3<f64>) -> Option<(Vector2<f64>, Matrix2<f64>)> {
    let h33 = h[(2, 2)];
    if !above(h33.abs(), 1e-12 * h.norm()) {
        return None;
    }
    let h = h / h33;
    let v = Vector2::new(h[(0, 2)], h[(1, 2)]);
    let j = Matrix2::new(
        h[(0, 0)] - h[(2, 0)] * v.x,
        h[(0, 1)] - h[(2, 1)] * v.x,
        h[(1, 0)] - h[(2, 0)] * v.y,
        h[(1, 1)] - h[(2, 1)] * v.y,
    );
    Some((v, j))
}

/// The least-squares affine map `m ≈ v + J q` from centred plane points to
/// normalised image points: a weak-perspective view that exists for any
/// non-collinear set, even when noise makes the homography non-physical.
fn affine_fit(src: &[Vector2<f64>], norm: &[Vector2<f64>]) -> Option<(Vector2<f64>, Matrix2<f64>)> {
    let n = src.len() as f64;
    let qm = src.iter().fold(Vector2::zeros(), |s, q| s + q) / n;
    let v = norm.iter().fold(Vector2::zeros(), |s, m| s + m) / n;
    let (mut sqq, mut smq) = (Matrix2::<f64>::zeros(), Matrix2::<f64>::zeros());
    for (q, m) in src.iter().zip(norm) {
        let (dq, dm) = (q - qm, m - v);
        for a in 0..2 {
            for b in 0..2 {
                sqq[(a, b)] += dq[a] * dq[b];
                smq[(a, b)] += dm[a] * dq[b];
            }
        }
    }
    let j = smq * sqq.try_inverse()?;
    let v = v - j * qm;
    (j.iter().chain(v.iter()).all(|x| x.is_finite())).then_some((v, j))
}

/// The two rotations (and 1/depth γ of the plane origin) that reproduce the
/// Jacobian `J` of the plane-to-image map at the plane origin, imaged at `v`.
///
/// The Jacobian of the image point w.r.t. plane coordinates is
/// `J = γ [I | −v] [r1 r2]`, γ = 1/depth. In an orthonormal basis `E` of the
/// plane ⊥ (v, 1), `Eᵀ[r1 r2] = M⁻¹J/γ` with `M = [I | −v] E`, and the
/// component along (v, 1) is fixed up to sign by the orthonormality of r1, r2:
/// the two-fold planar ambiguity (IPPE-style).
fn jacobian_rotations(v: Vector2<f64>, j: Matrix2<f64>) -> Vec<(Matrix3<f64>, f64)> {
    let mut out = Vec::new();
    let n = Vector3::new(v.x, v.y, 1.0).normalize();
    let a = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let Some(e1) = (a - n * n.dot(&a)).try_normalize(0.0) else {
        return out;
    };
    let e2 = n.cross(&e1);
    let m = Matrix2::new(
        e1.x - v.x * e1.z,
        e2.x - v.x * e2.z,
        e1.y - v.y * e1.z,
        e2.y - v.y * e2.z,
    );
    let Some(mi) = m.try_inverse() else {
        return out;
    };
    let am = mi * j;
    if !am.iter().all(|x| x.is_finite()) {
        return out;
    }
    let Some(svd) = am.try_svd(false, true, f64::EPSILON, MAX_NITER) else {
        return out;
    };
    let Some(vt) = svd.v_t else {
        return out;
    };
    let (s0, s1) = (svd.singular_values[0], svd.singular_values[1]);
    let (big, small, row) = if s0 >= s1 { (s0, s1, 1) } else { (s1, s0, 0) };
    if !above(big, 0.0) {
        return out;
    }
    let p = am / big;
    let k = (1.0 - (small / big).powi(2)).max(0.0).sqrt();
    let dir = Vector2::new(vt[(row, 0)], vt[(row, 1)]);
    for sign in [1.0, -1.0] {
        let q = dir * (sign * k);
        let r1 = e1 * p[(0, 0)] + e2 * p[(1, 0)] + n * q.x;
        let r2 = e1 * p[(0, 1)] + e2 * p[(1, 1)] + n * q.y;
        if let Some(r) = nearest_rotation(&Matrix3::from_columns(&[r1, r2, r1.cross(&r2)])) {
            out.push((r, big));
        }
        if k == 0.0 {
            break;
        }
    }
    out
}

/// The translation minimising the algebraic (depth-weighted) error for a given rotation.
fn translation_for(
    r: &Matrix3<f64>,
    pts: &[Vector3<f64>],
    norm: &[Vector2<f64>],
) -> Option<Vector3<f64>> {
    let mut ata = Matrix3::<f64>::zeros();
    let mut atb = Vector3::<f64>::zeros();
    for (p, m) in pts.iter().zip(norm) {
        let w = r * p;
        for (row, rhs) in [
            (Vector3::new(1.0, 0.0, -m.x), m.x * w.z - w.x),
            (Vector3::new(0.0, 1.0, -m.y), m.y * w.z - w.y),
        ] {
            for i in 0..3 {
                atb[i] += row[i] * rhs;
                for j in 0..3 {
                    ata[(i, j)] += row[i] * row[j];
                }
            }
        }
    }
    let t = ata.cholesky()?.solve(&atb);
    t.iter().all(|v| v.is_finite()).then_some(t)
}

/// Planar candidate poses (classical decomposition and the Jacobian pair).
pub(super) fn planar_starts(
    world: &[Point3<f64>],
    norm: &[Vector2<f64>],
    lay: &Layout,
) -> Vec<Pose> {
    let bt = lay.axes.transpose();
    let q: Vec<Vector3<f64>> = world
        .iter()
        .map(|p| bt * (p.coords - lay.centroid))
        .collect();
    let src: Vec<Vector2<f64>> = q.iter().map(|v| Vector2::new(v.x, v.y)).collect();
    let mut plane_poses = Vec::new();
    let h = homography(&src, norm);
    if let Some(rt) = h.as_ref().and_then(decompose_classic) {
        plane_poses.push(rt);
    }
    if let Some((v, j)) = h.as_ref().and_then(homography_jacobian) {
        for (r, _) in jacobian_rotations(v, j) {
            if let Some(t) = translation_for(&r, &q, norm) {
                plane_poses.push((r, t));
            }
        }
    }
    // Weak-perspective starts: robust when the points span a tiny, distant patch.
    if let Some((v, j)) = affine_fit(&src, norm) {
        for (r, gamma) in jacobian_rotations(v, j) {
            if let Some(t) = translation_for(&r, &q, norm) {
                plane_poses.push((r, t));
            }
            plane_poses.push((r, Vector3::new(v.x, v.y, 1.0) / gamma));
        }
    }
    plane_poses
        .into_iter()
        .filter_map(|(rp, tp)| {
            let r = nearest_rotation(&(rp * bt))?;
            let t = tp - r * lay.centroid;
            t.iter().all(|v| v.is_finite()).then(|| Pose {
                rotation: Rotation3::from_matrix_unchecked(r),
                translation: t,
            })
        })
        .collect()
}
