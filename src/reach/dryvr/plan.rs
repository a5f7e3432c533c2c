//! The initial points a tube is fitted to: centre, axis extremes, corners
//! and uniform random points.

use rand::Rng as _;

use super::options::DryvrOptions;
use crate::geom::{BoxN, Rng};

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
    /// Whether sample `i` carries a designed error sequence.
    pub(super) fn contains(&self, i: usize) -> bool {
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
