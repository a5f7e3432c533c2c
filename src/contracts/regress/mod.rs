//! Linear regression fitters: ordinary least squares and linear quantile
//! regression.
//!
//! Both take a row-major `n × p` design `x` (`x[i * p + j]`) and a target `y`
//! of length `n`, and return the coefficient vector `b` of length `p`.
//!
//! * [`least_squares`] equilibrates the columns (unit 2-norm), factors the
//!   design with a Householder QR, checks the numerical rank with an SVD of
//!   the small `p × p` triangular factor and back-substitutes (plus one step of
//!   iterative refinement). It never forms the normal equations, so columns of
//!   wildly different scales are fine.
//! * [`quantile_regression`] minimises the pinball loss
//!   `sum_i rho_tau(y_i - x_i·b)` with the Frisch–Newton interior-point method
//!   (Portnoy & Koenker 1997): a primal–dual log-barrier method with
//!   Mehrotra's predictor–corrector (plus Gondzio centrality correctors) on
//!   the bounded dual LP `max y'a  s.t.  Z'a = (1 - tau) Z'1,  0 <= a <= 1`,
//!   whose equality multipliers are the coefficients. Each Newton step solves
//!   one small `r × r` system `Z' D Z` by Cholesky, `O(n r²)` work.
//!
//!   Before iterating, the design is replaced by an orthonormal basis `Z` of
//!   its column space (QR of the equilibrated design, then an SVD of the
//!   triangular factor). This keeps the Newton systems well conditioned,
//!   drops exactly collinear directions and leaves the LP unchanged (quantile
//!   regression is equivariant under reparametrisation). The target is taken
//!   relative to its least-squares fit.
//!
//!   For large `n` the Portnoy–Koenker preprocessing is used: solve on a
//!   deterministic subsample of about `sqrt(r) n^(2/3)` rows, keep the rows
//!   whose residuals are near that fit, and "glob" the rows confidently above
//!   (below) it into one pseudo-row each; solve that reduced problem and
//!   repeat with any misclassified rows moved back. The reduced problem's dual
//!   point is feasible for the full problem, so the result is certified
//!   against the *full* LP (relative duality gap `<= 1e-10` in the normal
//!   case, `1e-7` at worst); if that fails the full problem is solved
//!   directly.
//!
//!   After the interior-point phase a vertex solution through `r`
//!   observations ("purification") is tried and kept if it is no worse.
//!
//! # Degenerate input
//!
//! * `least_squares` returns [`RegressError::Singular`] when the design is
//!   numerically rank deficient (an all-zero column, duplicated or collinear
//!   columns): the minimiser is then not unique.
//! * `quantile_regression` never fails on rank deficiency: the LP still has an
//!   optimum and one optimal `b` is returned (all-zero columns get coefficient
//!   0; collinear columns share the minimum-norm split of their common
//!   direction). Constant targets, duplicated rows and exact fits are handled;
//!   an all-zero target gives `b = 0`.
//! * Both check `tau`, finiteness and `n >= p` and return an error; slices
//!   whose lengths disagree (`x.len() != y.len() * p`) are a programming error
//!   and panic.
//!
//! Everything is deterministic (the subsample uses a fixed-seed hash) and
//! single-threaded.
//!
//! The generic numerics (equilibration, QR, the interior-point LP solver)
//! are in `crate::numeric`; this module states the regressions on top of
//! them and holds the Portnoy–Koenker preprocessing.

mod preprocess;
#[cfg(test)]
mod tests;

use nalgebra::{DMatrix, DVector};

use crate::numeric::dense::least_squares_qr;
use crate::numeric::lp::{frisch_newton, pinball, Design, ACCEPT_TOL};
use crate::numeric::max_abs;
use crate::numeric::qr::{orthonormalizer, Equilibrated};
use preprocess::solve_preprocessed;

/// Errors from fitting.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum RegressError {
    /// Fewer samples than features (`n < p`).
    #[error("too few samples: {samples} samples for {features} features")]
    TooFewSamples {
        /// Number of samples (rows) given.
        samples: usize,
        /// Number of features (columns) given.
        features: usize,
    },
    /// A NaN or infinite value in the design or the target.
    #[error("non-finite value (NaN or infinity) in row {row} of the design or target")]
    NonFinite {
        /// First row holding a non-finite value.
        row: usize,
    },
    /// The least-squares design is numerically rank deficient.
    #[error("design matrix is numerically rank deficient")]
    Singular,
    /// The quantile-regression solver did not reach the required duality gap.
    #[error("quantile regression did not converge within {iterations} iterations")]
    NotConverged {
        /// Interior-point iterations performed.
        iterations: usize,
    },
    /// The quantile level is not in the open interval (0, 1).
    #[error("quantile level {0} is not in the open interval (0, 1)")]
    BadQuantile(f64),
}

/// Ordinary least squares: minimise `||X b - y||²` (`x` is `n × p` row-major); returns `b`.
///
/// Uses a Householder QR of the column-equilibrated design (never the normal
/// equations), so badly scaled columns are fine. Returns
/// [`RegressError::Singular`] if the design is numerically rank deficient.
///
/// # Panics
///
/// If `x.len() != y.len() * p`.
pub fn least_squares(x: &[f64], p: usize, y: &[f64]) -> Result<Vec<f64>, RegressError> {
    validate(x, p, y)?;
    least_squares_qr(x, p, y).ok_or(RegressError::Singular)
}

