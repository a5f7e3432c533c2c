//! The evidence of an `unsafe` verdict: a concrete violating run and the
//! observation errors its set-valued sensors followed.

use serde::{Deserialize, Serialize};

use crate::hybrid::Run;
use crate::sensors::ErrorScript;

/// A concrete violating run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Counterexample {
    /// The partition it came from.
    pub partition: String,
    /// The run (initial state, seed, traces, violation time).
    pub run: Run,
    /// The observation errors the run's set-valued sensors followed (empty:
    /// each sensor's own point semantics); replay with
    /// [`scripted_scenario`](super::falsify::scripted_scenario).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub errors: Vec<AgentErrors>,
}

/// One agent's observation errors in a run: the script its sensor followed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentErrors {
    /// Agent id.
    pub agent: String,
    /// The script.
    pub script: ErrorScript,
}
