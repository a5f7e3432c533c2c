//! Exact recovery from noise-free correspondences: planar runways, tilted
//! planes, boxes, small and near-planar sets, and P3P.

use super::*;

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
                let sol = solve_pnp_ransac(&w, &img, &K, &PnpOptions::default()).expect("ransac");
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
