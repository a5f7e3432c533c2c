//! Boxes (hyperrectangles) over named dimensions.

use std::sync::Arc;

use rand::Rng as _;
use serde::{Deserialize, Serialize};

use super::{GeomError, Interval, Rng};

/// A box: one closed interval per named dimension.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "BoxRepr", into = "BoxRepr")]
pub struct BoxN {
    names: Arc<[String]>,
    ivs: Vec<Interval>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxRepr {
    names: Vec<String>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl From<BoxN> for BoxRepr {
    fn from(b: BoxN) -> Self {
        BoxRepr {
            names: b.names.to_vec(),
            lo: b.lo(),
            hi: b.hi(),
        }
    }
}

impl TryFrom<BoxRepr> for BoxN {
    type Error = GeomError;
    fn try_from(r: BoxRepr) -> Result<Self, GeomError> {
        for side in [&r.lo, &r.hi] {
            if side.len() != r.names.len() {
                return Err(GeomError::WrongLength {
                    expected: r.names.len(),
                    got: side.len(),
                });
            }
        }
        let ivs =
            r.lo.iter()
                .zip(&r.hi)
                .map(|(&l, &h)| Interval::new(l, h))
                .collect::<Result<Vec<_>, _>>()?;
        // Read from a file (JSON has no infinities): a width that overflows
        // is an error, not a box that breaks sampling later.
        if let Some(iv) = ivs.iter().find(|iv| !iv.is_bounded()) {
            return Err(GeomError::Unbounded {
                lo: iv.lo,
                hi: iv.hi,
            });
        }
        BoxN::new(r.names, ivs)
    }
}

impl BoxN {
    /// A checked box: names must be distinct and every interval valid.
    pub fn new(names: impl Into<Arc<[String]>>, ivs: Vec<Interval>) -> Result<BoxN, GeomError> {
        let names = names.into();
        if names.len() != ivs.len() {
            return Err(GeomError::WrongLength {
                expected: names.len(),
                got: ivs.len(),
            });
        }
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                return Err(GeomError::DuplicateDimension(n.clone()));
            }
        }
        for iv in &ivs {
            Interval::new(iv.lo, iv.hi)?;
        }
        Ok(BoxN { names, ivs })
    }

    /// A box from `(name, lo, hi)` triples.
    pub fn from_bounds(bounds: &[(&str, f64, f64)]) -> Result<BoxN, GeomError> {
        let names: Vec<String> = bounds.iter().map(|b| b.0.to_string()).collect();
        let ivs = bounds
            .iter()
            .map(|&(_, l, h)| Interval::new(l, h))
            .collect::<Result<Vec<_>, _>>()?;
        BoxN::new(names, ivs)
    }

    /// A degenerate box at a point.
    pub fn from_point(names: impl Into<Arc<[String]>>, x: &[f64]) -> Result<BoxN, GeomError> {
        BoxN::new(names, x.iter().map(|&v| Interval::point(v)).collect())
    }

