//! `simulate`: seeded closed-loop runs from random initial states.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::geom::{mix, rng_for};
use crate::hybrid::{simulate_run, Run, Scenario};

/// Settings of `simulate`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimulateOptions {
    /// Number of runs.
    pub runs: usize,
    /// Seed (defaults to the scenario's).
    pub seed: Option<u64>,
}

impl Default for SimulateOptions {
    fn default() -> Self {
        SimulateOptions {
            runs: 10,
            seed: None,
        }
    }
}

/// The runs and how many satisfied the requirement.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SimulateResult {
    /// Every run, in seed order.
    pub runs: Vec<Run>,
    /// Runs that satisfied the requirement.
    pub satisfied: usize,
    /// Runs that violated it.
    pub violated: usize,
    /// The seed used.
    pub seed: u64,
}

/// Run `opts.runs` simulations, initial states uniform in each agent's box;
/// run `i` draws its initial state and sensor noise from `(seed, i)`.
///
/// # Example
///
/// ```
/// use versa::prelude::*;
///
/// let loaded = versa::scenario::from_str(
///     r#"{ "name": "decay", "horizon": 1.0, "dt": 0.01,
///          "agents": [{ "id": "a", "kind": "expr", "states": ["x"], "mode": "m",
///                       "modes": { "m": { "flow": { "x": "-x" } } },
///                       "init": { "x": [1.0, 1.1] } }],
///          "requirement": { "always": ["a.x < 2"] } }"#,
///     &Registry::with_builtins(),
/// )
/// .unwrap();
/// let res = simulate(&loaded.scenario, &SimulateOptions { runs: 5, seed: Some(1) });
/// assert_eq!((res.runs.len(), res.violated), (5, 0));
/// ```
pub fn simulate(scn: &Scenario, opts: &SimulateOptions) -> SimulateResult {
    let seed = opts.seed.unwrap_or(scn.seed);
    let runs: Vec<Run> = (0..opts.runs)
        .into_par_iter()
        .map(|i| {
            let run_seed = mix(seed, i as u64);
            let mut rng = rng_for(run_seed, u64::MAX);
            let x0: Vec<Vec<f64>> = scn
                .agents
                .iter()
                .map(|a| a.init.sample_uniform(&mut rng))
                .collect();
            simulate_run(scn, &x0, run_seed)
        })
        .collect();
    let satisfied = runs.iter().filter(|r| r.satisfied).count();
    SimulateResult {
        violated: runs.len() - satisfied,
        satisfied,
        runs,
        seed,
    }
}
