//! `verify`: reach trees over initial partitions, refined by bisection.
//!
//! Each partition's reach tree is checked against the requirement box by box.
//! All boxes inside → the partition is `safe` (with the DryVR guarantee). A
//! tube alone never proves a violation under sampling, so otherwise concrete
//! simulations from the partition are run: one that violates the requirement
//! makes the partition (and the result) `unsafe`, with that run as evidence.
//! Failing both, the partition is bisected along its widest dimension
//! (normalised by the root box) up to `max_refinements` times; what remains
//! is `unknown`. Every leaf partition is reported with its verdict.

use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::confirm::{confirm, Confirmation};
use super::falsify::{falsify_in, AgentErrors, FalsifyOptions};
use super::fresh::{validate_fresh, FreshReport, FreshRuns};
use super::Verdict;
use crate::expr::Truth;
use crate::geom::{mix, rng_for, BoxN};
use crate::hybrid::{reach_tree, simulate_run, ReachTree, Run, Scenario};
use crate::reach::dryvr::sample_plan;
use crate::reach::{Bloat, DryvrOptions, Guarantee, ReachError};
use crate::sensors::scriptable_dims;

/// Settings of `verify`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VerifyOptions {
    /// The DryVR reach method.
    pub dryvr: DryvrOptions,
    /// Most bisections of the initial set along one path.
    pub max_refinements: usize,
    /// Concrete simulations per partition when its tubes are not inside the
    /// requirement (besides the tubes' own sample points).
    pub counterexample_sims: usize,
    /// Stop refining once a counterexample is found.
    pub stop_at_counterexample: bool,
    /// Simulations of the adversarial search (initial states and observation
    /// errors inside the sensors' sets) run on every partition with a
    /// set-valued sensor before it is called safe (0: none).
    pub attack_budget: usize,
    /// The fresh-run validation behind a `safe` verdict.
    pub fresh: FreshRuns,
}

impl Default for VerifyOptions {
    fn default() -> Self {
        VerifyOptions {
            dryvr: DryvrOptions::default(),
            max_refinements: 8,
            counterexample_sims: 20,
            stop_at_counterexample: true,
            attack_budget: 100,
            fresh: FreshRuns::default(),
        }
    }
}

impl VerifyOptions {
    /// Check the settings; the message names the bad one.
    pub fn validate(&self) -> Result<(), String> {
        self.dryvr.validate().map_err(|m| format!("dryvr.{m}"))?;
        self.fresh.validate().map_err(|m| format!("fresh.{m}"))
    }

    /// The adversarial search run on a partition.
    fn attack(&self) -> FalsifyOptions {
        FalsifyOptions {
            budget: self.attack_budget,
            ..FalsifyOptions::default()
        }
    }
}

/// One leaf of the initial-set refinement.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Partition {
    /// Path of bisections from the root (`""` for the root, then `0`/`1` per split).
    pub path: String,
    /// Number of bisections.
    pub depth: usize,
    /// Initial box per agent.
    pub init: Vec<BoxN>,
    /// Its verdict.
    pub verdict: Verdict,
    /// Why, in words.
    pub reason: String,
    /// Its reach tree (none when it was not explored).
    pub tree: Option<ReachTree>,
}

/// A concrete violating run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Counterexample {
    /// The partition it came from.
    pub partition: String,
    /// The run (initial state, seed, traces, violation time).
    pub run: Run,
    /// The observation errors the run's set-valued sensors followed (empty:
    /// each sensor's own point semantics); replay with
    /// [`scripted_scenario`](super::falsify::scripted_scenario).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub errors: Vec<AgentErrors>,
}

/// Counts and timing.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct VerifyStats {
    /// Leaf partitions.
    pub partitions: usize,
    /// Bisections made.
    pub refinements: usize,
    /// Reach-tree nodes over all partitions analysed.
    pub nodes: usize,
    /// Transitions over all partitions analysed.
    pub transitions: usize,
    /// Tubes computed.
    pub tubes: usize,
    /// Simulations run (tube samples, counterexample and adversarial
    /// searches, fresh validation runs).
    pub simulations: usize,
    /// Wall-clock time in seconds.
    pub wall_time_s: f64,
}

