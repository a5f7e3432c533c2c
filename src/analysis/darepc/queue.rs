//! The refinement loop of Algorithm 2: pop a partition, check it with the
//! current contract, and prove it, refute it, or RefineState + ShrinkEnv;
//! once the queue is empty, check again what an older contract settled
//! (see `final_contract`).

use std::collections::VecDeque;
use std::ops::ControlFlow;
use std::time::Instant;

use super::check::{analyse, conforming_reason, display_path, refute, Outcome, Pending, Proved};
use super::options::{DarepcOptions, Hooks};
use super::relearn::Learner;
use super::result::{DarepcStats, SetCounterexample, Step};
use crate::analysis::counterexample::Counterexample;
use crate::analysis::partition::Partition;
use crate::analysis::partition::{bisect, widest};
use crate::analysis::perception::Perception;
use crate::analysis::verdict::Verdict;
use crate::contracts::ContractError;
use crate::hybrid::{ReachTree, Scenario};

/// The state of the refinement.
pub(super) struct Refinement<'a> {
    pub scn: &'a Scenario,
    pub perception: &'a Perception,
    pub opts: &'a DarepcOptions,
    pub hooks: &'a Hooks<'a>,
    pub learner: Learner<'a>,
    pub stats: DarepcStats,
    /// The root box's widths over the dimensions RefineState may bisect (0 elsewhere).
    scale: Vec<Vec<f64>>,
    pub queue: VecDeque<Pending>,
    pub proved: Vec<Proved>,
    /// Partitions left unknown at the refinement bound, with the contract version they were analysed with.
    pub unresolved: Vec<(Partition, usize)>,
    pub refuted: Option<Partition>,
    pub steps: Vec<Step>,
    pub counterexample: Option<SetCounterexample>,
}

