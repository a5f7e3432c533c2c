//! The JSON schema of scenario files, as serde types. Every struct denies
//! unknown keys, so a typo is an error, never silently ignored. Validation
//! beyond the shape happens in `build.rs`.

use indexmap::IndexMap;
use serde::Deserialize;
use serde_json::{Map, Value};

use crate::analysis::{DarepcOptions, FalsifyOptions, SimulateOptions};
use crate::hybrid::Limits;
use crate::reach::Integrator;
use crate::report::PlotHint;

/// A scenario file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Scenario name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// Seed of every random choice.
    #[serde(default)]
    pub seed: u64,
    /// Horizon (s).
    pub horizon: f64,
    /// Grid step (s).
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// Integrator for continuous plants.
    #[serde(default)]
    pub integrator: Option<Integrator>,
    /// The agents.
    pub agents: Vec<AgentFile>,
    /// The requirement.
    #[serde(default)]
    pub requirement: Option<RequirementFile>,
    /// `verify` settings.
    #[serde(default)]
    pub verify: VerifyFile,
    /// `simulate` settings.
    #[serde(default)]
    pub simulate: SimulateOptions,
    /// `falsify` settings.
    #[serde(default)]
    pub falsify: FalsifyOptions,
    /// Bounds on the hybrid analysis.
    #[serde(default)]
    pub limits: Limits,
    /// Preferred plot axes.
    #[serde(default)]
    pub plot: PlotHint,
    /// The environment set Ẽ of the perception (needed with an observer).
    #[serde(default)]
    pub environment: Option<EnvironmentFile>,
    /// How to learn a perception contract for the agent with an observer.
    #[serde(default)]
    pub contract: Option<ContractFile>,
    /// DaRePC settings.
    #[serde(default)]
    pub darepc: Option<DarepcOptions>,
}

impl SensorFile {
    /// The first setting present that a sensor of this kind does not take.
    pub fn stray_key(&self, allowed: &[&str]) -> Option<&'static str> {
        [
            ("width", self.width.is_some()),
            ("path", self.path.is_some()),
            ("env", self.env.is_some()),
        ]
        .into_iter()
        .find(|(k, present)| *present && !allowed.contains(k))
        .map(|(k, _)| k)
    }
}

/// The environment set: parameter ranges and the nominal point.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentFile {
    /// `name: [lo, hi]`, in order.
    pub params: IndexMap<String, Value>,
    /// `name: value` for every parameter.
    pub nominal: IndexMap<String, Value>,
}

/// A perception observer ĥ(x, e).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverFile {
    /// Observer kind (`synthetic`, or a registered one).
    pub kind: String,
    /// The state variables it estimates.
    pub observes: Vec<String>,
    /// Kind-specific parameters.
    #[serde(default)]
    pub params: Map<String, Value>,
}

/// Settings of contract learning.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContractFile {
    /// The state region X̃ sampled: `state: [lo, hi]` or `state: value` (uniform distribution).
    #[serde(default)]
    pub region: Option<Map<String, Value>>,
    /// `uniform` over the region, `trajectory`: states of closed-loop runs from the initial set, or `closed-loop`: the observer in the loop.
    #[serde(default)]
    pub distribution: crate::contracts::Distribution,
    /// Closed-loop runs for the `trajectory` distribution.
    #[serde(default)]
    pub runs: Option<usize>,
    /// Observations kept per run for the `closed-loop` distribution (spread over the run; default all).
    #[serde(default)]
    pub per_run: Option<usize>,
    /// Training samples (default: Proposition 2's n for epsilon and delta).
    #[serde(default)]
    pub samples: Option<usize>,
    /// Fresh validation samples (default: as many as `samples`, so the reported bound has the same ε).
    #[serde(default)]
    pub validation: Option<usize>,
    /// Seed of the sampling (default: the scenario's seed).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Target conformance pr.
    #[serde(default)]
    pub pr: Option<f64>,
    /// ε (`null`: the fixed-data variant, ε implied by `samples`).
    #[serde(default = "default_epsilon")]
    pub epsilon: Option<f64>,
    /// δ.
    #[serde(default)]
    pub delta: Option<f64>,
    /// Centre model.
    #[serde(default)]
    pub centre: Option<crate::contracts::ModelSpec>,
    /// Radius model.
    #[serde(default)]
    pub radius: Option<crate::contracts::ModelSpec>,
}

fn default_epsilon() -> Option<f64> {
    Some(0.01)
}

fn default_dt() -> f64 {
    0.01
}

