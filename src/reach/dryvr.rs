//! DryVR-style discrepancy: bloat a centre simulation by sensitivities
//! estimated from sample simulations.
//!
//! For each dimension `j` and grid time `t_k` the bloat `df_j(t_k)` is the
//! larger of two estimates:
//!
//! * the DryVR pairwise estimate: over every pair of sampled traces,
//!   `|x_a,j(t_k) − x_b,j(t_k)| / ‖(x_a(0) − x_b(0)) ⊘ ρ‖_∞` (ρ the initial
//!   radii, zeros replaced by 1), which is `r_j · s_j(t_k)` in Verse's terms;
//! * (with axis samples) the sensitivity-matrix estimate
//!   `Σ_i |x_j(t_k; c + r_i e_i) − x_j(t_k; c − r_i e_i)| / 2`, which is exact
//!   for linear flows and captures the corner-to-corner growth that random
//!   pairs miss.
//!
//! `Pointwise` uses `df` as it is (Verse's `PW`); `PiecewiseExp` replaces
//! `ln(df_j/ρ_j)` by its upper convex hull over time (Verse's `GLOBAL`), which
//! bounds every sampled sensitivity by a piecewise exponential. At `t_0` the
//! bloat is the initial radius exactly. A zero-width dimension is bloated in
//! absolute units, so other dimensions' effect on it is kept. Box `k` is the
//! hull of `c ± df` at both ends of `[t_k, t_{k+1}]` and of every sampled
//! trace at both ends, so every training trace lies in the tube by construction.

use rand::Rng as _;
use serde::{Deserialize, Serialize};

use crate::geom::{BoxN, Rng};

/// The bloating function fitted to the sensitivities.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Bloat {
    /// Upper convex hull of log-sensitivity over time (Verse `GLOBAL`).
    #[default]
    PiecewiseExp,
    /// The sensitivity at each time (Verse `PW`).
    Pointwise,
}

/// Settings of the DryVR reach method.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DryvrOptions {
    /// Bloating function.
    pub bloat: Bloat,
    /// Uniformly random initial points (besides the centre and axis points).
    pub random_samples: usize,
    /// Also simulate `c ± r_i e_i` for every non-degenerate dimension and use
    /// the sensitivity-matrix estimate.
    pub axis_samples: bool,
    /// Also simulate the box's corners when there are at most this many (0: never).
    pub corner_limit: usize,
    /// Also simulate this many random corners (every dimension at one of its
    /// bounds, drawn independently): extreme combinations that uniform points
    /// almost never reach in many dimensions.
    pub random_corners: usize,
    /// Multiply every bloat by this factor (≥ 1).
    pub factor: f64,
    /// When set with `delta`, `random_samples` is raised to `⌈ln(1/δ)/ε⌉`.
    pub epsilon: Option<f64>,
    /// Set-valued sensors: control periods per reach segment (one
    /// observation error per period; see `closed_loop`).
    pub segment_periods: usize,
    /// See `epsilon`.
    pub delta: Option<f64>,
    /// Set-valued sensors: add designed observation-error sequences to each
    /// segment's samples (constant and switching corners, block pairs; see
    /// `reach::adversary`).
    pub designed_errors: bool,
    /// Set-valued sensors without axis samples: blocks of instants per
    /// segment for the designed block pairs.
    pub error_blocks: usize,
}

impl Default for DryvrOptions {
    fn default() -> Self {
        DryvrOptions {
            bloat: Bloat::PiecewiseExp,
            random_samples: 10,
            axis_samples: true,
            corner_limit: 16,
            random_corners: 10,
            factor: 1.0,
            epsilon: None,
            segment_periods: 20,
            delta: None,
            designed_errors: true,
            error_blocks: 10,
        }
    }
}

impl DryvrOptions {
    /// Verse's own configuration: centre plus 10 random points, pairwise estimate only.
    pub fn verse(bloat: Bloat) -> DryvrOptions {
        DryvrOptions {
            bloat,
            random_samples: 10,
            axis_samples: false,
            corner_limit: 0,
            random_corners: 0,
            factor: 1.0,
            epsilon: None,
            segment_periods: 20,
            delta: None,
            designed_errors: true,
            error_blocks: 10,
        }
    }

