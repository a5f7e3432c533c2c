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

pub mod convergence;
pub mod experiment;
pub use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use crate::contracts::{Cell, EnvGrid};
pub use convergence::{convergence, Convergence, Stage};
pub use experiment::{validate_runs, CheckedRun, Validation, ValidationOptions};

use super::falsify::{falsify_in, FalsifyOptions};
use super::fresh::{validate_fresh, FreshReport, FreshRuns};
use super::verify::{dryvr_guarantee, has_set_valued_sensor, path_id, widest, Partition};
use super::{Counterexample, Verdict, VerifyOptions};
use crate::analysis::Perception;
use crate::contracts::ContractSensor;
use crate::contracts::{learn, Conformance, Contract, ContractError, Dataset};
use crate::expr::Truth;
use crate::geom::{mix, BoxN};
use crate::hybrid::{reach_tree, ReachTree, Scenario};
use crate::reach::{DryvrOptions, Guarantee, ReachError};

/// Settings of DaRePC (the scenario's `darepc` section).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DarepcOptions {
    /// Side of a grid cell per environment parameter (one value: every parameter).
    pub cell: Vec<f64>,
    /// Share of the kept cells one ShrinkEnv removes (at least one cell).
    pub shrink_fraction: f64,
    /// Most bisections of the initial set along one path.
    pub max_refinements: usize,
    /// State variables of the observed agent RefineState may bisect (default: all).
    pub refine: Option<Vec<String>>,
    /// Samples drawn over E0 (default: the contract settings' `samples`).
    pub samples: Option<usize>,
    /// Fresh samples over the final Ẽ that validate the contract.
    pub validation: usize,
    /// Simulations with the real observer that validate the result.
    pub runs: ValidationOptions,
    /// The reach method (the scenario's `verify` settings).
    #[serde(skip)]
    pub dryvr: DryvrOptions,
    /// Simulations of the adversarial search (initial states and observation
    /// errors inside M) run on a partition before it is proved (0: none).
    #[serde(skip)]
    pub attack_budget: usize,
    /// The fresh-run validation of the final tubes.
    #[serde(skip)]
    pub fresh: FreshRuns,
}

impl Default for DarepcOptions {
    fn default() -> DarepcOptions {
        DarepcOptions {
            cell: vec![0.05],
            shrink_fraction: 0.1,
            max_refinements: 8,
            refine: None,
            samples: None,
            validation: 5000,
            runs: ValidationOptions::default(),
            dryvr: DryvrOptions::default(),
            attack_budget: VerifyOptions::default().attack_budget,
            fresh: FreshRuns::default(),
        }
    }
}

impl DarepcOptions {
    /// Check the settings; errors name the field.
    pub fn validate(&self) -> Result<(), ContractError> {
        if !(self.shrink_fraction > 0.0 && self.shrink_fraction <= 1.0) {
            return Err(ContractError::invalid(
                "darepc.shrink_fraction",
                format!("must be in (0, 1], got {}", self.shrink_fraction),
            ));
        }
        if self.validation == 0 {
            return Err(ContractError::invalid(
                "darepc.validation",
                "must be at least 1 (the reported conformance comes from fresh samples)",
            ));
        }
        if self.refine.as_ref().is_some_and(|r| r.is_empty()) {
            return Err(ContractError::invalid(
                "darepc.refine",
                "list at least one state",
            ));
        }
        if self.samples == Some(0) {
            return Err(ContractError::invalid(
                "darepc.samples",
                "must be at least 1",
            ));
        }
        self.dryvr
            .validate()
            .map_err(|m| ContractError::invalid("verify", m))?;
        self.fresh
            .validate()
            .map_err(|m| ContractError::invalid("verify.fresh", m))
    }
}

/// Errors of DaRePC.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DarepcError {
    /// Settings, data or learning.
    #[error(transparent)]
    Contract(#[from] ContractError),
    /// The reach engine.
    #[error("reach: {0}")]
    Reach(#[from] ReachError),
}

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

/// Callbacks for progress: a message per step, and validation samples done.
pub struct Hooks<'a> {
    /// Called with a one-line description of each step.
    pub log: &'a (dyn Fn(&str) + Sync),
    /// Called with the number of validation samples finished.
    pub tick: &'a (dyn Fn(u64) + Sync),
}