/// The result of `verify`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct VerifyResult {
    /// Overall verdict.
    pub verdict: Verdict,
    /// What the verdict guarantees.
    pub guarantee: Guarantee,
    /// Every leaf partition.
    pub partitions: Vec<Partition>,
    /// Evidence for `unsafe`.
    pub counterexample: Option<Counterexample>,
    /// Counts and timing.
    pub stats: VerifyStats,
}

struct Outcome {
    verdict: Verdict,
    reason: String,
    tree: ReachTree,
    counterexample: Option<Found>,
    simulations: usize,
    /// Whether bisecting the partition can help.
    refinable: bool,
}

/// A confirmed violating run, the errors it followed and what it rests on.
struct Found {
    run: Run,
    errors: Vec<AgentErrors>,
    basis: String,
}

/// Whether some agent of `scn` has a sensor whose errors can be scripted over `init`.
pub(crate) fn has_set_valued_sensor(scn: &Scenario, init: &[BoxN]) -> bool {
    scn.agents.iter().zip(init).any(|(a, b)| {
        a.agent.input_dim() > 0 && !scriptable_dims(a.sensor.as_ref(), b.intervals()).is_empty()
    })
}

/// The adversarial search on a partition: its simulations, the confirmed
/// run conforming to the sensors' sets that violates the requirement (if
/// any), and the violations it rejected.
fn attack(
    scn: &Scenario,
    init: &[BoxN],
    opts: &VerifyOptions,
    seed: u64,
) -> (usize, Option<Found>, Vec<String>) {
    let res = falsify_in(scn, init, &opts.attack(), mix(seed, 0xA77AC));
    let found = res.counterexample.map(|c| {
        let Guarantee::Sound { basis } = res.guarantee else {
            unreachable!("a confirmed counterexample is sound")
        };
        Found {
            run: c.run,
            errors: c.errors,
            basis,
        }
    });
    (res.simulations, found, res.rejected)
}

/// Initial states to try as counterexamples: the tubes' own sample points
/// (centre, axis extremes, corners) of every agent's box, then the centre
/// and uniform random points.
fn candidates(init: &[BoxN], opts: &VerifyOptions, seed: u64) -> Vec<Vec<Vec<f64>>> {
    let plans: Vec<Vec<Vec<f64>>> = init
        .iter()
        .enumerate()
        .map(|(a, b)| sample_plan(b, &opts.dryvr, &mut rng_for(seed, 0x5A3F + a as u64)).points)
        .collect();
    let longest = plans.iter().map(Vec::len).max().unwrap_or(0);
    let mut out: Vec<Vec<Vec<f64>>> = (0..longest)
        .map(|i| plans.iter().map(|p| p[i % p.len()].clone()).collect())
        .collect();
    let mut rng = rng_for(seed, u64::MAX - 1);
    out.extend((0..opts.counterexample_sims).map(|_| {
        init.iter()
            .map(|b| b.sample_uniform(&mut rng))
            .collect::<Vec<_>>()
    }));
    out
}

