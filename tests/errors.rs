//! Bad input is a clear error naming the field, never a panic.

mod common;

use std::sync::Arc;

use common::{bouncing_ball_spec, spec, spec_with};
use versa::agents::{
    ExprAgent, ExprAgentSpec, ExprControlSpec, ExprModeSpec, ExprTransitionSpec, VanDerPol,
};
use versa::expr::Expr;
use versa::geom::{BoxN, Interval, Rng};
use versa::hybrid::{Scenario, ScenarioBuilder};
use versa::reach::{Requirement, RequirementItem, TimedBox};
use versa::sensors::{NoisyBox, Sensor, SensorError};

fn vdp_box() -> BoxN {
    BoxN::from_bounds(&[("x", 1.0, 1.1), ("y", 2.0, 2.1)]).unwrap()
}

fn base() -> ScenarioBuilder {
    Scenario::builder("t")
        .agent(spec(
            "osc",
            Arc::new(VanDerPol::new(1.0)),
            "default",
            vdp_box(),
        ))
        .horizon(1.0)
        .dt(0.01)
}

fn err(b: ScenarioBuilder) -> String {
    match b.build() {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

fn always(src: &str) -> Requirement {
    Requirement {
        items: vec![RequirementItem::Always(Expr::parse(src).unwrap())],
    }
}

#[test]
fn bad_boxes() {
    assert!(BoxN::from_bounds(&[("x", 2.0, 1.0)])
        .unwrap_err()
        .to_string()
        .contains("greater"));
    assert!(BoxN::from_bounds(&[("x", f64::NAN, 1.0)])
        .unwrap_err()
        .to_string()
        .contains("NaN"));
    assert!(BoxN::from_bounds(&[("x", 0.0, 1.0), ("x", 0.0, 1.0)]).is_err());
    assert!(Interval::new(1.0, 0.0).is_err());
}

#[test]
fn bad_grid() {
    assert!(err(base().horizon(-1.0)).starts_with("horizon:"));
    assert!(err(base().horizon(f64::NAN)).starts_with("horizon:"));
    assert!(err(base().dt(0.0)).starts_with("dt:"));
    let e = err(base().horizon(1.005).dt(0.01));
    assert!(
        e.starts_with("horizon:") && e.contains("whole number"),
        "{e}"
    );
    assert!(err(Scenario::builder("empty").horizon(1.0)).starts_with("agents:"));
}

#[test]
fn step_counts_are_bounded_before_anything_is_allocated() {
    let e = err(base().horizon(1e9).dt(1.0));
    assert!(
        e.starts_with("horizon: 1e9 s at dt = 1 s is 1e9 steps; at most 1e6 steps are allowed"),
        "{e}"
    );
    assert!(e.contains("raise dt or shorten the horizon"), "{e}");
    // Step counts that saturate a usize, or overflow f64, are errors too.
    for (h, dt) in [
        (18446744073709551616.0, 1.0),
        (1e308, 1.0),
        (1e18, 1.0),
        (4294967296.0, 1.0),
        (1e9, 1e-9),
        (1.0, 1e-300),
        (f64::MAX, f64::MIN_POSITIVE),
    ] {
        let e = err(base().horizon(h).dt(dt));
        assert!(
            e.starts_with("horizon:") && e.contains("at most 1e6"),
            "{e}"
        );
        assert!(e.len() < 400, "{e}");
    }
    // The limit itself is fine.
    let s = base().horizon(1e4).dt(0.01).build().unwrap();
    assert_eq!(s.steps(), Scenario::MAX_STEPS);
    // So is a tiny grid.
    assert_eq!(
        base().horizon(1e-300).dt(1e-300).build().unwrap().steps(),
        1
    );
}

#[test]
fn boxes_whose_width_overflows_are_refused_by_name() {
    let wide = BoxN::from_bounds(&[("x", -1e308, 1e308), ("y", 2.0, 2.1)]).unwrap();
    let e = err(Scenario::builder("t")
        .agent(spec("osc", Arc::new(VanDerPol::new(1.0)), "default", wide))
        .horizon(1.0));
    assert!(
        e.starts_with("agents[0].init.x: [-1e308, 1e308] is too wide"),
        "{e}"
    );
    assert!(NoisyBox::new(vec![1e308]).is_err());
    assert!(NoisyBox::new(vec![1e300]).is_ok());
}

#[test]
fn integrator_settings_are_bounded() {
    use versa::reach::Integrator;
    let e = err(base().integrator(Integrator::Rk4 { substeps: 0 }));
    assert!(e.starts_with("integrator.substeps:"), "{e}");
    let e = err(base().integrator(Integrator::Rk4 {
        substeps: usize::MAX,
    }));
    assert!(
        e.starts_with("integrator.substeps:") && e.contains("1..=1000"),
        "{e}"
    );
    let e = err(base().integrator(Integrator::Rk45 {
        rtol: f64::NAN,
        atol: 1e-10,
    }));
    assert!(e.starts_with("integrator.rtol:"), "{e}");
}

#[test]
fn bad_agents() {
    let e = err(Scenario::builder("t")
        .agent(spec(
            "osc",
            Arc::new(VanDerPol::new(1.0)),
            "cruise",
            vdp_box(),
        ))
        .horizon(1.0));
    assert!(
        e.starts_with("agents[0].mode:") && e.contains("cruise"),
        "{e}"
    );
    let wrong = BoxN::from_bounds(&[("x", 0.0, 1.0), ("z", 0.0, 1.0)]).unwrap();
    let e = err(Scenario::builder("t")
        .agent(spec("osc", Arc::new(VanDerPol::new(1.0)), "default", wrong))
        .horizon(1.0));
    assert!(e.starts_with("agents[0].init:"), "{e}");
    let e = err(base().agent(spec(
        "osc",
        Arc::new(VanDerPol::new(1.0)),
        "default",
        vdp_box(),
    )));
    assert!(
        e.starts_with("agents[1].id:") && e.contains("another agent"),
        "{e}"
    );
    let e = err(Scenario::builder("t")
        .agent(spec(
            "my osc",
            Arc::new(VanDerPol::new(1.0)),
            "default",
            vdp_box(),
        ))
        .horizon(1.0));
    assert!(e.starts_with("agents[0].id:"), "{e}");
}

#[test]
fn bad_requirements() {
    let e = err(base().requirement(always("osc.q < 1")));
    assert!(e.starts_with("requirement:") && e.contains("osc.q"), "{e}");
    let e = err(base().requirement(always("osc.x + 1")));
    assert!(e.contains("type error"), "{e}");
    let boxes = Requirement {
        items: vec![RequirementItem::Boxes(vec![TimedBox {
            t: [1.0, 0.0],
            bounds: vec![("osc.x".into(), [0.0, 1.0])],
        }])],
    };
    let e = err(base().requirement(boxes));
    assert!(e.contains("boxes[0]") && e.contains("t:"), "{e}");
    let boxes = Requirement {
        items: vec![RequirementItem::Boxes(vec![TimedBox {
            t: [0.0, 1.0],
            bounds: vec![("nobody.x".into(), [0.0, 1.0])],
        }])],
    };
    assert!(err(base().requirement(boxes)).contains("unknown variable"));
}

#[test]
fn bad_expressions_point_at_the_column() {
    let e = Expr::parse("x + * 2").unwrap_err();
    assert_eq!(e.column(), 5);
    assert!(e.to_string().contains("column 5"), "{e}");
    assert!(Expr::parse("sin(x").is_err());
    assert!(Expr::parse("").is_err());
    assert!(Expr::parse("a < b < c").is_err());
}

fn one_mode(flow: Vec<(&str, &str)>, transitions: Vec<ExprTransitionSpec>) -> ExprAgentSpec {
    ExprAgentSpec {
        states: vec!["x".into(), "v".into()],
        params: vec![],
        modes: vec![ExprModeSpec {
            name: "m".into(),
            flow: flow
                .into_iter()
                .map(|(a, b)| (a.into(), b.into()))
                .collect(),
            transitions,
        }],
        control: None,
    }
}

#[test]
fn bad_expression_agents() {
    let e = ExprAgent::new(&one_mode(vec![("x", "v")], vec![]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no flow for state 'v'"), "{e}");
    let e = ExprAgent::new(&one_mode(vec![("x", "v"), ("v", "-g")], vec![]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("modes.m.flow.v") && e.contains("'g'"), "{e}");
    let e = ExprAgent::new(&one_mode(vec![("x", "v"), ("w", "0"), ("v", "0")], vec![]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown state 'w'"), "{e}");
    let tr = ExprTransitionSpec {
        to: "nowhere".into(),
        guard: "x < 0".into(),
        reset: vec![],
    };
    let e = ExprAgent::new(&one_mode(vec![("x", "v"), ("v", "0")], vec![tr]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown mode 'nowhere'"), "{e}");
    let tr = ExprTransitionSpec {
        to: "m".into(),
        guard: "x <".into(),
        reset: vec![],
    };
    let e = ExprAgent::new(&one_mode(vec![("x", "v"), ("v", "0")], vec![tr]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("guard") && e.contains("column"), "{e}");
    // A guard reading an agent that is not in the scenario fails at build.
    let tr = ExprTransitionSpec {
        to: "m".into(),
        guard: "ghost.x < x".into(),
        reset: vec![],
    };
    let a = ExprAgent::new(&one_mode(vec![("x", "v"), ("v", "0")], vec![tr])).unwrap();
    let init = BoxN::from_bounds(&[("x", 0.0, 1.0), ("v", 0.0, 0.0)]).unwrap();
    let e = err(Scenario::builder("t")
        .agent(spec("a", Arc::new(a), "m", init))
        .horizon(1.0));
    assert!(
        e.starts_with("agents[0].modes.m.transitions[0].guard:") && e.contains("ghost.x"),
        "{e}"
    );
    // A reset is named by its mode, its place in the mode's list and its state.
    let tr = |reset: &str| ExprTransitionSpec {
        to: "m".into(),
        guard: "x < 0".into(),
        reset: vec![("v".into(), reset.into())],
    };
    let a = ExprAgent::new(&one_mode(
        vec![("x", "v"), ("v", "0")],
        vec![tr("0"), tr("ghost.v")],
    ))
    .unwrap();
    let init = BoxN::from_bounds(&[("x", 0.0, 1.0), ("v", 0.0, 0.0)]).unwrap();
    let e = err(Scenario::builder("t")
        .agent(spec("a", Arc::new(a), "m", init))
        .horizon(1.0));
    assert!(
        e.starts_with("agents[0].modes.m.transitions[1].reset.v:") && e.contains("ghost.v"),
        "{e}"
    );
}

fn controlled(period: f64) -> ExprAgent {
    let mut s = one_mode(vec![("x", "v"), ("v", "u")], vec![]);
    s.control = Some(ExprControlSpec {
        period: Some(period),
        inputs: vec![("u".into(), "-x".into())],
    });
    ExprAgent::new(&s).unwrap()
}

/// A perception pipeline: point semantics only.
struct Pipeline;

impl Sensor for Pipeline {
    fn kind(&self) -> &str {
        "pipeline"
    }
    fn observe(
        &self,
        _t: f64,
        x: &[f64],
        _rng: &mut Rng,
        y: &mut [f64],
    ) -> Result<(), SensorError> {
        y.copy_from_slice(x);
        Ok(())
    }
    fn observe_set(&self, _t: f64, _x: &[Interval]) -> Result<Vec<Interval>, SensorError> {
        Err(SensorError::NoSetSemantics("pipeline".into()))
    }
}

#[test]
fn bad_sensors_and_periods() {
    let init = BoxN::from_bounds(&[("x", 0.0, 1.0), ("v", 0.0, 0.0)]).unwrap();
    let e = err(Scenario::builder("t")
        .agent(spec_with(
            "a",
            Arc::new(controlled(0.1)),
            Arc::new(NoisyBox::new(vec![0.1]).unwrap()),
            "m",
            init.clone(),
        ))
        .horizon(1.0));
    assert!(
        e.starts_with("agents[0].sensor:") && e.contains("expects 1"),
        "{e}"
    );
    // A pipeline simulates, but verify says it needs set semantics (a contract).
    let scn = Scenario::builder("t")
        .agent(spec_with(
            "a",
            Arc::new(controlled(0.1)),
            Arc::new(Pipeline),
            "m",
            init.clone(),
        ))
        .horizon(1.0)
        .build()
        .unwrap();
    let sims = versa::analysis::simulate(&scn, &Default::default());
    assert_eq!(sims.runs.len(), 10);
    let e = match versa::analysis::verify(&scn, &Default::default()) {
        Ok(_) => panic!("verify must refuse a sensor without set semantics"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("no set semantics"), "{e}");
    let e = err(Scenario::builder("t")
        .agent(spec("a", Arc::new(controlled(0.015)), "m", init))
        .horizon(1.0)
        .dt(0.01));
    assert!(
        e.contains("control.period") && e.contains("whole number"),
        "{e}"
    );
    assert!(NoisyBox::new(vec![-1.0]).is_err());
    assert!(NoisyBox::new(vec![f64::NAN]).is_err());
    let e = err(Scenario::builder("t")
        .agent(spec("a", Arc::new(controlled(1e18)), "m", init_box()))
        .horizon(1.0)
        .dt(0.01));
    assert!(
        e.starts_with("agents[0].control.period: 1e18 s at dt = 0.01 s is 1e20 steps"),
        "{e}"
    );
}

fn init_box() -> BoxN {
    BoxN::from_bounds(&[("x", 0.0, 1.0), ("v", 0.0, 0.0)]).unwrap()
}

#[test]
fn a_reset_that_diverges_is_reported_not_hidden() {
    // Reset v := 1/x at x = 0: the child's initial set is unbounded.
    let s = |a: &str, b: &str| (a.to_string(), b.to_string());
    let mut spec_ = bouncing_ball_spec();
    spec_.modes[0].transitions[0].reset = vec![s("x", "0"), s("v", "1 / x")];
    let a = ExprAgent::new(&spec_).unwrap();
    let init = BoxN::from_bounds(&[("x", 1.0, 1.1), ("v", 0.0, 0.0)]).unwrap();
    let scn = Scenario::builder("t")
        .agent(spec("b", Arc::new(a), "fly", init))
        .horizon(1.0)
        .build()
        .unwrap();
    let res = versa::analysis::verify(
        &scn,
        &versa::analysis::VerifyOptions {
            max_refinements: 0,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(res.verdict, versa::analysis::Verdict::Unknown);
    assert!(
        res.partitions[0].reason.contains("unbounded"),
        "{}",
        res.partitions[0].reason
    );
}
