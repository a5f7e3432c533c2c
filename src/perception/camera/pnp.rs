//! Perspective-n-point (PnP): a camera pose from 2D–3D point correspondences,
//! with RANSAC outlier rejection and Levenberg–Marquardt refinement.
//!
//! # Conventions
//!
//! * A [`Pose`] maps world points to the camera frame: `x_cam = R x_world + t`.
//!   The camera frame is OpenCV's: x right, y down, z forward (optical axis).
//!   The camera centre is `−Rᵀ t`.
//! * Pixels ([`Intrinsics`], no distortion): `u = fx·x/z + cx`, `v = fy·y/z + cy`.
//!   A point projects only when `z > 0` (cheirality: in front of the camera).
//! * A reprojection error is the Euclidean pixel distance between a projected
//!   world point and its measured pixel; an RMSE is `sqrt(mean(error²))` over points.
//!
//! # Algorithms
//!
//! * Geometry check: PCA of the world points. Points whose second principal
//!   extent is below 1e-6 of the first are collinear ([`PnpError::Degenerate`]).
//!   Points whose third extent is below 1e-5 of the first are coplanar and get
//!   planar starts only; above 0.05 they get EPnP starts only; in between both.
//! * Planar start: a Hartley-normalised DLT homography from plane coordinates
//!   (PCA frame, centroid at the origin) to normalised image coordinates, then
//!   three candidate poses: the classical decomposition `H ∝ [r1 r2 t]` (closest
//!   orthonormal pair by SVD, sign chosen so the points lie in front), and the
//!   two solutions of the homography's Jacobian at the centroid (IPPE-style; they
//!   are the two-fold planar ambiguity, mirror images about the line of sight),
//!   each with a least-squares translation; plus the same Jacobian pair from a
//!   least-squares affine (weak-perspective) fit, which stays usable when noise
//!   makes the homography of a small, distant patch non-physical. The
//!   homography's null vector comes from a one-sided Jacobi SVD of the DLT
//!   matrix (not from `AᵀA`), which keeps it exact for small, distant patches.
//! * Non-planar start: EPnP — four PCA control points, barycentric coordinates,
//!   the 1- to 4-dimensional kernel of the projection equations, kernel weights
//!   from the control-point distances (linearised, then Gauss–Newton), and the
//!   pose from the camera-frame points by absolute orientation (Kabsch).
//! * Few points (≤ 6, planar or not, e.g. RANSAC's 4-point samples): also P3P on
//!   the widest triangle (law of cosines → a quartic via a resultant, real roots
//!   by bisection), up to four poses; the other points pick among them.
//! * Every start is refined by Levenberg–Marquardt on the pixel reprojection
//!   error (rotation updated by a left-multiplied rotation-vector increment,
//!   Jacobian columns equilibrated, steps that put a point behind the camera
//!   rejected); a start with points behind the camera is first moved back along
//!   its optical axis, and the lowest error wins (cheirality + reprojection).
//! * RANSAC: random 4-point samples (splitmix64, seeded, deterministic), the
//!   same starts on the sample plus 5 LM steps, hypotheses ranked by truncated
//!   squared error (MSAC; ties by inlier count), local optimisation of hypotheses
//!   near the best (refits on the points within 2, 1.5 and 1 × the threshold),
//!   adaptive termination at 99.9 % confidence, then a refit on the consensus set
//!   from fresh starts and the best hypothesis, re-selecting the inliers until
//!   they stop changing.
//!
//! # Limits
//!
//! * Coplanar points far away and seen obliquely (a runway from 3 km) fix the
//!   range poorly: with 1 px noise the along-track error is tens of metres. The
//!   solution is the best fit, and with heavy noise a far-off pose (e.g. the
//!   planar mirror solution) can fit better than the true one: at 3 km, about
//!   0.3 % of trials with σ = 3 px and 4 % with σ = 5 px; check the result
//!   against priors (camera before the threshold, above the ground) if needed.
//! * The inlier threshold should be about 3σ of the keypoint noise; below that
//!   RANSAC drops good points and may report [`PnpError::NoConsensus`].
//! * Exactly collinear world points are rejected; nearly collinear ones (or all
//!   points on one centreline) give a poorly determined roll.

use nalgebra::{
    Matrix2, Matrix3, Matrix3x2, Matrix6, Point2, Point3, Rotation3, SMatrix, SVector,
    UnitQuaternion, Vector2, Vector3, Vector6,
};

/// Pinhole intrinsics (no distortion).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x (px).
    pub fx: f64,
    /// Focal length along y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
}

impl Intrinsics {
    fn is_finite(&self) -> bool {
        self.fx.is_finite() && self.fy.is_finite() && self.cx.is_finite() && self.cy.is_finite()
    }

    fn normalise(&self, p: &Point2<f64>) -> Vector2<f64> {
        Vector2::new((p.x - self.cx) / self.fx, (p.y - self.cy) / self.fy)
    }
}

/// A camera pose: world-to-camera rotation R and translation t, x_cam = R x_world + t.
/// Camera frame: x right, y down, z forward (optical axis) — the OpenCV convention.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// World-to-camera rotation R.
    pub rotation: Rotation3<f64>,
    /// Translation t (the world origin in camera coordinates).
    pub translation: Vector3<f64>,
}

impl Pose {
    /// The camera centre in world coordinates, −Rᵀ t.
    pub fn camera_centre(&self) -> Point3<f64> {
        Point3::from(-(self.rotation.inverse() * self.translation))
    }

    /// The pixel of a world point, or `None` if it is not strictly in front of the camera.
    pub fn project(&self, k: &Intrinsics, p: &Point3<f64>) -> Option<Point2<f64>> {
        let x = self.rotation * p.coords + self.translation;
        if !above(x.z, 0.0) {
            return None;
        }
        let q = Point2::new(k.fx * x.x / x.z + k.cx, k.fy * x.y / x.z + k.cy);
        (q.x.is_finite() && q.y.is_finite()).then_some(q)
    }
}

/// Options of [`solve_pnp_ransac`].
#[derive(Clone, Debug, PartialEq)]
pub struct PnpOptions {
    /// Maximum number of RANSAC samples (fewer when the adaptive 99.9 % bound is met).
    pub ransac_iterations: usize,
    /// A correspondence is an inlier when its reprojection error is at most this (px);
    /// about 3σ of the keypoint noise keeps 99 % of good points (4 px suits σ ≲ 1.3 px).
    pub inlier_threshold_px: f64,
    /// Fewest inliers for a solution (at least 4 are always required).
    pub min_inliers: usize,
    /// Seed of the sampler: the result is a deterministic function of the inputs and the seed.
    pub seed: u64,
    /// Levenberg–Marquardt iterations of the final refinement.
    pub refine_iterations: usize,
}

impl Default for PnpOptions {
    /// 200 samples, 4 px threshold, 6 inliers, seed 0, 30 LM iterations.
    fn default() -> PnpOptions {
        PnpOptions {
            ransac_iterations: 200,
            inlier_threshold_px: 4.0,
            min_inliers: 6,
            seed: 0,
            refine_iterations: 30,
        }
    }
}

/// The result of [`solve_pnp_ransac`].
#[derive(Clone, Debug, PartialEq)]
pub struct PnpSolution {
    /// The refined pose.
    pub pose: Pose,
    /// Indices (ascending) of the inlier correspondences of `pose`.
    pub inliers: Vec<usize>,
    /// Reprojection RMSE over the inliers (px).
    pub rmse_px: f64,
    /// RANSAC samples drawn.
    pub iterations: usize,
}

/// Why a pose could not be estimated.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum PnpError {
    /// Fewer correspondences than needed (4, or `min_inliers` for RANSAC).
    #[error("too few correspondences: got {got}, need at least {need}")]
    TooFewPoints {
        /// Correspondences given.
        got: usize,
        /// Correspondences needed.
        need: usize,
    },
    /// A point coordinate or an intrinsic parameter is NaN or infinite.
    #[error("non-finite input (NaN or infinity in a point or the intrinsics)")]
    NonFinite,
    /// No pose is determined: collinear or coincident world points, image points
    /// that fit no camera, or a non-positive focal length.
    #[error("degenerate configuration (collinear points, or non-positive focal length)")]
    Degenerate,
    /// RANSAC found no hypothesis with enough inliers.
    #[error("no consensus: best hypothesis had {best_inliers} inliers, need {need}")]
    NoConsensus {
        /// Inliers of the best-scoring hypothesis (or of the refined pose).
        best_inliers: usize,
        /// Inliers needed.
        need: usize,
    },
    /// The world and image slices differ in length.
    #[error("world and image point slices differ in length")]
    LengthMismatch,
}

