//! Quantile regression: agreement with an LP solver (microlp), degenerate
//! input, the quantile property and the preprocessed path.

use super::*;
use std::time::Instant;

#[test]
fn quantile_matches_microlp_on_random_problems() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let taus = [0.1, 0.25, 0.5, 0.75, 0.9];
    let mut worst: f64 = 0.0;
    for case in 0..24 {
        let n = rng.random_range(30..=80);
        let p = rng.random_range(1..=4);
        let intercept = case % 3 != 0;
        let heavy = case % 2 == 0;
        let tau = taus[case % taus.len()];
        let (x, y) = make_problem(&mut rng, n, p, intercept, heavy);
        let b = quantile_regression(&x, p, &y, tau).unwrap();
        let mine = pinball_loss(&x, p, &y, tau, &b);
        let (lp_obj, lp_b) = microlp_quantile(&x, p, &y, tau);
        let lp_pin = pinball_loss(&x, p, &y, tau, &lp_b);
        let rel = rel_diff(mine, lp_pin);
        worst = worst.max(rel);
        assert!(
            rel <= 1e-6,
            "case {case} (n={n}, p={p}, tau={tau}): mine {mine}, microlp {lp_pin} (obj {lp_obj})"
        );
        assert!(rel_diff(lp_obj, lp_pin) <= 1e-6);
    }
    eprintln!("worst relative objective difference vs microlp: {worst:e}");
}

#[test]
fn quantile_degenerate_inputs_match_microlp() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    // Zero column, collinear column, every row twice, ties in y.
    let n = 40;
    let p = 4;
    let mut x = vec![0.0; n * p];
    let mut y = vec![0.0; n];
    for i in 0..n {
        let v: f64 = rng.random_range(-1.0..1.0);
        x[i * p] = 1.0;
        x[i * p + 1] = v;
        x[i * p + 2] = 0.0;
        x[i * p + 3] = 2.0 * v;
        y[i] = (3.0 * v + normal(&mut rng)).round();
    }
    for i in (0..n).step_by(2) {
        let (a, b) = x.split_at_mut((i + 1) * p);
        b[..p].copy_from_slice(&a[i * p..]);
        y[i + 1] = y[i];
    }
    for &tau in &[0.2, 0.5, 0.8] {
        let b = quantile_regression(&x, p, &y, tau).unwrap();
        assert_eq!(b[2], 0.0);
        let mine = pinball_loss(&x, p, &y, tau, &b);
        let (_, lp_b) = microlp_quantile(&x, p, &y, tau);
        let lp_pin = pinball_loss(&x, p, &y, tau, &lp_b);
        assert!(
            rel_diff(mine, lp_pin) <= 1e-6,
            "tau {tau}: {mine} vs {lp_pin}"
        );
    }
    // Constant target.
    let b = quantile_regression(&x, p, &[2.5; 40], 0.3).unwrap();
    assert!(pinball_loss(&x, p, &[2.5; 40], 0.3, &b) < 1e-12, "{b:?}");
    // Exact linear fit: objective 0.
    let yl: Vec<f64> = (0..n).map(|i| 1.0 - 4.0 * x[i * p + 1]).collect();
    let b = quantile_regression(&x, p, &yl, 0.7).unwrap();
    assert!(pinball_loss(&x, p, &yl, 0.7, &b) < 1e-12, "{b:?}");
    // Zero target; all-zero design.
    assert_eq!(
        quantile_regression(&x, p, &[0.0; 40], 0.5).unwrap(),
        vec![0.0; 4]
    );
    let b = quantile_regression(&[0.0; 6], 2, &[1.0, 2.0, 3.0], 0.5).unwrap();
    assert_eq!(b, vec![0.0, 0.0]);
    // n == p: interpolation.
    let xs = [1.0, 0.0, 1.0, 1.0];
    let b = quantile_regression(&xs, 2, &[3.0, 5.0], 0.4).unwrap();
    assert!(
        (b[0] - 3.0).abs() < 1e-12 && (b[1] - 2.0).abs() < 1e-12,
        "{b:?}"
    );
}

