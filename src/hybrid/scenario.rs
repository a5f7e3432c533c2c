//! A multi-agent hybrid scenario built in code: agents with their sensors,
//! initial modes and boxes, the horizon and grid, and the requirement.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::Layout;
use crate::agents::{mode_index, Agent};
use crate::expr::{Bound, ExprError};
use crate::geom::{bytes_text, num, BoxN};
use crate::reach::{BoundRequirement, Integrator, Requirement};
use crate::sensors::{Sensor, SensorError};

/// An error in a scenario, naming the field it is about.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ScenarioError {
    /// A field has a bad value.
    #[error("{field}: {message}")]
    Invalid {
        /// Path of the field (e.g. `agents[0].init.x`).
        field: String,
        /// What is wrong.
        message: String,
    },
}

pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

/// One agent of a scenario.
#[derive(Clone)]
pub struct AgentSpec {
    /// Identifier, unique in the scenario (used as `id.state` in expressions).
    pub id: String,
    /// The dynamics.
    pub agent: Arc<dyn Agent>,
    /// How its controller sees the state.
    pub sensor: Arc<dyn Sensor>,
    /// Initial mode name.
    pub mode: String,
    /// Initial box over the agent's states (same names, same order).
    pub init: BoxN,
}

/// Bounds that keep the hybrid analysis finite.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    /// Longest chain of transitions from the root.
    pub max_depth: usize,
    /// Most nodes in one reach tree.
    pub max_nodes: usize,
    /// Most grid steps of entry-time spread per child node: a longer run of
    /// guard-hitting boxes is split into several children, each smeared over
    /// at most this many steps (less smearing, less wrapping).
    pub max_window: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_depth: 20,
            max_nodes: 500,
            max_window: 5,
        }
    }
}

/// A transition bound to the joint layout.
#[derive(Clone, Debug)]
pub struct BoundTransition {
    /// Source mode.
    pub from: usize,
    /// Target mode.
    pub to: usize,
    /// Guard over the joint slots.
    pub guard: Bound,
    /// `(state index within the agent, value)`.
    pub reset: Vec<(usize, Bound)>,
    /// The entry condition over the joint slots, if any.
    pub entry: Option<Bound>,
}

/// A validated scenario, ready for analysis.
#[derive(Clone)]
pub struct Scenario {
    /// Name, for reports.
    pub name: String,
    /// The agents.
    pub agents: Vec<AgentSpec>,
    /// Time horizon (s).
    pub horizon: f64,
    /// Analysis grid step (s).
    pub dt: f64,
    /// Integrator for continuous plants.
    pub integrator: Integrator,
    /// The requirement (as written).
    pub requirement: Requirement,
    /// Seed of every random choice.
    pub seed: u64,
    /// Bounds on the hybrid analysis.
    pub limits: Limits,
    pub(crate) layout: Layout,
    pub(crate) transitions: Vec<Vec<BoundTransition>>,
    pub(crate) bound_req: BoundRequirement,
    pub(crate) steps: usize,
    pub(crate) period_steps: Vec<usize>,
    pub(crate) init_modes: Vec<usize>,
}

/// Builds a [`Scenario`] step by step; `build` validates everything.
pub struct ScenarioBuilder {
    name: String,
    agents: Vec<AgentSpec>,
    horizon: f64,
    dt: f64,
    integrator: Integrator,
    requirement: Requirement,
    seed: u64,
    limits: Limits,
}

impl Scenario {
    /// Start building a scenario.
    ///
    /// # Example
    ///
    /// ```
    /// use std::sync::Arc;
    /// use versa::prelude::*;
    ///
    /// /// ẋ = −x.
    /// struct Decay(Vec<String>);
    /// impl Agent for Decay {
    ///     fn kind(&self) -> &str { "decay" }
    ///     fn state_names(&self) -> &[String] { &self.0 }
    ///     fn derivative(&self, _m: usize, _t: f64, x: &[f64], _u: &[f64], dx: &mut [f64]) {
    ///         dx[0] = -x[0];
    ///     }
    /// }
    ///
    /// let scn = Scenario::builder("decay")
    ///     .agent(AgentSpec {
    ///         id: "a".into(),
    ///         agent: Arc::new(Decay(vec!["x".into()])),
    ///         sensor: Arc::new(Ideal),
    ///         mode: "default".into(),
    ///         init: BoxN::from_bounds(&[("x", 1.0, 1.1)]).unwrap(),
    ///     })
    ///     .horizon(1.0)
    ///     .dt(0.01)
    ///     .requirement(Requirement {
    ///         items: vec![RequirementItem::Always(Expr::parse("a.x < 1.2").unwrap())],
    ///     })
    ///     .build()
    ///     .unwrap();
    /// assert_eq!(verify(&scn, &VerifyOptions::default()).unwrap().verdict, Verdict::Safe);
    /// ```
    pub fn builder(name: impl Into<String>) -> ScenarioBuilder {
        ScenarioBuilder {
            name: name.into(),
            agents: Vec::new(),
            horizon: f64::NAN,
            dt: 0.01,
            integrator: Integrator::default(),
            requirement: Requirement::default(),
            seed: 0,
            limits: Limits::default(),
        }
    }

