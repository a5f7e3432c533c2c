//! The API a new user reaches for, tried as one would: a braking car
//! written as an expression agent, a requirement in one line, `?` on the
//! agent's errors, the guarantee printed, the result file read back.

mod common;

use std::sync::Arc;

use common::spec;
use versa::agents::{mode_index, ExprAgent, ExprAgentSpec, ExprModeSpec};
use versa::analysis::{verify, Verdict, VerifyOptions};
use versa::geom::BoxN;
use versa::hybrid::{Scenario, ScenarioError};
use versa::reach::Requirement;
use versa::report::{Report, ReportError};

/// `x' = v, v' = -b`: a car braking from 10 m/s.
fn car() -> ExprAgentSpec {
    ExprAgentSpec {
        states: vec!["x".into(), "v".into()],
        params: vec![("b".into(), 5.0)],
        modes: vec![ExprModeSpec {
            name: "brake".into(),
            flow: vec![("x".into(), "v".into()), ("v".into(), "-b".into())],
            ..Default::default()
        }],
        ..Default::default()
    }
}

fn braking(limit: f64) -> Result<Scenario, ScenarioError> {
    let agent = ExprAgent::new(&car())?;
    mode_index(&agent, "brake")?;
    let init = BoxN::from_bounds(&[("x", 0.0, 0.5), ("v", 9.5, 10.0)])?;
    Scenario::builder("braking")
        .agent(spec("car", Arc::new(agent), "brake", init))
        .horizon(2.0)
        .dt(0.01)
        .requirement(Requirement::always(&format!("car.x < {limit}"))?)
        .build()
}

