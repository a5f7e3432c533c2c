//! A pipe-like region in 3D: capsules (a radius around each segment of a
//! polyline) whose union the state must stay in, and box obstacles (e.g.
//! gate frames, yawed about the vertical) it must avoid. Boxes are checked
//! conservatively: a box is *inside* when it lies in one capsule (both are
//! convex, so its corners decide) or, near a joint, when its halves do
//! (split along the longest side up to 6 times); *outside* when it misses
//! every capsule (parry3d's distance); and the same way for obstacles.

use parry3d_f64::na::{Isometry3, Point3, Vector3};
use parry3d_f64::query;
use parry3d_f64::shape::{Capsule, Cuboid};
use serde::{Deserialize, Serialize};

use super::Truth;
use crate::setting::SettingError;

/// A box obstacle: centre, half-extents in its own frame, and a yaw about z.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Centre (m).
    pub centre: [f64; 3],
    /// Half-extents along its own axes (m).
    pub half: [f64; 3],
    /// Rotation about the vertical axis (rad).
    #[serde(default)]
    pub yaw: f64,
}

/// The pipe requirement: stay within `radius` of the polyline `path` and out of every obstacle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pipe {
    /// The three position variables (`agent.x`, `agent.y`, `agent.z`).
    pub vars: [String; 3],
    /// Polyline vertices (at least two).
    pub path: Vec<[f64; 3]>,
    /// Radius around the polyline (m).
    pub radius: f64,
    /// Obstacles to avoid.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
}

/// Margin for parry3d's iterative distances before a box counts as disjoint.
const MARGIN: f64 = 1e-7;

/// Largest coordinate (m) of the pipe's geometry, and of a box the checks
/// look at: parry3d's iterative queries need moderate magnitudes (a box
/// beyond it is `Unknown`, which is always sound).
const MAX_COORD: f64 = 1e9;

