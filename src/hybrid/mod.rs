//! Hybrid, multi-agent scenarios: the joint layout, bound transitions,
//! closed-loop hybrid simulation and the reach tree.

mod layout;
mod scenario;
mod simulate;
mod tree;

pub use layout::Layout;
pub use scenario::{AgentSpec, BoundTransition, Limits, Scenario, ScenarioBuilder, ScenarioError};
pub use simulate::{simulate_run, Run, Trace};
pub use tree::{reach_tree, NodeAgent, NodeEnd, ReachNode, ReachTree, TransitionInfo};
