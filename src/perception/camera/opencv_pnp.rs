//! A cross-check of [`super::pnp`] through OpenCV's `solvePnPRansac` (feature `opencv`).
#![cfg(feature = "opencv")]

use nalgebra::{Point2, Point3, Rotation3, Vector3};
use opencv::calib3d;
use opencv::core::{
    self, Mat, MatTraitConst, Point2d, Point3d, TermCriteria, TermCriteria_Type, Vector,
};

use super::pnp::{Intrinsics, PnpError, PnpOptions, Pose};

/// RANSAC confidence, as in the crate's own solver (99.9 %).
const CONFIDENCE: f64 = 0.999;
/// Rounds of refit-on-inliers / re-select-inliers after RANSAC.
const RESELECT_ROUNDS: usize = 5;
/// Levenberg–Marquardt iterations of each refit (`solvePnPRefineLM`).
const REFINE_ITERATIONS: i32 = 100;

/// OpenCV's `solvePnPRansac` (EPnP on its minimal samples, then a
/// `SOLVEPNP_ITERATIVE` fit on the consensus set), followed by `solvePnPRefineLM`
/// on the inliers, re-selecting them until they stop changing; returns the pose and
/// the inlier indices.
///
/// * Conventions are those of [`super::pnp`]: `x_cam = R x_world + t`, OpenCV's
///   camera frame, no distortion. The rotation comes from OpenCV's Rodrigues vector.
/// * OpenCV's own fit on its consensus set now and then lands in a wrong local
///   minimum (the camera on the ground plane), so the refinement also starts from
///   `SOLVEPNP_IPPE` (coplanar points only) and `SOLVEPNP_SQPNP` on that set; the
///   refined pose with the most inliers, then the least squared error, wins.
/// * The inliers (ascending) are the points whose reprojection error under the
///   returned pose is at most `reprojection_px`, as in [`super::pnp::PnpSolution`].
/// * At least [`PnpOptions::default`]`().min_inliers` (6) correspondences and
///   inliers are required, as for the crate's solver with default options.
/// * Deterministic: OpenCV's default RNG is reseeded (`cv::setRNGSeed(0)`) first.
///
/// Errors: [`PnpError::LengthMismatch`], [`PnpError::TooFewPoints`],
/// [`PnpError::NonFinite`] (points, intrinsics or threshold), [`PnpError::Degenerate`]
/// (non-positive focal length), and [`PnpError::NoConsensus`] when OpenCV finds no
/// pose, fails (its error is not kept), or leaves too few inliers.
pub fn solve_pnp_ransac_opencv(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    reprojection_px: f64,
    iterations: usize,
) -> Result<(Pose, Vec<usize>), PnpError> {
    if world.len() != image.len() {
        return Err(PnpError::LengthMismatch);
    }
    let need = PnpOptions::default().min_inliers.max(4);
    if world.len() < need {
        return Err(PnpError::TooFewPoints {
            got: world.len(),
            need,
        });
    }
    let finite = world.iter().all(|p| p.iter().all(|v| v.is_finite()))
        && image.iter().all(|p| p.iter().all(|v| v.is_finite()))
        && [k.fx, k.fy, k.cx, k.cy, reprojection_px]
            .iter()
            .all(|v| v.is_finite());
    if !finite {
        return Err(PnpError::NonFinite);
    }
    if !(k.fx > 0.0 && k.fy > 0.0) {
        return Err(PnpError::Degenerate);
    }
    let no_consensus = |best_inliers| PnpError::NoConsensus { best_inliers, need };
    if reprojection_px <= 0.0 {
        return Err(no_consensus(0));
    }
    let fit = Fit::new(world, image, k, reprojection_px).map_err(|_| no_consensus(0))?;
    match fit.solve(iterations) {
        Ok(Ok((pose, inliers))) if inliers.len() >= need => Ok((pose, inliers)),
        Ok(Ok((_, inliers))) => Err(no_consensus(inliers.len())),
        Ok(Err(best_inliers)) => Err(no_consensus(best_inliers)),
        Err(_) => Err(no_consensus(0)),
    }
}

/// One problem: the correspondences, intrinsics and threshold, with the camera
/// matrix, (no) distortion and LM stopping rule of the OpenCV calls.
struct Fit<'a> {
    world: &'a [Point3<f64>],
    image: &'a [Point2<f64>],
    k: &'a Intrinsics,
    threshold: f64,
    camera: Mat,
    no_distortion: Mat,
    criteria: TermCriteria,
}

