//! Perception contracts with the synthetic observer: conformance on fresh
//! data, convergence as the environment set shrinks towards e_d, sound set
//! semantics, files that round-trip, and AutoLand verified with a learned
//! contract while runs with the real observer stay inside its tubes.

mod common;

use std::path::PathBuf;
use std::sync::Arc;

use common::{points_inside, runs_inside};
use versa::analysis::{verify, Verdict};
use versa::contracts::{
    hoeffding_epsilon, hoeffding_samples, learn, sample, Basis, Contract, Dataset, Environment,
    LearnOptions, ModelSpec, Observer, SampleOptions, Synthetic,
};
use versa::contracts::{ContractSensor, ObserverSensor};
use versa::geom::{mix, rng_for, BoxN, Interval};
use versa::hybrid::simulate_run;
use versa::scenario::{self, Registry};
use versa::sensors::{Sensor, SetSensor};

fn names() -> Vec<String> {
    ["x", "y", "v"].iter().map(|s| s.to_string()).collect()
}

fn region() -> BoxN {
    BoxN::new(
        names(),
        vec![
            Interval::raw(-3000.0, -1000.0),
            Interval::raw(-10.0, 10.0),
            Interval::raw(9.0, 11.0),
        ],
    )
    .unwrap()
}

fn env() -> Environment {
    Environment::new(&[("ambient", 0.2, 1.2), ("sun", -0.1, 0.6)], &[1.0, 0.0]).unwrap()
}

/// Observes x and y; the spread doubles from x = 0 to x = -3000.
fn observer(env: &Environment) -> Synthetic {
    Synthetic::new(vec![0, 1], vec![1.0, 0.2], env.clone())
        .unwrap()
        .with_range(0, 1.0 / 3000.0)
}

fn draw(o: &dyn Observer, env: &Environment, n: usize, seed: u64) -> Dataset {
    let r = region();
    sample(
        o,
        &names(),
        env,
        &SampleOptions {
            n,
            seed,
            region: &r,
            pool: None,
        },
        &|_| {},
    )
    .unwrap()
}

fn opts(pr: f64, eps: Option<f64>) -> LearnOptions {
    LearnOptions {
        pr,
        epsilon: eps,
        delta: 0.01,
        centre: ModelSpec {
            basis: Basis::Linear,
            inputs: Some(vec!["x".into(), "self".into()]),
        },
        radius: ModelSpec {
            basis: Basis::Quadratic,
            inputs: Some(vec!["x".into(), "self".into()]),
        },
    }
}

fn learn_on(within: &Environment, pr: f64, eps: f64, seed: u64) -> (Contract, Synthetic) {
    // The observer's own environment stays the full box: its nominal and failure region are fixed.
    let o = observer(&env());
    let n = hoeffding_samples(eps, 0.01);
    let data = draw(&o, within, n, seed);
    (
        fit("agent", &data, within, &opts(pr, Some(eps)), None).unwrap(),
        o,
    )
}

/// LearnContract over the test region.
fn fit(
    agent: &str,
    data: &Dataset,
    env: &Environment,
    o: &LearnOptions,
    validation: Option<&Dataset>,
) -> Result<Contract, versa::contracts::ContractError> {
    learn(agent, data, region(), env.bounds.clone(), o, validation)
}

#[test]
fn fresh_samples_conform_at_the_promised_rate() {
    let e = env();
    let (c, o) = learn_on(&e, 0.80, 0.02, 1);
    assert_eq!(c.training.samples, hoeffding_samples(0.02, 0.01));
    assert!(c.training.joint >= 0.82, "training {}", c.training.joint);
    // Fresh data: the joint conformance is >= pr up to the test's own Hoeffding margin.
    let n = 4000;
    let fresh = draw(&o, &e, n, 99);
    let k = c.conformance(&fresh).unwrap();
    let margin = hoeffding_epsilon(n, 0.001);
    eprintln!(
        "training {:.4}, fresh {:.4} (margin {margin:.4}), per dim {:?}",
        c.training.joint, k.joint, k.per_dim
    );
    assert!(k.joint >= c.pr - margin, "fresh joint {}", k.joint);
    // Joint, not per dimension: each dimension alone conforms more often.
    assert!(k.per_dim.iter().all(|&p| p > k.joint));
    // The sensor refuses boxes outside the region the contract was learned on.
    let s = ContractSensor::new(Arc::new(c.clone()));
    let mut outside: Vec<Interval> = region().intervals().to_vec();
    outside[0] = Interval::raw(5000.0, 5001.0);
    let err = s.error_set(0.0, &outside).unwrap_err().to_string();
    assert!(err.contains("leaves the contract's region in 'x'"), "{err}");
    assert!(s.observe_set(0.0, &outside).is_err());
    assert!(s.error_set(0.0, region().intervals()).is_ok());
}