    /// The most grid steps a scenario may have (horizon / dt): 10^6. Every
    /// simulated trace and every reach tube keeps each step, so a trace
    /// needs about 8 bytes per state per step (8 MB per state per million
    /// steps), times the samples of a tube and the runs held at once.
    pub const MAX_STEPS: usize = 1_000_000;

    /// The most RK4 substeps per grid step: 1000.
    pub const MAX_SUBSTEPS: usize = 1000;

    /// Number of grid steps to the horizon.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The joint slot layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The bound requirement.
    pub fn bound_requirement(&self) -> &BoundRequirement {
        &self.bound_req
    }

    /// True when the reach tree may start a child from its set of entry
    /// states without smearing it over the entry window: one agent, whose
    /// dynamics, controller and sensor are time-invariant, and neither its
    /// guards, entries, resets nor the requirement read the time.
    pub fn time_abstract(&self) -> bool {
        use crate::expr::mentions_time;
        let [a] = self.agents.as_slice() else {
            return false;
        };
        a.agent.time_invariant()
            && a.sensor.time_invariant()
            && self.requirement.is_time_invariant()
            && a.agent.transitions().iter().all(|tr| {
                !mentions_time(&tr.guard)
                    && tr.entry.as_ref().is_none_or(|e| !mentions_time(e))
                    && tr.reset.iter().all(|(_, e)| !mentions_time(e))
            })
    }

    /// Agent `a`'s transitions, bound to the joint layout.
    pub fn transitions(&self, a: usize) -> &[BoundTransition] {
        &self.transitions[a]
    }

    /// Agent `a`'s control period in grid steps.
    pub fn period_steps(&self, a: usize) -> usize {
        self.period_steps[a]
    }

    /// Initial mode indices.
    pub fn init_modes(&self) -> &[usize] {
        &self.init_modes
    }

    /// The initial boxes.
    pub fn init_boxes(&self) -> Vec<BoxN> {
        self.agents.iter().map(|a| a.init.clone()).collect()
    }

    /// State names per agent.
    pub fn state_names(&self) -> Vec<Vec<String>> {
        self.agents
            .iter()
            .map(|a| a.agent.state_names().to_vec())
            .collect()
    }
}

impl ScenarioBuilder {
    /// Add an agent.
    pub fn agent(mut self, spec: AgentSpec) -> Self {
        self.agents.push(spec);
        self
    }
    /// Set the horizon (s).
    pub fn horizon(mut self, h: f64) -> Self {
        self.horizon = h;
        self
    }
    /// Set the grid step (s); default 0.01.
    pub fn dt(mut self, dt: f64) -> Self {
        self.dt = dt;
        self
    }
    /// Set the integrator; default RK45.
    pub fn integrator(mut self, i: Integrator) -> Self {
        self.integrator = i;
        self
    }
    /// Set the requirement.
    pub fn requirement(mut self, r: Requirement) -> Self {
        self.requirement = r;
        self
    }
    /// Set the seed; default 0.
    pub fn seed(mut self, s: u64) -> Self {
        self.seed = s;
        self
    }
    /// Set the limits.
    pub fn limits(mut self, l: Limits) -> Self {
        self.limits = l;
        self
    }

