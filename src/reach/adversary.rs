//! Designed observation-error sequences for a set-valued reach segment.
//!
//! A segment's sample plan draws points of `X × E_0 × … × E_{m−1}`: one error
//! vector per control instant. Random points of that box almost never hold
//! an error *sequence* that matters — a bias held over the whole segment, or
//! one that switches sign — since each instant is drawn apart (with 1,000
//! error dimensions a constant sign pattern has probability ~2^-1000). So the
//! plan adds, from the centre state:
//!
//! * **constant corners**: every sign pattern `s ∈ {−1, +1}^k` over the `k`
//!   observed dimensions (those whose error boxes have width), the error at
//!   instant `j` being the corner of `E_j` that `s` picks; all `2^k` when
//!   `k ≤ 6`, otherwise the `2k` single-dimension patterns (the others at
//!   the centre), the two all-equal ones and 50 random ones;
//! * **switching corners**: the same patterns with the sign flipped at the
//!   segment's half (a bang-bang error);
//! * **block pairs** (only without per-instant axis samples): for each block
//!   of instants (`error_blocks` per segment) and observed dimension, the
//!   error at its upper, then its lower bound over the block and centred
//!   elsewhere — the sensitivity to that block.
//!
//! The sensitivity estimate adds their effect to the state's
//! ([`dryvr::bloat_designed`](super::dryvr::bloat_designed)): for a linear
//! loop, the sum over blocks is the worst case over every error sequence
//! constant on the blocks.

use rand::Rng as _;

use super::dryvr::{Designed, DryvrOptions, SamplePlan};
use crate::geom::{Interval, Rng};

/// Most observed dimensions for which every constant sign pattern is tried.
pub const ALL_PATTERNS_LIMIT: usize = 6;

/// Random sign patterns tried beyond the designed ones when `k` is larger.
const RANDOM_PATTERNS: usize = 50;

/// The sign patterns over `k` observed dimensions (see the module documentation).
pub fn sign_patterns(k: usize, rng: &mut Rng) -> Vec<Vec<f64>> {
    if k == 0 {
        return Vec::new();
    }
    if k <= ALL_PATTERNS_LIMIT {
        return (0..1usize << k)
            .map(|bits| {
                (0..k)
                    .map(|d| if bits >> d & 1 == 1 { 1.0 } else { -1.0 })
                    .collect()
            })
            .collect();
    }
    let mut out: Vec<Vec<f64>> = Vec::new();
    for d in 0..k {
        for s in [1.0, -1.0] {
            let mut p = vec![0.0; k];
            p[d] = s;
            out.push(p);
        }
    }
    out.push(vec![1.0; k]);
    out.push(vec![-1.0; k]);
    for _ in 0..RANDOM_PATTERNS {
        out.push(
            (0..k)
                .map(|_| if rng.random::<bool>() { 1.0 } else { -1.0 })
                .collect(),
        );
    }
    out
}

