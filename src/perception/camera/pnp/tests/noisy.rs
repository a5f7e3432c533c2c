//! Noise and outliers: the accuracy table, outlier rejection, heavy noise.

use super::*;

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
                let sol =
                    solve_pnp_ransac(&w, &noisy, &K, &PnpOptions::default()).expect("noisy solve");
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
            let sol =
                solve_pnp_ransac(&w, &noisy, &K, &opts).unwrap_or_else(|e| panic!("{what}: {e}"));
            assert!(
                sol.inliers.len() + 3 >= w.len(),
                "{what}: {} inliers",
                sol.inliers.len()
            );
        }
    }
}