impl Hooks<'_> {
    /// No output.
    pub fn quiet() -> Hooks<'static> {
        Hooks {
            log: &|_| {},
            tick: &|_| {},
        }
    }
}

struct Pending {
    path: String,
    init: Vec<BoxN>,
}

struct Proved {
    path: String,
    init: Vec<BoxN>,
    tree: ReachTree,
    version: usize,
}

enum Outcome {
    Proved(ReachTree),
    Outside(ReachTree, Option<f64>),
    Unknown(Option<ReachTree>, String),
    /// The tubes satisfy R, but a run conforming to M violates it.
    Conforming(ReachTree, Box<Counterexample>),
}

/// The learning state: the grid, the data and the current contract.
struct Learner<'a> {
    perception: &'a Perception,
    data: &'a Dataset,
    grid: EnvGrid,
    contract: Arc<Contract>,
    version: usize,
    kept_data: Dataset,
}

impl Learner<'_> {
    fn relearn(&mut self) -> Result<(), ContractError> {
        self.kept_data = self.data.filter_env(|e| self.grid.keeps(e));
        let setup = self.perception.setup.as_ref().expect("checked");
        let mut opts = setup.learn.clone();
        // The fixed-data variant: ε follows from the samples left in Ẽ.
        opts.epsilon = None;
        let env = self.grid.kept_hull();
        let mut c = learn(
            &self.perception.agent_id,
            &self.kept_data,
            self.perception.region_of(self.data),
            env.bounds,
            &opts,
            None,
        )?;
        if self.grid.kept() < self.grid.cells().len() {
            c.cells = Some(self.grid.kept_boxes());
        }
        self.contract = Arc::new(c);
        self.version += 1;
        Ok(())
    }
}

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
    let grid = EnvGrid::new(&perception.environment, &opts.cell)?;
    let t = Instant::now();
    // Samples outside E0 (or with a non-finite environment) take no part.
    let kept_data = data.filter_env(|e| grid.keeps(e));
    if kept_data.is_empty() {
        return Err(
            ContractError::invalid("data", "no sample has its environment inside E0").into(),
        );
    }
    let first = learn_first(perception, &kept_data, data, setup)?;
    let mut learner = Learner {
        perception,
        data,
        grid,
        contract: Arc::new(first),
        version: 0,
        kept_data,
    };
    stats.learn_s += t.elapsed().as_secs_f64();
    stats.contracts_learned = 1;
    let root = scn.init_boxes();
    let scale: Vec<Vec<f64>> = root
        .iter()
        .enumerate()
        .map(|(a, b)| {
            b.intervals()
                .iter()
                .enumerate()
                .map(|(i, iv)| if refine[a][i] { iv.width() } else { 0.0 })
                .collect()
        })
        .collect();
    let mut queue: VecDeque<Pending> = VecDeque::new();
    queue.push_back(Pending {
        path: String::new(),
        init: root,
    });
    let mut proved: Vec<Proved> = Vec::new();
    // Partitions left unknown at the refinement bound, with the contract version they were analysed with.
    let mut unresolved: Vec<(Partition, usize)> = Vec::new();
    let mut refuted: Option<Partition> = None;
    let mut steps: Vec<Step> = Vec::new();
    let mut counterexample = None;
    // Why ShrinkEnv can no longer shrink, once it cannot.
    let mut exhausted: Option<String> = None;
    let step = |learner: &Learner, partition: &str, outcome: &str, reason: String| Step {
        partition: partition.to_string(),
        outcome: outcome.to_string(),
        reason,
        kept_cells: learner.grid.kept(),
        samples: learner.contract.training.samples,
        conformance: learner.contract.training.joint,
    };
    'outer: loop {
        while let Some(p) = queue.pop_front() {
            let t = Instant::now();
            let out = analyse(scn, perception, &learner.contract, &p, opts);
            stats.reach_s += t.elapsed().as_secs_f64();
            stats.reach_trees += 1;
            let name = display_path(&p.path);
            // A run conforming to M that violates R: refined like a failed check.
            let (out, conforming) = match out {
                Outcome::Conforming(tree, c) => {
                    (Outcome::Unknown(Some(tree), conforming_reason(&c)), Some(c))
                }
                o => (o, None),
            };
            match out {
                Outcome::Conforming(..) => unreachable!("mapped above"),
                Outcome::Proved(tree) => {
                    steps.push(step(
                        &learner,
                        &p.path,
                        "proved",
                        "every tube box satisfies R".into(),
                    ));
                    (hooks.log)(&format!("partition {name}: proved"));
                    proved.push(Proved {
                        path: p.path,
                        init: p.init,
                        tree,
                        version: learner.version,
                    });
                }
                Outcome::Outside(tree, time) => {
                    let (reason, c, part) = refute(p, tree, time, &learner.grid, "");
                    (hooks.log)(&format!("partition {name}: counterexample ({reason})"));
                    steps.push(step(&learner, &part.path, "unsafe", reason));
                    counterexample = Some(c);
                    refuted = Some(part);
                    break 'outer;
                }
                Outcome::Unknown(tree, reason) => {
                    let split =
                        widest(&p.init, &scale).filter(|_| p.path.len() < opts.max_refinements);
                    let Some((a, i)) = split else {
                        if let Some(c) = conforming {
                            // At the bound, the conforming run refutes X_c under M.
                            let tree = tree.expect("a conforming run comes with its tree");
                            let time = c.run.violation_time;
                            let (_, mut sc, mut part) = refute(p, tree, time, &learner.grid, "");
                            part.reason = format!(
                                "{reason} (refinement bound {} reached)",
                                opts.max_refinements
                            );
                            (hooks.log)(&format!(
                                "partition {name}: counterexample ({})",
                                part.reason
                            ));
                            steps.push(step(&learner, &part.path, "unsafe", part.reason.clone()));
                            sc.run = Some(*c);
                            counterexample = Some(sc);
                            refuted = Some(part);
                            break 'outer;
                        }
                        let reason = format!(
                            "{reason} (refinement bound {} reached)",
                            opts.max_refinements
                        );
                        (hooks.log)(&format!("partition {name}: unresolved: {reason}"));
                        steps.push(step(&learner, &p.path, "unresolved", reason.clone()));
                        unresolved.push((
                            Partition {
                                depth: p.path.len(),
                                path: p.path,
                                init: p.init,
                                verdict: Verdict::Unknown,
                                reason,
                                tree,
                            },
                            learner.version,
                        ));
                        continue;
                    };
                    // RefineState.
                    let (lo, hi) = p.init[a].bisect(i);
                    for (suffix, half) in [("0", lo), ("1", hi)] {
                        let mut init = p.init.clone();
                        init[a] = half;
                        queue.push_back(Pending {
                            path: format!("{}{suffix}", p.path),
                            init,
                        });
                    }
                    stats.refine_state += 1;
                    // ShrinkEnv, then relearn; undone when too few samples would be left to learn.
                    let mut removed = 0;
                    let mut note = String::new();
                    if exhausted.is_none() {
                        let before = learner.grid.clone();
                        let (before_contract, before_version) =
                            (learner.contract.clone(), learner.version);
                        removed = learner.grid.shrink(
                            &learner.kept_data,
                            &learner.contract,
                            opts.shrink_fraction,
                        );
                        if removed == 0 {
                            exhausted = Some("only the nominal cell is left".into());
                        } else {
                            let t = Instant::now();
                            let relearned = learner.relearn();
                            stats.learn_s += t.elapsed().as_secs_f64();
                            let undo = match relearned {
                                Ok(()) => {
                                    stats.contracts_learned += 1;
                                    let (a, b) = (width(&before_contract, data), width(&learner.contract, data));
                                    if b < a {
                                        stats.shrink_env += 1;
                                        None
                                    } else {
                                        Some(format!("ShrinkEnv undone, it no longer tightens the contract (mean normalised radius {a:.4} -> {b:.4}: the data left widen epsilon more than the cells removed narrow the errors)"))
                                    }
                                }
                                Err(e) => Some(format!("ShrinkEnv undone, no contract can be learned on what it leaves: {e}")),
                            };
                            if let Some(why) = undo {
                                learner.grid = before;
                                learner.kept_data =
                                    learner.data.filter_env(|e| learner.grid.keeps(e));
                                learner.contract = before_contract;
                                learner.version = before_version;
                                removed = 0;
                                exhausted = Some(why);
                            }
                        }
                        if let Some(why) = &exhausted {
                            note = format!("; ShrinkEnv stops: {why}");
                        }
                    }
                    let what = format!(
                        "{reason}; bisected '{}'{}{note}",
                        p.init[a].names()[i],
                        if removed > 0 {
                            format!(", removed {removed} cells")
                        } else {
                            String::new()
                        }
                    );
                    (hooks.log)(&format!(
                        "partition {name}: refined ({what}); {} cells, contract on {} samples at {:.2} %",
                        learner.grid.kept(),
                        learner.contract.training.samples,
                        100.0 * learner.contract.training.joint
                    ));
                    steps.push(step(&learner, &p.path, "refined", what));
                }
            }
        }
        // Recheck the partitions proved with an older contract.
        // Unresolved partitions analysed with an older contract: the final one may prove them.
        let old: Vec<usize> = (0..unresolved.len())
            .filter(|&k| unresolved[k].1 != learner.version)
            .collect();
        if !old.is_empty() {
            let outs: Vec<Outcome> = old
                .par_iter()
                .map(|&k| {
                    let p = Pending {
                        path: unresolved[k].0.path.clone(),
                        init: unresolved[k].0.init.clone(),
                    };
                    analyse(scn, perception, &learner.contract, &p, opts)
                })
                .collect();
            stats.reach_trees += outs.len();
            stats.rechecked += outs.len();
            let mut promoted = Vec::new();
            let mut outside = None;
            for (&k, out) in old.iter().zip(outs) {
                unresolved[k].1 = learner.version;
                match out {
                    Outcome::Proved(tree) => promoted.push((k, tree)),
                    Outcome::Outside(tree, time) => {
                        if outside.is_none() {
                            outside = Some((k, tree, time));
                        }
                    }
                    Outcome::Conforming(tree, c) => {
                        unresolved[k].0.tree = Some(tree);
                        unresolved[k].0.reason = format!(
                            "{} with the final contract (refinement bound {} reached)",
                            conforming_reason(&c),
                            opts.max_refinements
                        );
                    }
                    Outcome::Unknown(tree, why) => {
                        if tree.is_some() {
                            unresolved[k].0.tree = tree;
                        }
                        unresolved[k].0.reason = format!(
                            "{why} with the final contract (refinement bound {} reached)",
                            opts.max_refinements
                        );
                    }
                }
            }
            if let Some((k, tree, time)) = outside {
                let (q, _) = unresolved.remove(k);
                let p = Pending {
                    path: q.path,
                    init: q.init,
                };
                let (reason, c, part) =
                    refute(p, tree, time, &learner.grid, "with the final contract ");
                (hooks.log)(&format!(
                    "partition {}: counterexample ({reason})",
                    display_path(&part.path)
                ));
                steps.push(step(&learner, &part.path, "unsafe", reason));
                counterexample = Some(c);
                refuted = Some(part);
                break 'outer;
            }
            for (k, tree) in promoted.into_iter().rev() {
                let (p, _) = unresolved.remove(k);
                steps.push(step(
                    &learner,
                    &p.path,
                    "proved",
                    "proved by the final contract after it had been left unresolved".into(),
                ));
                proved.push(Proved {
                    path: p.path,
                    init: p.init,
                    tree,
                    version: learner.version,
                });
            }
        }
        let stale: Vec<usize> = (0..proved.len())
            .filter(|&k| proved[k].version != learner.version)
            .collect();
        if stale.is_empty() {
            break;
        }
        (hooks.log)(&format!(
            "checking {} proved partitions with the final contract",
            stale.len()
        ));
        let t = Instant::now();
        let outs: Vec<Outcome> = stale
            .par_iter()
            .map(|&k| {
                let p = Pending {
                    path: proved[k].path.clone(),
                    init: proved[k].init.clone(),
                };
                analyse(scn, perception, &learner.contract, &p, opts)
            })
            .collect();
        stats.reach_s += t.elapsed().as_secs_f64();
        stats.reach_trees += outs.len();
        stats.rechecked += outs.len();
        let mut failed = Vec::new();
        for (&k, out) in stale.iter().zip(outs) {
            match out {
                Outcome::Proved(tree) => {
                    proved[k].tree = tree;
                    proved[k].version = learner.version;
                }
                _ => failed.push(k),
            }
        }
        for &k in failed.iter().rev() {
            let p = proved.remove(k);
            steps.push(step(
                &learner,
                &p.path,
                "rechecked",
                "no longer proved with the final contract: analysed again".into(),
            ));
            queue.push_back(Pending {
                path: p.path,
                init: p.init,
            });
        }
        if queue.is_empty() {
            break;
        }
    }
    // The final contract's conformance on fresh samples over Ẽ.
    let t = Instant::now();
    let grid = &learner.grid;
    let fresh = perception.draw_with(
        scn,
        &|rng| grid.sample_kept(rng),
        opts.validation,
        mix(setup.seed, 0xda7e_7a11d),
        hooks.tick,
    )?;
    stats.validation_s = t.elapsed().as_secs_f64();
    let mut contract = (*learner.contract).clone();
    let validation = contract.conformance(&fresh)?;
    contract.validation = Some(validation.clone());
    learner.grid.record(data, &contract);
    let mut verdict = if counterexample.is_some() {
        Verdict::Unsafe
    } else if unresolved.is_empty() {
        Verdict::Safe
    } else {
        Verdict::Unknown
    };
    let final_scenario = with_contract(scn, perception, &learner.contract);
    let last = learner.version;
    let mut partitions: Vec<Partition> = proved
        .into_iter()
        .map(|p| Partition {
            depth: p.path.len(),
            path: p.path,
            init: p.init,
            verdict: Verdict::Safe,
            reason: if p.version == last {
                "every tube box satisfies R with the final contract".into()
            } else {
                format!("every tube box satisfies R with an earlier contract (version {} of {last}); not checked again, a counterexample ended the analysis", p.version)
            },
            tree: Some(p.tree),
        })
        .chain(unresolved.into_iter().map(|(p, _)| p))
        .chain(refuted)
        .collect();
    partitions.extend(queue.into_iter().map(|p| Partition {
        depth: p.path.len(),
        path: p.path,
        init: p.init,
        verdict: Verdict::Unknown,
        reason: "not analysed: a counterexample was found first".into(),
        tree: None,
    }));
    partitions.sort_by(|a, b| a.path.cmp(&b.path));
    let tubes = partitions
        .iter()
        .filter_map(|p| p.tree.as_ref().map(|t| t.tubes))
        .sum();
    // The tubes come from their own samples: validate them on fresh runs under M.
    let mut fresh = None;
    if verdict == Verdict::Safe {
        let f = validate_fresh(
            &final_scenario,
            &partitions,
            &opts.fresh,
            mix(scn.seed, 0xF2E5),
        );
        if let Some(why) = &f.escape {
            (hooks.log)(&format!("fresh-run validation failed: {why}"));
            verdict = Verdict::Unknown;
        }
        fresh = Some(f);
    }
    let guarantee = guarantee(
        verdict,
        &partitions,
        &contract,
        &validation,
        opts,
        tubes,
        fresh.as_ref(),
    );
    // A concrete run conforming to M refutes "safe under M" outright.
    let guarantee = match counterexample.as_ref().and_then(|c| c.run.as_ref()) {
        Some(run) if verdict == Verdict::Unsafe => {
            conforming_guarantee(run, &conformance_statement(&contract, &validation))
        }
        _ => guarantee,
    };
    let g = &learner.grid;
    let environment = EnvironmentResult {
        bounds: g.environment().bounds.clone(),
        nominal: g.environment().nominal.clone(),
        sides: g.sides().to_vec(),
        counts: g.counts().to_vec(),
        cells: g.cells().to_vec(),
        kept: g.kept(),
        kept_hull: g.kept_hull().bounds,
    };
    stats.wall_time_s = start.elapsed().as_secs_f64();
    Ok(DarepcResult {
        verdict,
        guarantee,
        environment,
        training: contract.training.clone(),
        validation,
        contract,
        partitions,
        counterexample,
        steps,
        stats,
    })
}

