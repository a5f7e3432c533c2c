//! Tubes as a result file stores them: boxes in time order, each with its
//! own time span, so that consecutive grid boxes can be merged into one.
//!
//! A stored box `{t: [t0, t1], lo, hi}` encloses every state the agent can
//! be in at any instant of `[t0, t1]`. A merged box is the hull of the boxes
//! it replaces, in state and in time, so it encloses everything they did.

use std::fmt;

use serde::de::{self, DeserializeSeed, MapAccess, SeqAccess, Visitor};
use serde::ser::SerializeSeq;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::reach::Tube;

/// A tube as stored in a result file: boxes in time order, box `i` covering
/// the time span `time(i)` (one grid step, or several after merging).
///
/// Invariants (checked when a file is read): every box has [`dim`](Self::dim)
/// values in `lo` and `hi`, `lo <= hi` (no NaN), a finite span `t0 <= t1`,
/// and starts and ends that never decrease from one box to the next.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StoredTube {
    n: usize,
    t: Vec<[f64; 2]>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl From<&Tube> for StoredTube {
    fn from(tube: &Tube) -> StoredTube {
        let mut s = StoredTube::empty(tube.dim());
        for i in 0..tube.len() {
            let (t0, t1) = tube.time(i);
            s.push_unchecked([t0, t1], tube.lo(i), tube.hi(i));
        }
        s
    }
}

/// Why a box cannot be added to a [`StoredTube`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TubeError {
    /// `lo` or `hi` has the wrong number of values.
    #[error("{field}: expected {expected} values, got {got}")]
    Dimension {
        /// `lo` or `hi`.
        field: &'static str,
        /// The tube's dimension.
        expected: usize,
        /// What the box has.
        got: usize,
    },
    /// A lower bound above its upper bound, or NaN.
    #[error("hi[{index}] = {hi} is below lo[{index}] = {lo}")]
    Inverted {
        /// The state index.
        index: usize,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// A time span that is not finite, is inverted, or goes back in time.
    #[error("t: {0}")]
    Time(String),
}

impl StoredTube {
    /// An empty tube of dimension `n`.
    pub fn empty(n: usize) -> StoredTube {
        StoredTube {
            n,
            ..StoredTube::default()
        }
    }

    /// Append a box, checking the invariants.
    pub fn push(&mut self, t: [f64; 2], lo: &[f64], hi: &[f64]) -> Result<(), TubeError> {
        check_time(t, self.t.last().copied()).map_err(TubeError::Time)?;
        for (field, v) in [("lo", lo), ("hi", hi)] {
            if v.len() != self.n {
                return Err(TubeError::Dimension {
                    field,
                    expected: self.n,
                    got: v.len(),
                });
            }
        }
        if let Some(j) = (0..self.n).find(|&j| lo[j].is_nan() || hi[j].is_nan() || lo[j] > hi[j]) {
            return Err(TubeError::Inverted {
                index: j,
                lo: lo[j],
                hi: hi[j],
            });
        }
        self.push_unchecked(t, lo, hi);
        Ok(())
    }

    fn push_unchecked(&mut self, t: [f64; 2], lo: &[f64], hi: &[f64]) {
        self.t.push(t);
        self.lo.extend_from_slice(lo);
        self.hi.extend_from_slice(hi);
    }

    /// Number of boxes.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True when the tube has no boxes.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// State dimension.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Time span `(t0, t1)` of box `i`.
    pub fn time(&self, i: usize) -> (f64, f64) {
        (self.t[i][0], self.t[i][1])
    }

    /// Lower corner of box `i`.
    pub fn lo(&self, i: usize) -> &[f64] {
        &self.lo[i * self.n..(i + 1) * self.n]
    }

    /// Upper corner of box `i`.
    pub fn hi(&self, i: usize) -> &[f64] {
        &self.hi[i * self.n..(i + 1) * self.n]
    }

    /// The index range of the boxes whose spans meet `[a, b]` (they are
    /// consecutive, the spans being in time order).
    pub fn during(&self, a: f64, b: f64) -> std::ops::Range<usize> {
        let first = self.t.partition_point(|s| s[1] < a);
        let end = self.t.partition_point(|s| s[0] <= b);
        first..end.max(first)
    }