fn analyse(
    scn: &Scenario,
    init: &[BoxN],
    opts: &VerifyOptions,
    seed: u64,
) -> Result<Outcome, ReachError> {
    let tree = reach_tree(scn, init, &opts.dryvr, seed)?;
    let mut simulations = tree.simulations;
    let check = tree.check();
    let attackable = opts.attack_budget > 0 && has_set_valued_sensor(scn, init);
    let unsafe_outcome = |tree, found: Found, simulations, reason: String| Outcome {
        verdict: Verdict::Unsafe,
        reason,
        tree,
        counterexample: Some(found),
        simulations,
        refinable: false,
    };
    if check == Truth::True {
        if attackable {
            let (sims, found, _) = attack(scn, init, opts, seed);
            simulations += sims;
            if let Some(found) = found {
                let reason = format!(
                    "every tube box satisfies the requirement, but a run whose observations stay in the sensor's sets violates it at t = {} (the tubes miss it)",
                    found.run.violation_time.unwrap_or(f64::NAN)
                );
                return Ok(unsafe_outcome(tree, found, simulations, reason));
            }
        }
        return Ok(Outcome {
            verdict: Verdict::Safe,
            reason: if attackable {
                format!(
                    "every tube box satisfies the requirement; an adversarial search of {} runs (observation errors inside the sensors' sets) found no violation",
                    opts.attack_budget
                )
            } else {
                "every tube box satisfies the requirement".into()
            },
            tree,
            counterexample: None,
            simulations,
            refinable: false,
        });
    }
    // Look for a concrete violation: the tubes' sample points, then random ones.
    let starts = candidates(init, opts, seed);
    simulations += starts.len();
    let runs: Vec<Run> = starts
        .par_iter()
        .enumerate()
        .map(|(i, x0)| simulate_run(scn, x0, mix(seed, 0xC0FFEE + i as u64)))
        .collect();
    let mut violating: Vec<Run> = runs
        .into_iter()
        .filter(|r| !r.satisfied && r.diverged_at.is_none())
        .collect();
    violating.sort_by(|a, b| a.robustness.total_cmp(&b.robustness));
    let mut rejected: Vec<String> = Vec::new();
    for run in violating.iter().take(3) {
        match confirm(scn, run) {
            Confirmation::Confirmed { run, basis } => {
                let reason = format!(
                    "a simulation from this partition violates the requirement at t = {}",
                    run.violation_time.unwrap_or(f64::NAN)
                );
                let found = Found {
                    run,
                    errors: Vec::new(),
                    basis,
                };
                return Ok(unsafe_outcome(tree, found, simulations, reason));
            }
            Confirmation::Rejected { reason } => rejected.push(reason),
        }
    }
    if attackable {
        let (sims, found, attack_rejected) = attack(scn, init, opts, seed);
        simulations += sims;
        if let Some(found) = found {
            let reason = format!(
                "a run from this partition whose observations stay in the sensor's sets violates the requirement at t = {}",
                found.run.violation_time.unwrap_or(f64::NAN)
            );
            return Ok(unsafe_outcome(tree, found, simulations, reason));
        }
        rejected.extend(attack_rejected);
    }
    let failed = tree.nodes.iter().find_map(|n| match &n.end {
        crate::hybrid::NodeEnd::Failed { reason, .. } => Some(reason.clone()),
        _ => None,
    });
    let diverged = tree.nodes.iter().find_map(|n| match n.end {
        crate::hybrid::NodeEnd::Diverged { t } => Some(t),
        _ => None,
    });
    let mut refinable = true;
    let mut reason = if let Some(why) = &tree.incomplete {
        format!("the reach tree is incomplete: {why}")
    } else if let Some(why) = failed {
        format!("the reach failed {why}")
    } else if let Some(t) = diverged {
        // The integrator gave up or the state blew up: a smaller initial box does not change that.
        refinable = false;
        format!(
            "a sample simulation diverged at t = {t} (the integrator gave up or the state became non-finite); not refined: bisecting the initial set does not help an integration that fails"
        )
    } else if check == Truth::False {
        format!(
            "a tube box lies entirely outside the requirement, but none of {} simulations violated it",
            starts.len()
        )
    } else {
        "some tube boxes are partly outside the requirement".to_string()
    };
    if let Some(first) = rejected.first() {
        reason.push_str(&format!(
            "; {} violating runs were not confirmed by a tighter integration: {first}",
            rejected.len()
        ));
    }
    Ok(Outcome {
        verdict: Verdict::Unknown,
        reason,
        tree,
        counterexample: None,
        simulations,
        refinable,
    })
}

