//! `falsify`: search the initial set — and, for set-valued sensors, the
//! observation errors the sensors' sets allow — for a run that violates the
//! requirement.
//!
//! The search space is the joint initial box (every agent's non-degenerate
//! dimensions) and, for every agent whose sensor has error-form set
//! semantics (noisy, a perception contract), a piecewise-constant error
//! sequence: `blocks` blocks of control periods, one value per block and
//! observed dimension, in units of the error box at the true state (so every
//! observation lies in the sensor's set; see [`Scripted`]). All coordinates
//! are mapped to the unit cube.
//!
//! 1. **Designed errors first** (with perception coordinates): from the
//!    centre of the initial set, every constant sign pattern of the error
//!    over the observed dimensions (a bias held for the whole run, at the
//!    set's edge), then the same patterns switching sign half-way.
//! 2. A **Halton** start over the whole space (the centre first).
//! 3. **Cross-entropy** generations: points drawn from a clipped normal
//!    around the elite set (the best fifth by robustness), refitted.
//!
//! The objective is the run's robustness, the signed distance to violation
//! minimised over the trace. A violating run is re-validated by a tighter
//! integration ([`confirm`](super::confirm())) before it is reported; a run
//! that diverges (a non-finite state) is never a counterexample.

use std::sync::Arc;
use std::time::Instant;

use rand::Rng as _;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::confirm::{confirm, Confirmation};
use super::stop::{never, StopCheck, Stopped};
use super::verdict::Verdict;
use crate::geom::{halton, mix, rng_for, BoxN};
use crate::hybrid::{simulate_run, Run, Scenario};
use crate::reach::adversary::sign_patterns;
use crate::reach::{Guarantee, ReachError};
use crate::sensors::{scriptable_dims, ErrorScript, Scripted};
use crate::setting::SettingError;

pub use super::counterexample::AgentErrors;
use super::counterexample::Counterexample;

/// Settings of `falsify`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FalsifyOptions {
    /// Most simulations to run.
    pub budget: usize,
    /// Seed (defaults to the scenario's).
    pub seed: Option<u64>,
    /// Share of the budget left after the designed errors spent on the Halton start (0..=1).
    pub initial_fraction: f64,
    /// Points per cross-entropy generation.
    pub population: usize,
    /// Stop at the first violation.
    pub stop_on_violation: bool,
    /// Search over the observation errors of set-valued sensors too.
    pub perception: bool,
    /// Blocks of the piecewise-constant error sequence over the horizon.
    pub blocks: usize,
}

impl Default for FalsifyOptions {
    fn default() -> Self {
        FalsifyOptions {
            budget: 200,
            seed: None,
            initial_fraction: 0.3,
            population: 20,
            stop_on_violation: true,
            perception: true,
            blocks: 8,
        }
    }
}

impl FalsifyOptions {
    /// Check the settings; the error names the bad one.
    pub fn validate(&self) -> Result<(), SettingError> {
        if self.budget == 0 {
            return Err(SettingError::new("budget", "must be at least 1"));
        }
        if !(0.0..=1.0).contains(&self.initial_fraction) {
            return Err(SettingError::new(
                "initial_fraction",
                format!("must be in [0, 1], got {}", self.initial_fraction),
            ));
        }
        if self.population < 2 {
            return Err(SettingError::new("population", "must be at least 2"));
        }
        if self.blocks == 0 {
            return Err(SettingError::new("blocks", "must be at least 1"));
        }
        Ok(())
    }
}

/// `scn` with each listed agent's sensor following its script (see
/// [`Scripted`]): replaying a counterexample's initial state and seed on it
/// reproduces the run exactly.
pub fn scripted_scenario(scn: &Scenario, errors: &[AgentErrors]) -> Scenario {
    let mut s = scn.clone();
    for e in errors {
        if let Some(a) = s.agents.iter_mut().find(|a| a.id == e.agent) {
            a.sensor = Arc::new(Scripted::new(a.sensor.clone(), e.script.clone()));
        }
    }
    s
}

