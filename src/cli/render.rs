//! `versa render`: the AutoLand camera's view of a state under an environment
//! (the DroneRace lab camera's is in `render_lab`).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use tiny_skia::{Color, Paint, PathBuilder, Stroke, Transform};

use crate::hybrid::AgentSpec;
use crate::perception::camera::keypoint::CROP;
use crate::perception::camera::network::{Engine, KeypointNets};
use crate::perception::camera::{
    camera_pose, keypoints, montage, noise_seed, CameraPose, Detection, Lighting, PinholeCamera,
    Renderer, RunwayCamera, Scene,
};
use crate::scenario::Registry;

use super::args::numbers;
use super::common::load;

/// The environment grid of `--grid`: rows of ambient light…
const GRID_AMBIENT: [f64; 3] = [0.2, 0.7, 1.2];
/// …and columns of sun angle.
const GRID_SUN: [f64; 3] = [-0.1, 0.25, 0.6];

/// Render the view from `state` (default: the centre of the first agent's
/// initial box) under `env` (default: nominal) to a PNG.
#[allow(clippy::too_many_arguments)]
pub fn run(
    registry: &Registry,
    scenario: &Path,
    state: Option<String>,
    env: Option<String>,
    out: PathBuf,
    draw_keypoints: bool,
    detect: bool,
    grid: bool,
) -> Result<()> {
    if grid && (env.is_some() || draw_keypoints || detect) {
        bail!("--grid renders its own environments, without keypoints: drop --env, --keypoints and --detect");
    }
    let loaded = load(scenario, registry)?;
    if loaded
        .perception
        .as_ref()
        .is_some_and(|p| p.observer.kind() == "lab-camera")
    {
        if draw_keypoints || detect {
            bail!("--keypoints and --detect are the runway camera's: the lab camera has neither");
        }
        return super::render_lab::run(&loaded, state, env, &out, grid);
    }
    let (x, e) = view_inputs(scenario, &loaded.scenario.agents[0], state, env)?;
    let camera = PinholeCamera::default();
    let scene = Scene::default();
    let pose = camera_pose(&x);
    let light = Lighting::from_env(&e);
    let renderer = Renderer {
        scene: &scene,
        camera,
    };
    if grid {
        return write_grid(&renderer, &pose, &x, &out);
    }
    let mut pix = renderer.render(&pose, &light, noise_seed(&x, &e));
    // What ĥ itself sees and finds at (x, e), drawn on the whole view.
    let detection = if detect {
        Some(detect_view(&x, &e)?)
    } else {
        None
    };
    let shown = if draw_keypoints {
        draw_true_keypoints(&mut pix, &camera, &pose)
    } else {
        0
    };
    let detected = detection.map(|d| draw_detection(&mut pix, &d, &x));
    pix.save_png(&out)
        .with_context(|| format!("cannot write {}", out.display()))?;
    println!(
        "wrote {} ({}×{}, state x={:.1} y={:.1} z={:.1} psi={:.4} theta={:.4}, ambient {}, sun {}{})",
        out.display(),
        camera.width,
        camera.height,
        x[0],
        x[1],
        x[2],
        x[3],
        x[4],
        e[0],
        e[1],
        if draw_keypoints { format!(", {shown} true keypoints drawn") } else { String::new() }
    );
    if let Some(d) = detected {
        println!("{d}");
    }
    Ok(())
}

/// The state (`--state`, default the centre of `agent`'s initial box) and
/// the environment (`--env`, default nominal) to render, after checking that
/// `agent` is an aircraft.
fn view_inputs(
    scenario: &Path,
    agent: &AgentSpec,
    state: Option<String>,
    env: Option<String>,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let names = agent.agent.state_names();
    if names.len() < 5 || names[..5] != ["x", "y", "z", "psi", "theta"] {
        bail!(
            "{}: the camera needs an aircraft agent (states x, y, z, psi, theta, …)",
            scenario.display()
        );
    }
    let x = match state {
        Some(s) => {
            let v = numbers(&s, "state")?;
            if v.len() < 5 {
                bail!("--state: give x,y,z,psi,theta (got {} numbers)", v.len());
            }
            v
        }
        None => agent.init.centre(),
    };
    let e = match env {
        Some(s) => {
            let v = numbers(&s, "env")?;
            if v.len() != 2 {
                bail!("--env: give ambient,sun (got {} numbers)", v.len());
            }
            v
        }
        None => vec![1.0, 0.0],
    };
    if x.iter().chain(&e).any(|v| !v.is_finite()) {
        bail!("--state and --env must be finite");
    }
    Ok((x, e))
}