    /// Number of random samples, after the (ε, δ) rule.
    pub fn random_count(&self) -> usize {
        match (self.epsilon, self.delta) {
            (Some(e), Some(d)) => self
                .random_samples
                .max(((1.0 / d).ln() / e).ceil() as usize),
            _ => self.random_samples,
        }
    }

    /// Check the settings; the message names the bad one.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.factor.is_finite() && self.factor >= 1.0) {
            return Err(format!("factor must be >= 1, got {}", self.factor));
        }
        if let Some(e) = self.epsilon {
            if !(e > 0.0 && e < 1.0) {
                return Err(format!("epsilon must be in (0, 1), got {e}"));
            }
        }
        if let Some(d) = self.delta {
            if !(d > 0.0 && d < 1.0) {
                return Err(format!("delta must be in (0, 1), got {d}"));
            }
        }
        if self.epsilon.is_some() != self.delta.is_some() {
            return Err("epsilon and delta must be given together".into());
        }
        if self.segment_periods == 0 {
            return Err("segment_periods must be at least 1".into());
        }
        if self.error_blocks == 0 {
            return Err("error_blocks must be at least 1".into());
        }
        if self.random_count() > MAX_RANDOM_SAMPLES {
            return Err(format!(
                "epsilon and delta ask for {} random samples per tube; at most {MAX_RANDOM_SAMPLES} are allowed",
                self.random_count()
            ));
        }
        Ok(())
    }
}

/// The initial points to simulate: index 0 is the centre.
#[derive(Clone, Debug)]
pub struct SamplePlan {
    /// Initial points.
    pub points: Vec<Vec<f64>>,
    /// `(dimension, index of c + r e_i, index of c − r e_i)`.
    pub axis_pairs: Vec<(usize, usize, usize)>,
    /// Designed observation-error sequences (set-valued sensors), if any.
    pub designed: Designed,
}

/// Sample points of a set-valued reach that carry a designed observation-error
/// sequence from the centre state (see `reach::adversary`): their effect is
/// added to the state's in the sensitivity estimate (superposition).
#[derive(Clone, Debug, Default)]
pub struct Designed {
    /// Number of leading dimensions that are the state (the rest are errors).
    pub state_dims: usize,
    /// `(index of +block, index of −block)`: one observed dimension's error
    /// at its upper (lower) bound over one block of instants, centred elsewhere.
    pub block_pairs: Vec<(usize, usize)>,
    /// Indices of error sequences at corners of the error boxes (constant
    /// sign patterns, and patterns that switch sign).
    pub corners: Vec<usize>,
}

impl Designed {
    fn contains(&self, i: usize) -> bool {
        self.corners.contains(&i) || self.block_pairs.iter().any(|&(p, m)| p == i || m == i)
    }
}

/// Choose the initial points for a box.
pub fn sample_plan(init: &BoxN, opts: &DryvrOptions, rng: &mut Rng) -> SamplePlan {
    let c = init.centre();
    let r = init.radius();
    let mut points = vec![c.clone()];
    let mut axis_pairs = Vec::new();
    if opts.axis_samples {
        for i in 0..c.len() {
            if r[i] > 0.0 {
                let mut p = c.clone();
                let mut m = c.clone();
                p[i] = init.get(i).hi;
                m[i] = init.get(i).lo;
                axis_pairs.push((i, points.len(), points.len() + 1));
                points.push(p);
                points.push(m);
            }
        }
    }
    if opts.corner_limit > 0 {
        if let Some(v) = init.vertices(opts.corner_limit) {
            if v.len() > 1 {
                points.extend(v);
            }
        }
    }
    let all_corners = opts.corner_limit > 0
        && init
            .vertices(opts.corner_limit)
            .is_some_and(|v| v.len() > 1);
    if !all_corners {
        for _ in 0..opts.random_corners {
            let p: Vec<f64> = init
                .intervals()
                .iter()
                .map(|iv| if rng.random::<bool>() { iv.hi } else { iv.lo })
                .collect();
            points.push(p);
        }
    }
    for _ in 0..opts.random_count() {
        points.push(init.sample_uniform(rng));
    }
    SamplePlan {
        points,
        axis_pairs,
        designed: Designed::default(),
    }
}

