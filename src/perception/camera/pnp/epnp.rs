//! Non-planar starts: EPnP (four PCA control points, barycentric
//! coordinates, the kernel of the projection equations, kernel weights from
//! the control-point distances).

use nalgebra::{Point3, SMatrix, SVector, Vector2, Vector3};

use super::layout::Layout;
use super::orient::absolute_orientation;
use super::{Pose, MAX_NITER};
use crate::numeric::above;
use crate::numeric::dense::least_squares_normal;

/// Pairs of control points.
const PAIRS: [(usize, usize); 6] = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];

/// EPnP candidate poses, one per kernel dimension 1–4.
pub(super) fn epnp_starts(world: &[Point3<f64>], norm: &[Vector2<f64>], lay: &Layout) -> Vec<Pose> {
    let mut out = Vec::new();
    if world.len() < 4 || !above(lay.extent[2], 0.0) {
        return out;
    }
    let axis = |j: usize| lay.axes.column(j).into_owned();
    let c = lay.centroid;
    let cw = [
        c,
        c + axis(0) * lay.extent[0],
        c + axis(1) * lay.extent[1],
        c + axis(2) * lay.extent[2],
    ];
    let alphas: Vec<[f64; 4]> = world
        .iter()
        .map(|p| {
            let d = p.coords - c;
            let a = [0, 1, 2].map(|j| axis(j).dot(&d) / lay.extent[j]);
            [1.0 - a[0] - a[1] - a[2], a[0], a[1], a[2]]
        })
        .collect();
    let mut mtm = SMatrix::<f64, 12, 12>::zeros();
    for (al, m) in alphas.iter().zip(norm) {
        let mut r1 = [0.0; 12];
        let mut r2 = [0.0; 12];
        for j in 0..4 {
            r1[3 * j] = al[j];
            r1[3 * j + 2] = -al[j] * m.x;
            r2[3 * j + 1] = al[j];
            r2[3 * j + 2] = -al[j] * m.y;
        }
        for a in 0..12 {
            for b in 0..12 {
                mtm[(a, b)] += r1[a] * r1[b] + r2[a] * r2[b];
            }
        }
    }
    if !mtm.iter().all(|v| v.is_finite()) {
        return out;
    }
    let Some(eig) = mtm.try_symmetric_eigen(f64::EPSILON, MAX_NITER) else {
        return out;
    };
    let mut order: Vec<usize> = (0..12).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let kernel: Vec<SVector<f64, 12>> = order[..4]
        .iter()
        .map(|&i| eig.eigenvectors.column(i).into_owned())
        .collect();
    let ctrl = |v: &SVector<f64, 12>, a: usize| Vector3::new(v[3 * a], v[3 * a + 1], v[3 * a + 2]);
    let rho: Vec<f64> = PAIRS
        .iter()
        .map(|&(a, b)| (cw[a] - cw[b]).norm_squared())
        .collect();
    // d[k][pair]: difference of kernel vector k between the pair's control points.
    let d: Vec<Vec<Vector3<f64>>> = kernel
        .iter()
        .map(|v| {
            PAIRS
                .iter()
                .map(|&(a, b)| ctrl(v, a) - ctrl(v, b))
                .collect()
        })
        .collect();
    for nk in 1..=4 {
        let Some(betas) = epnp_betas(&d, &rho, nk) else {
            continue;
        };
        let betas = epnp_gauss_newton(&d, &rho, betas);
        let mut x = SVector::<f64, 12>::zeros();
        for (b, v) in betas.iter().zip(&kernel) {
            x += v * *b;
        }
        let cc = [0, 1, 2, 3].map(|a| ctrl(&x, a));
        let mut cam: Vec<Vector3<f64>> = alphas
            .iter()
            .map(|al| cc[0] * al[0] + cc[1] * al[1] + cc[2] * al[2] + cc[3] * al[3])
            .collect();
        if cam.iter().map(|p| p.z).sum::<f64>() < 0.0 {
            cam.iter_mut().for_each(|p| *p = -*p);
        }
        if let Some(pose) = absolute_orientation(world, &cam) {
            out.push(pose);
        }
    }
    out
}

/// Linearised kernel weights for kernel dimension `nk` (EPnP's approximations).
fn epnp_betas(d: &[Vec<Vector3<f64>>], rho: &[f64], nk: usize) -> Option<Vec<f64>> {
    // Products β_i β_j used as unknowns for each kernel dimension.
    let pairs: &[(usize, usize)] = match nk {
        1 => &[(0, 0)],
        2 => &[(0, 0), (0, 1), (1, 1)],
        3 => &[(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)],
        _ => &[(0, 0), (0, 1), (0, 2), (0, 3)],
    };
    let rows: Vec<Vec<f64>> = (0..PAIRS.len())
        .map(|p| {
            pairs
                .iter()
                .map(|&(i, j)| {
                    if i == j {
                        d[i][p].norm_squared()
                    } else {
                        2.0 * d[i][p].dot(&d[j][p])
                    }
                })
                .collect()
        })
        .collect();
    let sol = least_squares_normal(&rows, rho, pairs.len())?;
    let b0 = sol[0].abs().sqrt();
    if !above(b0, 0.0) {
        return None;
    }
    let mut betas = vec![0.0; nk];
    betas[0] = b0;
    for (&(i, j), s) in pairs.iter().zip(&sol) {
        if i == 0 && j > 0 {
            betas[j] = s / b0;
        }
    }
    Some(betas)
}

/// Gauss–Newton on the kernel weights: control-point distances equal the world ones.
fn epnp_gauss_newton(d: &[Vec<Vector3<f64>>], rho: &[f64], mut betas: Vec<f64>) -> Vec<f64> {
    let nk = betas.len();
    let residuals = |b: &[f64]| -> Vec<(f64, Vector3<f64>)> {
        (0..PAIRS.len())
            .map(|p| {
                let s = b
                    .iter()
                    .enumerate()
                    .fold(Vector3::zeros(), |s, (k, bk)| s + d[k][p] * *bk);
                (s.norm_squared() - rho[p], s)
            })
            .collect()
    };
    let cost = |r: &[(f64, Vector3<f64>)]| r.iter().map(|(e, _)| e * e).sum::<f64>();
    let mut res = residuals(&betas);
    let mut c = cost(&res);
    for _ in 0..10 {
        let rows: Vec<Vec<f64>> = (0..PAIRS.len())
            .map(|p| (0..nk).map(|k| 2.0 * res[p].1.dot(&d[k][p])).collect())
            .collect();
        let rhs: Vec<f64> = res.iter().map(|(e, _)| -e).collect();
        let Some(step) = least_squares_normal(&rows, &rhs, nk) else {
            break;
        };
        let trial: Vec<f64> = betas.iter().zip(&step).map(|(b, s)| b + s).collect();
        let tres = residuals(&trial);
        let tc = cost(&tres);
        if !above(c, tc) {
            break;
        }
        betas = trial;
        res = tres;
        c = tc;
    }
    betas
}
