//! A perception observer in the loop at a fixed environment: point semantics only.

use std::sync::Arc;

use super::{Observer, ObserverRun};
use crate::geom::Rng;
use crate::sensors::{Sensor, SensorError, SensorRun};

/// The observer ĥ(·, e) at the environment `e`, as a sensor for simulation.
/// It has no set semantics ([`Sensor::as_set`] is `None`): a reach with it
/// is refused with [`SensorError::NoSetSemantics`]; verify with a perception
/// contract learned on the observer instead.
#[derive(Clone)]
pub struct ObserverSensor {
    observer: Arc<dyn Observer>,
    env: Vec<f64>,
}

impl ObserverSensor {
    /// The observer at the environment `env`.
    pub fn new(observer: Arc<dyn Observer>, env: Vec<f64>) -> ObserverSensor {
        ObserverSensor { observer, env }
    }

    /// The environment.
    pub fn environment(&self) -> &[f64] {
        &self.env
    }
}

impl Sensor for ObserverSensor {
    fn time_invariant(&self) -> bool {
        true
    }

    fn kind(&self) -> &str {
        self.observer.kind()
    }

    fn observe(
        &self,
        _t: f64,
        x: &[f64],
        _rng: &mut Rng,
        y: &mut [f64],
    ) -> Result<(), SensorError> {
        y.copy_from_slice(x);
        let idx = self.observer.observed();
        let mut est = vec![0.0; idx.len()];
        self.observer.estimate(x, &self.env, &mut est)?;
        for (&i, v) in idx.iter().zip(est) {
            y[i] = v;
        }
        Ok(())
    }

    fn start_run(&self, x0: &[f64], rng: &mut Rng) -> Option<Box<dyn SensorRun>> {
        use rand::RngCore;
        let run = self.observer.start(x0, &self.env, rng.next_u64())?;
        Some(Box::new(ObserverSensorRun {
            run,
            observed: self.observer.observed().to_vec(),
        }))
    }
}

/// A stateful observer's run as a sensor run: the observed states replaced by the estimates.
struct ObserverSensorRun {
    run: Box<dyn ObserverRun>,
    observed: Vec<usize>,
}

impl SensorRun for ObserverSensorRun {
    fn observe(
        &mut self,
        t: f64,
        x: &[f64],
        _rng: &mut Rng,
        y: &mut [f64],
    ) -> Result<(), SensorError> {
        y.copy_from_slice(x);
        let mut est = vec![0.0; self.observed.len()];
        self.run.estimate(t, x, &mut est)?;
        for (&i, v) in self.observed.iter().zip(est) {
            y[i] = v;
        }
        Ok(())
    }
}
