//! The sound reach method: its tubes enclose every behaviour the model
//! allows (every initial state, every observation error the sensor's set
//! semantics permit) at every analysis instant and between them; it is
//! tight on a linear flow whose exact reachable set is known; and it says
//! `safe` only when it can prove it.

use std::path::PathBuf;
use std::sync::Arc;

use versa::analysis::{verify, Verdict, VerifyOptions, VerifyResult};
use versa::prelude::*;
use versa::reach::Guarantee;
use versa::scenario::{self, Registry};

mod common;
use common::{spec, spec_with};

fn sound() -> VerifyOptions {
    VerifyOptions {
        method: "sound".into(),
        ..VerifyOptions::default()
    }
}

/// The box of agent 0's tube covering time `t` (the step `[t_k, t_{k+1}]`
/// that holds it; at a grid instant both neighbours) in some partition,
/// checked to hold `x`.
fn inside_at(res: &VerifyResult, t: f64, x: &[f64], dt: f64) -> bool {
    let tol = 1e-9 * (1.0 + x.iter().fold(0.0f64, |m, v| m.max(v.abs())));
    let q = t / dt;
    let on_grid = (q - q.round()).abs() < 1e-9;
    res.partitions
        .iter()
        .filter_map(|p| p.tree.as_ref())
        .any(|tree| {
            tree.nodes.iter().any(|n| {
                let tube = &n.agents[0].boxes;
                if on_grid {
                    return tube.contains_at(q.round() as usize, x, tol);
                }
                let k = q.floor() as usize;
                k >= tube.k0()
                    && k - tube.k0() < tube.len()
                    && tube
                        .lo(k - tube.k0())
                        .iter()
                        .zip(tube.hi(k - tube.k0()))
                        .zip(x)
                        .all(|((&l, &h), &v)| v >= l - tol && v <= h + tol)
            })
        })
}

