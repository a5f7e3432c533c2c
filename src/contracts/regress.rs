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

use nalgebra::{Cholesky, DMatrix, DVector, Dyn, QR, SVD};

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
    let n = validate(x, p, y)?;
    if p == 0 {
        return Ok(Vec::new());
    }
    let scaled = Equilibrated::new(x, n, p);
    if scaled.cols.len() < p {
        return Err(RegressError::Singular);
    }
    let qr = QR::new(scaled.xs.clone());
    let r = qr.r();
    let sv = singular_values(r.clone()).ok_or(RegressError::Singular)?;
    let smax = sv.iter().copied().fold(0.0, f64::max);
    let smin = sv.iter().copied().fold(f64::INFINITY, f64::min);
    if sv.iter().any(|v| !v.is_finite()) || smin <= rank_tolerance(n, p) * smax {
        return Err(RegressError::Singular);
    }
    let sy = max_abs(y);
    if sy == 0.0 {
        return Ok(vec![0.0; p]);
    }
    let ys: Vec<f64> = y.iter().map(|v| v / sy).collect();
    let solve = |rhs: Vec<f64>| -> Option<DVector<f64>> {
        let mut qty = DVector::from_vec(rhs);
        qr.q_tr_mul(&mut qty);
        let top = DVector::from_iterator(p, qty.iter().take(p).copied());
        r.solve_upper_triangular(&top)
    };
    let mut bs = solve(ys.clone()).ok_or(RegressError::Singular)?;
    // One step of iterative refinement on the residual (cheap, O(n p)).
    let fit = &scaled.xs * &bs;
    let resid: Vec<f64> = ys.iter().zip(fit.iter()).map(|(v, f)| v - f).collect();
    if let Some(corr) = solve(resid) {
        if corr.iter().all(|c| c.is_finite()) {
            bs += corr;
        }
    }
    let mut b = vec![0.0; p];
    for (k, &j) in scaled.cols.iter().enumerate() {
        b[j] = bs[k] * sy / scaled.scale[k];
    }
    Ok(b)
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
            rho(y[i] - fit, tau)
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
    let design = Design::from_parts(&scaled.xs * &t, t.transpose() * scaled.transposed(x, p));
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
    let mut b = vec![0.0; p];
    for (k, &j) in scaled.cols.iter().enumerate() {
        b[j] = bs[k] * sy / scaled.scale[k];
    }
    Ok((b, stats))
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

fn check_tau(tau: f64) -> Result<(), RegressError> {
    if tau > 0.0 && tau < 1.0 {
        Ok(())
    } else {
        Err(RegressError::BadQuantile(tau))
    }
}

