//! Analyses: each a function from a scenario (and options) to a typed,
//! serialisable result.

pub mod confirm;
pub mod darepc;
pub mod falsify;
pub mod fresh;
pub mod perception;
pub mod simulate;
pub mod verify;

pub use confirm::{confirm, Confirmation};
pub use darepc::{darepc, DarepcOptions, DarepcResult};
pub use falsify::{
    falsify, falsify_in, scripted_scenario, AgentErrors, FalsifyOptions, FalsifyResult,
};
pub use fresh::{validate_fresh, FreshReport, FreshRuns};
pub use perception::{ContractSetup, Learned, Perception};
pub use simulate::{simulate, SimulateOptions, SimulateResult};
pub use verify::{
    points_in_tubes, verify, Counterexample, Partition, VerifyOptions, VerifyResult, VerifyStats,
};

use serde::{Deserialize, Serialize};

/// The answer of an analysis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// The requirement holds (with the stated guarantee).
    Safe,
    /// A concrete run violates the requirement.
    Unsafe,
    /// Neither could be established.
    Unknown,
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Verdict::Safe => "safe",
            Verdict::Unsafe => "unsafe",
            Verdict::Unknown => "unknown",
        })
    }
}
