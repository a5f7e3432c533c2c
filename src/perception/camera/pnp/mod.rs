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
//! The generic pieces (Gaussian elimination, normal-equation least squares,
//! the Jacobi SVD, SplitMix64) are in `crate::numeric`.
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

mod epnp;
mod layout;
mod orient;
mod p3p;
mod planar;
mod ransac;
mod refine;
mod solve;
mod starts;
#[cfg(test)]
mod tests;

pub use solve::{refine_pose, solve_pnp, solve_pnp_ransac};

use nalgebra::{Matrix3, Point2, Point3, Rotation3, Vector2, Vector3};

use crate::numeric::above;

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
