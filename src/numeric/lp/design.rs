//! The LP's constraint matrix `Z` (`n × r`, `n ≥ r`), held in both layouts.

use nalgebra::DMatrix;

use crate::numeric::dot;

/// An `n × r` matrix `Z` with the products the interior-point solver needs.
pub struct Design {
    /// Column-major `n × r`.
    z: DMatrix<f64>,
    /// `Z'` as an `r × n` matrix: row `i` of `Z` is contiguous.
    zt: DMatrix<f64>,
    n: usize,
    r: usize,
}

impl Design {
    /// From `Z` and its transpose (computed separately, equal up to round-off).
    pub fn from_parts(z: DMatrix<f64>, zt: DMatrix<f64>) -> Self {
        let (n, r) = z.shape();
        debug_assert_eq!(zt.shape(), (r, n));
        Design { z, zt, n, r }
    }

    /// The number of rows `n`.
    pub fn nrows(&self) -> usize {
        self.n
    }

    /// The number of columns `r`.
    pub fn ncols(&self) -> usize {
        self.r
    }

    fn col(&self, j: usize) -> &[f64] {
        &self.z.as_slice()[j * self.n..(j + 1) * self.n]
    }

    /// Row `i` of `Z` (length `r`).
    pub fn row(&self, i: usize) -> &[f64] {
        &self.zt.as_slice()[i * self.r..(i + 1) * self.r]
    }

    /// `out = Z' v`.
    pub fn tr_mul(&self, v: &[f64], out: &mut [f64]) {
        for (j, o) in out.iter_mut().enumerate().take(self.r) {
            *o = dot(self.col(j), v);
        }
    }

    /// `out = Z u`.
    pub fn mul(&self, u: &[f64], out: &mut [f64]) {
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
    pub fn weighted_gram(&self, d: &[f64], w: &mut DMatrix<f64>, g: &mut DMatrix<f64>) {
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
    pub fn gather(&self, rows: &[usize], extra: &[Vec<f64>]) -> Design {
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
