//! Scenario files: the JSON schema (serde, unknown keys rejected), its
//! validation into a [`Scenario`](crate::hybrid::Scenario) with the analyses'
//! settings, and the registry of agent kinds. Every error names the field
//! it is about (`agents[0].init.x: ...`). The format is documented in
//! `docs/scenario-format.md`.

mod build;
mod lab;
mod perception;
mod registry;
mod runway;
pub mod spec;

pub use build::{method, Loaded};
pub use perception::{ContractSetup, Learned, Perception};
pub use registry::{AgentFactory, ObserverContext, ObserverFactory, Params, Registry};

use std::path::Path;

use crate::hybrid::ScenarioError;

/// Parse and validate scenario JSON text with the agent kinds of `registry`
/// (relative file paths in it resolve against the working directory).
pub fn from_str(text: &str, registry: &Registry) -> Result<Loaded, ScenarioError> {
    from_str_in(text, registry, None)
}

/// As [`from_str`], with relative paths resolved against `base`.
pub fn from_str_in(
    text: &str,
    registry: &Registry,
    base: Option<&Path>,
) -> Result<Loaded, ScenarioError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    let file: spec::ScenarioFile = serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        ScenarioError::Invalid {
            field: if path == "." { "(file)".into() } else { path },
            message: e.into_inner().to_string(),
        }
    })?;
    build::build(file, registry, base)
}

/// Read, parse and validate a scenario file.
pub fn load(path: &Path, registry: &Registry) -> Result<Loaded, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Invalid {
        field: "(file)".into(),
        message: format!("cannot read {}: {e}", path.display()),
    })?;
    from_str_in(&text, registry, path.parent())
}
