//! Column equilibration and the Householder-QR factors built on it: the `R`
//! of a tall matrix (blocked, "tall-skinny") and an orthonormaliser of its
//! column space.

use nalgebra::{DMatrix, QR, SVD};

/// Relative singular-value threshold below which a direction of an `n × p` matrix counts as null.
pub fn rank_tolerance(n: usize, p: usize) -> f64 {
    (n.max(p) as f64) * f64::EPSILON * 4.0
}

/// A row-major matrix with its non-zero columns scaled to unit 2-norm (column-major).
pub struct Equilibrated {
    /// `n × m` scaled active columns.
    pub xs: DMatrix<f64>,
    /// Original index of each active column.
    pub cols: Vec<usize>,
    /// Scale divided out of each active column.
    pub scale: Vec<f64>,
    /// Per active column: (original index, exact power-of-two pre-factor, inverse scale).
    mult: Vec<(usize, f64, f64)>,
    /// Number of original columns.
    width: usize,
}

impl Equilibrated {
    /// Scales the columns of the row-major `n × p` matrix `x`, overflow-free
    /// (subnormal columns are first lifted by an exact power of two).
    pub fn new(x: &[f64], n: usize, p: usize) -> Self {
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
            width: p,
        }
    }

    /// The same scaled columns of `x` (the matrix given to [`Equilibrated::new`]),
    /// transposed: `m × n`, row `i` of `Xs` contiguous.
    pub fn transposed(&self, x: &[f64]) -> DMatrix<f64> {
        let (n, m) = self.xs.shape();
        let mut xt = DMatrix::<f64>::zeros(m, n);
        for (row, out) in x
            .chunks_exact(self.width)
            .zip(xt.as_mut_slice().chunks_exact_mut(m))
        {
            for (o, &(j, e, iv)) in out.iter_mut().zip(&self.mult) {
                *o = row[j] * e * iv;
            }
        }
        xt
    }

    /// Coefficients of the original columns from coefficients `bs` of the
    /// scaled active ones, times `factor` (0 for all-zero columns).
    pub fn unscale(&self, bs: &[f64], factor: f64) -> Vec<f64> {
        let mut b = vec![0.0; self.width];
        for (k, &j) in self.cols.iter().enumerate() {
            b[j] = bs[k] * factor / self.scale[k];
        }
        b
    }
}

/// `T = V_r S_r^{-1}` from `Xs = Q R`, `R = U S V'`, over the numerically
/// non-null directions: `Xs T` has orthonormal columns spanning the column
/// space of `Xs` (`m × r`, `r <= m`). `None` if the SVD fails.
pub fn orthonormalizer(xs: &DMatrix<f64>) -> Option<DMatrix<f64>> {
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
pub fn r_factor(xs: &DMatrix<f64>) -> DMatrix<f64> {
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
