//! A tube fitted to the sampled traces of one reach: DryVR's bloat, the
//! boxes, and each box widened by the sampled excursions between instants.

use super::dryvr::{self, DryvrOptions, SamplePlan};
use super::sweep::EXCURSION_FACTOR;
use super::tube::Tube;
use crate::geom::BoxN;

/// A fitted tube, the grid index of divergence and, without divergence, the
/// box reached at the last instant.
pub(super) type Fit = (Tube, Option<usize>, Option<Corners>);

/// A box as its lower and upper corners.
pub(super) type Corners = (Vec<f64>, Vec<f64>);

/// Widen each of the first `steps` boxes (flat, `n` per box) by the largest
/// sampled excursion between its instants (`most`: `2n` per step, `n` upward
/// then `n` downward, the maximum over the samples), times [`EXCURSION_FACTOR`].
fn widen_by_excursions(lo: &mut [f64], hi: &mut [f64], most: &[f64], n: usize, steps: usize) {
    for k in 0..steps.min(most.len() / (2 * n)) {
        let row = &most[2 * n * k..2 * n * (k + 1)];
        for j in 0..n {
            hi[k * n + j] += EXCURSION_FACTOR * row[j];
            lo[k * n + j] -= EXCURSION_FACTOR * row[n + j];
        }
    }
}

/// Fit a tube to sampled traces of `n` state values per step (the plan's
/// points may have more dimensions: observation errors); traces are cut
/// before the first non-finite value. Also returns the grid index of
/// divergence and, without divergence, the box reached at the last instant.
#[allow(clippy::too_many_arguments)]
pub(super) fn fit(
    traces: &[Vec<f64>],
    most: &[f64],
    plan: &SamplePlan,
    init: &BoxN,
    n: usize,
    k0: usize,
    dt: f64,
    opts: &DryvrOptions,
) -> (Tube, Option<usize>, Option<Corners>) {
    let steps = traces[0].len() / n;
    let finite_steps = traces
        .iter()
        .map(|tr| {
            tr.chunks(n)
                .position(|s| s.iter().any(|v| !v.is_finite()))
                .unwrap_or(steps)
        })
        .min()
        .unwrap_or(steps);
    let diverged = (finite_steps < steps).then_some(k0 + finite_steps);
    if finite_steps < 2 {
        return (Tube::empty(k0, dt, n), diverged, None);
    }
    let cut: Vec<Vec<f64>>;
    let used: &[Vec<f64>] = if finite_steps < steps {
        cut = traces
            .iter()
            .map(|t| t[..finite_steps * n].to_vec())
            .collect();
        &cut
    } else {
        traces
    };
    let starts: Vec<&[f64]> = plan.points.iter().map(Vec::as_slice).collect();
    let df = dryvr::bloat_designed(
        used,
        n,
        n,
        &starts,
        &init.radius(),
        &plan.axis_pairs,
        &plan.designed,
        opts,
    );
    let (mut lo, mut hi) = dryvr::boxes(used, &df, n, n);
    widen_by_excursions(&mut lo, &mut hi, most, n, finite_steps - 1);
    let tube = Tube::from_flat(k0, dt, n, lo, hi);
    let end = diverged.is_none().then(|| dryvr::end_box(used, &df, n, n));
    (tube, diverged, end)
}
