//! The entry points: a pose from correspondences (closed-form starts and
//! LM), the refinement of a given pose, and RANSAC with a consensus refit.

use nalgebra::{Point2, Point3};

use super::ransac::{self, errors, inlier_set};
use super::refine::{best_fit, lm, validate};
use super::{Intrinsics, PnpError, PnpOptions, PnpSolution, Pose};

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

/// RANSAC over minimal subsets (4 points), then refit on the consensus set and refine with LM.
///
/// Fails with [`PnpError::NoConsensus`] when no pose has `opts.min_inliers` (at least 4) inliers.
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
    let (best, iterations) = ransac::search(world, image, k, opts);
    let best = match best {
        Some(b) if b.inliers >= need => b,
        other => {
            return Err(PnpError::NoConsensus {
                best_inliers: other.map_or(0, |b| b.inliers),
                need,
            })
        }
    };
    let th = opts.inlier_threshold_px;
    let pose = ransac::refit(world, image, k, &best, opts, need);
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