#[test]
fn shrinking_the_environment_shrinks_the_radii_and_keeps_the_nominal() {
    let full = env();
    let mut last = f64::INFINITY;
    let mut rng = rng_for(7, 0);
    let xs: Vec<Vec<f64>> = (0..500)
        .map(|_| region().sample_uniform(&mut rng))
        .collect();
    for (k, f) in [1.0, 0.5, 0.2, 0.05].into_iter().enumerate() {
        let e = full.shrunk(f);
        let (c, o) = learn_on(&e, 0.85, 0.02, 10 + k as u64);
        let mean_r: f64 = xs
            .iter()
            .map(|x| c.dims.iter().map(|d| d.radius_at(x)).sum::<f64>())
            .sum::<f64>()
            / xs.len() as f64;
        // ĥ(x, e_d) ∈ M(x): at the nominal environment the contract holds at
        // least as often as promised.
        let at_nominal = xs
            .iter()
            .filter(|x| {
                let mut y = [0.0; 2];
                o.estimate(x, &full.nominal, &mut y).unwrap();
                c.holds(x, &y)
            })
            .count() as f64
            / xs.len() as f64;
        eprintln!("shrink {f}: mean radius sum {mean_r:.4}, conformance at e_d {at_nominal:.3}");
        assert!(mean_r < last, "radii grew: {mean_r} after {last}");
        assert!(at_nominal >= 0.85 - hoeffding_epsilon(xs.len(), 0.001));
        last = mean_r;
    }
}

#[test]
fn the_failure_region_widens_the_contract() {
    let full = env();
    let o = observer(&full);
    let data = draw(&o, &full, 6000, 3);
    let c_all = fit("a", &data, &full, &opts(0.9, None), None).unwrap();
    // Dropping the failure corner (the far 20 % in both parameters) narrows the radii.
    let kept = data.filter_env(|e| !(e[0] <= 0.4 && e[1] >= 0.46));
    assert!(kept.len() < data.len());
    let c_kept = fit("a", &kept, &full, &opts(0.9, None), None).unwrap();
    let x = region().centre();
    for (a, b) in c_all.dims.iter().zip(&c_kept.dims) {
        assert!(b.radius_at(&x) < a.radius_at(&x));
    }
}

#[test]
fn observe_set_encloses_the_contract_at_every_point() {
    let (c, _) = learn_on(&env().shrunk(0.5), 0.85, 0.02, 4);
    let s = ContractSensor::new(Arc::new(c.clone()));
    let mut rng = rng_for(11, 0);
    let r = region();
    for k in 0..200 {
        // A random sub-box of the region, and random points in it.
        let a = r.sample_uniform(&mut rng);
        let b = r.sample_uniform(&mut rng);
        let ivs: Vec<Interval> = a
            .iter()
            .zip(&b)
            .map(|(&p, &q)| Interval::raw(p.min(q), p.max(q)))
            .collect();
        let bx = r.with_intervals(ivs.clone()).unwrap();
        let y = s.observe_set(0.0, &ivs).unwrap();
        let e = s.error_set(0.0, &ivs).unwrap();
        // The deviation the sound method uses: y − x for every state of the
        // box and both edges of its contract interval, in the centred form,
        // which is never wider than Y − X.
        let dev = s.deviation_set(0.0, &ivs).unwrap();
        for d in &c.dims {
            let i = d.index;
            assert!(
                dev[i].width() <= (y[i] - ivs[i]).width() + 1e-9,
                "{}",
                d.var
            );
        }
        let mut prng = rng_for(mix(12, k), 0);
        for _ in 0..20 {
            let x = bx.sample_uniform(&mut prng);
            let mut nominal = vec![0.0; 3];
            s.nominal(0.0, &x, &mut nominal);
            for d in &c.dims {
                let (m, rad) = (d.centre.eval(&x), d.radius_at(&x));
                let i = d.index;
                assert!(
                    y[i].lo <= m - rad && m + rad <= y[i].hi,
                    "{}: {:?}",
                    d.var,
                    y[i]
                );
                assert!(e[i].lo <= -rad && rad <= e[i].hi);
                for edge in [m - rad, m + rad] {
                    assert!(
                        dev[i].contains(edge - x[i]),
                        "{}: {} not in {}",
                        d.var,
                        edge - x[i],
                        dev[i]
                    );
                }
                assert_eq!(nominal[i], m);
            }
            // Unobserved states pass through exactly.
            assert_eq!(nominal[2], x[2]);
            assert_eq!(e[2], Interval::point(0.0));
            // A point observation lies in M(x).
            let mut obs = vec![0.0; 3];
            s.observe(0.0, &x, &mut prng, &mut obs).unwrap();
            let ys: Vec<f64> = c.dims.iter().map(|d| obs[d.index]).collect();
            assert!(c.holds(&x, &ys));
        }
    }
}