/// A classical RK4 step of `f` (fine enough to stand for the exact flow
/// at the tolerances checked).
fn rk4(f: &dyn Fn(&[f64], &mut [f64]), x: &mut [f64], h: f64) {
    let n = x.len();
    let (mut k1, mut k2, mut k3, mut k4) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut tmp = vec![0.0; n];
    f(x, &mut k1);
    for i in 0..n {
        tmp[i] = x[i] + 0.5 * h * k1[i];
    }
    f(&tmp, &mut k2);
    for i in 0..n {
        tmp[i] = x[i] + 0.5 * h * k2[i];
    }
    f(&tmp, &mut k3);
    for i in 0..n {
        tmp[i] = x[i] + h * k3[i];
    }
    f(&tmp, &mut k4);
    for i in 0..n {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// The initial points checked: every corner of `b`, then `random` uniform ones.
fn starts(b: &[(f64, f64)], random: usize, seed: u64) -> Vec<Vec<f64>> {
    let n = b.len();
    let mut out: Vec<Vec<f64>> = (0..1usize << n)
        .map(|m| {
            (0..n)
                .map(|i| if m >> i & 1 == 1 { b[i].1 } else { b[i].0 })
                .collect()
        })
        .collect();
    let mut rng = rng_for(seed, 0);
    for _ in 0..random {
        out.push(b.iter().map(|&(l, h)| rng.random_range(l..=h)).collect());
    }
    out
}

/// Every corner of the box's non-degenerate dimensions and `random`
/// uniform points of it.
fn corners_and_random(b: &BoxN, random: usize, seed: u64) -> Vec<Vec<f64>> {
    let ivs = b.intervals();
    let wide: Vec<usize> = (0..ivs.len()).filter(|&i| ivs[i].width() > 0.0).collect();
    let mut out: Vec<Vec<f64>> = (0..1usize << wide.len())
        .map(|m| {
            let mut x: Vec<f64> = ivs.iter().map(|i| i.lo).collect();
            for (j, &i) in wide.iter().enumerate() {
                if m >> j & 1 == 1 {
                    x[i] = ivs[i].hi;
                }
            }
            x
        })
        .collect();
    let mut rng = rng_for(seed, 0);
    out.extend((0..random).map(|_| b.sample_uniform(&mut rng)));
    out
}

/// Runs of the scenario file `file` from `starts`, simulated on a grid
/// `factor` times finer than the file's, lie inside the sound tubes of `res`
/// at every fine instant (between the analysis instants too); the number of
/// points checked.
fn fine_runs_inside(res: &VerifyResult, file: &str, starts: &[Vec<f64>], factor: usize) -> usize {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(file);
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
    let dt = v["dt"].as_f64().unwrap();
    v["dt"] = serde_json::json!(dt / factor as f64);
    let fine = scenario::from_str(&v.to_string(), &Registry::with_builtins())
        .unwrap()
        .scenario;
    let mut points = 0;
    for x0 in starts {
        let run = versa::hybrid::simulate_run(&fine, std::slice::from_ref(x0), 0);
        for row in run.traces[0].rows() {
            assert!(
                inside_at(res, row[0], &row[1..], dt),
                "from {x0:?}: {:?} at t = {} is outside",
                &row[1..],
                row[0]
            );
            points += 1;
        }
    }
    points
}

fn expr_agent(states: &[&str], flow: &[(&str, &str)]) -> ExprAgent {
    ExprAgent::new(&ExprAgentSpec {
        states: states.iter().map(|s| s.to_string()).collect(),
        modes: vec![ExprModeSpec {
            name: "m".into(),
            flow: flow
                .iter()
                .map(|(a, b)| (a.to_string(), b.to_string()))
                .collect(),
            ..Default::default()
        }],
        ..Default::default()
    })
    .unwrap()
}

fn scenario_of(
    agent: ExprAgent,
    init: &[(&str, f64, f64)],
    horizon: f64,
    dt: f64,
    req: &str,
) -> Scenario {
    let init = BoxN::from_bounds(init).unwrap();
    Scenario::builder("sound-test")
        .agent(spec("a", Arc::new(agent), "m", init))
        .horizon(horizon)
        .dt(dt)
        .requirement(Requirement::always(req).unwrap())
        .build()
        .unwrap()
}

#[test]
fn van_der_pol_runs_stay_inside_the_sound_tubes_at_and_between_grid_instants() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/vanderpol.json");
    let l = scenario::load(&p, &Registry::with_builtins()).unwrap();
    let res = verify(&l.scenario, &sound()).unwrap();
    assert_eq!(res.verdict, Verdict::Safe, "{}", res.guarantee);
    assert!(
        matches!(res.guarantee, Guarantee::Sound { .. }),
        "{}",
        res.guarantee
    );
    assert!(res.guarantee.to_string().starts_with("sound:"));
    let dt = l.scenario.dt();
    let fine = 10;
    let vdp = |x: &[f64], d: &mut [f64]| {
        d[0] = x[1];
        d[1] = (1.0 - x[0] * x[0]) * x[1] - x[0];
    };
    let mut checked = 0;
    for x0 in starts(&[(1.25, 1.55), (2.35, 2.45)], 1000, 7) {
        let mut x = x0.clone();
        for j in 0..=(7.0 / dt) as usize * fine {
            let t = j as f64 * dt / fine as f64;
            assert!(
                inside_at(&res, t, &x, dt),
                "start {x0:?}: ({}, {}) at t = {t} is outside",
                x[0],
                x[1]
            );
            checked += 1;
            for _ in 0..10 {
                rk4(&vdp, &mut x, dt / fine as f64 / 10.0);
            }
        }
    }
    assert!(checked > 1000 * 7000);
}

/// `ẋ = −0.1 x + y, ẏ = −x − 0.1 y`: a decaying rotation, whose exact
/// reachable set from a box is the box rotated and shrunk. Naive interval
/// steps would grow it by (|cos| + |sin|) per step; the sound tube stays
/// within 10 % of the exact hull after ten seconds (two rotations).
#[test]
fn a_decaying_rotation_is_enclosed_within_ten_percent_of_its_exact_set() {
    let agent = expr_agent(&["x", "y"], &[("x", "-0.1*x + y"), ("y", "-x - 0.1*y")]);
    let dt = 0.05;
    let scn = scenario_of(
        agent,
        &[("x", 0.9, 1.1), ("y", -0.1, 0.1)],
        10.0,
        dt,
        "a.x < 100",
    );
    let res = verify(&scn, &sound()).unwrap();
    assert_eq!(res.verdict, Verdict::Safe);
    assert_eq!(res.partitions.len(), 1);
    let tube = &res.partitions[0].tree.as_ref().unwrap().nodes[0].agents[0].boxes;
    let exact = |x0: [f64; 2], t: f64| {
        let (c, s, e) = (t.cos(), t.sin(), (-0.1 * t).exp());
        [e * (c * x0[0] + s * x0[1]), e * (-s * x0[0] + c * x0[1])]
    };
    let corners = [[0.9, -0.1], [0.9, 0.1], [1.1, -0.1], [1.1, 0.1]];
    for i in 0..tube.len() {
        let (t0, t1) = tube.time(i);
        // The exact hull over the step, from its corners at fine times.
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for q in 0..=20 {
            let t = t0 + (t1 - t0) * q as f64 / 20.0;
            for c in corners {
                let p = exact(c, t);
                for d in 0..2 {
                    assert!(
                        p[d] >= tube.lo(i)[d] - 1e-12 && p[d] <= tube.hi(i)[d] + 1e-12,
                        "corner {c:?} at t = {t} dim {d}: {} not in [{}, {}]",
                        p[d],
                        tube.lo(i)[d],
                        tube.hi(i)[d]
                    );
                    lo[d] = lo[d].min(p[d]);
                    hi[d] = hi[d].max(p[d]);
                }
            }
        }
        for d in 0..2 {
            let w = tube.hi(i)[d] - tube.lo(i)[d];
            assert!(
                w <= 1.10 * (hi[d] - lo[d]) + 1e-9,
                "step {i} dim {d}: width {w} against exact {}",
                hi[d] - lo[d]
            );
        }
    }
}

/// `x(t) = cos(t − 0.25)` peaks at 1 at t = 0.25, between the grid instants
/// 0 and 0.5, where it is 0.969: a requirement `x < 0.99` fails only
/// between them. The sound method must not call it safe; `x < 1.05` it proves.
#[test]
fn a_violation_between_grid_instants_is_not_called_safe() {
    let (c, s) = (0.25f64.cos(), 0.25f64.sin());
    let make = |req: &str| {
        let agent = expr_agent(&["x", "y"], &[("x", "-y"), ("y", "x")]);
        scenario_of(
            agent,
            &[("x", c - 1e-4, c), ("y", -s - 1e-4, -s)],
            1.0,
            0.5,
            req,
        )
    };
    let tight = verify(&make("a.x < 0.99"), &sound()).unwrap();
    assert_ne!(tight.verdict, Verdict::Safe, "{}", tight.guarantee);
    let loose = verify(&make("a.x < 1.05"), &sound()).unwrap();
    assert_eq!(loose.verdict, Verdict::Safe, "{}", loose.guarantee);
}

/// An error sequence: the error at the `j`-th control instant.
type Plan = Box<dyn Fn(usize, &mut Rng) -> [f64; 2]>;

/// A stabilised double integrator whose controller sees the state through
/// noise `±0.05`: every run with errors inside the noise box — constant at
/// each corner of it, switching sign every period, or random — stays
/// inside the sound tube, and the tube stays bounded (the observation is
/// tied to the state it observes, so the loop does not diverge by wrapping).
#[test]
fn a_feedback_loop_through_noise_is_enclosed_for_adversarial_errors() {
    let spec_ = ExprAgentSpec {
        states: vec!["x".into(), "v".into()],
        modes: vec![ExprModeSpec {
            name: "m".into(),
            flow: vec![("x".into(), "v".into()), ("v".into(), "u".into())],
            ..Default::default()
        }],
        control: Some(versa::agents::ExprControlSpec {
            inputs: vec![("u".into(), "-2*x - 3*v".into())],
            period: Some(0.1),
        }),
        ..Default::default()
    };
    let agent = ExprAgent::new(&spec_).unwrap();
    let w = 0.05;
    let init = BoxN::from_bounds(&[("x", 0.9, 1.1), ("v", -0.1, 0.1)]).unwrap();
    let (horizon, dt) = (6.0, 0.01);
    let scn = Scenario::builder("noisy-loop")
        .agent(spec_with(
            "a",
            Arc::new(agent),
            Arc::new(NoisyBox::new(vec![w, w]).unwrap()),
            "m",
            init,
        ))
        .horizon(horizon)
        .dt(dt)
        .requirement(Requirement::always("a.x < 2").unwrap())
        .build()
        .unwrap();
    let res = verify(&scn, &sound()).unwrap();
    assert_eq!(res.verdict, Verdict::Safe, "{}", res.guarantee);
    // Error sequences: four constant corners, two switching ones, random.
    let mut rng = rng_for(11, 0);
    let mut plans: Vec<Plan> = Vec::new();
    for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        plans.push(Box::new(move |_, _| [a * w, b * w]));
    }
    plans.push(Box::new(
        move |j, _| if j % 2 == 0 { [w, w] } else { [-w, -w] },
    ));
    plans.push(Box::new(
        move |j, _| if (j / 3) % 2 == 0 { [w, -w] } else { [-w, w] },
    ));
    plans.push(Box::new(move |_, r| {
        [r.random_range(-w..=w), r.random_range(-w..=w)]
    }));
    let period = 10;
    for x0 in starts(&[(0.9, 1.1), (-0.1, 0.1)], 200, 5) {
        for plan in &plans {
            let mut x = x0.clone();
            let mut u = 0.0;
            for k in 0..(horizon / dt).round() as usize {
                if k % period == 0 {
                    let e = plan(k / period, &mut rng);
                    u = -2.0 * (x[0] + e[0]) - 3.0 * (x[1] + e[1]);
                }
                for q in 0..5 {
                    let t = (k as f64 + q as f64 / 5.0) * dt;
                    assert!(
                        inside_at(&res, t, &x, dt),
                        "start {x0:?}: {x:?} at t = {t} is outside"
                    );
                    let f = move |s: &[f64], d: &mut [f64]| {
                        d[0] = s[1];
                        d[1] = u;
                    };
                    rk4(&f, &mut x, dt / 5.0);
                }
            }
        }
    }
    let tree = res.partitions[0].tree.as_ref().unwrap();
    let tube = &tree.nodes[0].agents[0].boxes;
    let last = tube.len() - 1;
    for d in 0..2 {
        let wd = tube.hi(last)[d] - tube.lo(last)[d];
        assert!(wd < 1.0, "dimension {d} ends {wd} wide");
    }
}

