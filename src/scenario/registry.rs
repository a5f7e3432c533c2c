//! Agent kinds by name: what `"kind": "..."` in a scenario file builds.
//!
//! A user registers a Rust agent under a kind name so scenario files can use
//! it; its numeric parameters arrive through [`Params`], which reports a
//! missing, mistyped or unknown parameter with its field path.

use std::cell::RefCell;
use std::sync::Arc;

use serde_json::{Map, Value};

use crate::agents::{Agent, Aircraft, ArchQuadrotor, Course, GlidePath, Quadrotor, VanDerPol};
use crate::hybrid::ScenarioError;

/// The `params` object of one agent, with checked accessors.
pub struct Params<'a> {
    kind: &'a str,
    map: &'a Map<String, Value>,
    path: String,
    used: RefCell<Vec<String>>,
}

impl<'a> Params<'a> {
    /// Parameters `map` of an agent of `kind` at field path `path` (e.g. `agents[0].params`).
    pub fn new(kind: &'a str, map: &'a Map<String, Value>, path: impl Into<String>) -> Params<'a> {
        Params {
            kind,
            map,
            path: path.into(),
            used: RefCell::new(Vec::new()),
        }
    }

    /// An error about parameter `name`.
    pub fn error(&self, name: &str, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            field: format!("{}.{name}", self.path),
            message: message.into(),
        }
    }

    fn take(&self, name: &str) -> Option<&'a Value> {
        self.used.borrow_mut().push(name.to_string());
        self.map.get(name)
    }

    /// A finite number, or `default` when absent.
    pub fn f64_or(&self, name: &str, default: f64) -> Result<f64, ScenarioError> {
        match self.take(name) {
            None => Ok(default),
            Some(v) => v
                .as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| self.error(name, format!("must be a number, got {v}"))),
        }
    }

    /// A required finite number.
    pub fn f64(&self, name: &str) -> Result<f64, ScenarioError> {
        match self.take(name) {
            None => Err(self.error(
                name,
                format!("missing (agent kind '{}' needs it)", self.kind),
            )),
            Some(_) => self.f64_or(name, f64::NAN),
        }
    }

    /// A boolean, or `default` when absent.
    pub fn bool_or(&self, name: &str, default: bool) -> Result<bool, ScenarioError> {
        match self.take(name) {
            None => Ok(default),
            Some(v) => v
                .as_bool()
                .ok_or_else(|| self.error(name, format!("must be true or false, got {v}"))),
        }
    }

    /// The raw value of a parameter (marks it as used).
    pub fn value(&self, name: &str) -> Option<&'a Value> {
        self.take(name)
    }

    /// Fail on any parameter the builder did not read.
    pub fn finish(&self) -> Result<(), ScenarioError> {
        let used = self.used.borrow();
        match self.map.keys().find(|k| !used.contains(k)) {
            Some(k) => Err(self.error(
                k,
                format!(
                    "unknown parameter for agent kind '{}' (it takes: {})",
                    self.kind,
                    used.join(", ")
                ),
            )),
            None => Ok(()),
        }
    }
}

/// Builds an agent from its parameters.
pub type AgentFactory = dyn Fn(&Params) -> Result<Arc<dyn Agent>, ScenarioError> + Send + Sync;

/// Agent kinds by name.
#[derive(Clone, Default)]
pub struct Registry {
    kinds: Vec<(String, Arc<AgentFactory>)>,
}

impl Registry {
    /// An empty registry (`expr` agents are always available).
    pub fn new() -> Registry {
        Registry::default()
    }

    /// The built-in kinds: `vanderpol` (`mu`, default 1), `aircraft`
    /// (`start_x/y/z`, `slope_deg`, `heading`, `speed`, `period`; defaults the
    /// paper's approach), `quadrotor` (the DroneRace drone on the lab
    /// course: `speed` 0.5 m/s, `period` 0.05 s) and `quadrotor-arch` (`u1`, default 1;
    /// `setpoint_state`, default false).
    pub fn with_builtins() -> Registry {
        let mut r = Registry::new();
        r.register("vanderpol", |p| {
            Ok(Arc::new(VanDerPol::new(p.f64_or("mu", 1.0)?)) as Arc<dyn Agent>)
        });
        r.register("aircraft", |p| {
            let d = GlidePath::default();
            let path = GlidePath {
                start: [
                    p.f64_or("start_x", d.start[0])?,
                    p.f64_or("start_y", d.start[1])?,
                    p.f64_or("start_z", d.start[2])?,
                ],
                slope: p.f64_or("slope_deg", d.slope.to_degrees())?.to_radians(),
                heading: p.f64_or("heading", d.heading)?,
                speed: p.f64_or("speed", d.speed)?,
            };
            let period = p.f64_or("period", 0.1)?;
            if period <= 0.0 {
                return Err(p.error("period", "must be positive"));
            }
            Ok(Arc::new(Aircraft::new(path, period)) as Arc<dyn Agent>)
        });
        r.register("quadrotor", |p| {
            let mut course = Course::lab();
            course.speed = p.f64_or("speed", course.speed)?;
            if course.speed <= 0.0 {
                return Err(p.error("speed", "must be positive"));
            }
            let period = p.f64_or("period", 0.05)?;
            if period <= 0.0 {
                return Err(p.error("period", "must be positive"));
            }
            Ok(Arc::new(Quadrotor::new(course, Some(period))) as Arc<dyn Agent>)
        });
        r.register("quadrotor-arch", |p| {
            let u1 = p.f64_or("u1", 1.0)?;
            let q = if p.bool_or("setpoint_state", false)? {
                ArchQuadrotor::with_setpoint_state()
            } else {
                ArchQuadrotor::new(u1)
            };
            Ok(Arc::new(q) as Arc<dyn Agent>)
        });
        r
    }

    /// Register (or replace) a kind.
    pub fn register(
        &mut self,
        kind: impl Into<String>,
        factory: impl Fn(&Params) -> Result<Arc<dyn Agent>, ScenarioError> + Send + Sync + 'static,
    ) {
        let kind = kind.into();
        self.kinds.retain(|(k, _)| *k != kind);
        self.kinds.push((kind, Arc::new(factory)));
    }

    /// The registered kind names, plus `expr`.
    pub fn kinds(&self) -> Vec<String> {
        let mut k: Vec<String> = self.kinds.iter().map(|(k, _)| k.clone()).collect();
        k.push("expr".into());
        k
    }

    /// The factory of a kind.
    pub fn get(&self, kind: &str) -> Option<&AgentFactory> {
        self.kinds
            .iter()
            .find(|(k, _)| k == kind)
            .map(|(_, f)| f.as_ref())
    }
}
