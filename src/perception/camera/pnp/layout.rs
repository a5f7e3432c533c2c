//! The geometry of the world points: principal axes, collinearity and
//! planarity, which choose the closed-form starts.

use nalgebra::{Matrix3, Point3, Vector3};

use super::{COLLINEAR_RATIO, MAX_NITER};
use crate::numeric::above;

/// Twice the area of a 3D triangle relative to its longest side squared.
pub(super) fn triangle_ratio(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> f64 {
    let (ab, ac, bc) = (b - a, c - a, c - b);
    let longest = ab
        .norm_squared()
        .max(ac.norm_squared())
        .max(bc.norm_squared());
    if longest > 0.0 {
        ab.cross(&ac).norm() / longest
    } else {
        0.0
    }
}

/// Principal axes of a point set.
pub(super) struct Layout {
    /// Centroid.
    pub(super) centroid: Vector3<f64>,
    /// Principal axes as columns, extents descending, right-handed.
    pub(super) axes: Matrix3<f64>,
    /// RMS extents along the axes, descending.
    pub(super) extent: [f64; 3],
}

impl Layout {
    /// The principal axes of `points`; `None` if empty, non-finite or the eigen-decomposition fails.
    pub(super) fn of(points: &[Point3<f64>]) -> Option<Layout> {
        if points.is_empty() {
            return None;
        }
        let n = points.len() as f64;
        let centroid = points.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
        let mut cov = Matrix3::<f64>::zeros();
        for p in points {
            let d = p.coords - centroid;
            for i in 0..3 {
                for j in 0..3 {
                    cov[(i, j)] += d[i] * d[j] / n;
                }
            }
        }
        if !cov.iter().all(|v| v.is_finite()) {
            return None;
        }
        let eig = cov.try_symmetric_eigen(f64::EPSILON, MAX_NITER)?;
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let e1 = eig
            .eigenvectors
            .column(order[0])
            .into_owned()
            .try_normalize(0.0)?;
        let e2 = eig.eigenvectors.column(order[1]).into_owned();
        let e2 = (e2 - e1 * e1.dot(&e2)).try_normalize(0.0)?;
        let e3 = e1.cross(&e2);
        let extent = order.map(|i| eig.eigenvalues[i].max(0.0).sqrt());
        Some(Layout {
            centroid,
            axes: Matrix3::from_columns(&[e1, e2, e3]),
            extent,
        })
    }

    /// Whether the second extent is negligible (collinear or coincident points).
    pub(super) fn is_collinear(&self) -> bool {
        !above(self.extent[0], 0.0) || !above(self.extent[1], COLLINEAR_RATIO * self.extent[0])
    }

    /// Third over first extent: 0 for coplanar points.
    pub(super) fn planarity(&self) -> f64 {
        self.extent[2] / self.extent[0]
    }
}
