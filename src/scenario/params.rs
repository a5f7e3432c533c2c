//! What a kind's factory gets: the `params` object with checked accessors,
//! and for an observer its context.

use std::cell::RefCell;
use std::sync::Arc;

use serde_json::{Map, Value};

use crate::agents::Agent;
use crate::contracts::{Environment, Observer};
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

    /// An error about `name` beside the `params` object (e.g. the observer's
    /// `observes`), for checks a builder makes on its context.
    pub fn sibling_error(&self, name: &str, message: impl Into<String>) -> ScenarioError {
        let parent = self.path.strip_suffix(".params").unwrap_or(&self.path);
        ScenarioError::Invalid {
            field: format!("{parent}.{name}"),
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
            Some(v) => v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                self.error(name, format!("must be a number, got {}", super::echo(v)))
            }),
        }
    }

    /// A required finite number.
    pub fn f64(&self, name: &str) -> Result<f64, ScenarioError> {
        match self.take(name) {
            None => Err(self.error(name, format!("missing (kind '{}' needs it)", self.kind))),
            Some(_) => self.f64_or(name, f64::NAN),
        }
    }

    /// A boolean, or `default` when absent.
    pub fn bool_or(&self, name: &str, default: bool) -> Result<bool, ScenarioError> {
        match self.take(name) {
            None => Ok(default),
            Some(v) => v.as_bool().ok_or_else(|| {
                self.error(
                    name,
                    format!("must be true or false, got {}", super::echo(v)),
                )
            }),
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
                    "unknown parameter for kind '{}' (it takes: {})",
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

/// What an observer factory gets: its parameters, the observed state
/// indices, the agent's state names and the environment set.
pub struct ObserverContext<'a> {
    /// The observer's `params`.
    pub params: &'a Params<'a>,
    /// Indices of the observed states, in `observes` order.
    pub observed: &'a [usize],
    /// The agent's state names.
    pub state_names: &'a [String],
    /// The environment set.
    pub environment: &'a Environment,
}

/// Builds an observer from its context.
pub type ObserverFactory =
    dyn Fn(&ObserverContext) -> Result<Arc<dyn Observer>, ScenarioError> + Send + Sync;
