//! The probabilistic statement behind a `safe` verdict, from fresh runs.
//!
//! DryVR tubes are fitted to their own sample simulations, so the samples
//! say nothing about how often *another* trajectory leaves the tubes (the
//! tube is the hull of those very samples; a count of them is not a bound).
//! So once every partition is proved, `k = ⌈ln(1/δ)/ε⌉` fresh runs are
//! drawn — initial states uniform in the root initial set, observations by
//! each sensor's own point semantics, seeds of their own — and each is
//! checked, point by point at every grid instant, against the reach trees of
//! the partitions that contain its initial state. If all `k` stay inside,
//! then with confidence `1 − δ` the probability that a random trajectory
//! (from that distribution) leaves the tubes is at most `ε`: were it more,
//! `k` independent runs would all stay inside with probability below
//! `(1 − ε)^k ≤ e^{−εk} ≤ δ`. One run outside, and the verdict is not `safe`.
//! A run that switches where a transition's entry condition is false counts
//! as outside: the reach tree narrowed that jump by the condition, so the
//! tubes do not cover it.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::partition::{GridPoint, Partition};
use super::simulate::random_run;
use crate::hybrid::{ReachTree, Run, Scenario};
use crate::setting::SettingError;

/// Settings of the fresh-run validation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FreshRuns {
    /// Bound on the probability of leaving the tubes.
    pub epsilon: f64,
    /// One minus the confidence.
    pub delta: f64,
}

impl Default for FreshRuns {
    fn default() -> Self {
        FreshRuns {
            epsilon: 0.01,
            delta: 0.01,
        }
    }
}

/// Most fresh runs the (ε, δ) rule may ask for.
pub const MAX_FRESH_RUNS: usize = 1_000_000;

impl FreshRuns {
    /// Check the settings; the error names the bad one.
    pub fn validate(&self) -> Result<(), SettingError> {
        if !(self.epsilon > 0.0 && self.epsilon < 1.0) {
            return Err(SettingError::new(
                "epsilon",
                format!("must be in (0, 1), got {}", self.epsilon),
            ));
        }
        if !(self.delta > 0.0 && self.delta < 1.0) {
            return Err(SettingError::new(
                "delta",
                format!("must be in (0, 1), got {}", self.delta),
            ));
        }
        if self.count() > MAX_FRESH_RUNS {
            return Err(SettingError::new(
                "epsilon",
                format!(
                    "epsilon {} and delta {} ask for {} fresh runs; at most {MAX_FRESH_RUNS} are allowed",
                    self.epsilon,
                    self.delta,
                    self.count()
                ),
            ));
        }
        Ok(())
    }

    /// `k = ⌈ln(1/δ)/ε⌉`.
    pub fn count(&self) -> usize {
        let k = ((1.0 / self.delta).ln() / self.epsilon).ceil();
        if k.is_finite() && k >= 1.0 {
            k.min(usize::MAX as f64) as usize
        } else {
            1
        }
    }
}

/// What the fresh runs showed.
#[derive(Clone, Debug)]
pub struct FreshReport {
    /// Runs drawn.
    pub runs: usize,
    /// ε.
    pub epsilon: f64,
    /// δ.
    pub delta: f64,
    /// The distribution, in words.
    pub distribution: String,
    /// The first run that left the tubes, in words; none when all stayed inside.
    pub escape: Option<String>,
}

impl FreshReport {
    /// The statement when every run stayed inside.
    pub fn statement(&self) -> String {
        format!(
            "all {} fresh runs stayed inside the tubes at every grid instant, so a random trajectory leaves the tubes with probability <= {} at confidence {} % (k >= ln(1/delta)/epsilon fresh runs; {})",
            self.runs,
            self.epsilon,
            100.0 * (1.0 - self.delta),
            self.distribution
        )
    }
}

/// Validate the trees of `leaves` (all analysed) on fresh runs of `scn`.
pub fn validate_fresh(
    scn: &Scenario,
    leaves: &[Partition],
    fresh: &FreshRuns,
    seed: u64,
) -> FreshReport {
    let k = fresh.count();
    let sensors: Vec<String> = scn
        .agents
        .iter()
        .map(|a| format!("{}: {}", a.id, a.sensor.kind()))
        .collect();
    let distribution = format!(
        "initial states uniform in each agent's initial box, observations drawn by each sensor's point semantics ({})",
        sensors.join(", ")
    );
    let escapes: Vec<Option<String>> = (0..k)
        .into_par_iter()
        .map(|i| {
            let run = random_run(scn, seed, i);
            let trees: Vec<&ReachTree> = leaves
                .iter()
                .filter(|p| {
                    p.init
                        .iter()
                        .zip(&run.init)
                        .all(|(b, x)| b.intervals().iter().zip(x).all(|(iv, v)| iv.contains(*v)))
                })
                .filter_map(|p| p.tree.as_ref())
                .collect();
            if let Some(e) = &run.entry_failed {
                // The tree narrowed this jump by the entry condition: a run
                // that breaks it is outside what the tubes rest on.
                return Some(format!(
                    "fresh run {i} (seed {}): {e}, and the reach tree narrows that jump by it",
                    run.seed
                ));
            }
            first_escape(&trees, &run, scn.dt).map(|(agent, t, mode)| {
                format!(
                    "fresh run {i} (seed {}) of agent '{agent}' leaves the tubes at t = {t} in mode '{mode}'{}",
                    run.seed,
                    if run.diverged_at.is_some() {
                        " (its integration diverged)"
                    } else {
                        ""
                    }
                )
            })
        })
        .collect();
    FreshReport {
        runs: k,
        epsilon: fresh.epsilon,
        delta: fresh.delta,
        distribution,
        escape: escapes.into_iter().flatten().next(),
    }
}

/// The first point of `run` outside every tube of `trees` (agent id, time, mode).
pub fn first_escape(trees: &[&ReachTree], run: &Run, dt: f64) -> Option<(String, f64, String)> {
    for (a, tr) in run.traces.iter().enumerate() {
        for (p, mode) in tr.iter() {
            let g = GridPoint::new(p, dt);
            let inside = g.x().iter().all(|v| v.is_finite())
                && trees.iter().any(|t| g.in_tree(t, a, mode, dt));
            if !inside {
                return Some((tr.agent.clone(), p[0], mode.to_string()));
            }
        }
    }
    None
}
