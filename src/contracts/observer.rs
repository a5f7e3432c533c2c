//! The black-box perception ĥ(x, e) → ŷ.

use crate::sensors::SensorError;

/// A perception observer: estimates some of an agent's state variables from
/// the true state `x` under the environment `e`. [`Observer::estimate`] must
/// be a deterministic function of `(x, e)` (camera noise, if any, is seeded
/// from them), as the paper's ĥ is; a stateful observer (a filter) also
/// gives runs that carry history ([`Observer::start`]).
///
/// # Example
///
/// ```
/// use versa::contracts::Observer;
/// use versa::sensors::SensorError;
///
/// /// Reads state 0 with an error that grows with the single environment parameter.
/// struct Biased;
///
/// impl Observer for Biased {
///     fn kind(&self) -> &str { "biased" }
///     fn observed(&self) -> &[usize] { &[0] }
///     fn estimate(&self, x: &[f64], e: &[f64], out: &mut [f64]) -> Result<(), SensorError> {
///         out[0] = x[0] + 0.1 * e[0];
///         Ok(())
///     }
/// }
///
/// let mut y = [0.0];
/// Biased.estimate(&[2.0, 5.0], &[1.0], &mut y).unwrap();
/// assert_eq!(y[0], 2.1);
/// ```
pub trait Observer: Send + Sync {
    /// Kind name, used in messages and results.
    fn kind(&self) -> &str;

    /// Indices (into the agent's state) of the variables it estimates, in output order.
    fn observed(&self) -> &[usize];

    /// The estimates ŷ (one per observed variable) for state `x` under environment `e`.
    fn estimate(&self, x: &[f64], e: &[f64], out: &mut [f64]) -> Result<(), SensorError>;

    /// A run of a stateful observer (a filter, which carries history from
    /// step to step) from the initial state `x0` under the environment `e`,
    /// seeded by `seed`; `None` (the default) for an observer that is a
    /// function of `(x, e)`. In a closed loop a stateful observer's run
    /// replaces [`Observer::estimate`].
    fn start(&self, x0: &[f64], e: &[f64], seed: u64) -> Option<Box<dyn ObserverRun>> {
        let _ = (x0, e, seed);
        None
    }

    /// True for a stateful observer (one whose [`Observer::start`] gives a
    /// run): its contract data must come from closed-loop runs, since its
    /// estimate of a state depends on the path that led there.
    fn is_stateful(&self) -> bool {
        false
    }
}

/// One run of a stateful observer: called once per control period, in time order.
pub trait ObserverRun: Send {
    /// The estimates ŷ (one per observed variable) at time `t` for the true state `x`.
    fn estimate(&mut self, t: f64, x: &[f64], out: &mut [f64]) -> Result<(), SensorError>;
}
