//! The noisy-box sensor: `y ∈ x ± w`, with uniform noise in simulations.

use rand::Rng as _;

use super::{Sensor, SensorError};
use crate::geom::{Interval, Rng};

/// Observes `y_i = x_i + n_i` with `n_i` uniform in `[-w_i, w_i]` (zero
/// widths observe that dimension exactly).
#[derive(Clone, Debug)]
pub struct NoisyBox {
    widths: Vec<f64>,
}

impl NoisyBox {
    /// A sensor with per-dimension half-widths `widths` (each finite and ≥ 0).
    pub fn new(widths: Vec<f64>) -> Result<NoisyBox, SensorError> {
        if let Some(w) = widths.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
            return Err(SensorError::Failed {
                sensor: "noisy".into(),
                message: format!("noise half-widths must be finite and >= 0, got {w}"),
            });
        }
        Ok(NoisyBox { widths })
    }

    /// The noise half-widths.
    pub fn widths(&self) -> &[f64] {
        &self.widths
    }

    fn check(&self, n: usize) -> Result<(), SensorError> {
        if n != self.widths.len() {
            return Err(SensorError::Dimension {
                sensor: "noisy".into(),
                expected: self.widths.len(),
                got: n,
            });
        }
        Ok(())
    }
}

impl Sensor for NoisyBox {
    fn time_invariant(&self) -> bool {
        true
    }

    fn kind(&self) -> &str {
        "noisy"
    }

    fn observe(&self, _t: f64, x: &[f64], rng: &mut Rng, y: &mut [f64]) -> Result<(), SensorError> {
        self.check(x.len())?;
        for ((yi, &xi), &w) in y.iter_mut().zip(x).zip(&self.widths) {
            *yi = if w > 0.0 {
                xi + rng.random_range(-w..=w)
            } else {
                xi
            };
        }
        Ok(())
    }

    fn observe_set(&self, _t: f64, x: &[Interval]) -> Result<Vec<Interval>, SensorError> {
        self.check(x.len())?;
        Ok(x.iter()
            .zip(&self.widths)
            .map(|(&xi, &w)| xi + Interval::raw(-w, w))
            .collect())
    }

    fn error_set(&self, _t: f64, x: &[Interval]) -> Result<Vec<Interval>, SensorError> {
        self.check(x.len())?;
        Ok(self.widths.iter().map(|&w| Interval::raw(-w, w)).collect())
    }
}
