//! Singular values: a one-sided Jacobi SVD for the null vector of a small
//! matrix, and the singular values of a square one.

use nalgebra::{DMatrix, SVD};

/// Singular values of a small square matrix (`None` if the SVD fails).
pub fn singular_values(m: DMatrix<f64>) -> Option<Vec<f64>> {
    SVD::try_new(m, false, false, f64::EPSILON, 10_000)
        .map(|s| s.singular_values.as_slice().to_vec())
}

/// The unit right singular vector of the smallest singular value of the matrix
/// with these rows, by one-sided (Hestenes) Jacobi: accurate without squaring the
/// condition number, and valid for fewer rows than columns.
pub fn smallest_right_singular<const N: usize>(rows: &[[f64; N]]) -> Option<[f64; N]> {
    if rows.iter().flatten().any(|v| !v.is_finite()) {
        return None;
    }
    let mut cols: Vec<Vec<f64>> = (0..N)
        .map(|j| rows.iter().map(|r| r[j]).collect())
        .collect();
    let mut v = [[0.0; N]; N];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    // Columns this small (squared, relative to the whole matrix) count as zero.
    let negligible = 1e-30 * cols.iter().map(|c| dot(c, c)).sum::<f64>();
    for _sweep in 0..80 {
        let mut rotated = false;
        for p in 0..N {
            for q in p + 1..N {
                let alpha = dot(&cols[p], &cols[p]);
                let beta = dot(&cols[q], &cols[q]);
                let gamma = dot(&cols[p], &cols[q]);
                if alpha <= negligible
                    || beta <= negligible
                    || gamma.abs() <= 1e-15 * (alpha * beta).sqrt()
                {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                let (cp, cq) = {
                    let (lo, hi) = cols.split_at_mut(q);
                    (&mut lo[p], &mut hi[0])
                };
                for (x, y) in cp.iter_mut().zip(cq.iter_mut()) {
                    let (a, b) = (*x, *y);
                    *x = c * a - s * b;
                    *y = s * a + c * b;
                }
                for row in v.iter_mut() {
                    let (a, b) = (row[p], row[q]);
                    row[p] = c * a - s * b;
                    row[q] = s * a + c * b;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    let jmin =
        (0..N).min_by(|&a, &b| dot(&cols[a], &cols[a]).total_cmp(&dot(&cols[b], &cols[b])))?;
    let out: [f64; N] = std::array::from_fn(|i| v[i][jmin]);
    out.iter().all(|x| x.is_finite()).then_some(out)
}