    /// The hull of state `j` over the boxes whose spans meet `[a, b]`
    /// (none when no box does): it encloses every value state `j` takes
    /// during `[a, b]` within the tube's span.
    pub fn hull_during(&self, j: usize, a: f64, b: f64) -> Option<[f64; 2]> {
        if j >= self.n {
            return None;
        }
        self.during(a, b)
            .map(|i| [self.lo(i)[j], self.hi(i)[j]])
            .reduce(|p, q| [p[0].min(q[0]), p[1].max(q[1])])
    }

    /// Whether `x` (with tolerance `tol`) lies in a box whose span meets `[a, b]`.
    pub fn contains(&self, a: f64, b: f64, x: &[f64], tol: f64) -> bool {
        x.len() == self.n
            && self.during(a, b).any(|i| {
                self.lo(i)
                    .iter()
                    .zip(self.hi(i))
                    .zip(x)
                    .all(|((&l, &h), &v)| v >= l - tol && v <= h + tol)
            })
    }

    /// Merge runs of consecutive boxes: box `i` goes to group `group(i)`
    /// (non-decreasing in `i`); each group becomes the hull of its boxes in
    /// state and in time.
    fn merge_by(&self, group: impl Fn(usize) -> i64) -> StoredTube {
        let mut out = StoredTube::empty(self.n);
        let mut i = 0;
        while i < self.len() {
            let g = group(i);
            let mut t = self.t[i];
            let mut lo = self.lo(i).to_vec();
            let mut hi = self.hi(i).to_vec();
            i += 1;
            while i < self.len() && group(i) == g {
                t = [t[0].min(self.t[i][0]), t[1].max(self.t[i][1])];
                for j in 0..self.n {
                    lo[j] = lo[j].min(self.lo(i)[j]);
                    hi[j] = hi[j].max(self.hi(i)[j]);
                }
                i += 1;
            }
            out.push_unchecked(t, &lo, &hi);
        }
        out
    }

    /// At most `max` boxes (at least 1): groups of `ceil(len / max)`
    /// consecutive boxes merged into their hulls.
    pub fn merged(&self, max: usize) -> StoredTube {
        let max = max.max(1);
        if self.len() <= max {
            return self.clone();
        }
        let g = self.len().div_ceil(max);
        self.merge_by(|i| (i / g) as i64)
    }

    /// At most `max` boxes, merged over time bins of width `bin` aligned at
    /// multiples of `bin` (so tubes merged with the same `bin` share their
    /// spans): a box goes to the bin of its span's midpoint. Falls back to
    /// [`merged`](Self::merged) when the bins would still leave more than `max`.
    pub fn merged_on_bins(&self, max: usize, bin: f64) -> StoredTube {
        if self.len() <= max {
            return self.clone();
        }
        let out = if bin.is_finite() && bin > 0.0 {
            self.merge_by(|i| {
                let mid = 0.5 * (self.t[i][0] + self.t[i][1]);
                // Saturating: `as` clamps; bins of absurd times just coincide.
                (mid / bin).floor() as i64
            })
        } else {
            self.clone()
        };
        if out.len() <= max {
            out
        } else {
            out.merged(max)
        }
    }
}

/// The checks of a box's span `t` after the previous box's span `prev`.
fn check_time(t: [f64; 2], prev: Option<[f64; 2]>) -> Result<(), String> {
    if !(t[0].is_finite() && t[1].is_finite()) {
        return Err("the time span must be finite".into());
    }
    if t[0] > t[1] {
        return Err(format!(
            "the span [{}, {}] ends before it starts",
            t[0], t[1]
        ));
    }
    if let Some(p) = prev {
        if t[0] < p[0] || t[1] < p[1] {
            return Err(format!(
                "the span [{}, {}] is before the previous box's [{}, {}]: boxes must be in time order",
                t[0], t[1], p[0], p[1]
            ));
        }
    }
    Ok(())
}

#[derive(Serialize)]
struct BoxOut<'a> {
    t: [f64; 2],
    lo: &'a [f64],
    hi: &'a [f64],
}