#[test]
fn files_round_trip() {
    let e = env();
    let o = observer(&e);
    let data = draw(&o, &e, 500, 8);
    let dir = std::env::temp_dir().join(format!("versa-contract-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("data.csv");
    data.write_csv(&p).unwrap();
    let back = Dataset::read_csv(&p).unwrap();
    assert_eq!(back, data);
    let c = fit("a", &data, &e, &opts(0.8, None), Some(&back)).unwrap();
    let cp = dir.join("contract.json");
    c.save(&cp).unwrap();
    let c2 = Contract::load(&cp).unwrap();
    assert_eq!(c2, c);
    assert_eq!(c2.conformance(&back).unwrap(), c.training);
    // A corrupted file is an error naming the file, not a panic.
    std::fs::write(
        &p,
        "# versa dataset v1\nx.x,x.y,x.v,e.ambient,e.sun,y.x,y.y\n1,2,3\n",
    )
    .unwrap();
    let err = Dataset::read_csv(&p).unwrap_err().to_string();
    assert!(err.contains("line 3: 3 fields, the header has 7"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sample_sizes_follow_proposition_2() {
    // n = ceil(ln(1/δ) / (2ε²)): the paper's DroneRace setting gives 5,757.
    assert_eq!(hoeffding_samples(0.02, 0.01), 5757);
    assert!((hoeffding_epsilon(5757, 0.01) - 0.02).abs() < 1e-4);
    let e = env();
    let o = observer(&e);
    let data = draw(&o, &e, 3000, 2);
    // Too few samples for the requested ε is an error naming the field.
    let err = fit("a", &data, &e, &opts(0.8, Some(0.02)), None)
        .unwrap_err()
        .to_string();
    assert!(err.starts_with("contract.epsilon"), "{err}");
    // The fixed-data variant returns the ε its n implies.
    let c = fit("a", &data, &e, &opts(0.8, None), None).unwrap();
    assert_eq!(c.epsilon, hoeffding_epsilon(3000, 0.01));
    assert!(c.training.joint >= c.pr + c.epsilon);
    // Sampling is deterministic in the seed.
    assert_eq!(draw(&o, &e, 300, 2), draw(&o, &e, 300, 2));
}

#[test]
fn autoland_verified_with_a_learned_contract() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/autoland-contract.json");
    let mut l = scenario::load(&path, &Registry::with_builtins()).unwrap();
    // Loading does not learn: the sensor waits, and an analysis says why.
    assert_eq!(l.contract_to_learn, Some(0));
    let err = verify(&l.scenario, &l.verify).unwrap_err().to_string();
    assert!(err.contains("not learned yet"), "{err}");
    assert!(l.learn_contract(&|_| {}).unwrap().is_some());
    assert_eq!(l.contract_to_learn, None);
    let res = verify(&l.scenario, &l.verify).unwrap();
    assert_eq!(res.verdict, Verdict::Safe);
    let p = l.perception.as_ref().unwrap();
    let sensor = l.scenario.agents()[0].sensor.clone();
    assert_eq!(sensor.kind(), "contract");
    // Runs with the real (synthetic) observer under environments drawn from Ẽ,
    // checked against the very contract the sensor verified with.
    let contract = {
        let learned = p.learn(&l.scenario, &|_| {}).unwrap();
        learned.contract
    };
    assert!(sensor
        .assumption()
        .unwrap()
        .contains(&format!("{:.2} %", 100.0 * contract.training.joint)));
    let runs = 200;
    let mut all = Vec::new();
    let (mut conform, mut observations) = (0usize, 0usize);
    for i in 0..runs {
        let mut rng = rng_for(mix(77, i), 0);
        let e = p.environment.sample(&mut rng);
        let s = l
            .scenario
            .with_sensor(
                0,
                Arc::new(ObserverSensor::new(p.observer.clone(), e.clone())),
            )
            .unwrap();
        let x0 = vec![s.agents()[0].init.sample_uniform(&mut rng)];
        let run = simulate_run(&s, &x0, mix(78, i));
        // Conformance along the run, at every control instant (period 0.1 s = dt).
        for pt in run.traces[0].rows() {
            let x = &pt[1..];
            let mut y = vec![0.0; contract.dims.len()];
            p.observer.estimate(x, &e, &mut y).unwrap();
            conform += contract.holds(x, &y) as usize;
            observations += 1;
        }
        all.push(run);
    }
    let (inside, total) = points_inside(&res, &all, l.scenario.dt());
    let whole = runs_inside(&res, &all, l.scenario.dt());
    let rate = conform as f64 / observations as f64;
    eprintln!(
        "conformance along {runs} runs: {rate:.4} of {observations}; points inside {inside}/{total}; runs inside {whole}/{runs}; violating {}",
        all.iter().filter(|r| !r.satisfied).count()
    );
    // The contract holds along the runs at the promised rate (observations are
    // correlated along a run, so the margin is generous).
    assert!(rate >= contract.pr - 0.03, "conformance along runs {rate}");
    // And the runs stay inside the tubes.
    assert_eq!(whole as u64, runs);
    assert!(all.iter().all(|r| r.satisfied));
}

#[test]
fn a_contract_file_must_match_its_agent() {
    let e = env();
    let o = observer(&e);
    let data = draw(&o, &e, 400, 8);
    let c = fit("other", &data, &e, &opts(0.8, None), None).unwrap();
    let dir = std::env::temp_dir().join(format!("versa-contract-match-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cp = dir.join("c.json");
    c.save(&cp).unwrap();
    // AutoLand's aircraft has 6 states; this contract is over (x, y, v).
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/autoland-contract.json");
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    s["agents"][0]["sensor"] = serde_json::json!({"kind": "contract", "path": cp});
    let err = match scenario::from_str(&s.to_string(), &Registry::with_builtins()) {
        Ok(_) => panic!("a contract over other states was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        err.starts_with("agents[0].sensor.path") && err.contains("this agent's states"),
        "{err}"
    );
    // A tampered file (a variable renamed) does not load.
    let text =
        std::fs::read_to_string(&cp)
            .unwrap()
            .replacen("\"var\": \"y\"", "\"var\": \"q\"", 1);
    std::fs::write(&cp, text).unwrap();
    assert!(Contract::load(&cp).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn calibration_reaches_the_target_on_every_seed() {
    let e = env();
    let o = observer(&e);
    for seed in 0..20 {
        let data = draw(&o, &e, 500 + 37 * seed as usize, 100 + seed);
        let c = fit("a", &data, &e, &opts(0.8, None), None).unwrap();
        let need = ((c.pr + c.epsilon) * data.len() as f64).ceil() as usize;
        let inside = (c.training.joint * data.len() as f64).round() as usize;
        assert!(inside >= need, "seed {seed}: {inside} < {need}");
    }
}

#[test]
fn trajectory_data_come_from_closed_loop_runs() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/autoland-contract.json");
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    s["agents"][0]["sensor"] = serde_json::json!({"kind": "ideal"});
    s["contract"]["distribution"] = serde_json::json!("trajectory");
    s["contract"]["runs"] = serde_json::json!(5);
    s["contract"]["epsilon"] = serde_json::Value::Null;
    s["contract"]["samples"] = serde_json::json!(2000);
    s["contract"].as_object_mut().unwrap().remove("region");
    let l = scenario::from_str(&s.to_string(), &Registry::with_builtins()).unwrap();
    let p = l.perception.as_ref().unwrap();
    let data = p
        .draw(&l.scenario, &p.environment, 2000, 3, &|_| {})
        .unwrap();
    assert_eq!(data.len(), 2000);
    // Every sampled state is a state of one of the five runs (ideal sensor, same seed).
    let ideal = l
        .scenario
        .with_sensor(0, Arc::new(versa::sensors::Ideal))
        .unwrap();
    let runs = versa::analysis::simulate(
        &ideal,
        &versa::analysis::SimulateOptions {
            runs: 5,
            seed: Some(p.setup.as_ref().unwrap().seed),
        },
    );
    let states: Vec<&[f64]> = runs
        .runs
        .iter()
        .flat_map(|r| r.traces[0].rows().map(|q| &q[1..]))
        .collect();
    for i in 0..data.len() {
        assert!(
            states.iter().any(|s| *s == data.x(i)),
            "sample {i} is not on a run"
        );
    }
    // They spread along the approach, not only near its start.
    let xs: Vec<f64> = (0..data.len()).map(|i| data.x(i)[0]).collect();
    let (lo, hi) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    assert!(hi - lo > 1000.0, "x spans only [{lo}, {hi}]");
    // And a contract learns on them over their hull.
    let c = p.learn_on(&data, &data, &p.environment).unwrap();
    assert!(c.region.contains_point(data.x(0)));
}

#[test]
fn closed_loop_data_runs_the_filter_in_the_loop_per_environment() {
    // DroneRace's contract data: 40 observations per closed-loop run with the
    // particle filter in the loop, one environment per run.
    let l = scenario::load(
        &PathBuf::from("scenarios/droneracing.json"),
        &Registry::with_builtins(),
    )
    .unwrap();
    let p = l.perception.clone().unwrap();
    let env = p.environment.clone();
    let d = p.draw(&l.scenario, &env, 100, 5, &|_| {}).unwrap();
    assert_eq!(d.len(), 100);
    let mut envs: Vec<Vec<f64>> = (0..d.len()).map(|i| d.e(i).to_vec()).collect();
    envs.dedup();
    assert_eq!(envs.len(), 3, "40 + 40 + 20 observations from three runs");
    // A run's 40 observations are spread over it: the drone's y climbs
    // along the course from the start to past the last gate.
    let ys: Vec<f64> = (0..40).map(|i| d.x(i)[4]).collect();
    assert!(
        ys.windows(2).filter(|w| w[1] > w[0]).count() >= 35,
        "{ys:?}"
    );
    assert!(ys[39] - ys[0] > 4.0, "{ys:?}");
    // The same seed gives the same data.
    let again = p.draw(&l.scenario, &env, 100, 5, &|_| {}).unwrap();
    assert!((0..100).all(|i| again.y(i) == d.y(i) && again.x(i) == d.x(i)));
}

#[test]
fn samples_in_runs_are_bounded_over_their_runs() {
    // The same samples, once independent and once grouped as 40 runs of 50.
    let e = env();
    let (c, o) = learn_on(&e, 0.80, 0.05, 4);
    let flat = draw(&o, &e, 2000, 9);
    let mut grouped = Dataset::empty(
        flat.state_names.clone(),
        flat.env_names.clone(),
        flat.observed.clone(),
    );
    for i in 0..flat.len() {
        grouped.push_in_run((i / 50) as u64, flat.x(i), flat.e(i), flat.y(i));
    }
    let (a, b) = (
        c.conformance(&flat).unwrap(),
        c.conformance(&grouped).unwrap(),
    );
    assert_eq!((a.samples, a.joint, a.runs), (b.samples, b.joint, None));
    assert_eq!(b.runs, Some(40));
    // Equal runs: the runs' mean is the joint conformance, and the margin is
    // that of 40 samples, not 2000.
    let margin = hoeffding_epsilon(40, a.delta);
    assert!((b.lower_bound - (b.joint - margin)).abs() < 1e-12, "{b:?}");
    assert!(b.lower_bound < a.lower_bound - 0.1);
    assert!(b.basis().contains("40 runs") && a.basis() == "Hoeffding");
    // The runs survive a CSV round trip and filtering by environment.
    let path = std::env::temp_dir().join(format!("versa-runs-{}.csv", std::process::id()));
    grouped.write_csv(&path).unwrap();
    let back = Dataset::read_csv(&path).unwrap();
    assert_eq!(back, grouped);
    let half = grouped.filter_env(|v| v[0] < 0.5);
    assert!(half.in_runs() && (0..half.len()).all(|i| half.run(i).is_some()));
    let _ = std::fs::remove_file(&path);
}
