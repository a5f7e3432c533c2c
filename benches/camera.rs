//! The AutoLand perception pipeline: one render, one pass of each network
//! (built-in engine), one PnP, one whole observation ĥ(x, e), and a batch of 64
//! observations in parallel (rayon) for the throughput the issue asks for
//! (≥ 150 observations/s on 2 cores).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rayon::prelude::*;
use versa::contracts::Observer;
use versa::perception::camera::keypoint::{crop, crop_origin, locator_input};
use versa::perception::camera::network::{Engine, KeypointNets};
use versa::perception::camera::{
    camera_pose, noise_seed, Lighting, PinholeCamera, Renderer, RunwayCamera, Scene,
};

/// A state on the reference approach, 1.8 km before the touchdown point.
const STATE: [f64; 6] = [-2500.0, 2.0, 94.0, 0.01, -0.05, 10.0];
const NOMINAL: [f64; 2] = [1.0, 0.0];

fn camera() -> RunwayCamera {
    let nets = KeypointNets::load(Engine::Builtin, None).expect("committed networks load");
    RunwayCamera::with_defaults(nets)
}

fn bench(c: &mut Criterion) {
    let cam = camera();
    let pix = cam.view(&STATE, &NOMINAL);
    let det = cam.detect(&pix).expect("detection runs");
    let nets = KeypointNets::load(Engine::Builtin, None).unwrap();
    let loc = locator_input(&pix).to_f32();
    let crp = crop(&pix, crop_origin(det.centre.0)).to_f32();
    c.bench_function("render 640x480", |b| b.iter(|| cam.view(&STATE, &NOMINAL)));
    let scene = Scene::default();
    let r = Renderer {
        scene: &scene,
        camera: PinholeCamera::default(),
    };
    let (pose, light, seed) = (
        camera_pose(&STATE),
        Lighting::default(),
        noise_seed(&STATE, &NOMINAL),
    );
    c.bench_function("render 160x120 (the locator's view)", |b| {
        b.iter(|| r.render_scaled(&pose, &light, seed, 4))
    });
    let origin = crop_origin(det.centre.0);
    c.bench_function("render 96x96 (the detector's window)", |b| {
        b.iter(|| r.render_window(&pose, &light, seed, origin, (96, 96)))
    });
    c.bench_function("locator network (builtin)", |b| {
        b.iter(|| nets.locator.run(&loc).unwrap())
    });
    c.bench_function("keypoint network (builtin)", |b| {
        b.iter(|| nets.detector.run(&crp).unwrap())
    });
    c.bench_function("detect (networks + PnP)", |b| {
        b.iter(|| cam.detect(&pix).unwrap())
    });
    c.bench_function("observation (render + networks + PnP)", |b| {
        let mut out = [0.0; 5];
        b.iter(|| cam.estimate(&STATE, &NOMINAL, &mut out).unwrap())
    });
    let batch: Vec<[f64; 6]> = (0..64)
        .map(|i| {
            let mut s = STATE;
            s[0] += 10.0 * i as f64;
            s
        })
        .collect();
    let mut g = c.benchmark_group("throughput");
    g.throughput(Throughput::Elements(batch.len() as u64));
    g.sample_size(10);
    g.bench_function("64 observations, rayon", |b| {
        b.iter(|| {
            batch
                .par_iter()
                .map(|s| {
                    let mut out = [0.0; 5];
                    cam.estimate(s, &NOMINAL, &mut out).unwrap();
                    out[0]
                })
                .sum::<f64>()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
