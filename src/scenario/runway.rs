//! The `runway-camera` observer kind: the AutoLand camera pipeline.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde_json::Value;

use super::params::{ObserverContext, Params};
use super::ScenarioError;
use crate::contracts::Observer;
use crate::perception::camera::network::{Engine, KeypointNets};
use crate::perception::camera::{RunwayCamera, RunwayCameraOptions, ESTIMATED};

/// Build the runway camera from its `params`: `engine` (`builtin` or
/// `onnxruntime`), `models` (a directory with the two ONNX files; default the
/// committed ones), `min_confidence`, `min_keypoints`, `min_inliers`, `inlier_px`, `fallback`
/// ({x, y, z, psi, theta}).
pub fn runway_camera(c: &ObserverContext) -> Result<Arc<dyn Observer>, ScenarioError> {
    let p = c.params;
    let picks = picks(c)?;
    let engine = engine(p)?;
    let models = models(p)?;
    let mut o = RunwayCameraOptions::default();
    pipeline_options(p, &mut o)?;
    fallback(p, &mut o)?;
    let nets = load_nets(p, engine, models.as_deref())?;
    Ok(Arc::new(RunwayCamera::new(
        nets,
        c.observed.to_vec(),
        picks,
        o,
    )))
}

/// For every observed state, its place among [`ESTIMATED`], after checking
/// that the agent is an aircraft and the environment ⟨ambient, sun⟩.
fn picks(c: &ObserverContext) -> Result<Vec<usize>, ScenarioError> {
    let p = c.params;
    if c.state_names.len() < 5 || c.state_names[..5] != ESTIMATED {
        return Err(p.sibling_error(
            "kind",
            "runway-camera needs an aircraft agent (states x, y, z, psi, theta, …)",
        ));
    }
    if c.environment.names() != ["ambient", "sun"] {
        return Err(ScenarioError::Invalid {
            field: "environment.params".into(),
            message: format!(
                "runway-camera needs the environment ⟨ambient, sun⟩ in that order, got ⟨{}⟩",
                c.environment.names().join(", ")
            ),
        });
    }
    c.observed
        .iter()
        .map(|&i| {
            ESTIMATED
                .iter()
                .position(|n| *n == c.state_names[i])
                .ok_or_else(|| {
                    p.sibling_error(
                        "observes",
                        format!(
                            "runway-camera estimates x, y, z, psi, theta, not '{}'",
                            c.state_names[i]
                        ),
                    )
                })
        })
        .collect::<Result<_, _>>()
}

/// The `engine` parameter (default `builtin`).
fn engine(p: &Params) -> Result<Engine, ScenarioError> {
    Ok(match p.value("engine") {
        None => Engine::Builtin,
        Some(Value::String(s)) => Engine::parse(s).ok_or_else(|| {
            p.error(
                "engine",
                match s.as_str() {
                    "tract" => "the tract engine was replaced by the built-in one: use \"builtin\" (or \"onnxruntime\")".to_string(),
                    _ => format!("unknown engine '{s}' (builtin, onnxruntime)"),
                },
            )
        })?,
        Some(v) => {
            return Err(p.error(
                "engine",
                format!("must be a string, got {}", super::echo(v)),
            ))
        }
    })
}

/// The `models` parameter: a directory, if given.
fn models(p: &Params) -> Result<Option<PathBuf>, ScenarioError> {
    match p.value("models") {
        None => Ok(None),
        Some(Value::String(s)) => Ok(Some(PathBuf::from(s))),
        Some(v) => Err(p.error(
            "models",
            format!("must be a directory path, got {}", super::echo(v)),
        )),
    }
}

/// The pipeline's thresholds into `o`: `min_confidence`, `min_keypoints`,
/// `min_inliers` and `inlier_px`.
fn pipeline_options(p: &Params, o: &mut RunwayCameraOptions) -> Result<(), ScenarioError> {
    o.min_confidence = p.f64_or("min_confidence", o.min_confidence)?;
    if !(0.0..=1.0).contains(&o.min_confidence) {
        return Err(p.error(
            "min_confidence",
            format!("must be in [0, 1], got {}", o.min_confidence),
        ));
    }
    let mk = p.f64_or("min_keypoints", o.min_keypoints as f64)?;
    if mk.fract() != 0.0 || !(4.0..=14.0).contains(&mk) {
        return Err(p.error(
            "min_keypoints",
            format!("must be a whole number in 4..=14, got {mk}"),
        ));
    }
    o.min_keypoints = mk as usize;
    let mi = p.f64_or("min_inliers", o.min_inliers.max(o.min_keypoints) as f64)?;
    if mi.fract() != 0.0 || !(o.min_keypoints as f64..=14.0).contains(&mi) {
        return Err(p.error(
            "min_inliers",
            format!(
                "must be a whole number in {}..=14 (min_keypoints..=14), got {mi}",
                o.min_keypoints
            ),
        ));
    }
    o.min_inliers = mi as usize;
    o.pnp.inlier_threshold_px = p.f64_or("inlier_px", o.pnp.inlier_threshold_px)?;
    if o.pnp.inlier_threshold_px <= 0.0 {
        return Err(p.error("inlier_px", "must be positive"));
    }
    Ok(())
}

/// The `fallback` estimate ({x, y, z, psi, theta}, each optional) into
/// `o`; its height must be above the ground.
fn fallback(p: &Params, o: &mut RunwayCameraOptions) -> Result<(), ScenarioError> {
    match p.value("fallback") {
        None => {}
        Some(Value::Object(m)) => {
            if let Some(k) = m.keys().find(|k| !ESTIMATED.contains(&k.as_str())) {
                return Err(p.error(
                    "fallback",
                    format!("'{k}' is not one of x, y, z, psi, theta"),
                ));
            }
            for (i, n) in ESTIMATED.iter().enumerate() {
                if let Some(v) = m.get(*n) {
                    o.fallback[i] = v.as_f64().filter(|v| v.is_finite()).ok_or_else(|| {
                        p.error(
                            &format!("fallback.{n}"),
                            format!("must be a number, got {}", super::echo(v)),
                        )
                    })?;
                }
            }
        }
        Some(v) => {
            return Err(p.error(
                "fallback",
                format!("must be {{x, y, z, psi, theta}}, got {}", super::echo(v)),
            ))
        }
    }
    if o.fallback[2] <= 0.0 {
        return Err(p.error(
            "fallback.z",
            format!("must be above the ground, got {}", o.fallback[2]),
        ));
    }
    Ok(())
}

/// The keypoint networks on `engine`, from `models` or the committed ones.
fn load_nets(
    p: &Params,
    engine: Engine,
    models: Option<&Path>,
) -> Result<KeypointNets, ScenarioError> {
    // Engine trouble (no ONNX Runtime) is the engine's; unreadable or wrong files the models'.
    if models.is_some() {
        KeypointNets::load(engine, None).map_err(|e| p.error("engine", e.0))?;
    }
    KeypointNets::load(engine, models)
        .and_then(|n| n.check().map(|_| n))
        .map_err(|e| p.error(if models.is_some() { "models" } else { "engine" }, e.0))
}