    /// A box sharing this one's names with new intervals (unchecked lengths are an error).
    pub fn with_intervals(&self, ivs: Vec<Interval>) -> Result<BoxN, GeomError> {
        if ivs.len() != self.ivs.len() {
            return Err(GeomError::WrongLength {
                expected: self.ivs.len(),
                got: ivs.len(),
            });
        }
        Ok(BoxN {
            names: self.names.clone(),
            ivs,
        })
    }

    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.ivs.len()
    }

    /// Dimension names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The shared name list (cheap to clone).
    pub fn names_arc(&self) -> Arc<[String]> {
        self.names.clone()
    }

    /// The intervals, in dimension order.
    pub fn intervals(&self) -> &[Interval] {
        &self.ivs
    }

    /// The interval of dimension `i`.
    pub fn get(&self, i: usize) -> Interval {
        self.ivs[i]
    }

    /// Index of a named dimension.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The interval of a named dimension.
    pub fn by_name(&self, name: &str) -> Result<Interval, GeomError> {
        self.index_of(name)
            .map(|i| self.ivs[i])
            .ok_or_else(|| GeomError::UnknownDimension(name.to_string()))
    }

    /// Lower corner.
    pub fn lo(&self) -> Vec<f64> {
        self.ivs.iter().map(|i| i.lo).collect()
    }

    /// Upper corner.
    pub fn hi(&self) -> Vec<f64> {
        self.ivs.iter().map(|i| i.hi).collect()
    }

    /// Centre point.
    pub fn centre(&self) -> Vec<f64> {
        self.ivs.iter().map(|i| i.mid()).collect()
    }

    /// Half-widths.
    pub fn radius(&self) -> Vec<f64> {
        self.ivs.iter().map(|i| i.rad()).collect()
    }

    fn same_dims(&self, o: &BoxN) -> Result<(), GeomError> {
        if Arc::ptr_eq(&self.names, &o.names) || self.names == o.names {
            Ok(())
        } else {
            Err(GeomError::DimensionMismatch {
                left: self.names.to_vec(),
                right: o.names.to_vec(),
            })
        }
    }

    /// Smallest box holding both.
    pub fn hull(&self, o: &BoxN) -> Result<BoxN, GeomError> {
        self.same_dims(o)?;
        let ivs = self
            .ivs
            .iter()
            .zip(&o.ivs)
            .map(|(a, b)| a.hull(b))
            .collect();
        Ok(BoxN {
            names: self.names.clone(),
            ivs,
        })
    }

    /// Intersection, or `None` when disjoint.
    pub fn intersect(&self, o: &BoxN) -> Result<Option<BoxN>, GeomError> {
        self.same_dims(o)?;
        let ivs: Option<Vec<Interval>> = self
            .ivs
            .iter()
            .zip(&o.ivs)
            .map(|(a, b)| a.intersect(b))
            .collect();
        Ok(ivs.map(|ivs| BoxN {
            names: self.names.clone(),
            ivs,
        }))
    }

    /// Whether a point (in dimension order) lies in the box.
    pub fn contains_point(&self, x: &[f64]) -> bool {
        x.len() == self.ivs.len() && self.ivs.iter().zip(x).all(|(i, &v)| i.contains(v))
    }

    /// Whether `o` lies inside this box.
    pub fn contains_box(&self, o: &BoxN) -> Result<bool, GeomError> {
        self.same_dims(o)?;
        Ok(self
            .ivs
            .iter()
            .zip(&o.ivs)
            .all(|(a, b)| a.contains_interval(b)))
    }

    /// Split dimension `i` at its midpoint into a lower and an upper half.
    pub fn bisect(&self, i: usize) -> (BoxN, BoxN) {
        let iv = self.ivs[i];
        let m = iv.mid();
        let mut a = self.clone();
        let mut b = self.clone();
        a.ivs[i] = Interval::raw(iv.lo, m);
        b.ivs[i] = Interval::raw(m, iv.hi);
        (a, b)
    }

    /// The dimension with the largest width relative to `scale` (e.g. the root
    /// box's widths; zero scales count as 1). Ties go to the first.
    pub fn widest_normalised(&self, scale: &[f64]) -> usize {
        let mut best = 0;
        let mut best_w = f64::NEG_INFINITY;
        for (i, iv) in self.ivs.iter().enumerate() {
            let s = scale.get(i).copied().filter(|s| *s > 0.0).unwrap_or(1.0);
            let w = iv.width() / s;
            if w > best_w {
                best_w = w;
                best = i;
            }
        }
        best
    }

    /// The index of the first dimension that is not bounded (a bound or the
    /// width `hi - lo` is not finite), if any.
    pub fn first_unbounded(&self) -> Option<usize> {
        self.ivs.iter().position(|iv| !iv.is_bounded())
    }

    /// A uniformly random point. A dimension of a huge width (above 1e300,
    /// or one that overflows, as for bounds of ±1e308) never panics: finite
    /// bounds are mixed as `lo (1 − u) + hi u`, an infinite side gives the midpoint.
    pub fn sample_uniform(&self, rng: &mut Rng) -> Vec<f64> {
        self.ivs
            .iter()
            .map(|i| {
                let w = i.width();
                // `random_range` fails (panics) where its scale overflows.
                if w > 0.0 && w <= 1e300 {
                    rng.random_range(i.lo..=i.hi)
                } else if i.is_nan() || w.is_nan() || w <= 0.0 {
                    i.lo
                } else if i.lo.is_finite() && i.hi.is_finite() {
                    let u: f64 = rng.random();
                    (i.lo * (1.0 - u) + i.hi * u).clamp(i.lo, i.hi)
                } else {
                    i.mid()
                }
            })
            .collect()
    }

    /// The point at unit-cube coordinates `u` (each in `[0, 1]`).
    pub fn at_unit(&self, u: &[f64]) -> Vec<f64> {
        self.ivs
            .iter()
            .zip(u)
            .map(|(i, &s)| {
                let s = s.clamp(0.0, 1.0);
                let w = i.width();
                if w.is_finite() || !(i.lo.is_finite() && i.hi.is_finite()) {
                    i.lo + s * w
                } else {
                    (i.lo * (1.0 - s) + i.hi * s).clamp(i.lo, i.hi)
                }
            })
            .collect()
    }

    /// The corners of the box over its non-degenerate dimensions
    /// (`2^k` points), or `None` when there would be more than `limit`.
    pub fn vertices(&self, limit: usize) -> Option<Vec<Vec<f64>>> {
        let free: Vec<usize> = (0..self.dim())
            .filter(|&i| self.ivs[i].width() > 0.0)
            .collect();
        if free.len() >= usize::BITS as usize - 1 || (1usize << free.len()) > limit {
            return None;
        }
        let base = self.lo();
        Some(
            (0..(1usize << free.len()))
                .map(|mask| {
                    let mut p = base.clone();
                    for (bit, &i) in free.iter().enumerate() {
                        if mask >> bit & 1 == 1 {
                            p[i] = self.ivs[i].hi;
                        }
                    }
                    p
                })
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::rng_for;

    fn b() -> BoxN {
        BoxN::from_bounds(&[("x", 0.0, 2.0), ("y", -1.0, 1.0), ("z", 3.0, 3.0)]).unwrap()
    }

    #[test]
    fn rejects_bad_input() {
        assert!(BoxN::from_bounds(&[("x", 1.0, 0.0)]).is_err());
        assert!(BoxN::from_bounds(&[("x", f64::NAN, 0.0)]).is_err());
        assert!(BoxN::from_bounds(&[("x", 0.0, 1.0), ("x", 0.0, 1.0)]).is_err());
        let other = BoxN::from_bounds(&[("q", 0.0, 1.0)]).unwrap();
        assert!(b().hull(&other).is_err());
    }

    #[test]
    fn bisect_halves_and_covers() {
        let bx = b();
        let i = bx.widest_normalised(&[1.0, 1.0, 1.0]);
        assert_eq!(i, 0);
        let (l, u) = bx.bisect(i);
        assert_eq!(l.get(0), Interval::raw(0.0, 1.0));
        assert_eq!(u.get(0), Interval::raw(1.0, 2.0));
        assert_eq!(l.hull(&u).unwrap(), bx);
        // Normalised against a wide x scale, y is the widest.
        assert_eq!(bx.widest_normalised(&[10.0, 1.0, 1.0]), 1);
    }

    #[test]
    fn samples_and_vertices_inside() {
        let bx = b();
        let mut rng = rng_for(7, 0);
        for _ in 0..100 {
            assert!(bx.contains_point(&bx.sample_uniform(&mut rng)));
        }
        let v = bx.vertices(16).unwrap();
        assert_eq!(v.len(), 4);
        assert!(v.iter().all(|p| bx.contains_point(p)));
        assert!(bx.vertices(3).is_none());
    }

    #[test]
    fn huge_bounds_sample_and_bisect_without_panicking() {
        let bx = BoxN::from_bounds(&[
            ("x", -1e308, 1e308),
            ("y", f64::MAX, f64::MAX),
            ("z", -8.9e307, 8.9e307),
        ])
        .unwrap();
        assert_eq!(bx.first_unbounded(), Some(0));
        let mut rng = rng_for(3, 0);
        for _ in 0..50 {
            let p = bx.sample_uniform(&mut rng);
            assert!(bx.contains_point(&p), "{p:?}");
        }
        assert_eq!(bx.centre(), vec![0.0, f64::MAX, 0.0]);
        assert!(bx.radius()[0].is_finite());
        let (l, u) = bx.bisect(0);
        assert_eq!(l.get(0).hi, 0.0);
        assert_eq!(u.get(0).lo, 0.0);
        assert!(bx.contains_point(&bx.at_unit(&[0.75, 0.5, 1.0])));
        let inf = BoxN::from_bounds(&[("x", f64::NEG_INFINITY, 1.0)]).unwrap();
        assert_eq!(inf.sample_uniform(&mut rng), vec![1.0]);
        assert_eq!(b().first_unbounded(), None);
    }

    #[test]
    fn serde_roundtrip_and_validation() {
        let s = serde_json::to_string(&b()).unwrap();
        let back: BoxN = serde_json::from_str(&s).unwrap();
        assert_eq!(back, b());
        let bad = r#"{"names":["x"],"lo":[1.0],"hi":[0.0]}"#;
        assert!(serde_json::from_str::<BoxN>(bad).is_err());
        let wide = r#"{"names":["x"],"lo":[-1e308],"hi":[1e308]}"#;
        let e = serde_json::from_str::<BoxN>(wide).unwrap_err().to_string();
        assert!(e.contains("overflows"), "{e}");
        let extra = r#"{"names":["x"],"lo":[0.0],"hi":[1.0],"mid":[0.5]}"#;
        assert!(serde_json::from_str::<BoxN>(extra).is_err());
    }
}
