//! A tube fitted to the sampled traces of one reach: DryVR's bloat, the
//! boxes, and each box widened by the sampled excursions between instants.

use super::dryvr::{self, DryvrOptions, SamplePlan, TraceHulls};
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
) -> Fit {
    let mut stream = FitStream::new(plan, init, n, k0, dt, opts, traces[0].len() / n);
    stream.push(traces, most);
    stream.finish()
}

/// A tube fitted block by block as its samples are simulated: every
/// estimate but the fit over time is per instant, so only the instants'
/// bloat and the traces' hulls are kept, not the traces. The result is the
/// one [`fit`] gives on the whole traces, bit for bit.
pub(super) struct FitStream<'p> {
    plan: &'p SamplePlan,
    radii: Vec<f64>,
    /// The pairs of samples of the pairwise estimate, for every block.
    pairing: dryvr::Pairing<'p>,
    n: usize,
    k0: usize,
    dt: f64,
    opts: &'p DryvrOptions,
    /// The raw bloat of the instants so far (flat, `n` per instant).
    df: Vec<f64>,
    hulls: TraceHulls,
    /// The largest excursion of each step so far (`2n` per step).
    most: Vec<f64>,
    /// Instants taken so far.
    instants: usize,
    /// The first instant at which some trace is not finite.
    diverged: Option<usize>,
}

impl<'p> FitStream<'p> {
    /// An empty fit for the samples of `plan` from `init` (`n` state
    /// values per row), starting at grid index `k0`, with room for
    /// `instants` instants (the tube's boxes are kept in that room).
    pub fn new(
        plan: &'p SamplePlan,
        init: &BoxN,
        n: usize,
        k0: usize,
        dt: f64,
        opts: &'p DryvrOptions,
        instants: usize,
    ) -> FitStream<'p> {
        let room = instants * n;
        let radii = init.radius();
        let starts: Vec<&[f64]> = plan.points.iter().map(Vec::as_slice).collect();
        let pairing = dryvr::Pairing::new(&starts, &radii, &plan.axis_pairs, &plan.designed);
        FitStream {
            plan,
            radii,
            pairing,
            n,
            k0,
            dt,
            opts,
            df: Vec::with_capacity(room),
            hulls: TraceHulls {
                centre: Vec::with_capacity(room),
                lo: Vec::with_capacity(room),
                hi: Vec::with_capacity(room),
            },
            most: Vec::with_capacity(2 * room.saturating_sub(n)),
            instants: 0,
            diverged: None,
        }
    }

    /// Whether more rows are wanted: no trace has become non-finite yet.
    pub fn wants_more(&self) -> bool {
        self.diverged.is_none()
    }

    /// Add the next rows of every trace (each flat, `n` per instant, the
    /// same count each; the first block starts at the initial instant) and
    /// the largest excursion of their steps (`2n` per step).
    pub fn push(&mut self, block: &[Vec<f64>], most: &[f64]) {
        if self.diverged.is_some() {
            return;
        }
        let n = self.n;
        self.most.extend_from_slice(most);
        let rows = block[0].len() / n;
        let finite = block
            .iter()
            .map(|tr| {
                tr.chunks(n)
                    .position(|s| s.iter().any(|v| !v.is_finite()))
                    .unwrap_or(rows)
            })
            .min()
            .unwrap_or(rows);
        if finite < rows {
            self.diverged = Some(self.instants + finite);
        }
        if finite == 0 {
            return;
        }
        let cut: Vec<Vec<f64>>;
        let used: &[Vec<f64>] = if finite < rows {
            cut = block.iter().map(|t| t[..finite * n].to_vec()).collect();
            &cut
        } else {
            block
        };
        let raw = dryvr::raw_bloat(
            used,
            n,
            n,
            &self.pairing,
            &self.plan.axis_pairs,
            &self.plan.designed,
            self.instants == 0,
        );
        self.df.extend_from_slice(&raw);
        self.hulls.extend(&dryvr::trace_hulls(used, n, n));
        self.instants += finite;
    }

    /// The tube, the grid index of divergence and, without divergence, the
    /// box reached at the last instant.
    pub fn finish(self) -> Fit {
        let FitStream {
            radii,
            n,
            k0,
            dt,
            opts,
            mut df,
            hulls,
            most,
            instants,
            diverged,
            ..
        } = self;
        let diverged = diverged.map(|f| k0 + f);
        if instants < 2 {
            return (Tube::empty(k0, dt, n), diverged, None);
        }
        dryvr::finish_bloat(&mut df, n, &radii, opts);
        let end = diverged.is_none().then(|| dryvr::hull_end(&hulls, &df, n));
        let (mut lo, mut hi) = dryvr::hull_boxes(hulls, &df, n);
        widen_by_excursions(&mut lo, &mut hi, &most, n, instants - 1);
        (Tube::from_flat(k0, dt, n, lo, hi), diverged, end)
    }
}
