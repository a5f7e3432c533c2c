//! Dense linear solves: Gaussian elimination, and the two least-squares
//! solvers side by side.
//!
//! There are two least-squares solvers because they serve different sizes
//! and give different (both correct) round-off: [`least_squares_normal`]
//! forms the normal equations of a handful of rows and columns (PnP's EPnP
//! weights: a 6 × ≤ 6 system, where squaring the condition number costs
//! nothing that matters and the speed does), while [`least_squares_qr`]
//! never forms them (regression designs of thousands of rows with columns of
//! wildly different scales, where it would).

use nalgebra::{DVector, QR};

use super::qr::{rank_tolerance, Equilibrated};
use super::svd::singular_values;
use super::{above, max_abs};

/// Solves the dense `n × n` system `a x = b` (row-major `a`) in place by Gaussian
/// elimination with partial pivoting, leaving `x` in `b`; `None` if singular.
pub fn solve_dense(a: &mut [f64], b: &mut [f64], n: usize) -> Option<()> {
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !above(scale, 0.0) || !scale.is_finite() {
        return None;
    }
    for col in 0..n {
        let piv =
            (col..n).max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))?;
        if !above(a[piv * n + col].abs(), 1e-14 * scale) {
            return None;
        }
        if piv != col {
            for c in 0..n {
                a.swap(piv * n + c, col * n + c);
            }
            b.swap(piv, col);
        }
        for row in col + 1..n {
            let f = a[row * n + col] / a[col * n + col];
            if f != 0.0 {
                for c in col..n {
                    a[row * n + c] -= f * a[col * n + c];
                }
                b[row] -= f * b[col];
            }
        }
    }
    for col in (0..n).rev() {
        let mut s = b[col];
        for c in col + 1..n {
            s -= a[col * n + c] * b[c];
        }
        b[col] = s / a[col * n + col];
    }
    b.iter().all(|v| v.is_finite()).then_some(())
}

/// Least squares `min |A x − y|` for a few `rows` of length `k`, by the normal
/// equations and [`solve_dense`]; `None` if they are singular.
pub fn least_squares_normal(rows: &[Vec<f64>], rhs: &[f64], k: usize) -> Option<Vec<f64>> {
    let mut ata = vec![0.0; k * k];
    let mut aty = vec![0.0; k];
    for (r, y) in rows.iter().zip(rhs) {
        for i in 0..k {
            aty[i] += r[i] * y;
            for j in 0..k {
                ata[i * k + j] += r[i] * r[j];
            }
        }
    }
    solve_dense(&mut ata, &mut aty, k)?;
    Some(aty)
}

/// Least squares `min ||X b − y||²` for a finite row-major `n × p` `x`
/// (`n = y.len() ≥ p`), by a Householder QR of the column-equilibrated matrix,
/// an SVD rank check of its `R` and one step of iterative refinement; `None`
/// if `X` is numerically rank deficient.
pub fn least_squares_qr(x: &[f64], p: usize, y: &[f64]) -> Option<Vec<f64>> {
    let n = y.len();
    if p == 0 {
        return Some(Vec::new());
    }
    let scaled = Equilibrated::new(x, n, p);
    if scaled.cols.len() < p {
        return None;
    }
    let qr = QR::new(scaled.xs.clone());
    let r = qr.r();
    let sv = singular_values(r.clone())?;
    let smax = sv.iter().copied().fold(0.0, f64::max);
    let smin = sv.iter().copied().fold(f64::INFINITY, f64::min);
    if sv.iter().any(|v| !v.is_finite()) || smin <= rank_tolerance(n, p) * smax {
        return None;
    }
    let sy = max_abs(y);
    if sy == 0.0 {
        return Some(vec![0.0; p]);
    }
    let ys: Vec<f64> = y.iter().map(|v| v / sy).collect();
    let solve = |rhs: Vec<f64>| -> Option<DVector<f64>> {
        let mut qty = DVector::from_vec(rhs);
        qr.q_tr_mul(&mut qty);
        let top = DVector::from_iterator(p, qty.iter().take(p).copied());
        r.solve_upper_triangular(&top)
    };
    let mut bs = solve(ys.clone())?;
    // One step of iterative refinement on the residual (cheap, O(n p)).
    let fit = &scaled.xs * &bs;
    let resid: Vec<f64> = ys.iter().zip(fit.iter()).map(|(v, f)| v - f).collect();
    if let Some(corr) = solve(resid) {
        if corr.iter().all(|c| c.is_finite()) {
            bs += corr;
        }
    }
    Some(scaled.unscale(bs.as_slice(), sy))
}
