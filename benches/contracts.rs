//! LearnContract on 40,000 samples (the paper's AutoLand data size), and
//! drawing those samples from the synthetic observer.

use criterion::{criterion_group, criterion_main, Criterion};
use versa::contracts::{
    learn, sample, Basis, Environment, LearnOptions, ModelSpec, SampleOptions, Synthetic,
};
use versa::geom::{BoxN, Interval};

const N: usize = 40_000;

fn setup() -> (Vec<String>, BoxN, Environment, Synthetic) {
    let names: Vec<String> = ["x", "y", "z", "psi", "theta", "v"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let region = BoxN::new(
        names.clone(),
        [
            (-3025.0, -1780.0),
            (-10.0, 10.0),
            (50.0, 145.0),
            (-0.02, 0.02),
            (-0.08, -0.02),
            (9.9, 10.1),
        ]
        .iter()
        .map(|&(l, h)| Interval::raw(l, h))
        .collect(),
    )
    .unwrap();
    let env = Environment::new(&[("ambient", 0.2, 1.2), ("sun", -0.1, 0.6)], &[1.0, 0.0]).unwrap();
    let obs = Synthetic::new(
        vec![0, 1, 2, 3, 4],
        vec![0.3, 0.08, 0.08, 0.0002, 0.0001],
        env.clone(),
    )
    .unwrap()
    .with_range(0, 1.0 / 3000.0);
    (names, region, env, obs)
}

fn bench(c: &mut Criterion) {
    let (names, region, env, obs) = setup();
    let opts = SampleOptions {
        n: N,
        seed: 1,
        region: &region,
        pool: None,
    };
    let data = sample(&obs, &names, &env, &opts, &|_| {}).unwrap();
    let learn_opts = LearnOptions {
        pr: 0.85,
        epsilon: Some(0.01),
        delta: 0.01,
        centre: ModelSpec {
            basis: Basis::Linear,
            inputs: Some(vec!["x".into(), "self".into()]),
        },
        radius: ModelSpec {
            basis: Basis::Quadratic,
            inputs: Some(vec!["x".into(), "self".into()]),
        },
    };
    let mut g = c.benchmark_group("contract");
    g.sample_size(10);
    g.bench_function("learn_40k_5dims", |b| {
        b.iter(|| {
            learn(
                "plane",
                &data,
                region.clone(),
                env.bounds.clone(),
                &learn_opts,
                None,
            )
            .unwrap()
        })
    });
    g.bench_function("sample_40k_synthetic", |b| {
        b.iter(|| sample(&obs, &names, &env, &opts, &|_| {}).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