/// An agent that runs on points only cannot be verified soundly: a clear
/// error naming its kind, not a silent fallback.
#[test]
fn an_agent_without_set_dynamics_is_refused_by_name() {
    struct Drift(Vec<String>);
    impl Agent for Drift {
        fn kind(&self) -> &str {
            "drift"
        }
        fn state_names(&self) -> &[String] {
            &self.0
        }
        fn dynamics(&self) -> Dynamics<'_> {
            Dynamics::Continuous(self)
        }
    }
    impl Flow for Drift {
        fn derivative(&self, _m: usize, _t: f64, _x: &[f64], _u: &[f64], dx: &mut [f64]) {
            dx[0] = 1.0;
        }
    }
    let init = BoxN::from_bounds(&[("x", 0.0, 0.1)]).unwrap();
    let scn = Scenario::builder("drift")
        .agent(spec(
            "d",
            Arc::new(Drift(vec!["x".into()])),
            "default",
            init,
        ))
        .horizon(1.0)
        .dt(0.1)
        .requirement(Requirement::always("d.x < 5").unwrap())
        .build()
        .unwrap();
    let e = verify(&scn, &sound()).unwrap_err().to_string();
    assert!(e.contains("'drift'") && e.contains("set"), "{e}");
    assert_eq!(
        verify(&scn, &VerifyOptions::default()).unwrap().verdict,
        Verdict::Safe
    );
}