/// The contract's size: over the states of `data`, the mean of M_r,d(x) / s_d
/// averaged over the dimensions, s_d the mean absolute deviation of ŷ_d − x_d
/// in `data` (a fixed scale, so contracts on different Ẽ compare).
fn width(contract: &Contract, data: &Dataset) -> f64 {
    let n = data.len().max(1) as f64;
    let mut total = 0.0;
    for (k, d) in contract.dims.iter().enumerate() {
        let scale = (0..data.len())
            .map(|i| (data.y(i)[k] - data.x(i)[d.index]).abs())
            .sum::<f64>()
            / n;
        let r = (0..data.len()).map(|i| d.radius_at(data.x(i))).sum::<f64>() / n;
        total += r / if scale > 0.0 { scale } else { 1.0 };
    }
    total / contract.dims.len().max(1) as f64
}

/// The first contract, over all of E0 (fixed-data variant), on `kept`; the region from `all`.
fn learn_first(
    perception: &Perception,
    kept: &Dataset,
    all: &Dataset,
    setup: &crate::analysis::ContractSetup,
) -> Result<Contract, ContractError> {
    let mut opts = setup.learn.clone();
    opts.epsilon = None;
    learn(
        &perception.agent_id,
        kept,
        perception.region_of(all),
        perception.environment.bounds.clone(),
        &opts,
        None,
    )
}