/// The result of `falsify`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FalsifyResult {
    /// `unsafe` with a confirmed counterexample, else `unknown`.
    pub verdict: Verdict,
    /// What the verdict guarantees.
    pub guarantee: Guarantee,
    /// Simulations run.
    pub simulations: usize,
    /// Smallest robustness found.
    pub best_robustness: f64,
    /// The run that achieved it.
    pub best_run: Run,
    /// A violating run, when one was found and confirmed.
    pub counterexample: Option<Counterexample>,
    /// Violating runs that a tighter integration did not confirm, with why.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rejected: Vec<String>,
    /// Best robustness after the start and after each generation.
    pub history: Vec<f64>,
    /// Wall-clock time (s).
    pub wall_time_s: f64,
    /// Why the search stopped before its budget, if it was stopped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped: Option<Stopped>,
    /// The method, in words.
    pub method: String,
}

/// One perception coordinate: agent, block, state.
type ErrCoord = (usize, usize, usize);

struct Space {
    /// `(agent, dimension)` of each initial-state coordinate.
    coords: Vec<(usize, usize)>,
    /// Perception coordinates, after the initial-state ones.
    errors: Vec<ErrCoord>,
    /// Per agent: observations per block (0: the agent is not scripted).
    block: Vec<usize>,
    blocks: usize,
    /// Observed dimensions per agent.
    observed: Vec<Vec<usize>>,
    boxes: Vec<BoxN>,
}

impl Space {
    fn new(scn: &Scenario, boxes: Vec<BoxN>, opts: &FalsifyOptions) -> Space {
        let coords = boxes
            .iter()
            .enumerate()
            .flat_map(|(a, b)| {
                b.intervals()
                    .iter()
                    .enumerate()
                    .filter(|(_, iv)| iv.width() > 0.0)
                    .map(move |(i, _)| (a, i))
                    .collect::<Vec<_>>()
            })
            .collect();
        let mut errors = Vec::new();
        let mut block = vec![0; boxes.len()];
        let mut observed = vec![Vec::new(); boxes.len()];
        for (a, spec) in scn.agents.iter().enumerate() {
            if !opts.perception || spec.agent.input_dim() == 0 {
                continue;
            }
            let dims = scriptable_dims(spec.sensor.as_ref(), boxes[a].intervals());
            if dims.is_empty() {
                continue;
            }
            // Observations over the horizon (a switch restarts the clock: the last block repeats).
            let obs = scn.steps().div_ceil(scn.period_steps(a)) + 1;
            block[a] = obs.div_ceil(opts.blocks).max(1);
            for b in 0..opts.blocks {
                for &d in &dims {
                    errors.push((a, b, d));
                }
            }
            observed[a] = dims;
        }
        Space {
            coords,
            errors,
            block,
            blocks: opts.blocks,
            observed,
            boxes,
        }
    }

    fn dim(&self) -> usize {
        self.coords.len() + self.errors.len()
    }

    fn point(&self, u: &[f64]) -> Vec<Vec<f64>> {
        let mut x: Vec<Vec<f64>> = self.boxes.iter().map(BoxN::centre).collect();
        for (&(a, i), &ui) in self.coords.iter().zip(u) {
            let iv = self.boxes[a].get(i);
            x[a][i] = iv.lo + ui.clamp(0.0, 1.0) * iv.width();
        }
        x
    }

    /// The error scripts of `u` (empty without perception coordinates).
    fn scripts(&self, scn: &Scenario, u: &[f64]) -> Vec<AgentErrors> {
        if self.errors.is_empty() {
            return Vec::new();
        }
        let mut values: Vec<Vec<Vec<f64>>> = self
            .boxes
            .iter()
            .map(|b| vec![vec![0.0; b.dim()]; self.blocks])
            .collect();
        for (&(a, b, d), &ui) in self.errors.iter().zip(&u[self.coords.len()..]) {
            values[a][b][d] = 2.0 * ui.clamp(0.0, 1.0) - 1.0;
        }
        values
            .into_iter()
            .enumerate()
            .filter(|(a, _)| self.block[*a] > 0)
            .map(|(a, values)| AgentErrors {
                agent: scn.agents[a].id.clone(),
                script: ErrorScript {
                    block: self.block[a],
                    values,
                },
            })
            .collect()
    }