/// The ARCH quadrotor (12 states, positions and velocities ±0.4): one
/// sound tube proves `x3 < 1.4`, and 1,064 runs (the 64 corners, 1,000 random starts; RK45 on a 5 times finer grid)
/// lie inside it at every grid instant.
#[test]
fn the_arch_quadrotor_is_proved_and_its_runs_are_inside() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/quadrotor-arch.json");
    let l = scenario::load(&p, &Registry::with_builtins()).unwrap();
    let res = verify(&l.scenario, &sound()).unwrap();
    assert_eq!(res.verdict, Verdict::Safe, "{}", res.guarantee);
    // The 64 corners of the six uncertain states and 1,000 random starts,
    // on a grid 5 times finer than the analysis's.
    let starts = corners_and_random(&l.scenario.init_boxes()[0], 1000, 5);
    let points = fine_runs_inside(&res, "scenarios/quadrotor-arch.json", &starts, 5);
    assert!(points >= 1064 * 2500, "{points}");
}

/// The AutoLand aircraft, a discrete plant with a saturated controller,
/// stepped in mean-value form from a box near the glide path (where the
/// controller does not saturate): 1,064 runs (corners and random) lie inside the sound tube at
/// every grid instant, and the tube stays narrow.
#[test]
fn the_discrete_aircraft_is_enclosed_near_the_glide_path() {
    let init = BoxN::from_bounds(&[
        ("x", -3001.0, -2999.0),
        ("y", -0.5, 0.5),
        ("z", 119.5, 120.5),
        ("psi", -0.001, 0.001),
        ("theta", -0.0534, -0.0514),
        ("v", 9.99, 10.01),
    ])
    .unwrap();
    let scn = Scenario::builder("autoland-near")
        .agent(spec(
            "plane",
            Arc::new(versa::agents::Aircraft::default()),
            "default",
            init,
        ))
        .horizon(20.0)
        .dt(0.1)
        .requirement(Requirement::always("plane.y < 3").unwrap())
        .build()
        .unwrap();
    let res = verify(&scn, &sound()).unwrap();
    assert_eq!(res.verdict, Verdict::Safe, "{}", res.guarantee);
    assert_eq!(res.partitions.len(), 1);
    // The 64 corners and 1,000 random starts.
    let runs: Vec<_> = corners_and_random(&scn.init_boxes()[0], 1000, 9)
        .iter()
        .map(|x0| versa::hybrid::simulate_run(&scn, std::slice::from_ref(x0), 0))
        .collect();
    let (inside, total) = common::points_inside(&res, &runs, scn.dt());
    assert_eq!(inside, total);
    assert!(total >= 1064 * 200, "{total}");
    let tube = &res.partitions[0].tree.as_ref().unwrap().nodes[0].agents[0].boxes;
    let last = tube.len() - 1;
    assert!(
        tube.hi(last)[1] - tube.lo(last)[1] < 2.0,
        "y ends {} wide",
        tube.hi(last)[1] - tube.lo(last)[1]
    );
}

