//! Portnoy–Koenker preprocessing of a large quantile regression: solve on a
//! subsample, keep the rows near that fit, "glob" the rows confidently above
//! (below) it into one pseudo-row each, solve the reduced problem and certify
//! it against the full LP, moving misclassified rows back in.

use crate::numeric::lp::{frisch_newton, gap_ok, pinball_sum, Design, ACCEPT_TOL, GAP_TOL};
use crate::numeric::order_statistic;
use crate::numeric::rng::SplitMix64;

/// Reduced solves (fix-up rounds) before giving up on preprocessing.
const MAX_ROUNDS: usize = 4;
/// Subsample size factor: `m = SUB_FACTOR sqrt(r) n^(2/3)`.
const SUB_FACTOR: f64 = 0.8;
/// Rows kept near the subsample fit, as a multiple of `m`.
const KEEP_FACTOR: f64 = 2.0;
/// Distance of a glob's pseudo-target beyond the subsample fit, relative to
/// the group's total absolute residual.
const GLOB_MARGIN: f64 = 10.0;
/// Seed of the subsample's hash sequence.
const SUBSAMPLE_SEED: u64 = 0x5EED_0F0A_11CE;

/// Solves via a subsample and globbed reduced problems (Portnoy & Koenker
/// 1997); `None` if the full problem should be solved directly (too small,
/// or preprocessing could not certify its answer). On success the returned
/// `beta` is certified optimal for the full LP. Also returns the number of
/// interior-point iterations spent.
pub(super) fn solve_preprocessed(
    design: &Design,
    y: &[f64],
    tau: f64,
) -> (Option<Vec<f64>>, usize) {
    let n = design.nrows();
    let nf = n as f64;
    let Some(m) = subsample_size(n, design.ncols()) else {
        return (None, 0);
    };
    let mut iterations = 0;
    let sub = subsample(n, m);
    let sub_y: Vec<f64> = sub.iter().map(|&i| y[i]).collect();
    let sol = frisch_newton(&design.gather(&sub, &[]), &sub_y, tau, 0.0);
    iterations += sol.iterations;
    if !sol.converged(ACCEPT_TOL) {
        return (None, iterations);
    }
    let beta_sub = sol.beta;
    let mut fit_sub = vec![0.0; n];
    design.mul(&beta_sub, &mut fit_sub);
    let u = standardised_residuals(design, y, &fit_sub);

    let mut keep = KEEP_FACTOR * m as f64;
    let mut forced = vec![false; n];
    let mut side = classify(&u, tau, keep, &forced);
    let abs_tol = 1e-13 * y.iter().map(|v| v.abs()).sum::<f64>();
    let mut fit = vec![0.0; n];
    let sub_fit = SubsampleFit {
        beta: &beta_sub,
        fit: &fit_sub,
    };
    for _ in 0..MAX_ROUNDS {
        let red = Reduced::glob(design, y, &side, &sub_fit, (tau, abs_tol));
        let sol = frisch_newton(&red.design, &red.y, tau, red.offset);
        iterations += sol.iterations;
        if sol.a.is_empty() {
            return (None, iterations);
        }
        let lower = red.full_lower_bound(y, &sol.a, tau);
        design.mul(&sol.beta, &mut fit);
        let upper = pinball_sum(y, &fit, tau);
        if gap_ok(upper, lower, GAP_TOL, abs_tol) {
            return (Some(sol.beta), iterations);
        }
        let bad = unglob_contradicted(y, &fit, &mut side, &mut forced);
        if bad == 0 {
            // Only the tolerance is missing: accept the looser certificate.
            let ok = gap_ok(upper, lower, ACCEPT_TOL, abs_tol);
            return (ok.then_some(sol.beta), iterations);
        }
        if bad as f64 > 0.1 * keep {
            // The band was too narrow: widen it around the subsample fit.
            keep *= 2.0;
            if keep > 0.5 * nf {
                return (None, iterations);
            }
            side = classify(&u, tau, keep, &forced);
        }
    }
    (None, iterations)
}

/// The subsample size `m` for `n` rows of `r` columns, or `None` when the
/// problem is too small for preprocessing to pay.
fn subsample_size(n: usize, r: usize) -> Option<usize> {
    let nf = n as f64;
    let m = (SUB_FACTOR * (r as f64).sqrt() * nf.powf(2.0 / 3.0)).ceil() as usize;
    let m = m.max(20 * r);
    ((m as f64) * (1.0 + KEEP_FACTOR) <= 0.5 * nf).then_some(m)
}

/// A deterministic subsample of `m` of the rows `0..n`, ascending (partial
/// Fisher–Yates with a fixed-seed hash).
fn subsample(n: usize, m: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    let mut rng = SplitMix64::new(SUBSAMPLE_SEED);
    for k in 0..m {
        let j = k + (rng.next_u64() % (n - k) as u64) as usize;
        idx.swap(k, j);
    }
    let mut sub = idx[..m].to_vec();
    sub.sort_unstable();
    sub
}