/// Linear quantile regression: minimise the pinball loss `sum_i rho_tau(y_i - x_i·b)`; returns an optimal `b`.
///
/// `rho_tau(u) = u (tau - [u < 0])`. Solves the LP
/// `min tau 1'u+ + (1 - tau) 1'u-  s.t.  X b + u+ - u- = y,  u± >= 0` with a
/// Frisch–Newton (primal–dual, Mehrotra predictor–corrector) interior-point
/// method on its dual; see the module documentation. The returned `b` is
/// optimal to a certified relative objective gap of at most `1e-7`
/// (normally `1e-10`). Rank-deficient designs are handled (one optimal `b` is
/// returned).
///
/// # Panics
///
/// If `x.len() != y.len() * p`.
pub fn quantile_regression(
    x: &[f64],
    p: usize,
    y: &[f64],
    tau: f64,
) -> Result<Vec<f64>, RegressError> {
    quantile_impl(x, p, y, tau, true).map(|(b, _)| b)
}

/// The pinball (check-function) objective `sum_i rho_tau(y_i - x_i·b)` of `b`.
///
/// # Panics
///
/// If `x.len() != y.len() * p` or `b.len() != p`.
pub fn pinball_loss(x: &[f64], p: usize, y: &[f64], tau: f64, b: &[f64]) -> f64 {
    let n = dims(x, p, y);
    assert_eq!(b.len(), p, "regress: b has {} entries, p = {p}", b.len());
    (0..n)
        .map(|i| {
            let row = &x[i * p..(i + 1) * p];
            let fit: f64 = row.iter().zip(b).map(|(a, c)| a * c).sum();
            pinball(y[i] - fit, tau)
        })
        .sum()
}

/// How a quantile fit was obtained (for tests and diagnostics).
#[derive(Debug, Clone, Copy, Default)]
struct QuantileStats {
    /// Interior-point iterations over all solves.
    iterations: usize,
    /// Whether the preprocessing (subsample + globbing) path produced the answer.
    preprocessed: bool,
}

/// [`quantile_regression`] with diagnostics; `preprocess` enables the large-`n` path.
fn quantile_impl(
    x: &[f64],
    p: usize,
    y: &[f64],
    tau: f64,
    preprocess: bool,
) -> Result<(Vec<f64>, QuantileStats), RegressError> {
    check_tau(tau)?;
    let n = validate(x, p, y)?;
    let mut stats = QuantileStats::default();
    if p == 0 {
        return Ok((Vec::new(), stats));
    }
    let sy = max_abs(y);
    if sy == 0.0 {
        return Ok((vec![0.0; p], stats));
    }
    let scaled = Equilibrated::new(x, n, p);
    if scaled.cols.is_empty() {
        return Ok((vec![0.0; p], stats));
    }
    // The fallback (T = I) is only for an SVD failure on the small factor.
    let t = orthonormalizer(&scaled.xs)
        .unwrap_or_else(|| DMatrix::identity(scaled.cols.len(), scaled.cols.len()));
    let r = t.ncols();
    if r == 0 {
        return Ok((vec![0.0; p], stats));
    }
    let design = Design::from_parts(&scaled.xs * &t, t.transpose() * scaled.transposed(x));
    let ys: Vec<f64> = y.iter().map(|v| v / sy).collect();

    // Work relative to a least-squares fit, y' = ys - Z b_ls (equivariance);
    // Z has orthonormal columns, so b_ls = Z'ys.
    let mut beta = vec![0.0; r];
    design.tr_mul(&ys, &mut beta);
    let mut fit = vec![0.0; n];
    design.mul(&beta, &mut fit);
    let mut yr: Vec<f64> = ys.iter().zip(&fit).map(|(v, f)| v - f).collect();
    let s2 = max_abs(&yr);
    if s2 > 0.0 {
        yr.iter_mut().for_each(|v| *v /= s2);
        let mut solved = None;
        if preprocess {
            let (sol, its) = solve_preprocessed(&design, &yr, tau);
            stats.iterations += its;
            stats.preprocessed = sol.is_some();
            solved = sol;
        }
        let delta = match solved {
            Some(b) => b,
            None => {
                let sol = frisch_newton(&design, &yr, tau, 0.0);
                stats.iterations += sol.iterations;
                if !sol.converged(ACCEPT_TOL) {
                    return Err(RegressError::NotConverged {
                        iterations: stats.iterations,
                    });
                }
                sol.beta
            }
        };
        for (b, d) in beta.iter_mut().zip(&delta) {
            *b += s2 * d;
        }
    }
    let bs = &t * DVector::from_vec(beta);
    Ok((scaled.unscale(bs.as_slice(), sy), stats))
}

// ---------------------------------------------------------------------------
// Validation and small helpers
// ---------------------------------------------------------------------------

/// Checks slice lengths, returning `n`.
fn dims(x: &[f64], p: usize, y: &[f64]) -> usize {
    let n = y.len();
    assert!(
        n.checked_mul(p) == Some(x.len()),
        "regress: x has {} entries but y.len() * p = {n} * {p}",
        x.len()
    );
    n
}

/// Checks `n >= p` and finiteness, returning `n`.
fn validate(x: &[f64], p: usize, y: &[f64]) -> Result<usize, RegressError> {
    let n = dims(x, p, y);
    if n < p {
        return Err(RegressError::TooFewSamples {
            samples: n,
            features: p,
        });
    }
    for i in 0..n {
        if !y[i].is_finite() || x[i * p..(i + 1) * p].iter().any(|v| !v.is_finite()) {
            return Err(RegressError::NonFinite { row: i });
        }
    }
    Ok(n)
}

/// Checks that `tau` is in the open interval (0, 1).
fn check_tau(tau: f64) -> Result<(), RegressError> {
    if tau > 0.0 && tau < 1.0 {
        Ok(())
    } else {
        Err(RegressError::BadQuantile(tau))
    }
}
