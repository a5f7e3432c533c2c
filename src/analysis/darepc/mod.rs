//! DaRePC — data- and requirement-guided refinement of perception contracts
//! (the paper's Algorithm 2).
//!
//! Given the initial set X0, the environment set E0 with its nominal point
//! e_d, the requirement R and an observer ĥ(x, e):
//!
//! 1. Ẽ = E0 (all cells of the [`EnvGrid`]); learn M_Ẽ on the samples whose
//!    environment lies in Ẽ (the paper's *fixed-data* variant: the samples
//!    are drawn once over E0, with n from Proposition 2, and filtered).
//! 2. Pop a partition X_c of X0 from the queue and compute its reach tree
//!    with the contract sensor M_Ẽ:
//!    - some tube box lies entirely outside R → return the counterexample
//!      ⟨X_c, Ẽ⟩ (verdict `unsafe`);
//!    - some tube box is partly outside R (or the reach fails, e.g. a tube
//!      leaves the contract's state region) → RefineState (bisect X_c along
//!      its widest normalised dimension) and push both halves, ShrinkEnv
//!      (remove the worst cells, [`EnvGrid`]), relearn M_Ẽ;
//!    - otherwise X_c is proved.
//! 3. When the queue is empty, every partition proved with an older contract
//!    is checked again with the final one (in parallel); those that no
//!    longer pass go back to the queue. The returned proof uses one contract.
//!
//! A partition still unknown after `max_refinements` bisections ends the
//! analysis as `unknown` (Algorithm 2 has no bound; ours keeps it finite).
//! Finally the contract is validated on fresh samples drawn uniformly over Ẽ.

mod check;
pub mod convergence;
pub mod experiment;
mod final_contract;
mod finish;
mod guarantee;
mod options;
mod queue;
mod relearn;
mod result;
mod shrink;

use std::time::Instant;

pub use std::collections::VecDeque;

pub use crate::contracts::{Cell, EnvGrid};
pub use convergence::{convergence, Convergence, Stage};
pub use experiment::{validate_runs, CheckedRun, Validation, ValidationOptions};
pub use options::{DarepcError, DarepcOptions, Hooks};
pub use result::{DarepcResult, DarepcStats, EnvironmentResult, SetCounterexample, Step};

use crate::analysis::perception::Perception;
use crate::contracts::{ContractError, Dataset};
use crate::hybrid::Scenario;
use queue::{refine_mask, Refinement};
use relearn::{check_data, Learner};

/// Run DaRePC on `scn` for the agent of `perception`, with samples `data`
/// drawn over E0 (see the module documentation).
pub fn darepc(
    scn: &Scenario,
    perception: &Perception,
    data: &Dataset,
    opts: &DarepcOptions,
    hooks: &Hooks,
) -> Result<DarepcResult, DarepcError> {
    opts.validate()?;
    let start = Instant::now();
    let setup = perception.setup.as_ref().ok_or_else(|| {
        ContractError::invalid(
            "contract",
            "DaRePC learns contracts: add 'contract' settings",
        )
    })?;
    check_data(perception, data)?;
    let refine = refine_mask(scn, perception, opts)?;
    let mut stats = DarepcStats::default();
    let learner = Learner::first(perception, data, opts, setup, &mut stats)?;
    let mut refinement = Refinement::new(scn, perception, opts, hooks, learner, stats, &refine);
    refinement.run();
    refinement.finish(setup.seed, start)
}