// ---------------------------------------------------------------------------
// Thresholds.

/// Second/first principal extent below which the world points are collinear.
const COLLINEAR_RATIO: f64 = 1e-6;
/// Third/first principal extent below which the world points are coplanar.
const PLANAR_RATIO: f64 = 1e-5;
/// Third/first principal extent above which no planar start is tried.
const NONPLANAR_RATIO: f64 = 0.05;
/// Relative triangle area below which three sample points count as collinear.
const TRIPLE_RATIO: f64 = 1e-6;
/// Iteration cap of the symmetric eigen- and singular-value decompositions.
const MAX_NITER: usize = 10_000;
/// Largest point count that also gets P3P starts (EPnP and small homographies are weak on so few points).
const P3P_MAX_POINTS: usize = 6;
/// LM iterations on a minimal RANSAC sample.
const SAMPLE_LM: usize = 5;
/// LM iterations of RANSAC's local optimisation.
const LOCAL_LM: usize = 10;
/// RANSAC confidence for adaptive termination.
const CONFIDENCE: f64 = 0.999;

// ---------------------------------------------------------------------------
// Small linear-algebra helpers (owned, contiguous matrices only).

/// `a > b`, false when either is NaN (so `!above(..)` also rejects NaN).
fn above(a: f64, b: f64) -> bool {
    a > b
}

/// The rotation closest (Frobenius) to `m`, by SVD.
fn nearest_rotation(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    let svd = m.try_svd(true, true, f64::EPSILON, MAX_NITER)?;
    let u = svd.u?;
    let vt = svd.v_t?;
    let d = (u * vt).determinant();
    let s = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, if d < 0.0 { -1.0 } else { 1.0 }));
    let r = u * s * vt;
    r.iter().all(|v| v.is_finite()).then_some(r)
}

/// Solves the dense `n × n` system `a x = b` (row-major `a`) by Gaussian
/// elimination with partial pivoting; `None` if singular.
fn solve_dense(a: &mut [f64], b: &mut [f64], n: usize) -> Option<()> {
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !above(scale, 0.0) || !scale.is_finite() {
        return None;
    }
    for col in 0..n {
        let piv =
            (col..n).max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))?;
        if !above(a[piv * n + col].abs(), 1e-14 * scale) {
            return None;
        }
        if piv != col {
            for c in 0..n {
                a.swap(piv * n + c, col * n + c);
            }
            b.swap(piv, col);
        }
        for row in col + 1..n {
            let f = a[row * n + col] / a[col * n + col];
            if f != 0.0 {
                for c in col..n {
                    a[row * n + c] -= f * a[col * n + c];
                }
                b[row] -= f * b[col];
            }
        }
    }
    for col in (0..n).rev() {
        let mut s = b[col];
        for c in col + 1..n {
            s -= a[col * n + c] * b[c];
        }
        b[col] = s / a[col * n + col];
    }
    b.iter().all(|v| v.is_finite()).then_some(())
}

/// Least squares `min |A x − y|` for `rows` of length `k` by the normal equations.
fn least_squares(rows: &[Vec<f64>], rhs: &[f64], k: usize) -> Option<Vec<f64>> {
    let mut ata = vec![0.0; k * k];
    let mut aty = vec![0.0; k];
    for (r, y) in rows.iter().zip(rhs) {
        for i in 0..k {
            aty[i] += r[i] * y;
            for j in 0..k {
                ata[i * k + j] += r[i] * r[j];
            }
        }
    }
    solve_dense(&mut ata, &mut aty, k)?;
    Some(aty)
}