/// The same aircraft 4–5 m off the centre line: the heading command
/// saturates at first and comes off its limit at different times across
/// the box, so for a while the saturation's kink lies inside the set. The
/// controller's affine form (a chord through the kink, not a slope
/// interval [0, 1]) keeps the input tied to the state: one tube, proved,
/// narrowing to the glide path, with 1,064 runs (corners and random) inside it. With the
/// mean-value form alone the verdict on this box is `unknown` (checked by
/// disabling the affine form).
#[test]
fn the_saturated_aircraft_is_proved_through_its_saturation() {
    let init = BoxN::from_bounds(&[
        ("x", -3020.0, -3017.5),
        ("y", -5.0, -3.75),
        ("z", 118.0, 122.0),
        ("psi", -0.001, 0.001),
        ("theta", -0.0534, -0.0514),
        ("v", 9.99, 10.01),
    ])
    .unwrap();
    let scn = Scenario::builder("autoland-saturated")
        .agent(spec(
            "plane",
            Arc::new(versa::agents::Aircraft::default()),
            "default",
            init,
        ))
        .horizon(30.0)
        .dt(0.1)
        .requirement(Requirement::always("plane.y > -6 && plane.y < 2").unwrap())
        .build()
        .unwrap();
    let opts = VerifyOptions {
        max_refinements: 0,
        ..sound()
    };
    let res = verify(&scn, &opts).unwrap();
    assert_eq!(res.verdict, Verdict::Safe, "{}", res.guarantee);
    // The 64 corners and 1,000 random starts.
    let runs: Vec<_> = corners_and_random(&scn.init_boxes()[0], 1000, 4)
        .iter()
        .map(|x0| versa::hybrid::simulate_run(&scn, std::slice::from_ref(x0), 0))
        .collect();
    // The runs do saturate: the heading turns at the limit π/18 rad/s.
    let turned = runs.iter().any(|r| {
        // Rows are [t, x, y, z, psi, theta, v].
        let psi = |k: usize| r.traces[0].row(k)[4];
        (psi(3) - psi(2) - std::f64::consts::PI / 18.0 * 0.1).abs() < 1e-9
    });
    assert!(turned, "no run saturates");
    let (inside, total) = common::points_inside(&res, &runs, scn.dt());
    assert_eq!(inside, total);
    let tube = &res.partitions[0].tree.as_ref().unwrap().nodes[0].agents[0].boxes;
    let last = tube.len() - 1;
    let w = tube.hi(last)[1] - tube.lo(last)[1];
    assert!(w < 0.05, "y ends {w} wide");
}