impl<'a> Fit<'a> {
    fn new(
        world: &'a [Point3<f64>],
        image: &'a [Point2<f64>],
        k: &'a Intrinsics,
        threshold: f64,
    ) -> opencv::Result<Fit<'a>> {
        Ok(Fit {
            world,
            image,
            k,
            threshold,
            camera: Mat::from_slice_2d(&[[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]])?,
            no_distortion: Mat::default(),
            criteria: TermCriteria::new(
                TermCriteria_Type::COUNT as i32 | TermCriteria_Type::EPS as i32,
                REFINE_ITERATIONS,
                f64::EPSILON,
            )?,
        })
    }

    /// RANSAC, then the refinements; `Ok(Err(n))` when RANSAC found no pose
    /// (with `n` inliers reported).
    fn solve(&self, iterations: usize) -> opencv::Result<Result<(Pose, Vec<usize>), usize>> {
        core::set_rng_seed(0)?;
        let all: Vec<usize> = (0..self.world.len()).collect();
        let (object, pixels) = self.points(&all);
        let mut rvec = Mat::default();
        let mut tvec = Mat::default();
        let mut consensus = Vector::<i32>::new();
        let found = calib3d::solve_pnp_ransac(
            &object,
            &pixels,
            &self.camera,
            &self.no_distortion,
            &mut rvec,
            &mut tvec,
            false,
            i32::try_from(iterations.max(1)).unwrap_or(i32::MAX),
            self.threshold as f32,
            CONFIDENCE,
            &mut consensus,
            calib3d::SOLVEPNP_ITERATIVE,
        )?;
        let mut consensus: Vec<usize> = consensus
            .iter()
            .filter_map(|i| usize::try_from(i).ok())
            .collect();
        consensus.sort_unstable();
        consensus.dedup();
        if !found || rvec.total() != 3 || tvec.total() != 3 || consensus.len() < 4 {
            return Ok(Err(consensus.len()));
        }
        let mut starts = vec![(rvec, tvec)];
        let (object, pixels) = self.points(&consensus);
        for method in [calib3d::SOLVEPNP_IPPE, calib3d::SOLVEPNP_SQPNP] {
            let (mut r, mut t) = (Mat::default(), Mat::default());
            let solved = calib3d::solve_pnp(
                &object,
                &pixels,
                &self.camera,
                &self.no_distortion,
                &mut r,
                &mut t,
                false,
                method,
            );
            if matches!(solved, Ok(true)) && r.total() == 3 && t.total() == 3 {
                starts.push((r, t));
            }
        }
        let mut best: Option<(Pose, Vec<usize>, f64)> = None;
        for (mut r, mut t) in starts {
            let Ok((pose, inliers)) = self.refine(consensus.clone(), &mut r, &mut t) else {
                continue;
            };
            let finite = pose
                .rotation
                .matrix()
                .iter()
                .chain(pose.translation.iter())
                .all(|v| v.is_finite());
            if !finite {
                continue;
            }
            let sse: f64 = inliers
                .iter()
                .filter_map(|&i| {
                    let q = pose.project(self.k, &self.world[i])?;
                    Some((q - self.image[i]).norm_squared())
                })
                .sum();
            let better = best.as_ref().is_none_or(|(_, bi, bs)| {
                inliers.len() > bi.len() || (inliers.len() == bi.len() && sse < *bs)
            });
            if better {
                best = Some((pose, inliers, sse));
            }
        }
        Ok(best.map(|(pose, inliers, _)| (pose, inliers)).ok_or(0))
    }

    /// `solvePnPRefineLM` on `inliers` from `rvec`, `tvec` (updated in place), then
    /// re-selecting the inliers of the refined pose, until they stop changing.
    fn refine(
        &self,
        mut inliers: Vec<usize>,
        rvec: &mut Mat,
        tvec: &mut Mat,
    ) -> opencv::Result<(Pose, Vec<usize>)> {
        for _ in 0..RESELECT_ROUNDS {
            if inliers.len() < 4 {
                break;
            }
            let (object, pixels) = self.points(&inliers);
            calib3d::solve_pnp_refine_lm(
                &object,
                &pixels,
                &self.camera,
                &self.no_distortion,
                rvec,
                tvec,
                self.criteria,
            )?;
            let next = self.inliers(&pose_of(rvec, tvec)?);
            if next == inliers {
                break;
            }
            inliers = next;
        }
        let pose = pose_of(rvec, tvec)?;
        let inliers = self.inliers(&pose);
        Ok((pose, inliers))
    }

    /// The correspondences `idx` as OpenCV point vectors.
    fn points(&self, idx: &[usize]) -> (Vector<Point3d>, Vector<Point2d>) {
        let object = idx
            .iter()
            .map(|&i| Point3d::new(self.world[i].x, self.world[i].y, self.world[i].z))
            .collect();
        let pixels = idx
            .iter()
            .map(|&i| Point2d::new(self.image[i].x, self.image[i].y))
            .collect();
        (object, pixels)
    }

    /// Indices (ascending) of the points that project within the threshold of their pixels.
    fn inliers(&self, pose: &Pose) -> Vec<usize> {
        (0..self.world.len())
            .filter(|&i| {
                pose.project(self.k, &self.world[i])
                    .is_some_and(|q| (q - self.image[i]).norm() <= self.threshold)
            })
            .collect()
    }
}