#[test]
fn extreme_magnitudes() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let n = 60;
    let p = 3;
    // Columns ~1, ~1e-305 (subnormal-adjacent) and ~1e250; target ~1e6.
    let truth = [2.0, 3.0e300, -4.0e-250];
    let mut x = vec![0.0; n * p];
    let mut y = vec![0.0; n];
    for i in 0..n {
        x[i * p] = 1.0;
        x[i * p + 1] = 1e-305 * rng.random_range(-1.0..1.0);
        x[i * p + 2] = 1e250 * rng.random_range(-1.0..1.0);
        y[i] = (0..p).map(|j| x[i * p + j] * truth[j]).sum();
    }
    let b = least_squares(&x, p, &y).unwrap();
    for j in 0..p {
        assert!(
            (b[j] / truth[j] - 1.0).abs() < 1e-9,
            "ls {j}: {} vs {}",
            b[j],
            truth[j]
        );
    }
    let b = quantile_regression(&x, p, &y, 0.3).unwrap();
    for j in 0..p {
        assert!(
            (b[j] / truth[j] - 1.0).abs() < 1e-9,
            "qr {j}: {} vs {}",
            b[j],
            truth[j]
        );
    }
    // A subnormal column and a tiny target.
    let xs: Vec<f64> = (0..n)
        .flat_map(|i| [1.0, 1e-310 * (i as f64 + 1.0)])
        .collect();
    let yt: Vec<f64> = (0..n).map(|i| 5e-301 + 2e10 * xs[2 * i + 1]).collect();
    for b in [
        least_squares(&xs, 2, &yt).unwrap(),
        quantile_regression(&xs, 2, &yt, 0.5).unwrap(),
    ] {
        assert!((b[0] / 5e-301 - 1.0).abs() < 1e-6, "{b:?}");
        assert!((b[1] / 2e10 - 1.0).abs() < 1e-6, "{b:?}");
    }
    // A huge target (sums of squares of it would overflow).
    let xh: Vec<f64> = (0..n).flat_map(|i| [1.0, (i % 5) as f64]).collect();
    let yh: Vec<f64> = (0..n).map(|i| 1e300 * (1.0 + (i % 7) as f64)).collect();
    for tau in [0.2, 0.5] {
        let b = quantile_regression(&xh, 2, &yh, tau).unwrap();
        let (_, lp_b) = microlp_quantile(
            &xh,
            2,
            &yh.iter().map(|v| v / 1e300).collect::<Vec<_>>(),
            tau,
        );
        let lp = 1e300
            * pinball_loss(
                &xh,
                2,
                &yh.iter().map(|v| v / 1e300).collect::<Vec<_>>(),
                tau,
                &lp_b,
            );
        assert!(
            rel_diff(pinball_loss(&xh, 2, &yh, tau, &b), lp) < 1e-9,
            "{b:?}"
        );
    }
    let b = least_squares(&xh, 2, &yh).unwrap();
    assert!(b.iter().all(|v| v.is_finite()), "{b:?}");
}

#[test]
fn quantile_property_on_large_heteroscedastic_sample() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n = 5000;
    let p = 3;
    let mut x = vec![0.0; n * p];
    let mut y = vec![0.0; n];
    for i in 0..n {
        let u: f64 = rng.random_range(0.0..1.0);
        let v: f64 = rng.random_range(-1.0..1.0);
        x[i * p] = 1.0;
        x[i * p + 1] = u;
        x[i * p + 2] = v;
        y[i] = 1.0 + 2.0 * u - v + (0.2 + 2.0 * u) * normal(&mut rng);
    }
    for &tau in &[0.1, 0.5, 0.9, 0.95] {
        let (b, stats) = quantile_impl(&x, p, &y, tau, true).unwrap();
        let below = (0..n)
            .filter(|&i| {
                let f: f64 = (0..p).map(|j| x[i * p + j] * b[j]).sum();
                y[i] - f < 0.0
            })
            .count();
        let frac = below as f64 / n as f64;
        eprintln!("tau {tau}: fraction below {frac}, {stats:?}");
        assert!((frac - tau).abs() <= 0.01, "tau {tau}: fraction {frac}");
        // Optimality: #(r < 0) <= n tau <= n - #(r > 0), up to round-off
        // in the residuals that are zero at the optimum.
        let (mut neg, mut pos) = (0usize, 0usize);
        for i in 0..n {
            let f: f64 = (0..p).map(|j| x[i * p + j] * b[j]).sum();
            let res = y[i] - f;
            if res < -1e-9 {
                neg += 1;
            } else if res > 1e-9 {
                pos += 1;
            }
        }
        let nt = n as f64 * tau;
        assert!(
            neg as f64 <= nt + 1e-9 && nt <= (n - pos) as f64 + 1e-9,
            "tau {tau}: {neg} below, {pos} above"
        );
    }
}