/// Half of AutoLand X01 (y ∈ [−5, 0], 30 s) as one box: the heading
/// command saturates on part of it. Unsplit, the tube's input is mostly the
/// saturation's band and the verdict is `unknown`; split where the kink is
/// straddled (`verify.sound.max_sets`), the halves get narrower inputs and
/// the box is proved without refinement, with the corners and 1,000 random
/// runs inside the tube.
#[test]
fn splitting_at_a_saturation_proves_what_one_set_cannot() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/autoland.json");
    let mut file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
    file["horizon"] = serde_json::json!(30.0);
    file["agents"][0]["init"]["y"] = serde_json::json!([-5.0, 0.0]);
    let loaded = scenario::from_str(&file.to_string(), &Registry::with_builtins()).unwrap();
    let scn = &loaded.scenario;
    assert_eq!(loaded.verify.sound.max_sets, 32, "the file's setting");
    let mut opts = VerifyOptions {
        max_refinements: 0,
        ..sound()
    };
    opts.sound.max_sets = 1;
    let one = verify(scn, &opts).unwrap();
    assert_eq!(one.verdict, Verdict::Unknown);
    opts.sound.max_sets = 32;
    let split = verify(scn, &opts).unwrap();
    assert_eq!(split.verdict, Verdict::Safe, "{}", split.guarantee);
    let runs: Vec<_> = corners_and_random(&scn.init_boxes()[0], 1000, 6)
        .iter()
        .map(|x0| versa::hybrid::simulate_run(scn, std::slice::from_ref(x0), 0))
        .collect();
    let (inside, total) = common::points_inside(&split, &runs, scn.dt());
    assert_eq!(inside, total);
    // Zero sets is no setting.
    opts.sound.max_sets = 0;
    let e = verify(scn, &opts).unwrap_err().to_string();
    assert!(e.contains("verify.sound.max_sets"), "{e}");
}

/// AutoLand with the learned perception contract of
/// `scenarios/autoland-contract.json`, from a box next to the centre line:
/// proved, and runs whose every observation lies on the contract's edges
/// (all 32 constant corners of the five observed errors, two switching
/// sequences) lie inside the tube at every grid instant, from every corner
/// of the initial box and from 1,000 random states.
#[test]
fn autoland_with_a_contract_is_proved_and_runs_at_the_contracts_edges_are_inside() {
    use versa::analysis::{scripted_scenario, AgentErrors};
    use versa::sensors::ErrorScript;
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/autoland-contract.json");
    let mut file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    file["horizon"] = serde_json::json!(30.0);
    file["agents"][0]["init"]["x"] = serde_json::json!([-3015.0, -3014.6875]);
    file["agents"][0]["init"]["y"] = serde_json::json!([-0.3125, 0.0]);
    let mut loaded = scenario::from_str(&file.to_string(), &Registry::with_builtins()).unwrap();
    loaded.learn_contract(&|_| {}).unwrap();
    let scn = &loaded.scenario;
    let opts = VerifyOptions {
        max_refinements: 0,
        ..sound()
    };
    let res = verify(scn, &opts).unwrap();
    assert_eq!(res.verdict, Verdict::Safe, "{}", res.guarantee);
    assert!(matches!(res.guarantee, Guarantee::Sound { .. }));
    let mut scripts: Vec<ErrorScript> = (0..32u32)
        .map(|c| ErrorScript {
            block: 1,
            values: vec![(0..6)
                .map(|d| if d < 5 && c >> d & 1 == 1 { 1.0 } else { -1.0 })
                .collect()],
        })
        .collect();
    for block in [1, 7] {
        scripts.push(ErrorScript {
            block,
            values: (0..400 / block)
                .map(|b| vec![if b % 2 == 0 { 1.0 } else { -1.0 }; 6])
                .collect(),
        });
    }
    let init = scn.init_boxes()[0].clone();
    let bounds: Vec<(f64, f64)> = init.intervals().iter().map(|i| (i.lo, i.hi)).collect();
    let starts = starts(&bounds, 1000, 3);
    use rayon::prelude::*;
    let mut total = 0;
    for script in &scripts {
        let errors = vec![AgentErrors {
            agent: "plane".into(),
            script: script.clone(),
        }];
        let s = scripted_scenario(scn, &errors);
        let runs: Vec<_> = starts
            .par_iter()
            .map(|x0| versa::hybrid::simulate_run(&s, std::slice::from_ref(x0), 0))
            .collect();
        let (inside, n) = common::points_inside(&res, &runs, scn.dt());
        assert_eq!(inside, n);
        total += n;
    }
    assert!(total >= 34 * 1064 * 300, "{total}");
}

