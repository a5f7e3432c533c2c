//! The reach tree of one initial partition: a node per set of agent modes,
//! holding every agent's tube; children are mode transitions.
//!
//! A tube box *hits* a guard when the guard is true or unknown on it
//! (interval evaluation), and every trajectory in it has switched once the
//! guard is *true* on the whole box. For each run of consecutive hit boxes a
//! child is made: its initial set is the hull of the reset applied (with
//! interval arithmetic, sound for any reset expression) to the run's boxes,
//! each first narrowed to its part where the guard can hold (HC4
//! contraction: a trajectory switches at a step where the guard holds),
//! and since its members enter at different times across the run: when the
//! agent and its sensor do not read the time, the child's tube from the
//! run's start is smeared over the run's length (a late entrant follows a
//! shifted copy of an early one); otherwise the child is reached from every
//! entry instant and the tubes are joined ([`reach_per_entry`]). The
//! parent's tubes end at the first box entirely inside a guard.
//!
//! **Time-abstract trees** ([`Scenario::time_abstract`]: one agent whose
//! dynamics and controller do not read the time, and a requirement, guards
//! and resets that do not either): a child is reached from its entry set as
//! if every member entered at the window's start, without the smear. A
//! member entering d steps later follows the same path d steps later, so
//! every state it visits before the horizon is in the child's tube (whose
//! time stamps are then those of the earliest entrant); the tube runs to the
//! horizon, d steps longer than that member needs, so a box entirely
//! outside the requirement within the summed entry windows of the horizon
//! counts as `unknown`, not `false`. This keeps entry-time uncertainty from
//! turning into width at every switch (DroneRace's gates).
//! Depth and node bounds keep the tree finite; hitting one makes the result
//! `unknown`, never `safe`.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use super::Scenario;
use crate::expr::Truth;
use crate::geom::{mix, BoxN, Interval};
use crate::reach::{DryvrOptions, ModeReacher, ReachError, Tube};

/// One agent's part of a node.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct NodeAgent {
    /// Agent id.
    pub agent: String,
    /// Mode name.
    pub mode: String,
    /// Initial box at the node's start.
    pub init: BoxN,
    /// The tube.
    pub boxes: Tube,
    /// Simulations behind each DryVR fit of this tube (its probabilistic guarantee).
    pub samples: usize,
}

/// How a node's tubes end.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NodeEnd {
    /// At the horizon.
    Horizon,
    /// Every trajectory has taken a transition by `t`.
    Switched {
        /// End time of the last box.
        t: f64,
    },
    /// A sample simulation became non-finite at `t`.
    Diverged {
        /// When.
        t: f64,
    },
    /// The reach could not go on past `t` (e.g. a reachable box left the
    /// sensor's domain) before every trajectory had switched.
    Failed {
        /// When.
        t: f64,
        /// Why.
        reason: String,
    },
}

impl NodeEnd {
    /// Whether the node's tubes stop before the horizon with no switch.
    pub fn is_incomplete(&self) -> bool {
        matches!(self, NodeEnd::Diverged { .. } | NodeEnd::Failed { .. })
    }
}

/// The transition that created a node.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TransitionInfo {
    /// Agent that switched.
    pub agent: String,
    /// Its previous mode.
    pub from: String,
    /// Its new mode.
    pub to: String,
    /// Window of switching times.
    pub time: [f64; 2],
}

/// A node of the reach tree.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ReachNode {
    /// Index in the tree.
    pub id: usize,
    /// Parent index.
    pub parent: Option<usize>,
    /// Number of transitions from the root.
    pub depth: usize,
    /// Entry-time window `[t0, t1]`.
    pub start: [f64; 2],
    /// Time-abstract trees: how far (s) a trajectory may run behind the
    /// tubes' time stamps (the entry windows summed from the root); 0 otherwise.
    #[serde(default)]
    pub lag: f64,
    /// Per-agent modes, initial boxes and tubes.
    pub agents: Vec<NodeAgent>,
    /// Child node indices.
    pub children: Vec<usize>,
    /// The transition into this node (none for the root).
    pub transition: Option<TransitionInfo>,
    /// How the tubes end.
    pub end: NodeEnd,
    /// The requirement on this node's boxes (`true`: all satisfy).
    pub check: Truth,
    /// Start of the first box that violates the requirement entirely.
    pub violation_time: Option<f64>,
}

