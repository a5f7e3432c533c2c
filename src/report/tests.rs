//! Compact result files: merged tubes, thinned traces, round trips.

use std::sync::Arc;

use super::*;
use crate::agents::VanDerPol;
use crate::analysis::{simulate, verify, SimulateOptions, VerifyOptions};
use crate::expr::Expr;
use crate::geom::BoxN;
use crate::hybrid::AgentSpec;
use crate::plot::{render_svg, PlotOptions};
use crate::reach::RequirementItem;
use crate::sensors::Ideal;

fn vdp_scenario(dt: f64) -> Scenario {
    let init = BoxN::from_bounds(&[("x", 1.25, 1.55), ("y", 2.35, 2.45)]).unwrap();
    Scenario::builder("vanderpol")
        .agent(AgentSpec {
            id: "osc".into(),
            agent: Arc::new(VanDerPol::new(1.0)),
            sensor: Arc::new(Ideal),
            mode: "default".into(),
            init,
        })
        .horizon(3.0)
        .dt(dt)
        .requirement(Requirement {
            items: vec![RequirementItem::Always(
                Expr::parse("osc.y < 2.75").unwrap(),
            )],
        })
        .build()
        .unwrap()
}

/// The full-detail report of Van der Pol at step `dt`, with the scenario.
fn vdp(dt: f64) -> (Scenario, Report) {
    let scn = vdp_scenario(dt);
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
            runs: 5,
            seed: Some(1),
        },
    )
    .runs;
    let r = Report::from_verify(&scn, res, &runs);
    (scn, r)
}

fn tubes(r: &Report) -> Vec<&StoredTube> {
    r.partitions
        .iter()
        .filter_map(|p| p.tree.as_ref())
        .flat_map(|t| &t.nodes)
        .flat_map(|n| &n.agents)
        .map(|a| &a.boxes)
        .collect()
}

#[test]
fn a_large_tube_is_stored_with_at_most_n_boxes_that_enclose_it() {
    let (_, mut r) = vdp(0.01);
    // A tube of 100 000 grid boxes in place of the computed one.
    let mut big = StoredTube::empty(2);
    for k in 0..100_000 {
        let t = k as f64 * 1e-4;
        let (x, y) = ((10.0 * t).sin(), (3.0 * t).cos());
        big.push([t, t + 1e-4], &[x - 0.01, y - 0.02], &[x + 0.01, y + 0.02])
            .unwrap();
    }
    r.scenario.dt = 1e-4;
    let node = &mut r.partitions[0].tree.as_mut().unwrap().nodes[0];
    node.agents[0].boxes = big.clone();
    let full = json::to_string(&r).unwrap().len();
    r.compact(Detail::COMPACT);
    let stored = &r.partitions[0].tree.as_ref().unwrap().nodes[0].agents[0];
    assert!(stored.boxes.len() <= 300, "{}", stored.boxes.len());
    assert!(stored.boxes.len() >= 295, "{}", stored.boxes.len());
    assert_eq!(stored.merged_from, Some(100_000));
    for i in 0..big.len() {
        let (a, b) = big.time(i);
        let m = stored.boxes.during(a, b);
        assert!(
            m.clone().any(|j| {
                let (c, d) = stored.boxes.time(j);
                c <= a
                    && b <= d
                    && (0..2).all(|s| {
                        stored.boxes.lo(j)[s] <= big.lo(i)[s]
                            && big.hi(i)[s] <= stored.boxes.hi(j)[s]
                    })
            }),
            "box {i}"
        );
    }
    let text = json::to_string(&r).unwrap();
    assert!(text.len() * 100 < full, "{} bytes of {full}", text.len());
    assert_eq!(r.detail, Detail::COMPACT);
    let back = Report::from_json(&text).unwrap();
    assert_eq!(json::to_string(&back).unwrap(), text);
}