impl Serialize for StoredTube {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.len()))?;
        for i in 0..self.len() {
            seq.serialize_element(&BoxOut {
                t: self.t[i],
                lo: self.lo(i),
                hi: self.hi(i),
            })?;
        }
        seq.end()
    }
}

impl<'de> Deserialize<'de> for StoredTube {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<StoredTube, D::Error> {
        d.deserialize_seq(TubeVisitor)
    }
}

struct TubeVisitor;

impl<'de> Visitor<'de> for TubeVisitor {
    type Value = StoredTube;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a list of boxes {\"t\": [t0, t1], \"lo\": [...], \"hi\": [...]}")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<StoredTube, A::Error> {
        let mut tube: Option<StoredTube> = None;
        while let Some(()) = seq.next_element_seed(BoxSeed(&mut tube))? {}
        Ok(tube.unwrap_or_default())
    }
}

/// One box, checked against the tube so far and appended to it (the first box sets the dimension).
struct BoxSeed<'a>(&'a mut Option<StoredTube>);

#[derive(Deserialize)]
#[serde(field_identifier, rename_all = "lowercase")]
enum Field {
    T,
    Lo,
    Hi,
}

impl<'de> DeserializeSeed<'de> for BoxSeed<'_> {
    type Value = ();

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_struct("TubeBox", &["t", "lo", "hi"], self)
    }
}

impl<'de> Visitor<'de> for BoxSeed<'_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a box {\"t\": [t0, t1], \"lo\": [...], \"hi\": [...]}")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let prev = self.0.as_ref().and_then(|t| t.t.last().copied());
        let dim = self.0.as_ref().map(|t| t.n);
        let mut t: Option<[f64; 2]> = None;
        let mut lo: Option<Vec<f64>> = None;
        let mut hi: Option<Vec<f64>> = None;
        while let Some(key) = map.next_key::<Field>()? {
            match key {
                Field::T => {
                    if t.is_some() {
                        return Err(de::Error::duplicate_field("t"));
                    }
                    t = Some(map.next_value_seed(SpanSeed { prev })?);
                }
                Field::Lo => {
                    if lo.is_some() {
                        return Err(de::Error::duplicate_field("lo"));
                    }
                    let dim = hi.as_ref().map(Vec::len).or(dim);
                    lo = Some(map.next_value_seed(BoundSeed {
                        upper: false,
                        dim,
                        other: hi.as_deref(),
                    })?);
                }
                Field::Hi => {
                    if hi.is_some() {
                        return Err(de::Error::duplicate_field("hi"));
                    }
                    let dim = lo.as_ref().map(Vec::len).or(dim);
                    hi = Some(map.next_value_seed(BoundSeed {
                        upper: true,
                        dim,
                        other: lo.as_deref(),
                    })?);
                }
            }
        }
        let t = t.ok_or_else(|| de::Error::missing_field("t"))?;
        let lo = lo.ok_or_else(|| de::Error::missing_field("lo"))?;
        let hi = hi.ok_or_else(|| de::Error::missing_field("hi"))?;
        self.0
            .get_or_insert_with(|| StoredTube::empty(lo.len()))
            .push_unchecked(t, &lo, &hi);
        Ok(())
    }
}

/// A box's time span: two finite numbers, in order, not before the previous box's.
struct SpanSeed {
    prev: Option<[f64; 2]>,
}

impl<'de> DeserializeSeed<'de> for SpanSeed {
    type Value = [f64; 2];

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<[f64; 2], D::Error> {
        let v = <Vec<f64>>::deserialize(d)?;
        let t: [f64; 2] = v
            .as_slice()
            .try_into()
            .map_err(|_| de::Error::custom(format!("expected 2 values, got {}", v.len())))?;
        check_time(t, self.prev).map_err(de::Error::custom)?;
        Ok(t)
    }
}

/// `lo` or `hi`: `dim` values (when known), `null` for an unbounded side
/// (how JSON writes a non-finite bound), each on the right side of `other`.
struct BoundSeed<'a> {
    upper: bool,
    dim: Option<usize>,
    other: Option<&'a [f64]>,
}