fn seg_dist(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let ap = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
    let l2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    let s = if l2 > 0.0 {
        ((ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let d = [ap[0] - s * ab[0], ap[1] - s * ab[1], ap[2] - s * ab[2]];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

impl Obstacle {
    fn iso(&self) -> Isometry3<f64> {
        Isometry3::new(Vector3::from(self.centre), Vector3::z() * self.yaw)
    }

    /// Signed distance from `p` to the box surface (negative inside).
    fn signed_distance(&self, p: [f64; 3]) -> f64 {
        let (s, c) = self.yaw.sin_cos();
        let d = [
            p[0] - self.centre[0],
            p[1] - self.centre[1],
            p[2] - self.centre[2],
        ];
        let local = [c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]];
        let q: Vec<f64> = (0..3).map(|i| local[i].abs() - self.half[i]).collect();
        let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
        let inside = q.iter().copied().fold(f64::NEG_INFINITY, f64::max).min(0.0);
        outside + inside
    }
}

fn corners(lo: [f64; 3], hi: [f64; 3]) -> impl Iterator<Item = [f64; 3]> {
    (0..8).map(move |m| {
        [
            if m & 1 == 0 { lo[0] } else { hi[0] },
            if m & 2 == 0 { lo[1] } else { hi[1] },
            if m & 4 == 0 { lo[2] } else { hi[2] },
        ]
    })
}

fn as_cuboid(lo: [f64; 3], hi: [f64; 3]) -> (Isometry3<f64>, Cuboid) {
    let c = Vector3::new(
        0.5 * (lo[0] + hi[0]),
        0.5 * (lo[1] + hi[1]),
        0.5 * (lo[2] + hi[2]),
    );
    let h = Vector3::new(
        0.5 * (hi[0] - lo[0]),
        0.5 * (hi[1] - lo[1]),
        0.5 * (hi[2] - lo[2]),
    );
    (Isometry3::translation(c.x, c.y, c.z), Cuboid::new(h))
}

impl Pipe {
    /// Check the geometry; the error names the bad part (`radius`, `path`, `obstacles[i]`).
    pub fn validate(&self) -> Result<(), SettingError> {
        let bad = |k: &str, m: String| Err(SettingError::new(k, m));
        if self.path.len() < 2 {
            return bad("path", "needs at least two points".into());
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return bad("radius", format!("must be positive, got {}", self.radius));
        }
        if self.radius > MAX_COORD {
            return bad(
                "radius",
                format!(
                    "must be at most {} m, got {}",
                    super::num(MAX_COORD),
                    super::num(self.radius)
                ),
            );
        }
        let finite = |v: &[f64; 3]| v.iter().all(|x| x.is_finite() && x.abs() <= MAX_COORD);
        if !self.path.iter().all(finite) {
            return bad(
                "path",
                format!("points must be finite, within ±{} m", super::num(MAX_COORD)),
            );
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            if !finite(&o.centre)
                || !o.yaw.is_finite()
                || !o
                    .half
                    .iter()
                    .all(|h| h.is_finite() && *h > 0.0 && *h <= MAX_COORD)
            {
                return bad(
                    &format!("obstacles[{i}]"),
                    format!(
                        "needs a finite centre (within ±{0} m), a finite yaw and positive half-extents (at most {0} m)",
                        super::num(MAX_COORD)
                    ),
                );
            }
        }
        Ok(())
    }

    fn segments(&self) -> impl Iterator<Item = ([f64; 3], [f64; 3])> + '_ {
        self.path.windows(2).map(|w| (w[0], w[1]))
    }

    /// Signed distance to violation at a point: positive inside the pipe and clear of every obstacle.
    pub fn robustness(&self, p: [f64; 3]) -> f64 {
        let inside = self
            .segments()
            .map(|(a, b)| self.radius - seg_dist(p, a, b))
            .fold(f64::NEG_INFINITY, f64::max);
        let clear = self
            .obstacles
            .iter()
            .map(|o| o.signed_distance(p))
            .fold(f64::INFINITY, f64::min);
        inside.min(clear)
    }

    /// Whether a point satisfies the requirement (inside the pipe, not inside an obstacle).
    pub fn holds(&self, p: [f64; 3]) -> bool {
        let inside = self
            .segments()
            .any(|(a, b)| seg_dist(p, a, b) <= self.radius);
        inside && self.obstacles.iter().all(|o| o.signed_distance(p) >= 0.0)
    }

    /// Whether the box lies in the union of the capsules: in one of them, or
    /// (near a joint) after splitting it along its longest side, up to `depth` times.
    fn in_union(&self, lo: [f64; 3], hi: [f64; 3], depth: u32) -> bool {
        if self
            .segments()
            .any(|(a, b)| corners(lo, hi).all(|c| seg_dist(c, a, b) <= self.radius))
        {
            return true;
        }
        if depth == 0
            || !corners(lo, hi).all(|c| {
                self.segments()
                    .any(|(a, b)| seg_dist(c, a, b) <= self.radius)
            })
        {
            return false;
        }
        let i = (0..3)
            .max_by(|&i, &j| (hi[i] - lo[i]).total_cmp(&(hi[j] - lo[j])))
            .unwrap_or(0);
        let m = 0.5 * (lo[i] + hi[i]);
        let (mut hi1, mut lo2) = (hi, lo);
        hi1[i] = m;
        lo2[i] = m;
        self.in_union(lo, hi1, depth - 1) && self.in_union(lo2, hi, depth - 1)
    }

    /// The requirement on a box: `True` if every point satisfies it, `False` if none does.
    pub fn box_truth(&self, lo: [f64; 3], hi: [f64; 3]) -> Truth {
        if lo
            .iter()
            .chain(&hi)
            .any(|v| !(v.is_finite() && v.abs() <= MAX_COORD))
        {
            return Truth::Unknown;
        }
        let (pos, cube) = as_cuboid(lo, hi);
        let misses_all = || {
            self.segments().all(|(a, b)| {
                let cap = Capsule::new(Point3::from(a), Point3::from(b), self.radius);
                query::distance(&Isometry3::identity(), &cap, &pos, &cube).is_ok_and(|d| d > MARGIN)
            })
        };
        let pipe = if self.in_union(lo, hi, 6) {
            Truth::True
        } else if misses_all() {
            Truth::False
        } else {
            Truth::Unknown
        };
        let mut clear = Truth::True;
        for o in &self.obstacles {
            let ob = Cuboid::new(Vector3::from(o.half));
            let disjoint = query::distance(&o.iso(), &ob, &pos, &cube).is_ok_and(|d| d > MARGIN);
            if disjoint {
                continue;
            }
            let inside = corners(lo, hi).all(|c| o.signed_distance(c) < 0.0);
            clear = clear.and(if inside { Truth::False } else { Truth::Unknown });
        }
        pipe.and(clear)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pipe() -> Pipe {
        Pipe {
            vars: ["d.x".into(), "d.y".into(), "d.z".into()],
            path: vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 0.0]],
            radius: 0.3,
            obstacles: vec![Obstacle {
                centre: [1.0, 0.5, 0.0],
                half: [0.05, 0.1, 0.5],
                yaw: 0.0,
            }],
        }
    }

    #[test]
    fn points() {
        let p = pipe();
        assert!(p.holds([1.0, 0.1, 0.0]));
        assert!(!p.holds([1.0, 0.4, 0.0]));
        assert!(p.robustness([1.0, 0.0, 0.0]) > 0.29);
        assert!(p.robustness([1.0, 0.0, 0.5]) < 0.0);
        // Inside the obstacle (which pokes out of the pipe at y = 0.4..0.6).
        assert!(!p.holds([1.0, 0.45, 0.0]));
    }

    #[test]
    fn boxes_are_checked_conservatively() {
        let p = pipe();
        assert_eq!(p.box_truth([0.5, -0.1, -0.1], [0.7, 0.1, 0.1]), Truth::True);
        assert_eq!(p.box_truth([0.5, 1.0, 0.0], [0.7, 1.2, 0.1]), Truth::False);
        assert_eq!(
            p.box_truth([0.5, 0.2, 0.0], [0.7, 0.35, 0.1]),
            Truth::Unknown
        );
        // Touching the obstacle.
        assert_eq!(
            p.box_truth([0.9, 0.2, -0.1], [1.1, 0.3, 0.1]),
            Truth::Unknown
        );
        // Inside the obstacle entirely.
        assert_eq!(
            p.box_truth([0.99, 0.5, -0.1], [1.01, 0.55, 0.1]),
            Truth::False
        );
    }

    /// A box the test calls True holds only points that satisfy the
    /// requirement; one it calls False only points that violate it.
    #[test]
    fn box_truth_agrees_with_points() {
        use crate::geom::{rng_for, BoxN};
        use rand::Rng as _;
        let p = pipe();
        let mut rng = rng_for(3, 0);
        for _ in 0..2000 {
            let c: [f64; 3] = [
                rng.random_range(-0.5..2.5),
                rng.random_range(-0.5..2.5),
                rng.random_range(-0.5..0.5),
            ];
            let h: [f64; 3] = [
                rng.random_range(0.0..0.3),
                rng.random_range(0.0..0.3),
                rng.random_range(0.0..0.3),
            ];
            let lo = [c[0] - h[0], c[1] - h[1], c[2] - h[2]];
            let hi = [c[0] + h[0], c[1] + h[1], c[2] + h[2]];
            let t = p.box_truth(lo, hi);
            let b = BoxN::from_bounds(&[
                ("x", lo[0], hi[0]),
                ("y", lo[1], hi[1]),
                ("z", lo[2], hi[2]),
            ])
            .unwrap();
            for _ in 0..20 {
                let q = b.sample_uniform(&mut rng);
                let holds = p.holds([q[0], q[1], q[2]]);
                assert!(
                    t != Truth::True || holds,
                    "{lo:?} {hi:?} said True, {q:?} violates"
                );
                assert!(
                    t != Truth::False || !holds,
                    "{lo:?} {hi:?} said False, {q:?} satisfies"
                );
            }
        }
    }
}