/// The bouncing ball through its bounces (guards and resets on the sound
/// tubes' boxes): proved, and 1,004 runs (corners and random) lie inside the tree's tubes at every
/// grid instant.
#[test]
fn the_bouncing_ball_is_proved_through_its_bounces_and_its_runs_are_inside() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/bouncing-ball.json");
    let l = scenario::load(&p, &Registry::with_builtins()).unwrap();
    let res = verify(&l.scenario, &sound()).unwrap();
    assert_eq!(res.verdict, Verdict::Safe, "{}", res.guarantee);
    let tree = res.partitions[0].tree.as_ref().unwrap();
    assert!(tree.nodes.len() > 3, "{} nodes", tree.nodes.len());
    // Every corner and 1,000 random starts, at the grid instants (where the
    // runs switch, as the reach tree's transitions do).
    let runs: Vec<_> = corners_and_random(&l.scenario.init_boxes()[0], 1000, 4)
        .iter()
        .map(|x0| versa::hybrid::simulate_run(&l.scenario, std::slice::from_ref(x0), 0))
        .collect();
    assert!(runs.iter().all(|r| r.transitions >= 3));
    let (inside, total) = common::points_inside(&res, &runs, l.scenario.dt());
    assert_eq!(inside, total);
}

/// Laub–Loomis (ARCH-COMP, W = 0.01, 7 states, T = 20): the shipped file
/// (method `sound`) proves x4 < 4.5 with one tube, and 1,128 runs (the 128
/// corners, 1,000 random starts) lie inside it on a 5 times finer grid.
#[test]
fn laub_loomis_is_proved_and_its_runs_are_inside() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/laub-loomis.json");
    let l = scenario::load(&p, &Registry::with_builtins()).unwrap();
    assert_eq!(l.verify.method, "sound");
    let res = verify(&l.scenario, &l.verify).unwrap();
    assert_eq!(res.verdict, Verdict::Safe, "{}", res.guarantee);
    assert_eq!(res.partitions.len(), 1);
    // All 128 corners and 1,000 random starts, on a grid 5 times finer.
    let starts = corners_and_random(&l.scenario.init_boxes()[0], 1000, 8);
    let points = fine_runs_inside(&res, "scenarios/laub-loomis.json", &starts, 5);
    assert!(points >= 1128 * 5000, "{points}");
}

/// A validated Taylor step may span many analysis steps
/// (`verify.sound.taylor_steps`): the tube still has a box per analysis
/// step, every run stays inside it between grid instants too, and it is
/// at most twice as wide at the end as with one Taylor step per analysis
/// step (measured: 1.6 times on Laub–Loomis with 64).
#[test]
fn long_taylor_steps_keep_a_box_per_analysis_step_and_their_runs_inside() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/laub-loomis.json");
    let l = scenario::load(&p, &Registry::with_builtins()).unwrap();
    let run = |steps: usize| {
        let mut opts = l.verify.clone();
        opts.sound.taylor_steps = steps;
        verify(&l.scenario, &opts).unwrap()
    };
    let (short, long) = (run(1), run(64));
    assert_eq!(long.verdict, Verdict::Safe, "{}", long.guarantee);
    let tube = |r: &VerifyResult| {
        r.partitions[0].tree.as_ref().unwrap().nodes[0].agents[0]
            .boxes
            .clone()
    };
    let (ts, tl) = (tube(&short), tube(&long));
    assert_eq!(ts.len(), tl.len());
    assert_eq!(tl.len(), (20.0 / l.scenario.dt()).round() as usize);
    let last = tl.len() - 1;
    let width = |t: &versa::reach::Tube| t.hi(last)[3] - t.lo(last)[3];
    assert!(
        width(&tl) <= 2.0 * width(&ts),
        "{} vs {}",
        width(&tl),
        width(&ts)
    );
    let starts = corners_and_random(&l.scenario.init_boxes()[0], 200, 9);
    let points = fine_runs_inside(&long, "scenarios/laub-loomis.json", &starts, 5);
    assert!(points >= 328 * 5000, "{points}");
}