/// `--grid`: the view from `pose` under every environment of the grid, as
/// one montage at a third of the size, written to `out`.
fn write_grid(r: &Renderer, pose: &CameraPose, x: &[f64], out: &Path) -> Result<()> {
    let mut shots = Vec::new();
    for a in GRID_AMBIENT {
        for s in GRID_SUN {
            let e = [a, s];
            shots.push(r.render(pose, &Lighting::from_env(&e), noise_seed(x, &e)));
        }
    }
    let m = montage(&shots, GRID_SUN.len(), 3).context("montage")?;
    m.save_png(out)
        .with_context(|| format!("cannot write {}", out.display()))?;
    println!(
        "wrote {} (rows: ambient {:?}; columns: sun {:?}; each view at a third of its size)",
        out.display(),
        GRID_AMBIENT,
        GRID_SUN
    );
    Ok(())
}

/// Circle the runway's true keypoints that `camera` at `pose` sees in
/// `pix` (red); returns how many were drawn.
fn draw_true_keypoints(
    pix: &mut tiny_skia::Pixmap,
    camera: &PinholeCamera,
    pose: &CameraPose,
) -> usize {
    let mut shown = 0;
    let mut paint = Paint::default();
    paint.set_color(Color::from_rgba8(230, 40, 40, 255));
    paint.anti_alias = true;
    let stroke = Stroke {
        width: 1.5,
        ..Stroke::default()
    };
    for k in keypoints() {
        if let Some(p) = camera
            .project(pose, &k.position)
            .filter(|p| camera.in_image(p))
        {
            let mut pb = PathBuilder::new();
            pb.push_circle(p.x as f32, p.y as f32, 4.0);
            if let Some(path) = pb.finish() {
                pix.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
                shown += 1;
            }
        }
    }
    shown
}

/// Run the runway camera at state `x` under `e` (it renders the views its
/// networks see): the committed networks on the built-in engine with the default settings
/// (not the scenario's observer parameters).
fn detect_view(x: &[f64], e: &[f64]) -> Result<Detection> {
    let nets = KeypointNets::load(Engine::Builtin, None).map_err(|e| anyhow::anyhow!(e.0))?;
    let cam = RunwayCamera::with_defaults(nets);
    cam.observe(x, e).map_err(|e| anyhow::anyhow!(e.0))
}

/// Draw what the pipeline found (crop: yellow; RANSAC inliers: green; other
/// confident keypoints: orange) and describe the estimate against the true state `x`.
fn draw_detection(pix: &mut tiny_skia::Pixmap, det: &Detection, x: &[f64]) -> String {
    let stroke = Stroke {
        width: 1.5,
        ..Stroke::default()
    };
    let mut paint = Paint {
        anti_alias: true,
        ..Paint::default()
    };
    paint.set_color(Color::from_rgba8(240, 220, 40, 255));
    let side = CROP as f32;
    if let Some(r) =
        tiny_skia::Rect::from_xywh(det.origin.0 as f32, det.origin.1 as f32, side, side)
    {
        pix.stroke_path(
            &PathBuilder::from_rect(r),
            &paint,
            &stroke,
            Transform::identity(),
            None,
        );
    }
    for &k in &det.used {
        let (p, _) = det.keypoints[k];
        let c = if det.inliers.contains(&k) {
            (40, 220, 60)
        } else {
            (250, 140, 20)
        };
        paint.set_color(Color::from_rgba8(c.0, c.1, c.2, 255));
        let mut pb = PathBuilder::new();
        let (u, v) = (p.x as f32, p.y as f32);
        pb.move_to(u - 3.0, v);
        pb.line_to(u + 3.0, v);
        pb.move_to(u, v - 3.0);
        pb.line_to(u, v + 3.0);
        if let Some(path) = pb.finish() {
            pix.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
        }
    }
    let est = det.estimate;
    let mut s = format!(
        "detected: {} confident keypoints, {} inliers; estimate x={:.1} y={:.1} z={:.1} psi={:.4} theta={:.4} (error {:+.1}, {:+.1}, {:+.1}, {:+.4}, {:+.4})",
        det.used.len(),
        det.inliers.len(),
        est[0], est[1], est[2], est[3], est[4],
        est[0] - x[0], est[1] - x[1], est[2] - x[2], est[3] - x[3], est[4] - x[4]
    );
    if let Some(why) = &det.fallback {
        s.push_str(&format!("; fallback returned ({why})"));
    }
    s
}
