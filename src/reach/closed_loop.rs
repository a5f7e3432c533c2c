//! The sampled-data closed loop of one agent in one mode, simulated and reached.
//!
//! Every control period the sensor observes, the controller computes the
//! input from the observation, the input is held and the plant advances on
//! the analysis grid. A mode switch restarts the agent's control clock: the
//! controller runs at the switch and every period after it (at the root,
//! from time 0). So the loop after a switch does not depend on when the
//! switch happened, and a child's tube may be shifted over its entry window.
//!
//! * With an exact sensor (e.g. ideal) the loop is a deterministic function of
//!   the initial state, and DryVR is applied to whole closed-loop
//!   simulations over the node's horizon.
//! * With a set-valued sensor the engine reaches over the augmented box for
//!   one control period, takes the box reached at the period's end, and
//!   repeats. The observation is taken in error form, `y = ĥ(x) + e` with
//!   `e ∈ E` ([`Sensor::error_set`]), so the augmented box is `X × E`: every
//!   observation of every state in `X` is some `ĥ(x) + e`, and unlike a
//!   product `X × Y` the observation stays tied to the state it observes
//!   (for a stabilising controller `X × Y` diverges even with zero noise).
//!   A segment spans `segment_periods` control periods with one error vector
//!   per period (`X × E^m`), so the set is re-boxed only once per segment:
//!   re-boxing every period multiplies the box by the absolute value of the
//!   one-step map, whose spectral radius can exceed 1 for a stable loop (the
//!   AutoLand lateral loop grows 6 % per 0.1 s step that way). `E` must hold
//!   at every instant of the segment, so it is taken over the hull of the
//!   segment's tube and the segment recomputed until it stops growing
//!   (falling back to a single period, where `E(X)` at the start is exact).

use rayon::prelude::*;

use super::dryvr::{self, DryvrOptions, SamplePlan};
use super::{Integrator, ReachError, Stepper, Tube};
use crate::agents::Agent;
use crate::geom::{rng_for, BoxN, Interval, Rng};
use crate::sensors::Sensor;

/// Computes tubes and simulations for one agent in one mode.
pub struct ModeReacher<'a> {
    /// The agent.
    pub agent: &'a dyn Agent,
    /// Its sensor.
    pub sensor: &'a dyn Sensor,
    /// Integrator for continuous plants.
    pub integrator: Integrator,
    /// Analysis grid step.
    pub dt: f64,
    /// Control period in grid steps (≥ 1).
    pub period_steps: usize,
    /// DryVR settings.
    pub opts: &'a DryvrOptions,
}

/// A tube for one mode, with what it rests on.
#[derive(Clone, Debug)]
pub struct ModeReach {
    /// The tube from the start index.
    pub tube: Tube,
    /// Simulations per DryVR fit (the smallest, for the set-valued path).
    pub samples: usize,
    /// Random samples per fit.
    pub random_samples: usize,
    /// Grid index at which a simulation became non-finite, if one did.
    pub diverged_at: Option<usize>,
    /// Simulations run (over all control periods).
    pub simulations: usize,
}

