//! The two network engines: the built-in one (always) and ONNX Runtime (feature
//! `onnxruntime`, with `ORT_DYLIB_PATH` set to the pip wheel's library) give
//! the same heatmaps on rendered views, so the observer does not depend on
//! the engine.

use versa::perception::camera::network::{Engine, KeypointNets};
#[cfg(any(feature = "onnxruntime", feature = "opencv"))]
use versa::perception::camera::RunwayCamera;

/// Rendered inputs of both networks at a few states and environments.
#[cfg(feature = "onnxruntime")]
fn inputs() -> Vec<(Vec<f32>, Vec<f32>)> {
    use versa::perception::camera::keypoint::{crop, crop_origin, locator_input};
    let nets = KeypointNets::load(Engine::Builtin, None).unwrap();
    let cam = RunwayCamera::with_defaults(nets);
    [
        ([-2500.0, 2.0, 94.0, 0.01, -0.05], [1.0, 0.0]),
        ([-2000.0, -6.0, 70.0, -0.08, -0.03], [0.3, 0.5]),
        ([-2900.0, 8.0, 130.0, 0.15, -0.09], [1.2, -0.1]),
    ]
    .iter()
    .map(|(x, e)| {
        let pix = cam.view(x, e);
        let det = cam.detect(&pix).unwrap();
        (
            locator_input(&pix).to_f32(),
            crop(&pix, crop_origin(det.centre.0)).to_f32(),
        )
    })
    .collect()
}

#[cfg(not(feature = "onnxruntime"))]
#[test]
fn without_the_feature_onnxruntime_is_a_clear_error() {
    let e = KeypointNets::load(Engine::OnnxRuntime, None).unwrap_err();
    assert!(e.0.contains("--features onnxruntime"), "{}", e.0);
}

#[cfg(feature = "onnxruntime")]
#[test]
fn builtin_and_onnxruntime_agree_on_both_networks() {
    let t = KeypointNets::load(Engine::Builtin, None).unwrap();
    let o = KeypointNets::load(Engine::OnnxRuntime, None)
        .expect("ONNX Runtime loads (set ORT_DYLIB_PATH to the pip wheel's libonnxruntime.so)");
    let mut worst: f32 = 0.0;
    for (l, d) in inputs() {
        for (a, b) in [
            (t.locator.run(&l).unwrap(), o.locator.run(&l).unwrap()),
            (t.detector.run(&d).unwrap(), o.detector.run(&d).unwrap()),
        ] {
            assert_eq!(a.len(), b.len());
            let scale = a.iter().fold(0f32, |m, v| m.max(v.abs())).max(1.0);
            for (x, y) in a.iter().zip(&b) {
                worst = worst.max((x - y).abs() / scale);
            }
        }
    }
    eprintln!("builtin vs onnxruntime: max |diff| / max |logit| = {worst:.2e}");
    assert!(worst < 1e-4, "engines disagree: {worst}");
}

#[cfg(feature = "onnxruntime")]
#[test]
fn the_observer_gives_the_same_pose_on_either_engine() {
    use versa::contracts::Observer;
    let make = |engine| {
        let nets = KeypointNets::load(engine, None).unwrap();
        RunwayCamera::with_defaults(nets)
    };
    let (t, o) = (make(Engine::Builtin), make(Engine::OnnxRuntime));
    for x in [
        [-2600.0, 1.0, 100.0, 0.02, -0.05, 10.0],
        [-2000.0, -4.0, 72.0, -0.05, -0.05, 10.0],
    ] {
        let (mut a, mut b) = ([0.0; 5], [0.0; 5]);
        t.estimate(&x, &[1.0, 0.0], &mut a).unwrap();
        o.estimate(&x, &[1.0, 0.0], &mut b).unwrap();
        for k in 0..5 {
            let tol = if k == 0 { 0.5 } else { 0.05 };
            assert!(
                (a[k] - b[k]).abs() < tol,
                "state {k}: builtin {} vs onnxruntime {}",
                a[k],
                b[k]
            );
        }
    }
}

#[cfg(feature = "opencv")]
#[test]
fn opencv_and_the_own_pnp_agree_on_detected_keypoints() {
    use versa::perception::camera::opencv_pnp::solve_pnp_ransac_opencv;
    use versa::perception::camera::pnp::{solve_pnp_ransac, PnpOptions};
    use versa::perception::camera::{intrinsics, keypoints, PinholeCamera};
    let nets = KeypointNets::load(Engine::Builtin, None).unwrap();
    let cam = RunwayCamera::with_defaults(nets);
    let k = intrinsics(&PinholeCamera::default());
    let kps = keypoints();
    let mut compared = 0;
    for x in [-2800.0, -2400.0, -2000.0] {
        let state = [
            x,
            2.0,
            120.0 - (x + 3000.0) * 3f64.to_radians().tan(),
            0.01,
            -0.052,
        ];
        let det = cam.detect(&cam.view(&state, &[1.0, 0.0])).unwrap();
        let world: Vec<_> = det.used.iter().map(|&i| kps[i].position).collect();
        let image: Vec<_> = det.used.iter().map(|&i| det.keypoints[i].0).collect();
        let own = solve_pnp_ransac(&world, &image, &k, &PnpOptions::default()).unwrap();
        let (cv, inliers) = solve_pnp_ransac_opencv(&world, &image, &k, 4.0, 200).unwrap();
        let d = (own.pose.camera_centre() - cv.camera_centre()).norm();
        let range = (state[0] + 710.2).abs();
        eprintln!(
            "x = {x}: own {} inliers, OpenCV {}, camera centres {d:.1e} m apart",
            own.inliers.len(),
            inliers.len()
        );
        assert!(
            d < 0.01 * range,
            "PnP solutions differ by {d} m at {range} m"
        );
        compared += 1;
    }
    assert_eq!(compared, 3);
}
