//! Thinning traces for a result file: a cap on the rows of each trace,
//! keeping per bucket of consecutive rows the first and last row and the
//! rows where each state is smallest and largest (min/max decimation), and
//! every mode switch (both rows of the doubled instant).

use crate::hybrid::Trace;

/// The rows of a trace to keep, in order: every row when there are at most
/// `max(cap, 8 × width)` (`width`: values per row), else at most that many,
/// chosen as the module documentation says.
pub(crate) fn keep_rows(points: &[Vec<f64>], modes: &[String], cap: usize) -> Vec<usize> {
    let width = points.iter().map(Vec::len).max().unwrap_or(0);
    keep_indices(
        points.len(),
        width,
        |i, j| points[i].get(j).copied(),
        |i| modes.get(i) != modes.get(i - 1),
        cap,
        8,
    )
}

/// Min/max decimation of `n` rows of `width` values (`value(i, j)`; none or
/// NaN where missing): every row when `n <= max(cap, 8 × width)` (so a
/// second thinning keeps what the first kept); else, in order, at most
/// that many rows: per bucket of consecutive rows its first and
/// last and, for each value `j >= 1`, a row where it is smallest and one
/// where it is largest; and the rows on both sides of each `switch(i)`
/// (row `i` differs in kind from row `i - 1`) when there are at most a
/// quarter of the cap of them. The buckets are as many as fit: starting
/// from the count that fits in the worst case (every kept row distinct),
/// up to `passes - 1` more passes try more buckets (rows shared by several
/// extremes leave room).
pub(crate) fn keep_indices(
    n: usize,
    width: usize,
    value: impl Fn(usize, usize) -> Option<f64>,
    switch: impl Fn(usize) -> bool,
    cap: usize,
    passes: usize,
) -> Vec<usize> {
    let width = width.max(1);
    // Per bucket: first, last, and the extremes of each value but the first.
    let per_bucket = 2 * width;
    let cap = cap.max(4 * per_bucket);
    // After the cap is raised, so that thinning a thinned trace again keeps it.
    if n <= cap {
        return (0..n).collect();
    }
    let mut switches: Vec<usize> = (1..n)
        .filter(|&i| switch(i))
        .flat_map(|i| [i - 1, i])
        .take(cap / 4 + 1)
        .collect();
    if switches.len() > cap / 4 {
        switches.clear();
    }
    let pass = |buckets: usize| {
        let mut keep = switches.clone();
        let size = n.div_ceil(buckets);
        let mut start = 0;
        while start < n {
            let end = (start + size).min(n);
            keep.push(start);
            keep.push(end - 1);
            for j in 1..width {
                let mut lo: Option<(f64, usize)> = None;
                let mut hi: Option<(f64, usize)> = None;
                for i in start..end {
                    if let Some(v) = value(i, j).filter(|v| !v.is_nan()) {
                        if lo.is_none_or(|(m, _)| v < m) {
                            lo = Some((v, i));
                        }
                        if hi.is_none_or(|(m, _)| v > m) {
                            hi = Some((v, i));
                        }
                    }
                }
                keep.extend(lo.map(|(_, i)| i));
                keep.extend(hi.map(|(_, i)| i));
            }
            start = end;
        }
        keep.sort_unstable();
        keep.dedup();
        keep
    };
    // Fits: at most per_bucket rows per bucket besides the switches.
    let mut fits = ((cap - switches.len()) / per_bucket).max(1);
    let mut best = pass(fits);
    let mut too_many: Option<usize> = None;
    for _ in 1..passes {
        let next = match too_many {
            None if fits * 2 <= n => fits * 2,
            None => break,
            Some(t) if t - fits > 1 => (fits + t) / 2,
            Some(_) => break,
        };
        let keep = pass(next);
        if keep.len() <= cap {
            fits = next;
            best = keep;
        } else {
            too_many = Some(next);
        }
    }
    best
}

/// Drop the rows with a non-finite value (JSON has no NaN or infinity: a
/// diverged run's last row), then keep at most about `cap` rows (`None`:
/// all) with [`keep_rows`]. Returns the number of rows before, when some
/// were dropped.
pub(crate) fn thin(
    points: &mut Vec<Vec<f64>>,
    modes: &mut Vec<String>,
    cap: Option<usize>,
) -> Option<usize> {
    let before = points.len();
    if points.iter().any(|r| r.iter().any(|v| !v.is_finite())) {
        let finite: Vec<bool> = points
            .iter()
            .map(|r| r.iter().all(|v| v.is_finite()))
            .collect();
        select(points, modes, |i| finite[i]);
    }
    if let Some(cap) = cap {
        let keep = keep_rows(points, modes, cap);
        if keep.len() < points.len() {
            let mut mark = vec![false; points.len()];
            for i in keep {
                mark[i] = true;
            }
            select(points, modes, |i| mark[i]);
        }
    }
    (points.len() < before).then_some(before)
}