    /// Designed error sequences from the centre: constant sign patterns,
    /// then the same switching sign half-way.
    fn designed(&self, seed: u64) -> Vec<Vec<f64>> {
        if self.errors.is_empty() {
            return Vec::new();
        }
        let k: usize = self.observed.iter().map(Vec::len).sum();
        let patterns = sign_patterns(k, &mut rng_for(seed, 0xde51));
        let mut out = Vec::new();
        for switch in [false, true] {
            if switch && self.blocks < 2 {
                break;
            }
            for s in &patterns {
                let mut u = vec![0.5; self.dim()];
                for (i, &(a, b, d)) in self.errors.iter().enumerate() {
                    // Position of (a, d) among all observed dimensions.
                    let before: usize = self.observed[..a].iter().map(Vec::len).sum();
                    let pos = before + self.observed[a].iter().position(|&x| x == d).unwrap_or(0);
                    let sign = if switch && 2 * b >= self.blocks {
                        -s[pos]
                    } else {
                        s[pos]
                    };
                    u[self.coords.len() + i] = 0.5 + 0.5 * sign;
                }
                out.push(u);
            }
        }
        out
    }
}

/// Search for a violation: see the module documentation.
///
/// # Example
///
/// ```
/// use versa::prelude::*;
///
/// // x starts in [1.0, 1.1]: above 1.05 the requirement fails at once.
/// let loaded = versa::scenario::from_str(
///     r#"{ "name": "decay", "horizon": 1.0, "dt": 0.01,
///          "agents": [{ "id": "a", "kind": "expr", "states": ["x"], "mode": "m",
///                       "modes": { "m": { "flow": { "x": "-x" } } },
///                       "init": { "x": [1.0, 1.1] } }],
///          "requirement": { "always": ["a.x < 1.05"] } }"#,
///     &Registry::with_builtins(),
/// )
/// .unwrap();
/// let res = falsify(&loaded.scenario, &FalsifyOptions::default()).unwrap();
/// let c = res.counterexample.expect("a violating run");
/// assert!(c.run.traces[0].row(0)[1] >= 1.05);
/// ```
///
/// # Errors
///
/// Fails, naming the setting, when `opts` is invalid ([`FalsifyOptions::validate`]).
pub fn falsify(scn: &Scenario, opts: &FalsifyOptions) -> Result<FalsifyResult, ReachError> {
    falsify_until(scn, opts, &never)
}

/// As [`falsify`], asking `stop` before each cross-entropy generation: when
/// it says stop, the search ends there with what it found so far (the
/// result records why in `stopped`).
pub fn falsify_until(
    scn: &Scenario,
    opts: &FalsifyOptions,
    stop: StopCheck,
) -> Result<FalsifyResult, ReachError> {
    search_in(
        scn,
        &scn.init_boxes(),
        opts,
        opts.seed.unwrap_or(scn.seed),
        stop,
    )
}

/// [`falsify`] over the initial boxes `init` (one per agent), e.g. one
/// partition of the initial set, with `seed`.
pub fn falsify_in(
    scn: &Scenario,
    init: &[BoxN],
    opts: &FalsifyOptions,
    seed: u64,
) -> Result<FalsifyResult, ReachError> {
    search_in(scn, init, opts, seed, &never)
}

