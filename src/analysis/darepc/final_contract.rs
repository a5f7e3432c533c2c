//! When the queue is empty: partitions settled with an older contract are
//! checked again with the final one (in parallel). Unresolved ones it
//! proves are promoted, one it refutes ends the analysis; proved ones it no
//! longer proves go back to the queue. The returned proof uses one contract.

use std::ops::ControlFlow;
use std::time::Instant;

use rayon::prelude::*;

use super::check::{analyse, conforming_reason, Outcome, Pending, Proved};
use super::queue::Refinement;
use crate::hybrid::ReachTree;

impl Refinement<'_> {
    /// Check `parts` again with the current contract (counted as rechecks).
    fn analyse_again(&mut self, parts: Vec<Pending>) -> Vec<Outcome> {
        let (scn, perception, opts) = (self.scn, self.perception, self.opts);
        let contract = &self.learner.contract;
        let outs: Vec<Outcome> = parts
            .par_iter()
            .map(|p| analyse(scn, perception, contract, p, opts))
            .collect();
        self.stats.reach_trees += outs.len();
        self.stats.rechecked += outs.len();
        outs
    }

    /// Unresolved partitions analysed with an older contract: the final one
    /// may prove them, or refute one (break).
    pub(super) fn recheck_unresolved(&mut self) -> ControlFlow<()> {
        let version = self.learner.version;
        let old: Vec<usize> = (0..self.unresolved.len())
            .filter(|&k| self.unresolved[k].1 != version)
            .collect();
        if old.is_empty() {
            return ControlFlow::Continue(());
        }
        let parts = old
            .iter()
            .map(|&k| Pending {
                path: self.unresolved[k].0.path.clone(),
                init: self.unresolved[k].0.init.clone(),
            })
            .collect();
        let outs = self.analyse_again(parts);
        let bound = self.opts.max_refinements;
        let mut promoted = Vec::new();
        let mut outside = None;
        for (&k, out) in old.iter().zip(outs) {
            let (q, v) = &mut self.unresolved[k];
            *v = version;
            match out {
                Outcome::Proved(tree) => promoted.push((k, tree)),
                Outcome::Outside(tree, time) => {
                    if outside.is_none() {
                        outside = Some((k, tree, time));
                    }
                }
                Outcome::Conforming(tree, c) => {
                    q.tree = Some(tree);
                    q.reason = format!(
                        "{} with the final contract (refinement bound {bound} reached)",
                        conforming_reason(&c)
                    );
                }
                Outcome::Unknown(tree, why) => {
                    if tree.is_some() {
                        q.tree = tree;
                    }
                    q.reason =
                        format!("{why} with the final contract (refinement bound {bound} reached)");
                }
            }
        }
        if let Some((k, tree, time)) = outside {
            let (q, _) = self.unresolved.remove(k);
            let p = Pending {
                path: q.path,
                init: q.init,
            };
            self.refute(p, tree, time, "with the final contract ");
            return ControlFlow::Break(());
        }
        self.promote(promoted);
        ControlFlow::Continue(())
    }

    /// Move the unresolved partitions `promoted` (by increasing index, with
    /// their trees) to the proved ones.
    fn promote(&mut self, promoted: Vec<(usize, ReachTree)>) {
        for (k, tree) in promoted.into_iter().rev() {
            let (p, _) = self.unresolved.remove(k);
            self.step(
                &p.path,
                "proved",
                "proved by the final contract after it had been left unresolved".into(),
            );
            self.proved.push(Proved {
                path: p.path,
                init: p.init,
                tree,
                version: self.learner.version,
            });
        }
    }

    /// Proved partitions analysed with an older contract, checked with the
    /// final one: those it no longer proves go back to the queue. Breaks
    /// when none was stale or none went back.
    pub(super) fn recheck_proved(&mut self) -> ControlFlow<()> {
        let version = self.learner.version;
        let stale: Vec<usize> = (0..self.proved.len())
            .filter(|&k| self.proved[k].version != version)
            .collect();
        if stale.is_empty() {
            return ControlFlow::Break(());
        }
        self.log(&format!(
            "checking {} proved partitions with the final contract",
            stale.len()
        ));
        let t = Instant::now();
        let parts = stale
            .iter()
            .map(|&k| Pending {
                path: self.proved[k].path.clone(),
                init: self.proved[k].init.clone(),
            })
            .collect();
        let outs = self.analyse_again(parts);
        self.stats.reach_s += t.elapsed().as_secs_f64();
        let mut failed = Vec::new();
        for (&k, out) in stale.iter().zip(outs) {
            match out {
                Outcome::Proved(tree) => {
                    self.proved[k].tree = tree;
                    self.proved[k].version = version;
                }
                _ => failed.push(k),
            }
        }
        for &k in failed.iter().rev() {
            let p = self.proved.remove(k);
            self.step(
                &p.path,
                "rechecked",
                "no longer proved with the final contract: analysed again".into(),
            );
            self.queue.push_back(Pending {
                path: p.path,
                init: p.init,
            });
        }
        if self.queue.is_empty() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
}