/// A reach tree with the facts its verdict rests on.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ReachTree {
    /// Nodes in creation (breadth-first) order; node 0 is the root.
    pub nodes: Vec<ReachNode>,
    /// Why the tree is incomplete (a bound was hit), if it is.
    pub incomplete: Option<String>,
    /// Smallest number of simulations behind a tube.
    pub samples: usize,
    /// Random samples behind each tube.
    pub random_samples: usize,
    /// Number of tubes (one per agent and node).
    pub tubes: usize,
    /// Total sample simulations run.
    pub simulations: usize,
}

impl ReachTree {
    /// Number of transitions taken (edges).
    pub fn transitions(&self) -> usize {
        self.nodes.len().saturating_sub(1)
    }

    /// The three-valued requirement check over the whole tree.
    pub fn check(&self) -> Truth {
        let mut acc = Truth::True;
        for n in &self.nodes {
            if n.check == Truth::False {
                return Truth::False;
            }
            acc = acc.and(n.check);
        }
        if self.incomplete.is_some() || self.nodes.iter().any(|n| n.end.is_incomplete()) {
            acc = acc.and(Truth::Unknown);
        }
        acc
    }
}

struct Pending {
    parent: Option<usize>,
    depth: usize,
    modes: Vec<usize>,
    k0: usize,
    /// Steps the node's tubes are smeared over (its entry window; 0 when time-abstract).
    window: usize,
    /// Length of the entry window in steps, as reported.
    entry: usize,
    /// Time-abstract trees: the entry windows summed along the path from
    /// the root; a trajectory entering late reaches the horizon this many
    /// steps before the node's tube ends.
    slack: usize,
    init: Vec<BoxN>,
    transition: Option<TransitionInfo>,
    /// Tubes carried over from the parent for agents that did not switch
    /// (their dynamics and control clock do not depend on the others).
    /// With its sample count, and why the reach failed if it ended early
    /// ([`NodeEnd::Failed`]).
    inherited: Vec<Option<Inherited>>,
}

/// A tube carried over to a child: the tube, its sample count, and why the
/// reach failed if it ended early.
type Inherited = (Tube, usize, Option<String>);