/// Most random samples per tube that the (ε, δ) rule may ask for.
pub const MAX_RANDOM_SAMPLES: usize = 100_000;

const SENS_FLOOR: f64 = 1e-6;
const DIST_EPS: f64 = 1e-10;

/// Above this many sample traces, the pairwise estimate only uses pairs with
/// at least one non-axis sample (the axis samples' coupling is covered by the
/// sensitivity-matrix estimate); below it, every pair.
pub const ALL_PAIRS_LIMIT: usize = 64;

/// The bloat `df` (flat, `steps × n_out`) of the first `n_out` dimensions,
/// from sampled traces (each flat with `n` values per step, trace 0 the centre).
pub fn bloat(
    traces: &[Vec<f64>],
    n: usize,
    n_out: usize,
    radii: &[f64],
    axis_pairs: &[(usize, usize, usize)],
    opts: &DryvrOptions,
) -> Vec<f64> {
    let starts: Vec<&[f64]> = traces.iter().map(|t| &t[..n]).collect();
    bloat_from(traces, n, n_out, &starts, radii, axis_pairs, opts)
}

/// As [`bloat`], with each trace's initial point given apart (`starts`,
/// one value per entry of `radii`) rather than read from its first row: for
/// sampled dimensions that are constant along a trace (observation errors),
/// which the traces then need not carry.
pub fn bloat_from(
    traces: &[Vec<f64>],
    n: usize,
    n_out: usize,
    starts: &[&[f64]],
    radii: &[f64],
    axis_pairs: &[(usize, usize, usize)],
    opts: &DryvrOptions,
) -> Vec<f64> {
    bloat_designed(
        traces,
        n,
        n_out,
        starts,
        radii,
        axis_pairs,
        &Designed::default(),
        opts,
    )
}

