//! The linear program of L1 / quantile fitting, solved by the Frisch–Newton
//! interior-point method (Portnoy & Koenker 1997).
//!
//! For an `n × r` matrix `Z` of full column rank, a target `y` and a level
//! `tau` in (0, 1), the primal is the bounded LP
//!
//! `max y'a  s.t.  Z'a = (1 - tau) Z'1,  0 <= a <= 1`,
//!
//! whose dual is `min_beta sum_i pinball(y_i - z_i·beta, tau)` (minus the
//! constant `(1 - tau) 1'y`): the equality multipliers `beta` are the
//! coefficients of the `tau`-quantile fit of `y` on `Z`. The method is a
//! primal–dual log-barrier method with Mehrotra's predictor–corrector and
//! Gondzio centrality correctors; each Newton step solves one small `r × r`
//! system `Z' D Z` by Cholesky, `O(n r²)` work. Every iterate is certified:
//! the loss of `beta` bounds the optimum from above and `y'a` of a feasible
//! `a` from below, and the solver stops on their relative gap.

mod design;
mod newton;
mod solve;

pub use design::Design;
pub use solve::frisch_newton;

use nalgebra::{DMatrix, DVector};

use super::max_abs;

/// Maximum number of interior-point iterations per solve.
const MAX_ITER: usize = 100;
/// Largest fraction of the step to the boundary that is taken (near the end).
const MAX_STEP_FRACTION: f64 = 0.99995;
/// Smallest fraction of the step to the boundary (while the gap is large).
const MIN_STEP_FRACTION: f64 = 0.9;
/// Step fraction is `1 - ETA_GAP_FACTOR * relative gap`, clamped to the above.
const ETA_GAP_FACTOR: f64 = 10.0;
/// Relative duality gap at which the interior-point phase stops.
pub const GAP_TOL: f64 = 1e-10;
/// Relative duality gap still accepted when the iterations stall.
pub const ACCEPT_TOL: f64 = 1e-7;
/// Initial slack of the dual variables, relative to the mean |y|.
const INIT_DELTA: f64 = 0.1;

/// The pinball (check-function) loss `u (tau - [u < 0])` of one residual.
#[inline]
pub fn pinball(u: f64, tau: f64) -> f64 {
    if u < 0.0 {
        (tau - 1.0) * u
    } else {
        tau * u
    }
}

/// The total pinball loss `sum_i pinball(y_i - fit_i, tau)`.
pub fn pinball_sum(y: &[f64], fit: &[f64], tau: f64) -> f64 {
    y.iter().zip(fit).map(|(v, f)| pinball(v - f, tau)).sum()
}

/// Whether `upper - lower` is within `tol` (relative) plus `abs_tol`.
pub fn gap_ok(upper: f64, lower: f64, tol: f64, abs_tol: f64) -> bool {
    lower.is_finite() && upper - lower <= tol * upper.abs().max(lower.abs()) + abs_tol
}

/// Result of one interior-point solve.
pub struct IpmSolution {
    /// Best coefficients found (smallest pinball loss).
    pub beta: Vec<f64>,
    /// Pinball loss of `beta` (upper bound on the optimum).
    pub upper: f64,
    /// Best certified lower bound on the optimum (`-inf` if none).
    pub lower: f64,
    /// The feasible primal point attaining `lower` (empty if none).
    pub a: Vec<f64>,
    /// Absolute slack allowed in the gap test.
    abs_tol: f64,
    /// Constant part of the objective excluded from the relative scale.
    offset: f64,
    /// Interior-point iterations performed.
    pub iterations: usize,
}

impl IpmSolution {
    /// Whether the certified relative gap (beyond the offset) is within `tol`.
    pub fn converged(&self, tol: f64) -> bool {
        gap_ok(
            self.upper - self.offset,
            self.lower - self.offset,
            tol,
            self.abs_tol,
        )
    }
}

/// The data of one solve.
struct Problem<'a> {
    design: &'a Design,
    y: &'a [f64],
    tau: f64,
    /// Constant part of the objective excluded from the relative gap.
    offset: f64,
    /// `(1 - tau) Z'1`, the right-hand side of the equality constraints.
    bc: Vec<f64>,
    /// Largest primal residual for which `a` counts as feasible.
    feas_tol: f64,
    /// Absolute slack of the gap test.
    abs_tol: f64,
    /// `sum_i |y_i|`.
    scale_y: f64,
}

impl<'a> Problem<'a> {
    fn new(design: &'a Design, y: &'a [f64], tau: f64, offset: f64) -> Self {
        let scale_y: f64 = y.iter().map(|v| v.abs()).sum();
        let abs_tol = 1e-13 * scale_y.max(f64::MIN_POSITIVE);
        let ones = vec![1.0; design.nrows()];
        let mut bc = vec![0.0; design.ncols()];
        design.tr_mul(&ones, &mut bc);
        bc.iter_mut().for_each(|v| *v *= 1.0 - tau);
        let feas_tol = 1e-12 * (max_abs(&bc) + 1.0);
        Problem {
            design,
            y,
            tau,
            offset,
            bc,
            feas_tol,
            abs_tol,
            scale_y,
        }
    }
}

/// An interior point: primal `a`, `s = 1 - a`; dual `beta`, `z, w >= 0` with
/// `Z beta + w - z = y` at feasibility; `fit = Z beta`.
struct Iterate {
    a: Vec<f64>,
    s: Vec<f64>,
    z: Vec<f64>,
    w: Vec<f64>,
    beta: Vec<f64>,
    fit: Vec<f64>,
}