fn check_data(perception: &Perception, data: &Dataset) -> Result<(), ContractError> {
    let observed: Vec<&str> = perception
        .observer
        .observed()
        .iter()
        .map(|&i| perception.state_names[i].as_str())
        .collect();
    if data.state_names != perception.state_names
        || data.env_names != perception.environment.names()
        || data
            .observed
            .iter()
            .map(String::as_str)
            .ne(observed.iter().copied())
    {
        return Err(ContractError::invalid(
            "data",
            format!(
                "the data has states {:?}, environment {:?} and observations {:?}; the scenario needs {:?}, {:?} and {:?}",
                data.state_names,
                data.env_names,
                data.observed,
                perception.state_names,
                perception.environment.names(),
                observed
            ),
        ));
    }
    if data.is_empty() {
        return Err(ContractError::invalid("data", "no samples"));
    }
    Ok(())
}

/// Which (agent, state) RefineState may bisect.
fn refine_mask(
    scn: &Scenario,
    perception: &Perception,
    opts: &DarepcOptions,
) -> Result<Vec<Vec<bool>>, ContractError> {
    let names = scn.state_names();
    let Some(list) = &opts.refine else {
        return Ok(names.iter().map(|n| vec![true; n.len()]).collect());
    };
    if list.is_empty() {
        return Err(ContractError::invalid(
            "darepc.refine",
            "list at least one state",
        ));
    }
    let mut mask: Vec<Vec<bool>> = names.iter().map(|n| vec![false; n.len()]).collect();
    for s in list {
        let i = perception
            .state_names
            .iter()
            .position(|n| n == s)
            .ok_or_else(|| {
                ContractError::invalid(
                    "darepc.refine",
                    format!(
                        "unknown state '{s}' of agent '{}' (states: {})",
                        perception.agent_id,
                        perception.state_names.join(", ")
                    ),
                )
            })?;
        mask[perception.agent][i] = true;
    }
    Ok(mask)
}

