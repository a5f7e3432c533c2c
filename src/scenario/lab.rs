//! The `lab-camera` observer kind: the DroneRace camera and particle filter.

use std::sync::Arc;

use super::params::ObserverContext;
use super::ScenarioError;
use crate::agents::Course;
use crate::contracts::Observer;
use crate::perception::lab::{default_model, FilterOptions, LabCamera, LabScene};

/// Build the lab camera from its `params`: `particles`, `temperature`,
/// `motion_noise` and `prior` (each `[x, y, z, psi]` standard deviations).
pub fn lab_camera(c: &ObserverContext) -> Result<Arc<dyn Observer>, ScenarioError> {
    let p = c.params;
    if c.environment.names() != ["fog", "ambient"] {
        return Err(ScenarioError::Invalid {
            field: "environment.params".into(),
            message: format!(
                "lab-camera needs the environment ⟨fog, ambient⟩ in that order, got ⟨{}⟩",
                c.environment.names().join(", ")
            ),
        });
    }
    let mut o = FilterOptions::default();
    let n = p.f64_or("particles", o.particles as f64)?;
    if n.fract() != 0.0 || !(1.0..=100_000.0).contains(&n) {
        return Err(p.error(
            "particles",
            format!("must be a whole number in 1..=100000, got {n}"),
        ));
    }
    o.particles = n as usize;
    o.temperature = p.f64_or("temperature", o.temperature)?;
    if o.temperature <= 0.0 {
        return Err(p.error("temperature", "must be positive"));
    }
    for (name, field) in [
        ("motion_noise", &mut o.motion_noise),
        ("prior", &mut o.prior),
    ] {
        let Some(v) = p.value(name) else { continue };
        let arr = v.as_array().filter(|a| a.len() == 4).ok_or_else(|| {
            p.error(
                name,
                format!("must be [x, y, z, psi], got {}", super::echo(v)),
            )
        })?;
        for (k, x) in arr.iter().enumerate() {
            field[k] = x
                .as_f64()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .ok_or_else(|| {
                    p.error(
                        &format!("{name}[{k}]"),
                        format!("must be a non-negative number, got {x}"),
                    )
                })?;
        }
    }
    let model = default_model(LabScene::new(&Course::lab()), o);
    let cam = LabCamera::new(Arc::new(model), c.state_names, c.observed)
        .map_err(|e| p.sibling_error(&e.field, e.message))?;
    Ok(Arc::new(cam))
}
