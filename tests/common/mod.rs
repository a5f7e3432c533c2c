//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::sync::Arc;

use versa::agents::{Agent, ExprAgent, ExprAgentSpec, ExprModeSpec, ExprTransitionSpec};
use versa::analysis::VerifyResult;
use versa::geom::BoxN;
use versa::hybrid::{AgentSpec, Run};
use versa::sensors::{Ideal, Sensor};

/// An agent spec with the ideal sensor.
pub fn spec(id: &str, agent: Arc<dyn Agent>, mode: &str, init: BoxN) -> AgentSpec {
    spec_with(id, agent, Arc::new(Ideal), mode, init)
}

/// An agent spec with a given sensor.
pub fn spec_with(
    id: &str,
    agent: Arc<dyn Agent>,
    sensor: Arc<dyn Sensor>,
    mode: &str,
    init: BoxN,
) -> AgentSpec {
    AgentSpec {
        id: id.into(),
        agent,
        sensor,
        mode: mode.into(),
        init,
    }
}

/// The bouncing ball's definition: `x' = v, v' = -g`; on `x <= 0 && v < 0`, `x := 0, v := -c v`.
pub fn bouncing_ball_spec() -> ExprAgentSpec {
    let s = |a: &str, b: &str| (a.to_string(), b.to_string());
    ExprAgentSpec {
        states: vec!["x".into(), "v".into()],
        params: vec![("g".into(), 9.81), ("c".into(), 0.8)],
        modes: vec![ExprModeSpec {
            name: "fly".into(),
            flow: vec![s("x", "v"), s("v", "-g")],
            transitions: vec![ExprTransitionSpec {
                to: "fly".into(),
                guard: "x <= 0 && v < 0".into(),
                reset: vec![s("x", "0"), s("v", "-c * v")],
            }],
        }],
        control: None,
    }
}

/// The bouncing ball as an agent.
pub fn bouncing_ball() -> ExprAgent {
    ExprAgent::new(&bouncing_ball_spec()).unwrap()
}

/// Count the simulation points that lie inside a tube of the verify result
/// (some node where the agent is in the point's mode, at the point's grid
/// instant). Returns `(inside, total)` over all points of all runs.
pub fn points_inside(res: &VerifyResult, runs: &[Run], dt: f64) -> (usize, usize) {
    versa::analysis::points_in_tubes(&res.partitions, runs, dt)
}

/// Runs whose every point lies inside the tubes.
pub fn runs_inside(res: &VerifyResult, runs: &[Run], dt: f64) -> usize {
    runs.iter()
        .filter(|r| {
            let (i, t) = points_inside(res, std::slice::from_ref(r), dt);
            i == t
        })
        .count()
}
