//! RANSAC: scored hypotheses (MSAC), inlier sets, minimal samples, local
//! optimisation, adaptive termination and the refit on the consensus set.

use nalgebra::{Point2, Point3, Vector2, Vector3};

use super::layout::{triangle_ratio, Layout};
use super::refine::{best_fit, lm};
use super::starts::starts;
use super::{Intrinsics, PnpOptions, Pose, CONFIDENCE, LOCAL_LM, SAMPLE_LM, TRIPLE_RATIO};
use crate::numeric::rng::SplitMix64;

/// Per-point reprojection errors (px); +∞ for points not in front.
pub(super) fn errors(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    pose: &Pose,
) -> Vec<f64> {
    world
        .iter()
        .zip(image)
        .map(|(p, u)| pose.project(k, p).map_or(f64::INFINITY, |q| (q - u).norm()))
        .collect()
}

/// A scored RANSAC hypothesis.
#[derive(Clone, Copy)]
pub(super) struct Hypothesis {
    /// The pose.
    pub(super) pose: Pose,
    /// Its number of inliers at the threshold.
    pub(super) inliers: usize,
    /// MSAC score: Σ min(e², th²).
    score: f64,
}

impl Hypothesis {
    /// Scores `pose` on all points at threshold `th`.
    fn new(
        world: &[Point3<f64>],
        image: &[Point2<f64>],
        k: &Intrinsics,
        pose: Pose,
        th: f64,
    ) -> Hypothesis {
        let e = errors(world, image, k, &pose);
        let inliers = e.iter().filter(|&&x| x <= th).count();
        let score = e
            .iter()
            .map(|&x| if x <= th { x * x } else { th * th })
            .sum::<f64>();
        Hypothesis {
            pose,
            inliers,
            score,
        }
    }

    /// A lower score, or the same with more inliers (anything beats `None`).
    fn beats(&self, other: &Option<Hypothesis>) -> bool {
        match other {
            None => true,
            Some(o) => self.score < o.score || (self.score == o.score && self.inliers > o.inliers),
        }
    }
}

/// Indices of the points within `th` px of their projection.
pub(super) fn inlier_set(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    pose: &Pose,
    th: f64,
) -> Vec<usize> {
    errors(world, image, k, pose)
        .iter()
        .enumerate()
        .filter(|(_, &e)| e <= th)
        .map(|(i, _)| i)
        .collect()
}

/// The points and pixels at `idx`.
pub(super) fn subset(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    idx: &[usize],
) -> (Vec<Point3<f64>>, Vec<Point2<f64>>) {
    (
        idx.iter().map(|&i| world[i]).collect(),
        idx.iter().map(|&i| image[i]).collect(),
    )
}

/// Whether a 4-point sample can determine a pose (no three points collinear).
fn sample_ok(world: &[Point3<f64>], image: &[Point2<f64>]) -> bool {
    let w: Vec<Vector3<f64>> = world.iter().map(|p| p.coords).collect();
    let u: Vec<Vector3<f64>> = image.iter().map(|p| Vector3::new(p.x, p.y, 0.0)).collect();
    let triples = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)];
    let ok = |v: &[Vector3<f64>]| {
        triples
            .iter()
            .all(|&(a, b, c)| triangle_ratio(&v[a], &v[b], &v[c]) > TRIPLE_RATIO)
    };
    ok(&w) && ok(&u)
}

/// LO-RANSAC step: refit on the points within 2, 1.5 and 1 times the threshold
/// (so near-inliers of a rough minimal fit are pulled in), keeping each refit
/// that scores better at the threshold itself.
fn local_optimisation(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    mut h: Hypothesis,
    th: f64,
) -> Hypothesis {
    for factor in [2.0, 1.5, 1.0] {
        let inl = inlier_set(world, image, k, &h.pose, factor * th);
        if inl.len() < 4 {
            continue;
        }
        let (iw, ii) = subset(world, image, &inl);
        if let Some((p, _)) = lm(&iw, &ii, k, &h.pose, LOCAL_LM) {
            let h2 = Hypothesis::new(world, image, k, p, th);
            if h2.beats(&Some(h)) {
                h = h2;
            }
        }
    }
    h
}