impl<'de> DeserializeSeed<'de> for BoundSeed<'_> {
    type Value = Vec<f64>;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Vec<f64>, D::Error> {
        let raw = <Vec<Option<f64>>>::deserialize(d)?;
        if let Some(n) = self.dim {
            if raw.len() != n {
                return Err(de::Error::custom(format!(
                    "expected {n} values, got {}",
                    raw.len()
                )));
            }
        }
        let inf = if self.upper {
            f64::INFINITY
        } else {
            f64::NEG_INFINITY
        };
        let v: Vec<f64> = raw.into_iter().map(|x| x.unwrap_or(inf)).collect();
        if let Some(other) = self.other {
            for (j, (&a, &b)) in v.iter().zip(other).enumerate() {
                let (lo, hi) = if self.upper { (b, a) } else { (a, b) };
                if lo > hi {
                    let (name, other_name) = if self.upper {
                        ("hi", "lo")
                    } else {
                        ("lo", "hi")
                    };
                    return Err(de::Error::custom(format!(
                        "{name}[{j}] = {a} is on the wrong side of {other_name}[{j}] = {b}"
                    )));
                }
            }
        }
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn tube(boxes: &[([f64; 2], Vec<f64>, Vec<f64>)]) -> StoredTube {
        let mut s = StoredTube::empty(boxes.first().map_or(0, |b| b.1.len()));
        for (t, lo, hi) in boxes {
            s.push(*t, lo, hi).unwrap();
        }
        s
    }

    #[test]
    fn json_round_trip_and_old_format() {
        let mut t = Tube::empty(3, 0.5, 2);
        t.push(&[0.0, 1.0], &[0.5, 2.0]);
        t.push(&[0.1, 1.1], &[0.6, 2.1]);
        let s = StoredTube::from(&t);
        assert_eq!(s.time(0), (1.5, 2.0));
        let json = serde_json::to_string(&s).unwrap();
        // The same schema as `reach::Tube` writes.
        assert_eq!(json, serde_json::to_string(&t).unwrap());
        let back: StoredTube = serde_json::from_str(&json).unwrap();
        assert_eq!(back, s);
        // Unbounded sides are written as null and read back as infinite.
        let v: StoredTube =
            serde_json::from_str(r#"[{"t": [0, 1], "lo": [null], "hi": [null]}]"#).unwrap();
        assert_eq!(v.lo(0), &[f64::NEG_INFINITY]);
        assert_eq!(v.hi(0), &[f64::INFINITY]);
    }

    #[test]
    fn bad_boxes_are_named() {
        let err = |s: &str| {
            let mut d = serde_json::Deserializer::from_str(s);
            serde_path_to_error::deserialize::<_, StoredTube>(&mut d)
                .unwrap_err()
                .to_string()
        };
        let ok = r#"{"t": [0, 1], "lo": [0, 0], "hi": [1, 1]}"#;
        let e = err(&format!(
            r#"[{ok}, {{"t": [1, 2], "lo": [0], "hi": [1, 1]}}]"#
        ));
        assert!(e.starts_with("[1].lo: expected 2 values, got 1"), "{e}");
        let e = err(&format!(
            r#"[{ok}, {{"t": [1, 2], "lo": [0, 0], "hi": [1]}}]"#
        ));
        assert!(e.starts_with("[1].hi: expected 2 values, got 1"), "{e}");
        let e = err(r#"[{"t": [0, 1], "hi": [1, 1], "lo": [0, 2]}]"#);
        assert!(e.starts_with("[0].lo: lo[1] = 2"), "{e}");
        let e = err(&format!(
            r#"[{ok}, {{"t": [-0.5, 2], "lo": [0, 0], "hi": [1, 1]}}]"#
        ));
        assert!(e.starts_with("[1].t:") && e.contains("time order"), "{e}");
        let e = err(r#"[{"t": [2, 1], "lo": [0], "hi": [1]}]"#);
        assert!(e.starts_with("[0].t:"), "{e}");
        let e = err(r#"[{"t": [1], "lo": [0], "hi": [1]}]"#);
        assert!(e.starts_with("[0].t: expected 2 values, got 1"), "{e}");
        let e = err(r#"[{"t": [0, 1], "lo": [0]}]"#);
        assert!(e.contains("missing field `hi`"), "{e}");
        let e = err(r#"[{"t": [0, 1], "lo": [0], "hi": [1], "x": 3}]"#);
        assert!(e.contains("unknown field `x`"), "{e}");
        let e = err(r#"[{"t": [0, 1], "lo": [0], "lo": [0], "hi": [1]}]"#);
        assert!(e.contains("duplicate field `lo`"), "{e}");
    }

    #[test]
    fn during_finds_the_boxes_over_a_time_window() {
        let s = tube(&[
            ([0.0, 1.0], vec![0.0], vec![1.0]),
            ([1.0, 3.0], vec![2.0], vec![3.0]),
            ([3.0, 4.0], vec![-1.0], vec![0.0]),
        ]);
        assert_eq!(s.during(0.5, 0.5), 0..1);
        assert_eq!(s.during(1.0, 1.0), 0..2);
        assert_eq!(s.during(2.0, 3.5), 1..3);
        assert_eq!(s.during(5.0, 6.0), 3..3);
        assert_eq!(s.hull_during(0, 0.5, 1.5), Some([0.0, 3.0]));
        assert_eq!(s.hull_during(0, 9.0, 9.5), None);
        assert!(s.contains(2.0, 2.0, &[2.5], 0.0));
        assert!(!s.contains(2.0, 2.0, &[0.5], 0.0));
        assert!(s.contains(0.5, 2.0, &[0.5], 0.0));
    }

    /// A random uniform-grid tube: `len` boxes of dimension `n` from grid index `k0`.
    fn grid_tube() -> impl Strategy<Value = Tube> {
        (1usize..4, 0usize..50, 1usize..3000, any::<u64>()).prop_map(|(n, k0, len, seed)| {
            let mut rng = crate::geom::rng_for(seed, 0);
            use rand::Rng as _;
            let mut t = Tube::empty(k0, 0.01, n);
            let mut c = vec![0.0; n];
            for _ in 0..len {
                let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
                for j in 0..n {
                    c[j] += rng.random_range(-1.0..1.0);
                    let w: f64 = rng.random_range(0.0..0.5);
                    lo[j] = c[j] - w;
                    hi[j] = c[j] + w;
                }
                t.push(&lo, &hi);
            }
            t
        })
    }

    /// Every original box lies, in state, inside the hull of the merged
    /// boxes whose spans meet its span; indeed inside one of them (merged
    /// boxes are hulls of runs of originals), whose span contains its span.
    fn encloses(orig: &StoredTube, merged: &StoredTube) -> Result<(), TestCaseError> {
        for i in 0..orig.len() {
            let (t0, t1) = orig.time(i);
            let (lo, hi) = (orig.lo(i), orig.hi(i));
            let one = merged.during(t0, t1).any(|m| {
                let (m0, m1) = merged.time(m);
                m0 <= t0
                    && t1 <= m1
                    && (0..orig.dim()).all(|j| merged.lo(m)[j] <= lo[j] && hi[j] <= merged.hi(m)[j])
            });
            prop_assert!(one, "box {} [{}, {}] is not enclosed", i, t0, t1);
            for j in 0..orig.dim() {
                let h = merged.hull_during(j, t0, t1).unwrap();
                prop_assert!(h[0] <= lo[j] && hi[j] <= h[1]);
            }
        }
        // Together the merged spans cover exactly the original span.
        prop_assert_eq!(merged.time(0).0, orig.time(0).0);
        prop_assert_eq!(merged.time(merged.len() - 1).1, orig.time(orig.len() - 1).1);
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn merged_boxes_enclose_the_originals(tube in grid_tube(), max in 1usize..400) {
            let orig = StoredTube::from(&tube);
            let m = orig.merged(max);
            prop_assert!(m.len() <= max);
            encloses(&orig, &m)?;
            let bin = 0.01 * (tube.len().div_ceil(max.max(3) - 2)) as f64;
            let b = orig.merged_on_bins(max, bin);
            prop_assert!(b.len() <= max, "{} boxes for max {}", b.len(), max);
            encloses(&orig, &b)?;
            // Merging again keeps the guarantee against the originals.
            encloses(&orig, &b.merged(max / 2 + 1))?;
            // And the stored form round-trips.
            let back: StoredTube = serde_json::from_str(&serde_json::to_string(&b).unwrap()).unwrap();
            prop_assert_eq!(back, b);
        }
    }
}