/// The search of [`falsify_until`] over `init` with `seed`.
fn search_in(
    scn: &Scenario,
    init: &[BoxN],
    opts: &FalsifyOptions,
    seed: u64,
    stop: StopCheck,
) -> Result<FalsifyResult, ReachError> {
    opts.validate()
        .map_err(|e| ReachError::Invalid(e.under("falsify").to_string()))?;
    let start = Instant::now();
    let mut search = Search {
        scn,
        space: Space::new(scn, init.to_vec(), opts),
        opts,
        seed,
        evaluated: Vec::new(),
    };
    // Designed errors, then the Halton start (the centre first).
    let n_designed = search.designed();
    let n0 = search.halton_start();
    let mut history = vec![best(&search.evaluated)];
    // Cross-entropy generations.
    let mut rng = rng_for(seed, 0xFA15);
    let mut stopped = None;
    while !search.done() && search.space.dim() > 0 {
        stopped = stop();
        if stopped.is_some() {
            break;
        }
        search.generation(&mut rng);
        history.push(best(&search.evaluated));
    }
    let best_run = search.best_run();
    let (confirmed, rejected) = search.confirm_most_violating();
    let perception = if search.space.errors.is_empty() {
        String::new()
    } else {
        format!(
            " over the initial set and piecewise-constant observation errors ({} blocks) inside the sensors' sets, {n_designed} designed error sequences first,",
            search.space.blocks
        )
    };
    let simulations = search.evaluated.len();
    let (verdict, guarantee, counterexample) =
        conclusion(confirmed, simulations, &best_run, &rejected);
    Ok(FalsifyResult {
        verdict,
        guarantee,
        simulations,
        best_robustness: best_run.robustness,
        best_run,
        counterexample,
        rejected,
        history,
        wall_time_s: start.elapsed().as_secs_f64(),
        stopped,
        method: format!(
            "search{perception} {n0} Halton points, then cross-entropy generations of {}",
            opts.population
        ),
    })
}

/// The state of one search: the space and every point simulated so far
/// (in the unit cube) with its run.
struct Search<'a> {
    scn: &'a Scenario,
    space: Space,
    opts: &'a FalsifyOptions,
    seed: u64,
    evaluated: Vec<(Vec<f64>, Run)>,
}

/// A confirmed violating run, the errors it followed and what it rests on.
type ConfirmedRun = (Run, Vec<AgentErrors>, String);

impl Search<'_> {
    /// Simulate the points `us` (in parallel; point `i` seeded by `offset + i`) and keep them.
    fn eval(&mut self, us: &[Vec<f64>]) {
        let offset = self.evaluated.len();
        let (scn, space, seed) = (self.scn, &self.space, self.seed);
        let runs: Vec<(Vec<f64>, Run)> = us
            .par_iter()
            .enumerate()
            .map(|(i, u)| {
                let s = scripted_scenario(scn, &space.scripts(scn, u));
                let run = simulate_run(&s, &space.point(u), mix(seed, (offset + i) as u64));
                (u.clone(), run)
            })
            .collect();
        self.evaluated.extend(runs);
    }

    /// Whether the budget is spent (or a violation found, when that stops the search).
    fn done(&self) -> bool {
        let e = &self.evaluated;
        e.len() >= self.opts.budget
            || (self.opts.stop_on_violation && e.iter().any(|(_, r)| is_violation(r)))
    }

    /// Simulate the designed error sequences (within the budget); their number.
    fn designed(&mut self) -> usize {
        let mut designed = self.space.designed(self.seed);
        designed.truncate(self.opts.budget);
        if !designed.is_empty() {
            self.eval(&designed);
        }
        designed.len()
    }

    /// Simulate the Halton start (the centre first) on its share of the
    /// budget left (at least one point when nothing was simulated yet); its size.
    fn halton_start(&mut self) -> usize {
        let rest = self.opts.budget - self.evaluated.len();
        let n0 = ((rest as f64 * self.opts.initial_fraction).round() as usize).min(rest);
        let n0 = if self.evaluated.is_empty() {
            n0.max(1)
        } else {
            n0
        };
        if !self.done() && n0 > 0 {
            let d = self.space.dim();
            let starts: Vec<Vec<f64>> = (0..n0)
                .map(|i| {
                    if i == 0 {
                        vec![0.5; d]
                    } else {
                        halton(i as u64, d)
                    }
                })
                .collect();
            self.eval(&starts);
        }
        n0
    }

    /// The indices of the points simulated, by increasing robustness.
    fn by_robustness(&self) -> Vec<usize> {
        let e = &self.evaluated;
        let mut order: Vec<usize> = (0..e.len()).collect();
        order.sort_by(|&a, &b| e[a].1.robustness.total_cmp(&e[b].1.robustness));
        order
    }

    /// One cross-entropy generation: points drawn from a clipped normal
    /// around the elite (the best fifth, 2 to 20 points), simulated.
    fn generation(&mut self, rng: &mut crate::geom::Rng) {
        let d = self.space.dim();
        let order = self.by_robustness();
        let e = &self.evaluated;
        let n_elite = (e.len() / 5).clamp(2, 20).min(e.len());
        let elite: Vec<&Vec<f64>> = order[..n_elite].iter().map(|&i| &e[i].0).collect();
        let mean: Vec<f64> = (0..d)
            .map(|j| elite.iter().map(|u| u[j]).sum::<f64>() / n_elite as f64)
            .collect();
        let sd: Vec<f64> = (0..d)
            .map(|j| {
                let v =
                    elite.iter().map(|u| (u[j] - mean[j]).powi(2)).sum::<f64>() / n_elite as f64;
                v.sqrt().max(0.02)
            })
            .collect();
        let n = self.opts.population.min(self.opts.budget - e.len());
        let pop: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                (0..d)
                    .map(|j| (mean[j] + sd[j] * normal(rng)).clamp(0.0, 1.0))
                    .collect()
            })
            .collect();
        self.eval(&pop);
    }

    /// The run of smallest robustness (the first of equals).
    fn best_run(&self) -> Run {
        let e = &self.evaluated;
        let best_i = (0..e.len())
            .min_by(|&a, &b| e[a].1.robustness.total_cmp(&e[b].1.robustness))
            .expect("at least one simulation");
        e[best_i].1.clone()
    }

    /// Confirm the most violating runs, a few at most: the first confirmed,
    /// and why the others before it were rejected.
    fn confirm_most_violating(&self) -> (Option<ConfirmedRun>, Vec<String>) {
        let mut violating: Vec<&(Vec<f64>, Run)> = self
            .evaluated
            .iter()
            .filter(|(_, r)| is_violation(r))
            .collect();
        violating.sort_by(|a, b| a.1.robustness.total_cmp(&b.1.robustness));
        let mut rejected = Vec::new();
        for (u, run) in violating.into_iter().take(CONFIRM_TRIES) {
            let errors = self.space.scripts(self.scn, u);
            match confirm(&scripted_scenario(self.scn, &errors), run) {
                Confirmation::Confirmed { run, basis } => {
                    return (Some((run, errors, basis)), rejected);
                }
                Confirmation::Rejected { reason } => rejected.push(reason),
            }
        }
        (None, rejected)
    }
}

