//! What DaRePC returns: the verdict, Ẽ, the contract, the partitions and
//! the refinement step by step.

use serde::{Deserialize, Serialize};

use crate::analysis::counterexample::Counterexample;
use crate::analysis::partition::Partition;
use crate::analysis::verdict::Verdict;
use crate::contracts::{Cell, Conformance, Contract, EnvGrid};
use crate::geom::BoxN;
use crate::reach::Guarantee;

/// One step of the refinement, as it happened.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// The partition analysed.
    pub partition: String,
    /// `proved`, `refined`, `unsafe`, `unresolved` or `rechecked`.
    pub outcome: String,
    /// Why, in words.
    pub reason: String,
    /// Kept cells after the step.
    pub kept_cells: usize,
    /// Training samples of the contract after the step.
    pub samples: usize,
    /// Training conformance of the contract after the step.
    pub conformance: f64,
}

/// The counterexample ⟨X_c, Ẽ⟩.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SetCounterexample {
    /// The partition's path.
    pub partition: String,
    /// X_c: the initial box per agent.
    pub init: Vec<BoxN>,
    /// Ẽ when it was found: the flat indices of the kept cells.
    pub cells: Vec<usize>,
    /// Start of the first tube box entirely outside R.
    pub time: Option<f64>,
    /// A concrete run from X_c whose observations all lie in M(x) (its
    /// error sequence recorded) and which violates R, when the refutation
    /// is such a run rather than a tube entirely outside R.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<Counterexample>,
}

/// The environment part of the result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EnvironmentResult {
    /// E0.
    pub bounds: BoxN,
    /// e_d.
    pub nominal: Vec<f64>,
    /// The configured cell side per parameter.
    pub sides: Vec<f64>,
    /// Cells per parameter.
    pub counts: Vec<usize>,
    /// Every cell (row-major over the parameters), kept ones with `removed_at: null`.
    pub cells: Vec<Cell>,
    /// Number of kept cells.
    pub kept: usize,
    /// The bounding box of the kept cells.
    pub kept_hull: BoxN,
}

/// Counts and timing.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct DarepcStats {
    /// RefineState calls (bisections).
    pub refine_state: usize,
    /// ShrinkEnv calls.
    pub shrink_env: usize,
    /// Contracts learned (the first and one per ShrinkEnv that removed cells).
    pub contracts_learned: usize,
    /// Reach trees computed (including rechecks).
    pub reach_trees: usize,
    /// Partitions checked again with the final contract.
    pub rechecked: usize,
    /// Seconds in reachability.
    pub reach_s: f64,
    /// Seconds learning contracts.
    pub learn_s: f64,
    /// Seconds drawing the validation samples.
    pub validation_s: f64,
    /// Wall-clock seconds of the analysis (without drawing the training data).
    pub wall_time_s: f64,
    /// Why the refinement stopped before its end, if it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped: Option<crate::analysis::stop::Stopped>,
}

/// The result of DaRePC.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DarepcResult {
    /// `safe`: every partition of X0 is proved with the contract over Ẽ;
    /// `unsafe`: a counterexample ⟨X_c, Ẽ⟩; `unknown`: the refinement bound was reached.
    pub verdict: Verdict,
    /// What the verdict guarantees.
    pub guarantee: Guarantee,
    /// Ẽ as grid cells.
    pub environment: EnvironmentResult,
    /// The final contract M_Ẽ (with its training and validation conformance).
    pub contract: Contract,
    /// Conformance on the training samples in Ẽ; its `lower_bound` is the Hoeffding bound.
    pub training: Conformance,
    /// Conformance on fresh samples drawn uniformly over Ẽ.
    pub validation: Conformance,
    /// The leaf partitions of X0 with their reach trees (tubes).
    pub partitions: Vec<Partition>,
    /// The counterexample, for `unsafe`.
    pub counterexample: Option<SetCounterexample>,
    /// The refinement, step by step.
    pub steps: Vec<Step>,
    /// Counts and timing.
    pub stats: DarepcStats,
}

impl EnvironmentResult {
    /// The environment part of the result for the grid `g`.
    pub(super) fn of(g: &EnvGrid) -> EnvironmentResult {
        EnvironmentResult {
            bounds: g.environment().bounds.clone(),
            nominal: g.environment().nominal.clone(),
            sides: g.sides().to_vec(),
            counts: g.counts().to_vec(),
            cells: g.cells().to_vec(),
            kept: g.kept(),
            kept_hull: g.kept_hull().bounds,
        }
    }
}
