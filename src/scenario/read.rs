//! Reading a scenario: its JSON text parsed into the file schema and built
//! into a [`Loaded`] scenario, errors cut to a readable length.

use std::path::Path;

use super::build::{build, Loaded};
use super::registry::Registry;
use super::spec::ScenarioFile;
use super::{clip, serde_message, ECHO_CHARS};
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
    let file: ScenarioFile = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
        let path = e.path().to_string();
        tidy(ScenarioError::Invalid {
            field: if path == "." { "(file)".into() } else { path },
            message: serde_message(&e.into_inner()),
        })
    })?;
    // Anything but whitespace after the object (a second scenario pasted
    // below the first, a stray brace) is an error, not silently ignored.
    de.end().map_err(|e| {
        tidy(ScenarioError::Invalid {
            field: "(file)".into(),
            message: format!(
                "unexpected text after the scenario's JSON object at line {} column {} (a file holds one scenario)",
                e.line(),
                e.column()
            ),
        })
    })?;
    build(file, registry, base).map_err(tidy)
}

/// The error with its field path and message cut to a readable length.
fn tidy(e: ScenarioError) -> ScenarioError {
    match e {
        ScenarioError::Invalid { field, message } => ScenarioError::Invalid {
            field: clip(&field, ECHO_CHARS),
            message: clip(&message, 4 * ECHO_CHARS),
        },
    }
}

/// Read, parse and validate a scenario file.
pub fn load(path: &Path, registry: &Registry) -> Result<Loaded, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Invalid {
        field: "(file)".into(),
        message: format!("cannot read {}: {e}", path.display()),
    })?;
    from_str_in(&text, registry, path.parent())
}