#[test]
fn a_braking_car_is_verified_and_its_result_read_back() {
    // x(2) = x0 + 2 v0 - 10 ≤ 10.5 < 12: safe; with a limit of 9 the
    // fastest car (x(2) ≥ 9.5 from x0 = 0, v0 = 9.75) crosses it.
    let safe = verify(&braking(12.0).unwrap(), &VerifyOptions::default()).unwrap();
    assert_eq!(safe.verdict, Verdict::Safe);
    // Bounds by name: they hold the analytic solution x0 + v0 t − 2.5 t²
    // (increasing in x0 and v0) at both ends of every span, and stay below 12.
    let bounds = safe.bounds("car.x").unwrap();
    assert_eq!(bounds.first().unwrap().t[0], 0.0);
    assert!((bounds.last().unwrap().t[1] - 2.0).abs() < 1e-9);
    let x = |x0: f64, v0: f64, t: f64| x0 + v0 * t - 2.5 * t * t;
    for b in &bounds {
        for t in b.t {
            assert!(
                b.lo <= x(0.0, 9.5, t) + 1e-9 && x(0.5, 10.0, t) <= b.hi + 1e-9,
                "{b:?}"
            );
        }
        assert!(b.hi < 12.0, "{b:?}");
    }
    assert!(bounds.windows(2).all(|w| w[0].t[0] < w[1].t[0]));
    let e = safe.bounds("car.y").unwrap_err().to_string();
    assert!(e.contains("no state 'y' (states: x, v)"), "{e}");
    let e = safe.bounds("bus.x").unwrap_err().to_string();
    assert!(e.contains("no agent 'bus' (agents: car)"), "{e}");
    let line = safe.guarantee.to_string();
    assert!(line.starts_with("probabilistic (dryvr): "), "{line}");
    let unsafe_ = verify(&braking(9.0).unwrap(), &VerifyOptions::default()).unwrap();
    assert_eq!(unsafe_.verdict, Verdict::Unsafe);
    assert!(unsafe_.guarantee.to_string().starts_with("sound: "));

    // The report written and read back as untrusted input.
    let scn = braking(12.0).unwrap();
    let report = Report::from_verify(&scn, safe, &[]);
    let dir = std::env::temp_dir().join(format!("versa-user-api-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("result.json");
    versa::report::json::write_file(&path, &report).unwrap();
    let back = Report::read(&path).unwrap();
    assert_eq!(back.verdict, Verdict::Safe);
    assert_eq!(back.guarantee, report.guarantee);
    match Report::read(&dir.join("missing.json")) {
        Err(ReportError::Io { path, .. }) => assert!(path.ends_with("missing.json"), "{path}"),
        other => panic!("expected an I/O error, got {other:?}"),
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn agent_errors_convert_to_scenario_errors_naming_the_field() {
    let mut bad = car();
    bad.modes[0].flow[0].1 = "v +".into();
    let e: ScenarioError = ExprAgent::new(&bad).unwrap_err().into();
    let ScenarioError::Invalid { field, .. } = &e else {
        panic!("{e}")
    };
    assert!(field.contains("brake"), "{e}");
    let agent = ExprAgent::new(&car()).unwrap();
    let e: ScenarioError = mode_index(&agent, "coast").unwrap_err().into();
    assert!(
        e.to_string().starts_with("agent: unknown mode 'coast'"),
        "{e}"
    );
    // A requirement that does not parse says where.
    let e = Requirement::always("car.x <").unwrap_err();
    assert!(!e.to_string().is_empty());
    let two = Requirement::always("car.x < 12")
        .unwrap()
        .and(Requirement::never("car.v < -1").unwrap());
    assert_eq!(two.items.len(), 2);
}

/// In a time-abstract tree (the bouncing ball: its trajectories may run up
/// to a node's lag behind the tubes' time stamps) `bounds` still holds
/// every simulated state at its time.
#[test]
fn bounds_hold_every_simulated_state_of_a_time_abstract_tree() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/bouncing-ball.json");
    let loaded = versa::scenario::load(&path, &versa::scenario::Registry::default()).unwrap();
    let scn = &loaded.scenario;
    let res = verify(
        scn,
        &VerifyOptions {
            max_refinements: 0,
            ..VerifyOptions::default()
        },
    )
    .unwrap();
    let lag = (res.partitions.iter().filter_map(|p| p.tree.as_ref()))
        .flat_map(|t| &t.nodes)
        .map(|n| n.lag)
        .fold(0.0, f64::max);
    assert!(lag > 0.0, "the case needs a time-abstract tree");
    let id = &scn.agents()[0].id;
    let names = scn.agents()[0].init.names().to_vec();
    let sims = versa::analysis::simulate(
        scn,
        &versa::analysis::SimulateOptions {
            runs: 40,
            seed: Some(7),
        },
    );
    for (j, state) in names.iter().enumerate() {
        let bounds = res.bounds(&format!("{id}.{state}")).unwrap();
        for run in &sims.runs {
            for row in run.traces[0].rows() {
                let (t, v) = (row[0], row[1 + j]);
                let tol = 1e-9 * (1.0 + v.abs());
                let held = bounds
                    .iter()
                    .filter(|b| b.t[0] - 1e-9 <= t && t <= b.t[1] + 1e-9)
                    .any(|b| b.lo - tol <= v && v <= b.hi + tol);
                assert!(held, "{state} = {v} at t = {t} is outside the bounds");
            }
        }
    }
}

/// `y = x + offset`: a biased sensor a program registers as a JSON kind.
struct Bias {
    offset: f64,
}

impl versa::sensors::Sensor for Bias {
    fn kind(&self) -> &str {
        "bias"
    }
    fn observe(
        &self,
        _t: f64,
        x: &[f64],
        _rng: &mut versa::geom::Rng,
        y: &mut [f64],
    ) -> Result<(), versa::sensors::SensorError> {
        for (y, x) in y.iter_mut().zip(x) {
            *y = x + self.offset;
        }
        Ok(())
    }
    fn as_set(&self) -> Option<&dyn versa::sensors::SetSensor> {
        Some(self)
    }
}

impl versa::sensors::SetSensor for Bias {
    fn observe_set(
        &self,
        _t: f64,
        x: &[versa::geom::Interval],
    ) -> Result<Vec<versa::geom::Interval>, versa::sensors::SensorError> {
        let e = versa::geom::Interval::point(self.offset);
        Ok(x.iter().map(|&x| x + e).collect())
    }
    fn error_set(
        &self,
        _t: f64,
        x: &[versa::geom::Interval],
    ) -> Result<Vec<versa::geom::Interval>, versa::sensors::SensorError> {
        Ok(vec![versa::geom::Interval::point(self.offset); x.len()])
    }
}

/// A tracker `x' = u`, `u = -x̂` every 0.1 s, with the sensor `sensor` (JSON).
fn tracker(sensor: &str) -> String {
    format!(
        r#"{{"name": "tracker", "horizon": 2, "dt": 0.01,
  "agents": [{{"id": "p", "kind": "expr", "states": ["x"],
    "modes": {{"track": {{"flow": {{"x": "u"}}}}}},
    "control": {{"period": 0.1, "inputs": {{"u": "-x"}}}},
    "init": {{"x": [0.9, 1.0]}}, "sensor": {sensor}}}],
  "requirement": {{"always": "abs(p.x) < 1.5"}}}}"#
    )
}

/// A sensor kind registered by a program: a JSON scenario names it, its
/// parameters arrive checked and named, the unknown-kind error lists it,
/// and the built-in kinds are in `Registry::default()` beside it.
#[test]
fn a_registered_sensor_kind_is_used_from_json() {
    use versa::scenario::{from_str, Registry};
    let mut registry = Registry::default();
    let kinds = registry.sensor_kinds();
    for k in ["ideal", "noisy", "contract", "observer"] {
        assert!(kinds.contains(&k.to_string()), "{kinds:?}");
    }
    assert!(registry.kinds().contains(&"vanderpol".to_string()));
    registry.register_sensor("bias", |c| {
        let offset = c.params.f64("offset")?;
        Ok(Arc::new(Bias { offset }) as Arc<dyn versa::sensors::Sensor>)
    });
    let loaded = from_str(
        &tracker(r#"{"kind": "bias", "params": {"offset": 0.05}}"#),
        &registry,
    )
    .unwrap();
    assert_eq!(loaded.scenario.agents()[0].sensor.kind(), "bias");
    // Each 0.1 s period x + offset shrinks by 0.9 (u = -(x + offset) held):
    // x(2) = -0.05 + (x0 + 0.05) 0.9^20, in [0.0655, 0.0777]; the reach
    // uses the sensor's sets.
    let res = verify(&loaded.scenario, &loaded.verify).unwrap();
    assert_eq!(res.verdict, Verdict::Safe, "{:?}", res.partitions[0].reason);
    let bounds = res.bounds("p.x").unwrap();
    let last = bounds.last().unwrap();
    assert!(
        last.lo <= 0.0655 && 0.0777 <= last.hi && last.hi < 0.3,
        "{last:?}"
    );

    let err = |sensor: &str| match from_str(&tracker(sensor), &registry) {
        Ok(_) => panic!("{sensor} loaded"),
        Err(e) => e.to_string(),
    };
    assert_eq!(
        err(r#"{"kind": "bias"}"#),
        "agents[0].sensor.params.offset: missing (kind 'bias' needs it)"
    );
    let e = err(r#"{"kind": "bias", "params": {"offset": 0.05, "gain": 2}}"#);
    assert!(
        e.starts_with("agents[0].sensor.params.gain: unknown parameter for kind 'bias'"),
        "{e}"
    );
    assert_eq!(
        err(r#"{"kind": "bias", "width": 0.1, "params": {"offset": 0.05}}"#),
        "agents[0].sensor.width: a 'bias' sensor does not take 'width'"
    );
    assert_eq!(
        err(r#"{"kind": "ideal", "params": {"offset": 0.05}}"#),
        "agents[0].sensor.params: the ideal sensor takes no settings"
    );
    assert_eq!(
        err(r#"{"kind": "camera"}"#),
        "agents[0].sensor.kind: unknown sensor kind 'camera' (known: ideal, noisy, contract, observer, bias)"
    );
}

/// A built scenario is changed only through checked copies: each error
/// names the field, the original stays as it was, and `to_builder` rebuilds
/// with everything carried over.
#[test]
fn a_built_scenario_changes_only_through_checked_copies() {
    use versa::hybrid::Limits;
    use versa::reach::Integrator;
    let scn = braking(12.0).unwrap();
    let e = scn
        .with_sensor(3, Arc::new(versa::sensors::Ideal))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("agents[3]") && e.contains("has 1"), "{e}");
    let e = scn
        .with_integrator(Integrator::Rk4 { substeps: 0 })
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("integrator.substeps"), "{e}");
    let e = scn
        .with_limits(Limits {
            max_nodes: 0,
            ..*scn.limits()
        })
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("limits.max_nodes"), "{e}");
    let rk4 = scn
        .with_integrator(Integrator::Rk4 { substeps: 4 })
        .unwrap();
    assert_eq!(rk4.integrator(), Integrator::Rk4 { substeps: 4 });
    assert_ne!(scn.integrator(), rk4.integrator());
    assert_eq!(scn.with_seed(9).seed(), 9);
    // Half the horizon through the builder: half the grid steps, the
    // requirement and agents carried over, the same verdict.
    let short = scn.to_builder().horizon(1.0).build().unwrap();
    assert_eq!(scn.steps(), 200);
    assert_eq!(short.steps(), 100);
    assert_eq!(short.requirement(), scn.requirement());
    assert_eq!(short.agents().len(), 1);
    let res = verify(&short, &VerifyOptions::default()).unwrap();
    assert_eq!(res.verdict, Verdict::Safe);
    let e = scn.to_builder().dt(-1.0).build().err().unwrap().to_string();
    assert!(e.contains("dt"), "{e}");
}

/// A kind asks for the learned contract through its context; only then does
/// learning replace its sensor (a program's own `contract` kind is kept).
#[test]
fn only_a_kind_that_asks_for_the_learned_contract_waits_for_it() {
    use versa::scenario::{from_str, Registry};
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/autoland-contract.json"),
    )
    .unwrap();
    let mut file: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut registry = Registry::default();
    // The program's own `contract`: the ideal sensor, no learning.
    registry.register_perception_sensor("contract", |_| {
        Ok(Arc::new(versa::sensors::Ideal) as Arc<dyn versa::sensors::Sensor>)
    });
    registry.register_perception_sensor("learned", |c| c.learned_contract());
    let own = from_str(&file.to_string(), &registry).unwrap();
    assert_eq!(own.contract_to_learn, None);
    assert_eq!(own.scenario.agents()[0].sensor.kind(), "ideal");
    file["agents"][0]["sensor"]["kind"] = "learned".into();
    let waits = from_str(&file.to_string(), &registry).unwrap();
    assert_eq!(waits.contract_to_learn, Some(0));
    let e = verify(&waits.scenario, &waits.verify)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("not learned yet"), "{e}");
    // Without the contract settings the kind's request is refused, naming them.
    file.as_object_mut().unwrap().remove("contract");
    let e = from_str(&file.to_string(), &registry)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.starts_with("contract: the 'learned' sensor of agent 'plane' learns a contract"),
        "{e}"
    );
}
