//! The JSON schema of scenario files, as serde types. Every struct denies
//! unknown keys, so a typo is an error, never silently ignored. Validation
//! beyond the shape happens in `build.rs`.

use indexmap::IndexMap;
use serde::Deserialize;
use serde_json::{Map, Value};

use crate::analysis::{FalsifyOptions, SimulateOptions};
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
    /// `ideal` or `noisy`.
    pub kind: String,
    /// `noisy`: half-width, one number for every state or `state: number`.
    #[serde(default)]
    pub width: Option<Value>,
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
