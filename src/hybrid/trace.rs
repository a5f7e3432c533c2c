//! One agent's recorded trajectory, stored flat: the rows `[t, x1, …, xn]`
//! one after another and the mode as runs of rows, so that a fine-grid run
//! costs the bytes of its numbers (24 per row for two states), not a
//! vector and a mode name per row.

use serde::de::Error as _;
use serde::ser::SerializeStruct;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// One agent's trajectory. At a mode switch the instant appears twice: the
/// state before the jump (old mode) and after it (new mode).
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// Agent id.
    pub agent: String,
    /// Values per row: `t` and the states.
    width: usize,
    /// The rows, flat.
    values: Vec<f64>,
    /// `(first row, mode)` of each run of rows in one mode, in row order.
    modes: Vec<(usize, String)>,
}

impl Trace {
    /// An empty trace of `agent` whose rows hold `width` values (`t` and the states).
    pub fn new(agent: impl Into<String>, width: usize) -> Trace {
        Trace::with_capacity(agent, width, 0)
    }

    /// As [`Trace::new`], with room for `rows` rows.
    pub fn with_capacity(agent: impl Into<String>, width: usize, rows: usize) -> Trace {
        Trace {
            agent: agent.into(),
            width,
            values: Vec::with_capacity(width * rows),
            modes: Vec::new(),
        }
    }

    /// Append a row (`t` and the states) in `mode`.
    ///
    /// # Panics
    /// If the row does not hold the trace's `width` values.
    pub fn push(&mut self, row: &[f64], mode: &str) {
        assert_eq!(row.len(), self.width, "a trace row of {}", self.agent);
        let k = self.len();
        if self.modes.last().is_none_or(|(_, m)| m != mode) {
            self.modes.push((k, mode.to_string()));
        }
        self.values.extend_from_slice(row);
    }

    /// Values per row: `t` and the states.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.values.len().checked_div(self.width).unwrap_or(0)
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Row `k`: `t` and the states.
    pub fn row(&self, k: usize) -> &[f64] {
        &self.values[k * self.width..(k + 1) * self.width]
    }

    /// Row `k`, to change.
    pub fn row_mut(&mut self, k: usize) -> &mut [f64] {
        &mut self.values[k * self.width..(k + 1) * self.width]
    }

    /// The last row, if any.
    pub fn last(&self) -> Option<&[f64]> {
        self.len().checked_sub(1).map(|k| self.row(k))
    }

    /// The rows in order.
    pub fn rows(&self) -> impl ExactSizeIterator<Item = &[f64]> + '_ {
        // `max(1)`: a trace of width 0 has no rows, and chunks need a size.
        self.values.chunks_exact(self.width.max(1))
    }

    /// The mode at row `k`.
    pub fn mode(&self, k: usize) -> &str {
        let run = self.modes.partition_point(|(first, _)| *first <= k);
        &self.modes[run - 1].1
    }

    /// The mode at each row, in order.
    pub fn modes(&self) -> impl Iterator<Item = &str> + '_ {
        let n = self.len();
        self.modes
            .iter()
            .enumerate()
            .flat_map(move |(i, (first, m))| {
                let end = self.modes.get(i + 1).map_or(n, |(f, _)| *f);
                std::iter::repeat_n(m.as_str(), end - first)
            })
    }

    /// The rows with their modes, in order.
    pub fn iter(&self) -> impl Iterator<Item = (&[f64], &str)> + '_ {
        self.rows().zip(self.modes())
    }

    /// Keep only the rows `keep` (increasing indices).
    pub fn retain_rows(&mut self, keep: &[usize]) {
        let mut out = Trace::with_capacity(std::mem::take(&mut self.agent), self.width, keep.len());
        for &k in keep {
            out.push(self.row(k), self.mode(k));
        }
        *self = out;
    }
}

/// A trace as result files hold it: a row per point, a mode per point.
#[derive(Deserialize)]
struct TraceFile {
    agent: String,
    points: Vec<Vec<f64>>,
    modes: Vec<String>,
}