/// `scn` with the observed agent's sensor replaced by the contract.
fn with_contract(scn: &Scenario, perception: &Perception, contract: &Arc<Contract>) -> Scenario {
    let mut s = scn.clone();
    s.agents[perception.agent].sensor = Arc::new(ContractSensor::new(contract.clone()));
    s
}

fn analyse(
    scn: &Scenario,
    perception: &Perception,
    contract: &Arc<Contract>,
    p: &Pending,
    opts: &DarepcOptions,
) -> Outcome {
    let s = with_contract(scn, perception, contract);
    let seed = mix(scn.seed, path_id(&p.path));
    let tree = match reach_tree(&s, &p.init, &opts.dryvr, seed) {
        Ok(t) => t,
        Err(e) => return Outcome::Unknown(None, format!("the reach failed: {e}")),
    };
    match tree.check() {
        Truth::True => {
            // Before calling it proved, try to break it with perception inside M.
            if let Some(c) = attack(&s, p, opts, seed) {
                return Outcome::Conforming(tree, c);
            }
            Outcome::Proved(tree)
        }
        Truth::False => {
            let time = outside_time(&tree);
            Outcome::Outside(tree, time)
        }
        Truth::Unknown => {
            // A run conforming to M that violates R is the evidence to keep
            // should the refinement bound be reached.
            if let Some(c) = attack(&s, p, opts, seed) {
                return Outcome::Conforming(tree, c);
            }
            let reason = match &tree.incomplete {
                Some(why) => format!("the reach tree is incomplete: {why}"),
                None => "some tube boxes are partly outside R".to_string(),
            };
            Outcome::Unknown(Some(tree), reason)
        }
    }
}

