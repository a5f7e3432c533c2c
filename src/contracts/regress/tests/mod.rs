//! Tests of the regression fitters: least squares, errors, and (in
//! `quantile`) quantile regression.

use super::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod quantile;

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    // Box–Muller.
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Student-t with 2 degrees of freedom (heavy tails, infinite variance).
fn student_t2(rng: &mut ChaCha8Rng) -> f64 {
    let z = normal(rng);
    let chi2 = normal(rng).powi(2) + normal(rng).powi(2);
    z / (chi2 / 2.0).sqrt()
}

/// Row-major design with an intercept (if `intercept`) and uniform features,
/// target linear + heteroscedastic, heavy-tailed noise.
fn make_problem(
    rng: &mut ChaCha8Rng,
    n: usize,
    p: usize,
    intercept: bool,
    heavy: bool,
) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n * p];
    let mut y = vec![0.0; n];
    let coef: Vec<f64> = (0..p).map(|j| 1.0 + j as f64 * 0.5).collect();
    for i in 0..n {
        for j in 0..p {
            x[i * p + j] = if intercept && j == 0 {
                1.0
            } else {
                rng.random_range(-2.0..2.0)
            };
        }
        let lin: f64 = (0..p).map(|j| x[i * p + j] * coef[j]).sum();
        let spread = 0.5 + x[i * p + p - 1].abs();
        let noise = if heavy { student_t2(rng) } else { normal(rng) };
        y[i] = lin + spread * noise;
    }
    (x, y)
}

/// The primal LP solved by microlp; returns (objective, b).
fn microlp_quantile(x: &[f64], p: usize, y: &[f64], tau: f64) -> (f64, Vec<f64>) {
    use microlp::{ComparisonOp, OptimizationDirection, Problem};
    let n = y.len();
    let mut lp = Problem::new(OptimizationDirection::Minimize);
    let b: Vec<_> = (0..p)
        .map(|_| lp.add_var(0.0, (f64::NEG_INFINITY, f64::INFINITY)))
        .collect();
    for i in 0..n {
        let up = lp.add_var(tau, (0.0, f64::INFINITY));
        let um = lp.add_var(1.0 - tau, (0.0, f64::INFINITY));
        let mut terms: Vec<(microlp::Variable, f64)> =
            (0..p).map(|j| (b[j], x[i * p + j])).collect();
        terms.push((up, 1.0));
        terms.push((um, -1.0));
        lp.add_constraint(&terms[..], ComparisonOp::Eq, y[i]);
    }
    let sol = lp
        .solve()
        .expect("microlp solve")
        .into_solution()
        .expect("microlp solution");
    let bv = b.iter().map(|&v| sol.var_value(v)).collect();
    (sol.objective(), bv)
}

fn rel_diff(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
}

#[test]
fn least_squares_exact_recovery_badly_scaled() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let n = 200;
    let p = 4;
    let truth = [1.5, -2.0e-3, 4.0e2, 0.7];
    let mut x = vec![0.0; n * p];
    let mut y = vec![0.0; n];
    for i in 0..n {
        x[i * p] = 1.0;
        x[i * p + 1] = 1.0e3 * rng.random_range(-1.0..1.0);
        x[i * p + 2] = 1.0e-3 * rng.random_range(-1.0..1.0);
        x[i * p + 3] = normal(&mut rng);
        y[i] = (0..p).map(|j| x[i * p + j] * truth[j]).sum();
    }
    let b = least_squares(&x, p, &y).unwrap();
    for j in 0..p {
        assert!(
            (b[j] - truth[j]).abs() <= 1e-9 * truth[j].abs().max(1.0),
            "coef {j}: {} vs {}",
            b[j],
            truth[j]
        );
    }
    // Extreme scales: columns ~1e8 and ~1e-8.
    let truth2 = [3.0, 1.0e-7, -2.5e6];
    let mut x2 = vec![0.0; n * 3];
    let mut y2 = vec![0.0; n];
    for i in 0..n {
        x2[i * 3] = 1.0;
        x2[i * 3 + 1] = 1.0e8 * rng.random_range(-1.0..1.0);
        x2[i * 3 + 2] = 1.0e-8 * rng.random_range(-1.0..1.0);
        y2[i] = (0..3).map(|j| x2[i * 3 + j] * truth2[j]).sum();
    }
    let b2 = least_squares(&x2, 3, &y2).unwrap();
    for j in 0..3 {
        assert!(
            (b2[j] - truth2[j]).abs() <= 1e-9 * truth2[j].abs(),
            "coef {j}: {} vs {}",
            b2[j],
            truth2[j]
        );
    }
}