/// Build the reach tree of `scn` from the initial boxes `init` (one per agent).
///
/// When one agent switches, the others keep their tubes: agents interact
/// only through guards, so the parent's tube of an agent that did not switch
/// stays valid in the child. At one instant, agents switch in scenario
/// order, each seeing the jumps of those before it (as in
/// [`simulate_run`](super::simulate_run)); the tree covers that order by
/// scanning the child, which holds the first agent's jump, for the second
/// agent's guards.
pub fn reach_tree(
    scn: &Scenario,
    init: &[BoxN],
    opts: &DryvrOptions,
    seed: u64,
) -> Result<ReachTree, ReachError> {
    let n_agents = scn.agents.len();
    let mut tree = ReachTree {
        nodes: Vec::new(),
        incomplete: None,
        samples: usize::MAX,
        random_samples: opts.random_count(),
        tubes: 0,
        simulations: 0,
    };
    let mut queue = VecDeque::from([Pending {
        parent: None,
        depth: 0,
        modes: scn.init_modes().to_vec(),
        k0: 0,
        window: 0,
        entry: 0,
        slack: 0,
        init: init.to_vec(),
        transition: None,
        inherited: vec![None; n_agents],
    }]);
    let steps = scn.steps();
    let lay = scn.layout();
    let time_abstract = scn.time_abstract();
    while let Some(p) = queue.pop_front() {
        if tree.nodes.len() >= scn.limits.max_nodes {
            tree.incomplete = Some(format!(
                "the node bound ({}) was reached",
                scn.limits.max_nodes
            ));
            break;
        }
        let id = tree.nodes.len();
        let node_seed = mix(seed, id as u64);
        let mut tubes = Vec::with_capacity(n_agents);
        let mut samples = Vec::with_capacity(n_agents);
        // Where each tube that ends before the horizon (not at a guard) ends,
        // and why if the reach failed there (none: a simulation diverged).
        let mut short: Vec<(usize, Option<String>)> = Vec::new();
        let mut failures: Vec<Option<String>> = Vec::with_capacity(n_agents);
        let mut stopped: Option<usize> = None;
        let active: Vec<(usize, usize)> = (0..n_agents)
            .flat_map(|a| {
                scn.transitions(a)
                    .iter()
                    .enumerate()
                    .filter(|(_, tr)| tr.from == p.modes[a])
                    .map(move |(j, _)| (a, j))
                    .collect::<Vec<_>>()
            })
            .collect();
        // A lone agent's set-valued tube may stop once a guard holds on a
        // whole box (the node is cut there); not with smearing, which widens
        // boxes after the fact.
        let guard_holds = |t: Interval, x: &[Interval]| -> bool {
            let mut s = vec![Interval::point(0.0); lay.len()];
            s[0] = t;
            let off = lay.offset(0);
            s[off..off + x.len()].copy_from_slice(x);
            active
                .iter()
                .any(|&(a, j)| scn.transitions(a)[j].guard.truth(&s) == Truth::True)
        };
        let never = |_: Interval, _: &[Interval]| false;
        let until: &crate::reach::BoxPredicate<'_> = if n_agents == 1 && p.window == 0 {
            &guard_holds
        } else {
            &never
        };
        for (a, inherited) in p.inherited.into_iter().enumerate() {
            let (tube, n, failure) = match inherited {
                Some(t) => t,
                None => {
                    let spec = &scn.agents[a];
                    let reacher = ModeReacher {
                        agent: spec.agent.as_ref(),
                        sensor: spec.sensor.as_ref(),
                        integrator: scn.integrator,
                        dt: scn.dt,
                        period_steps: scn.period_steps(a),
                        opts,
                    };
                    let agent_seed = mix(node_seed, a as u64);
                    let shift_exact = spec.agent.time_invariant() && spec.sensor.time_invariant();
                    if p.window == 0 || shift_exact {
                        let r = reacher
                            .reach_until(p.modes[a], &p.init[a], p.k0, steps, agent_seed, until)?;
                        tree.tubes += 1;
                        tree.simulations += r.simulations;
                        if r.stopped {
                            stopped = Some(p.k0 + r.tube.len());
                        }
                        let mut tube = r.tube;
                        // Members entering d steps late follow the same path d steps late.
                        tube.smear(p.window);
                        (tube, r.samples, r.failed)
                    } else {
                        // Dynamics or sensor read the time: a member entering
                        // later does not follow a shifted copy of an earlier
                        // one, so the child is reached from every entry instant.
                        let u = reach_per_entry(
                            &reacher, p.modes[a], &p.init[a], p.k0, p.window, steps, agent_seed,
                        )?;
                        tree.tubes += u.tubes;
                        tree.simulations += u.simulations;
                        (u.tube, u.samples, u.failed)
                    }
                }
            };
            let end = p.k0 + tube.len();
            if end < steps && stopped != Some(end) {
                short.push((end, failure.clone()));
            }
            failures.push(failure);
            if !tube.is_empty() {
                tree.samples = tree.samples.min(n);
            }
            samples.push(n);
            tubes.push(tube);
        }
        let len = tubes.iter().map(Tube::len).min().unwrap_or(0);
        let joint = |k: usize| -> Vec<Interval> {
            let mut s = vec![Interval::point(0.0); lay.len()];
            let (t0, t1) = tubes[0].time(k);
            s[0] = Interval::raw(t0, t1);
            for (a, tube) in tubes.iter().enumerate() {
                let off = lay.offset(a);
                s[off..off + tube.dim()].copy_from_slice(&tube.intervals(k));
            }
            s
        };
        // Guard truth per (agent, transition) and box, up to the first box
        // on which some guard is true (every trajectory has switched by then).
        let mut truth: Vec<Vec<Truth>> = vec![Vec::new(); active.len()];
        let mut joints: Vec<Vec<Interval>> = Vec::with_capacity(len);
        let mut cut = None;
        for k in 0..len {
            let s = joint(k);
            for (h, &(a, j)) in active.iter().enumerate() {
                let v = scn.transitions(a)[j].guard.truth(&s);
                if v == Truth::True && cut.is_none() {
                    cut = Some(k);
                }
                truth[h].push(v);
            }
            joints.push(s);
            if cut.is_some() {
                break;
            }
        }
        let keep = cut.map_or(len, |c| c + 1);
        // Requirement on the kept boxes.
        let req = scn.bound_requirement();
        let mut check = Truth::True;
        let mut violation_time = None;
        for (k, s) in joints.iter().take(keep).enumerate() {
            let mut v = req.check_box(s);
            // Past a late entrant's horizon a box may hold no real state yet.
            if v == Truth::False && p.k0 + k + p.slack >= steps {
                v = Truth::Unknown;
            }
            if v == Truth::False && violation_time.is_none() {
                violation_time = Some(s[0].lo);
            }
            check = check.and(v);
        }
        if violation_time.is_some() {
            check = Truth::False;
        }
        let first_short = short.into_iter().min_by_key(|(k, _)| *k);
        let end = match (cut, first_short, stopped) {
            (Some(c), ..) => NodeEnd::Switched { t: joints[c][0].hi },
            (None, Some((k, None)), _) => NodeEnd::Diverged {
                t: k as f64 * scn.dt,
            },
            (None, Some((k, Some(reason))), _) => NodeEnd::Failed {
                t: k as f64 * scn.dt,
                reason,
            },
            (None, None, Some(k)) => NodeEnd::Failed {
                t: k as f64 * scn.dt,
                reason: "at a guard that no box satisfies (the tube was stopped there)".into(),
            },
            (None, None, None) => NodeEnd::Horizon,
        };
        // Children: runs of consecutive hit boxes, in chunks of at most `max_window`.
        let w = scn.limits.max_window.max(1);
        for (h, &(a, j)) in active.iter().enumerate() {
            let tr = &scn.transitions(a)[j];
            let hit = &truth[h];
            let mut chunks: Vec<(usize, usize)> = Vec::new();
            let mut k = 0;
            while k < keep {
                if hit[k] == Truth::False {
                    k += 1;
                    continue;
                }
                let run_start = k;
                while k + 1 < keep && hit[k + 1] != Truth::False {
                    k += 1;
                }
                let run_end = k;
                k += 1;
                chunks.extend(
                    (run_start..=run_end)
                        .step_by(w)
                        .map(|c| (c, c.saturating_add(w - 1).min(run_end))),
                );
            }
            for &(ks, ke) in &chunks {
                if p.depth + 1 > scn.limits.max_depth {
                    tree.incomplete = Some(format!(
                        "the transition depth bound ({}) was reached",
                        scn.limits.max_depth
                    ));
                    continue;
                }
                let off = lay.offset(a);
                let dim = p.init[a].dim();
                // The entry condition holds for switches whose previous step
                // was outside the guard: so on nodes whose first box is.
                let starts_outside = hit.first() == Some(&Truth::False);
                let mut ivs: Option<Vec<Interval>> = None;
                for s in &joints[ks..=ke] {
                    // A trajectory switching at this step satisfies the guard
                    // here, so only the box's part inside the guard jumps.
                    let mut s = s.clone();
                    if !tr.guard.contract(&mut s) {
                        continue;
                    }
                    if let (Some(e), true) = (&tr.entry, starts_outside) {
                        if !e.contract(&mut s) {
                            continue;
                        }
                    }
                    let s = &s;
                    let mut x: Vec<Interval> = s[off..off + dim].to_vec();
                    for (i, e) in &tr.reset {
                        x[*i] = e.eval_interval(s);
                    }
                    ivs = Some(match ivs {
                        None => x,
                        Some(acc) => acc.iter().zip(&x).map(|(u, v)| u.hull(v)).collect(),
                    });
                }
                let Some(reset) = ivs else {
                    // No box of the chunk can satisfy the guard.
                    continue;
                };
                if reset
                    .iter()
                    .any(|i| i.is_nan() || !i.lo.is_finite() || !i.hi.is_finite())
                {
                    tree.incomplete = Some(format!(
                        "the reset of transition {} -> {} of agent '{}' is undefined or unbounded on a reachable box",
                        mode_name(scn, a, tr.from),
                        mode_name(scn, a, tr.to),
                        scn.agents[a].id
                    ));
                    continue;
                }
                let mut child_init = Vec::with_capacity(n_agents);
                let mut inherited = Vec::with_capacity(n_agents);
                for b in 0..n_agents {
                    if b == a {
                        child_init.push(
                            p.init[a]
                                .with_intervals(reset.clone())
                                .expect("same dimension"),
                        );
                        inherited.push(None);
                    } else {
                        // The other agents carry on in their tubes (not truncated by this node's cut).
                        let (lo, hi) = tubes[b].hull_range(ks, ke);
                        let ivs = lo
                            .iter()
                            .zip(&hi)
                            .map(|(&l, &h)| Interval::raw(l, h))
                            .collect();
                        child_init.push(p.init[b].with_intervals(ivs).expect("same dimension"));
                        inherited.push(Some((
                            tubes[b].suffix(ks),
                            samples[b],
                            failures[b].clone(),
                        )));
                    }
                }
                let mut modes = p.modes.clone();
                modes[a] = tr.to;
                queue.push_back(Pending {
                    parent: Some(id),
                    depth: p.depth + 1,
                    modes,
                    k0: p.k0 + ks,
                    window: if time_abstract { 0 } else { ke - ks + 1 },
                    entry: ke - ks + 1,
                    slack: if time_abstract { p.slack + ke - ks } else { 0 },
                    init: child_init,
                    transition: Some(TransitionInfo {
                        agent: scn.agents[a].id.clone(),
                        from: mode_name(scn, a, tr.from),
                        to: mode_name(scn, a, tr.to),
                        time: [joints[ks][0].lo, joints[ke][0].hi],
                    }),
                    inherited,
                });
            }
        }
        for t in &mut tubes {
            t.truncate(keep);
        }
        if let Some(parent) = p.parent {
            tree.nodes[parent].children.push(id);
        }
        let start_t = p.k0 as f64 * scn.dt;
        tree.nodes.push(ReachNode {
            id,
            parent: p.parent,
            depth: p.depth,
            start: [start_t, start_t + p.entry as f64 * scn.dt],
            lag: p.slack as f64 * scn.dt,
            agents: tubes
                .into_iter()
                .zip(samples)
                .enumerate()
                .map(|(a, (boxes, samples))| NodeAgent {
                    agent: scn.agents[a].id.clone(),
                    mode: mode_name(scn, a, p.modes[a]),
                    init: p.init[a].clone(),
                    boxes,
                    samples,
                })
                .collect(),
            children: Vec::new(),
            transition: p.transition,
            end,
            check,
            violation_time,
        });
    }
    if tree.samples == usize::MAX {
        tree.samples = 0;
    }
    Ok(tree)
}

