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

use super::Verdict;
use crate::expr::Truth;
use crate::geom::{mix, rng_for, BoxN};
use crate::hybrid::{reach_tree, simulate_run, ReachTree, Run, Scenario};
use crate::reach::{Bloat, DryvrOptions, Guarantee, ReachError};

/// Settings of `verify`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VerifyOptions {
    /// The DryVR reach method.
    pub dryvr: DryvrOptions,
    /// Most bisections of the initial set along one path.
    pub max_refinements: usize,
    /// Concrete simulations per partition when its tubes are not inside the requirement.
    pub counterexample_sims: usize,
    /// Stop refining once a counterexample is found.
    pub stop_at_counterexample: bool,
}

impl Default for VerifyOptions {
    fn default() -> Self {
        VerifyOptions {
            dryvr: DryvrOptions::default(),
            max_refinements: 8,
            counterexample_sims: 20,
            stop_at_counterexample: true,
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
    /// Simulations run (tube samples and counterexample searches).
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
    counterexample: Option<Run>,
    simulations: usize,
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
    if check == Truth::True {
        return Ok(Outcome {
            verdict: Verdict::Safe,
            reason: "every tube box satisfies the requirement".into(),
            tree,
            counterexample: None,
            simulations,
        });
    }
    // Look for a concrete violation: the centre, then uniform random points.
    let mut rng = rng_for(seed, u64::MAX - 1);
    let starts: Vec<Vec<Vec<f64>>> = (0..opts.counterexample_sims)
        .map(|i| {
            if i == 0 {
                init.iter().map(BoxN::centre).collect()
            } else {
                init.iter().map(|b| b.sample_uniform(&mut rng)).collect()
            }
        })
        .collect();
    simulations += starts.len();
    let runs: Vec<Run> = starts
        .par_iter()
        .enumerate()
        .map(|(i, x0)| simulate_run(scn, x0, mix(seed, 0xC0FFEE + i as u64)))
        .collect();
    let worst = runs
        .into_iter()
        .filter(|r| !r.satisfied && r.diverged_at.is_none())
        .min_by(|a, b| a.robustness.total_cmp(&b.robustness));
    if let Some(run) = worst {
        return Ok(Outcome {
            verdict: Verdict::Unsafe,
            reason: format!(
                "a simulation from this partition violates the requirement at t = {}",
                run.violation_time.unwrap_or(f64::NAN)
            ),
            tree,
            counterexample: Some(run),
            simulations,
        });
    }
    let failed = tree.nodes.iter().find_map(|n| match &n.end {
        crate::hybrid::NodeEnd::Failed { reason, .. } => Some(reason.clone()),
        _ => None,
    });
    let reason = if let Some(why) = &tree.incomplete {
        format!("the reach tree is incomplete: {why}")
    } else if let Some(why) = failed {
        format!("the reach failed {why}")
    } else if tree
        .nodes
        .iter()
        .any(|n| matches!(n.end, crate::hybrid::NodeEnd::Diverged { .. }))
    {
        "a sample simulation diverged".to_string()
    } else if check == Truth::False {
        format!(
            "a tube box lies entirely outside the requirement, but none of {} simulations violated it",
            opts.counterexample_sims
        )
    } else {
        "some tube boxes are partly outside the requirement".to_string()
    };
    Ok(Outcome {
        verdict: Verdict::Unknown,
        reason,
        tree,
        counterexample: None,
        simulations,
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
    opts.dryvr
        .validate()
        .map_err(|m| ReachError::Invalid(format!("dryvr.{m}")))?;
    let start = Instant::now();
    let root = scn.init_boxes();
    let scale: Vec<Vec<f64>> = root
        .iter()
        .map(|b| b.intervals().iter().map(|i| i.width()).collect())
        .collect();
    let mut stats = VerifyStats::default();
    let mut leaves: Vec<Partition> = Vec::new();
    let mut counterexample: Option<Counterexample> = None;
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
                out.verdict == Verdict::Unknown && depth < opts.max_refinements && !stop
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
            if let Some(run) = out.counterexample {
                let better = counterexample
                    .as_ref()
                    .is_none_or(|c| run.robustness < c.run.robustness);
                if better {
                    counterexample = Some(Counterexample {
                        partition: path.clone(),
                        run,
                    });
                }
            }
            let reason = if out.verdict == Verdict::Unknown && depth >= opts.max_refinements {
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
    let verdict = if counterexample.is_some() {
        Verdict::Unsafe
    } else if leaves.iter().all(|p| p.verdict == Verdict::Safe) {
        Verdict::Safe
    } else {
        Verdict::Unknown
    };
    let guarantee = match verdict {
        Verdict::Unsafe => Guarantee::Sound {
            basis: "a concrete closed-loop simulation from the initial set violates the requirement (numerical integration)".into(),
        },
        Verdict::Unknown => Guarantee::None {
            reason: "some partitions could be neither proved nor refuted".into(),
        },
        Verdict::Safe => dryvr_guarantee(&leaves, &opts.dryvr, stats.tubes),
    };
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

pub(crate) fn dryvr_guarantee(leaves: &[Partition], d: &DryvrOptions, tubes: usize) -> Guarantee {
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
    let mut kinds = vec!["the box's centre"];
    if d.axis_samples {
        kinds.push("its axis extremes");
    }
    if d.corner_limit > 0 {
        kinds.push("all its corners when there are few");
    }
    if d.random_corners > 0 {
        kinds.push("random corners");
    }
    let others = format!(", the others at {}", kinds.join(", "));
    let mut statement = format!(
        "each tube bloats a centre simulation by sensitivities measured on at least {samples} simulations \
         ({random} uniformly random{others}); trajectories whose sensitivity exceeds every sampled one may leave the tubes"
    );
    if let (Some(e), Some(dl)) = (d.epsilon, d.delta) {
        statement.push_str(&format!(
            "; the random sample count follows k >= ln(1/delta)/epsilon for epsilon = {e}, delta = {dl}"
        ));
    }
    Guarantee::Probabilistic {
        method: method.into(),
        samples,
        random_samples: random,
        epsilon: d.epsilon,
        delta: d.delta,
        tubes,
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
