//! The reach tree's data: nodes with every agent's tube, the transitions
//! between them and the facts a verdict rests on.

use serde::{Deserialize, Serialize};

use crate::expr::Truth;
use crate::geom::BoxN;
use crate::reach::Tube;

/// One agent's part of a node.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct NodeAgent {
    /// Agent id.
    pub agent: String,
    /// Mode name.
    pub mode: String,
    /// Initial box at the node's start.
    pub init: BoxN,
    /// The tube.
    pub boxes: Tube,
    /// Simulations behind each DryVR fit of this tube (its probabilistic guarantee).
    pub samples: usize,
}

/// How a node's tubes end.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NodeEnd {
    /// At the horizon.
    Horizon,
    /// Every trajectory has taken a transition by `t`.
    Switched {
        /// End time of the last box.
        t: f64,
    },
    /// A sample simulation became non-finite at `t`.
    Diverged {
        /// When.
        t: f64,
    },
    /// The reach could not go on past `t` (e.g. a reachable box left the
    /// sensor's domain) before every trajectory had switched.
    Failed {
        /// When.
        t: f64,
        /// Why.
        reason: String,
    },
}

impl NodeEnd {
    /// Whether the node's tubes stop before the horizon with no switch.
    pub fn is_incomplete(&self) -> bool {
        matches!(self, NodeEnd::Diverged { .. } | NodeEnd::Failed { .. })
    }
}

/// The transition that created a node.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TransitionInfo {
    /// Agent that switched.
    pub agent: String,
    /// Its previous mode.
    pub from: String,
    /// Its new mode.
    pub to: String,
    /// Window of switching times.
    pub time: [f64; 2],
}

/// A node of the reach tree; `A` is an agent's part (its tubes, or as a
/// result file stores them, `report::TubeRecord`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ReachNode<A = NodeAgent> {
    /// Index in the tree.
    pub id: usize,
    /// Parent index.
    pub parent: Option<usize>,
    /// Number of transitions from the root.
    pub depth: usize,
    /// Entry-time window `[t0, t1]`.
    pub start: [f64; 2],
    /// Time-abstract trees: how far (s) a trajectory may run behind the
    /// tubes' time stamps (the entry windows summed from the root); 0 otherwise.
    #[serde(default)]
    pub lag: f64,
    /// Per-agent modes, initial boxes and tubes.
    pub agents: Vec<A>,
    /// Child node indices.
    pub children: Vec<usize>,
    /// The transition into this node (none for the root).
    pub transition: Option<TransitionInfo>,
    /// How the tubes end.
    pub end: NodeEnd,
    /// The requirement on this node's boxes (`true`: all satisfy).
    pub check: Truth,
    /// Start of the first box that violates the requirement entirely.
    pub violation_time: Option<f64>,
}

impl<A> ReachNode<A> {
    /// The same node with each agent's part mapped by `f`.
    pub fn map_agents<B>(&self, f: impl FnMut(&A) -> B) -> ReachNode<B> {
        // Destructured in full: a new field must be placed here.
        let ReachNode {
            id,
            parent,
            depth,
            start,
            lag,
            agents,
            children,
            transition,
            end,
            check,
            violation_time,
        } = self;
        ReachNode {
            id: *id,
            parent: *parent,
            depth: *depth,
            start: *start,
            lag: *lag,
            agents: agents.iter().map(f).collect(),
            children: children.clone(),
            transition: transition.clone(),
            end: end.clone(),
            check: *check,
            violation_time: *violation_time,
        }
    }
}

/// A reach tree with the facts its verdict rests on.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ReachTree {
    /// Nodes in creation (breadth-first) order; node 0 is the root.
    pub nodes: Vec<ReachNode>,
    /// Why the tree is incomplete (a bound was hit), if it is.
    pub incomplete: Option<String>,
    /// Smallest number of simulations behind a tube.
    pub samples: usize,
    /// Random samples behind each tube.
    pub random_samples: usize,
    /// Number of tubes (one per agent and node).
    pub tubes: usize,
    /// Total sample simulations run.
    pub simulations: usize,
    /// Children merged into a queued node entering the same modes over the
    /// same window (so that node has several parents; trees that are not
    /// time-abstract, one agent).
    #[serde(default, skip_serializing_if = "crate::hybrid::is_zero")]
    pub merged: usize,
}

/// Whether a count is zero (not written to files).
pub(crate) fn is_zero(n: &usize) -> bool {
    *n == 0
}

impl ReachTree {
    /// Number of transitions taken (edges: a merged node has an edge from each parent).
    pub fn transitions(&self) -> usize {
        self.nodes.iter().map(|n| n.children.len()).sum()
    }

    /// The three-valued requirement check over the whole tree.
    pub fn check(&self) -> Truth {
        let mut acc = Truth::True;
        for n in &self.nodes {
            if n.check == Truth::False {
                return Truth::False;
            }
            acc = acc.and(n.check);
        }
        if self.incomplete.is_some() || self.nodes.iter().any(|n| n.end.is_incomplete()) {
            acc = acc.and(Truth::Unknown);
        }
        acc
    }
}
