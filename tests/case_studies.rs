//! The two case studies of the paper with ideal and noisy sensors: verdicts,
//! gate transitions, and at least 500 seeded closed-loop simulations per
//! scenario inside the computed tubes.

mod common;

use std::path::PathBuf;

use common::points_inside;
use versa::agents::{approach_cone, Course, GlidePath};
use versa::analysis::{simulate, verify, SimulateOptions, Verdict, VerifyOptions, VerifyResult};
use versa::reach::RequirementItem;
use versa::scenario::{self, Loaded, Registry};

fn load(name: &str) -> Loaded {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    scenario::load(&p, &Registry::with_builtins()).unwrap()
}

/// Verify (with the file's settings, or no refinement) and check that 500 runs lie in the tubes.
fn verify_and_contain(name: &str, refine: Option<usize>) -> VerifyResult {
    let l = load(name);
    let mut opts = l.verify.clone();
    if let Some(r) = refine {
        opts.max_refinements = r;
    }
    let res = verify(&l.scenario, &opts).unwrap();
    let sims = simulate(
        &l.scenario,
        &SimulateOptions {
            runs: 500,
            seed: Some(2024),
        },
    );
    let (inside, total) = points_inside(&res, &sims.runs, l.scenario.dt());
    eprintln!(
        "{name}: {} — {inside}/{total} simulation points inside the tubes, {} nodes, {} violating runs of 500",
        res.verdict, res.stats.nodes, sims.violated
    );
    assert_eq!(inside, total, "{name}: simulations outside the tubes");
    if res.verdict == Verdict::Safe {
        assert_eq!(sims.violated, 0);
    }
    res
}

#[test]
fn autoland_x01_is_safe_with_ideal_perception() {
    let res = verify_and_contain("autoland.json", None);
    assert_eq!(res.verdict, Verdict::Safe);
}

#[test]
fn autoland_x02_has_a_counterexample() {
    let res = verify_and_contain("autoland-x02.json", Some(0));
    assert_eq!(res.verdict, Verdict::Unsafe);
    let c = res.counterexample.unwrap();
    // The witness starts far from the glide path's height: it cannot recover in time.
    let z0 = c.run.init[0][2];
    assert!((z0 - 120.0).abs() > 8.0, "z0 = {z0}");
    assert!(c.run.violation_time.unwrap() > 60.0);
}

#[test]
fn autoland_x01_with_a_noisy_sensor() {
    let res = verify_and_contain("autoland-noisy.json", Some(0));
    let ideal = verify(
        &load("autoland.json").scenario,
        &VerifyOptions {
            max_refinements: 0,
            ..Default::default()
        },
    )
    .unwrap();
    let width = |r: &VerifyResult| {
        let b = &r.partitions[0].tree.as_ref().unwrap().nodes[0].agents[0].boxes;
        let i = b.len() - 1;
        b.hi(i)[2] - b.lo(i)[2]
    };
    eprintln!(
        "final z width: ideal {:.3} m, noisy {:.3} m",
        width(&ideal),
        width(&res)
    );
    assert!(width(&res) > width(&ideal));
    // With refinement the noisy X01 is proved (see docs/case-studies.md).
    let l = load("autoland-noisy.json");
    assert_eq!(
        verify(&l.scenario, &l.verify).unwrap().verdict,
        Verdict::Safe
    );
}

#[test]
fn autoland_x02_with_a_noisy_sensor_has_a_counterexample() {
    let res = verify_and_contain("autoland-x02-noisy.json", Some(0));
    assert_eq!(res.verdict, Verdict::Unsafe);
}

#[test]
fn droneracing_is_safe_through_its_gates() {
    let res = verify_and_contain("droneracing.json", None);
    assert_eq!(res.verdict, Verdict::Safe);
    let tree = res.partitions[0].tree.as_ref().unwrap();
    for m in ["gate1", "gate2", "gate3", "gate4", "exit"] {
        assert!(
            tree.nodes.iter().any(|n| n.agents[0].mode == m),
            "no node in mode {m}"
        );
    }
    let first = tree
        .nodes
        .iter()
        .find(|n| n.agents[0].mode == "gate2")
        .unwrap();
    assert_eq!(first.transition.as_ref().unwrap().from, "gate1");
    // The quadrotor's tree is time-abstract: children carry their lag, and
    // verify_and_contain found every simulation in the tubes within it.
    assert!(load("droneracing.json").scenario.time_abstract());
    assert!(!load("autoland-noisy.json").scenario.time_abstract());
    let lags: Vec<f64> = tree.nodes.iter().map(|n| n.lag).collect();
    assert_eq!(lags[0], 0.0);
    assert!(lags.iter().any(|&l| l > 0.0), "{lags:?}");
}

