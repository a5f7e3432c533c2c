//! Cholesky factorisation that survives a matrix that is positive
//! semi-definite only up to round-off.

use nalgebra::{Cholesky, DMatrix, Dyn};

/// Cholesky of `g`, adding a growing ridge if it is not numerically positive definite.
pub fn robust_cholesky(g: &DMatrix<f64>) -> Option<Cholesky<f64, Dyn>> {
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
