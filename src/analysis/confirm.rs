//! Re-validating a counterexample: a violating run is evidence only if a
//! tighter integration of the same run violates the requirement too.
//!
//! A numerical run can violate a requirement that the true system satisfies:
//! fixed-step RK4 on a stiff flow (`x' = -1000 (x - cos t)` at `dt = 0.01`)
//! grows without bound while the true solution tracks `cos t`. Before a run is
//! called a counterexample, it is replayed from the same initial state with
//! the same seed (so the same sensor draws and the same observation errors)
//! twice with adaptive Dormand–Prince at tight tolerances. It is confirmed
//! when both replays violate the requirement, neither diverges, and their
//! robustness values agree to within half the violation margin: the
//! integration error is then smaller than the margin by which the run fails.
//! Plants that are all discrete-time need no integrator and are confirmed as
//! they are.

use crate::agents::TimeModel;
use crate::hybrid::{simulate_run, Run, Scenario};
use crate::reach::Integrator;

/// The tolerances of the two replays: `(rtol, atol)`.
pub const REPLAY_TOLERANCES: [(f64, f64); 2] = [(1e-10, 1e-12), (1e-12, 1e-14)];

/// What a re-validation found.
#[derive(Clone, Debug)]
pub enum Confirmation {
    /// The violation holds under the tighter integration.
    Confirmed {
        /// The run itself (replaying its initial state and seed with the
        /// scenario's integrator reproduces it exactly).
        run: Run,
        /// What the evidence rests on, in words.
        basis: String,
    },
    /// The violation is a numerical artefact, or could not be confirmed.
    Rejected {
        /// Why, in words.
        reason: String,
    },
}

/// Re-validate the violating `run` of `scn` (see the module documentation).
pub fn confirm(scn: &Scenario, run: &Run) -> Confirmation {
    if run.satisfied || run.diverged_at.is_some() {
        return Confirmation::Rejected {
            reason: "the run does not violate the requirement (or it diverged)".into(),
        };
    }
    let continuous = scn
        .agents
        .iter()
        .any(|a| a.agent.dynamics().time_model() == TimeModel::Continuous);
    if !continuous {
        return Confirmation::Confirmed {
            run: run.clone(),
            basis: format!(
                "a concrete closed-loop run violates the requirement at t = {} (robustness {:.3e}); every plant is discrete-time, evaluated step by step",
                fmt_time(run.violation_time),
                run.robustness
            ),
        };
    }
    let replays: Vec<Run> = REPLAY_TOLERANCES
        .iter()
        .map(|&(rtol, atol)| {
            let mut s = scn.clone();
            s.integrator = Integrator::Rk45 { rtol, atol };
            simulate_run(&s, &run.init, run.seed)
        })
        .collect();
    let [a, b] = [&replays[0], &replays[1]];
    for (r, (rtol, _)) in replays.iter().zip(REPLAY_TOLERANCES) {
        if r.diverged_at.is_some() {
            return Confirmation::Rejected {
                reason: format!(
                    "the run violates the requirement with {}, but its replay with RK45 at rtol {rtol:e} diverged at t = {}: not confirmed",
                    integrator_name(scn.integrator),
                    fmt_time(r.diverged_at)
                ),
            };
        }
        if r.satisfied {
            return Confirmation::Rejected {
                reason: format!(
                    "the run violates the requirement with {} (robustness {:.3e}), but its replay with RK45 at rtol {rtol:e} satisfies it (robustness {:.3e}): a numerical artefact",
                    integrator_name(scn.integrator),
                    run.robustness,
                    r.robustness
                ),
            };
        }
    }
    let margin = b.robustness.abs();
    let gap = (a.robustness - b.robustness).abs();
    if gap > 0.5 * margin {
        return Confirmation::Rejected {
            reason: format!(
                "the replays at rtol {:e} and {:e} disagree on the robustness by {gap:.3e}, more than half the violation margin {margin:.3e}: not confirmed",
                REPLAY_TOLERANCES[0].0, REPLAY_TOLERANCES[1].0
            ),
        };
    }
    Confirmation::Confirmed {
        run: run.clone(),
        basis: format!(
            "a concrete closed-loop run violates the requirement at t = {} (robustness {:.3e} with {}); replayed with RK45 at rtol {:e} and {:e} it violates it too (robustness {:.3e}; the two replays agree to {gap:.1e}, within half the margin)",
            fmt_time(run.violation_time),
            run.robustness,
            integrator_name(scn.integrator),
            REPLAY_TOLERANCES[0].0,
            REPLAY_TOLERANCES[1].0,
            b.robustness,
        ),
    }
}

fn fmt_time(t: Option<f64>) -> String {
    t.map_or_else(|| "?".into(), |t| format!("{t}"))
}

fn integrator_name(i: Integrator) -> String {
    match i {
        Integrator::Rk4 { substeps } => format!("RK4 ({substeps} substeps per step)"),
        Integrator::Rk45 { rtol, atol } => format!("RK45 (rtol {rtol:e}, atol {atol:e})"),
    }
}
