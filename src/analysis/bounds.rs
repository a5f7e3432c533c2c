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
/// one [`VarBound`] per distinct time span, in time order.
fn bounds_of(partitions: &[Partition], var: &str) -> Result<Vec<VarBound>, BoundsError> {
    let unknown = |message: String| BoundsError::UnknownVariable {
        name: var.to_string(),
        message,
    };
    let (agent, state) = var
        .split_once('.')
        .ok_or_else(|| unknown("name a variable as agent.state".into()))?;
    let mut agents: Vec<&str> = Vec::new();
    let mut by_span: BTreeMap<(u64, u64), VarBound> = BTreeMap::new();
    let mut found = false;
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
            found = true;
            for i in 0..a.boxes.len() {
                let (t0, t1) = a.boxes.time(i);
                let (lo, hi) = (a.boxes.lo(i)[j], a.boxes.hi(i)[j]);
                // Non-negative times order as their bits do.
                let key = (t0.max(0.0).to_bits(), t1.max(0.0).to_bits());
                let b = by_span.entry(key).or_insert(VarBound {
                    t: [t0, t1],
                    lo,
                    hi,
                });
                b.lo = b.lo.min(lo);
                b.hi = b.hi.max(hi);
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