impl ModeReacher<'_> {
    fn is_control_step(&self, k: usize, k0: usize) -> bool {
        (k - k0).is_multiple_of(self.period_steps)
    }

    /// Simulate from `x0` at grid index `k0` to `k_end` with the sensor's point
    /// semantics (random draws from `rng`), staying in `mode`. Returns the
    /// flat trace `(k_end − k0 + 1) × n`.
    pub fn simulate(
        &self,
        mode: usize,
        x0: &[f64],
        k0: usize,
        k_end: usize,
        rng: &mut Rng,
    ) -> Vec<f64> {
        let n = x0.len();
        let mut out = Vec::with_capacity((k_end - k0 + 1) * n);
        let mut x = x0.to_vec();
        let mut y = vec![0.0; n];
        let mut u = vec![0.0; self.agent.input_dim()];
        let mut st = Stepper::new(self.agent, self.integrator);
        out.extend_from_slice(&x);
        for k in k0..k_end {
            let t = k as f64 * self.dt;
            if !u.is_empty() && self.is_control_step(k, k0) {
                if self.sensor.observe(t, &x, rng, &mut y).is_err() {
                    x.fill(f64::NAN);
                } else {
                    self.agent.control(mode, t, &y, &mut u);
                }
            }
            st.advance(mode, t, self.dt, &mut x, &u);
            out.extend_from_slice(&x);
        }
        out
    }

    /// Simulate from `x0` over `k0..=k1` in `mode` with one observation
    /// error per control instant of the segment: at the `j`-th control instant
    /// the controller sees `ĥ(x) + errors[j]`. Rows are `[x, errors...]`.
    fn simulate_errors(
        &self,
        mode: usize,
        x0: &[f64],
        errors: &[f64],
        k0: usize,
        k1: usize,
        seg_start: usize,
    ) -> Vec<f64> {
        let n = x0.len();
        let row = n + errors.len();
        let mut out = Vec::with_capacity((k1 - k0 + 1) * row);
        let mut x = x0.to_vec();
        let mut u = vec![0.0; self.agent.input_dim()];
        let mut y = vec![0.0; n];
        let mut st = Stepper::new(self.agent, self.integrator);
        let mut instant = 0;
        out.extend_from_slice(&x);
        out.extend_from_slice(errors);
        for k in k0..k1 {
            let t = k as f64 * self.dt;
            if self.is_control_step(k, seg_start) && (instant + 1) * n <= errors.len() {
                let e = &errors[instant * n..(instant + 1) * n];
                self.sensor.nominal(t, &x, &mut y);
                for (yi, ei) in y.iter_mut().zip(e) {
                    *yi += ei;
                }
                self.agent.control(mode, t, &y, &mut u);
                instant += 1;
            }
            st.advance(mode, t, self.dt, &mut x, &u);
            out.extend_from_slice(&x);
            out.extend_from_slice(errors);
        }
        out
    }

    /// The tube of `mode` from the box `init` at grid index `k0` to `k_end`.
    pub fn reach(
        &self,
        mode: usize,
        init: &BoxN,
        k0: usize,
        k_end: usize,
        seed: u64,
    ) -> Result<ModeReach, ReachError> {
        let exact = self.sensor.is_exact() || self.agent.input_dim() == 0;
        if exact {
            self.reach_exact(mode, init, k0, k_end, seed)
        } else {
            self.reach_set_valued(mode, init, k0, k_end, seed)
        }
    }

    fn reach_exact(
        &self,
        mode: usize,
        init: &BoxN,
        k0: usize,
        k_end: usize,
        seed: u64,
    ) -> Result<ModeReach, ReachError> {
        let n = init.dim();
        let mut rng = rng_for(seed, 0);
        let plan = dryvr::sample_plan(init, self.opts, &mut rng);
        let traces: Vec<Vec<f64>> = plan
            .points
            .par_iter()
            .enumerate()
            .map(|(i, p)| {
                let mut r = rng_for(seed, 1 + i as u64);
                self.simulate(mode, p, k0, k_end, &mut r)
            })
            .collect();
        let (tube, diverged_at, _) = fit(&traces, &plan, init, n, n, k0, self.dt, self.opts);
        Ok(ModeReach {
            tube,
            samples: plan.points.len(),
            random_samples: self.opts.random_count(),
            diverged_at,
            simulations: plan.points.len(),
        })
    }

    fn reach_set_valued(
        &self,
        mode: usize,
        init: &BoxN,
        k0: usize,
        k_end: usize,
        seed: u64,
    ) -> Result<ModeReach, ReachError> {
        let n = init.dim();
        let mut tube = Tube::empty(k0, self.dt, n);
        let mut x_box: Vec<Interval> = init.intervals().to_vec();
        let mut ka = k0;
        let mut samples = usize::MAX;
        let mut segment = 0u64;
        let mut simulations = 0;
        let stop = |tube: Tube, samples: usize, diverged_at, simulations| ModeReach {
            tube,
            samples: if samples == usize::MAX { 0 } else { samples },
            random_samples: self.opts.random_count(),
            diverged_at,
            simulations,
        };
        while ka < k_end {
            // The segment spans up to `segment_periods` control instants.
            let mut instants = vec![ka];
            let mut kb = ka + 1;
            while kb < k_end {
                if self.is_control_step(kb, k0) {
                    if instants.len() == self.opts.segment_periods.max(1) {
                        break;
                    }
                    instants.push(kb);
                }
                kb += 1;
            }
            let seg_seed = crate::geom::mix(seed, segment);
            let t_a = ka as f64 * self.dt;
            // The error box must hold at every instant: take it over the hull of
            // the segment's tube and repeat until it no longer grows.
            let mut e_box = self.sensor.error_set(t_a, &x_box)?;
            let mut m = instants.len();
            let mut attempt = 0;
            let fitted = loop {
                let seg_end = if m == instants.len() { kb } else { instants[m] };
                let names: Vec<String> =
                    init.names()
                        .iter()
                        .cloned()
                        .chain((0..m).flat_map(|j| {
                            init.names().iter().map(move |s| format!("{s}~error{j}"))
                        }))
                        .collect();
                let ivs: Vec<Interval> = x_box
                    .iter()
                    .copied()
                    .chain((0..m).flat_map(|_| e_box.iter().copied()))
                    .collect();
                let aug = BoxN::new(names, ivs)
                    .map_err(|e| ReachError::Invalid(format!("observation error box: {e}")))?;
                let plan = dryvr::sample_plan(&aug, self.opts, &mut rng_for(seg_seed, attempt));
                simulations += plan.points.len();
                let traces: Vec<Vec<f64>> = plan
                    .points
                    .par_iter()
                    .map(|p| self.simulate_errors(mode, &p[..n], &p[n..], ka, seg_end, k0))
                    .collect();
                let width = n * (1 + m);
                let fit_out = fit(&traces, &plan, &aug, width, n, ka, self.dt, self.opts);
                let (seg, _, _) = &fit_out;
                if m == 1 || seg.is_empty() {
                    break (fit_out, plan.points.len(), seg_end);
                }
                let (lo, hi) = seg.hull_range(0, seg.len() - 1);
                let hull: Vec<Interval> = lo
                    .iter()
                    .zip(&hi)
                    .map(|(&l, &h)| Interval::raw(l, h))
                    .collect();
                let e_hull = self.sensor.error_set(t_a, &hull)?;
                if e_hull
                    .iter()
                    .zip(&e_box)
                    .all(|(a, b)| b.contains_interval(a))
                {
                    break (fit_out, plan.points.len(), seg_end);
                }
                attempt += 1;
                if attempt >= 4 {
                    // No fixed point: fall back to one control period, where
                    // the error box at the start instant is exact.
                    m = 1;
                    e_box = self.sensor.error_set(t_a, &x_box)?;
                } else {
                    // Grow past the new hull by a tenth of its width, so that a
                    // slightly larger tube next time still fits: error sets that
                    // depend on the state (a contract's radius) converge in one
                    // or two rounds instead of creeping.
                    e_box = e_box
                        .iter()
                        .zip(&e_hull)
                        .map(|(a, b)| {
                            let h = a.hull(b);
                            let w = 0.05 * h.width();
                            Interval::raw(h.lo - w, h.hi + w)
                        })
                        .collect();
                }
            };
            let ((seg, diverged, end), used, seg_end) = fitted;
            samples = samples.min(used);
            tube.extend(&seg);
            let (Some((lo, hi)), None) = (end, diverged) else {
                return Ok(stop(
                    tube,
                    samples,
                    Some(diverged.unwrap_or(ka)),
                    simulations,
                ));
            };
            x_box = (0..n).map(|j| Interval::raw(lo[j], hi[j])).collect();
            ka = seg_end;
            segment += 1;
        }
        Ok(stop(tube, samples, None, simulations))
    }
}