/// As [`bloat_from`], with designed observation-error samples: the bloat is
/// the larger of the pairwise estimate and the sum of the state's
/// sensitivity (its axis pairs, or the pairwise estimate over the other
/// samples when there are none) and the error sequence's (the largest of:
/// the error axis pairs summed, the designed block pairs summed, the designed
/// corners' distance from the centre). For a linear loop the sum is the exact
/// worst case over the state box and every error sequence that is constant
/// on the blocks (or on each instant, with error axis pairs).
#[allow(clippy::too_many_arguments)]
pub fn bloat_designed(
    traces: &[Vec<f64>],
    n: usize,
    n_out: usize,
    starts: &[&[f64]],
    radii: &[f64],
    axis_pairs: &[(usize, usize, usize)],
    designed: &Designed,
    opts: &DryvrOptions,
) -> Vec<f64> {
    let steps = traces[0].len() / n;
    let rho: Vec<f64> = radii
        .iter()
        .map(|&r| if r > 0.0 { r } else { 1.0 })
        .collect();
    let mut df = vec![0.0; steps * n_out];
    let is_axis: Vec<bool> = {
        let mut v = vec![false; traces.len()];
        for &(_, p, m) in axis_pairs {
            v[p] = true;
            v[m] = true;
        }
        v
    };
    let is_designed: Vec<bool> = (0..traces.len()).map(|i| designed.contains(i)).collect();
    let any_designed = is_designed.iter().any(|&d| d);
    let state_axis = axis_pairs
        .iter()
        .any(|&(d, ..)| !any_designed || d < designed.state_dims);
    // The pairwise estimate over the samples that are not designed, when it
    // stands in for the state's sensitivity.
    let mut plain = if any_designed && !state_axis {
        Some(vec![0.0; steps * n_out])
    } else {
        None
    };
    let all_pairs = traces.len() <= ALL_PAIRS_LIMIT;
    // Pairwise estimate.
    for a in 0..traces.len() {
        for b in a + 1..traces.len() {
            if !all_pairs && is_axis[a] && is_axis[b] {
                continue;
            }
            // Two designed sequences: their effect is in the superposition term.
            if is_designed[a] && is_designed[b] {
                continue;
            }
            let both_plain = !is_designed[a] && !is_designed[b];
            let (ta, tb) = (&traces[a], &traces[b]);
            let cheb = starts[a]
                .iter()
                .zip(starts[b])
                .zip(&rho)
                .map(|((xa, xb), r)| (xa - xb).abs() / r)
                .fold(0.0, f64::max)
                + DIST_EPS;
            let inv = 1.0 / cheb;
            for k in 1..steps {
                let (ra, rb) = (&ta[k * n..k * n + n_out], &tb[k * n..k * n + n_out]);
                for (j, (xa, xb)) in ra.iter().zip(rb).enumerate() {
                    let v = (xa - xb).abs() * inv;
                    let d = &mut df[k * n_out + j];
                    if v > *d {
                        *d = v;
                    }
                    if let (true, Some(pl)) = (both_plain, plain.as_mut()) {
                        let d = &mut pl[k * n_out + j];
                        if v > *d {
                            *d = v;
                        }
                    }
                }
            }
        }
    }
    // Sensitivity-matrix estimate: half the spread of each axis pair, summed
    // (state axes and error axes apart when error sequences are designed).
    let half_spread = |pairs: &mut dyn Iterator<Item = (usize, usize)>| -> Vec<f64> {
        let mut sum = vec![0.0; steps * n_out];
        for (p, m) in pairs {
            for k in 1..steps {
                let (rp, rm) = (
                    &traces[p][k * n..k * n + n_out],
                    &traces[m][k * n..k * n + n_out],
                );
                for ((s, xp), xm) in sum[k * n_out..(k + 1) * n_out].iter_mut().zip(rp).zip(rm) {
                    *s += 0.5 * (xp - xm).abs();
                }
            }
        }
        sum
    };
    if !any_designed {
        if !axis_pairs.is_empty() {
            let sum = half_spread(&mut axis_pairs.iter().map(|&(_, p, m)| (p, m)));
            for (d, s) in df.iter_mut().zip(&sum) {
                *d = d.max(*s);
            }
        }
    } else {
        let sd = designed.state_dims;
        let state = match plain {
            Some(pl) => pl,
            None => half_spread(
                &mut axis_pairs
                    .iter()
                    .filter(|&&(d, ..)| d < sd)
                    .map(|&(_, p, m)| (p, m)),
            ),
        };
        let err_axis = half_spread(
            &mut axis_pairs
                .iter()
                .filter(|&&(d, ..)| d >= sd)
                .map(|&(_, p, m)| (p, m)),
        );
        let err_block = half_spread(&mut designed.block_pairs.iter().copied());
        let centre = &traces[0];
        for k in 1..steps {
            for j in 0..n_out {
                let i = k * n_out + j;
                let corner = designed
                    .corners
                    .iter()
                    .map(|&c| (traces[c][k * n + j] - centre[k * n + j]).abs())
                    .fold(0.0, f64::max);
                let err = err_axis[i].max(err_block[i]).max(corner);
                df[i] = df[i].max(state[i] + err);
            }
        }
    }
    // The initial set is known exactly.
    df[..n_out].copy_from_slice(&radii[..n_out]);
    if opts.bloat == Bloat::PiecewiseExp && steps > 1 {
        let times: Vec<f64> = (0..steps).map(|k| k as f64).collect();
        let mut col = vec![0.0; steps];
        for j in 0..n_out {
            for k in 0..steps {
                col[k] = (df[k * n_out + j] / rho[j]).max(SENS_FLOOR).ln();
            }
            let start = if radii[j] > 0.0 { 0 } else { 1 };
            let fitted = upper_hull_eval(&times[start..], &col[start..]);
            for (k, y) in fitted.into_iter().enumerate() {
                df[(k + start) * n_out + j] = rho[j] * y.exp();
            }
        }
    }
    if opts.factor != 1.0 {
        for d in df.iter_mut().skip(n_out) {
            *d *= opts.factor;
        }
    }
    df
}

