//! Regression models over features of the state: standardised inputs and a
//! linear or quadratic polynomial basis, evaluated on points and (soundly) on boxes.

use serde::{Deserialize, Serialize};

use super::regress::{self, RegressError};
use crate::expr::Scalar;
use crate::geom::Interval;

/// The polynomial basis of a model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Basis {
    /// 1, z_1, …, z_k.
    #[default]
    Linear,
    /// The linear terms and every z_i·z_j, i ≤ j.
    Quadratic,
}

impl Basis {
    /// Number of features over `k` inputs.
    pub fn count(self, k: usize) -> usize {
        match self {
            Basis::Linear => 1 + k,
            Basis::Quadratic => 1 + k + k * (k + 1) / 2,
        }
    }

    /// The features of the standardised inputs `z`, appended to `out`.
    pub fn features(self, z: &[f64], out: &mut Vec<f64>) {
        out.push(1.0);
        out.extend_from_slice(z);
        if self == Basis::Quadratic {
            for i in 0..z.len() {
                for j in i..z.len() {
                    out.push(z[i] * z[j]);
                }
            }
        }
    }
}

/// A fitted model m(x) = Σ_k c_k φ_k((x − μ) / σ) over some state variables.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Model {
    /// The basis.
    pub basis: Basis,
    /// Input state variables (names).
    pub inputs: Vec<String>,
    /// Their indices in the agent's state.
    pub index: Vec<usize>,
    /// Input means (standardisation).
    pub mean: Vec<f64>,
    /// Input scales (standardisation; 1 for a constant input).
    pub scale: Vec<f64>,
    /// Coefficients, one per feature.
    pub coef: Vec<f64>,
}