/// Verify `scn`: see the module documentation.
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
///          "requirement": { "always": ["a.x < 1.2"] } }"#,
///     &Registry::with_builtins(),
/// )
/// .unwrap();
/// let scn = &loaded.scenario;
/// let res = verify(scn, &VerifyOptions::default()).unwrap();
/// assert_eq!(res.verdict, Verdict::Safe);
/// // Every point of fresh simulations lies in the tubes.
/// let sims = simulate(scn, &SimulateOptions { runs: 20, seed: Some(2) });
/// let (inside, total) = points_in_tubes(&res.partitions, &sims.runs, scn.dt);
/// assert_eq!(inside, total);
/// // And the tubes plot.
/// let report = Report::from_verify(scn, res, &sims.runs[..3]);
/// let opts = PlotOptions { x: "t".into(), y: "a.x".into(), ..PlotOptions::default() };
/// assert!(render_svg(&report, &opts).unwrap().starts_with("<svg"));
/// ```
pub fn verify(scn: &Scenario, opts: &VerifyOptions) -> Result<VerifyResult, ReachError> {
    opts.validate().map_err(ReachError::Invalid)?;
    let start = Instant::now();
    let root = scn.init_boxes();
    let scale: Vec<Vec<f64>> = root
        .iter()
        .map(|b| b.intervals().iter().map(|i| i.width()).collect())
        .collect();
    let mut stats = VerifyStats::default();
    let mut leaves: Vec<Partition> = Vec::new();
    let mut counterexample: Option<Counterexample> = None;
    let mut basis = String::new();
    let mut level: Vec<(String, Vec<BoxN>)> = vec![(String::new(), root)];
    let mut depth = 0;
    while !level.is_empty() {
        let outcomes: Vec<Result<Outcome, ReachError>> = level
            .par_iter()
            .map(|(path, init)| analyse(scn, init, opts, mix(scn.seed, path_id(path))))
            .collect();
        let mut next = Vec::new();
        for ((path, init), out) in level.into_iter().zip(outcomes) {
            let out = out?;
            stats.nodes += out.tree.nodes.len();
            stats.transitions += out.tree.transitions();
            stats.tubes += out.tree.tubes;
            stats.simulations += out.simulations;
            let stop = counterexample.is_some() && opts.stop_at_counterexample;
            let split = widest(&init, &scale).filter(|_| {
                out.verdict == Verdict::Unknown
                    && out.refinable
                    && depth < opts.max_refinements
                    && !stop
            });
            if let Some((a, i)) = split {
                let (lo, hi) = init[a].bisect(i);
                let mut l = init.clone();
                l[a] = lo;
                let mut h = init.clone();
                h[a] = hi;
                stats.refinements += 1;
                next.push((format!("{path}0"), l));
                next.push((format!("{path}1"), h));
                continue;
            }
            if let Some(found) = out.counterexample {
                let better = counterexample
                    .as_ref()
                    .is_none_or(|c| found.run.robustness < c.run.robustness);
                if better {
                    basis = found.basis;
                    counterexample = Some(Counterexample {
                        partition: path.clone(),
                        run: found.run,
                        errors: found.errors,
                    });
                }
            }
            let bound_hit = out.refinable && depth >= opts.max_refinements;
            let reason = if out.verdict == Verdict::Unknown && bound_hit {
                format!(
                    "{} (refinement bound {} reached)",
                    out.reason, opts.max_refinements
                )
            } else {
                out.reason
            };
            leaves.push(Partition {
                depth: path.len(),
                path,
                init,
                verdict: out.verdict,
                reason,
                tree: Some(out.tree),
            });
        }
        if counterexample.is_some() && opts.stop_at_counterexample {
            for (path, init) in next.drain(..) {
                leaves.push(Partition {
                    depth: path.len(),
                    path,
                    init,
                    verdict: Verdict::Unknown,
                    reason: "not explored: a counterexample was already found".into(),
                    tree: None,
                });
            }
        }
        level = next;
        depth += 1;
    }
    leaves.sort_by(|a, b| a.path.cmp(&b.path));
    let mut verdict = if counterexample.is_some() {
        Verdict::Unsafe
    } else if leaves.iter().all(|p| p.verdict == Verdict::Safe) {
        Verdict::Safe
    } else {
        Verdict::Unknown
    };
    let mut guarantee = match verdict {
        Verdict::Unsafe => Guarantee::Sound { basis },
        Verdict::Unknown => Guarantee::None {
            reason: "some partitions could be neither proved nor refuted".into(),
        },
        Verdict::Safe => Guarantee::None {
            reason: String::new(),
        },
    };
    if verdict == Verdict::Safe {
        // The tubes come from their own samples: validate them on fresh runs.
        let fresh = validate_fresh(scn, &leaves, &opts.fresh, mix(scn.seed, 0xF2E5));
        stats.simulations += fresh.runs;
        match fresh.escape {
            None => guarantee = dryvr_guarantee(&leaves, &opts.dryvr, stats.tubes, &fresh),
            Some(why) => {
                verdict = Verdict::Unknown;
                guarantee = Guarantee::None {
                    reason: format!(
                        "every tube box satisfies the requirement, but the tubes fail their validation: {why}"
                    ),
                };
            }
        }
    }
    stats.partitions = leaves.len();
    stats.wall_time_s = start.elapsed().as_secs_f64();
    Ok(VerifyResult {
        verdict,
        guarantee,
        partitions: leaves,
        counterexample,
        stats,
    })
}

