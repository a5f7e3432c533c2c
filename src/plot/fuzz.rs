//! `versa plot` on untrusted result files: mutated valid files (arrays
//! truncated or emptied, numbers replaced by extreme values, keys dropped,
//! values replaced by other types) give a plot or an error, never a panic,
//! and within bounded time; the fuzzer's findings are errors naming their
//! path, or plots.

use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use proptest::prelude::*;
use serde_json::Value;

use super::*;
use crate::agents::{ExprAgent, ExprAgentSpec, ExprModeSpec, ExprTransitionSpec};
use crate::analysis::{simulate, verify, SimulateOptions, VerifyOptions};
use crate::expr::Expr;
use crate::geom::BoxN;
use crate::hybrid::{AgentSpec, Scenario};
use crate::reach::{Requirement, RequirementItem, TimedBox};
use crate::sensors::Ideal;

/// A small valid result file: a bouncing ball (two modes, transitions, a
/// box requirement and an invariant), verified and with display runs.
fn base() -> &'static Value {
    static BASE: OnceLock<Value> = OnceLock::new();
    BASE.get_or_init(|| {
        let s = |a: &str, b: &str| (a.to_string(), b.to_string());
        let flow = vec![s("x", "v"), s("v", "-9.81")];
        let agent = ExprAgent::new(&ExprAgentSpec {
            states: vec!["x".into(), "v".into()],
            params: vec![],
            modes: vec![
                ExprModeSpec {
                    name: "fall".into(),
                    flow: flow.clone(),
                    transitions: vec![ExprTransitionSpec {
                        to: "rise".into(),
                        guard: "x <= 0 && v < 0".into(),
                        reset: vec![s("x", "0"), s("v", "-0.8 * v")],
                    }],
                },
                ExprModeSpec {
                    name: "rise".into(),
                    flow,
                    transitions: vec![ExprTransitionSpec {
                        to: "fall".into(),
                        guard: "v <= 0".into(),
                        reset: vec![],
                    }],
                },
            ],
            control: None,
        })
        .unwrap();
        let req = Requirement {
            items: vec![
                RequirementItem::Always(Expr::parse("ball.x < 12").unwrap()),
                RequirementItem::Boxes(vec![TimedBox {
                    t: [0.0, 2.0],
                    bounds: vec![("ball.x".into(), [-1.0, 11.0])],
                }]),
            ],
        };
        let scn = Scenario::builder("ball")
            .agent(AgentSpec {
                id: "ball".into(),
                agent: Arc::new(agent),
                sensor: Arc::new(Ideal),
                mode: "fall".into(),
                init: BoxN::from_bounds(&[("x", 10.0, 10.2), ("v", 0.0, 0.0)]).unwrap(),
            })
            .horizon(2.0)
            .dt(0.02)
            .requirement(req)
            .build()
            .unwrap();
        let res = verify(
            &scn,
            &VerifyOptions {
                max_refinements: 0,
                ..Default::default()
            },
        )
        .unwrap();
        let runs = simulate(
            &scn,
            &SimulateOptions {
                runs: 2,
                seed: Some(1),
            },
        )
        .runs;
        let mut r = Report::from_verify(&scn, res, &runs);
        r.compact(crate::report::Detail {
            tube_boxes: Some(20),
            trace_points: Some(40),
        });
        serde_json::to_value(&r).unwrap()
    })
}

/// Every path into `v` (as key/index steps).
fn paths(v: &Value, here: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    out.push(here.clone());
    match v {
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                here.push(Step::Index(i));
                paths(x, here, out);
                here.pop();
            }
        }
        Value::Object(m) => {
            for (k, x) in m {
                here.push(Step::Key(k.clone()));
                paths(x, here, out);
                here.pop();
            }
        }
        _ => {}
    }
}

#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