impl<'a> Refinement<'a> {
    /// The refinement of X0 (the root partition queued), bisecting only along `refine`.
    pub fn new(
        scn: &'a Scenario,
        perception: &'a Perception,
        opts: &'a DarepcOptions,
        hooks: &'a Hooks<'a>,
        learner: Learner<'a>,
        stats: DarepcStats,
        refine: &[Vec<bool>],
    ) -> Refinement<'a> {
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
        Refinement {
            scn,
            perception,
            opts,
            hooks,
            learner,
            stats,
            scale,
            queue: VecDeque::from([Pending {
                path: String::new(),
                init: root,
            }]),
            proved: Vec::new(),
            unresolved: Vec::new(),
            refuted: None,
            steps: Vec::new(),
            counterexample: None,
        }
    }

    /// Refine until a counterexample is found or every partition is settled
    /// with the final contract.
    pub fn run(&mut self) {
        loop {
            if self.drain().is_break()
                || self.recheck_unresolved().is_break()
                || self.recheck_proved().is_break()
            {
                return;
            }
        }
    }

    /// Log `message` through the hooks.
    pub fn log(&self, message: &str) {
        (self.hooks.log)(message);
    }

    /// Record the step `outcome` on `partition` with the learner as it is now.
    pub fn step(&mut self, partition: &str, outcome: &str, reason: String) {
        let s = self.learner.step(partition, outcome, reason);
        self.steps.push(s);
    }

    /// Analyse the queue until it is empty; break at a counterexample.
    fn drain(&mut self) -> ControlFlow<()> {
        while !self.queue.is_empty() {
            if let Some(why) = (self.hooks.stop)() {
                self.log(&format!("stopped: {why}"));
                self.stats.stopped = Some(why);
                return ControlFlow::Break(());
            }
            let Some(p) = self.queue.pop_front() else {
                break;
            };
            let t = Instant::now();
            let out = analyse(
                self.scn,
                self.perception,
                &self.learner.contract,
                &p,
                self.opts,
            );
            self.stats.reach_s += t.elapsed().as_secs_f64();
            self.stats.reach_trees += 1;
            match out {
                Outcome::Proved(tree) => self.prove(p, tree),
                Outcome::Outside(tree, time) => {
                    self.refute(p, tree, time, "");
                    return ControlFlow::Break(());
                }
                // A run conforming to M that violates R: refined like a failed check.
                Outcome::Conforming(tree, c) => {
                    let reason = conforming_reason(&c);
                    self.unknown(p, Some(tree), reason, Some(c))?;
                }
                Outcome::Unknown(tree, reason) => self.unknown(p, tree, reason, None)?,
            }
        }
        ControlFlow::Continue(())
    }

    /// Partition `p` is proved with the current contract.
    fn prove(&mut self, p: Pending, tree: ReachTree) {
        self.step(&p.path, "proved", "every tube box satisfies R".into());
        self.log(&format!("partition {}: proved", display_path(&p.path)));
        self.proved.push(Proved {
            path: p.path,
            init: p.init,
            tree,
            version: self.learner.version,
        });
    }

    /// Partition `p`'s `tree` lies entirely outside R from `time`: the
    /// counterexample ⟨X_c, Ẽ⟩ (its reason starting with `prefix`).
    pub fn refute(&mut self, p: Pending, tree: ReachTree, time: Option<f64>, prefix: &str) {
        let (reason, c, part) = refute(p, tree, time, &self.learner.grid, prefix);
        self.log(&format!(
            "partition {}: counterexample ({reason})",
            display_path(&part.path)
        ));
        self.step(&part.path, "unsafe", reason);
        self.counterexample = Some(c);
        self.refuted = Some(part);
    }

    /// Partition `p` is neither proved nor refuted by its tubes (`reason`;
    /// `conforming`: a run conforming to M violates R): RefineState and
    /// ShrinkEnv, or at the refinement bound refute it by the conforming run
    /// (break) or leave it unresolved.
    fn unknown(
        &mut self,
        p: Pending,
        tree: Option<ReachTree>,
        reason: String,
        conforming: Option<Box<Counterexample>>,
    ) -> ControlFlow<()> {
        let split =
            widest(&p.init, &self.scale).filter(|_| p.path.len() < self.opts.max_refinements);
        let Some((a, i)) = split else {
            return self.at_bound(p, tree, reason, conforming);
        };
        self.refine(p, a, i, reason);
        ControlFlow::Continue(())
    }

    /// Partition `p` is unknown at the refinement bound: refuted by the
    /// conforming run if there is one (break), else unresolved.
    fn at_bound(
        &mut self,
        p: Pending,
        tree: Option<ReachTree>,
        reason: String,
        conforming: Option<Box<Counterexample>>,
    ) -> ControlFlow<()> {
        let name = display_path(&p.path);
        let reason = format!(
            "{reason} (refinement bound {} reached)",
            self.opts.max_refinements
        );
        if let Some(c) = conforming {
            // At the bound, the conforming run refutes X_c under M.
            let tree = tree.expect("a conforming run comes with its tree");
            let time = c.run.violation_time;
            let (_, mut sc, mut part) = refute(p, tree, time, &self.learner.grid, "");
            part.reason = reason;
            self.log(&format!(
                "partition {name}: counterexample ({})",
                part.reason
            ));
            self.step(&part.path, "unsafe", part.reason.clone());
            sc.run = Some(*c);
            self.counterexample = Some(sc);
            self.refuted = Some(part);
            return ControlFlow::Break(());
        }
        self.log(&format!("partition {name}: unresolved: {reason}"));
        self.step(&p.path, "unresolved", reason.clone());
        let part = Partition::new(p.path, p.init, Verdict::Unknown, reason, tree);
        self.unresolved.push((part, self.learner.version));
        ControlFlow::Continue(())
    }

    /// RefineState: bisect `p` along dimension `i` of agent `a` and queue
    /// both halves; then ShrinkEnv and relearn.
    fn refine(&mut self, p: Pending, a: usize, i: usize, reason: String) {
        for (path, init) in bisect(&p.path, &p.init, a, i) {
            self.queue.push_back(Pending { path, init });
        }
        self.stats.refine_state += 1;
        // ShrinkEnv, then relearn; undone when too few samples would be left to learn.
        let (removed, note) = self
            .learner
            .shrink_env(self.opts.shrink_fraction, &mut self.stats);
        let what = format!(
            "{reason}; bisected '{}'{}{note}",
            p.init[a].names()[i],
            if removed > 0 {
                format!(", removed {removed} cells")
            } else {
                String::new()
            }
        );
        let l = &self.learner;
        self.log(&format!(
            "partition {}: refined ({what}); {} cells, contract on {} samples at {:.2} %",
            display_path(&p.path),
            l.grid.kept(),
            l.contract.training.samples,
            100.0 * l.contract.training.joint
        ));
        self.step(&p.path, "refined", what);
    }
}

/// Which (agent, state) RefineState may bisect.
pub(super) fn refine_mask(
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
