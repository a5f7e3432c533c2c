//! P3P for few points: the widest triangle's law-of-cosines system reduced
//! to a quartic by a resultant, its real roots by bisection, Newton-polished
//! depths, and the poses by absolute orientation.

use nalgebra::{Point3, Vector2, Vector3};

use super::layout::triangle_ratio;
use super::orient::absolute_orientation;
use super::{Pose, TRIPLE_RATIO};
use crate::numeric::above;
use crate::numeric::dense::solve_dense;

/// `c[0] + c[1] x + …` at `x`.
fn poly_eval(c: &[f64], x: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ci| acc * x + ci)
}

/// Product of two polynomials (ascending coefficients).
pub(super) fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// `a − b` for polynomials (ascending coefficients).
fn poly_sub(a: &[f64], b: &[f64]) -> Vec<f64> {
    (0..a.len().max(b.len()))
        .map(|i| a.get(i).copied().unwrap_or(0.0) - b.get(i).copied().unwrap_or(0.0))
        .collect()
}

/// Real roots of a polynomial (ascending coefficients), by bisection between the
/// critical points (found recursively); near-double roots are included.
pub(super) fn real_roots(c: &[f64]) -> Vec<f64> {
    let scale = c.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !above(scale, 0.0) || !scale.is_finite() {
        return Vec::new();
    }
    let mut c = c.to_vec();
    while c.len() > 1 && c[c.len() - 1].abs() <= 1e-12 * scale {
        c.pop();
    }
    let deg = c.len() - 1;
    if deg == 0 {
        return Vec::new();
    }
    let lead = c[deg];
    let bound = 1.0 + c[..deg].iter().fold(0.0f64, |m, v| m.max((v / lead).abs()));
    let deriv: Vec<f64> = (1..=deg).map(|i| c[i] * i as f64).collect();
    let mut crit: Vec<f64> = real_roots(&deriv)
        .into_iter()
        .filter(|x| x.abs() < bound)
        .collect();
    crit.sort_by(f64::total_cmp);
    let mut knots = vec![-bound];
    knots.extend(&crit);
    knots.push(bound);
    let mut roots: Vec<f64> = Vec::new();
    for w in knots.windows(2) {
        let (mut a, mut b) = (w[0], w[1]);
        let (mut fa, fb) = (poly_eval(&c, a), poly_eval(&c, b));
        if fa == 0.0 {
            roots.push(a);
            continue;
        }
        if fb == 0.0 || (fa < 0.0) == (fb < 0.0) {
            continue;
        }
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if m <= a || m >= b {
                break;
            }
            let fm = poly_eval(&c, m);
            if (fm < 0.0) == (fa < 0.0) {
                a = m;
                fa = fm;
            } else {
                b = m;
            }
        }
        roots.push(0.5 * (a + b));
    }
    if poly_eval(&c, bound) == 0.0 {
        roots.push(bound);
    }
    for &x in &crit {
        let mag = c
            .iter()
            .enumerate()
            .map(|(i, ci)| (ci * x.powi(i as i32)).abs())
            .sum::<f64>();
        let close = roots
            .iter()
            .any(|r| (r - x).abs() <= 1e-9 * (1.0 + x.abs()));
        if !close && poly_eval(&c, x).abs() <= 1e-9 * mag {
            roots.push(x);
        }
    }
    roots
}