#[test]
fn a_compact_result_round_trips_plots_the_same_and_keeps_the_simulations() {
    let (scn, full) = vdp(0.002);
    let n = tubes(&full)[0].len();
    assert_eq!(n, 1500);
    let mut r = full.clone();
    r.compact(Detail {
        tube_boxes: Some(100),
        trace_points: Some(200),
    });
    assert!(tubes(&r).iter().all(|t| t.len() <= 100));
    assert!(r
        .traces
        .iter()
        .all(|t| t.points.len() <= 200 && t.points.len() == t.modes.len()));
    assert_eq!(r.traces[0].thinned_from, Some(1501));
    let text = json::to_string(&r).unwrap();
    assert!(text.contains("\"merged_from\": 1500"));
    assert!(text.contains("\"detail\": {\n    \"tube_boxes\": 100,"));
    let back = Report::from_json(&text).unwrap();
    assert_eq!(json::to_string(&back).unwrap(), text);
    let (x, y) = crate::plot::default_axes(&r);
    for opts in [
        PlotOptions::default(),
        PlotOptions {
            x,
            y,
            ..PlotOptions::default()
        },
    ] {
        let a = render_svg(&r, &opts).unwrap();
        assert_eq!(a, render_svg(&back, &opts).unwrap());
    }
    // Fresh simulations lie in the merged tubes as they did in the full ones.
    let sims = simulate(
        &scn,
        &SimulateOptions {
            runs: 20,
            seed: Some(5),
        },
    )
    .runs;
    let (inside, total) = back.points_in_tubes(&sims);
    assert_eq!(full.points_in_tubes(&sims), (total, total));
    assert_eq!(inside, total);
    // Compacting again only tightens the bounds it records.
    let mut again = back.clone();
    again.compact(Detail::COMPACT);
    assert_eq!(again.detail.tube_boxes, Some(100));
    assert_eq!(
        again.partitions[0].tree.as_ref().unwrap().nodes[0].agents[0].merged_from,
        Some(1500)
    );
}

#[test]
fn old_full_detail_files_are_read() {
    let scn = vdp_scenario(0.01);
    let res = verify(
        &scn,
        &VerifyOptions {
            max_refinements: 0,
            ..Default::default()
        },
    )
    .unwrap();
    // The engine's own serialisation of its partitions, pretty-printed as before.
    let old_partitions = serde_json::to_value(&res.partitions).unwrap();
    let r = Report::from_verify(&scn, res, &[]);
    let mut v = serde_json::to_value(&r).unwrap();
    v.as_object_mut().unwrap().remove("detail");
    v["partitions"] = old_partitions;
    let text = serde_json::to_string_pretty(&v).unwrap();
    let back = Report::from_json(&text).unwrap();
    assert_eq!(back.detail, Detail::FULL);
    assert_eq!(
        serde_json::to_value(&back.partitions).unwrap(),
        serde_json::to_value(&r.partitions).unwrap()
    );
    assert_eq!(tubes(&back)[0].len(), 300);
}

#[test]
fn nodes_merge_their_agents_over_the_same_spans() {
    let (_, mut r) = vdp(0.01);
    let node = &mut r.partitions[0].tree.as_mut().unwrap().nodes[0];
    let mut other = node.agents[0].clone();
    other.agent = "twin".into();
    // A shorter tube from a later grid index.
    let t = &node.agents[0].boxes;
    let mut late = StoredTube::empty(2);
    for i in 37..t.len() {
        late.push([t.time(i).0, t.time(i).1], t.lo(i), t.hi(i))
            .unwrap();
    }
    other.boxes = late;
    node.agents.push(other);
    node.merge_tubes(30);
    let (a, b) = (&node.agents[0].boxes, &node.agents[1].boxes);
    assert!(a.len() <= 30 && b.len() <= 30);
    // Every span of the shorter tube but its first is a span of the longer.
    for i in 1..b.len() {
        assert!((0..a.len()).any(|j| a.time(j) == b.time(i)), "span {i}");
    }
}

#[test]
fn diverged_rows_are_dropped_so_the_file_reads_back() {
    let (_, mut r) = vdp(0.01);
    r.traces[0].points.last_mut().unwrap()[1] = f64::NAN;
    let before = r.traces[0].points.len();
    r.compact(Detail::FULL);
    assert_eq!(r.traces[0].points.len(), before - 1);
    assert_eq!(r.traces[0].modes.len(), before - 1);
    assert!(Report::from_json(&json::to_string(&r).unwrap()).is_ok());
    // Old files with null in a trace read the null as NaN.
    let mut v = serde_json::to_value(&r).unwrap();
    v["traces"][0]["points"][0][1] = serde_json::Value::Null;
    let back = Report::from_json(&v.to_string()).unwrap();
    assert!(back.traces[0].points[0][1].is_nan());
}