/// As [`thin`], on a run's trace.
pub(crate) fn thin_trace(t: &mut Trace, cap: Option<usize>) -> Option<usize> {
    let before = t.len();
    if t.rows().any(|r| r.iter().any(|v| !v.is_finite())) {
        let finite: Vec<usize> = (0..t.len())
            .filter(|&k| t.row(k).iter().all(|v| v.is_finite()))
            .collect();
        t.retain_rows(&finite);
    }
    if let Some(cap) = cap {
        let keep = keep_indices(
            t.len(),
            t.width(),
            |i, j| t.row(i).get(j).copied(),
            |i| t.mode(i) != t.mode(i - 1),
            cap,
            8,
        );
        if keep.len() < t.len() {
            t.retain_rows(&keep);
        }
    }
    (t.len() < before).then_some(before)
}

/// Keep the rows `i` (and their modes) for which `keep(i)`.
fn select(points: &mut Vec<Vec<f64>>, modes: &mut Vec<String>, keep: impl Fn(usize) -> bool) {
    let mut i = 0;
    points.retain(|_| {
        i += 1;
        keep(i - 1)
    });
    let mut i = 0;
    modes.retain(|_| {
        i += 1;
        keep(i - 1)
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(n: usize) -> (Vec<Vec<f64>>, Vec<String>) {
        let points: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                let t = i as f64 * 1e-3;
                vec![
                    t,
                    (7.0 * t).sin(),
                    (3.0 * t).cos() + if i == 777_777 { 5.0 } else { 0.0 },
                ]
            })
            .collect();
        let modes = (0..n)
            .map(|i| if i < n / 2 { "a" } else { "b" }.to_string())
            .collect();
        (points, modes)
    }

    #[test]
    fn a_million_points_keep_their_extremes_and_the_switch() {
        let (orig, orig_modes) = trace(1_000_000);
        let (mut p, mut m) = (orig.clone(), orig_modes.clone());
        assert_eq!(thin(&mut p, &mut m, Some(2000)), Some(1_000_000));
        assert!(p.len() <= 2000 && p.len() > 1500, "{}", p.len());
        assert_eq!(p.len(), m.len());
        assert_eq!(p[0], orig[0]);
        assert_eq!(p.last(), orig.last());
        // Rows are original rows with their modes, in order.
        assert!(p.windows(2).all(|w| w[0][0] < w[1][0]));
        for (row, mode) in p.iter().zip(&m) {
            let i = (row[0] / 1e-3).round() as usize;
            assert_eq!(row, &orig[i]);
            assert_eq!(mode, &orig_modes[i]);
        }
        // The extremes of each state, and both sides of the switch.
        for j in 1..3 {
            let max = orig.iter().map(|r| r[j]).fold(f64::MIN, f64::max);
            let min = orig.iter().map(|r| r[j]).fold(f64::MAX, f64::min);
            assert!(p.iter().any(|r| r[j] == max) && p.iter().any(|r| r[j] == min));
        }
        assert!(p.iter().any(|r| r == &orig[499_999]) && p.iter().any(|r| r == &orig[500_000]));
    }

    #[test]
    fn smooth_wide_traces_use_the_bound() {
        // Twelve monotone states: a bucket's extremes are its ends, so many
        // more buckets fit than the worst case (26 rows each) allows.
        let points: Vec<Vec<f64>> = (0..1201)
            .map(|i| (0..13).map(|j| (i * (j + 1)) as f64).collect())
            .collect();
        let modes = vec!["m".to_string(); 1201];
        let keep = keep_rows(&points, &modes, 500);
        assert!(keep.len() <= 500 && keep.len() >= 400, "{}", keep.len());
        assert_eq!((keep[0], *keep.last().unwrap()), (0, 1200));
    }

    #[test]
    fn thinning_a_thinned_wide_trace_keeps_it() {
        // 70 values a row: the bound is 560 rows, above the cap of 500.
        let mut t = Trace::new("a", 70);
        for i in 0..5000 {
            // Noise: each value's extremes fall on rows of their own.
            let row: Vec<f64> = (0..70)
                .map(|j| (((i * 7919 + j * 104_729) % 10_007) as f64).sin())
                .collect();
            t.push(&row, if i < 2500 { "m" } else { "n" });
        }
        assert_eq!(thin_trace(&mut t, Some(500)), Some(5000));
        let once = t.clone();
        assert!(once.len() <= 560 && once.len() > 500, "{}", once.len());
        assert_eq!(thin_trace(&mut t, Some(500)), None);
        assert_eq!(t, once);
    }

    #[test]
    fn short_traces_are_kept_and_non_finite_rows_dropped() {
        let (mut p, mut m) = trace(100);
        assert_eq!(thin(&mut p, &mut m, Some(2000)), None);
        assert_eq!(p.len(), 100);
        p[99][1] = f64::NAN;
        assert_eq!(thin(&mut p, &mut m, None), Some(100));
        assert_eq!((p.len(), m.len()), (99, 99));
        // Malformed rows (short, mismatched modes) do not panic.
        let mut p = vec![vec![], vec![1.0], vec![2.0, 3.0]];
        let mut m = vec![];
        keep_rows(&p, &m, 1);
        thin(&mut p, &mut m, Some(1));
    }
}
