//! The DroneRace perception: one camera view, one particle view, and one
//! filter step (predict + render and weigh every particle in parallel +
//! resample) at the default 64 particles and at the count
//! `scenarios/droneracing.json` configures (32).

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use versa::agents::Course;
use versa::perception::lab::{
    default_model, image_seed, FilterOptions, LabLighting, LabScene, Motion, ParticleFilter,
};

fn bench(c: &mut Criterion) {
    let model = Arc::new(default_model(
        LabScene::new(&Course::lab()),
        FilterOptions::default(),
    ));
    let pose = [-0.84, -0.05, -0.33, 0.61];
    let light = LabLighting::default();
    let seed = image_seed(&pose, &light);
    c.bench_function("lab camera view 160x120", |b| {
        b.iter(|| model.observe(&pose, &light, seed))
    });
    c.bench_function("particle view 40x30", |b| {
        b.iter(|| model.predict_view(&pose))
    });
    let image = model.observe(&pose, &light, seed);
    let motion = Motion {
        forward: 0.0,
        left: 0.0,
        up: 0.0,
        yaw_rate: 0.0,
    };
    let mut counts = vec![model.options.particles];
    counts.extend(configured_particles().filter(|n| !counts.contains(n)));
    for particles in counts {
        let options = FilterOptions {
            particles,
            ..FilterOptions::default()
        };
        let model = Arc::new(default_model(LabScene::new(&Course::lab()), options));
        let mut filter = ParticleFilter::new(model.clone(), pose, 1);
        c.bench_function(&format!("filter step ({particles} particles)"), |b| {
            b.iter(|| {
                filter.predict(&motion, 0.05);
                filter.correct(&image)
            })
        });
    }
}

/// The particle count of the DroneRace scenario's lab camera.
fn configured_particles() -> Option<usize> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/droneracing.json");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
    let n = v["agents"][0]["observer"]["params"]["particles"].as_u64()?;
    Some(n as usize)
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