#[test]
fn noisy_droneracing_states_its_verdict() {
    let res = verify_and_contain("droneracing-noisy.json", None);
    // With time-abstract children and the gates' entry condition the noisy
    // tubes stay in the pipe through every gate (before, they outgrew it
    // after the third: docs/case-studies.md).
    assert_eq!(res.verdict, Verdict::Safe, "{}", res.partitions[0].reason);
    let tree = res.partitions[0].tree.as_ref().unwrap();
    assert!(tree.incomplete.is_none(), "{:?}", tree.incomplete);
    assert!(tree.nodes.iter().any(|n| n.agents[0].mode == "exit"));
    // Tubes grow with the noise: compare the first gate's crossing with the ideal run.
    let ideal = verify(
        &load("droneracing.json").scenario,
        &VerifyOptions::default(),
    )
    .unwrap();
    let spread = |r: &VerifyResult| {
        let t = r.partitions[0].tree.as_ref().unwrap();
        let c = t.nodes[1].transition.as_ref().unwrap().time;
        c[1] - c[0]
    };
    eprintln!(
        "first gate entry window: ideal {:.2} s, noisy {:.2} s",
        spread(&ideal),
        spread(&res)
    );
    assert!(spread(&res) > spread(&ideal));
}

#[test]
fn the_scenario_files_hold_the_documented_requirements() {
    for f in [
        "autoland.json",
        "autoland-x02.json",
        "autoland-noisy.json",
        "autoland-x02-noisy.json",
    ] {
        let l = load(f);
        let RequirementItem::Boxes(pieces) = &l.scenario.requirement().items[0] else {
            panic!("{f}: expected boxes");
        };
        let cone = approach_cone(&GlidePath::default(), 120.0, 5.0, (10.0, 2.0), (25.0, 3.0));
        assert_eq!(pieces.len(), cone.len());
        for (p, (t0, t1, y, z)) in pieces.iter().zip(&cone) {
            assert_eq!(p.t, [*t0, *t1]);
            let get = |v: &str| p.bounds.iter().find(|(n, _)| n == v).unwrap().1;
            for (a, b) in [(get("plane.y"), y), (get("plane.z"), z)] {
                assert!(
                    (a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-5,
                    "{f}: {a:?} vs {b:?}"
                );
            }
        }
    }
    for f in ["droneracing.json", "droneracing-noisy.json"] {
        let l = load(f);
        let RequirementItem::Pipe(p) = &l.scenario.requirement().items[0] else {
            panic!("{f}: expected a pipe");
        };
        let want = Course::lab().pipe("drone", 0.45, 0.5, 0.05);
        assert_eq!(p.radius, want.radius);
        assert_eq!(p.obstacles.len(), want.obstacles.len());
        for (a, b) in p.path.iter().zip(&want.path) {
            assert!(
                a.iter().zip(b).all(|(u, v)| (u - v).abs() < 1e-8),
                "{f}: path {a:?} vs {b:?}"
            );
        }
        for (a, b) in p.obstacles.iter().zip(&want.obstacles) {
            assert!(a
                .centre
                .iter()
                .zip(&b.centre)
                .all(|(u, v)| (u - v).abs() < 1e-8));
            assert!((a.yaw - b.yaw).abs() < 1e-8);
        }
    }
}

#[test]
fn the_drone_switches_within_its_entry_distance_of_each_gate() {
    // The quadrotor's transitions carry an entry condition (at most one
    // step of flight past the gate's plane when it switches) that the reach
    // tree uses to narrow the jump sets; every simulated switch must satisfy it.
    let l = load("droneracing-noisy.json");
    let gates = Course::lab().gates;
    let res = simulate(
        &l.scenario,
        &SimulateOptions {
            runs: 100,
            seed: Some(3),
        },
    );
    let mut switches = 0;
    let mut worst: f64 = 0.0;
    for run in &res.runs {
        let tr = &run.traces[0];
        for w in 0..tr.len() - 1 {
            if tr.mode(w) != tr.mode(w + 1) && tr.row(w)[0] == tr.row(w + 1)[0] {
                let k: usize = tr.mode(w).trim_start_matches("gate").parse().unwrap();
                let (g, p) = (&gates[k - 1], tr.row(w + 1));
                let past = (p[1] - g.centre[0]) * g.normal[0]
                    + (p[5] - g.centre[1]) * g.normal[1]
                    + (p[9] - g.centre[2]) * g.normal[2];
                // One step of flight: dt (|vx| + |vy| + |vz|) + 1 mm.
                let bound = l.scenario.dt() * (p[2].abs() + p[6].abs() + p[10].abs()) + 0.001;
                assert!(
                    (0.0..=bound).contains(&past),
                    "{past} m past gate {k}, bound {bound}"
                );
                worst = worst.max(past / bound);
                switches += 1;
            }
        }
    }
    assert_eq!(switches, 400, "four gates in each of 100 runs");
    eprintln!("largest distance past a gate: {worst:.3} of the entry bound");
}