#[test]
fn preprocessing_agrees_with_direct_solve() {
    let (x, p, y) = timing_problem(20_000, false);
    for &tau in &[0.05, 0.5, 0.9] {
        let (bp, sp) = quantile_impl(&x, p, &y, tau, true).unwrap();
        let (bd, sd) = quantile_impl(&x, p, &y, tau, false).unwrap();
        assert!(sp.preprocessed && !sd.preprocessed);
        let (fp, fd) = (
            pinball_loss(&x, p, &y, tau, &bp),
            pinball_loss(&x, p, &y, tau, &bd),
        );
        assert!(rel_diff(fp, fd) <= 1e-9, "tau {tau}: {fp} vs {fd}");
    }
}

#[test]
fn median_with_intercept_only() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for &n in &[1usize, 2, 7, 10, 101, 250] {
        let y: Vec<f64> = (0..n).map(|_| student_t2(&mut rng) * 3.0 + 1.0).collect();
        let x = vec![1.0; n];
        let b = quantile_regression(&x, 1, &y, 0.5).unwrap();
        let mut sorted = y.clone();
        sorted.sort_by(f64::total_cmp);
        let tol = 1e-9 * sorted[n - 1].abs().max(1.0);
        if n % 2 == 1 {
            assert!(
                (b[0] - sorted[n / 2]).abs() <= tol,
                "n={n}: {} vs {}",
                b[0],
                sorted[n / 2]
            );
        } else {
            let (lo, hi) = (sorted[n / 2 - 1], sorted[n / 2]);
            assert!(
                b[0] >= lo - tol && b[0] <= hi + tol,
                "n={n}: {} not in [{lo}, {hi}]",
                b[0]
            );
        }
    }
    // A scaled intercept column gives the same fitted median.
    let y = [5.0, -1.0, 3.0, 10.0, 2.0];
    let b = quantile_regression(&[2.0; 5], 1, &y, 0.5).unwrap();
    assert!((2.0 * b[0] - 3.0).abs() < 1e-12, "{b:?}");
}

/// Quadratic basis over 5 inputs (21 columns) or the linear one (6 columns).
fn timing_problem(n: usize, quadratic: bool) -> (Vec<f64>, usize, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let p = if quadratic { 21 } else { 6 };
    let mut x = Vec::with_capacity(n * p);
    let mut y = Vec::with_capacity(n);
    for _ in 0..n {
        let v: Vec<f64> = (0..5).map(|_| rng.random_range(-1.0..1.0)).collect();
        x.push(1.0);
        x.extend_from_slice(&v);
        if quadratic {
            for a in 0..5 {
                for b in a..5 {
                    x.push(v[a] * v[b]);
                }
            }
        }
        let mean = v[0] - 0.5 * v[1] * v[2] + (v[3] * 3.0).sin() + v[4] * v[4];
        y.push(mean + (0.1 + v[0].abs()) * student_t2(&mut rng));
    }
    (x, p, y)
}