/// Evaluate the upper convex hull of the points `(x_k, y_k)` (x increasing) at every `x_k`.
fn upper_hull_eval(x: &[f64], y: &[f64]) -> Vec<f64> {
    let mut hull: Vec<usize> = Vec::with_capacity(x.len());
    for k in 0..x.len() {
        while hull.len() >= 2 {
            let (a, b) = (hull[hull.len() - 2], hull[hull.len() - 1]);
            // Drop b when it lies on or below the segment a → k.
            let cross = (x[b] - x[a]) * (y[k] - y[a]) - (y[b] - y[a]) * (x[k] - x[a]);
            if cross >= 0.0 {
                hull.pop();
            } else {
                break;
            }
        }
        hull.push(k);
    }
    let mut out = vec![0.0; x.len()];
    for w in hull.windows(2) {
        let (a, b) = (w[0], w[1]);
        let slope = (y[b] - y[a]) / (x[b] - x[a]);
        for k in a..=b {
            out[k] = (y[a] + slope * (x[k] - x[a])).max(y[k]);
        }
    }
    if hull.len() == 1 {
        out[0] = y[0];
    }
    out
}

/// Tube boxes (flat lo/hi, `(steps − 1) × n_out`) of the first `n_out`
/// dimensions, from the centre trace, the bloat and all sampled traces.
pub fn boxes(traces: &[Vec<f64>], df: &[f64], n: usize, n_out: usize) -> (Vec<f64>, Vec<f64>) {
    let steps = traces[0].len() / n;
    let (plo, phi) = instants(traces, df, n, n_out, 0..steps);
    let mut lo = vec![0.0; (steps - 1) * n_out];
    let mut hi = vec![0.0; (steps - 1) * n_out];
    for k in 0..steps - 1 {
        for j in 0..n_out {
            let (a, b) = (k * n_out + j, (k + 1) * n_out + j);
            lo[a] = plo[a].min(plo[b]);
            hi[a] = phi[a].max(phi[b]);
        }
    }
    (lo, hi)
}

/// Hulls of `c ± df` and every trace at the grid instants `range` (flat, `n_out` per instant).
fn instants(
    traces: &[Vec<f64>],
    df: &[f64],
    n: usize,
    n_out: usize,
    range: std::ops::Range<usize>,
) -> (Vec<f64>, Vec<f64>) {
    let c = &traces[0];
    let mut lo = Vec::with_capacity(range.len() * n_out);
    let mut hi = Vec::with_capacity(range.len() * n_out);
    for k in range {
        for j in 0..n_out {
            let (x, d) = (c[k * n + j], df[k * n_out + j]);
            let (mut l, mut h) = (x - d, x + d);
            for tr in &traces[1..] {
                l = l.min(tr[k * n + j]);
                h = h.max(tr[k * n + j]);
            }
            lo.push(l);
            hi.push(h);
        }
    }
    (lo, hi)
}

