//! The lab scene, its renderer and the particle filter.

use std::sync::Arc;

use super::*;
use crate::agents::Course;

fn model() -> Arc<LabModel> {
    Arc::new(default_model(
        LabScene::new(&Course::lab()),
        FilterOptions::default(),
    ))
}

/// The states every 0.05 s of the drone flying the course with ideal perception from X0's centre.
fn reference_states() -> Vec<(f64, Vec<f64>)> {
    let reg = crate::scenario::Registry::with_builtins();
    let l =
        crate::scenario::load(std::path::Path::new("scenarios/droneracing.json"), &reg).unwrap();
    let x0: Vec<Vec<f64>> = l.scenario.init_boxes().iter().map(|b| b.centre()).collect();
    let run = crate::hybrid::simulate_run(&l.scenario, &x0, 0);
    run.traces[0]
        .rows()
        .enumerate()
        .filter(|(i, _)| i % 5 == 0)
        .map(|(_, p)| (p[0], p[1..].to_vec()))
        .collect()
}

/// Position and yaw errors of the filter run along `states` under `e`.
fn track(m: &Arc<LabModel>, states: &[(f64, Vec<f64>)], e: [f64; 2], seed: u64) -> Vec<(f64, f64)> {
    let names: Vec<String> = [
        "x", "vx", "phi", "rho", "y", "vy", "theta", "omega", "z", "vz", "psi", "beta",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let cam = LabCamera::new(m.clone(), &names, &[0, 4, 8, 10]).unwrap();
    use crate::contracts::Observer;
    let mut run = cam.start(&states[0].1, &e, seed).unwrap();
    let mut out = Vec::new();
    let mut y = [0.0; 4];
    for (t, x) in states {
        run.estimate(*t, x, &mut y).unwrap();
        let d = ((y[0] - x[0]).powi(2) + (y[1] - x[4]).powi(2) + (y[2] - x[8]).powi(2)).sqrt();
        out.push((d, (y[3] - x[10]).abs()));
    }
    out
}

/// Median and 90th percentile of the position errors, and the median yaw error.
fn summary(errs: &[(f64, f64)]) -> (f64, f64, f64) {
    let mut d: Vec<f64> = errs.iter().map(|e| e.0).collect();
    let mut a: Vec<f64> = errs.iter().map(|e| e.1).collect();
    d.sort_by(f64::total_cmp);
    a.sort_by(f64::total_cmp);
    let n = d.len();
    (d[n / 2], d[n * 9 / 10], a[n / 2])
}

#[test]
fn the_filter_tracks_the_reference_in_the_nominal_environment() {
    // The first 6 s of the course (through the first gate and into the
    // second segment), 120 filter steps. Measured over the whole course
    // (301 steps, seed 7): median 0.9 cm, p90 2.5 cm, yaw median 0.002 rad.
    let states: Vec<_> = reference_states().into_iter().take(120).collect();
    let (med, p90, yaw) = summary(&track(&model(), &states, [0.0, 0.0], 7));
    assert!(
        med < 0.03 && p90 < 0.06 && yaw < 0.01,
        "median {med} m, p90 {p90} m, yaw {yaw} rad"
    );
}

#[test]
fn heavy_fog_and_darkness_degrade_the_filter() {
    let m = model();
    let states: Vec<_> = reference_states().into_iter().take(120).collect();
    let (nominal, _, _) = summary(&track(&m, &states, [0.0, 0.0], 7));
    for e in [[1.0, 0.0], [0.0, -1.0]] {
        let (med, p90, _) = summary(&track(&m, &states, e, 7));
        assert!(
            med > 5.0 * nominal && p90 > 0.1,
            "{e:?}: median {med} m, p90 {p90} m (nominal median {nominal} m)"
        );
    }
}

#[test]
fn the_filter_is_deterministic_for_a_seed() {
    let m = model();
    let states: Vec<_> = reference_states().into_iter().take(15).collect();
    let a = track(&m, &states, [0.3, -0.2], 11);
    assert_eq!(a, track(&m, &states, [0.3, -0.2], 11));
    assert_ne!(a, track(&m, &states, [0.3, -0.2], 12));
}

#[test]
fn the_filter_recovers_a_displaced_start_in_a_still_view() {
    // The drone hovers at the start; the particles start 8 cm and 0.03 rad
    // off, spread by 6 cm. Corrections against the true view pull them in.
    let opts = FilterOptions {
        prior: [0.06, 0.06, 0.06, 0.03],
        ..FilterOptions::default()
    };
    let m = Arc::new(default_model(LabScene::new(&Course::lab()), opts));
    let truth: Pose = [-0.5, 0.2, -0.3, 0.7];
    let light = LabLighting::default();
    let image = m.observe(&truth, &light, image_seed(&truth, &light));
    let start = [
        truth[0] + 0.08,
        truth[1] - 0.06,
        truth[2] + 0.05,
        truth[3] - 0.03,
    ];
    let mut f = ParticleFilter::new(m.clone(), start, 3);
    let still = Motion {
        forward: 0.0,
        left: 0.0,
        up: 0.0,
        yaw_rate: 0.0,
    };
    let mut est = start;
    for _ in 0..20 {
        f.predict(&still, 0.05);
        est = f.correct(&image);
    }
    let d =
        ((est[0] - truth[0]).powi(2) + (est[1] - truth[1]).powi(2) + (est[2] - truth[2]).powi(2))
            .sqrt();
    let d0 = ((start[0] - truth[0]).powi(2)
        + (start[1] - truth[1]).powi(2)
        + (start[2] - truth[2]).powi(2))
    .sqrt();
    assert!(
        d < 0.025 && (est[3] - truth[3]).abs() < 0.01,
        "estimate {est:?}, truth {truth:?}: {d} m (start {d0} m)"
    );
}

#[test]
fn the_first_gate_is_in_view_at_the_start_and_fog_and_darkness_act() {
    let m = model();
    let r = LabRenderer {
        scene: m.scene(),
        camera: m.camera,
    };
    let pose = drone_pose([-0.84, -0.05, -0.33], 0.61);
    let stats = |e: LabLighting| {
        let img = shrink(&r.render(&pose, &e, None), 1);
        let n = (img.len() / 3) as f64;
        let red = img
            .chunks(3)
            .filter(|p| p[0] > 0.5 && p[1] < 0.3 && p[2] < 0.3)
            .count();
        let mean = img.iter().map(|&v| v as f64).sum::<f64>() / img.len() as f64;
        let fog = e
            .fog()
            .colour
            .map(|c| crate::perception::render::encode(c) as f64 / 255.0);
        let to_fog = img
            .chunks(3)
            .map(|p| (0..3).map(|c| (p[c] as f64 - fog[c]).abs()).sum::<f64>())
            .sum::<f64>()
            / n;
        (red, mean, to_fog)
    };
    let (red, bright, contrast) = stats(LabLighting::default());
    // The red frame of gate 1 stands 1.6 m ahead.
    assert!(red > 200, "{red} red pixels");
    let (_, _, foggy) = stats(LabLighting {
        fog: 1.0,
        ambient: 0.0,
    });
    assert!(
        foggy < 0.5 * contrast,
        "fog: {foggy} vs {contrast} from the fog colour"
    );
    let (_, dark, _) = stats(LabLighting {
        fog: 0.0,
        ambient: -1.0,
    });
    assert!(dark < 0.5 * bright, "dark {dark} vs bright {bright}");
}

#[test]
fn the_room_colours_kept_for_the_particle_views_give_the_same_images() {
    let m = model();
    let r = LabRenderer {
        scene: m.scene(),
        camera: m.camera.scaled(m.options.shrink),
    };
    let nominal = LabLighting::default();
    let fixed = r.room_colours(&nominal);
    // The matte room is fixed; the glossy gates are not part of the room.
    let known = fixed.iter().filter(|c| c.is_some()).count();
    assert!(known > 100, "{known} of {} room colours fixed", fixed.len());
    let mut rng = crate::geom::rng_for(21, 0);
    let mut compared = 0;
    for (_, x) in reference_states().iter().step_by(7) {
        // Around the course, with yaw and position off by up to 0.3 m and 0.5 rad.
        let mut off = |s: f64| s * rand::Rng::random_range(&mut rng, -1.0..1.0);
        let pose = drone_pose(
            [x[0] + off(0.3), x[4] + off(0.3), x[8] + off(0.3)],
            x[10] + off(0.5),
        );
        let direct = r.render(&pose, &nominal, None);
        let kept = r.render_with(&pose, &nominal, None, Some(&fixed));
        assert_eq!(direct.data(), kept.data(), "at {x:?}");
        compared += 1;
    }
    assert!(compared > 20);
    // Under fog every colour depends on the depth: none is fixed.
    let foggy = LabLighting {
        fog: 0.5,
        ambient: 0.0,
    };
    assert!(r.room_colours(&foggy).iter().all(Option::is_none));
}

#[test]
fn a_particle_views_error_is_the_mean_squared_difference_of_its_view_bit_for_bit() {
    let m = model();
    let mut rng = crate::geom::rng_for(4, 0);
    for (_, x) in reference_states().iter().step_by(5) {
        let light = LabLighting {
            fog: rand::Rng::random_range(&mut rng, 0.0..1.0),
            ambient: rand::Rng::random_range(&mut rng, -1.0..0.0),
        };
        let truth = [x[0], x[4], x[8], x[10]];
        let observed = m.observe(&truth, &light, image_seed(&truth, &light));
        let pose = [x[0] + 0.05, x[4] - 0.03, x[8], x[10] + 0.02];
        let direct = super::filter::mse(&m.predict_view(&pose), &observed);
        assert!(direct > 0.0);
        assert_eq!(m.view_error(&pose, &observed).to_bits(), direct.to_bits());
    }
}

#[test]
fn shrinking_is_the_f32_mean_of_each_block_bit_for_bit() {
    use rand::Rng;
    let mut rng = crate::geom::rng_for(8, 0);
    let mut pix = tiny_skia::Pixmap::new(23, 17).expect("an image");
    for b in pix.data_mut() {
        *b = rng.random();
    }
    for k in [1u32, 2, 4, 5, 17, 30] {
        let (w, h) = ((23 / k) as usize, (17 / k) as usize);
        let got = shrink(&pix, k);
        assert_eq!(got.len(), w * h * 3, "k = {k}");
        let scale = 1.0 / (255.0 * (k * k) as f32);
        for y in 0..h {
            for x in 0..w {
                for c in 0..3 {
                    // Summed in f32 in row order, then scaled (k = 1: scaled alone).
                    let mut s = 0.0f32;
                    for dy in 0..k as usize {
                        for dx in 0..k as usize {
                            let i = ((y * k as usize + dy) * 23 + x * k as usize + dx) * 4 + c;
                            s += pix.data()[i] as f32;
                        }
                    }
                    let want = s * scale;
                    assert_eq!(
                        got[(y * w + x) * 3 + c].to_bits(),
                        want.to_bits(),
                        "k {k} ({x}, {y}) {c}"
                    );
                }
            }
        }
    }
}