    /// Validate and bind everything.
    pub fn build(self) -> Result<Scenario, ScenarioError> {
        if self.agents.is_empty() {
            return Err(invalid("agents", "at least one agent is needed"));
        }
        if !(self.horizon.is_finite() && self.horizon > 0.0) {
            return Err(invalid(
                "horizon",
                format!("must be a positive number, got {}", self.horizon),
            ));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(invalid(
                "dt",
                format!("must be a positive number, got {}", self.dt),
            ));
        }
        let states: usize = self
            .agents
            .iter()
            .map(|a| a.agent.state_names().len())
            .sum();
        let ratio = self.horizon / self.dt;
        if ratio.is_nan() || ratio > Scenario::MAX_STEPS as f64 * (1.0 + 1e-9) {
            // 8 bytes per value, the time and every state, per step.
            let bytes = 8.0 * (ratio + 1.0) * (states + self.agents.len()) as f64;
            return Err(invalid(
                "horizon",
                format!(
                    "{} s at dt = {} s is {} steps; at most {} steps are allowed (a trace keeps every step: this one would need about {} per simulation); raise dt or shorten the horizon",
                    num(self.horizon),
                    num(self.dt),
                    num(ratio.round()),
                    num(Scenario::MAX_STEPS as f64),
                    bytes_text(bytes),
                ),
            ));
        }
        let steps = whole_steps(self.horizon, self.dt).ok_or_else(|| {
            invalid(
                "horizon",
                format!(
                    "{} is not a whole number of dt = {} steps",
                    self.horizon, self.dt
                ),
            )
        })?;
        match self.integrator {
            Integrator::Rk4 { substeps } if substeps == 0 || substeps > Scenario::MAX_SUBSTEPS => {
                return Err(invalid(
                    "integrator.substeps",
                    format!(
                        "must be a whole number in 1..={}, got {substeps}",
                        Scenario::MAX_SUBSTEPS
                    ),
                ))
            }
            Integrator::Rk45 { rtol, atol } => {
                for (f, v) in [("integrator.rtol", rtol), ("integrator.atol", atol)] {
                    if !(v.is_finite() && v > 0.0) {
                        return Err(invalid(
                            f,
                            format!("must be a positive number, got {}", num(v)),
                        ));
                    }
                }
            }
            _ => {}
        }
        self.integrator
            .validate()
            .map_err(|m| invalid("integrator", m))?;
        if self.limits.max_nodes == 0 {
            return Err(invalid("limits.max_nodes", "must be at least 1"));
        }
        if self.limits.max_window == 0 {
            return Err(invalid("limits.max_window", "must be at least 1"));
        }
        let mut period_steps = Vec::new();
        let mut init_modes = Vec::new();
        for (i, a) in self.agents.iter().enumerate() {
            let f = |s: &str| format!("agents[{i}].{s}");
            if !valid_ident(&a.id) {
                return Err(invalid(
                    f("id"),
                    format!("'{}' is not a valid identifier", a.id),
                ));
            }
            if self.agents[..i].iter().any(|b| b.id == a.id) {
                return Err(invalid(
                    f("id"),
                    format!("'{}' is used by another agent", a.id),
                ));
            }
            let names = a.agent.state_names();
            if names.is_empty() {
                return Err(invalid(f("kind"), "an agent needs at least one state"));
            }
            if a.init.names() != names {
                return Err(invalid(
                    f("init"),
                    format!(
                        "must give exactly the states {names:?} in order, got {:?}",
                        a.init.names()
                    ),
                ));
            }
            if let Some(k) = a.init.first_unbounded() {
                let iv = a.init.get(k);
                return Err(invalid(
                    f(&format!("init.{}", names[k])),
                    crate::geom::GeomError::Unbounded {
                        lo: iv.lo,
                        hi: iv.hi,
                    }
                    .to_string(),
                ));
            }
            init_modes.push(
                mode_index(a.agent.as_ref(), &a.mode)
                    .map_err(|e| invalid(f("mode"), e.to_string()))?,
            );
            let p = match a.agent.control_period() {
                None => 1,
                Some(p) if (p / self.dt).is_nan() || p / self.dt > Scenario::MAX_STEPS as f64 => {
                    return Err(invalid(
                        f("control.period"),
                        format!(
                            "{} s at dt = {} s is {} steps; at most {} are allowed",
                            num(p),
                            num(self.dt),
                            num((p / self.dt).round()),
                            num(Scenario::MAX_STEPS as f64)
                        ),
                    ))
                }
                Some(p) => whole_steps(p, self.dt).ok_or_else(|| {
                    invalid(
                        f("control.period"),
                        format!("{p} s is not a whole number of dt = {} steps", self.dt),
                    )
                })?,
            };
            period_steps.push(p.max(1));
            if a.agent.input_dim() > 0 {
                a.sensor
                    .observe_set(0.0, a.init.intervals())
                    .map(|_| ())
                    .or_else(|e| match e {
                        // A pipeline has point semantics only; analyses that
                        // need sets say so when they run.
                        SensorError::NoSetSemantics(_) => Ok(()),
                        // A contract still to be learned: checked once it is.
                        SensorError::NotReady(_) => Ok(()),
                        _ if a.sensor.is_exact() => Ok(()),
                        e => Err(e),
                    })
                    .map_err(|e| invalid(f("sensor"), e.to_string()))?;
            }
        }
        let layout = Layout::new(
            self.agents.iter().map(|a| a.id.clone()).collect(),
            self.agents
                .iter()
                .map(|a| a.agent.state_names().to_vec())
                .collect(),
        );
        let mut transitions = Vec::new();
        for (i, a) in self.agents.iter().enumerate() {
            let bind_err =
                |what: String, e: ExprError| invalid(format!("agents[{i}].{what}"), e.to_string());
            let mut bound = Vec::new();
            let all = a.agent.transitions();
            let modes = a.agent.mode_names();
            let names = a.agent.state_names();
            for (j, tr) in all.iter().enumerate() {
                // The path a scenario file spells: the transition's place in
                // its source mode's list, and the reset's state by name.
                let nth = all[..j].iter().filter(|o| o.from == tr.from).count();
                let mode = modes.get(tr.from).map_or("?", String::as_str);
                let at = |what: &str| format!("modes.{mode}.transitions[{nth}].{what}");
                let res = |v: &crate::expr::VarRef| {
                    let param = tr
                        .params
                        .iter()
                        .find(|(n, _)| v.scope.is_none() && *n == v.name);
                    match param {
                        Some((_, c)) => Some(crate::expr::Binding::Const(*c)),
                        None => layout.resolve_local(i, v),
                    }
                };
                let guard = tr
                    .guard
                    .bind(&res)
                    .and_then(Bound::expect_bool)
                    .map_err(|e| bind_err(at("guard"), e))?;
                let mut reset = Vec::new();
                for (s, e) in &tr.reset {
                    let state = names.get(*s).map_or("?", String::as_str);
                    let b = e
                        .bind(&res)
                        .and_then(Bound::expect_num)
                        .map_err(|e| bind_err(at(&format!("reset.{state}")), e))?;
                    reset.push((*s, b));
                }
                let dt = self.dt;
                let res_entry = |v: &crate::expr::VarRef| {
                    if v.scope.is_none() && v.name == "dt" {
                        return Some(crate::expr::Binding::Const(dt));
                    }
                    res(v)
                };
                let entry = tr
                    .entry
                    .as_ref()
                    .map(|e| {
                        e.bind(&res_entry)
                            .and_then(Bound::expect_bool)
                            .map_err(|e| bind_err(at("entry"), e))
                    })
                    .transpose()?;
                bound.push(BoundTransition {
                    from: tr.from,
                    to: tr.to,
                    guard,
                    reset,
                    entry,
                });
            }
            transitions.push(bound);
        }
        let bound_req = self
            .requirement
            .bind(&|v| layout.resolve_global(v))
            .map_err(|e| invalid("requirement", e.to_string()))?;
        Ok(Scenario {
            name: self.name,
            agents: self.agents,
            horizon: self.horizon,
            dt: self.dt,
            integrator: self.integrator,
            requirement: self.requirement,
            seed: self.seed,
            limits: self.limits,
            layout,
            transitions,
            bound_req,
            steps,
            period_steps,
            init_modes,
        })
    }
}

/// `round(a / b)` when `a` is a whole multiple of `b` (to 1e-9 relative)
/// and the quotient fits a `usize` exactly (never a saturated cast).
pub(crate) fn whole_steps(a: f64, b: f64) -> Option<usize> {
    let q = a / b;
    let r = q.round();
    ((q - r).abs() <= 1e-9 * q.abs().max(1.0) && r >= 1.0 && r <= (1u64 << 53) as f64)
        .then_some(r as usize)
}

fn valid_ident(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_')
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
}