impl Iterate {
    /// `a = 1 - tau` (primal feasible), `beta = 0`, `w - z = y`, both `>= delta`.
    fn start(lp: &Problem) -> Self {
        let (n, r) = (lp.design.nrows(), lp.design.ncols());
        let delta = (lp.scale_y / n as f64 * INIT_DELTA).max(1e-12);
        Iterate {
            a: vec![1.0 - lp.tau; n],
            s: vec![lp.tau; n],
            z: lp.y.iter().map(|v| (-v).max(0.0) + delta).collect(),
            w: lp.y.iter().map(|v| v.max(0.0) + delta).collect(),
            beta: vec![0.0; r],
            fit: vec![0.0; n],
        }
    }
}

/// The best certified bounds seen so far.
struct Best {
    /// The coefficients of smallest loss.
    beta: Vec<f64>,
    /// Their loss.
    upper: f64,
    /// The largest objective of a feasible `a`.
    lower: f64,
    /// That `a` (empty if none yet).
    a: Vec<f64>,
}

impl Best {
    /// Takes the bounds of `pt`; leaves the primal residual at `pt` in `rp`.
    fn record(&mut self, lp: &Problem, pt: &Iterate, rp: &mut [f64]) {
        let tau = lp.tau;
        let upper = pinball_sum(lp.y, &pt.fit, tau);
        let lower: f64 =
            lp.y.iter()
                .zip(&pt.a)
                .map(|(v, ai)| v * (ai - (1.0 - tau)))
                .sum();
        if upper < self.upper {
            self.upper = upper;
            self.beta.copy_from_slice(&pt.beta);
        }
        lp.design.tr_mul(&pt.a, rp);
        for (p, b) in rp.iter_mut().zip(&lp.bc) {
            *p = b - *p;
        }
        if max_abs(rp) <= lp.feas_tol && lower > self.lower {
            self.lower = lower;
            self.a.clone_from(&pt.a);
        }
    }

    /// Whether the certified gap meets [`GAP_TOL`].
    fn closed(&self, lp: &Problem) -> bool {
        gap_ok(
            self.upper - lp.offset,
            self.lower - lp.offset,
            GAP_TOL,
            lp.abs_tol,
        )
    }

    /// Step fraction: cautious while the gap is large, bold near the end.
    fn step_fraction(&self, offset: f64) -> f64 {
        let rel_gap = if self.lower.is_finite() {
            let scale = (self.upper - offset).abs().max(f64::MIN_POSITIVE);
            ((self.upper - self.lower) / scale).clamp(0.0, 1.0)
        } else {
            1.0
        };
        (1.0 - ETA_GAP_FACTOR * rel_gap).clamp(MIN_STEP_FRACTION, MAX_STEP_FRACTION)
    }
}

/// The solution from the best bounds, after trying the vertex through the
/// `r` most "basic" observations of the final iterate `pt`.
fn purify(lp: &Problem, mut pt: Iterate, mut best: Best, iterations: usize) -> IpmSolution {
    let (design, y, tau) = (lp.design, lp.y, lp.tau);
    // The loop tracked Z beta incrementally: evaluate the best beta afresh.
    design.mul(&best.beta, &mut pt.fit);
    best.upper = pinball_sum(y, &pt.fit, tau);
    let d: Vec<f64> = (0..pt.a.len())
        .map(|i| 1.0 / (pt.z[i] / pt.a[i] + pt.w[i] / pt.s[i]))
        .collect();
    if let Some(vb) = vertex_through_basic(design, y, &d) {
        design.mul(&vb, &mut pt.fit);
        let upper = pinball_sum(y, &pt.fit, tau);
        if upper <= best.upper {
            best.upper = upper;
            best.beta = vb;
        }
    }
    IpmSolution {
        beta: best.beta,
        upper: best.upper,
        lower: best.lower,
        a: best.a,
        abs_tol: lp.abs_tol,
        offset: lp.offset,
        iterations,
    }
}

/// Solves `Z_h beta = y_h` for `r` linearly independent observations of
/// largest weight `d` (the interior-point estimate of the optimal basis).
fn vertex_through_basic(design: &Design, y: &[f64], d: &[f64]) -> Option<Vec<f64>> {
    let (n, r) = (design.nrows(), design.ncols());
    let cand = (4 * r).min(n);
    let mut idx: Vec<usize> = (0..n).collect();
    if cand < n {
        idx.select_nth_unstable_by(cand - 1, |&i, &j| d[j].total_cmp(&d[i]));
        idx.truncate(cand);
    }
    idx.sort_by(|&i, &j| d[j].total_cmp(&d[i]).then(i.cmp(&j)));
    // Greedy Gram–Schmidt selection of independent rows.
    let mut chosen: Vec<usize> = Vec::with_capacity(r);
    let mut ortho: Vec<Vec<f64>> = Vec::with_capacity(r);
    for &i in &idx {
        if chosen.len() == r {
            break;
        }
        let mut v = design.row(i).to_vec();
        let norm0 = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm0 == 0.0 {
            continue;
        }
        for _ in 0..2 {
            for q in &ortho {
                let c: f64 = v.iter().zip(q).map(|(a, b)| a * b).sum();
                for (vi, qi) in v.iter_mut().zip(q) {
                    *vi -= c * qi;
                }
            }
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 1e-8 * norm0 {
            v.iter_mut().for_each(|x| *x /= norm);
            ortho.push(v);
            chosen.push(i);
        }
    }
    if chosen.len() < r {
        return None;
    }
    let m = DMatrix::from_fn(r, r, |k, j| design.row(chosen[k])[j]);
    let rhs = DVector::from_iterator(r, chosen.iter().map(|&i| y[i]));
    let sol = m.lu().solve(&rhs)?;
    sol.iter()
        .all(|v| v.is_finite())
        .then(|| sol.as_slice().to_vec())
}