fn at<'a>(v: &'a mut Value, path: &[Step]) -> Option<&'a mut Value> {
    path.iter().try_fold(v, |v, s| match s {
        Step::Key(k) => v.get_mut(k.as_str()),
        Step::Index(i) => v.get_mut(*i),
    })
}

/// One mutation, applied at path number `which` (modulo the count).
#[derive(Clone, Debug)]
enum Mutation {
    /// Keep the first `n` elements of an array (or drop a key of an object).
    Truncate(usize),
    /// Replace a value by this number.
    Number(f64),
    /// Replace a value by null, a string, an empty array or object.
    Other(u8),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (0usize..3).prop_map(Mutation::Truncate),
        prop::sample::select(vec![
            1e308,
            -1e308,
            f64::MAX,
            -f64::MAX,
            f64::MIN_POSITIVE,
            0.0,
            -0.0,
            1e-300,
            1e15,
            -1.0,
            3.0,
            1e300,
        ])
        .prop_map(Mutation::Number),
        (0u8..4).prop_map(Mutation::Other),
    ]
}

fn mutate(v: &mut Value, which: usize, m: &Mutation) {
    let mut all = Vec::new();
    paths(v, &mut Vec::new(), &mut all);
    let path = &all[which % all.len()];
    let Some(target) = at(v, path) else { return };
    match m {
        Mutation::Truncate(n) => match target {
            Value::Array(a) => a.truncate(*n),
            Value::Object(o) => {
                if let Some(k) = o.keys().nth(*n % o.len().max(1)).cloned() {
                    o.shift_remove(&k);
                }
            }
            _ => *target = Value::Array(vec![]),
        },
        Mutation::Number(x) => {
            if target.is_number() || target.is_null() {
                *target = serde_json::Number::from_f64(*x).map_or(Value::Null, Value::Number);
            } else if let Value::Array(a) = target {
                // Every number of the array (a whole box or row).
                for e in a.iter_mut().filter(|e| e.is_number()) {
                    *e = serde_json::Number::from_f64(*x).map_or(Value::Null, Value::Number);
                }
            }
        }
        Mutation::Other(k) => {
            *target = match k {
                0 => Value::Null,
                1 => Value::String("x".repeat(1000)),
                2 => Value::Array(vec![]),
                _ => Value::Object(Default::default()),
            }
        }
    }
}

/// Plot `text` as `versa plot` does, on the default axes and on a time plot.
fn plot_all(text: &str) -> Duration {
    let start = Instant::now();
    for (x, y) in [(None, None), (Some("t"), Some("ball.x")), (Some("t"), None)] {
        let _ = plot_result(text, x, y);
    }
    start.elapsed()
}

#[test]
fn the_base_file_plots() {
    let text = serde_json::to_string(base()).unwrap();
    assert!(plot_result(&text, None, None).is_ok());
    assert!(plot_result(&text, Some("t"), Some("ball.x")).is_ok());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn mutated_result_files_plot_or_fail_cleanly(
        muts in prop::collection::vec((any::<usize>(), mutation()), 1..4)
    ) {
        let mut v = base().clone();
        for (which, m) in &muts {
            mutate(&mut v, *which, m);
        }
        let text = serde_json::to_string(&v).unwrap();
        let took = plot_all(&text);
        prop_assert!(took < Duration::from_secs(10), "{:?} for {:?}", took, muts);
    }
}

/// The error of plotting `v`, which must be an input error.
fn input_error(v: &Value) -> String {
    match plot_result(&v.to_string(), None, None) {
        Err(e @ PlotError::Input(_)) => e.to_string(),
        other => panic!("expected an input error, got {other:?}"),
    }
}

fn first_tube(v: &mut Value) -> &mut Value {
    &mut v["partitions"][0]["tree"]["nodes"][0]["agents"][0]["boxes"]
}