impl Serialize for Trace {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        /// A sequence written from an iterator, without collecting it.
        struct Seq<I>(std::cell::Cell<Option<I>>);
        impl<I: Iterator<Item = T>, T: Serialize> Serialize for Seq<I> {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.collect_seq(self.0.take().expect("a sequence is written once"))
            }
        }
        let mut st = s.serialize_struct("Trace", 3)?;
        st.serialize_field("agent", &self.agent)?;
        st.serialize_field("points", &Seq(std::cell::Cell::new(Some(self.rows()))))?;
        st.serialize_field("modes", &Seq(std::cell::Cell::new(Some(self.modes()))))?;
        st.end()
    }
}

impl<'de> Deserialize<'de> for Trace {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Trace, D::Error> {
        let f = TraceFile::deserialize(d)?;
        let width = f.points.first().map_or(0, Vec::len);
        if width == 0 && !f.points.is_empty() {
            return Err(D::Error::custom(format!(
                "points[0] of '{}' is empty: a row is t and the states",
                f.agent
            )));
        }
        if let Some((k, r)) = f.points.iter().enumerate().find(|(_, r)| r.len() != width) {
            return Err(D::Error::custom(format!(
                "points[{k}] of '{}' has {} values where points[0] has {width}",
                f.agent,
                r.len()
            )));
        }
        if f.modes.len() != f.points.len() {
            return Err(D::Error::custom(format!(
                "modes of '{}': expected {} modes (one per point), got {}",
                f.agent,
                f.points.len(),
                f.modes.len()
            )));
        }
        let mut t = Trace::with_capacity(f.agent, width, f.points.len());
        for (p, m) in f.points.iter().zip(&f.modes) {
            t.push(p, m);
        }
        Ok(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Trace {
        let mut t = Trace::new("a", 2);
        t.push(&[0.0, 1.0], "up");
        t.push(&[0.1, 2.0], "up");
        t.push(&[0.1, 2.0], "down");
        t.push(&[0.2, 1.5], "down");
        t.push(&[0.3, 1.0], "up");
        t
    }

    #[test]
    fn rows_and_modes_come_back_as_pushed() {
        let t = sample();
        assert_eq!(t.len(), 5);
        assert_eq!(t.row(3), &[0.2, 1.5]);
        assert_eq!(t.last(), Some(&[0.3, 1.0][..]));
        let modes: Vec<&str> = t.modes().collect();
        assert_eq!(modes, ["up", "up", "down", "down", "up"]);
        assert_eq!((0..5).map(|k| t.mode(k)).collect::<Vec<_>>(), modes);
        assert_eq!(t.rows().len(), 5);
    }

    #[test]
    fn the_file_form_is_a_row_and_a_mode_per_point() {
        let t = sample();
        let v = serde_json::to_value(&t).unwrap();
        assert_eq!(v["points"][2], serde_json::json!([0.1, 2.0]));
        assert_eq!(v["modes"][4], "up");
        assert_eq!(v["modes"].as_array().unwrap().len(), 5);
        let back: Trace = serde_json::from_value(v.clone()).unwrap();
        assert_eq!(back, t);
        let mut bad = v;
        bad["points"][3] = serde_json::json!([0.2]);
        let e = serde_json::from_value::<Trace>(bad)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("points[3] of 'a' has 1 values where points[0] has 2"),
            "{e}"
        );
        let empty = serde_json::json!({"agent": "a", "points": [[]], "modes": ["up"]});
        let e = serde_json::from_value::<Trace>(empty)
            .unwrap_err()
            .to_string();
        assert!(e.contains("points[0] of 'a' is empty"), "{e}");
    }

    #[test]
    fn kept_rows_keep_their_modes() {
        let mut t = sample();
        t.retain_rows(&[0, 3, 4]);
        assert_eq!(t.len(), 3);
        assert_eq!(t.modes().collect::<Vec<_>>(), ["up", "down", "up"]);
        assert_eq!(t.row(1), &[0.2, 1.5]);
        assert_eq!(t.agent, "a");
    }
}
