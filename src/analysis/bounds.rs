//! Per-variable bounds over time from a result's tubes, by name: what a
//! user asks of a verify result without knowing how states are laid out.

use std::collections::BTreeMap;

use super::darepc::DarepcResult;
use super::partition::Partition;
use super::verify::VerifyResult;

/// The reachable values of one variable over one time span.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VarBound {
    /// `[t0, t1]`.
    pub t: [f64; 2],
    /// Smallest value any tube allows over the span.
    pub lo: f64,
    /// Largest value any tube allows over the span.
    pub hi: f64,
}

/// Why a variable's bounds cannot be given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BoundsError {
    /// The name is not `agent.state` of an agent and state in the result.
    #[error("'{name}': {message}")]
    UnknownVariable {
        /// The name asked for.
        name: String,
        /// What is known instead.
        message: String,
    },
}

/// The hull of every tube box of `var` (`agent.state`) over `partitions`,
/// one [`VarBound`] per distinct time span, in time order. Only partitions
/// with a reach tree are covered (a partition left unexplored, e.g. after a
/// counterexample stopped the refinement, adds nothing), and a tree that
/// stopped early (a bound, a divergence) covers only what it reached.
fn bounds_of(partitions: &[Partition], var: &str) -> Result<Vec<VarBound>, BoundsError> {
    let unknown = |message: String| BoundsError::UnknownVariable {
        name: var.to_string(),
        message,
    };
    let (agent, state) = var
        .split_once('.')
        .ok_or_else(|| unknown("name a variable as agent.state".into()))?;
    let mut agents: Vec<&str> = Vec::new();
    // Each box of the agent's tubes with its state index and the node's lag.
    let mut boxes: Vec<(&crate::reach::Tube, usize, f64)> = Vec::new();
    for node in partitions
        .iter()
        .filter_map(|p| p.tree.as_ref())
        .flat_map(|t| &t.nodes)
    {
        for a in &node.agents {
            if a.agent != agent {
                if !agents.contains(&a.agent.as_str()) {
                    agents.push(&a.agent);
                }
                continue;
            }
            let j = a.init.index_of(state).ok_or_else(|| {
                unknown(format!(
                    "agent '{agent}' has no state '{state}' (states: {})",
                    a.init.names().join(", ")
                ))
            })?;
            boxes.push((&a.boxes, j, node.lag.max(0.0)));
        }
    }
    let found = !boxes.is_empty();
    // The time spans of every box (one grid); non-negative times order as their bits do.
    let key = |t0: f64, t1: f64| (t0.max(0.0).to_bits(), t1.max(0.0).to_bits());
    let mut by_span: BTreeMap<(u64, u64), VarBound> = BTreeMap::new();
    for (tube, _, _) in &boxes {
        for i in 0..tube.len() {
            let (t0, t1) = tube.time(i);
            by_span.entry(key(t0, t1)).or_insert(VarBound {
                t: [t0, t1],
                lo: f64::INFINITY,
                hi: f64::NEG_INFINITY,
            });
        }
    }
    // A box holds its states over its span and, in a time-abstract node,
    // up to the node's lag later (its trajectories may run behind the time
    // stamps): it widens every span it overlaps then.
    for (tube, j, lag) in &boxes {
        for i in 0..tube.len() {
            let (t0, t1) = tube.time(i);
            let (lo, hi) = (tube.lo(i)[*j], tube.hi(i)[*j]);
            let reach = t1 + lag;
            let slack = 1e-9 * (1.0 + reach.abs());
            // Spans are grid steps: none before t0 − (t1 − t0) can overlap.
            let from = key((t0 - (t1 - t0)).max(0.0), 0.0);
            for (_, b) in by_span.range_mut(from..) {
                let own = b.t[0] == t0 && b.t[1] == t1;
                if !own && b.t[0] >= reach - slack {
                    break;
                }
                if own || b.t[1] > t0 + slack {
                    b.lo = b.lo.min(lo);
                    b.hi = b.hi.max(hi);
                }
            }
        }
    }
    if !found {
        return Err(unknown(if agents.is_empty() {
            "the result has no tubes".into()
        } else {
            format!("no agent '{agent}' (agents: {})", agents.join(", "))
        }));
    }
    Ok(by_span.into_values().collect())
}

impl VerifyResult {
    /// The bounds of `var` (`agent.state`, e.g. `car.x`) over time: the hull
    /// of every partition's tube boxes per time span, in time order.
    pub fn bounds(&self, var: &str) -> Result<Vec<VarBound>, BoundsError> {
        bounds_of(&self.partitions, var)
    }
}

impl DarepcResult {
    /// As [`VerifyResult::bounds`], over the final partitions' tubes.
    pub fn bounds(&self, var: &str) -> Result<Vec<VarBound>, BoundsError> {
        bounds_of(&self.partitions, var)
    }
}
