//! A child node whose members enter over a window, reached without
//! assuming shift-invariance: one tube per entry instant, joined.

use rayon::prelude::*;

use crate::geom::{mix, BoxN};
use crate::reach::{ClosedLoop, ReachError, ReachMethod, Tube};

/// The union of the tubes reached from `init` at each entry instant
/// `k0 + d`, `d = 0..=window`.
pub(super) struct EntryUnion {
    /// The joined tube.
    pub tube: Tube,
    /// The smallest sample count behind a tube.
    pub samples: usize,
    /// Why some entry's reach failed, if one did.
    pub failed: Option<String>,
    /// Tubes computed.
    pub tubes: usize,
    /// Simulations run.
    pub simulations: usize,
}

/// Reach a child whose members enter at any grid instant of
/// `k0..=k0 + window` without assuming the dynamics are shift-invariant:
/// one tube per entry instant, box `i` the hull of the tubes of the members
/// that have entered by then. It ends where the shortest member's tube ends.
pub(super) fn reach_per_entry(
    (method, lp): (&dyn ReachMethod, &ClosedLoop<'_>),
    mode: usize,
    init: &BoxN,
    k0: usize,
    window: usize,
    steps: usize,
    seed: u64,
) -> Result<EntryUnion, ReachError> {
    let last = window.min(steps.saturating_sub(k0 + 1));
    let reaches: Vec<_> = (0..=last)
        .into_par_iter()
        .map(|d| {
            method.reach_mode(
                lp,
                mode,
                init,
                k0 + d,
                steps,
                mix(seed, d as u64),
                &|_, _| false,
            )
        })
        .collect::<Result<_, _>>()?;
    let len = reaches
        .iter()
        .enumerate()
        .map(|(d, r)| d + r.tube.len())
        .min()
        .unwrap_or(0);
    let n = init.dim();
    let mut tube = Tube::empty(k0, lp.dt, n);
    let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
    for i in 0..len {
        lo.fill(f64::INFINITY);
        hi.fill(f64::NEG_INFINITY);
        for (d, r) in reaches.iter().enumerate().take(i + 1) {
            let (l, h) = (r.tube.lo(i - d), r.tube.hi(i - d));
            for j in 0..n {
                lo[j] = lo[j].min(l[j]);
                hi[j] = hi[j].max(h[j]);
            }
        }
        tube.push(&lo, &hi);
    }
    Ok(EntryUnion {
        tube,
        samples: reaches.iter().map(|r| r.samples).min().unwrap_or(0),
        failed: reaches.iter().find_map(|r| r.failed.clone()),
        tubes: reaches.len(),
        simulations: reaches.iter().map(|r| r.simulations).sum(),
    })
}