/// The unit right singular vector of the smallest singular value of the matrix
/// with these rows, by one-sided (Hestenes) Jacobi: accurate without squaring the
/// condition number, and valid for fewer rows than columns.
fn smallest_right_singular<const N: usize>(rows: &[[f64; N]]) -> Option<[f64; N]> {
    if rows.iter().flatten().any(|v| !v.is_finite()) {
        return None;
    }
    let mut cols: Vec<Vec<f64>> = (0..N)
        .map(|j| rows.iter().map(|r| r[j]).collect())
        .collect();
    let mut v = [[0.0; N]; N];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    // Columns this small (squared, relative to the whole matrix) count as zero.
    let negligible = 1e-30 * cols.iter().map(|c| dot(c, c)).sum::<f64>();
    for _sweep in 0..80 {
        let mut rotated = false;
        for p in 0..N {
            for q in p + 1..N {
                let alpha = dot(&cols[p], &cols[p]);
                let beta = dot(&cols[q], &cols[q]);
                let gamma = dot(&cols[p], &cols[q]);
                if alpha <= negligible
                    || beta <= negligible
                    || gamma.abs() <= 1e-15 * (alpha * beta).sqrt()
                {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                let (cp, cq) = {
                    let (lo, hi) = cols.split_at_mut(q);
                    (&mut lo[p], &mut hi[0])
                };
                for (x, y) in cp.iter_mut().zip(cq.iter_mut()) {
                    let (a, b) = (*x, *y);
                    *x = c * a - s * b;
                    *y = s * a + c * b;
                }
                for row in v.iter_mut() {
                    let (a, b) = (row[p], row[q]);
                    row[p] = c * a - s * b;
                    row[q] = s * a + c * b;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    let jmin =
        (0..N).min_by(|&a, &b| dot(&cols[a], &cols[a]).total_cmp(&dot(&cols[b], &cols[b])))?;
    let out: [f64; N] = std::array::from_fn(|i| v[i][jmin]);
    out.iter().all(|x| x.is_finite()).then_some(out)
}

/// Twice the area of a 3D triangle relative to its longest side squared.
fn triangle_ratio(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> f64 {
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

// ---------------------------------------------------------------------------
// Geometry of the world points.

/// Principal axes of a point set.
struct Layout {
    /// Centroid.
    centroid: Vector3<f64>,
    /// Principal axes as columns, extents descending, right-handed.
    axes: Matrix3<f64>,
    /// RMS extents along the axes, descending.
    extent: [f64; 3],
}

impl Layout {
    fn of(points: &[Point3<f64>]) -> Option<Layout> {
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

    fn is_collinear(&self) -> bool {
        !above(self.extent[0], 0.0) || !above(self.extent[1], COLLINEAR_RATIO * self.extent[0])
    }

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
fn starts(world: &[Point3<f64>], norm: &[Vector2<f64>], lay: &Layout) -> Vec<Pose> {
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

// ---------------------------------------------------------------------------
// Planar starts: homography, classical decomposition, Jacobian (IPPE-style) pair.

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
fn planar_starts(world: &[Point3<f64>], norm: &[Vector2<f64>], lay: &Layout) -> Vec<Pose> {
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

// ---------------------------------------------------------------------------
// Non-planar starts for few points: P3P on the widest triple.

/// `c[0] + c[1] x + …` at `x`.
fn poly_eval(c: &[f64], x: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ci| acc * x + ci)
}

/// Product of two polynomials (ascending coefficients).
fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// `a − b` for polynomials (ascending coefficients).
fn poly_sub(a: &[f64], b: &[f64]) -> Vec<f64> {
    (0..a.len().max(b.len()))
        .map(|i| a.get(i).copied().unwrap_or(0.0) - b.get(i).copied().unwrap_or(0.0))
        .collect()
}

/// Real roots of a polynomial (ascending coefficients), by bisection between the
/// critical points (found recursively); near-double roots are included.
fn real_roots(c: &[f64]) -> Vec<f64> {
    let scale = c.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !above(scale, 0.0) || !scale.is_finite() {
        return Vec::new();
    }
    let mut c = c.to_vec();
    while c.len() > 1 && c[c.len() - 1].abs() <= 1e-12 * scale {
        c.pop();
    }
    let deg = c.len() - 1;
    if deg == 0 {
        return Vec::new();
    }
    let lead = c[deg];
    let bound = 1.0 + c[..deg].iter().fold(0.0f64, |m, v| m.max((v / lead).abs()));
    let deriv: Vec<f64> = (1..=deg).map(|i| c[i] * i as f64).collect();
    let mut crit: Vec<f64> = real_roots(&deriv)
        .into_iter()
        .filter(|x| x.abs() < bound)
        .collect();
    crit.sort_by(f64::total_cmp);
    let mut knots = vec![-bound];
    knots.extend(&crit);
    knots.push(bound);
    let mut roots: Vec<f64> = Vec::new();
    for w in knots.windows(2) {
        let (mut a, mut b) = (w[0], w[1]);
        let (mut fa, fb) = (poly_eval(&c, a), poly_eval(&c, b));
        if fa == 0.0 {
            roots.push(a);
            continue;
        }
        if fb == 0.0 || (fa < 0.0) == (fb < 0.0) {
            continue;
        }
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if m <= a || m >= b {
                break;
            }
            let fm = poly_eval(&c, m);
            if (fm < 0.0) == (fa < 0.0) {
                a = m;
                fa = fm;
            } else {
                b = m;
            }
        }
        roots.push(0.5 * (a + b));
    }
    if poly_eval(&c, bound) == 0.0 {
        roots.push(bound);
    }
    for &x in &crit {
        let mag = c
            .iter()
            .enumerate()
            .map(|(i, ci)| (ci * x.powi(i as i32)).abs())
            .sum::<f64>();
        let close = roots
            .iter()
            .any(|r| (r - x).abs() <= 1e-9 * (1.0 + x.abs()));
        if !close && poly_eval(&c, x).abs() <= 1e-9 * mag {
            roots.push(x);
        }
    }
    roots
}

/// Poses that image three world points exactly at the normalised points (up to four).
///
/// With unit bearings `f_i`, depths `s_i`, `s2 = u s1`, `s3 = v s1`, the law of
/// cosines for the pairs (1,2), (1,3), (2,3) gives two quadratics in `u` whose
/// coefficients are polynomials in `v`; their resultant is a quartic in `v`, and
/// `u` follows linearly from each root.
fn p3p(world: [&Point3<f64>; 3], norm: [&Vector2<f64>; 3]) -> Vec<Pose> {
    let mut out = Vec::new();
    let f = norm.map(|m| Vector3::new(m.x, m.y, 1.0).normalize());
    let d12 = (world[0] - world[1]).norm_squared();
    let d13 = (world[0] - world[2]).norm_squared();
    let d23 = (world[1] - world[2]).norm_squared();
    if !(d12 > 0.0 && d13 > 0.0 && d23 > 0.0) {
        return out;
    }
    let (c12, c13, c23) = (f[0].dot(&f[1]), f[0].dot(&f[2]), f[1].dot(&f[2]));
    let (k1, k2) = (d23 / d12, d13 / d12);
    // E1: a1 u² + b1(v) u + e1(v) = 0 and E2: a2 u² + b2 u + e2(v) = 0.
    let (a1, b1, e1) = ([1.0 - k1], [2.0 * k1 * c12, -2.0 * c23], [-k1, 0.0, 1.0]);
    let (a2, b2, e2) = ([-k2], [2.0 * k2 * c12], [1.0 - k2, -2.0 * c13, 1.0]);
    let p = poly_sub(&poly_mul(&a1, &e2), &poly_mul(&a2, &e1));
    let q = poly_sub(&poly_mul(&a1, &b2), &poly_mul(&a2, &b1));
    let r = poly_sub(&poly_mul(&b1, &e2), &poly_mul(&b2, &e1));
    let quartic = poly_sub(&poly_mul(&p, &p), &poly_mul(&q, &r));
    let pts = [*world[0], *world[1], *world[2]];
    for v in real_roots(&quartic) {
        let qv = poly_eval(&q, v);
        if !above(v, 0.0) || !above(qv.abs(), 1e-14) {
            continue;
        }
        let u = -poly_eval(&p, v) / qv;
        let den = 1.0 + u * u - 2.0 * u * c12;
        if !(u > 0.0 && den > 0.0) {
            continue;
        }
        let s1 = (d12 / den).sqrt();
        let depths = polish_depths([s1, u * s1, v * s1], [c12, c13, c23], [d12, d13, d23]);
        let cam = [f[0] * depths[0], f[1] * depths[1], f[2] * depths[2]];
        if let Some(pose) = absolute_orientation(&pts, &cam) {
            out.push(pose);
        }
    }
    out
}

/// Newton steps on the three law-of-cosines equations
/// `s_i² + s_j² − 2 s_i s_j c_ij = d_ij²` (pairs 12, 13, 23): fixes roots that the
/// quartic only gives coarsely (near-double roots, small `q(v)`).
fn polish_depths(mut s: [f64; 3], c: [f64; 3], d: [f64; 3]) -> [f64; 3] {
    let pairs = [(0, 1), (0, 2), (1, 2)];
    let residual = |s: &[f64; 3]| -> [f64; 3] {
        std::array::from_fn(|k| {
            let (i, j) = pairs[k];
            s[i] * s[i] + s[j] * s[j] - 2.0 * s[i] * s[j] * c[k] - d[k]
        })
    };
    let norm = |r: &[f64; 3]| r.iter().map(|x| x * x).sum::<f64>();
    let mut r = residual(&s);
    for _ in 0..8 {
        let mut jac = [0.0; 9];
        for (k, &(i, j)) in pairs.iter().enumerate() {
            jac[3 * k + i] = 2.0 * s[i] - 2.0 * s[j] * c[k];
            jac[3 * k + j] = 2.0 * s[j] - 2.0 * s[i] * c[k];
        }
        let mut step = r.map(|x| -x);
        if solve_dense(&mut jac, &mut step, 3).is_none() {
            break;
        }
        let trial = [s[0] + step[0], s[1] + step[1], s[2] + step[2]];
        let tr = residual(&trial);
        if !above(norm(&r), norm(&tr)) {
            break;
        }
        s = trial;
        r = tr;
    }
    s
}

/// P3P candidates from the world triangle of largest relative area.
fn p3p_starts(world: &[Point3<f64>], norm: &[Vector2<f64>]) -> Vec<Pose> {
    let n = world.len();
    let mut best: Option<(f64, [usize; 3])> = None;
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let ratio = triangle_ratio(&world[i].coords, &world[j].coords, &world[k].coords);
                if best.is_none_or(|(b, _)| ratio > b) {
                    best = Some((ratio, [i, j, k]));
                }
            }
        }
    }
    match best {
        Some((ratio, [i, j, k])) if ratio > TRIPLE_RATIO => p3p(
            [&world[i], &world[j], &world[k]],
            [&norm[i], &norm[j], &norm[k]],
        ),
        _ => Vec::new(),
    }
}

// ---------------------------------------------------------------------------
// Non-planar starts: EPnP.

/// Pairs of control points.
const PAIRS: [(usize, usize); 6] = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];

/// EPnP candidate poses, one per kernel dimension 1–4.
fn epnp_starts(world: &[Point3<f64>], norm: &[Vector2<f64>], lay: &Layout) -> Vec<Pose> {
    let mut out = Vec::new();
    if world.len() < 4 || !above(lay.extent[2], 0.0) {
        return out;
    }
    let axis = |j: usize| lay.axes.column(j).into_owned();
    let c = lay.centroid;
    let cw = [
        c,
        c + axis(0) * lay.extent[0],
        c + axis(1) * lay.extent[1],
        c + axis(2) * lay.extent[2],
    ];
    let alphas: Vec<[f64; 4]> = world
        .iter()
        .map(|p| {
            let d = p.coords - c;
            let a = [0, 1, 2].map(|j| axis(j).dot(&d) / lay.extent[j]);
            [1.0 - a[0] - a[1] - a[2], a[0], a[1], a[2]]
        })
        .collect();
    let mut mtm = SMatrix::<f64, 12, 12>::zeros();
    for (al, m) in alphas.iter().zip(norm) {
        let mut r1 = [0.0; 12];
        let mut r2 = [0.0; 12];
        for j in 0..4 {
            r1[3 * j] = al[j];
            r1[3 * j + 2] = -al[j] * m.x;
            r2[3 * j + 1] = al[j];
            r2[3 * j + 2] = -al[j] * m.y;
        }
        for a in 0..12 {
            for b in 0..12 {
                mtm[(a, b)] += r1[a] * r1[b] + r2[a] * r2[b];
            }
        }
    }
    if !mtm.iter().all(|v| v.is_finite()) {
        return out;
    }
    let Some(eig) = mtm.try_symmetric_eigen(f64::EPSILON, MAX_NITER) else {
        return out;
    };
    let mut order: Vec<usize> = (0..12).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let kernel: Vec<SVector<f64, 12>> = order[..4]
        .iter()
        .map(|&i| eig.eigenvectors.column(i).into_owned())
        .collect();
    let ctrl = |v: &SVector<f64, 12>, a: usize| Vector3::new(v[3 * a], v[3 * a + 1], v[3 * a + 2]);
    let rho: Vec<f64> = PAIRS
        .iter()
        .map(|&(a, b)| (cw[a] - cw[b]).norm_squared())
        .collect();
    // d[k][pair]: difference of kernel vector k between the pair's control points.
    let d: Vec<Vec<Vector3<f64>>> = kernel
        .iter()
        .map(|v| {
            PAIRS
                .iter()
                .map(|&(a, b)| ctrl(v, a) - ctrl(v, b))
                .collect()
        })
        .collect();
    for nk in 1..=4 {
        let Some(betas) = epnp_betas(&d, &rho, nk) else {
            continue;
        };
        let betas = epnp_gauss_newton(&d, &rho, betas);
        let mut x = SVector::<f64, 12>::zeros();
        for (b, v) in betas.iter().zip(&kernel) {
            x += v * *b;
        }
        let cc = [0, 1, 2, 3].map(|a| ctrl(&x, a));
        let mut cam: Vec<Vector3<f64>> = alphas
            .iter()
            .map(|al| cc[0] * al[0] + cc[1] * al[1] + cc[2] * al[2] + cc[3] * al[3])
            .collect();
        if cam.iter().map(|p| p.z).sum::<f64>() < 0.0 {
            cam.iter_mut().for_each(|p| *p = -*p);
        }
        if let Some(pose) = absolute_orientation(world, &cam) {
            out.push(pose);
        }
    }
    out
}

/// Linearised kernel weights for kernel dimension `nk` (EPnP's approximations).
fn epnp_betas(d: &[Vec<Vector3<f64>>], rho: &[f64], nk: usize) -> Option<Vec<f64>> {
    // Products β_i β_j used as unknowns for each kernel dimension.
    let pairs: &[(usize, usize)] = match nk {
        1 => &[(0, 0)],
        2 => &[(0, 0), (0, 1), (1, 1)],
        3 => &[(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)],
        _ => &[(0, 0), (0, 1), (0, 2), (0, 3)],
    };
    let rows: Vec<Vec<f64>> = (0..PAIRS.len())
        .map(|p| {
            pairs
                .iter()
                .map(|&(i, j)| {
                    if i == j {
                        d[i][p].norm_squared()
                    } else {
                        2.0 * d[i][p].dot(&d[j][p])
                    }
                })
                .collect()
        })
        .collect();
    let sol = least_squares(&rows, rho, pairs.len())?;
    let b0 = sol[0].abs().sqrt();
    if !above(b0, 0.0) {
        return None;
    }
    let mut betas = vec![0.0; nk];
    betas[0] = b0;
    for (&(i, j), s) in pairs.iter().zip(&sol) {
        if i == 0 && j > 0 {
            betas[j] = s / b0;
        }
    }
    Some(betas)
}

/// Gauss–Newton on the kernel weights: control-point distances equal the world ones.
fn epnp_gauss_newton(d: &[Vec<Vector3<f64>>], rho: &[f64], mut betas: Vec<f64>) -> Vec<f64> {
    let nk = betas.len();
    let residuals = |b: &[f64]| -> Vec<(f64, Vector3<f64>)> {
        (0..PAIRS.len())
            .map(|p| {
                let s = b
                    .iter()
                    .enumerate()
                    .fold(Vector3::zeros(), |s, (k, bk)| s + d[k][p] * *bk);
                (s.norm_squared() - rho[p], s)
            })
            .collect()
    };
    let cost = |r: &[(f64, Vector3<f64>)]| r.iter().map(|(e, _)| e * e).sum::<f64>();
    let mut res = residuals(&betas);
    let mut c = cost(&res);
    for _ in 0..10 {
        let rows: Vec<Vec<f64>> = (0..PAIRS.len())
            .map(|p| (0..nk).map(|k| 2.0 * res[p].1.dot(&d[k][p])).collect())
            .collect();
        let rhs: Vec<f64> = res.iter().map(|(e, _)| -e).collect();
        let Some(step) = least_squares(&rows, &rhs, nk) else {
            break;
        };
        let trial: Vec<f64> = betas.iter().zip(&step).map(|(b, s)| b + s).collect();
        let tres = residuals(&trial);
        let tc = cost(&tres);
        if !above(c, tc) {
            break;
        }
        betas = trial;
        res = tres;
        c = tc;
    }
    betas
}

/// The pose `(R, t)` minimising `Σ |R p_i + t − cam_i|²` (Kabsch).
fn absolute_orientation(world: &[Point3<f64>], cam: &[Vector3<f64>]) -> Option<Pose> {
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

// ---------------------------------------------------------------------------
// Levenberg–Marquardt.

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

/// LM on the reprojection error from `start`; the refined pose and its sum of
/// squared errors, or `None` if the start puts a point behind the camera.
fn lm(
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
                if !a.iter().chain(g.iter()).all(|v| v.is_finite()) {
                    break;
                }
                normal = Some((a, g, scale));
                (a, g, scale)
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
fn best_fit(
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
fn validate(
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

/// Pose from 2D–3D correspondences without outlier rejection: a closed-form start
/// (homography decomposition when the world points are coplanar, EPnP otherwise,
/// plus P3P for ≤ 6 points) then Levenberg–Marquardt on the reprojection error.
pub fn solve_pnp(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    refine_iterations: usize,
) -> Result<Pose, PnpError> {
    validate(world, image, k, 4)?;
    best_fit(world, image, k, refine_iterations, None)
        .map(|(p, _)| p)
        .ok_or(PnpError::Degenerate)
}

/// Levenberg–Marquardt refinement of a pose on the reprojection error (rotation
/// parametrised by a rotation vector increment), returning the refined pose and RMSE.
///
/// The RMSE is over all points (px); it is +∞, with `start` returned unchanged, when
/// the input is empty, mismatched or non-finite, or `start` puts a point behind the camera.
pub fn refine_pose(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    start: Pose,
    iterations: usize,
) -> (Pose, f64) {
    let finite = world.iter().all(|p| p.iter().all(|v| v.is_finite()))
        && image.iter().all(|p| p.iter().all(|v| v.is_finite()))
        && k.is_finite()
        && start
            .rotation
            .matrix()
            .iter()
            .chain(start.translation.iter())
            .all(|v| v.is_finite());
    if world.is_empty() || world.len() != image.len() || !finite {
        return (start, f64::INFINITY);
    }
    match lm(world, image, k, &start, iterations) {
        Some((p, s)) => (p, (s / world.len() as f64).sqrt()),
        None => (start, f64::INFINITY),
    }
}

// ---------------------------------------------------------------------------
// RANSAC.

/// splitmix64: a small, fast, seedable generator.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (n > 0), by the multiply-high method.
    fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }
}

/// Per-point reprojection errors (px); +∞ for points not in front.
fn errors(world: &[Point3<f64>], image: &[Point2<f64>], k: &Intrinsics, pose: &Pose) -> Vec<f64> {
    world
        .iter()
        .zip(image)
        .map(|(p, u)| pose.project(k, p).map_or(f64::INFINITY, |q| (q - u).norm()))
        .collect()
}

/// A scored RANSAC hypothesis.
#[derive(Clone, Copy)]
struct Hypothesis {
    pose: Pose,
    inliers: usize,
    /// MSAC score: Σ min(e², th²).
    score: f64,
}

impl Hypothesis {
    fn new(
        world: &[Point3<f64>],
        image: &[Point2<f64>],
        k: &Intrinsics,
        pose: Pose,
        th: f64,
    ) -> Hypothesis {
        let e = errors(world, image, k, &pose);
        let inliers = e.iter().filter(|&&x| x <= th).count();
        let score = e
            .iter()
            .map(|&x| if x <= th { x * x } else { th * th })
            .sum::<f64>();
        Hypothesis {
            pose,
            inliers,
            score,
        }
    }

    fn beats(&self, other: &Option<Hypothesis>) -> bool {
        match other {
            None => true,
            Some(o) => self.score < o.score || (self.score == o.score && self.inliers > o.inliers),
        }
    }
}

/// Indices of the points within `th` px of their projection.
fn inlier_set(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    pose: &Pose,
    th: f64,
) -> Vec<usize> {
    errors(world, image, k, pose)
        .iter()
        .enumerate()
        .filter(|(_, &e)| e <= th)
        .map(|(i, _)| i)
        .collect()
}

/// The points and pixels at `idx`.
fn subset(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    idx: &[usize],
) -> (Vec<Point3<f64>>, Vec<Point2<f64>>) {
    (
        idx.iter().map(|&i| world[i]).collect(),
        idx.iter().map(|&i| image[i]).collect(),
    )
}

/// Whether a 4-point sample can determine a pose (no three points collinear).
fn sample_ok(world: &[Point3<f64>], image: &[Point2<f64>]) -> bool {
    let w: Vec<Vector3<f64>> = world.iter().map(|p| p.coords).collect();
    let u: Vec<Vector3<f64>> = image.iter().map(|p| Vector3::new(p.x, p.y, 0.0)).collect();
    let triples = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)];
    let ok = |v: &[Vector3<f64>]| {
        triples
            .iter()
            .all(|&(a, b, c)| triangle_ratio(&v[a], &v[b], &v[c]) > TRIPLE_RATIO)
    };
    ok(&w) && ok(&u)
}

/// LO-RANSAC step: refit on the points within 2, 1.5 and 1 times the threshold
/// (so near-inliers of a rough minimal fit are pulled in), keeping each refit
/// that scores better at the threshold itself.
fn local_optimisation(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    mut h: Hypothesis,
    th: f64,
) -> Hypothesis {
    for factor in [2.0, 1.5, 1.0] {
        let inl = inlier_set(world, image, k, &h.pose, factor * th);
        if inl.len() < 4 {
            continue;
        }
        let (iw, ii) = subset(world, image, &inl);
        if let Some((p, _)) = lm(&iw, &ii, k, &h.pose, LOCAL_LM) {
            let h2 = Hypothesis::new(world, image, k, p, th);
            if h2.beats(&Some(h)) {
                h = h2;
            }
        }
    }
    h
}

/// Samples needed for `CONFIDENCE` with an inlier ratio of `inliers / n`.
fn samples_needed(inliers: usize, n: usize) -> usize {
    let w4 = (inliers as f64 / n as f64).powi(4);
    if w4 >= 1.0 - 1e-12 {
        return 1;
    }
    if w4 <= 0.0 {
        return usize::MAX;
    }
    let needed = ((1.0 - CONFIDENCE).ln() / (1.0 - w4).ln()).ceil();
    if needed.is_finite() && needed < 1e9 {
        needed.max(1.0) as usize
    } else {
        usize::MAX
    }
}

/// RANSAC over minimal subsets (4 points), then refit on the consensus set and refine with LM.
pub fn solve_pnp_ransac(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    opts: &PnpOptions,
) -> Result<PnpSolution, PnpError> {
    validate(world, image, k, 4)?;
    let n = world.len();
    let need = opts.min_inliers.max(4);
    if n < need {
        return Err(PnpError::TooFewPoints { got: n, need });
    }
    let th = opts.inlier_threshold_px;
    let norm: Vec<Vector2<f64>> = image.iter().map(|p| k.normalise(p)).collect();
    let mut rng = SplitMix64(opts.seed);
    let mut best: Option<Hypothesis> = None;
    let mut needed = usize::MAX;
    let mut iterations = 0;
    while iterations < opts.ransac_iterations && iterations < needed {
        iterations += 1;
        let mut idx = [0usize; 4];
        let mut filled = 0;
        while filled < 4 {
            let i = rng.below(n);
            if !idx[..filled].contains(&i) {
                idx[filled] = i;
                filled += 1;
            }
        }
        let (sw, si) = subset(world, image, &idx);
        if !sample_ok(&sw, &si) {
            continue;
        }
        let Some(lay) = Layout::of(&sw) else {
            continue;
        };
        let sn: Vec<Vector2<f64>> = idx.iter().map(|&i| norm[i]).collect();
        for start in starts(&sw, &sn, &lay) {
            let Some((pose, _)) = lm(&sw, &si, k, &start, SAMPLE_LM) else {
                continue;
            };
            let mut h = Hypothesis::new(world, image, k, pose, th);
            // Local optimisation of hypotheses within one inlier of the best.
            if best.is_none_or(|b| h.inliers + 1 >= b.inliers) {
                h = local_optimisation(world, image, k, h, th);
            }
            if !h.beats(&best) {
                continue;
            }
            needed = samples_needed(h.inliers, n);
            best = Some(h);
        }
    }
    let best = match best {
        Some(b) if b.inliers >= need => b,
        other => {
            return Err(PnpError::NoConsensus {
                best_inliers: other.map_or(0, |b| b.inliers),
                need,
            })
        }
    };
    // Refit on the consensus set, from fresh starts and from the best hypothesis.
    let mut inl = inlier_set(world, image, k, &best.pose, th);
    let (iw, ii) = subset(world, image, &inl);
    let mut pose = best_fit(&iw, &ii, k, opts.refine_iterations, Some(best.pose))
        .map_or(best.pose, |(p, _)| p);
    for _ in 0..5 {
        let next = inlier_set(world, image, k, &pose, th);
        if next == inl || next.len() < need {
            break;
        }
        inl = next;
        let (iw, ii) = subset(world, image, &inl);
        match lm(&iw, &ii, k, &pose, opts.refine_iterations) {
            Some((p, _)) => pose = p,
            None => break,
        }
    }
    let inliers = inlier_set(world, image, k, &pose, th);
    if inliers.len() < need {
        return Err(PnpError::NoConsensus {
            best_inliers: inliers.len(),
            need,
        });
    }
    let e = errors(world, image, k, &pose);
    let rmse_px = (inliers.iter().map(|&i| e[i] * e[i]).sum::<f64>() / inliers.len() as f64).sqrt();
    Ok(PnpSolution {
        pose,
        inliers,
        rmse_px,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The 640 × 480, f = 1253 px camera with the principal point at the centre.
    const K: Intrinsics = Intrinsics {
        fx: 1253.0,
        fy: 1253.0,
        cx: 320.0,
        cy: 240.0,
    };
    const DISTANCES: [f64; 4] = [300.0, 1000.0, 2300.0, 3000.0];
    const GLIDE: f64 = 3.0 * std::f64::consts::PI / 180.0;

    fn deg(d: f64) -> f64 {
        d.to_radians()
    }

    /// Fourteen runway keypoints (z = 0) of a 45 m × 3000 m runway whose threshold
    /// is at x = `threshold`: corners, threshold bars, touchdown-zone, aiming-point
    /// and centreline marks. World x along the runway, y to the left, z up.
    fn runway(threshold: f64) -> Vec<Point3<f64>> {
        let end = threshold + 3000.0;
        let xy = [
            (threshold, 22.5),
            (threshold, -22.5),
            (end, 22.5),
            (end, -22.5),
            (threshold + 36.0, 22.05),
            (threshold + 36.0, -22.05),
            (threshold + 150.0, 12.4),
            (threshold + 150.0, -12.4),
            (-30.0, 19.0),
            (-30.0, -19.0),
            (30.0, 9.0),
            (30.0, -9.0),
            (threshold + 60.0, 0.0),
            (threshold + 872.5, 0.0),
        ];
        xy.iter().map(|&(x, y)| Point3::new(x, y, 0.0)).collect()
    }

    /// A camera on the 3° approach at `d` m from the aiming point (the origin),
    /// looking at it, with yaw / pitch / roll offsets (rad).
    fn approach(d: f64, dyaw: f64, dpitch: f64, droll: f64) -> Pose {
        let c = Vector3::new(-d * GLIDE.cos(), 0.0, d * GLIDE.sin());
        pose_looking(c, dyaw, -GLIDE + dpitch, droll)
    }

    /// A camera at `c` with heading `yaw` (from +x, counter-clockwise), pitch (up
    /// positive) and roll (about the optical axis).
    fn pose_looking(c: Vector3<f64>, yaw: f64, pitch: f64, roll: f64) -> Pose {
        let f = Vector3::new(
            pitch.cos() * yaw.cos(),
            pitch.cos() * yaw.sin(),
            pitch.sin(),
        );
        let right0 = Vector3::new(yaw.sin(), -yaw.cos(), 0.0);
        let down0 = f.cross(&right0);
        let right = right0 * roll.cos() + down0 * roll.sin();
        let down = f.cross(&right);
        let rwc = Matrix3::from_columns(&[right, down, f]);
        let r = rwc.transpose();
        Pose {
            rotation: Rotation3::from_matrix_unchecked(r),
            translation: -(r * c),
        }
    }

    /// (yaw, pitch, roll) of a pose's optical axis, the inverse of `pose_looking`.
    fn attitude(p: &Pose) -> (f64, f64, f64) {
        let rwc = p.rotation.inverse().into_inner();
        let (right, f) = (rwc.column(0).into_owned(), rwc.column(2).into_owned());
        let yaw = f.y.atan2(f.x);
        let pitch = f.z.atan2(f.x.hypot(f.y));
        let right0 = Vector3::new(yaw.sin(), -yaw.cos(), 0.0);
        let down0 = f.cross(&right0);
        let roll = right.dot(&down0).atan2(right.dot(&right0));
        (yaw, pitch, roll)
    }

    /// The points visible in the 640 × 480 image and their pixels.
    fn visible(pose: &Pose, pts: &[Point3<f64>]) -> (Vec<Point3<f64>>, Vec<Point2<f64>>) {
        pts.iter()
            .filter_map(|p| {
                let q = pose.project(&K, p)?;
                (q.x >= 0.0 && q.y >= 0.0 && q.x < 640.0 && q.y < 480.0).then_some((*p, q))
            })
            .unzip()
    }

    /// Rotation angle between two rotations, accurate for tiny angles.
    fn rot_err(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
        let d = (a.matrix() - b.matrix()).norm();
        2.0 * (d / (2.0 * 2f64.sqrt())).min(1.0).asin()
    }

    fn gauss(rng: &mut ChaCha8Rng) -> f64 {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    fn add_noise(img: &[Point2<f64>], sigma: f64, rng: &mut ChaCha8Rng) -> Vec<Point2<f64>> {
        img.iter()
            .map(|q| Point2::new(q.x + sigma * gauss(rng), q.y + sigma * gauss(rng)))
            .collect()
    }

    const OFFSETS: [(f64, f64, f64); 3] = [(0.0, 0.0, 0.0), (1.5, -0.7, 2.0), (-2.0, 1.0, -3.0)];

    fn assert_exact(est: &Pose, truth: &Pose, scale: f64, what: &str) {
        let dc = (est.camera_centre() - truth.camera_centre()).norm();
        let dr = rot_err(&est.rotation, &truth.rotation);
        assert!(dc < 1e-6 * scale, "{what}: centre error {dc} m");
        assert!(dr < 1e-8, "{what}: rotation error {dr} rad");
    }

    #[test]
    fn exact_recovery_planar_runway() {
        for threshold in [-300.0, -400.0] {
            for d in DISTANCES {
                for (y, p, r) in OFFSETS {
                    let truth = approach(d, deg(y), deg(p), deg(r));
                    let (w, img) = visible(&truth, &runway(threshold));
                    assert!(w.len() >= 7, "only {} points visible at {d} m", w.len());
                    let what = format!("threshold {threshold}, d {d}, offsets {y} {p} {r}");
                    let est = solve_pnp(&w, &img, &K, 30).expect("solve_pnp");
                    assert_exact(&est, &truth, d, &what);
                    let sol =
                        solve_pnp_ransac(&w, &img, &K, &PnpOptions::default()).expect("ransac");
                    assert_exact(&sol.pose, &truth, d, &what);
                    assert_eq!(sol.inliers, (0..w.len()).collect::<Vec<_>>());
                    assert!(sol.rmse_px < 1e-6, "{what}: rmse {}", sol.rmse_px);
                }
            }
        }
    }

    #[test]
    fn exact_recovery_tilted_plane_and_minimal_planar() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let normal = Vector3::new(0.3, -0.5, 1.0).normalize();
        let u = normal.cross(&Vector3::x()).normalize();
        let v = normal.cross(&u);
        let base = Vector3::new(10.0, -5.0, 3.0);
        let w: Vec<Point3<f64>> = (0..10)
            .map(|_| {
                Point3::from(
                    base + u * rng.random_range(-20.0..20.0) + v * rng.random_range(-20.0..20.0),
                )
            })
            .collect();
        let truth = pose_looking(
            Vector3::new(-120.0, 30.0, 60.0),
            deg(-12.0),
            deg(-25.0),
            deg(5.0),
        );
        let img: Vec<Point2<f64>> = w.iter().map(|p| truth.project(&K, p).unwrap()).collect();
        assert_exact(
            &solve_pnp(&w, &img, &K, 30).unwrap(),
            &truth,
            130.0,
            "tilted plane",
        );
        assert_exact(
            &solve_pnp(&w[..4], &img[..4], &K, 30).unwrap(),
            &truth,
            130.0,
            "4 coplanar points",
        );
    }

    #[test]
    fn exact_recovery_non_planar_box() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for trial in 0..20 {
            let w: Vec<Point3<f64>> = (0..20)
                .map(|_| {
                    Point3::new(
                        rng.random_range(-25.0..25.0),
                        rng.random_range(-25.0..25.0),
                        rng.random_range(0.0..40.0),
                    )
                })
                .collect();
            let c: Vector3<f64> = Vector3::new(
                rng.random_range(-300.0..-150.0),
                rng.random_range(-40.0..40.0),
                rng.random_range(20.0..80.0),
            );
            let yaw = (-c.y).atan2(-c.x) + deg(rng.random_range(-2.0..2.0));
            let pitch = (20.0 - c.z).atan2(c.x.hypot(c.y)) + deg(rng.random_range(-2.0..2.0));
            let truth = pose_looking(c, yaw, pitch, deg(rng.random_range(-10.0..10.0)));
            let img: Vec<Point2<f64>> = w.iter().map(|p| truth.project(&K, p).unwrap()).collect();
            let scale = c.norm();
            assert_exact(
                &solve_pnp(&w, &img, &K, 30).unwrap(),
                &truth,
                scale,
                &format!("box {trial}"),
            );
            assert_exact(
                &solve_pnp(&w[..6], &img[..6], &K, 30).unwrap(),
                &truth,
                scale,
                &format!("box6 {trial}"),
            );
            let sol = solve_pnp_ransac(&w, &img, &K, &PnpOptions::default()).unwrap();
            assert_exact(&sol.pose, &truth, scale, &format!("box ransac {trial}"));
            assert_eq!(sol.inliers.len(), 20);
        }
    }

    /// Sorted absolute values: (median, 95th percentile).
    fn med_p95(mut v: Vec<f64>) -> (f64, f64) {
        v.iter_mut().for_each(|x| *x = x.abs());
        v.sort_by(f64::total_cmp);
        let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
        (q(0.5), q(0.95))
    }

    fn wrap(a: f64) -> f64 {
        (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
    }

    #[test]
    fn noisy_accuracy_table() {
        const TRIALS: usize = 200;
        for (threshold, offsets) in [(-300.0, (1.5, -0.7, 2.0)), (-400.0, (1.5, -0.7, 2.0))] {
            println!("\nPnP accuracy, 1 px Gaussian noise per coordinate, {TRIALS} trials per distance, solve_pnp_ransac defaults");
            println!("runway threshold at x = {threshold} m, 14 keypoints (visible subset), offsets yaw/pitch/roll = {offsets:?} deg");
            println!("|error|: median / 95th percentile");
            println!(
                "{:>6} {:>3} | {:>17} | {:>15} | {:>15} | {:>15} | {:>15} | {:>15} | {:>9}",
                "d (m)",
                "n",
                "along-track (m)",
                "cross-track (m)",
                "height (m)",
                "yaw (deg)",
                "pitch (deg)",
                "roll (deg)",
                "rmse (px)"
            );
            let (oy, op, or) = offsets;
            for d in DISTANCES {
                let truth = approach(d, deg(oy), deg(op), deg(or));
                let (w, img) = visible(&truth, &runway(threshold));
                let c0 = truth.camera_centre();
                let (y0, p0, r0) = attitude(&truth);
                let mut rng = ChaCha8Rng::seed_from_u64(1000 + d as u64);
                let mut cols: [Vec<f64>; 7] = Default::default();
                for _ in 0..TRIALS {
                    let noisy = add_noise(&img, 1.0, &mut rng);
                    let sol = solve_pnp_ransac(&w, &noisy, &K, &PnpOptions::default())
                        .expect("noisy solve");
                    let c = sol.pose.camera_centre();
                    let (y, p, r) = attitude(&sol.pose);
                    let vals = [
                        c.x - c0.x,
                        c.y - c0.y,
                        c.z - c0.z,
                        wrap(y - y0).to_degrees(),
                        wrap(p - p0).to_degrees(),
                        wrap(r - r0).to_degrees(),
                        sol.rmse_px,
                    ];
                    for (col, v) in cols.iter_mut().zip(vals) {
                        col.push(v);
                    }
                }
                let s: Vec<(f64, f64)> = cols.iter().map(|c| med_p95(c.clone())).collect();
                println!(
                    "{:>6.0} {:>3} | {:>7.2} / {:>7.2} | {:>6.2} / {:>6.2} | {:>6.2} / {:>6.2} | {:>6.3} / {:>6.3} | {:>6.3} / {:>6.3} | {:>6.3} / {:>6.3} | {:>4.2}/{:>4.2}",
                    d, w.len(), s[0].0, s[0].1, s[1].0, s[1].1, s[2].0, s[2].1, s[3].0, s[3].1, s[4].0, s[4].1, s[5].0, s[5].1, s[6].0, s[6].1
                );
                // Generous bounds: the errors scale roughly with d² along-track.
                let frac = d / 3000.0;
                assert!(
                    s[0].1 < 400.0 * frac * frac + 2.0,
                    "along-track p95 {} at {d}",
                    s[0].1
                );
                assert!(
                    s[1].1 < 20.0 * frac + 1.0,
                    "cross-track p95 {} at {d}",
                    s[1].1
                );
                assert!(s[2].1 < 30.0 * frac + 1.0, "height p95 {} at {d}", s[2].1);
                assert!(
                    s[3].1 < 1.0 && s[4].1 < 1.0,
                    "yaw/pitch p95 {} {} at {d}",
                    s[3].1,
                    s[4].1
                );
            }
        }
    }

    /// `n` distinct indices below `len`.
    fn pick(rng: &mut ChaCha8Rng, n: usize, len: usize) -> Vec<usize> {
        let mut out = Vec::new();
        while out.len() < n {
            let i = rng.random_range(0..len);
            if !out.contains(&i) {
                out.push(i);
            }
        }
        out.sort();
        out
    }

    #[test]
    fn outliers_rejected() {
        const TRIALS: usize = 50;
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        println!("\nRANSAC, 1 px noise + 3 outliers of 20-300 px, {TRIALS} trials per distance");
        for d in DISTANCES {
            let (mut exact, mut kept_bad) = (0, 0);
            let mut worst_exact: f64 = 0.0;
            let mut worst_other: f64 = 0.0;
            for trial in 0..TRIALS {
                let truth = approach(d, deg(1.0), deg(-0.5), deg(1.5));
                let (w, img) = visible(&truth, &runway(-300.0));
                let n = w.len();
                let mut noisy = add_noise(&img, 1.0, &mut rng);
                let bad = pick(&mut rng, 3, n);
                for &i in &bad {
                    let mag = rng.random_range(20.0..300.0);
                    let ang = rng.random_range(0.0..std::f64::consts::TAU);
                    noisy[i] += Vector2::new(mag * ang.cos(), mag * ang.sin());
                }
                let good: Vec<usize> = (0..n).filter(|i| !bad.contains(i)).collect();
                let sol = solve_pnp_ransac(&w, &noisy, &K, &PnpOptions::default())
                    .unwrap_or_else(|e| panic!("d {d} trial {trial}: {e}"));
                kept_bad += bad.iter().filter(|b| sol.inliers.contains(b)).count();
                let (gw, gi) = subset(&w, &noisy, &good);
                let clean = solve_pnp(&gw, &gi, &K, 30).unwrap();
                let dc = (clean.camera_centre() - sol.pose.camera_centre()).norm() / d;
                if sol.inliers == good {
                    exact += 1;
                    let dr = rot_err(&clean.rotation, &sol.pose.rotation);
                    assert!(
                        dr < 1e-8,
                        "d {d} trial {trial}: {dr} rad from the outlier-free fit"
                    );
                    worst_exact = worst_exact.max(dc);
                } else {
                    worst_other = worst_other.max(dc);
                }
            }
            println!(
                "d {d:>4}: inliers == true inliers in {exact}/{TRIALS}, outliers kept {kept_bad}, \
                 centre vs outlier-free fit / d: {worst_exact:.1e} (same set), {worst_other:.1e} (other)"
            );
            assert!(
                exact >= TRIALS * 9 / 10,
                "d {d}: only {exact} exact inlier sets"
            );
            assert!(kept_bad <= 1, "d {d}: {kept_bad} outliers kept");
            assert!(worst_exact < 1e-6, "d {d}: {worst_exact}");
            assert!(worst_other < 0.05, "d {d}: {worst_other}");
        }
    }

    #[test]
    fn outliers_rejected_non_planar() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for trial in 0..20 {
            let w: Vec<Point3<f64>> = (0..15)
                .map(|_| {
                    let x = rng.random_range(-25.0..25.0);
                    Point3::new(
                        x,
                        rng.random_range(-25.0..25.0),
                        rng.random_range(0.0..40.0),
                    )
                })
                .collect();
            let truth = pose_looking(Vector3::new(-200.0, 10.0, 50.0), deg(-3.0), deg(-8.0), 0.0);
            let img: Vec<Point2<f64>> = w.iter().map(|p| truth.project(&K, p).unwrap()).collect();
            let mut noisy = add_noise(&img, 0.5, &mut rng);
            let bad = pick(&mut rng, 4, w.len());
            for &i in &bad {
                noisy[i] += Vector2::new(
                    rng.random_range(15.0..100.0),
                    rng.random_range(-100.0..100.0),
                );
            }
            let sol = solve_pnp_ransac(&w, &noisy, &K, &PnpOptions::default()).unwrap();
            let good: Vec<usize> = (0..w.len()).filter(|i| !bad.contains(i)).collect();
            assert_eq!(sol.inliers, good, "trial {trial}");
            let dc = (sol.pose.camera_centre() - truth.camera_centre()).norm();
            assert!(dc < 5.0, "trial {trial}: centre off by {dc} m");
        }
    }

    #[test]
    fn exact_recovery_small_and_near_planar_sets() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let truth = approach(1000.0, deg(0.5), deg(0.3), deg(-1.0));
        for relief in [0.0, 0.3, 3.0, 30.0] {
            for n in [4usize, 5, 8] {
                for trial in 0..20 {
                    let w: Vec<Point3<f64>> = (0..n)
                        .map(|_| {
                            let x = rng.random_range(-300.0..1500.0);
                            Point3::new(
                                x,
                                rng.random_range(-25.0..25.0),
                                rng.random_range(0.0..=relief),
                            )
                        })
                        .collect();
                    let img: Vec<Point2<f64>> =
                        w.iter().map(|p| truth.project(&K, p).unwrap()).collect();
                    let what = format!("relief {relief} n {n} trial {trial}");
                    match solve_pnp(&w, &img, &K, 50) {
                        Ok(p) => assert_exact(&p, &truth, 1000.0, &what),
                        Err(e) => panic!("{what}: {e}"),
                    }
                }
            }
        }
        // A gently sloping, crowned runway (a few decimetres off a plane).
        let w: Vec<Point3<f64>> = runway(-300.0)
            .iter()
            .map(|p| Point3::new(p.x, p.y, 2e-4 * p.x - 1e-3 * p.y * p.y))
            .collect();
        for d in DISTANCES {
            let truth = approach(d, deg(1.0), deg(0.0), deg(0.5));
            let (vw, vi) = visible(&truth, &w);
            assert_exact(
                &solve_pnp(&vw, &vi, &K, 30).unwrap(),
                &truth,
                d,
                "crowned runway",
            );
        }
    }

    #[test]
    fn p3p_and_polynomial_roots() {
        let mut roots = real_roots(&poly_mul(
            &poly_mul(&[-1.0, 1.0], &[2.0, 1.0]),
            &poly_mul(&[-0.5, 1.0], &[3.0, 1.0]),
        ));
        roots.sort_by(f64::total_cmp);
        let want = [-3.0, -2.0, 0.5, 1.0];
        assert_eq!(roots.len(), 4);
        for (r, w) in roots.iter().zip(want) {
            assert!((r - w).abs() < 1e-12, "{roots:?}");
        }
        // A double root is found; no real roots for x² + 1.
        let double = real_roots(&poly_mul(&[-2.0, 1.0], &[-2.0, 1.0]));
        assert!(
            !double.is_empty() && double.iter().all(|r| (r - 2.0).abs() < 1e-6),
            "{double:?}"
        );
        assert!(real_roots(&[1.0, 0.0, 1.0]).is_empty());
        assert!(real_roots(&[0.0, 0.0]).is_empty());
        // P3P returns the true pose among its solutions.
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        for trial in 0..50 {
            let truth = pose_looking(
                Vector3::new(-100.0, 5.0, 20.0),
                deg(2.0),
                deg(-6.0),
                deg(3.0),
            );
            let w: Vec<Point3<f64>> = (0..3)
                .map(|_| {
                    Point3::new(
                        rng.random_range(0.0..60.0),
                        rng.random_range(-20.0..20.0),
                        rng.random_range(0.0..10.0),
                    )
                })
                .collect();
            let norm: Vec<Vector2<f64>> = w
                .iter()
                .map(|p| K.normalise(&truth.project(&K, p).unwrap()))
                .collect();
            let sols = p3p([&w[0], &w[1], &w[2]], [&norm[0], &norm[1], &norm[2]]);
            assert!(
                !sols.is_empty() && sols.len() <= 4,
                "trial {trial}: {} solutions",
                sols.len()
            );
            let best = sols
                .iter()
                .map(|s| (s.camera_centre() - truth.camera_centre()).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                best < 1e-6,
                "trial {trial}: nearest P3P solution {best} m off"
            );
        }
    }

    #[test]
    fn all_outliers_no_consensus() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let w = runway(-300.0);
        for _ in 0..5 {
            let img: Vec<Point2<f64>> = w
                .iter()
                .map(|_| Point2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0)))
                .collect();
            match solve_pnp_ransac(&w, &img, &K, &PnpOptions::default()) {
                Err(PnpError::NoConsensus { best_inliers, need }) => {
                    assert_eq!(need, 6);
                    assert!(best_inliers < 6);
                }
                other => panic!("expected NoConsensus, got {other:?}"),
            }
        }
    }

    #[test]
    fn error_cases() {
        let truth = approach(1000.0, 0.0, 0.0, 0.0);
        let (w, img) = visible(&truth, &runway(-300.0));
        let opts = PnpOptions::default();
        // Too few points.
        assert_eq!(
            solve_pnp(&w[..3], &img[..3], &K, 30),
            Err(PnpError::TooFewPoints { got: 3, need: 4 })
        );
        assert_eq!(
            solve_pnp(&[], &[], &K, 30),
            Err(PnpError::TooFewPoints { got: 0, need: 4 })
        );
        assert_eq!(
            solve_pnp_ransac(&w[..3], &img[..3], &K, &opts),
            Err(PnpError::TooFewPoints { got: 3, need: 4 })
        );
        assert_eq!(
            solve_pnp_ransac(&w[..5], &img[..5], &K, &opts),
            Err(PnpError::TooFewPoints { got: 5, need: 6 })
        );
        // Length mismatch.
        assert_eq!(
            solve_pnp(&w, &img[..5], &K, 30),
            Err(PnpError::LengthMismatch)
        );
        assert_eq!(
            solve_pnp_ransac(&w[..6], &img, &K, &opts),
            Err(PnpError::LengthMismatch)
        );
        // NaN / infinity.
        let mut wn = w.clone();
        wn[2].y = f64::NAN;
        assert_eq!(solve_pnp(&wn, &img, &K, 30), Err(PnpError::NonFinite));
        assert_eq!(
            solve_pnp_ransac(&wn, &img, &K, &opts),
            Err(PnpError::NonFinite)
        );
        let mut imn = img.clone();
        imn[0].x = f64::INFINITY;
        assert_eq!(solve_pnp(&w, &imn, &K, 30), Err(PnpError::NonFinite));
        let kn = Intrinsics { fx: f64::NAN, ..K };
        assert_eq!(solve_pnp(&w, &img, &kn, 30), Err(PnpError::NonFinite));
        let kz = Intrinsics { fx: 0.0, ..K };
        assert_eq!(solve_pnp(&w, &img, &kz, 30), Err(PnpError::Degenerate));
        // Collinear (centreline) and coincident points.
        let line: Vec<Point3<f64>> = (0..8)
            .map(|i| Point3::new(-300.0 + 250.0 * i as f64, 0.0, 0.0))
            .collect();
        let limg: Vec<Point2<f64>> = line.iter().map(|p| truth.project(&K, p).unwrap()).collect();
        assert_eq!(solve_pnp(&line, &limg, &K, 30), Err(PnpError::Degenerate));
        assert_eq!(
            solve_pnp_ransac(&line, &limg, &K, &opts),
            Err(PnpError::Degenerate)
        );
        let same = vec![Point3::new(1.0, 2.0, 0.0); 6];
        assert_eq!(
            solve_pnp(&same, &img[..6], &K, 30),
            Err(PnpError::Degenerate)
        );
        // All image points identical: no camera fits.
        let dot = vec![Point2::new(320.0, 240.0); w.len()];
        assert_eq!(solve_pnp(&w, &dot, &K, 30), Err(PnpError::Degenerate));
        assert_eq!(
            solve_pnp_ransac(&w, &dot, &K, &opts),
            Err(PnpError::NoConsensus {
                best_inliers: 0,
                need: 6
            })
        );
        // Zero RANSAC iterations: no hypothesis.
        let zero = PnpOptions {
            ransac_iterations: 0,
            ..PnpOptions::default()
        };
        assert_eq!(
            solve_pnp_ransac(&w, &img, &K, &zero),
            Err(PnpError::NoConsensus {
                best_inliers: 0,
                need: 6
            })
        );
        // refine_pose on bad input.
        assert_eq!(refine_pose(&w, &img[..3], &K, truth, 10).1, f64::INFINITY);
        assert_eq!(refine_pose(&[], &[], &K, truth, 10).1, f64::INFINITY);
        assert_eq!(refine_pose(&wn, &img, &K, truth, 10).1, f64::INFINITY);
    }

    #[test]
    fn determinism() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let truth = approach(2300.0, deg(1.0), deg(0.5), deg(-1.0));
        let (w, img) = visible(&truth, &runway(-300.0));
        let mut noisy = add_noise(&img, 2.0, &mut rng);
        noisy[1] += Vector2::new(80.0, -40.0);
        noisy[7] += Vector2::new(-150.0, 10.0);
        let opts = PnpOptions {
            seed: 42,
            ..PnpOptions::default()
        };
        let a = solve_pnp_ransac(&w, &noisy, &K, &opts).unwrap();
        let b = solve_pnp_ransac(&w, &noisy, &K, &opts).unwrap();
        assert_eq!(a, b);
        let c = solve_pnp_ransac(
            &w,
            &noisy,
            &K,
            &PnpOptions {
                seed: 43,
                ..opts.clone()
            },
        )
        .unwrap();
        for bad in [1, 7] {
            assert!(!a.inliers.contains(&bad) && !c.inliers.contains(&bad));
        }
        assert_eq!(solve_pnp(&w, &noisy, &K, 30), solve_pnp(&w, &noisy, &K, 30));
    }

    /// Heavy noise (5 px on a runway 21 px wide at 3 km) must still give a pose
    /// that fits at least as well as the one refined from the truth.
    #[test]
    fn heavy_noise_still_solves() {
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        for d in DISTANCES {
            for trial in 0..100 {
                let truth = approach(
                    d,
                    deg(rng.random_range(-2.0..2.0)),
                    deg(rng.random_range(-1.0..1.0)),
                    0.0,
                );
                let (w, img) = visible(&truth, &runway(-300.0));
                let noisy = add_noise(&img, 5.0, &mut rng);
                let what = format!("d {d} trial {trial}");
                let p = solve_pnp(&w, &noisy, &K, 30).unwrap_or_else(|e| panic!("{what}: {e}"));
                let (_, rmse) = refine_pose(&w, &noisy, &K, p, 0);
                let (_, rmse_truth) = refine_pose(&w, &noisy, &K, truth, 100);
                assert!(
                    rmse <= rmse_truth * (1.0 + 1e-9),
                    "{what}: {rmse} > {rmse_truth}"
                );
                let opts = PnpOptions {
                    inlier_threshold_px: 15.0,
                    ..PnpOptions::default()
                };
                let sol = solve_pnp_ransac(&w, &noisy, &K, &opts)
                    .unwrap_or_else(|e| panic!("{what}: {e}"));
                assert!(
                    sol.inliers.len() + 3 >= w.len(),
                    "{what}: {} inliers",
                    sol.inliers.len()
                );
            }
        }
    }

    #[test]
    fn refine_and_project() {
        let truth = approach(1000.0, deg(0.5), deg(0.2), deg(1.0));
        let (w, img) = visible(&truth, &runway(-300.0));
        let start = Pose {
            rotation: Rotation3::from_scaled_axis(Vector3::new(0.01, -0.02, 0.005))
                * truth.rotation,
            translation: truth.translation + Vector3::new(5.0, -3.0, 40.0),
        };
        let (p, rmse) = refine_pose(&w, &img, &K, start, 50);
        assert!(rmse < 1e-6, "rmse {rmse}");
        assert_exact(&p, &truth, 1000.0, "refine_pose");
        // Projection: behind the camera is None; the centre is −Rᵀt.
        let behind = Point3::from(truth.camera_centre().coords * 2.0);
        assert_eq!(truth.project(&K, &behind), None);
        let c = truth.camera_centre();
        assert!((c - Point3::new(-1000.0 * GLIDE.cos(), 0.0, 1000.0 * GLIDE.sin())).norm() < 1e-9);
        // The attitude helper inverts pose_looking.
        let (y, pi, r) = attitude(&pose_looking(Vector3::zeros(), 0.3, -0.2, 0.1));
        assert!((y - 0.3).abs() < 1e-12 && (pi + 0.2).abs() < 1e-12 && (r - 0.1).abs() < 1e-12);
    }
}