#[test]
fn least_squares_matches_normal_equations_on_noisy_data() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (x, y) = make_problem(&mut rng, 100, 3, true, false);
    let b = least_squares(&x, 3, &y).unwrap();
    // Gradient X'(Xb - y) vanishes.
    for j in 0..3 {
        let g: f64 = (0..100)
            .map(|i| {
                let f: f64 = (0..3).map(|k| x[i * 3 + k] * b[k]).sum();
                x[i * 3 + j] * (f - y[i])
            })
            .sum();
        assert!(g.abs() < 1e-9, "gradient {j} = {g}");
    }
}

#[test]
fn least_squares_singular_and_degenerate() {
    // Zero column.
    let x = [1.0, 0.0, 1.0, 0.0, 1.0, 0.0];
    assert_eq!(
        least_squares(&x, 2, &[1.0, 2.0, 3.0]),
        Err(RegressError::Singular)
    );
    // Duplicated column.
    let x = [1.0, 1.0, 2.0, 2.0, 3.0, 3.0];
    assert_eq!(
        least_squares(&x, 2, &[1.0, 2.0, 3.0]),
        Err(RegressError::Singular)
    );
    // Constant target with an intercept.
    let x = [1.0, 0.5, 1.0, 1.5, 1.0, -2.0];
    let b = least_squares(&x, 2, &[4.0, 4.0, 4.0]).unwrap();
    assert!((b[0] - 4.0).abs() < 1e-12 && b[1].abs() < 1e-12, "{b:?}");
    // All-zero target.
    assert_eq!(least_squares(&x, 2, &[0.0; 3]).unwrap(), vec![0.0, 0.0]);
    // p = 0.
    assert_eq!(least_squares(&[], 0, &[1.0]).unwrap(), Vec::<f64>::new());
}

#[test]
fn error_cases() {
    let x = [1.0, 2.0, 1.0, 3.0, 1.0, 4.0];
    let y = [1.0, 2.0, 3.0];
    for tau in [0.0, 1.0, -0.5, 1.5, f64::INFINITY] {
        assert_eq!(
            quantile_regression(&x, 2, &y, tau),
            Err(RegressError::BadQuantile(tau))
        );
    }
    assert!(matches!(
        quantile_regression(&x, 2, &y, f64::NAN),
        Err(RegressError::BadQuantile(t)) if t.is_nan()
    ));
    let mut xn = x;
    xn[3] = f64::NAN;
    assert_eq!(
        quantile_regression(&xn, 2, &y, 0.5),
        Err(RegressError::NonFinite { row: 1 })
    );
    assert_eq!(
        least_squares(&xn, 2, &y),
        Err(RegressError::NonFinite { row: 1 })
    );
    let yn = [1.0, 2.0, f64::INFINITY];
    assert_eq!(
        quantile_regression(&x, 2, &yn, 0.5),
        Err(RegressError::NonFinite { row: 2 })
    );
    assert_eq!(
        least_squares(&x, 2, &yn),
        Err(RegressError::NonFinite { row: 2 })
    );
    let too_few = RegressError::TooFewSamples {
        samples: 1,
        features: 2,
    };
    assert_eq!(
        quantile_regression(&[1.0, 2.0], 2, &[1.0], 0.5),
        Err(too_few.clone())
    );
    assert_eq!(least_squares(&[1.0, 2.0], 2, &[1.0]), Err(too_few));
    assert_eq!(
        least_squares(&[], 3, &[]),
        Err(RegressError::TooFewSamples {
            samples: 0,
            features: 3
        })
    );
    // Messages render.
    assert!(RegressError::NotConverged { iterations: 7 }
        .to_string()
        .contains('7'));
}

#[test]
#[should_panic(expected = "regress")]
fn mismatched_lengths_panic() {
    let _ = least_squares(&[1.0, 2.0, 3.0], 2, &[1.0, 2.0]);
}

#[test]
fn pinball_loss_values() {
    let x = [1.0, 1.0, 1.0];
    let y = [0.0, 1.0, 4.0];
    // b = 1: residuals -1, 0, 3.
    let v = pinball_loss(&x, 1, &y, 0.25, &[1.0]);
    assert!((v - (0.75 * 1.0 + 0.25 * 3.0)).abs() < 1e-15);
}
