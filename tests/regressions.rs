//! Regressions from the first review of the engine: each scenario once made
//! `verify` answer `safe` while simulations of the same scenario violated the
//! requirement or left the tubes.

mod common;

use std::sync::Arc;

use common::{points_inside, spec};
use versa::agents::{ExprAgent, ExprAgentSpec, ExprControlSpec, ExprModeSpec, ExprTransitionSpec};
use versa::analysis::{simulate, verify, SimulateOptions, Verdict, VerifyOptions};
use versa::expr::Expr;
use versa::geom::BoxN;
use versa::hybrid::Scenario;
use versa::reach::{Requirement, RequirementItem};

fn s(a: &str, b: &str) -> (String, String) {
    (a.into(), b.into())
}

/// A transition: target mode, guard, resets.
type Jump<'a> = (&'a str, &'a str, &'a [(&'a str, &'a str)]);

fn mode(name: &str, flow: &[(&str, &str)], to: Option<Jump>) -> ExprModeSpec {
    ExprModeSpec {
        name: name.into(),
        flow: flow.iter().map(|(a, b)| s(a, b)).collect(),
        transitions: to
            .map(|(to, guard, reset)| ExprTransitionSpec {
                to: to.into(),
                guard: guard.into(),
                reset: reset.iter().map(|(a, b)| s(a, b)).collect(),
            })
            .into_iter()
            .collect(),
    }
}

fn agent(
    states: &[&str],
    modes: Vec<ExprModeSpec>,
    control: Option<(f64, &str, &str)>,
) -> Arc<ExprAgent> {
    Arc::new(
        ExprAgent::new(&ExprAgentSpec {
            states: states.iter().map(|x| x.to_string()).collect(),
            params: vec![],
            modes,
            control: control.map(|(p, u, e)| ExprControlSpec {
                period: Some(p),
                inputs: vec![s(u, e)],
            }),
        })
        .unwrap(),
    )
}

fn req(item: RequirementItem) -> Requirement {
    Requirement { items: vec![item] }
}

/// Every simulation lies in the tubes, and `safe` is never said of a scenario a simulation violates.
fn assert_sound(scn: &Scenario) -> Verdict {
    let res = verify(
        scn,
        &VerifyOptions {
            max_refinements: 0,
            ..VerifyOptions::default()
        },
    )
    .unwrap();
    let sims = simulate(
        scn,
        &SimulateOptions {
            runs: 200,
            seed: Some(1),
        },
    );
    let (inside, total) = points_inside(&res, &sims.runs, scn.dt());
    assert_eq!(
        inside,
        total,
        "{}: {} of {total} simulation points outside the tubes",
        scn.name(),
        total - inside
    );
    if res.verdict == Verdict::Safe {
        assert_eq!(
            sims.violated,
            0,
            "{}: safe, yet {} simulations violate",
            scn.name(),
            sims.violated
        );
    }
    res.verdict
}

/// A timer agent switches at 0.55 s; the other agent's controller (period 1 s)
/// must not be re-run at that instant.
#[test]
fn a_switch_does_not_rerun_another_agents_controller() {
    let timer = agent(
        &["s"],
        vec![
            mode("m0", &[("s", "1")], Some(("m1", "s >= 0.55", &[]))),
            mode("m1", &[("s", "1")], None),
        ],
        None,
    );
    let b = agent(
        &["x"],
        vec![mode("default", &[("x", "u")], None)],
        Some((1.0, "u", "x")),
    );
    let scn = Scenario::builder("spurious-control")
        .agent(spec(
            "a",
            timer,
            "m0",
            BoxN::from_bounds(&[("s", 0.0, 0.0)]).unwrap(),
        ))
        .agent(spec(
            "b",
            b,
            "default",
            BoxN::from_bounds(&[("x", 1.0, 1.0)]).unwrap(),
        ))
        .horizon(1.5)
        .dt(0.01)
        .requirement(req(RequirementItem::Always(
            Expr::parse("t < 0.95 || t > 1.0 || b.x > 2.1").unwrap(),
        )))
        .build()
        .unwrap();
    assert_ne!(assert_sound(&scn), Verdict::Safe);
}