/// Add the designed error sequences of one segment to `plan`, whose points are
/// `[x (n), e_0 (n), …, e_{m−1} (n)]`: `x_box` the state box, `e_boxes[j]`
/// the error box of instant `j`.
pub fn add_designed(
    plan: &mut SamplePlan,
    x_box: &[Interval],
    e_boxes: &[Vec<Interval>],
    opts: &DryvrOptions,
    rng: &mut Rng,
) {
    let n = x_box.len();
    let m = e_boxes.len();
    let observed: Vec<usize> = (0..n)
        .filter(|&d| e_boxes.iter().any(|e| e[d].width() > 0.0))
        .collect();
    let mut designed = Designed {
        state_dims: n,
        ..Designed::default()
    };
    if observed.is_empty() || m == 0 {
        plan.designed = designed;
        return;
    }
    let centre: Vec<f64> = x_box
        .iter()
        .map(|iv| iv.mid())
        .chain(e_boxes.iter().flat_map(|e| e.iter().map(|iv| iv.mid())))
        .collect();
    let pick = |iv: &Interval, s: f64| {
        if s > 0.0 {
            iv.hi
        } else if s < 0.0 {
            iv.lo
        } else {
            iv.mid()
        }
    };
    let patterns = sign_patterns(observed.len(), rng);
    for switch in [false, true] {
        if switch && m < 2 {
            break;
        }
        for s in &patterns {
            let mut p = centre.clone();
            for (j, e) in e_boxes.iter().enumerate() {
                let sign = if switch && 2 * j >= m { -1.0 } else { 1.0 };
                for (&d, &sd) in observed.iter().zip(s) {
                    p[n + j * n + d] = pick(&e[d], sign * sd);
                }
            }
            designed.corners.push(plan.points.len());
            plan.points.push(p);
        }
    }
    if !opts.axis_samples && m > 1 {
        let blocks = opts.error_blocks.clamp(1, m);
        let len = m.div_ceil(blocks);
        for b in (0..m).step_by(len) {
            for &d in &observed {
                let mut hi = centre.clone();
                let mut lo = centre.clone();
                for (j, e) in e_boxes.iter().enumerate().skip(b).take(len) {
                    hi[n + j * n + d] = e[d].hi;
                    lo[n + j * n + d] = e[d].lo;
                }
                designed
                    .block_pairs
                    .push((plan.points.len(), plan.points.len() + 1));
                plan.points.push(hi);
                plan.points.push(lo);
            }
        }
    }
    plan.designed = designed;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::{rng_for, BoxN};

    #[test]
    fn every_constant_corner_is_planned_for_few_observed_dimensions() {
        let x = [Interval::raw(0.0, 1.0), Interval::raw(2.0, 3.0)];
        // Dimension 1 observed with error ±0.5, dimension 0 exact.
        let e: Vec<Vec<Interval>> = (0..4)
            .map(|_| vec![Interval::point(0.0), Interval::raw(-0.5, 0.5)])
            .collect();
        let names: Vec<String> = (0..10).map(|i| format!("d{i}")).collect();
        let ivs: Vec<Interval> = x
            .iter()
            .copied()
            .chain(e.iter().flatten().copied())
            .collect();
        let aug = BoxN::new(names, ivs).unwrap();
        let opts = DryvrOptions {
            axis_samples: false,
            ..DryvrOptions::default()
        };
        let mut plan = super::super::dryvr::sample_plan(&aug, &opts, &mut rng_for(0, 0));
        add_designed(&mut plan, &x, &e, &opts, &mut rng_for(0, 1));
        let d = &plan.designed;
        // 2 constant + 2 switching corners, and 2 per block of the 4 instants.
        assert_eq!(d.corners.len(), 4);
        assert_eq!(d.block_pairs.len(), 4);
        let constant: Vec<&Vec<f64>> = d.corners.iter().map(|&i| &plan.points[i]).collect();
        // A bias held over the segment at each bound, from the centre state.
        assert!(constant
            .iter()
            .any(|p| (0..4).all(|j| p[2 + 2 * j + 1] == 0.5) && p[0] == 0.5 && p[1] == 2.5));
        assert!(constant
            .iter()
            .any(|p| (0..4).all(|j| p[2 + 2 * j + 1] == -0.5)));
        // A bang-bang sequence: +0.5 for the first half, -0.5 after.
        assert!(constant
            .iter()
            .any(|p| p[3] == 0.5 && p[5] == 0.5 && p[7] == -0.5 && p[9] == -0.5));
    }

    #[test]
    fn many_observed_dimensions_get_a_designed_subset() {
        let p = sign_patterns(8, &mut rng_for(3, 0));
        assert_eq!(p.len(), 16 + 2 + RANDOM_PATTERNS);
        assert!(p.iter().any(|s| s.iter().all(|&v| v == 1.0)));
    }
}
