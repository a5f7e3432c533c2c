//! Up-front estimates of the memory an analysis holds at once, so that an
//! infeasible request (a huge count, or a long trace times a count) is a
//! clear error naming the count and the limit before anything is
//! allocated, not an allocation failure (exit 134) or an endless run.
//!
//! The estimates are rough lower bounds of what the analyses keep:
//!
//! * a reach sample trace: 8 bytes per state per grid step;
//! * a simulated run: per step and agent, a row of the time and the states
//!   (8 bytes each) and about 56 bytes of bookkeeping;
//! * a run written to a result file: the run, its copy in the report and
//!   its JSON text, about 48 more bytes per value;
//! * a contract sample: about 16 bytes per value (state, environment,
//!   estimate) and 120 bytes of bookkeeping while it is drawn.
//!
//! `simulate` holds its runs, `verify` the sample traces of a tube, its
//! counterexample simulations and its display runs, `falsify` every run it
//! evaluates, contract learning its samples (and the trajectory runs), DaRePC
//! its samples and validation runs. Each total must stay under
//! [`MAX_BYTES`]. The command line checks its overrides (`--runs`,
//! `--samples`, `--budget`, …) against the same estimates.

use super::Perception;
use crate::analysis::{DarepcOptions, VerifyOptions};
use crate::contracts::Distribution;
use crate::geom::{bytes_text, num};
use crate::hybrid::{Scenario, ScenarioError};

/// The most memory an analysis may be estimated to hold at once: 4 GB.
pub const MAX_BYTES: f64 = 4e9;

/// Most bisections of the initial set (`verify.max_refinements`,
/// `darepc.max_refinements`): each can double the partitions.
pub const MAX_REFINEMENTS: usize = 30;

/// `n` when it is at most `max`, else an error naming `field` (`why`: what the count is).
pub fn at_most(field: &str, n: usize, max: usize, why: &str) -> Result<(), ScenarioError> {
    if n > max {
        return Err(ScenarioError::Invalid {
            field: field.to_string(),
            message: format!(
                "{} is too many: at most {} ({why})",
                crate::geom::num(n as f64),
                crate::geom::num(max as f64)
            ),
        });
    }
    Ok(())
}

/// Bookkeeping per step and agent of a simulated run (the row's own
/// allocation, the mode), in bytes.
const ROW_OVERHEAD: f64 = 56.0;
/// Bytes per value of a run written to a result file, beyond the run itself.
const WRITTEN_VALUE: f64 = 48.0;
/// Bookkeeping per contract sample while it is drawn, in bytes.
const SAMPLE_OVERHEAD: f64 = 120.0;

/// The sizes of a scenario's traces.
struct Grid {
    /// Grid points of a trace (steps + 1).
    rows: f64,
    /// Values per step: the time and the states, per agent.
    values: f64,
    /// States of all agents.
    states: f64,
    /// Agents.
    agents: f64,
    steps: usize,
    horizon: f64,
    dt: f64,
}

impl Grid {
    fn of(scn: &Scenario) -> Grid {
        let states: usize = scn.agents.iter().map(|a| a.agent.state_names().len()).sum();
        Grid {
            rows: scn.steps() as f64 + 1.0,
            values: (states + scn.agents.len()) as f64,
            states: states as f64,
            agents: scn.agents.len() as f64,
            steps: scn.steps(),
            horizon: scn.horizon,
            dt: scn.dt,
        }
    }

    /// A simulated run in memory.
    fn run(&self) -> f64 {
        self.rows * (8.0 * self.values + ROW_OVERHEAD * self.agents)
    }

    /// A run written to a result file.
    fn written_run(&self) -> f64 {
        self.run() + self.rows * self.values * WRITTEN_VALUE
    }

    /// A reach sample trace.
    fn sample(&self) -> f64 {
        self.rows * 8.0 * self.states
    }
}

/// One count times what each of its items holds.
struct Term<'a> {
    field: &'a str,
    count: f64,
    each: f64,
    /// What is counted (`runs`, `samples per tube`, …).
    what: &'static str,
    /// Whether each item is a trace over the grid (the horizon and dt matter).
    per_step: bool,
}