/// The verdict, guarantee and counterexample of a search of `simulations`
/// runs, from its confirmed run (if any), best run and rejected violations.
fn conclusion(
    confirmed: Option<ConfirmedRun>,
    simulations: usize,
    best_run: &Run,
    rejected: &[String],
) -> (Verdict, Guarantee, Option<Counterexample>) {
    match confirmed {
        Some((run, errors, basis)) => (
            Verdict::Unsafe,
            Guarantee::Sound {
                basis: if errors.is_empty() {
                    basis
                } else {
                    format!("{basis}; every observation lies in its sensor's set (the error sequence is recorded)")
                },
            },
            Some(Counterexample {
                partition: String::new(),
                run,
                errors,
            }),
        ),
        None => (
            Verdict::Unknown,
            Guarantee::None {
                reason: format!(
                    "no confirmed violation in {} simulations (best robustness {:.4}){}; falsification proves nothing",
                    simulations,
                    best_run.robustness,
                    if rejected.is_empty() {
                        String::new()
                    } else {
                        format!("; {} violating runs were numerical artefacts: {}", rejected.len(), rejected[0])
                    }
                ),
            },
            None,
        ),
    }
}

/// Violating runs re-validated before the search gives up on confirming one.
const CONFIRM_TRIES: usize = 3;

fn is_violation(r: &Run) -> bool {
    !r.satisfied && r.diverged_at.is_none()
}

fn best(e: &[(Vec<f64>, Run)]) -> f64 {
    e.iter()
        .map(|(_, r)| r.robustness)
        .fold(f64::INFINITY, f64::min)
}

/// A standard normal draw (Box–Muller).
fn normal(rng: &mut crate::geom::Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}
