//! `falsify`: search the initial set for a run that violates the requirement.
//!
//! The search space is the joint initial box (every agent's non-degenerate
//! dimensions) mapped to the unit cube. A share of the budget goes to a
//! Halton sequence (the centre first); the rest to the cross-entropy method:
//! each generation draws points from a clipped normal around the elite set
//! (the best fifth by robustness) and refits it. The objective is the run's
//! robustness, the signed distance to violation minimised over the trace; a
//! negative value is a concrete counterexample. A run that diverges (a
//! non-finite state) is reported but never counted as a counterexample.

use std::time::Instant;

use rand::Rng as _;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::Counterexample;
use crate::geom::{halton, mix, rng_for, BoxN};
use crate::hybrid::{simulate_run, Run, Scenario};

/// Settings of `falsify`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FalsifyOptions {
    /// Most simulations to run.
    pub budget: usize,
    /// Seed (defaults to the scenario's).
    pub seed: Option<u64>,
    /// Share of the budget spent on the Halton start (0..=1).
    pub initial_fraction: f64,
    /// Points per cross-entropy generation.
    pub population: usize,
    /// Stop at the first violation.
    pub stop_on_violation: bool,
}

impl Default for FalsifyOptions {
    fn default() -> Self {
        FalsifyOptions {
            budget: 200,
            seed: None,
            initial_fraction: 0.3,
            population: 20,
            stop_on_violation: true,
        }
    }
}

impl FalsifyOptions {
    /// Check the settings; the message names the bad one.
    pub fn validate(&self) -> Result<(), String> {
        if self.budget == 0 {
            return Err("budget must be at least 1".into());
        }
        if !(0.0..=1.0).contains(&self.initial_fraction) {
            return Err(format!(
                "initial_fraction must be in [0, 1], got {}",
                self.initial_fraction
            ));
        }
        if self.population < 2 {
            return Err("population must be at least 2".into());
        }
        Ok(())
    }
}

/// The result of `falsify`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FalsifyResult {
    /// Simulations run.
    pub simulations: usize,
    /// Smallest robustness found.
    pub best_robustness: f64,
    /// The run that achieved it.
    pub best_run: Run,
    /// A violating run, when one was found.
    pub counterexample: Option<Counterexample>,
    /// Best robustness after the Halton start and after each generation.
    pub history: Vec<f64>,
    /// Wall-clock time (s).
    pub wall_time_s: f64,
    /// The method, in words.
    pub method: String,
}

struct Space {
    /// `(agent, dimension)` of each search coordinate.
    coords: Vec<(usize, usize)>,
    boxes: Vec<BoxN>,
}

impl Space {
    fn new(boxes: Vec<BoxN>) -> Space {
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
        Space { coords, boxes }
    }

    fn point(&self, u: &[f64]) -> Vec<Vec<f64>> {
        let mut x: Vec<Vec<f64>> = self.boxes.iter().map(BoxN::centre).collect();
        for (&(a, i), &ui) in self.coords.iter().zip(u) {
            let iv = self.boxes[a].get(i);
            x[a][i] = iv.lo + ui.clamp(0.0, 1.0) * iv.width();
        }
        x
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
/// let res = falsify(&loaded.scenario, &FalsifyOptions::default());
/// let c = res.counterexample.expect("a violating run");
/// assert!(c.run.traces[0].points[0][1] >= 1.05);
/// ```
pub fn falsify(scn: &Scenario, opts: &FalsifyOptions) -> FalsifyResult {
    let start = Instant::now();
    let seed = opts.seed.unwrap_or(scn.seed);
    let space = Space::new(scn.init_boxes());
    let d = space.coords.len();
    let mut evaluated: Vec<(Vec<f64>, Run)> = Vec::new();
    let eval = |us: &[Vec<f64>], offset: usize| -> Vec<(Vec<f64>, Run)> {
        us.par_iter()
            .enumerate()
            .map(|(i, u)| {
                let run = simulate_run(scn, &space.point(u), mix(seed, (offset + i) as u64));
                (u.clone(), run)
            })
            .collect()
    };
    let violated = |e: &[(Vec<f64>, Run)]| e.iter().any(|(_, r)| is_violation(r));
    // Halton start (the centre first).
    let n0 = ((opts.budget as f64 * opts.initial_fraction).round() as usize).clamp(1, opts.budget);
    let starts: Vec<Vec<f64>> = (0..n0)
        .map(|i| {
            if i == 0 {
                vec![0.5; d]
            } else {
                halton(i as u64, d)
            }
        })
        .collect();
    evaluated.extend(eval(&starts, 0));
    let mut history = vec![best(&evaluated)];
    // Cross-entropy generations.
    let mut rng = rng_for(seed, 0xFA15);
    while evaluated.len() < opts.budget
        && d > 0
        && !(opts.stop_on_violation && violated(&evaluated))
    {
        let mut order: Vec<usize> = (0..evaluated.len()).collect();
        order.sort_by(|&a, &b| {
            evaluated[a]
                .1
                .robustness
                .total_cmp(&evaluated[b].1.robustness)
        });
        let n_elite = (evaluated.len() / 5).clamp(2, 20).min(evaluated.len());
        let elite: Vec<&Vec<f64>> = order[..n_elite].iter().map(|&i| &evaluated[i].0).collect();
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
        let n = opts.population.min(opts.budget - evaluated.len());
        let pop: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                (0..d)
                    .map(|j| (mean[j] + sd[j] * normal(&mut rng)).clamp(0.0, 1.0))
                    .collect()
            })
            .collect();
        let offset = evaluated.len();
        evaluated.extend(eval(&pop, offset));
        history.push(best(&evaluated));
    }
    let best_i = (0..evaluated.len())
        .min_by(|&a, &b| {
            evaluated[a]
                .1
                .robustness
                .total_cmp(&evaluated[b].1.robustness)
        })
        .expect("at least one simulation");
    let best_run = evaluated[best_i].1.clone();
    let counterexample = evaluated
        .iter()
        .filter(|(_, r)| is_violation(r))
        .min_by(|a, b| a.1.robustness.total_cmp(&b.1.robustness))
        .map(|(_, r)| Counterexample {
            partition: String::new(),
            run: r.clone(),
        });
    FalsifyResult {
        simulations: evaluated.len(),
        best_robustness: best_run.robustness,
        best_run,
        counterexample,
        history,
        wall_time_s: start.elapsed().as_secs_f64(),
        method: format!(
            "{n0} Halton points, then cross-entropy generations of {}",
            opts.population
        ),
    }
}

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