fn check(g: &Grid, analysis: &str, terms: &[Term]) -> Result<(), ScenarioError> {
    let total: f64 = terms.iter().map(|t| t.count * t.each).sum();
    if total <= MAX_BYTES {
        return Ok(());
    }
    let Some(worst) = terms
        .iter()
        .max_by(|a, b| (a.count * a.each).total_cmp(&(b.count * b.each)))
    else {
        return Ok(());
    };
    let what = if worst.per_step {
        format!(
            "{} {} of {} steps (horizon {} s at dt = {} s)",
            num(worst.count),
            worst.what,
            num(g.steps as f64),
            num(g.horizon),
            num(g.dt)
        )
    } else {
        format!("{} {}", num(worst.count), worst.what)
    };
    let advice = if worst.per_step {
        format!("lower {}, shorten the horizon or raise dt", worst.field)
    } else {
        format!("lower {}", worst.field)
    };
    Err(ScenarioError::Invalid {
        field: worst.field.to_string(),
        message: format!(
            "{what} need about {}, and `{analysis}` would hold about {} at once; at most {} are allowed: {advice}",
            bytes_text(worst.count * worst.each),
            bytes_text(total),
            bytes_text(MAX_BYTES),
        ),
    })
}

/// `versa simulate` with `runs` runs (`field` names the count: `simulate.runs` or `--runs`).
pub fn simulate(scn: &Scenario, runs: usize, field: &str) -> Result<(), ScenarioError> {
    let g = Grid::of(scn);
    check(
        &g,
        "simulate",
        &[Term {
            field,
            count: runs as f64,
            each: g.written_run(),
            what: "runs",
            per_step: true,
        }],
    )
}

/// The simulations of one tube: the centre, the axis extremes, the corners
/// (all, or the random ones) and the random samples; and the field that
/// sets the larger of the corners and the random samples.
fn tube_samples<'a>(
    scn: &Scenario,
    opts: &VerifyOptions,
    samples_field: &'a str,
) -> (f64, &'a str) {
    let d = &opts.dryvr;
    let free: usize = scn
        .agents
        .iter()
        .map(|a| {
            a.init
                .intervals()
                .iter()
                .filter(|iv| iv.width() > 0.0)
                .count()
        })
        .sum();
    let axis = if d.axis_samples { 2 * free } else { 0 } as f64;
    let all_corners = 2f64.powi(free.min(1000) as i32);
    let (corners, corners_field) =
        if d.corner_limit > 0 && free > 0 && all_corners <= d.corner_limit as f64 {
            (all_corners, "verify.corner_limit")
        } else {
            (d.random_corners as f64, samples_field)
        };
    let random = d.random_count() as f64;
    let field = if corners > random {
        corners_field
    } else {
        samples_field
    };
    (1.0 + axis + corners + random, field)
}

/// `versa verify` with `opts` and `display_runs` runs drawn beside the
/// tubes (`samples_field` names the random samples: `verify.samples` or `--samples`).
pub fn verify(
    scn: &Scenario,
    opts: &VerifyOptions,
    display_runs: usize,
    samples_field: &str,
) -> Result<(), ScenarioError> {
    let g = Grid::of(scn);
    let (per_tube, field) = tube_samples(scn, opts, samples_field);
    check(
        &g,
        "verify",
        &[
            Term {
                field,
                count: per_tube,
                each: g.sample(),
                what: "sample simulations per tube",
                per_step: true,
            },
            Term {
                field: "verify.counterexample_sims",
                count: opts.counterexample_sims as f64,
                each: g.run(),
                what: "counterexample simulations",
                per_step: true,
            },
            Term {
                field: "verify.display_runs",
                count: display_runs as f64,
                each: g.written_run(),
                what: "display runs",
                per_step: true,
            },
            // The tube itself: a box (two bounds) per state and step.
            Term {
                field: "horizon",
                count: 1.0,
                each: 2.0 * g.sample(),
                what: "tube",
                per_step: true,
            },
        ],
    )
}

/// `versa falsify` with `budget` simulations (it keeps every run it evaluates).
pub fn falsify(scn: &Scenario, budget: usize, field: &str) -> Result<(), ScenarioError> {
    let g = Grid::of(scn);
    check(
        &g,
        "falsify",
        &[Term {
            field,
            count: budget as f64,
            each: g.run(),
            what: "simulations",
            per_step: true,
        }],
    )
}

/// Bytes of one contract sample of the perception `p`.
fn sample_row(p: &Perception) -> f64 {
    let values = p.state_names.len() + p.environment.dim() + p.observer.observed().len();
    16.0 * values as f64 + SAMPLE_OVERHEAD
}

