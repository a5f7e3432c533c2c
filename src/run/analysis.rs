//! What to run: one typed spec per analysis, its settings already merged
//! (the scenario file's sections, then any overrides: see
//! [`Loaded::analysis`](crate::scenario::Loaded::analysis)).

use std::path::PathBuf;

use crate::analysis::{DarepcOptions, FalsifyOptions, Perception, SimulateOptions, VerifyOptions};
use crate::contracts::Dataset;

/// One analysis with its settings.
#[derive(Clone, Debug)]
pub enum Analysis {
    /// Seeded closed-loop simulations.
    Simulate(SimulateOptions),
    /// Reach trees, refinement and the verdict, with runs drawn beside the tubes.
    Verify(VerifySpec),
    /// A search of the initial set (and observation errors) for a violation.
    Falsify(FalsifyOptions),
    /// DaRePC with its data and the validation runs with the real observer.
    Darepc(Box<DarepcSpec>),
}

impl Analysis {
    /// `simulate`, `verify`, `falsify` or `darepc`.
    pub fn name(&self) -> &'static str {
        match self {
            Analysis::Simulate(_) => "simulate",
            Analysis::Verify(_) => "verify",
            Analysis::Falsify(_) => "falsify",
            Analysis::Darepc(_) => "darepc",
        }
    }
}

/// `verify`'s settings and the runs its report draws beside the tubes.
#[derive(Clone, Debug, Default)]
pub struct VerifySpec {
    /// The reach method, refinement and validation settings.
    pub options: VerifyOptions,
    /// Simulations (seeded by the scenario's seed) drawn beside the tubes; they decide nothing.
    pub display_runs: usize,
}

/// DaRePC's settings, the perception it refines and where its data comes from.
#[derive(Clone)]
pub struct DarepcSpec {
    /// The observing agent's observer, environment set E0 and contract settings.
    pub perception: Perception,
    /// DaRePC's settings (with the `verify` section's reach method).
    pub options: DarepcOptions,
    /// The samples over E0.
    pub data: DataSource,
}

impl std::fmt::Debug for DarepcSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DarepcSpec")
            .field("agent", &self.perception.agent_id)
            .field("options", &self.options)
            .field("data", &self.data)
            .finish_non_exhaustive()
    }
}

/// Where DaRePC's samples over E0 come from.
#[derive(Clone, Debug)]
pub enum DataSource {
    /// Draw them with the observer (the settings' count and seed); with a
    /// cache directory, reuse `data.csv` there when `data.json` records the
    /// same scenario (its sampling-relevant parts), executable, count and
    /// seed, and write both after drawing.
    Sample {
        /// The cache directory.
        cache: Option<PathBuf>,
        /// Draw again even when the cache matches.
        resample: bool,
    },
    /// Read them from a CSV file (`versa contract learn`'s format).
    File(PathBuf),
    /// These samples.
    Given(Dataset),
}