/// Residuals of the subsample fit, standardised by the row norms of Z
/// (proportional to the standard error of the fitted value).
fn standardised_residuals(design: &Design, y: &[f64], fit_sub: &[f64]) -> Vec<f64> {
    (0..design.nrows())
        .map(|i| {
            let res = y[i] - fit_sub[i];
            let band = design.row(i).iter().map(|v| v * v).sum::<f64>().sqrt();
            if band > 0.0 {
                res / band
            } else {
                // A zero row's residual does not depend on beta.
                res * f64::INFINITY
            }
        })
        .map(|v| if v.is_nan() { 0.0 } else { v })
        .collect()
}

/// The side of each row: -1 globbed below, +1 globbed above, 0 kept (the
/// `keep` rows whose standardised residual `u` is nearest the `tau` quantile,
/// and every `forced` row).
fn classify(u: &[f64], tau: f64, keep: f64, forced: &[bool]) -> Vec<i8> {
    let nf = u.len() as f64;
    let lo_q = tau - keep / (2.0 * nf);
    let hi_q = tau + keep / (2.0 * nf);
    let k_lo = if lo_q > 0.0 {
        order_statistic(u, (lo_q * nf) as usize)
    } else {
        f64::NEG_INFINITY
    };
    let k_hi = if hi_q < 1.0 {
        order_statistic(u, (hi_q * nf) as usize)
    } else {
        f64::INFINITY
    };
    u.iter()
        .zip(forced)
        .map(|(&v, &f)| {
            if f || (k_lo..=k_hi).contains(&v) {
                0
            } else if v < k_lo {
                -1
            } else {
                1
            }
        })
        .collect()
}

/// Rows whose residual sign contradicts their glob go back in (and stay in);
/// returns how many did.
fn unglob_contradicted(y: &[f64], fit: &[f64], side: &mut [i8], forced: &mut [bool]) -> usize {
    let mut bad = 0usize;
    for i in 0..y.len() {
        let res = y[i] - fit[i];
        if (side[i] == 1 && res < 0.0) || (side[i] == -1 && res > 0.0) {
            forced[i] = true;
            side[i] = 0;
            bad += 1;
        }
    }
    bad
}

/// The subsample solution the globs are placed against.
struct SubsampleFit<'a> {
    /// Its coefficients.
    beta: &'a [f64],
    /// `Z beta` over all rows.
    fit: &'a [f64],
}

/// The reduced problem: the kept rows and one pseudo-row per glob.
struct Reduced {
    /// The kept rows of the full problem.
    kept: Vec<usize>,
    /// Kept rows then globs.
    design: Design,
    /// Their targets.
    y: Vec<f64>,
    /// The sum of the full targets of each glob.
    glob_sum_y: Vec<f64>,
    /// Excess of the globs' pinball terms over their rows' terms.
    offset: f64,
}

impl Reduced {
    /// Each glob is one pseudo-row: x = the sum of its rows, and y placed
    /// GLOB_MARGIN times the group's total absolute residual beyond the
    /// subsample fit, so that its residual keeps its sign and its pinball
    /// term is linear in beta, like the sum of its rows' terms.
    fn glob(
        design: &Design,
        y: &[f64],
        side: &[i8],
        sub: &SubsampleFit,
        (tau, abs_tol): (f64, f64),
    ) -> Reduced {
        let (n, r) = (design.nrows(), design.ncols());
        let kept: Vec<usize> = (0..n).filter(|&i| side[i] == 0).collect();
        let mut extra = Vec::new();
        let mut extra_y = Vec::new();
        let mut glob_sum_y = Vec::new();
        let mut offset = 0.0;
        for sgn in [1i8, -1] {
            let mut sum = vec![0.0; r];
            let mut sum_y = 0.0;
            let mut sum_abs = 0.0;
            let mut any = false;
            for i in (0..n).filter(|&i| side[i] == sgn) {
                any = true;
                for (s, v) in sum.iter_mut().zip(design.row(i)) {
                    *s += v;
                }
                sum_y += y[i];
                sum_abs += (y[i] - sub.fit[i]).abs();
            }
            if any {
                let at_sub: f64 = sum.iter().zip(sub.beta).map(|(a, b)| a * b).sum();
                let lambda =
                    at_sub + f64::from(sgn) * (GLOB_MARGIN * sum_abs + abs_tol.max(1e-300));
                offset += if sgn > 0 {
                    tau * (lambda - sum_y)
                } else {
                    (1.0 - tau) * (sum_y - lambda)
                };
                extra.push(sum);
                extra_y.push(lambda);
                glob_sum_y.push(sum_y);
            }
        }
        let red = design.gather(&kept, &extra);
        let mut red_y: Vec<f64> = kept.iter().map(|&i| y[i]).collect();
        red_y.extend_from_slice(&extra_y);
        Reduced {
            kept,
            design: red,
            y: red_y,
            glob_sum_y,
            offset,
        }
    }

    /// The full problem's objective at the reduced dual point `a`, each glob's
    /// `a` shared by its rows: that point is feasible for the full problem, so
    /// this bounds the full optimum from below.
    fn full_lower_bound(&self, y: &[f64], a: &[f64], tau: f64) -> f64 {
        let mut lower: f64 = self
            .kept
            .iter()
            .zip(a)
            .map(|(&i, ai)| y[i] * (ai - (1.0 - tau)))
            .sum();
        for (k, sum_y) in self.glob_sum_y.iter().enumerate() {
            lower += sum_y * (a[self.kept.len() + k] - (1.0 - tau));
        }
        lower
    }
}