/// Contract learning with `samples` training samples (`field` names the
/// count: `contract.samples` or `--samples`), and the scenario's validation
/// samples and trajectory runs.
pub fn contract(
    scn: &Scenario,
    p: &Perception,
    samples: usize,
    field: &str,
) -> Result<(), ScenarioError> {
    let Some(setup) = &p.setup else {
        return Ok(());
    };
    let g = Grid::of(scn);
    let row = sample_row(p);
    let runs = match setup.distribution {
        Distribution::Trajectory => setup.runs as f64,
        _ => 0.0,
    };
    check(
        &g,
        "contract learn",
        &[
            Term {
                field,
                count: samples as f64,
                each: row,
                what: "training samples",
                per_step: false,
            },
            Term {
                field: "contract.validation",
                count: setup.validation as f64,
                each: row,
                what: "validation samples",
                per_step: false,
            },
            Term {
                field: "contract.runs",
                count: runs,
                each: g.run(),
                what: "trajectory runs",
                per_step: true,
            },
        ],
    )
}

/// DaRePC with `opts` (its samples over E0, validation samples and runs;
/// `samples_field` names the samples: `darepc.samples` or `--samples`).
pub fn darepc(
    scn: &Scenario,
    p: &Perception,
    opts: &DarepcOptions,
    samples_field: &str,
) -> Result<(), ScenarioError> {
    let Some(setup) = &p.setup else {
        return Ok(());
    };
    let g = Grid::of(scn);
    let row = sample_row(p);
    let runs = opts.runs.inside.saturating_add(opts.runs.outside);
    check(
        &g,
        "darepc",
        &[
            Term {
                field: samples_field,
                count: opts.samples.unwrap_or(setup.samples) as f64,
                each: row,
                what: "samples over E0",
                per_step: false,
            },
            Term {
                field: "darepc.validation",
                count: opts.validation as f64,
                each: row,
                what: "validation samples",
                per_step: false,
            },
            Term {
                field: "darepc.runs",
                count: runs as f64,
                each: g.written_run(),
                what: "validation runs",
                per_step: true,
            },
        ],
    )
}

/// The scenario's perception settings: contract learning, and DaRePC when
/// the file has a `darepc` section.
pub(crate) fn perception(
    scn: &Scenario,
    p: &Perception,
    darepc_section: Option<&DarepcOptions>,
) -> Result<(), ScenarioError> {
    if let Some(setup) = &p.setup {
        contract(scn, p, setup.samples, "contract.samples")?;
    }
    if let Some(d) = darepc_section {
        darepc(scn, p, d, "darepc.samples")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{from_str, Registry};

    fn scn(horizon: f64, dt: f64, extra: &str) -> Result<crate::scenario::Loaded, ScenarioError> {
        from_str(
            &format!(
                r#"{{ "name": "t", "horizon": {horizon}, "dt": {dt}, {extra}
                     "agents": [{{ "id": "a", "kind": "expr", "states": ["x"],
                                  "modes": {{ "m": {{ "flow": {{ "x": "-x" }} }} }},
                                  "init": {{ "x": [1, 2] }} }}] }}"#
            ),
            &Registry::with_builtins(),
        )
    }

    #[test]
    fn counts_that_cannot_fit_name_the_count() {
        assert!(scn(1.0, 0.01, "").is_ok());
        let e = scn(1.0, 0.01, r#""verify": { "display_runs": 1000000000000 },"#)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.starts_with("verify.display_runs: 1e12 display runs of 100 steps"),
            "{e}"
        );
        assert!(e.contains("at most 4 GB"), "{e}");
        let e = scn(1.0, 0.01, r#""simulate": { "runs": 100000000000 },"#)
            .err()
            .unwrap()
            .to_string();
        assert!(e.starts_with("simulate.runs: 1e11 runs"), "{e}");
        let e = scn(1.0, 0.01, r#""falsify": { "budget": 100000000000 },"#)
            .err()
            .unwrap()
            .to_string();
        assert!(e.starts_with("falsify.budget: 1e11 simulations"), "{e}");
        let e = scn(
            1.0,
            0.01,
            r#""verify": { "counterexample_sims": 100000000000 },"#,
        )
        .err()
        .unwrap()
        .to_string();
        assert!(e.starts_with("verify.counterexample_sims:"), "{e}");
        // A long grid: the defaults no longer fit, and the message says why.
        let e = scn(10000.0, 0.01, r#""simulate": { "runs": 10000 },"#)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("horizon 10000 s at dt = 0.01 s"), "{e}");
    }

    #[test]
    fn bytes_read_well() {
        assert_eq!(bytes_text(512.0), "512 bytes");
        assert_eq!(bytes_text(8e9), "8 GB");
        assert_eq!(bytes_text(2.4e15), "2.4 PB");
        assert_eq!(bytes_text(24e9), "24 GB");
    }
}