impl Model {
    /// The design of a model over `index` for the rows of `xs` (n × `stride`): means, scales, feature matrix.
    fn design(
        basis: Basis,
        index: &[usize],
        xs: &[f64],
        stride: usize,
    ) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = xs.len() / stride.max(1);
        let k = index.len();
        let mut mean = vec![0.0; k];
        let mut var = vec![0.0; k];
        for r in 0..n {
            for (j, &i) in index.iter().enumerate() {
                mean[j] += xs[r * stride + i];
            }
        }
        mean.iter_mut().for_each(|m| *m /= n.max(1) as f64);
        for r in 0..n {
            for (j, &i) in index.iter().enumerate() {
                let d = xs[r * stride + i] - mean[j];
                var[j] += d * d;
            }
        }
        let scale: Vec<f64> = var
            .iter()
            .map(|v| {
                let s = (v / n.max(1) as f64).sqrt();
                if s > 0.0 && s.is_finite() {
                    s
                } else {
                    1.0
                }
            })
            .collect();
        let p = basis.count(k);
        let mut rows = Vec::with_capacity(n * p);
        let mut z = vec![0.0; k];
        for r in 0..n {
            for (j, &i) in index.iter().enumerate() {
                z[j] = (xs[r * stride + i] - mean[j]) / scale[j];
            }
            basis.features(&z, &mut rows);
        }
        (mean, scale, rows)
    }

    /// Fit by least squares (`tau = None`) or quantile regression at `tau`.
    pub(crate) fn fit(
        basis: Basis,
        inputs: Vec<String>,
        index: Vec<usize>,
        xs: &[f64],
        stride: usize,
        target: &[f64],
        tau: Option<f64>,
    ) -> Result<Model, RegressError> {
        let (mean, scale, rows) = Model::design(basis, &index, xs, stride);
        let p = basis.count(index.len());
        let coef = match tau {
            None => regress::least_squares(&rows, p, target)?,
            Some(t) => regress::quantile_regression(&rows, p, target, t)?,
        };
        Ok(Model {
            basis,
            inputs,
            index,
            mean,
            scale,
            coef,
        })
    }

    /// The value at the state `x`.
    pub fn eval(&self, x: &[f64]) -> f64 {
        // No allocation for up to `Z_ON_STACK` inputs (this runs at every
        // control step of every reach simulation); the terms are summed in
        // feature order, as `eval_interval` sums their enclosures.
        const Z_ON_STACK: usize = 16;
        let k = self.index.len();
        let z_of = |j: usize| (x[self.index[j]] - self.mean[j]) / self.scale[j];
        if k > Z_ON_STACK {
            let z: Vec<f64> = (0..k).map(z_of).collect();
            return self.sum_terms(&z);
        }
        let mut z = [0.0; Z_ON_STACK];
        for (j, zj) in z[..k].iter_mut().enumerate() {
            *zj = z_of(j);
        }
        self.sum_terms(&z[..k])
    }

    /// The model's value at the standardised inputs `z`.
    fn sum_terms(&self, z: &[f64]) -> f64 {
        let k = z.len();
        let mut acc = 0.0 + self.coef[0];
        for (zj, c) in z.iter().zip(&self.coef[1..]) {
            acc += zj * c;
        }
        if self.basis == Basis::Quadratic {
            let mut c = 1 + k;
            for i in 0..k {
                for j in i..k {
                    acc += z[i] * z[j] * self.coef[c];
                    c += 1;
                }
            }
        }
        acc
    }

    /// A sound enclosure of the values over the box `x` (outward-rounded interval arithmetic).
    pub fn eval_interval(&self, x: &[Interval]) -> Interval {
        // The features in the order of `Basis::features`, summed as they
        // come (squares by `powi`, so they stay >= 0): no allocation for up
        // to `Z_ON_STACK` inputs.
        const Z_ON_STACK: usize = 16;
        let k = self.index.len();
        let z_of = |j: usize| {
            let (m, s) = (
                Interval::point(self.mean[j]),
                Interval::point(self.scale[j]),
            );
            Scalar::div(Scalar::sub(x[self.index[j]], m), s)
        };
        if k > Z_ON_STACK {
            let z: Vec<Interval> = (0..k).map(z_of).collect();
            return self.sum_interval_terms(&z);
        }
        let mut z = [Interval::point(0.0); Z_ON_STACK];
        for (j, zj) in z[..k].iter_mut().enumerate() {
            *zj = z_of(j);
        }
        self.sum_interval_terms(&z[..k])
    }

    /// [`Model::eval_interval`] at the standardised inputs `z`.
    fn sum_interval_terms(&self, z: &[Interval]) -> Interval {
        let mut coef = self.coef.iter();
        let mut acc = Interval::point(0.0);
        let mut add = |f: Interval| {
            if let Some(&c) = coef.next() {
                acc = Scalar::add(acc, Scalar::mul(f, Interval::point(c)));
            }
        };
        add(Interval::point(1.0));
        for &zj in z {
            add(zj);
        }
        if self.basis == Basis::Quadratic {
            for i in 0..z.len() {
                for j in i..z.len() {
                    add(if i == j {
                        z[i].powi(2)
                    } else {
                        Scalar::mul(z[i], z[j])
                    });
                }
            }
        }
        acc
    }

    /// The value over any number type (affine forms keep the dependency on
    /// the inputs that [`Model::eval_interval`] loses); squares use `powi`.
    pub fn eval_on<S: Scalar>(&self, x: &[S]) -> S {
        let k = self.index.len();
        let z: Vec<S> = (0..k)
            .map(|j| {
                x[self.index[j]]
                    .sub(S::constant(self.mean[j]))
                    .div(S::constant(self.scale[j]))
            })
            .collect();
        let mut acc = S::constant(self.coef[0]);
        for (zj, &c) in z.iter().zip(&self.coef[1..]) {
            acc = acc.add(zj.mul(S::constant(c)));
        }
        if self.basis == Basis::Quadratic {
            let mut c = 1 + k;
            for i in 0..k {
                for j in i..k {
                    let f = if i == j { z[i].powi(2) } else { z[i].mul(z[j]) };
                    acc = acc.add(f.mul(S::constant(self.coef[c])));
                    c += 1;
                }
            }
        }
        acc
    }

    /// Add `c` to the model's constant term.
    pub(crate) fn shift(&mut self, c: f64) {
        self.coef[0] += c;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A model over `k` inputs of a state of `k + 2` values, with fixed coefficients.
    fn model(basis: Basis, k: usize) -> Model {
        Model {
            basis,
            inputs: (0..k).map(|j| format!("x{j}")).collect(),
            index: (0..k).map(|j| (j * 7 + 1) % (k + 2)).collect(),
            mean: (0..k).map(|j| 0.3 * j as f64 - 1.0).collect(),
            scale: (0..k).map(|j| 0.5 + j as f64).collect(),
            coef: (0..basis.count(k))
                .map(|c| ((c * 37 % 11) as f64 - 5.0) / 3.0)
                .collect(),
        }
    }

    #[test]
    fn the_value_is_the_features_dotted_with_the_coefficients_bit_for_bit() {
        // Up to 16 inputs on the stack, more on the heap: both paths.
        for basis in [Basis::Linear, Basis::Quadratic] {
            for k in [1, 3, 16, 17] {
                let m = model(basis, k);
                let x: Vec<f64> = (0..k + 2).map(|i| (i as f64 * 1.3).sin() * 4.0).collect();
                let z: Vec<f64> = (0..k)
                    .map(|j| (x[m.index[j]] - m.mean[j]) / m.scale[j])
                    .collect();
                let mut f = Vec::new();
                basis.features(&z, &mut f);
                let want = f.iter().zip(&m.coef).fold(0.0, |acc, (f, c)| acc + f * c);
                assert_eq!(m.eval(&x).to_bits(), want.to_bits(), "{basis:?} k {k}");
                // The enclosure over a box around x holds the value at x and nearby.
                let b: Vec<Interval> = x
                    .iter()
                    .map(|&v| Interval::raw(v - 0.01, v + 0.01))
                    .collect();
                let e = m.eval_interval(&b);
                let p: Vec<Interval> = x.iter().map(|&v| Interval::point(v)).collect();
                let ep = m.eval_interval(&p);
                for y in [&x, &x.iter().map(|v| v + 0.01).collect::<Vec<_>>()] {
                    let v = m.eval(y);
                    assert!(e.lo <= v && v <= e.hi, "{basis:?} k {k}: {v} not in {e:?}");
                }
                assert!(ep.lo <= want && want <= ep.hi && ep.width() < 1e-12 * (1.0 + want.abs()));
            }
        }
    }
}