/// The pose of OpenCV's Rodrigues rotation vector and translation (3 × 1, `f64`).
fn pose_of(rvec: &Mat, tvec: &Mat) -> opencv::Result<Pose> {
    let v = |m: &Mat| -> opencv::Result<Vector3<f64>> {
        Ok(Vector3::new(
            *m.at::<f64>(0)?,
            *m.at::<f64>(1)?,
            *m.at::<f64>(2)?,
        ))
    };
    Ok(Pose {
        rotation: Rotation3::from_scaled_axis(v(rvec)?),
        translation: v(tvec)?,
    })
}

#[cfg(test)]
mod tests {
    use super::super::pnp::solve_pnp_ransac;
    use super::*;
    use nalgebra::Matrix3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const K: Intrinsics = Intrinsics {
        fx: 1253.0,
        fy: 1253.0,
        cx: 320.0,
        cy: 240.0,
    };

    /// The 14 runway keypoints of the scene (z = 0, x along the runway, y left).
    fn runway() -> Vec<Point3<f64>> {
        super::super::keypoints()
            .iter()
            .map(|k| k.position)
            .collect()
    }

    /// A camera at (−`range`, 0, `height`) looking along +x, pitched down by `pitch` rad.
    fn camera(range: f64, height: f64, pitch: f64) -> Pose {
        let forward = Vector3::new(pitch.cos(), 0.0, -pitch.sin());
        let right = Vector3::new(0.0, -1.0, 0.0);
        let down = forward.cross(&right);
        let r = Matrix3::from_rows(&[right.transpose(), down.transpose(), forward.transpose()]);
        let centre = Vector3::new(-range, 0.0, height);
        Pose {
            rotation: Rotation3::from_matrix_unchecked(r),
            translation: -(r * centre),
        }
    }

    fn truth() -> Pose {
        camera(2000.0, 100.0, 3f64.to_radians())
    }

    fn pixels(pose: &Pose, world: &[Point3<f64>]) -> Vec<Point2<f64>> {
        world
            .iter()
            .map(|p| pose.project(&K, p).expect("in front"))
            .collect()
    }