/// Members entering a mode at different times restart the controller's clock
/// at their own switch, so the smeared child tube holds all of them.
#[test]
fn smearing_with_a_sampled_controller_holds_late_entries() {
    let p = agent(
        &["s", "x"],
        vec![
            mode(
                "m0",
                &[("s", "1"), ("x", "0")],
                Some(("m1", "s >= 0.5", &[("x", "1")])),
            ),
            mode("m1", &[("s", "1"), ("x", "u")], None),
        ],
        Some((1.0, "u", "5*x")),
    );
    let scn = Scenario::builder("smear-period")
        .agent(spec(
            "p",
            p,
            "m0",
            BoxN::from_bounds(&[("s", 0.0, 0.04), ("x", 0.0, 0.0)]).unwrap(),
        ))
        .horizon(2.0)
        .dt(0.01)
        .requirement(req(RequirementItem::Unsafe(
            Expr::parse("t >= 1.995 && p.x > 21.1 && p.x < 21.35").unwrap(),
        )))
        .build()
        .unwrap();
    assert_sound(&scn);
}

/// Two agents switch at the same instant and read each other in their resets.
#[test]
fn simultaneous_switches_follow_the_simulation_order() {
    let a = agent(
        &["x"],
        vec![
            mode(
                "m0",
                &[("x", "0")],
                Some(("m1", "t >= 0.5", &[("x", "b.y")])),
            ),
            mode("m1", &[("x", "0")], None),
        ],
        None,
    );
    let b = agent(
        &["y"],
        vec![
            mode(
                "m0",
                &[("y", "0")],
                Some(("m1", "t >= 0.5", &[("y", "a.x")])),
            ),
            mode("m1", &[("y", "0")], None),
        ],
        None,
    );
    let scn = Scenario::builder("simultaneous")
        .agent(spec(
            "a",
            a,
            "m0",
            BoxN::from_bounds(&[("x", 1.0, 1.0)]).unwrap(),
        ))
        .agent(spec(
            "b",
            b,
            "m0",
            BoxN::from_bounds(&[("y", 2.0, 2.0)]).unwrap(),
        ))
        .horizon(1.0)
        .dt(0.01)
        .requirement(req(RequirementItem::Unsafe(
            Expr::parse("a.x > 1.5 && b.y < 1.5").unwrap(),
        )))
        .build()
        .unwrap();
    assert_sound(&scn);
    let run = &simulate(
        &scn,
        &SimulateOptions {
            runs: 1,
            seed: Some(0),
        },
    )
    .runs[0];
    let last = |i: usize| *run.traces[i].last().unwrap().last().unwrap();
    // In scenario order: a takes b's 2, then b takes a's new 2.
    assert_eq!((last(0), last(1)), (2.0, 2.0));
}

/// A reset undefined on part of a reachable box (`sqrt` of a negative
/// number) makes the answer unknown instead of vanishing in a hull.
#[test]
fn a_partly_undefined_reset_is_not_safe() {
    let a = agent(
        &["x"],
        vec![
            mode(
                "m0",
                &[("x", "-1")],
                Some(("m1", "t >= 0.1", &[("x", "sqrt(x - 0.41)")])),
            ),
            mode("m1", &[("x", "0")], None),
        ],
        None,
    );
    let scn = Scenario::builder("nan-reset")
        .agent(spec(
            "a",
            a,
            "m0",
            BoxN::from_bounds(&[("x", 0.5, 0.52)]).unwrap(),
        ))
        .horizon(0.5)
        .dt(0.01)
        .requirement(req(RequirementItem::Always(Expr::parse("x < 10").unwrap())))
        .build()
        .unwrap();
    let res = verify(
        &scn,
        &VerifyOptions {
            max_refinements: 0,
            ..VerifyOptions::default()
        },
    )
    .unwrap();
    assert_eq!(res.verdict, Verdict::Unknown);
    assert!(
        res.partitions[0].reason.contains("undefined"),
        "{}",
        res.partitions[0].reason
    );
}