/// The adversarial search on a partition with the contract sensor: a
/// confirmed run whose observations all lie in M(x) and which violates R.
fn attack(
    s: &Scenario,
    p: &Pending,
    opts: &DarepcOptions,
    seed: u64,
) -> Option<Box<Counterexample>> {
    if opts.attack_budget == 0 || !has_set_valued_sensor(s, &p.init) {
        return None;
    }
    let attack = FalsifyOptions {
        budget: opts.attack_budget,
        ..FalsifyOptions::default()
    };
    falsify_in(s, &p.init, &attack, mix(seed, 0xA77AC))
        .counterexample
        .map(Box::new)
}

/// Why a conforming run refutes a partition, in words.
fn conforming_reason(c: &Counterexample) -> String {
    format!(
        "a run whose observations all lie in M(x) violates R at t = {} (robustness {:.3e}; its error sequence is recorded)",
        c.run.violation_time.unwrap_or(f64::NAN),
        c.run.robustness
    )
}

/// The counterexample ⟨X_c, Ẽ⟩ of partition `p` whose `tree` leaves R entirely from `time`:
/// the reason (prefixed), the counterexample and the refuted partition.
fn refute(
    p: Pending,
    tree: ReachTree,
    time: Option<f64>,
    grid: &EnvGrid,
    prefix: &str,
) -> (String, SetCounterexample, Partition) {
    let reason = match time {
        Some(t) => format!("{prefix}a tube box from t = {t} lies entirely outside R"),
        None => format!("{prefix}a tube box lies entirely outside R"),
    };
    let c = SetCounterexample {
        partition: p.path.clone(),
        init: p.init.clone(),
        cells: kept_indices(grid),
        time,
        run: None,
    };
    let part = Partition {
        depth: p.path.len(),
        path: p.path,
        init: p.init,
        verdict: Verdict::Unsafe,
        reason: reason.clone(),
        tree: Some(tree),
    };
    (reason, c, part)
}

