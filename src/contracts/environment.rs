//! The environment set Ẽ: a box over named parameters (lighting, fog, ...)
//! with a nominal point e_d that every refinement keeps.

use serde::{Deserialize, Serialize};

use super::ContractError;
use crate::geom::{BoxN, Interval, Rng};

/// A box of environment parameters with its nominal point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Environment {
    /// The parameter box (names in file order).
    pub bounds: BoxN,
    /// The nominal environment e_d, inside `bounds`.
    pub nominal: Vec<f64>,
}

impl Environment {
    /// An environment from named `(lo, hi)` ranges and a nominal point, validated.
    pub fn new(params: &[(&str, f64, f64)], nominal: &[f64]) -> Result<Environment, ContractError> {
        let bounds = BoxN::from_bounds(params)
            .map_err(|e| ContractError::invalid("environment.params", e.to_string()))?;
        Environment::from_box(bounds, nominal.to_vec())
    }

    /// An environment from a box and a nominal point, validated.
    pub fn from_box(bounds: BoxN, nominal: Vec<f64>) -> Result<Environment, ContractError> {
        if nominal.len() != bounds.dim() {
            return Err(ContractError::invalid(
                "environment.nominal",
                format!("{} values for {} parameters", nominal.len(), bounds.dim()),
            ));
        }
        for (i, (iv, &v)) in bounds.intervals().iter().zip(&nominal).enumerate() {
            let name = &bounds.names()[i];
            if !(iv.lo.is_finite() && iv.hi.is_finite()) {
                return Err(ContractError::invalid(
                    format!("environment.params.{name}"),
                    "bounds must be finite",
                ));
            }
            if !v.is_finite() || !iv.contains(v) {
                return Err(ContractError::invalid(
                    format!("environment.nominal.{name}"),
                    format!("{v} is not inside [{}, {}]", iv.lo, iv.hi),
                ));
            }
        }
        Ok(Environment { bounds, nominal })
    }

    /// Number of parameters.
    pub fn dim(&self) -> usize {
        self.bounds.dim()
    }

    /// Parameter names.
    pub fn names(&self) -> &[String] {
        self.bounds.names()
    }

    /// The same environment restricted to `sub` (which must hold the nominal point).
    pub fn restricted(&self, sub: BoxN) -> Result<Environment, ContractError> {
        Environment::from_box(sub, self.nominal.clone())
    }

    /// A uniform random environment.
    pub fn sample(&self, rng: &mut Rng) -> Vec<f64> {
        self.bounds.sample_uniform(rng)
    }

    /// Distance of `e` from the nominal point, each parameter normalised by the
    /// box's extent on that side of the nominal (0 at e_d, 1 at the farthest corner).
    pub fn normalised_distance(&self, e: &[f64]) -> f64 {
        let mut s = 0.0;
        for ((iv, &n), &v) in self.bounds.intervals().iter().zip(&self.nominal).zip(e) {
            let side = if v >= n { iv.hi - n } else { n - iv.lo };
            let d = if side > 0.0 { (v - n) / side } else { 0.0 };
            s += d * d;
        }
        (s / self.dim().max(1) as f64).sqrt()
    }

    /// The box shrunk towards the nominal point by `factor` in [0, 1] (1 keeps it).
    pub fn shrunk(&self, factor: f64) -> Environment {
        let ivs = self
            .bounds
            .intervals()
            .iter()
            .zip(&self.nominal)
            .map(|(iv, &n)| Interval::raw(n - (n - iv.lo) * factor, n + (iv.hi - n) * factor))
            .collect();
        Environment {
            bounds: self.bounds.with_intervals(ivs).expect("same dimension"),
            nominal: self.nominal.clone(),
        }
    }
}