/// Varied generators for the stress comparison.
fn stress_problem(rng: &mut ChaCha8Rng, n: usize, p: usize, kind: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n * p];
    let mut y = vec![0.0; n];
    for i in 0..n {
        x[i * p] = 1.0;
        for j in 1..p {
            x[i * p + j] = match kind % 3 {
                0 => rng.random_range(-1.0..1.0),
                1 => normal(rng) * (j as f64),
                // rare binary feature in column 1
                _ => {
                    if j == 1 {
                        f64::from(u8::from(rng.random::<f64>() < 0.002))
                    } else {
                        rng.random_range(0.0..10.0)
                    }
                }
            };
        }
        let lin: f64 = (0..p).map(|j| x[i * p + j] * (1.0 - 0.3 * j as f64)).sum();
        let e = match kind % 5 {
            0 => normal(rng),
            1 => student_t2(rng),
            2 => (normal(rng) / normal(rng)).clamp(-1e6, 1e6), // Cauchy
            3 => (normal(rng) * 2.0).round(),                  // ties
            _ => (1.0 + x[i * p + p - 1].abs()) * normal(rng),
        };
        y[i] = if kind % 7 == 3 {
            (lin + e).round()
        } else {
            lin + e
        };
    }
    if kind % 4 == 1 {
        // Sort rows by y (adversarial order for subsampling).
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| y[a].total_cmp(&y[b]));
        let xs: Vec<f64> = order
            .iter()
            .flat_map(|&i| x[i * p..(i + 1) * p].to_vec())
            .collect();
        let ys: Vec<f64> = order.iter().map(|&i| y[i]).collect();
        return (xs, ys);
    }
    if kind % 6 == 5 {
        // Only 40 distinct rows, repeated.
        for i in 40..n {
            let src = i % 40;
            let (a, b) = x.split_at_mut(i * p);
            b[..p].copy_from_slice(&a[src * p..(src + 1) * p]);
            y[i] = y[src];
        }
    }
    (x, y)
}

#[test]
#[ignore = "stress comparison of the preprocessed and direct paths; run in release"]
fn stress_preprocessing_matches_direct() {
    let mut fallbacks = 0;
    let mut total_its = 0;
    let mut cases = 0;
    let mut worst: f64 = 0.0;
    let mut t_pre = 0.0;
    let mut t_dir = 0.0;
    for &n in &[3000usize, 12000, 40000] {
        for &p in &[2usize, 6, 21] {
            for kind in 0..12 {
                for &tau in &[0.01, 0.1, 0.5, 0.9, 0.99] {
                    let seed = (n * 1000 + p * 100 + kind) as u64 * 1000 + (tau * 100.0) as u64;
                    let mut rng = ChaCha8Rng::seed_from_u64(seed);
                    let (x, y) = stress_problem(&mut rng, n, p, kind);
                    let s0 = Instant::now();
                    let case = format!("n={n} p={p} kind={kind} tau={tau}");
                    let (bp, sp) = quantile_impl(&x, p, &y, tau, true).expect(&case);
                    total_its += sp.iterations;
                    let s1 = Instant::now();
                    let (bd, _) = quantile_impl(&x, p, &y, tau, false).expect(&case);
                    let s2 = Instant::now();
                    t_pre += (s1 - s0).as_secs_f64();
                    t_dir += (s2 - s1).as_secs_f64();
                    let fp = pinball_loss(&x, p, &y, tau, &bp);
                    let fd = pinball_loss(&x, p, &y, tau, &bd);
                    let rel = rel_diff(fp, fd);
                    worst = worst.max(rel);
                    cases += 1;
                    if !sp.preprocessed {
                        fallbacks += 1;
                    }
                    if rel > 1e-8 || (!sp.preprocessed && n > 3000) {
                        eprintln!("{case}: pre {fp} direct {fd} rel {rel:e} {sp:?}");
                    }
                    assert!(rel <= 1e-7, "n={n} p={p} kind={kind} tau={tau}");
                }
            }
        }
    }
    eprintln!("{cases} cases, {fallbacks} without preprocessing, {total_its} iterations, worst rel {worst:e}, time pre {t_pre:.2}s direct {t_dir:.2}s");
}