/// The box at the last grid instant (the set reached at the end) of the first `n_out` dimensions.
pub fn end_box(traces: &[Vec<f64>], df: &[f64], n: usize, n_out: usize) -> (Vec<f64>, Vec<f64>) {
    let steps = traces[0].len() / n;
    instants(traces, df, n, n_out, steps - 1..steps)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upper_hull_bounds_points() {
        let x: Vec<f64> = (0..8).map(|k| k as f64).collect();
        let y = [0.0, -1.0, 0.5, -2.0, 0.2, 1.0, -0.3, 0.0];
        let h = upper_hull_eval(&x, &y);
        for k in 0..8 {
            assert!(h[k] >= y[k] - 1e-12, "{k}: {} < {}", h[k], y[k]);
        }
        // Hull vertices are the data there.
        assert_eq!(h[0], 0.0);
        assert_eq!(h[5], 1.0);
        // Concave: second differences are <= 0.
        for k in 1..7 {
            assert!(h[k + 1] - 2.0 * h[k] + h[k - 1] <= 1e-12);
        }
    }

    #[test]
    fn linear_coupling_is_exact_with_axis_samples() {
        // x1(t) = x1(0) + t x2(0), x2 constant: 2 dims, 2 grid points (t = 0, 5).
        let init = BoxN::from_bounds(&[("a", -0.4, 0.4), ("b", -0.4, 0.4)]).unwrap();
        let opts = DryvrOptions {
            random_samples: 0,
            corner_limit: 0,
            bloat: Bloat::Pointwise,
            ..DryvrOptions::default()
        };
        let mut rng = crate::geom::rng_for(0, 0);
        let plan = sample_plan(&init, &opts, &mut rng);
        let traces: Vec<Vec<f64>> = plan
            .points
            .iter()
            .map(|p| vec![p[0], p[1], p[0] + 5.0 * p[1], p[1]])
            .collect();
        let df = bloat(&traces, 2, 2, &init.radius(), &plan.axis_pairs, &opts);
        assert!((df[2] - 2.4).abs() < 1e-9, "{df:?}");
        assert!((df[3] - 0.4).abs() < 1e-9);
    }

    #[test]
    fn interval_box_covers_both_endpoints() {
        // One dimension, growing linearly: the box over [t_k, t_k+1] must hold
        // c ± df at both ends, not only at the later one.
        let init = BoxN::from_bounds(&[("a", -1.0, 1.0)]).unwrap();
        let opts = DryvrOptions {
            bloat: Bloat::Pointwise,
            ..DryvrOptions::default()
        };
        let plan = sample_plan(&init, &opts, &mut crate::geom::rng_for(1, 0));
        // x(t_k) = x0 * (3 - k): shrinking spread, so the earlier end is the wider one.
        let traces: Vec<Vec<f64>> = plan
            .points
            .iter()
            .map(|p| (0..3).map(|k| p[0] * (3 - k) as f64).collect())
            .collect();
        let df = bloat(&traces, 1, 1, &init.radius(), &plan.axis_pairs, &opts);
        let (lo, hi) = boxes(&traces, &df, 1, 1);
        assert!(
            (df[1] - 2.0).abs() < 1e-9 && (df[2] - 1.0).abs() < 1e-9,
            "{df:?}"
        );
        assert!(
            lo[1] <= -2.0 + 1e-9 && hi[1] >= 2.0 - 1e-9,
            "box 1 must hold t_1's bloat: [{}, {}]",
            lo[1],
            hi[1]
        );
    }

    #[test]
    fn zero_width_dimension_is_bloated_by_the_others() {
        // a(t) = a0 + t b0 with a0 fixed at 0, b0 in [-1, 1].
        let init = BoxN::from_bounds(&[("a", 0.0, 0.0), ("b", -1.0, 1.0)]).unwrap();
        for bloat_kind in [Bloat::Pointwise, Bloat::PiecewiseExp] {
            let opts = DryvrOptions {
                bloat: bloat_kind,
                ..DryvrOptions::default()
            };
            let plan = sample_plan(&init, &opts, &mut crate::geom::rng_for(2, 0));
            let traces: Vec<Vec<f64>> = plan
                .points
                .iter()
                .map(|p| {
                    (0..5)
                        .flat_map(|k| [p[0] + k as f64 * p[1], p[1]])
                        .collect()
                })
                .collect();
            let df = bloat(&traces, 2, 2, &init.radius(), &plan.axis_pairs, &opts);
            assert_eq!(df[0], 0.0);
            for k in 1..5 {
                assert!(
                    df[2 * k] >= k as f64 - 1e-9,
                    "{bloat_kind:?} k={k}: {}",
                    df[2 * k]
                );
            }
        }
    }
}