/// The guarantee of a `safe` verdict whose tubes passed the fresh-run validation `fresh`.
pub(crate) fn dryvr_guarantee(
    leaves: &[Partition],
    d: &DryvrOptions,
    tubes: usize,
    fresh: &FreshReport,
) -> Guarantee {
    let samples = leaves
        .iter()
        .filter_map(|p| p.tree.as_ref().map(|t| t.samples))
        .min()
        .unwrap_or(0);
    let random = d.random_count();
    let method = match d.bloat {
        Bloat::PiecewiseExp => "dryvr",
        Bloat::Pointwise => "dryvr-pw",
    };
    let statement = format!(
        "{}; the tubes were built from their own sample simulations (at least {samples} per tube, {random} of them uniformly random) and every box satisfies the requirement",
        fresh.statement()
    );
    Guarantee::Probabilistic {
        method: method.into(),
        samples,
        random_samples: random,
        epsilon: Some(fresh.epsilon),
        delta: Some(fresh.delta),
        tubes,
        fresh_runs: fresh.runs,
        distribution: fresh.distribution.clone(),
        statement,
    }
}

/// Of all points of `runs`, how many lie in a tube of some analysed partition
/// (a node where the agent is in the point's mode, at the point's grid
/// instant, with a relative tolerance of 1e-9): `(inside, total)`.
pub fn points_in_tubes(partitions: &[Partition], runs: &[Run], dt: f64) -> (usize, usize) {
    let mut inside = 0;
    let mut total = 0;
    for run in runs {
        for (a, tr) in run.traces.iter().enumerate() {
            for (p, mode) in tr.points.iter().zip(&tr.modes) {
                let k = (p[0] / dt).round() as usize;
                let x = &p[1..];
                let tol = 1e-9 * (1.0 + x.iter().fold(0.0f64, |m, v| m.max(v.abs())));
                let hit = partitions.iter().filter_map(|q| q.tree.as_ref()).any(|t| {
                    t.nodes.iter().any(|n| {
                        let na = &n.agents[a];
                        // A time-abstract node's trajectories may lag its time stamps.
                        let lag = (n.lag / dt).round() as usize;
                        na.mode == *mode
                            && (k.saturating_sub(lag)..=k).any(|j| na.boxes.contains_at(j, x, tol))
                    })
                });
                total += 1;
                inside += hit as usize;
            }
        }
    }
    (inside, total)
}

/// The (agent, dimension) of widest normalised extent, if any has width.
pub(crate) fn widest(init: &[BoxN], scale: &[Vec<f64>]) -> Option<(usize, usize)> {
    let mut best = None;
    let mut best_w = 0.0;
    for (a, b) in init.iter().enumerate() {
        for (i, iv) in b.intervals().iter().enumerate() {
            let s = scale[a][i];
            if s <= 0.0 {
                continue;
            }
            let w = iv.width() / s;
            if w > best_w {
                best_w = w;
                best = Some((a, i));
            }
        }
    }
    best
}

pub(crate) fn path_id(path: &str) -> u64 {
    path.bytes().fold(1u64, |h, b| {
        h.wrapping_mul(3).wrapping_add((b - b'0') as u64 + 1)
    })
}