/// The pinball loss of one residual.
#[inline]
fn rho(u: f64, tau: f64) -> f64 {
    if u < 0.0 {
        (tau - 1.0) * u
    } else {
        tau * u
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// Relative singular-value threshold below which a direction counts as null.
fn rank_tolerance(n: usize, p: usize) -> f64 {
    (n.max(p) as f64) * f64::EPSILON * 4.0
}

/// Singular values of a small square matrix (`None` if the SVD fails).
fn singular_values(m: DMatrix<f64>) -> Option<Vec<f64>> {
    SVD::try_new(m, false, false, f64::EPSILON, 10_000)
        .map(|s| s.singular_values.as_slice().to_vec())
}

/// Dot product with several accumulators (lets the compiler vectorise).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (xa, xb) in ca.zip(cb) {
        for ((s, u), v) in acc.iter_mut().zip(xa).zip(xb) {
            *s += u * v;
        }
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// SplitMix64 step: a small, fixed, deterministic hash sequence.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut v = *state;
    v = (v ^ (v >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    v = (v ^ (v >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    v ^ (v >> 31)
}

/// Value of rank `k` (0-based) of `v` (by a copy and selection).
fn order_statistic(v: &[f64], k: usize) -> f64 {
    let mut tmp = v.to_vec();
    let k = k.min(tmp.len() - 1);
    *tmp.select_nth_unstable_by(k, f64::total_cmp).1
}

// ---------------------------------------------------------------------------
// Column equilibration and orthonormal basis
// ---------------------------------------------------------------------------

/// The design with its non-zero columns scaled to unit 2-norm (column-major).
struct Equilibrated {
    /// `n × m` scaled active columns.
    xs: DMatrix<f64>,
    /// Original index of each active column.
    cols: Vec<usize>,
    /// Scale divided out of each active column.
    scale: Vec<f64>,
    /// Per active column: (original index, exact power-of-two pre-factor, inverse scale).
    mult: Vec<(usize, f64, f64)>,
}

impl Equilibrated {
    fn new(x: &[f64], n: usize, p: usize) -> Self {
        let mut maxabs = vec![0.0f64; p];
        for row in x.chunks_exact(p) {
            for (m, v) in maxabs.iter_mut().zip(row) {
                *m = m.max(v.abs());
            }
        }
        // Column j is multiplied by pre[j] * inv[j]: pre is an exact power of
        // two lifting subnormal columns, so no factor overflows.
        let pre: Vec<f64> = maxabs
            .iter()
            .map(|&m| {
                if m > 0.0 && (1.0 / m).is_infinite() {
                    2f64.powi(600)
                } else {
                    1.0
                }
            })
            .collect();
        let mut inv: Vec<f64> = maxabs
            .iter()
            .zip(&pre)
            .map(|(&m, &e)| if m > 0.0 { 1.0 / (m * e) } else { 0.0 })
            .collect();
        // Norms of the columns divided by their max-abs: overflow-free.
        let mut ss = vec![0.0f64; p];
        for row in x.chunks_exact(p) {
            for (((s, v), e), iv) in ss.iter_mut().zip(row).zip(&pre).zip(&inv) {
                let t = v * e * iv;
                *s += t * t;
            }
        }
        let cols: Vec<usize> = (0..p).filter(|&j| maxabs[j] > 0.0).collect();
        let scale: Vec<f64> = cols.iter().map(|&j| maxabs[j] * ss[j].sqrt()).collect();
        for &j in &cols {
            inv[j] /= ss[j].sqrt();
        }
        let mult: Vec<(usize, f64, f64)> = cols.iter().map(|&j| (j, pre[j], inv[j])).collect();
        let mut xs = DMatrix::<f64>::zeros(n, cols.len());
        let data = xs.as_mut_slice();
        for (i, row) in x.chunks_exact(p).enumerate() {
            for (k, &(j, e, iv)) in mult.iter().enumerate() {
                data[k * n + i] = row[j] * e * iv;
            }
        }
        Equilibrated {
            xs,
            cols,
            scale,
            mult,
        }
    }

    /// The same scaled columns, transposed (`m × n`; row `i` of `Xs` contiguous).
    fn transposed(&self, x: &[f64], p: usize) -> DMatrix<f64> {
        let (n, m) = self.xs.shape();
        let mut xt = DMatrix::<f64>::zeros(m, n);
        for (row, out) in x.chunks_exact(p).zip(xt.as_mut_slice().chunks_exact_mut(m)) {
            for (o, &(j, e, iv)) in out.iter_mut().zip(&self.mult) {
                *o = row[j] * e * iv;
            }
        }
        xt
    }
}

/// `T = V_r S_r^{-1}` from `Xs = Q R`, `R = U S V'`, over the numerically
/// non-null directions: `Xs T` has orthonormal columns spanning the column
/// space of `Xs` (`m × r`, `r <= m`). `None` if the SVD fails.
fn orthonormalizer(xs: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let (n, m) = xs.shape();
    let svd = SVD::try_new(r_factor(xs), false, true, f64::EPSILON, 10_000)?;
    let v_t = svd.v_t.as_ref()?;
    let sv = &svd.singular_values;
    let smax = sv.iter().copied().fold(0.0, f64::max);
    let tol = rank_tolerance(n, m) * smax;
    let keep: Vec<usize> = (0..sv.len()).filter(|&k| sv[k] > tol).collect();
    let mut t = DMatrix::<f64>::zeros(m, keep.len());
    for (c, &k) in keep.iter().enumerate() {
        for j in 0..m {
            t[(j, c)] = v_t[(k, j)] / sv[k];
        }
    }
    t.iter().all(|v| v.is_finite()).then_some(t)
}

/// The triangular factor `R` of `Xs = Q R`, by Householder QR of row blocks
/// whose stacked factors are reduced again (a "tall-skinny" QR: the same `R`
/// up to signs, with the blocks kept in cache).
fn r_factor(xs: &DMatrix<f64>) -> DMatrix<f64> {
    let (n, m) = xs.shape();
    let block = 2048.max(4 * m);
    if n <= 2 * block {
        return QR::new(xs.clone()).r();
    }
    let blocks = n.div_ceil(block);
    let mut stacked = DMatrix::<f64>::zeros(blocks * m, m);
    let mut filled = 0;
    for b in 0..blocks {
        let start = b * block;
        let len = block.min(n - start);
        let rb = QR::new(xs.rows(start, len).into_owned()).r();
        stacked.rows_mut(filled, rb.nrows()).copy_from(&rb);
        filled += rb.nrows();
    }
    QR::new(stacked.rows(0, filled).into_owned()).r()
}

/// An `n × r` design with the products the solver needs.
struct Design {
    /// Column-major `n × r`.
    z: DMatrix<f64>,
    /// `Z'` as an `r × n` matrix: row `i` of `Z` is contiguous.
    zt: DMatrix<f64>,
    n: usize,
    r: usize,
}

impl Design {
    /// From `Z` and its transpose (computed separately, equal up to round-off).
    fn from_parts(z: DMatrix<f64>, zt: DMatrix<f64>) -> Self {
        let (n, r) = z.shape();
        debug_assert_eq!(zt.shape(), (r, n));
        Design { z, zt, n, r }
    }

    fn col(&self, j: usize) -> &[f64] {
        &self.z.as_slice()[j * self.n..(j + 1) * self.n]
    }

    fn row(&self, i: usize) -> &[f64] {
        &self.zt.as_slice()[i * self.r..(i + 1) * self.r]
    }

    /// `out = Z' v`.
    fn tr_mul(&self, v: &[f64], out: &mut [f64]) {
        for (j, o) in out.iter_mut().enumerate().take(self.r) {
            *o = dot(self.col(j), v);
        }
    }

    /// `out = Z u`.
    fn mul(&self, u: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        for (j, &c) in u.iter().enumerate().take(self.r) {
            if c != 0.0 {
                for (o, v) in out.iter_mut().zip(self.col(j)) {
                    *o += c * v;
                }
            }
        }
    }

    /// `g = Z' diag(d) Z`, using `w` (`n × r`) as scratch.
    fn weighted_gram(&self, d: &[f64], w: &mut DMatrix<f64>, g: &mut DMatrix<f64>) {
        let (n, r) = (self.n, self.r);
        let ws = w.as_mut_slice();
        for j in 0..r {
            for ((o, v), di) in ws[j * n..(j + 1) * n].iter_mut().zip(self.col(j)).zip(d) {
                *o = v * di;
            }
        }
        // Both operands have plain contiguous storage; for r > 5 nalgebra
        // hands this product to its optimised dgemm.
        g.gemm(1.0, &self.zt, &*w, 0.0);
        for j in 0..r {
            for k in (j + 1)..r {
                let s = 0.5 * (g[(j, k)] + g[(k, j)]);
                g[(j, k)] = s;
                g[(k, j)] = s;
            }
        }
    }

    /// A design of the given rows followed by `extra` rows (each of length `r`).
    fn gather(&self, rows: &[usize], extra: &[Vec<f64>]) -> Design {
        let m = rows.len() + extra.len();
        let r = self.r;
        let mut zt = DMatrix::<f64>::zeros(r, m);
        {
            let data = zt.as_mut_slice();
            for (k, &i) in rows.iter().enumerate() {
                data[k * r..(k + 1) * r].copy_from_slice(self.row(i));
            }
            for (k, e) in extra.iter().enumerate() {
                let k = rows.len() + k;
                data[k * r..(k + 1) * r].copy_from_slice(e);
            }
        }
        let z = zt.transpose();
        Design { z, zt, n: m, r }
    }
}

/// Cholesky of `g`, adding a growing ridge if it is not numerically positive definite.
fn robust_cholesky(g: &DMatrix<f64>) -> Option<Cholesky<f64, Dyn>> {
    if let Some(c) = Cholesky::new(g.clone()) {
        return Some(c);
    }
    let trace: f64 = (0..g.nrows())
        .map(|j| g[(j, j)].abs())
        .sum::<f64>()
        .max(f64::MIN_POSITIVE);
    let mut ridge = trace * 1e-14;
    for _ in 0..6 {
        let mut h = g.clone();
        for j in 0..h.nrows() {
            h[(j, j)] += ridge;
        }
        if let Some(c) = Cholesky::new(h) {
            return Some(c);
        }
        ridge *= 100.0;
    }
    None
}

// ---------------------------------------------------------------------------
// Frisch–Newton interior point
// ---------------------------------------------------------------------------

/// Maximum number of interior-point iterations per solve.
const MAX_ITER: usize = 100;
/// Largest fraction of the step to the boundary that is taken (near the end).
const MAX_STEP_FRACTION: f64 = 0.99995;
/// Smallest fraction of the step to the boundary (while the gap is large).
const MIN_STEP_FRACTION: f64 = 0.9;
/// Step fraction is `1 - ETA_GAP_FACTOR * relative gap`, clamped to the above.
const ETA_GAP_FACTOR: f64 = 10.0;
/// Relative duality gap at which the interior-point phase stops.
const GAP_TOL: f64 = 1e-10;
/// Relative duality gap still accepted when the iterations stall.
const ACCEPT_TOL: f64 = 1e-7;
/// Initial slack of the dual variables, relative to the mean |y|.
const INIT_DELTA: f64 = 0.1;
/// Maximum number of Gondzio centrality correctors per iteration.
const MAX_CORRECTORS: usize = 1;

/// A Newton direction.
struct Direction {
    db: Vec<f64>,
    /// `Z db`.
    t: Vec<f64>,
    da: Vec<f64>,
    dz: Vec<f64>,
    dw: Vec<f64>,
}

impl Direction {
    fn new(n: usize, r: usize) -> Self {
        Direction {
            db: vec![0.0; r],
            t: vec![0.0; n],
            da: vec![0.0; n],
            dz: vec![0.0; n],
            dw: vec![0.0; n],
        }
    }

    fn add(&mut self, other: &Direction) {
        fn acc(x: &mut [f64], y: &[f64]) {
            x.iter_mut().zip(y).for_each(|(a, b)| *a += b);
        }
        acc(&mut self.db, &other.db);
        acc(&mut self.t, &other.t);
        acc(&mut self.da, &other.da);
        acc(&mut self.dz, &other.dz);
        acc(&mut self.dw, &other.dw);
    }
}

/// Longest primal step keeping `a + alpha da > 0` and `s - alpha da > 0`,
/// where `da = da1 (+ da2)`.
fn primal_step(a: &[f64], s: &[f64], da1: &[f64], da2: Option<&[f64]>) -> f64 {
    let mut alpha = f64::INFINITY;
    for i in 0..a.len() {
        let d = da1[i] + da2.map_or(0.0, |v| v[i]);
        if d < 0.0 {
            alpha = alpha.min(-a[i] / d);
        } else if d > 0.0 {
            alpha = alpha.min(s[i] / d);
        }
    }
    alpha
}

/// Longest dual step keeping `z + alpha dz > 0` and `w + alpha dw > 0`,
/// where `(dz, dw) = (dz1, dw1) (+ extra)`.
fn dual_step(
    z: &[f64],
    w: &[f64],
    dz1: &[f64],
    dw1: &[f64],
    extra: Option<(&[f64], &[f64])>,
) -> f64 {
    let mut alpha = f64::INFINITY;
    for i in 0..z.len() {
        let (ez, ew) = extra.map_or((0.0, 0.0), |(ez, ew)| (ez[i], ew[i]));
        let dz = dz1[i] + ez;
        let dw = dw1[i] + ew;
        if dz < 0.0 {
            alpha = alpha.min(-z[i] / dz);
        }
        if dw < 0.0 {
            alpha = alpha.min(-w[i] / dw);
        }
    }
    alpha
}

/// Result of one interior-point solve.
struct IpmSolution {
    /// Best coefficients found (smallest pinball loss).
    beta: Vec<f64>,
    /// Pinball loss of `beta` (upper bound on the optimum).
    upper: f64,
    /// Best certified lower bound on the optimum (`-inf` if none).
    lower: f64,
    /// The feasible primal point attaining `lower` (empty if none).
    a: Vec<f64>,
    /// Absolute slack allowed in the gap test.
    abs_tol: f64,
    /// Constant part of the objective excluded from the relative scale.
    offset: f64,
    iterations: usize,
}

impl IpmSolution {
    fn converged(&self, tol: f64) -> bool {
        gap_ok(
            self.upper - self.offset,
            self.lower - self.offset,
            tol,
            self.abs_tol,
        )
    }
}

/// Whether `upper - lower` is within `tol` (relative) plus `abs_tol`.
fn gap_ok(upper: f64, lower: f64, tol: f64, abs_tol: f64) -> bool {
    lower.is_finite() && upper - lower <= tol * upper.abs().max(lower.abs()) + abs_tol
}

/// Solves the quantile LP for the design `Z` and target `y`.
///
/// Primal (the bounded dual of the regression LP): `max y'a` s.t.
/// `Z'a = (1 - tau) Z'1`, `a + s = 1`, `a, s >= 0`. Its dual: `beta` free and
/// `z, w >= 0` with `Z beta + w - z = y`, so `w - z` is the residual.
/// Complementarity `a z = s w = mu` is driven to zero by Mehrotra
/// predictor–corrector steps with Gondzio centrality correctors. Every
/// iterate is certified: the pinball loss of `beta` bounds the optimum from
/// above, and `y'a - (1 - tau) 1'y` of a feasible `a` from below.
fn frisch_newton(design: &Design, y: &[f64], tau: f64, offset: f64) -> IpmSolution {
    let (n, r) = (design.n, design.r);
    let nf = n as f64;
    let scale_y: f64 = y.iter().map(|v| v.abs()).sum();
    let abs_tol = 1e-13 * scale_y.max(f64::MIN_POSITIVE);

    // bc = (1 - tau) Z'1
    let ones = vec![1.0; n];
    let mut bc = vec![0.0; r];
    design.tr_mul(&ones, &mut bc);
    bc.iter_mut().for_each(|v| *v *= 1.0 - tau);
    let feas_tol = 1e-12 * (max_abs(&bc) + 1.0);

    // Start: a = 1 - tau (primal feasible), beta = 0, w - z = y, both >= delta.
    let mut a = vec![1.0 - tau; n];
    let mut s = vec![tau; n];
    let mut beta = vec![0.0; r];
    let mut fit = vec![0.0; n];
    let delta = (scale_y / nf * INIT_DELTA).max(1e-12);
    let mut z: Vec<f64> = y.iter().map(|v| (-v).max(0.0) + delta).collect();
    let mut w: Vec<f64> = y.iter().map(|v| v.max(0.0) + delta).collect();

    let mut ia = vec![0.0; n];
    let mut is = vec![0.0; n];
    let mut d = vec![0.0; n];
    let mut rd = vec![0.0; n];
    let mut rxz = vec![0.0; n];
    let mut rsw = vec![0.0; n];
    let mut g = vec![0.0; n];
    let mut rp = vec![0.0; r];
    let mut rhs = vec![0.0; r];
    let mut wbuf = DMatrix::zeros(n, r);
    let mut gram = DMatrix::zeros(r, r);
    let mut aff = Direction::new(n, r);
    let mut dir = Direction::new(n, r);
    let mut corr = Direction::new(n, r);

    let mut best_beta = beta.clone();
    let mut best_upper = f64::INFINITY;
    let mut best_lower = f64::NEG_INFINITY;
    let mut best_a = Vec::new();
    let mut iterations = 0;
    let mut stalls = 0;

    loop {
        let upper: f64 = y.iter().zip(&fit).map(|(v, f)| rho(v - f, tau)).sum();
        let lower: f64 = y.iter().zip(&a).map(|(v, ai)| v * (ai - (1.0 - tau))).sum();
        if upper < best_upper {
            best_upper = upper;
            best_beta.copy_from_slice(&beta);
        }
        design.tr_mul(&a, &mut rp);
        for (p, b) in rp.iter_mut().zip(&bc) {
            *p = b - *p;
        }
        if max_abs(&rp) <= feas_tol && lower > best_lower {
            best_lower = lower;
            best_a.clone_from(&a);
        }
        if gap_ok(best_upper - offset, best_lower - offset, GAP_TOL, abs_tol)
            || iterations >= MAX_ITER
            || stalls >= 3
        {
            break;
        }
        iterations += 1;
        // Step fraction: cautious while the gap is large, bold near the end.
        let rel_gap = if best_lower.is_finite() {
            let scale = (best_upper - offset).abs().max(f64::MIN_POSITIVE);
            ((best_upper - best_lower) / scale).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let eta = (1.0 - ETA_GAP_FACTOR * rel_gap).clamp(MIN_STEP_FRACTION, MAX_STEP_FRACTION);

        let mut gap = 0.0;
        for i in 0..n {
            ia[i] = 1.0 / a[i];
            is[i] = 1.0 / s[i];
            d[i] = 1.0 / (z[i] * ia[i] + w[i] * is[i]);
            rd[i] = y[i] - fit[i] - w[i] + z[i];
            gap += a[i] * z[i] + s[i] * w[i];
        }
        let mu = gap / (2.0 * nf);
        design.weighted_gram(&d, &mut wbuf, &mut gram);
        let Some(chol) = robust_cholesky(&gram) else {
            break;
        };
        // Newton direction for complementarity residuals (rxz, rsw); the
        // feasibility residuals rd, rp are included when `with_res`.
        // Eliminating dz, dw: (z/a + w/s) da = g - Z db, Z'da = rp, so
        // (Z' D Z) db = Z' D g - rp with D = diag(1 / (z/a + w/s)).
        let newton = |rxz: &[f64],
                      rsw: &[f64],
                      with_res: bool,
                      g: &mut [f64],
                      rhs: &mut [f64],
                      out: &mut Direction| {
            for i in 0..n {
                let base = if with_res { rd[i] } else { 0.0 };
                g[i] = d[i] * (base - rsw[i] * is[i] + rxz[i] * ia[i]);
            }
            design.tr_mul(g, rhs);
            if with_res {
                for (h, p) in rhs.iter_mut().zip(&rp) {
                    *h -= p;
                }
            }
            let db = chol.solve(&DVector::from_column_slice(rhs));
            out.db.copy_from_slice(db.as_slice());
            design.mul(&out.db, &mut out.t);
            for i in 0..n {
                let da = g[i] - d[i] * out.t[i];
                out.da[i] = da;
                out.dz[i] = (rxz[i] - z[i] * da) * ia[i];
                out.dw[i] = (rsw[i] + w[i] * da) * is[i];
            }
        };

        // Predictor (affine scaling).
        for i in 0..n {
            rxz[i] = -a[i] * z[i];
            rsw[i] = -s[i] * w[i];
        }
        newton(&rxz, &rsw, true, &mut g, &mut rhs, &mut aff);
        let ap = primal_step(&a, &s, &aff.da, None).min(1.0);
        let ad = dual_step(&z, &w, &aff.dz, &aff.dw, None).min(1.0);
        let mut gap_aff = 0.0;
        for i in 0..n {
            gap_aff += (a[i] + ap * aff.da[i]) * (z[i] + ad * aff.dz[i])
                + (s[i] - ap * aff.da[i]) * (w[i] + ad * aff.dw[i]);
        }
        let sigma = (gap_aff / gap).clamp(0.0, 1.0).powi(3);
        let target = sigma * mu;

        // Corrector (centring + second-order term).
        for i in 0..n {
            rxz[i] = target - a[i] * z[i] - aff.da[i] * aff.dz[i];
            rsw[i] = target - s[i] * w[i] + aff.da[i] * aff.dw[i];
        }
        newton(&rxz, &rsw, true, &mut g, &mut rhs, &mut dir);
        let mut ap = (eta * primal_step(&a, &s, &dir.da, None)).min(1.0);
        let mut ad = (eta * dual_step(&z, &w, &dir.dz, &dir.dw, None)).min(1.0);

        // Gondzio centrality correctors: aim at a longer step and push the
        // complementarity products of that trial point into
        // [0.1, 10] * target.
        for _ in 0..MAX_CORRECTORS {
            if ap >= 1.0 && ad >= 1.0 {
                break;
            }
            let tp = (1.5 * ap + 0.1).min(1.0);
            let td = (1.5 * ad + 0.1).min(1.0);
            let (lo, hi) = (0.1 * target, 10.0 * target);
            let fix = |v: f64| {
                if v < lo {
                    lo - v
                } else if v > hi {
                    (hi - v).max(-hi)
                } else {
                    0.0
                }
            };
            for i in 0..n {
                let an = a[i] + tp * dir.da[i];
                let sn = s[i] - tp * dir.da[i];
                let zn = z[i] + td * dir.dz[i];
                let wn = w[i] + td * dir.dw[i];
                rxz[i] = fix(an * zn);
                rsw[i] = fix(sn * wn);
            }
            newton(&rxz, &rsw, false, &mut g, &mut rhs, &mut corr);
            let ap2 = (eta * primal_step(&a, &s, &dir.da, Some(&corr.da))).min(1.0);
            let ad2 =
                (eta * dual_step(&z, &w, &dir.dz, &dir.dw, Some((&corr.dz, &corr.dw)))).min(1.0);
            if ap2 + ad2 >= ap + ad + 0.05 * ((tp - ap) + (td - ad)) {
                dir.add(&corr);
                ap = ap2;
                ad = ad2;
            } else {
                break;
            }
        }
        if !(ap.is_finite() && ad.is_finite()) || dir.db.iter().any(|v| !v.is_finite()) {
            break;
        }
        if ap < 1e-12 && ad < 1e-12 {
            stalls += 1;
        }
        for i in 0..n {
            a[i] += ap * dir.da[i];
            s[i] -= ap * dir.da[i];
            z[i] += ad * dir.dz[i];
            w[i] += ad * dir.dw[i];
            fit[i] += ad * dir.t[i];
        }
        for (b, v) in beta.iter_mut().zip(&dir.db) {
            *b += ad * v;
        }
    }

    // The loop tracked Z beta incrementally: evaluate the best beta afresh.
    design.mul(&best_beta, &mut fit);
    best_upper = y.iter().zip(&fit).map(|(v, f)| rho(v - f, tau)).sum();
    // Purification: try the vertex through the r most "basic" observations.
    for i in 0..n {
        d[i] = 1.0 / (z[i] / a[i] + w[i] / s[i]);
    }
    if let Some(vb) = vertex_through_basic(design, y, &d) {
        design.mul(&vb, &mut fit);
        let upper: f64 = y.iter().zip(&fit).map(|(v, f)| rho(v - f, tau)).sum();
        if upper <= best_upper {
            best_upper = upper;
            best_beta = vb;
        }
    }

    IpmSolution {
        beta: best_beta,
        upper: best_upper,
        lower: best_lower,
        a: best_a,
        abs_tol,
        offset,
        iterations,
    }
}

/// Solves `Z_h beta = y_h` for `r` linearly independent observations of
/// largest weight `d` (the interior-point estimate of the optimal basis).
fn vertex_through_basic(design: &Design, y: &[f64], d: &[f64]) -> Option<Vec<f64>> {
    let (n, r) = (design.n, design.r);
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

// ---------------------------------------------------------------------------
// Portnoy–Koenker preprocessing
// ---------------------------------------------------------------------------

/// Reduced solves (fix-up rounds) before giving up on preprocessing.
const MAX_ROUNDS: usize = 4;
/// Subsample size factor: `m = SUB_FACTOR sqrt(r) n^(2/3)`.
const SUB_FACTOR: f64 = 0.8;
/// Rows kept near the subsample fit, as a multiple of `m`.
const KEEP_FACTOR: f64 = 2.0;
/// Distance of a glob's pseudo-target beyond the subsample fit, relative to
/// the group's total absolute residual.
const GLOB_MARGIN: f64 = 10.0;

/// Solves via a subsample and globbed reduced problems (Portnoy & Koenker
/// 1997); `None` if the full problem should be solved directly (too small,
/// or preprocessing could not certify its answer). On success the returned
/// `beta` is certified optimal for the full LP. Also returns the number of
/// interior-point iterations spent.
fn solve_preprocessed(design: &Design, y: &[f64], tau: f64) -> (Option<Vec<f64>>, usize) {
    let (n, r) = (design.n, design.r);
    let nf = n as f64;
    let m = (SUB_FACTOR * (r as f64).sqrt() * nf.powf(2.0 / 3.0)).ceil() as usize;
    let m = m.max(20 * r);
    if (m as f64) * (1.0 + KEEP_FACTOR) > 0.5 * nf {
        return (None, 0);
    }
    let mut iterations = 0;

    // Deterministic subsample (partial Fisher–Yates with a fixed-seed hash).
    let mut idx: Vec<usize> = (0..n).collect();
    let mut state = 0x5EED_0F0A_11CE_u64;
    for k in 0..m {
        let j = k + (splitmix64(&mut state) % (n - k) as u64) as usize;
        idx.swap(k, j);
    }
    let mut sub = idx[..m].to_vec();
    sub.sort_unstable();
    let sub_y: Vec<f64> = sub.iter().map(|&i| y[i]).collect();
    let sol = frisch_newton(&design.gather(&sub, &[]), &sub_y, tau, 0.0);
    iterations += sol.iterations;
    if !sol.converged(ACCEPT_TOL) {
        return (None, iterations);
    }
    let beta_sub = sol.beta;

    // Residuals of the subsample fit, standardised by the row norms of Z
    // (proportional to the standard error of the fitted value).
    let mut fit_sub = vec![0.0; n];
    design.mul(&beta_sub, &mut fit_sub);
    let u: Vec<f64> = (0..n)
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
        .collect();
    // side: -1 globbed below, +1 globbed above, 0 kept.
    let classify = |keep: f64, forced: &[bool]| -> Vec<i8> {
        let lo_q = tau - keep / (2.0 * nf);
        let hi_q = tau + keep / (2.0 * nf);
        let k_lo = if lo_q > 0.0 {
            order_statistic(&u, (lo_q * nf) as usize)
        } else {
            f64::NEG_INFINITY
        };
        let k_hi = if hi_q < 1.0 {
            order_statistic(&u, (hi_q * nf) as usize)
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
    };
    let mut keep = KEEP_FACTOR * m as f64;
    let mut forced = vec![false; n];
    let mut side = classify(keep, &forced);

    let abs_tol = 1e-13 * y.iter().map(|v| v.abs()).sum::<f64>();
    let mut fit = vec![0.0; n];
    for _ in 0..MAX_ROUNDS {
        let kept: Vec<usize> = (0..n).filter(|&i| side[i] == 0).collect();
        // Each glob is one pseudo-row: x = the sum of its rows, and y placed
        // GLOB_MARGIN times the group's total absolute residual beyond the
        // subsample fit, so that its residual keeps its sign and its pinball
        // term is linear in beta, like the sum of its rows' terms.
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
                sum_abs += (y[i] - fit_sub[i]).abs();
            }
            if any {
                let at_sub: f64 = sum.iter().zip(&beta_sub).map(|(a, b)| a * b).sum();
                let lambda =
                    at_sub + f64::from(sgn) * (GLOB_MARGIN * sum_abs + abs_tol.max(1e-300));
                // Excess of the glob's pinball term over its rows' terms.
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
        let sol = frisch_newton(&red, &red_y, tau, offset);
        iterations += sol.iterations;
        if sol.a.is_empty() {
            return (None, iterations);
        }
        // The reduced dual point, with each glob's `a` shared by its rows, is
        // feasible for the full problem: its full objective bounds the
        // optimum from below, and the full pinball loss of beta from above.
        let mut lower: f64 = kept
            .iter()
            .zip(&sol.a)
            .map(|(&i, ai)| y[i] * (ai - (1.0 - tau)))
            .sum();
        for (k, sum_y) in glob_sum_y.iter().enumerate() {
            lower += sum_y * (sol.a[kept.len() + k] - (1.0 - tau));
        }
        design.mul(&sol.beta, &mut fit);
        let upper: f64 = y.iter().zip(&fit).map(|(v, f)| rho(v - f, tau)).sum();
        if gap_ok(upper, lower, GAP_TOL, abs_tol) {
            return (Some(sol.beta), iterations);
        }
        // Rows whose residual sign contradicts their glob go back in.
        let mut bad = 0usize;
        for i in 0..n {
            let res = y[i] - fit[i];
            if (side[i] == 1 && res < 0.0) || (side[i] == -1 && res > 0.0) {
                forced[i] = true;
                side[i] = 0;
                bad += 1;
            }
        }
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
            side = classify(keep, &forced);
        }
    }
    (None, iterations)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::time::Instant;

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
    fn stress_problem(
        rng: &mut ChaCha8Rng,
        n: usize,
        p: usize,
        kind: usize,
    ) -> (Vec<f64>, Vec<f64>) {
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
}
