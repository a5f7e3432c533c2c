//! ShrinkEnv: remove the worst cells of Ẽ and relearn M_Ẽ; undone when the
//! new contract is no tighter, or none can be learned on what is left.

use std::sync::Arc;
use std::time::Instant;

use super::relearn::Learner;
use super::result::DarepcStats;
use crate::contracts::{Contract, Dataset, EnvGrid};

/// The learning state before a ShrinkEnv, to undo it.
struct Before {
    grid: EnvGrid,
    contract: Arc<Contract>,
    version: usize,
}

impl Learner<'_> {
    /// ShrinkEnv by `fraction` of the kept cells, then relearn (counted in
    /// `stats`), unless it has stopped: the cells removed (0 when undone)
    /// and, once ShrinkEnv stops, a note saying why (`"; ShrinkEnv stops: …"`).
    pub(super) fn shrink_env(&mut self, fraction: f64, stats: &mut DarepcStats) -> (usize, String) {
        if self.exhausted.is_some() {
            return (0, String::new());
        }
        let removed = self.shrink_and_relearn(fraction, stats);
        let note = match &self.exhausted {
            Some(why) => format!("; ShrinkEnv stops: {why}"),
            None => String::new(),
        };
        (removed, note)
    }

    /// Remove cells and relearn; undo both (and record why ShrinkEnv stops)
    /// when the contract does not get tighter. The cells removed and kept.
    fn shrink_and_relearn(&mut self, fraction: f64, stats: &mut DarepcStats) -> usize {
        let before = Before {
            grid: self.grid.clone(),
            contract: self.contract.clone(),
            version: self.version,
        };
        let removed = self.grid.shrink(&self.kept_data, &self.contract, fraction);
        if removed == 0 {
            self.exhausted = Some("only the nominal cell is left".into());
            return 0;
        }
        match self.relearn_tighter(&before.contract, stats) {
            None => removed,
            Some(why) => {
                self.undo(before);
                self.exhausted = Some(why);
                0
            }
        }
    }

    /// Relearn on the shrunk Ẽ; why to undo the shrink, if it should be:
    /// no contract can be learned, or it is no tighter than `before`.
    fn relearn_tighter(&mut self, before: &Contract, stats: &mut DarepcStats) -> Option<String> {
        let t = Instant::now();
        let relearned = self.relearn();
        stats.learn_s += t.elapsed().as_secs_f64();
        match relearned {
            Ok(()) => {
                stats.contracts_learned += 1;
                let (a, b) = (width(before, self.data), width(&self.contract, self.data));
                if b < a {
                    stats.shrink_env += 1;
                    None
                } else {
                    Some(format!("ShrinkEnv undone, it no longer tightens the contract (mean normalised radius {a:.4} -> {b:.4}: the data left widen epsilon more than the cells removed narrow the errors)"))
                }
            }
            Err(e) => Some(format!(
                "ShrinkEnv undone, no contract can be learned on what it leaves: {e}"
            )),
        }
    }

    /// Back to the state `before` the shrink.
    fn undo(&mut self, before: Before) {
        self.grid = before.grid;
        self.kept_data = self.data.filter_env(|e| self.grid.keeps(e));
        self.contract = before.contract;
        self.version = before.version;
    }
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