/// Start of the first tube box entirely outside R.
fn outside_time(tree: &ReachTree) -> Option<f64> {
    tree.nodes
        .iter()
        .filter_map(|n| n.violation_time)
        .min_by(f64::total_cmp)
}

fn kept_indices(g: &EnvGrid) -> Vec<usize> {
    g.cells()
        .iter()
        .enumerate()
        .filter(|(_, c)| c.removed_at.is_none())
        .map(|(i, _)| i)
        .collect()
}

fn display_path(p: &str) -> String {
    if p.is_empty() {
        "X0".into()
    } else {
        format!("X0/{p}")
    }
}

/// What the contract's conformance rests on, in words.
fn conformance_statement(contract: &Contract, validation: &Conformance) -> String {
    format!(
        "the contract M over the kept environments Ẽ held on {:.2} % of {} fresh samples drawn uniformly over Ẽ, so its true conformance there is >= {:.2} % with confidence {} % ({}); it was calibrated to {:.2} % on its {} training samples (Proposition 2 read on them gives >= {:.2} %, an optimistic figure: M was fitted and Ẽ chosen on those samples)",
        100.0 * validation.joint,
        validation.samples,
        100.0 * validation.lower_bound,
        crate::contracts::confidence_percent(contract.delta),
        validation.basis(),
        100.0 * contract.training.joint,
        contract.training.samples,
        100.0 * contract.training.lower_bound,
    )
}

