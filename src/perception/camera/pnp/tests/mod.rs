//! Tests of PnP: shared fixtures (the runway, approach poses, noise), the
//! error cases, determinism and refinement; exact recovery and the noisy
//! and outlier studies are in `exact` and `noisy`.

use super::p3p::{p3p, poly_mul, real_roots};
use super::ransac::subset;
use super::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod exact;
mod noisy;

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

#[test]
fn refine_and_project() {
    let truth = approach(1000.0, deg(0.5), deg(0.2), deg(1.0));
    let (w, img) = visible(&truth, &runway(-300.0));
    let start = Pose {
        rotation: Rotation3::from_scaled_axis(Vector3::new(0.01, -0.02, 0.005)) * truth.rotation,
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