/// A box as its lower and upper corners.
type Corners = (Vec<f64>, Vec<f64>);

/// Fit a tube to sampled traces of dimension `n_full`, keeping the first
/// `n_keep` dimensions; traces are cut before the first non-finite value.
/// Also returns the grid index of divergence and, without divergence, the box
/// reached at the last instant (all `n_full` dimensions).
#[allow(clippy::too_many_arguments)]
fn fit(
    traces: &[Vec<f64>],
    plan: &SamplePlan,
    init: &BoxN,
    n_full: usize,
    n_keep: usize,
    k0: usize,
    dt: f64,
    opts: &DryvrOptions,
) -> (Tube, Option<usize>, Option<Corners>) {
    let steps = traces[0].len() / n_full;
    let finite_steps = traces
        .iter()
        .map(|tr| {
            tr.chunks(n_full)
                .position(|s| s.iter().any(|v| !v.is_finite()))
                .unwrap_or(steps)
        })
        .min()
        .unwrap_or(steps);
    let diverged = (finite_steps < steps).then_some(k0 + finite_steps);
    let mut tube = Tube::empty(k0, dt, n_keep);
    if finite_steps < 2 {
        return (tube, diverged, None);
    }
    let cut: Vec<Vec<f64>>;
    let used: &[Vec<f64>] = if finite_steps < steps {
        cut = traces
            .iter()
            .map(|t| t[..finite_steps * n_full].to_vec())
            .collect();
        &cut
    } else {
        traces
    };
    let df = dryvr::bloat(used, n_full, n_keep, &init.radius(), &plan.axis_pairs, opts);
    let (lo, hi) = dryvr::boxes(used, &df, n_full, n_keep);
    for k in 0..finite_steps - 1 {
        let a = k * n_keep;
        tube.push(&lo[a..a + n_keep], &hi[a..a + n_keep]);
    }
    let end = diverged
        .is_none()
        .then(|| dryvr::end_box(used, &df, n_full, n_keep));
    (tube, diverged, end)
}
