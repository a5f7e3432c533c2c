//! A synthetic observer for tests and demos: the true value plus a
//! deterministic, environment-dependent error, so that contract learning
//! and DaRePC can be exercised without a vision pipeline.

use super::{ContractError, Environment, Observer};
use crate::geom::{mix, BoxN, Interval};
use crate::sensors::SensorError;

/// ŷ_d = x_d + σ_d · (bias_d(e) + spread(x, e) · ξ_d(x, e)), where
///
/// - ρ(e) is the normalised distance of e from e_d ([`Environment::normalised_distance`]);
/// - bias_d(e) = `bias` · ρ², with alternating signs across dimensions;
/// - spread(x, e) = (`spread0` + `spread1` · ρ) · (1 + `range_gain` · |x_r|), growing
///   with the distance of a chosen state variable x_r (e.g. range to the runway);
/// - ξ_d ∈ [−1, 1] is a triangular pseudo-random number hashed from the bits of
///   (x, e, d, seed), so ĥ is a function of (x, e);
/// - in the failure region (an environment sub-box) the error is `fail_gain` · σ_d · ξ_d.
///
/// The default failure region is the corner of the environment box farthest
/// from the nominal: every parameter within the outer 20 % of its range on
/// the side away from e_d.
#[derive(Clone, Debug)]
pub struct Synthetic {
    observed: Vec<usize>,
    scale: Vec<f64>,
    env: Environment,
    /// Bias at the farthest environment (in units of σ).
    pub bias: f64,
    /// Spread at the nominal environment (in units of σ).
    pub spread0: f64,
    /// Extra spread per unit of normalised distance (in units of σ).
    pub spread1: f64,
    range: Option<(usize, f64)>,
    fail: Option<BoxN>,
    /// Error amplitude in the failure region (in units of σ).
    pub fail_gain: f64,
    seed: u64,
}

impl Synthetic {
    /// A synthetic observer of the state variables `observed` with error scales `scale`.
    pub fn new(
        observed: Vec<usize>,
        scale: Vec<f64>,
        env: Environment,
    ) -> Result<Synthetic, ContractError> {
        if observed.len() != scale.len() {
            return Err(ContractError::invalid(
                "observer.scale",
                "one scale per observed variable",
            ));
        }
        if let Some(s) = scale.iter().find(|s| !(s.is_finite() && **s >= 0.0)) {
            return Err(ContractError::invalid(
                "observer.scale",
                format!("scales must be finite and >= 0, got {s}"),
            ));
        }
        let fail = Some(default_fail_region(&env));
        Ok(Synthetic {
            observed,
            scale,
            env,
            bias: 1.0,
            spread0: 1.0,
            spread1: 3.0,
            range: None,
            fail,
            fail_gain: 15.0,
            seed: 0,
        })
    }

    /// Make the spread grow as 1 + gain·|x\[index\]|.
    pub fn with_range(mut self, index: usize, gain: f64) -> Synthetic {
        self.range = Some((index, gain));
        self
    }

    /// Replace the failure region (`None`: the observer never fails badly).
    pub fn with_fail_region(mut self, fail: Option<BoxN>) -> Synthetic {
        self.fail = fail;
        self
    }

    /// Seed of the hashed noise.
    pub fn with_seed(mut self, seed: u64) -> Synthetic {
        self.seed = seed;
        self
    }

    /// The environment the observer was built for.
    pub fn environment(&self) -> &Environment {
        &self.env
    }

    fn xi(&self, x: &[f64], e: &[f64], d: usize) -> f64 {
        let mut h = mix(self.seed, d as u64 + 1);
        for v in x.iter().chain(e) {
            h = mix(h, v.to_bits());
        }
        let a = (h >> 11) as f64 / (1u64 << 53) as f64;
        let b = (mix(h, 0x9e37_79b9) >> 11) as f64 / (1u64 << 53) as f64;
        a + b - 1.0
    }

    fn in_fail(&self, e: &[f64]) -> bool {
        self.fail.as_ref().is_some_and(|f| f.contains_point(e))
    }
}

/// The corner of `env` farthest from its nominal point (outer 20 % of each range).
fn default_fail_region(env: &Environment) -> BoxN {
    let ivs = env
        .bounds
        .intervals()
        .iter()
        .zip(&env.nominal)
        .map(|(iv, &n)| {
            let w = 0.2 * iv.width();
            if iv.hi - n >= n - iv.lo {
                Interval::raw(iv.hi - w, iv.hi)
            } else {
                Interval::raw(iv.lo, iv.lo + w)
            }
        })
        .collect();
    env.bounds.with_intervals(ivs).expect("same dimension")
}

impl Observer for Synthetic {
    fn kind(&self) -> &str {
        "synthetic"
    }

    fn observed(&self) -> &[usize] {
        &self.observed
    }

    fn estimate(&self, x: &[f64], e: &[f64], out: &mut [f64]) -> Result<(), SensorError> {
        if e.len() != self.env.dim() {
            return Err(SensorError::Failed {
                sensor: "synthetic".into(),
                message: format!(
                    "expected {} environment parameters, got {}",
                    self.env.dim(),
                    e.len()
                ),
            });
        }
        if let Some(&i) = self.observed.iter().find(|&&i| i >= x.len()) {
            return Err(SensorError::Dimension {
                sensor: "synthetic".into(),
                expected: i + 1,
                got: x.len(),
            });
        }
        let rho = self.env.normalised_distance(e);
        let range = self.range.map_or(1.0, |(i, g)| {
            1.0 + g * x.get(i).copied().unwrap_or(0.0).abs()
        });
        let spread = (self.spread0 + self.spread1 * rho) * range;
        let fail = self.in_fail(e);
        for (d, (&i, &s)) in self.observed.iter().zip(&self.scale).enumerate() {
            let xi = self.xi(x, e, d);
            let sign = if d % 2 == 0 { 1.0 } else { -1.0 };
            let err = if fail {
                self.fail_gain * xi
            } else {
                sign * self.bias * rho * rho + spread * xi
            };
            out[d] = x[i] + s * err;
        }
        Ok(())
    }
}