/// One agent.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentFile {
    /// Identifier.
    pub id: String,
    /// Agent kind (`vanderpol`, `quadrotor-arch`, `expr`, or a registered one).
    pub kind: String,
    /// Kind-specific numeric parameters (for `expr`: constants usable in expressions).
    #[serde(default)]
    pub params: Map<String, Value>,
    /// Initial mode (default: the first).
    #[serde(default)]
    pub mode: Option<String>,
    /// Initial box: `state: [lo, hi]` or `state: value`.
    pub init: Map<String, Value>,
    /// Sensor (default: ideal).
    #[serde(default)]
    pub sensor: Option<SensorFile>,
    /// `expr` agents: state names.
    #[serde(default)]
    pub states: Option<Vec<String>>,
    /// `expr` agents: modes by name, in file order.
    #[serde(default)]
    pub modes: Option<IndexMap<String, ModeFile>>,
    /// `expr` agents: controller.
    #[serde(default)]
    pub control: Option<ControlFile>,
    /// Units per state, for plots.
    #[serde(default)]
    pub units: Option<IndexMap<String, String>>,
    /// Perception observer ĥ(x, e) (for contracts, and the `observer` sensor).
    #[serde(default)]
    pub observer: Option<ObserverFile>,
}

/// One mode of an `expr` agent.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeFile {
    /// `state: derivative expression`.
    pub flow: IndexMap<String, String>,
    /// Outgoing transitions.
    #[serde(default)]
    pub transitions: Vec<TransitionFile>,
}

/// One transition of an `expr` agent.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransitionFile {
    /// Target mode.
    pub to: String,
    /// Guard expression.
    pub guard: String,
    /// `state: new value expression`.
    #[serde(default)]
    pub reset: IndexMap<String, String>,
}

/// The controller of an `expr` agent.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlFile {
    /// Control period (s).
    #[serde(default)]
    pub period: Option<f64>,
    /// `input: expression over observed states`.
    pub inputs: IndexMap<String, String>,
}

/// A sensor.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorFile {
    /// `ideal`, `noisy`, `contract` or `observer`.
    pub kind: String,
    /// `noisy`: half-width, one number for every state or `state: number`.
    #[serde(default)]
    pub width: Option<Value>,
    /// `contract`: a contract file written by `versa contract learn`
    /// (relative to the scenario file); without it the contract is learned
    /// from the scenario's `contract` settings when the scenario is loaded.
    #[serde(default)]
    pub path: Option<String>,
    /// `observer`: the environment `name: value` it runs in (default: the nominal).
    #[serde(default)]
    pub env: Option<IndexMap<String, Value>>,
}

/// The requirement: every listed item must hold.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RequirementFile {
    /// Invariants.
    #[serde(default)]
    pub always: Option<OneOrMany>,
    /// Unsafe sets.
    #[serde(default, rename = "unsafe")]
    pub unsafe_: Option<OneOrMany>,
    /// Time-indexed boxes.
    #[serde(default)]
    pub boxes: Vec<TimedBoxFile>,
    /// A pipe (with obstacles) that three position variables stay in.
    #[serde(default)]
    pub pipe: Option<crate::geom::Pipe>,
}

/// One string or a list of them.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum OneOrMany {
    /// One.
    One(String),
    /// Many.
    Many(Vec<String>),
}

/// A box the state must stay in during a time interval.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimedBoxFile {
    /// `[t0, t1]`.
    pub t: [f64; 2],
    /// `variable: [lo, hi]`.
    #[serde(rename = "box")]
    pub bounds: IndexMap<String, [f64; 2]>,
}

/// `verify` settings.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VerifyFile {
    /// `dryvr` (piecewise exponential) or `dryvr-pw` (pointwise).
    #[serde(default)]
    pub method: Option<String>,
    /// Uniformly random samples per tube.
    #[serde(default)]
    pub samples: Option<usize>,
    /// Simulate the axis extremes of each box.
    #[serde(default)]
    pub axis_samples: Option<bool>,
    /// Simulate the corners when there are at most this many.
    #[serde(default)]
    pub corner_limit: Option<usize>,
    /// Bloat factor (≥ 1).
    #[serde(default)]
    pub factor: Option<f64>,
    /// With `delta`: raise the random samples to ⌈ln(1/δ)/ε⌉.
    #[serde(default)]
    pub epsilon: Option<f64>,
    /// See `epsilon`.
    #[serde(default)]
    pub delta: Option<f64>,
    /// Most bisections of the initial set.
    #[serde(default)]
    pub max_refinements: Option<usize>,
    /// Concrete simulations per unresolved partition.
    #[serde(default)]
    pub counterexample_sims: Option<usize>,
    /// Set-valued sensors: control periods per reach segment.
    #[serde(default)]
    pub segment_periods: Option<usize>,
    /// Simulations drawn beside the tubes in the result.
    #[serde(default)]
    pub display_runs: Option<usize>,
}