    fn gauss(rng: &mut ChaCha8Rng) -> f64 {
        let u: f64 = 1.0 - rng.random::<f64>();
        let v: f64 = rng.random::<f64>();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// Relative pose difference: ‖ΔR‖_F and ‖Δt‖ / ‖t‖.
    fn rel_err(a: &Pose, b: &Pose) -> (f64, f64) {
        (
            (a.rotation.matrix() - b.rotation.matrix()).norm(),
            (a.translation - b.translation).norm() / b.translation.norm(),
        )
    }

    #[test]
    fn noise_free_points_give_the_true_pose() {
        let (world, truth) = (runway(), truth());
        let image = pixels(&truth, &world);
        let (pose, inliers) = solve_pnp_ransac_opencv(&world, &image, &K, 2.0, 500).unwrap();
        let (dr, dt) = rel_err(&pose, &truth);
        assert!(dr < 1e-6 && dt < 1e-6, "ΔR {dr:e}, Δt/t {dt:e}");
        assert_eq!(inliers, (0..14).collect::<Vec<_>>());
    }

    #[test]
    fn outliers_are_rejected() {
        let (world, truth) = (runway(), truth());
        let mut image = pixels(&truth, &world);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        // 30 % of 14: four points moved 20–100 px in random directions.
        let bad = [1usize, 5, 9, 13];
        for &i in &bad {
            let (d, a) = (
                rng.random_range(20.0..100.0),
                rng.random_range(0.0..std::f64::consts::TAU),
            );
            image[i] += nalgebra::Vector2::new(d * a.cos(), d * a.sin());
        }
        let (pose, inliers) = solve_pnp_ransac_opencv(&world, &image, &K, 2.0, 500).unwrap();
        let good: Vec<usize> = (0..14).filter(|i| !bad.contains(i)).collect();
        assert_eq!(inliers, good);
        let (dr, dt) = rel_err(&pose, &truth);
        assert!(dr < 1e-6 && dt < 1e-6, "ΔR {dr:e}, Δt/t {dt:e}");
    }

    #[test]
    fn agrees_with_the_crate_solver_on_noisy_points() {
        // σ = 0.5 px. Where both pick the same inliers both are the least-squares pose
        // on them; elsewhere OpenCV's consensus misses a good point (crate: more inliers).
        let (world, truth) = (runway(), truth());
        let clean = pixels(&truth, &world);
        let opts = PnpOptions {
            inlier_threshold_px: 2.0,
            ..PnpOptions::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut same = 0;
        for _ in 0..20 {
            let image: Vec<Point2<f64>> = clean
                .iter()
                .map(|q| Point2::new(q.x + 0.5 * gauss(&mut rng), q.y + 0.5 * gauss(&mut rng)))
                .collect();
            let (pose, inliers) = solve_pnp_ransac_opencv(&world, &image, &K, 2.0, 500).unwrap();
            let ours = solve_pnp_ransac(&world, &image, &K, &opts).unwrap();
            if inliers == ours.inliers {
                same += 1;
                let d = (pose.camera_centre() - ours.pose.camera_centre()).norm();
                assert!(d < 1e-3, "camera centres differ by {d} m");
            } else {
                assert!(ours.inliers.len() >= inliers.len());
            }
        }
        assert!(same >= 18, "same inliers in {same} of 20 trials");
    }

    #[test]
    fn repeats_exactly() {
        let (world, truth) = (runway(), truth());
        let mut image = pixels(&truth, &world);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for q in image.iter_mut() {
            *q += nalgebra::Vector2::new(0.5 * gauss(&mut rng), 0.5 * gauss(&mut rng));
        }
        image[4].x += 60.0;
        let a = solve_pnp_ransac_opencv(&world, &image, &K, 2.0, 500).unwrap();
        let b = solve_pnp_ransac_opencv(&world, &image, &K, 2.0, 500).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn rotation_matches_opencv_rodrigues() {
        let rvec = Mat::from_slice_2d(&[[0.3], [-1.2], [2.0]]).unwrap();
        let mut m = Mat::default();
        calib3d::rodrigues(&rvec, &mut m, &mut core::no_array()).unwrap();
        let pose = pose_of(&rvec, &Mat::from_slice_2d(&[[0.0], [0.0], [0.0]]).unwrap()).unwrap();
        for r in 0..3 {
            for c in 0..3 {
                let cv = *m.at_2d::<f64>(r as i32, c as i32).unwrap();
                assert!((cv - pose.rotation[(r, c)]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn bad_input_is_rejected() {
        let (world, truth) = (runway(), truth());
        let image = pixels(&truth, &world);
        let solve = |w: &[Point3<f64>], i: &[Point2<f64>], k: &Intrinsics, th: f64| {
            solve_pnp_ransac_opencv(w, i, k, th, 100)
        };
        assert_eq!(
            solve(&world, &image[..13], &K, 2.0),
            Err(PnpError::LengthMismatch)
        );
        assert_eq!(
            solve(&world[..5], &image[..5], &K, 2.0),
            Err(PnpError::TooFewPoints { got: 5, need: 6 })
        );
        let mut nan = image.clone();
        nan[2].y = f64::NAN;
        assert_eq!(solve(&world, &nan, &K, 2.0), Err(PnpError::NonFinite));
        assert_eq!(
            solve(&world, &image, &K, f64::INFINITY),
            Err(PnpError::NonFinite)
        );
        let flat = Intrinsics { fx: 0.0, ..K };
        assert_eq!(solve(&world, &image, &flat, 2.0), Err(PnpError::Degenerate));
        // Pixels scattered at random fit no pose with 6 inliers.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let noise: Vec<Point2<f64>> = (0..14)
            .map(|_| Point2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0)))
            .collect();
        assert!(matches!(
            solve(&world, &noise, &K, 0.5),
            Err(PnpError::NoConsensus { .. })
        ));
    }
}