/// A long Taylor step that fails part-way (here `ẏ = sqrt(1.025 − x)` is
/// undefined one step after `x ≥ 0.995` holds on a whole box) is retried one
/// analysis step at a time, so the boxes before the failing step are kept
/// and the guard that ends the mode there is seen: `safe`, not `unknown`.
#[test]
fn a_long_step_that_fails_part_way_keeps_the_boxes_before_it() {
    let text = r#"{
      "name": "edge", "horizon": 2.0, "dt": 0.01,
      "agents": [ { "id": "a", "kind": "expr", "states": ["x", "y"], "mode": "go",
        "modes": {
          "go": { "flow": { "x": "1", "y": "sqrt(1.025 - x)" },
                  "transitions": [ { "to": "stop", "guard": "x >= 0.995" } ] },
          "stop": { "flow": { "x": "0", "y": "0" } } },
        "init": { "x": [0.0, 0.01], "y": 0.0 } } ],
      "requirement": { "always": "a.y < 100" },
      "verify": { "method": "sound", "sound": { "taylor_steps": 4 } }
    }"#;
    let l = scenario::from_str(text, &Registry::with_builtins()).unwrap();
    let res = verify(&l.scenario, &l.verify).unwrap();
    assert_eq!(res.verdict, Verdict::Safe, "{}", res.guarantee);
    let tree = res.partitions[0].tree.as_ref().unwrap();
    assert_eq!(tree.nodes.len(), 2);
    assert_eq!(tree.nodes[0].agents[0].boxes.len(), 101);
}

/// A flow that reads `t` (`ẋ = −x + sin 3t`, `ẏ = x·cos t`): the Taylor
/// coefficients carry the time as a series too, so 500 runs integrated
/// finely stay inside the tube at and between grid instants.
#[test]
fn a_flow_that_reads_the_time_is_enclosed() {
    let agent = expr_agent(&["x", "y"], &[("x", "-x + sin(3*t)"), ("y", "x*cos(t)")]);
    let dt = 0.05;
    let scn = scenario_of(
        agent,
        &[("x", 0.5, 0.7), ("y", -0.1, 0.1)],
        6.0,
        dt,
        "a.x < 10",
    );
    let res = verify(&scn, &sound()).unwrap();
    assert_eq!(res.verdict, Verdict::Safe, "{}", res.guarantee);
    let fine = 10;
    for x0 in starts(&[(0.5, 0.7), (-0.1, 0.1)], 500, 13) {
        let mut x = x0.clone();
        let mut t = 0.0;
        for j in 0..=(6.0 / dt) as usize * fine {
            let tj = j as f64 * dt / fine as f64;
            assert!(
                inside_at(&res, tj, &x, dt),
                "start {x0:?}: {x:?} at t = {tj} is outside"
            );
            let h = dt / fine as f64 / 10.0;
            for _ in 0..10 {
                // Classical RK4 with the stages' own times.
                let f = |tt: f64, s: &[f64]| [-s[0] + (3.0 * tt).sin(), s[0] * tt.cos()];
                let k1 = f(t, &x);
                let k2 = f(
                    t + h / 2.0,
                    &[x[0] + h / 2.0 * k1[0], x[1] + h / 2.0 * k1[1]],
                );
                let k3 = f(
                    t + h / 2.0,
                    &[x[0] + h / 2.0 * k2[0], x[1] + h / 2.0 * k2[1]],
                );
                let k4 = f(t + h, &[x[0] + h * k3[0], x[1] + h * k3[1]]);
                for i in 0..2 {
                    x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
                t += h;
            }
        }
    }
}

/// DroneRace with the ideal sensor: the 12-state quadrotor through its four
/// gates (mode switches on the gates' planes, the heading error wrapped on
/// sets), proved with one partition, and 1,064 runs (the corners and 1,000
/// random starts) lie inside the tree's tubes.
#[test]
fn drone_race_is_proved_through_its_gates_and_its_runs_are_inside() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/droneracing.json");
    let l = scenario::load(&p, &Registry::with_builtins()).unwrap();
    let opts = VerifyOptions {
        max_refinements: 0,
        ..sound()
    };
    let res = verify(&l.scenario, &opts).unwrap();
    assert_eq!(res.verdict, Verdict::Safe, "{}", res.guarantee);
    let tree = res.partitions[0].tree.as_ref().unwrap();
    assert!(tree.nodes.len() >= 5, "{} nodes", tree.nodes.len());
    // The 64 corners of the six uncertain states and 1,000 random starts.
    use rayon::prelude::*;
    let runs: Vec<_> = corners_and_random(&l.scenario.init_boxes()[0], 1000, 6)
        .par_iter()
        .map(|x0| versa::hybrid::simulate_run(&l.scenario, std::slice::from_ref(x0), 0))
        .collect();
    assert!(runs.iter().all(|r| r.transitions == 4));
    let (inside, total) = common::points_inside(&res, &runs, l.scenario.dt());
    assert_eq!(inside, total);
}