#[test]
fn short_and_empty_arrays_are_errors_naming_their_path() {
    let mut v = base().clone();
    first_tube(&mut v)[7]["lo"] = serde_json::json!([1.0]);
    let e = input_error(&v);
    assert!(
        e.starts_with(
            "partitions[0].tree.nodes[0].agents[0].boxes[7].lo: expected 2 values, got 1"
        ),
        "{e}"
    );
    // Every box of the tube too short for the agent.
    let mut v = base().clone();
    for b in first_tube(&mut v).as_array_mut().unwrap() {
        b["lo"] = serde_json::json!([1.0]);
        b["hi"] = serde_json::json!([2.0]);
    }
    let e = input_error(&v);
    assert!(
        e.starts_with("partitions[0].tree.nodes[0].agents[0].boxes[0].lo: expected 2 values (the states of ball), got 1"),
        "{e}"
    );
    let mut v = base().clone();
    v["traces"][0]["points"][3] = serde_json::json!([0.06]);
    let e = input_error(&v);
    assert!(
        e.starts_with("traces[0].points[3]: expected 3 values (t and the 2 states of ball), got 1"),
        "{e}"
    );
    let mut v = base().clone();
    v["traces"][0]["points"] = serde_json::json!([]);
    let e = input_error(&v);
    assert!(e.starts_with("traces[0].modes: expected 0 modes"), "{e}");
    // Empty points with empty modes is a trace with nothing to draw: fine.
    v["traces"][0]["modes"] = serde_json::json!([]);
    assert!(plot_result(&v.to_string(), None, None).is_ok());
    let mut v = base().clone();
    v["counterexample"] = serde_json::json!({"partition": "", "run": {
        "seed": 0, "init": [[0.0]], "traces": [{"agent": "ball", "points": [[0.0]], "modes": ["fall"]}],
        "satisfied": false, "robustness": -1.0, "violation_time": null, "transitions": 0, "diverged_at": null}});
    let e = input_error(&v);
    assert!(
        e.starts_with("counterexample.run.traces[0].points[0]: expected 3"),
        "{e}"
    );
    // A parse error names its path, and does not echo a huge value.
    let mut v = base().clone();
    v["partitions"][0]["tree"]["nodes"][0]["agents"][0]["samples"] =
        Value::String("y".repeat(100_000));
    let e = input_error(&v);
    assert!(
        e.starts_with("partitions[0].tree.nodes[0].agents[0].samples: invalid type"),
        "{e}"
    );
    assert!(e.len() < 400, "{} characters", e.len());
}

#[test]
fn extreme_values_plot_or_fail_quickly() {
    // A reset to -1e308: the tube's later boxes lie around -1e308.
    let mut v = base().clone();
    let boxes = first_tube(&mut v).as_array_mut().unwrap();
    let n = boxes.len();
    for b in &mut boxes[n / 2..] {
        b["lo"] = serde_json::json!([-1e308, -1e308]);
        b["hi"] = serde_json::json!([-1e308, -1e308]);
    }
    let start = Instant::now();
    let r = plot_result(&v.to_string(), Some("t"), Some("ball.x"));
    assert!(start.elapsed() < Duration::from_secs(5));
    assert!(r.is_ok(), "{r:?}");
    // Values from -1e308 to 1e308: the width overflows.
    first_tube(&mut v)[0]["hi"] = serde_json::json!([1e308, 1e308]);
    let start = Instant::now();
    let r = plot_result(&v.to_string(), Some("t"), Some("ball.x"));
    assert!(start.elapsed() < Duration::from_secs(5));
    match r {
        Err(e @ PlotError::Range { .. }) => {
            assert!(e.to_string().starts_with("cannot plot ball.x"), "{e}")
        }
        other => panic!("{other:?}"),
    }
    // Unbounded boxes (written as null) are read as infinite and not drawn.
    let mut v = base().clone();
    first_tube(&mut v)[3]["hi"] = serde_json::json!([null, null]);
    assert!(plot_result(&v.to_string(), None, None).is_ok());
}