/// The guarantee of `unsafe` by a run whose observations all lie in M(x).
fn conforming_guarantee(run: &Counterexample, pc: &str) -> Guarantee {
    let t = run.run.violation_time.unwrap_or(f64::NAN);
    Guarantee::Sound {
        basis: format!(
            "under the contract sensor M: a run from X_c whose every observation lies in M(x) violates R at t = {t:.2} s, confirmed as `falsify` confirms a run (replayed with tighter integrations for a continuous plant; a discrete-time plant is evaluated step by step) and replayable from its initial state, seed and recorded error sequence. It refutes 'safe under M' (a claim about the model with M as its perception), not the real observer: whether the observer errs like this is not shown, so simulate from X_c under Ẽ with the observer to look for a real failure; {pc}"
        ),
    }
}

/// What the verdict guarantees (besides a conforming counterexample: [`conforming_guarantee`]).
fn guarantee(
    verdict: Verdict,
    partitions: &[Partition],
    contract: &Contract,
    validation: &Conformance,
    opts: &DarepcOptions,
    tubes: usize,
    fresh: Option<&FreshReport>,
) -> Guarantee {
    let pc = conformance_statement(contract, validation);
    let samples = partitions
        .iter()
        .filter_map(|p| p.tree.as_ref().map(|t| t.samples))
        .min()
        .unwrap_or(0);
    match (verdict, fresh) {
        (Verdict::Safe, Some(fresh)) => {
            let Guarantee::Probabilistic {
                samples,
                random_samples,
                epsilon,
                delta,
                fresh_runs,
                distribution,
                statement,
                ..
            } = dryvr_guarantee(partitions, &opts.dryvr, tubes, fresh)
            else {
                unreachable!("a DryVR guarantee is probabilistic")
            };
            Guarantee::Probabilistic {
                method: "darepc".into(),
                samples,
                random_samples,
                epsilon,
                delta,
                tubes,
                fresh_runs,
                distribution,
                statement: format!(
                    "every partition's reach tubes, computed with one contract sensor M, satisfy R, and an adversarial search of {} runs per partition (observation errors inside M) found no violation: a run from X0 under an environment of Ẽ satisfies R if every observation along it lies in M(x) and the tubes hold; for the tubes, under M: {statement}; {pc}. Conformance is per observation over the sampling distribution, not per run",
                    opts.attack_budget
                ),
            }
        }
        (Verdict::Unsafe, _) => Guarantee::Probabilistic {
            method: "darepc".into(),
            samples,
            random_samples: opts.dryvr.random_count(),
            epsilon: None,
            delta: None,
            tubes,
            fresh_runs: 0,
            distribution: String::new(),
            statement: format!(
                "with the contract sensor M, X_c is refuted: either its tube lies entirely outside R at some time (every run from X_c whose observations lie in M(x) violates R, if the tubes hold), or a concrete run from X_c whose every observation lies in M(x) violates R (its error sequence is recorded); {pc}. This is a counterexample under M, a candidate for the real observer: simulate it from X_c under Ẽ to confirm it"
            ),
        },
        (Verdict::Safe, None) | (Verdict::Unknown, _) => Guarantee::None {
            reason: match fresh.and_then(|f| f.escape.as_ref()) {
                Some(why) => format!(
                    "every partition's tubes satisfy R with M, but the tubes fail their validation on fresh runs under M: {why}"
                ),
                None => format!(
                    "some partitions were still neither proved nor refuted after {} bisections",
                    opts.max_refinements
                ),
            },
        },
    }
}