/// The union of the tubes reached from `init` at each entry instant
/// `k0 + d`, `d = 0..=window`.
struct EntryUnion {
    tube: Tube,
    samples: usize,
    failed: Option<String>,
    tubes: usize,
    simulations: usize,
}

/// Reach a child whose members enter at any grid instant of
/// `k0..=k0 + window` without assuming the dynamics are shift-invariant:
/// one tube per entry instant, box `i` the hull of the tubes of the members
/// that have entered by then. It ends where the shortest member's tube ends.
fn reach_per_entry(
    reacher: &ModeReacher<'_>,
    mode: usize,
    init: &BoxN,
    k0: usize,
    window: usize,
    steps: usize,
    seed: u64,
) -> Result<EntryUnion, ReachError> {
    use rayon::prelude::*;
    let last = window.min(steps.saturating_sub(k0 + 1));
    let reaches: Vec<_> = (0..=last)
        .into_par_iter()
        .map(|d| reacher.reach(mode, init, k0 + d, steps, mix(seed, d as u64)))
        .collect::<Result<_, _>>()?;
    let len = reaches
        .iter()
        .enumerate()
        .map(|(d, r)| d + r.tube.len())
        .min()
        .unwrap_or(0);
    let n = init.dim();
    let mut tube = Tube::empty(k0, reacher.dt, n);
    let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
    for i in 0..len {
        lo.fill(f64::INFINITY);
        hi.fill(f64::NEG_INFINITY);
        for (d, r) in reaches.iter().enumerate().take(i + 1) {
            let (l, h) = (r.tube.lo(i - d), r.tube.hi(i - d));
            for j in 0..n {
                lo[j] = lo[j].min(l[j]);
                hi[j] = hi[j].max(h[j]);
            }
        }
        tube.push(&lo, &hi);
    }
    Ok(EntryUnion {
        tube,
        samples: reaches.iter().map(|r| r.samples).min().unwrap_or(0),
        failed: reaches.iter().find_map(|r| r.failed.clone()),
        tubes: reaches.len(),
        simulations: reaches.iter().map(|r| r.simulations).sum(),
    })
}

fn mode_name(scn: &Scenario, a: usize, m: usize) -> String {
    scn.agents[a].agent.mode_names()[m].clone()
}
