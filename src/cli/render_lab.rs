//! `versa render` for the DroneRace lab camera: the drone's view under fog and ambient light.

use std::path::Path;

use anyhow::{bail, Context, Result};

use crate::perception::lab::{
    drone_camera, drone_pose, image_seed, LabLighting, LabRenderer, LabScene,
};
use crate::perception::render::montage;
use crate::scenario::Loaded;

use super::args::numbers;

/// The environment grid of `--grid`: rows of ambient light…
const GRID_AMBIENT: [f64; 3] = [0.0, -0.5, -1.0];
/// …and columns of fog.
const GRID_FOG: [f64; 3] = [0.0, 0.5, 1.0];

/// Render the drone's view from `state` (`x,y,z,psi`; default the initial
/// box's centre) under `env` (`fog,ambient`; default nominal) to a PNG.
pub fn run(
    loaded: &Loaded,
    state: Option<String>,
    env: Option<String>,
    out: &Path,
    grid: bool,
) -> Result<()> {
    if grid && env.is_some() {
        bail!("--grid renders its own environments: drop --env");
    }
    let agent = &loaded.scenario.agents[0];
    let names = agent.agent.state_names();
    let pose = match state {
        Some(s) => {
            let v = numbers(&s, "state")?;
            if v.len() != 4 {
                bail!("--state: give x,y,z,psi (got {} numbers)", v.len());
            }
            [v[0], v[1], v[2], v[3]]
        }
        None => {
            let c = agent.init.centre();
            let at = |n: &str| {
                names
                    .iter()
                    .position(|s| s == n)
                    .map(|i| c[i])
                    .with_context(|| format!("the agent has no state '{n}'"))
            };
            [at("x")?, at("y")?, at("z")?, at("psi")?]
        }
    };
    let e = match env {
        Some(s) => {
            let v = numbers(&s, "env")?;
            if v.len() != 2 {
                bail!("--env: give fog,ambient (got {} numbers)", v.len());
            }
            v
        }
        None => vec![0.0, 0.0],
    };
    if pose.iter().chain(&e).any(|v| !v.is_finite()) {
        bail!("--state and --env must be finite");
    }
    let scene = LabScene::new(&crate::agents::Course::lab());
    let r = LabRenderer {
        scene: &scene,
        camera: drone_camera(),
    };
    let view = drone_pose([pose[0], pose[1], pose[2]], pose[3]);
    let shot = |fog: f64, ambient: f64| {
        let l = LabLighting { fog, ambient };
        r.render(&view, &l, Some(image_seed(&pose, &l)))
    };
    if grid {
        let mut shots = Vec::new();
        for a in GRID_AMBIENT {
            for f in GRID_FOG {
                shots.push(shot(f, a));
            }
        }
        let m = montage(&shots, GRID_FOG.len(), 1).context("montage")?;
        m.save_png(out)
            .with_context(|| format!("cannot write {}", out.display()))?;
        println!(
            "wrote {} (rows: ambient {:?}; columns: fog {:?}; each view {}×{} px)",
            out.display(),
            GRID_AMBIENT,
            GRID_FOG,
            r.camera.width,
            r.camera.height
        );
        return Ok(());
    }
    shot(e[0], e[1])
        .save_png(out)
        .with_context(|| format!("cannot write {}", out.display()))?;
    println!(
        "wrote {} ({}×{}, x={:.2} y={:.2} z={:.2} psi={:.3}, fog {}, ambient {})",
        out.display(),
        r.camera.width,
        r.camera.height,
        pose[0],
        pose[1],
        pose[2],
        pose[3],
        e[0],
        e[1]
    );
    Ok(())
}
