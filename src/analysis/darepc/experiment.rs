//! The paper's validation of a DaRePC result with the real observer in the
//! loop: simulations from X0 under environments of Ẽ (do they satisfy R,
//! stay in the tubes, conform to the contract along the way?) and under
//! E0 \ Ẽ (how many violate R); for a counterexample, simulations from X_c
//! under its Ẽ.

use rand::Rng as _;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::result::DarepcResult;
use crate::analysis::partition::{points_in_tubes, Partition};
use crate::analysis::perception::Perception;
use crate::contracts::{Contract, EnvGrid};
use crate::geom::{mix, rng_for, BoxN};
use crate::hybrid::{simulate_run, Run, Scenario};

/// How many validation runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ValidationOptions {
    /// Runs under environments of Ẽ (the paper: 30).
    pub inside: usize,
    /// Runs under environments of E0 \ Ẽ (the paper: 10); none for a counterexample.
    pub outside: usize,
}

impl Default for ValidationOptions {
    fn default() -> ValidationOptions {
        ValidationOptions {
            inside: 30,
            outside: 10,
        }
    }
}

/// One validation run with the real observer.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CheckedRun {
    /// The environment it ran under.
    pub env: Vec<f64>,
    /// Whether its every point lies in the tubes (runs from X0 or X_c).
    pub inside_tubes: bool,
    /// Observations along it.
    pub observations: usize,
    /// Of those, inside the contract M(x).
    pub conforming: usize,
    /// The run (initial state, trace, requirement check).
    pub run: Run,
}

/// The validation of a DaRePC result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Validation {
    /// Where the inside runs start: `X0`, or the counterexample's `X_c`.
    pub from: String,
    /// Runs under e ∈ Ẽ.
    pub inside: Vec<CheckedRun>,
    /// Runs under e ∈ E0 \ Ẽ.
    pub outside: Vec<CheckedRun>,
    /// Inside runs that satisfy R.
    pub inside_satisfied: usize,
    /// Inside runs entirely in the tubes.
    pub inside_tubes: usize,
    /// Conformance to M over all observations of the inside runs (none without runs).
    pub inside_conformance: Option<f64>,
    /// Outside runs that violate R.
    pub outside_violated: usize,
    /// Seconds.
    pub wall_time_s: f64,
}

/// Run the validation of `result` (see the module documentation); `tick` is called per finished run.
pub fn validate_runs(
    scn: &Scenario,
    perception: &Perception,
    result: &DarepcResult,
    opts: &ValidationOptions,
    seed: u64,
    tick: &(dyn Fn(u64) + Sync),
) -> Validation {
    let start = std::time::Instant::now();
    let mut grid = EnvGrid::new(&perception.environment, &result.environment.sides)
        .expect("the result's grid was valid");
    let (from, init, kept): (String, Vec<BoxN>, Vec<bool>) = match &result.counterexample {
        Some(c) => {
            let mut kept = vec![false; result.environment.cells.len()];
            for &i in &c.cells {
                kept[i] = true;
            }
            ("X_c".into(), c.init.clone(), kept)
        }
        None => (
            "X0".into(),
            scn.init_boxes(),
            result
                .environment
                .cells
                .iter()
                .map(|c| c.removed_at.is_none())
                .collect(),
        ),
    };
    grid.set_kept(&kept);
    let outside = if result.counterexample.is_some() || kept.iter().all(|&k| k) {
        0
    } else {
        opts.outside
    };
    let removed = grid.complement();
    let contract = &result.contract;
    let jobs: Vec<(bool, usize)> = (0..opts.inside)
        .map(|i| (true, i))
        .chain((0..outside).map(|i| (false, i)))
        .collect();
    let done: Vec<(bool, CheckedRun)> = jobs
        .par_iter()
        .map(|&(inner, i)| {
            let mut rng = rng_for(mix(seed, inner as u64), i as u64);
            let env = if inner {
                grid.sample_kept(&mut rng)
            } else {
                removed.sample_kept(&mut rng)
            };
            let x0: Vec<Vec<f64>> = init.iter().map(|b| b.sample_uniform(&mut rng)).collect();
            let run = checked_run(
                scn,
                perception,
                contract,
                &result.partitions,
                env,
                &x0,
                rng.random(),
            );
            tick(1);
            (inner, run)
        })
        .collect();
    let (inside, outside): (Vec<_>, Vec<_>) = done.into_iter().partition(|(i, _)| *i);
    let inside: Vec<CheckedRun> = inside.into_iter().map(|(_, r)| r).collect();
    let outside: Vec<CheckedRun> = outside.into_iter().map(|(_, r)| r).collect();
    let (obs, conf) = inside
        .iter()
        .fold((0, 0), |(o, c), r| (o + r.observations, c + r.conforming));
    Validation {
        from,
        inside_satisfied: inside.iter().filter(|r| r.run.satisfied).count(),
        inside_tubes: inside.iter().filter(|r| r.inside_tubes).count(),
        inside_conformance: (obs > 0).then(|| conf as f64 / obs as f64),
        outside_violated: outside.iter().filter(|r| !r.run.satisfied).count(),
        inside,
        outside,
        wall_time_s: start.elapsed().as_secs_f64(),
    }
}

fn checked_run(
    scn: &Scenario,
    perception: &Perception,
    contract: &Contract,
    partitions: &[Partition],
    env: Vec<f64>,
    x0: &[Vec<f64>],
    seed: u64,
) -> CheckedRun {
    let (s, rec) = perception.in_the_loop(scn, &env);
    let run = simulate_run(&s, x0, seed);
    let log = rec.take();
    let idx = perception.observer.observed();
    let conforming = log
        .iter()
        .filter(|(_, x, y)| {
            let est: Vec<f64> = idx.iter().map(|&i| y[i]).collect();
            contract.holds(x, &est)
        })
        .count();
    CheckedRun {
        env,
        inside_tubes: {
            let (inside, total) = points_in_tubes(partitions, std::slice::from_ref(&run), scn.dt);
            inside == total
        },
        observations: log.len(),
        conforming,
        run,
    }
}
