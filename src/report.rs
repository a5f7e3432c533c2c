//! The result file (`result.json`): an analysis's typed result with its
//! provenance, everything a plot needs, and nothing that needs a rerun.
//! The format is documented in `docs/result-format.md`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::analysis::{
    Counterexample, FalsifyResult, Partition, SimulateResult, Verdict, VerifyResult, VerifyStats,
};
use crate::hybrid::{Run, Scenario};
use crate::reach::{Guarantee, Requirement};

/// Provenance of a result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScenarioInfo {
    /// Scenario name.
    pub name: String,
    /// The scenario file, when the analysis ran from one.
    pub file: Option<String>,
    /// FNV-1a hash of the scenario file's bytes (hex), when there was one.
    pub file_hash: Option<String>,
    /// Seed used.
    pub seed: u64,
    /// Horizon (s).
    pub horizon: f64,
    /// Grid step (s).
    pub dt: f64,
}

/// One agent as a plot needs it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentInfo {
    /// Agent id.
    pub id: String,
    /// Agent kind.
    pub kind: String,
    /// State names.
    pub state_names: Vec<String>,
    /// Units per state (empty strings where unknown).
    pub units: Vec<String>,
    /// Mode names.
    pub modes: Vec<String>,
    /// Sensor kind.
    pub sensor: String,
    /// What the verdict assumes about the sensor (a perception contract's conformance).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub assumption: Option<String>,
}

/// One agent's trajectory in one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TraceRecord {
    /// Run index.
    pub run: usize,
    /// Agent id.
    pub agent: String,
    /// Whether the run satisfied the requirement.
    pub satisfied: bool,
    /// `[t, x1, ..., xn]` rows.
    pub points: Vec<Vec<f64>>,
    /// Mode at each row.
    pub modes: Vec<String>,
}

/// Counts and timing common to every analysis.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Reach-tree nodes.
    pub nodes: usize,
    /// Transitions in reach trees (or taken by simulations, for `simulate`).
    pub transitions: usize,
    /// Initial-set partitions.
    pub partitions: usize,
    /// Simulations run.
    pub simulations: usize,
    /// Wall-clock time (s).
    pub wall_time_s: f64,
}

/// Preferred plot axes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlotHint {
    /// Horizontal variable (`t` or `agent.state`).
    pub x: Option<String>,
    /// Vertical variable.
    pub y: Option<String>,
}

/// The contents of `result.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Report {
    /// Versa's version.
    pub versa_version: String,
    /// `simulate`, `verify` or `falsify`.
    pub analysis: String,
    /// Where it came from.
    pub scenario: ScenarioInfo,
    /// The verdict.
    pub verdict: Verdict,
    /// What the verdict guarantees.
    pub guarantee: Guarantee,
    /// The agents.
    pub agents: Vec<AgentInfo>,
    /// State names per agent id.
    pub state_names: BTreeMap<String, Vec<String>>,
    /// The requirement, as written.
    pub requirement: Requirement,
    /// Counts and timing.
    pub summary: Summary,
    /// Preferred plot axes.
    pub plot: PlotHint,
    /// Simulation traces (every run for `simulate`; a few for display otherwise).
    pub traces: Vec<TraceRecord>,
    /// Leaf partitions with their reach trees (`verify`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub partitions: Vec<Partition>,
    /// Evidence for `unsafe`.
    pub counterexample: Option<Counterexample>,
    /// `verify` statistics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verify_stats: Option<VerifyStats>,
    /// `falsify` details.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub falsify: Option<FalsifyResult>,
}

/// FNV-1a 64-bit hash, hex.
pub fn fnv1a_hex(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Traces of runs, flattened per agent.
pub fn trace_records(runs: &[Run]) -> Vec<TraceRecord> {
    runs.iter()
        .enumerate()
        .flat_map(|(i, r)| {
            r.traces.iter().map(move |t| TraceRecord {
                run: i,
                agent: t.agent.clone(),
                satisfied: r.satisfied,
                points: t.points.clone(),
                modes: t.modes.clone(),
            })
        })
        .collect()
}

impl Report {
    fn base(scn: &Scenario, analysis: &str, verdict: Verdict, guarantee: Guarantee) -> Report {
        let agents: Vec<AgentInfo> = scn
            .agents
            .iter()
            .map(|a| {
                let names = a.agent.state_names().to_vec();
                let mut units = a.agent.state_units();
                units.resize(names.len(), String::new());
                AgentInfo {
                    id: a.id.clone(),
                    kind: a.agent.kind().to_string(),
                    units,
                    modes: a.agent.mode_names().to_vec(),
                    sensor: a.sensor.kind().to_string(),
                    assumption: a.sensor.assumption(),
                    state_names: names,
                }
            })
            .collect();
        Report {
            versa_version: env!("CARGO_PKG_VERSION").to_string(),
            analysis: analysis.to_string(),
            scenario: ScenarioInfo {
                name: scn.name.clone(),
                file: None,
                file_hash: None,
                seed: scn.seed,
                horizon: scn.horizon,
                dt: scn.dt,
            },
            verdict,
            guarantee,
            state_names: agents
                .iter()
                .map(|a| (a.id.clone(), a.state_names.clone()))
                .collect(),
            agents,
            requirement: scn.requirement.clone(),
            summary: Summary::default(),
            plot: PlotHint::default(),
            traces: Vec::new(),
            partitions: Vec::new(),
            counterexample: None,
            verify_stats: None,
            falsify: None,
        }
    }

    /// The report of a `verify` run, with `display` runs to draw beside the tubes.
    pub fn from_verify(scn: &Scenario, res: VerifyResult, display: &[Run]) -> Report {
        let mut r = Report::base(scn, "verify", res.verdict, res.guarantee);
        r.summary = Summary {
            nodes: res.stats.nodes,
            transitions: res.stats.transitions,
            partitions: res.stats.partitions,
            simulations: res.stats.simulations + display.len(),
            wall_time_s: res.stats.wall_time_s,
        };
        let mut runs: Vec<Run> = display.to_vec();
        if let Some(c) = &res.counterexample {
            runs.push(c.run.clone());
        }
        r.traces = trace_records(&runs);
        r.partitions = res.partitions;
        r.counterexample = res.counterexample;
        r.verify_stats = Some(res.stats);
        r
    }

    /// The report of a `simulate` run.
    pub fn from_simulate(scn: &Scenario, res: SimulateResult, wall_time_s: f64) -> Report {
        let n = res.runs.len();
        let (verdict, guarantee) = (res.verdict, res.guarantee.clone());
        let mut r = Report::base(scn, "simulate", verdict, guarantee);
        r.summary = Summary {
            nodes: 0,
            transitions: res.runs.iter().map(|r| r.transitions).sum(),
            partitions: 0,
            simulations: n,
            wall_time_s,
        };
        r.traces = trace_records(&res.runs);
        r.counterexample = res.counterexample;
        r
    }

    /// The report of a `falsify` run.
    pub fn from_falsify(scn: &Scenario, res: FalsifyResult) -> Report {
        let (verdict, guarantee) = (res.verdict, res.guarantee.clone());
        let mut r = Report::base(scn, "falsify", verdict, guarantee);
        r.summary = Summary {
            simulations: res.simulations,
            wall_time_s: res.wall_time_s,
            ..Summary::default()
        };
        let mut runs = vec![res.best_run.clone()];
        if let Some(c) = &res.counterexample {
            if c.run != res.best_run {
                runs.push(c.run.clone());
            }
        }
        r.traces = trace_records(&runs);
        r.counterexample = res.counterexample.clone();
        r.falsify = Some(res);
        r
    }
}