/// Poses that image three world points exactly at the normalised points (up to four).
///
/// With unit bearings `f_i`, depths `s_i`, `s2 = u s1`, `s3 = v s1`, the law of
/// cosines for the pairs (1,2), (1,3), (2,3) gives two quadratics in `u` whose
/// coefficients are polynomials in `v`; their resultant is a quartic in `v`, and
/// `u` follows linearly from each root.
pub(super) fn p3p(world: [&Point3<f64>; 3], norm: [&Vector2<f64>; 3]) -> Vec<Pose> {
    let mut out = Vec::new();
    let f = norm.map(|m| Vector3::new(m.x, m.y, 1.0).normalize());
    let d12 = (world[0] - world[1]).norm_squared();
    let d13 = (world[0] - world[2]).norm_squared();
    let d23 = (world[1] - world[2]).norm_squared();
    if !(d12 > 0.0 && d13 > 0.0 && d23 > 0.0) {
        return out;
    }
    let (c12, c13, c23) = (f[0].dot(&f[1]), f[0].dot(&f[2]), f[1].dot(&f[2]));
    let (k1, k2) = (d23 / d12, d13 / d12);
    // E1: a1 u² + b1(v) u + e1(v) = 0 and E2: a2 u² + b2 u + e2(v) = 0.
    let (a1, b1, e1) = ([1.0 - k1], [2.0 * k1 * c12, -2.0 * c23], [-k1, 0.0, 1.0]);
    let (a2, b2, e2) = ([-k2], [2.0 * k2 * c12], [1.0 - k2, -2.0 * c13, 1.0]);
    let p = poly_sub(&poly_mul(&a1, &e2), &poly_mul(&a2, &e1));
    let q = poly_sub(&poly_mul(&a1, &b2), &poly_mul(&a2, &b1));
    let r = poly_sub(&poly_mul(&b1, &e2), &poly_mul(&b2, &e1));
    let quartic = poly_sub(&poly_mul(&p, &p), &poly_mul(&q, &r));
    let pts = [*world[0], *world[1], *world[2]];
    for v in real_roots(&quartic) {
        let qv = poly_eval(&q, v);
        if !above(v, 0.0) || !above(qv.abs(), 1e-14) {
            continue;
        }
        let u = -poly_eval(&p, v) / qv;
        let den = 1.0 + u * u - 2.0 * u * c12;
        if !(u > 0.0 && den > 0.0) {
            continue;
        }
        let s1 = (d12 / den).sqrt();
        let depths = polish_depths([s1, u * s1, v * s1], [c12, c13, c23], [d12, d13, d23]);
        let cam = [f[0] * depths[0], f[1] * depths[1], f[2] * depths[2]];
        if let Some(pose) = absolute_orientation(&pts, &cam) {
            out.push(pose);
        }
    }
    out
}

/// Newton steps on the three law-of-cosines equations
/// `s_i² + s_j² − 2 s_i s_j c_ij = d_ij²` (pairs 12, 13, 23): fixes roots that the
/// quartic only gives coarsely (near-double roots, small `q(v)`).
fn polish_depths(mut s: [f64; 3], c: [f64; 3], d: [f64; 3]) -> [f64; 3] {
    let pairs = [(0, 1), (0, 2), (1, 2)];
    let residual = |s: &[f64; 3]| -> [f64; 3] {
        std::array::from_fn(|k| {
            let (i, j) = pairs[k];
            s[i] * s[i] + s[j] * s[j] - 2.0 * s[i] * s[j] * c[k] - d[k]
        })
    };
    let norm = |r: &[f64; 3]| r.iter().map(|x| x * x).sum::<f64>();
    let mut r = residual(&s);
    for _ in 0..8 {
        let mut jac = [0.0; 9];
        for (k, &(i, j)) in pairs.iter().enumerate() {
            jac[3 * k + i] = 2.0 * s[i] - 2.0 * s[j] * c[k];
            jac[3 * k + j] = 2.0 * s[j] - 2.0 * s[i] * c[k];
        }
        let mut step = r.map(|x| -x);
        if solve_dense(&mut jac, &mut step, 3).is_none() {
            break;
        }
        let trial = [s[0] + step[0], s[1] + step[1], s[2] + step[2]];
        let tr = residual(&trial);
        if !above(norm(&r), norm(&tr)) {
            break;
        }
        s = trial;
        r = tr;
    }
    s
}

/// P3P candidates from the world triangle of largest relative area.
pub(super) fn p3p_starts(world: &[Point3<f64>], norm: &[Vector2<f64>]) -> Vec<Pose> {
    let n = world.len();
    let mut best: Option<(f64, [usize; 3])> = None;
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let ratio = triangle_ratio(&world[i].coords, &world[j].coords, &world[k].coords);
                if best.is_none_or(|(b, _)| ratio > b) {
                    best = Some((ratio, [i, j, k]));
                }
            }
        }
    }
    match best {
        Some((ratio, [i, j, k])) if ratio > TRIPLE_RATIO => p3p(
            [&world[i], &world[j], &world[k]],
            [&norm[i], &norm[j], &norm[k]],
        ),
        _ => Vec::new(),
    }
}
