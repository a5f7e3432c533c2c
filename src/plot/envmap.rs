//! DaRePC's environment map (the paper's Fig. 2, left): the cells of E0 over
//! two environment parameters; removed cells blank, kept cells coloured by
//! the final contract's conformance on their samples, the nominal cell
//! outlined, and a counterexample's environment set outlined in yellow.

use super::heatmap::{draw_grid, Grid};
use super::PlotError;
use crate::analysis::darepc::{EnvironmentResult, SetCounterexample};

/// The environment map as an SVG string (two environment parameters only).
pub fn environment_map_svg(
    env: &EnvironmentResult,
    counterexample: Option<&SetCounterexample>,
    title: &str,
) -> Result<String, PlotError> {
    let [na, nb] = env.counts[..] else {
        return Err(PlotError::Draw(format!(
            "the environment map needs two environment parameters, this one has {}",
            env.counts.len()
        )));
    };
    let edges = |k: usize, n: usize| -> Vec<f64> {
        let mut e: Vec<f64> = (0..n)
            .map(|j| {
                let mut index = [0; 2];
                index[k] = j;
                env.cells[index[0] * nb + index[1]].bounds.get(k).lo
            })
            .collect();
        e.push(env.bounds.get(k).hi);
        e
    };
    let (edges_a, edges_b) = (edges(0, na), edges(1, nb));
    // The grid is row-major over (a, b); the drawing wants rows of b.
    let to_draw = |flat: usize| {
        let (i, j) = (flat / nb, flat % nb);
        j * na + i
    };
    let mut values = vec![None; na * nb];
    for (flat, c) in env.cells.iter().enumerate() {
        if c.removed_at.is_none() {
            values[to_draw(flat)] = Some(c.conformance.unwrap_or(f64::NAN));
        }
    }
    let finite: Vec<f64> = values
        .iter()
        .flatten()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let lo = if lo.is_finite() {
        (lo * 20.0).floor() / 20.0
    } else {
        0.0
    };
    let lo = lo.min(0.95);
    let scale = move |v: f64| (v - lo) / (1.0 - lo);
    let text = |v: f64| format!("{:.0}", 100.0 * v);
    let highlight: Vec<usize> = counterexample
        .map(|c| c.cells.iter().map(|&f| to_draw(f)).collect())
        .unwrap_or_default();
    let nominal = env
        .cells
        .iter()
        .position(|c| c.nominal)
        .map(to_draw)
        .unwrap_or(0);
    let names = env.bounds.names();
    draw_grid(&Grid {
        title,
        names: [names[0].as_str(), names[1].as_str()],
        edges_a: &edges_a,
        edges_b: &edges_b,
        values,
        scale: &scale,
        text: &text,
        bar: (format!("{:.0}%", 100.0 * lo), "100%".into()),
        footer: "kept cells: conformance (%) of their training samples to the final contract; blank: removed by ShrinkEnv".into(),
        nominal,
        highlight: (highlight, "counterexample's Ẽ"),
    })
}