/// Samples needed for `CONFIDENCE` with an inlier ratio of `inliers / n`.
fn samples_needed(inliers: usize, n: usize) -> usize {
    let w4 = (inliers as f64 / n as f64).powi(4);
    if w4 >= 1.0 - 1e-12 {
        return 1;
    }
    if w4 <= 0.0 {
        return usize::MAX;
    }
    let needed = ((1.0 - CONFIDENCE).ln() / (1.0 - w4).ln()).ceil();
    if needed.is_finite() && needed < 1e9 {
        needed.max(1.0) as usize
    } else {
        usize::MAX
    }
}

/// A uniform sample of 4 distinct indices below `n` (`n ≥ 4`).
fn draw_sample(rng: &mut SplitMix64, n: usize) -> [usize; 4] {
    let mut idx = [0usize; 4];
    let mut filled = 0;
    while filled < 4 {
        let i = rng.below(n);
        if !idx[..filled].contains(&i) {
            idx[filled] = i;
            filled += 1;
        }
    }
    idx
}

/// The RANSAC loop: minimal samples, their starts plus a few LM steps, local
/// optimisation near the best, adaptive termination. The best hypothesis (if
/// any) and the number of samples drawn.
pub(super) fn search(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    opts: &PnpOptions,
) -> (Option<Hypothesis>, usize) {
    let n = world.len();
    let th = opts.inlier_threshold_px;
    let norm: Vec<Vector2<f64>> = image.iter().map(|p| k.normalise(p)).collect();
    let mut rng = SplitMix64::new(opts.seed);
    let mut best: Option<Hypothesis> = None;
    let mut needed = usize::MAX;
    let mut iterations = 0;
    while iterations < opts.ransac_iterations && iterations < needed {
        iterations += 1;
        let idx = draw_sample(&mut rng, n);
        let (sw, si) = subset(world, image, &idx);
        if !sample_ok(&sw, &si) {
            continue;
        }
        let Some(lay) = Layout::of(&sw) else {
            continue;
        };
        let sn: Vec<Vector2<f64>> = idx.iter().map(|&i| norm[i]).collect();
        for start in starts(&sw, &sn, &lay) {
            let Some((pose, _)) = lm(&sw, &si, k, &start, SAMPLE_LM) else {
                continue;
            };
            let mut h = Hypothesis::new(world, image, k, pose, th);
            // Local optimisation of hypotheses within one inlier of the best.
            if best.is_none_or(|b| h.inliers + 1 >= b.inliers) {
                h = local_optimisation(world, image, k, h, th);
            }
            if !h.beats(&best) {
                continue;
            }
            needed = samples_needed(h.inliers, n);
            best = Some(h);
        }
    }
    (best, iterations)
}

/// Refit on the consensus set of `best`, from fresh starts and from `best`
/// itself, then re-select the inliers and refine until they stop changing
/// (at most 5 times, never below `need` inliers).
pub(super) fn refit(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Intrinsics,
    best: &Hypothesis,
    opts: &PnpOptions,
    need: usize,
) -> Pose {
    let th = opts.inlier_threshold_px;
    let mut inl = inlier_set(world, image, k, &best.pose, th);
    let (iw, ii) = subset(world, image, &inl);
    let mut pose = best_fit(&iw, &ii, k, opts.refine_iterations, Some(best.pose))
        .map_or(best.pose, |(p, _)| p);
    for _ in 0..5 {
        let next = inlier_set(world, image, k, &pose, th);
        if next == inl || next.len() < need {
            break;
        }
        inl = next;
        let (iw, ii) = subset(world, image, &inl);
        match lm(&iw, &ii, k, &pose, opts.refine_iterations) {
            Some((p, _)) => pose = p,
            None => break,
        }
    }
    pose
}
