//! The sensor of an agent whose contract is still to be learned.

use super::{Sensor, SensorError, SetSensor};
use crate::geom::{Interval, Rng};

/// Stands in for a contract sensor until its contract is learned
/// (`Loaded::learn_contract`); every observation through it is an error
/// naming what to do, never a guess.
#[derive(Clone, Debug)]
pub struct PendingContract {
    agent: String,
}

impl PendingContract {
    /// The placeholder for the contract sensor of agent `agent`.
    pub fn new(agent: impl Into<String>) -> PendingContract {
        PendingContract {
            agent: agent.into(),
        }
    }

    fn error(&self) -> SensorError {
        SensorError::NotReady(format!(
            "the contract of agent '{}' is not learned yet (learn it first: `Loaded::learn_contract`, or give the sensor a 'path')",
            self.agent
        ))
    }
}

impl Sensor for PendingContract {
    fn kind(&self) -> &str {
        "contract"
    }

    fn observe(
        &self,
        _t: f64,
        _x: &[f64],
        _rng: &mut Rng,
        _y: &mut [f64],
    ) -> Result<(), SensorError> {
        Err(self.error())
    }

    /// A contract sensor has set semantics; until it is learned, using
    /// them is the same error as observing.
    fn as_set(&self) -> Option<&dyn SetSensor> {
        Some(self)
    }
}

impl SetSensor for PendingContract {
    fn observe_set(&self, _t: f64, _x: &[Interval]) -> Result<Vec<Interval>, SensorError> {
        Err(self.error())
    }
}
