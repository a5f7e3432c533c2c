//! The error map of an observer over a 2-D environment box: per grid cell,
//! the median absolute error of each observed variable and the share of
//! observations as good as the nominal's (the paper's question of where
//! perception fails, before any contract is learned).

use super::{ContractError, Dataset, Environment};

/// Per-cell error statistics of a data set over an environment grid.
#[derive(Clone, Debug, PartialEq)]
pub struct ErrorMap {
    /// The two environment parameters (columns, rows).
    pub env_names: [String; 2],
    /// Cell edges along the first parameter (columns + 1 values).
    pub edges_a: Vec<f64>,
    /// Cell edges along the second parameter (rows + 1 values).
    pub edges_b: Vec<f64>,
    /// The observed variables.
    pub vars: Vec<String>,
    /// `median[k][cell]`: median |ŷ_k − x_k| of the cell's samples (NaN when it has none);
    /// cells are row-major, row = second parameter.
    pub median: Vec<Vec<f64>>,
    /// Share of the cell's samples whose every error is within the nominal
    /// cell's 90th percentile for that variable (NaN when the cell is empty).
    pub good: Vec<f64>,
    /// Samples per cell.
    pub count: Vec<usize>,
    /// The nominal cell's 90th-percentile error per variable (the `good` threshold).
    pub nominal_p90: Vec<f64>,
    /// Index of the cell holding the nominal environment.
    pub nominal_cell: usize,
}

/// Most cells along one environment parameter.
const MAX_CELLS_PER_AXIS: usize = 200;
/// Fewest samples in the nominal cell, whose errors are the map's reference.
const MIN_NOMINAL: usize = 5;

/// Cell edges of `[lo, hi]` split into cells of about `size` (at least one).
fn edges(lo: f64, hi: f64, size: f64) -> Vec<f64> {
    let n = ((hi - lo) / size).round().max(1.0) as usize;
    (0..=n)
        .map(|i| lo + (hi - lo) * i as f64 / n as f64)
        .collect()
}

/// The cell of `v` among `edges` (the last cell is closed).
fn bin(edges: &[f64], v: f64) -> usize {
    let n = edges.len() - 1;
    edges[1..n].iter().take_while(|&&e| v >= e).count()
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * q).round() as usize]
}

impl ErrorMap {
    /// The map of `data` (whose environments lie in `env`, a 2-D box) over
    /// cells of about `cell` × `cell` (in the parameters' own units).
    pub fn new(data: &Dataset, env: &Environment, cell: f64) -> Result<ErrorMap, ContractError> {
        if env.dim() != 2 {
            return Err(ContractError::invalid(
                "environment",
                format!(
                    "an error map needs 2 environment parameters, got {}",
                    env.dim()
                ),
            ));
        }
        if !(cell.is_finite() && cell > 0.0) {
            return Err(ContractError::invalid(
                "cell",
                format!("must be positive, got {cell}"),
            ));
        }
        let ivs = env.bounds.intervals();
        for iv in ivs {
            if iv.width() / cell > MAX_CELLS_PER_AXIS as f64 {
                return Err(ContractError::invalid(
                    "cell",
                    format!(
                        "{cell} gives more than {MAX_CELLS_PER_AXIS} cells along [{}, {}]",
                        iv.lo, iv.hi
                    ),
                ));
            }
        }
        let (ea, eb) = (
            edges(ivs[0].lo, ivs[0].hi, cell),
            edges(ivs[1].lo, ivs[1].hi, cell),
        );
        let cols = ea.len() - 1;
        let cells = cols * (eb.len() - 1);
        let index: Vec<usize> = data
            .observed
            .iter()
            .map(|v| {
                data.state_names
                    .iter()
                    .position(|s| s == v)
                    .expect("observed variables are states")
            })
            .collect();
        let mut errs = vec![vec![Vec::new(); cells]; index.len()];
        let mut of_cell = Vec::with_capacity(data.len());
        for i in 0..data.len() {
            let e = data.e(i);
            let c = bin(&eb, e[1]) * cols + bin(&ea, e[0]);
            of_cell.push(c);
            for (k, &xi) in index.iter().enumerate() {
                errs[k][c].push((data.y(i)[k] - data.x(i)[xi]).abs());
            }
        }
        let nominal_cell = bin(&eb, env.nominal[1]) * cols + bin(&ea, env.nominal[0]);
        let at_nominal = errs.first().map_or(0, |per| per[nominal_cell].len());
        if at_nominal < MIN_NOMINAL {
            return Err(ContractError::invalid(
                "samples",
                format!(
                    "{at_nominal} samples fall in the nominal cell, the map's reference needs {MIN_NOMINAL}: \
                     draw more samples or use larger cells"
                ),
            ));
        }
        let nominal_p90: Vec<f64> = errs
            .iter()
            .map(|per| quantile(&mut per[nominal_cell].clone(), 0.9))
            .collect();
        let mut good_n = vec![0usize; cells];
        let mut count = vec![0usize; cells];
        for (i, &c) in of_cell.iter().enumerate() {
            count[c] += 1;
            let ok = index
                .iter()
                .enumerate()
                .all(|(k, &xi)| (data.y(i)[k] - data.x(i)[xi]).abs() <= nominal_p90[k]);
            good_n[c] += ok as usize;
        }
        let median = errs
            .iter_mut()
            .map(|per| per.iter_mut().map(|v| quantile(v, 0.5)).collect())
            .collect();
        let good = good_n
            .iter()
            .zip(&count)
            .map(|(&g, &n)| if n > 0 { g as f64 / n as f64 } else { f64::NAN })
            .collect();
        Ok(ErrorMap {
            env_names: [env.names()[0].clone(), env.names()[1].clone()],
            edges_a: ea,
            edges_b: eb,
            vars: data.observed.clone(),
            median,
            good,
            count,
            nominal_p90,
            nominal_cell,
        })
    }

    /// Number of columns (cells along the first parameter).
    pub fn cols(&self) -> usize {
        self.edges_a.len() - 1
    }

    /// Number of rows (cells along the second parameter).
    pub fn rows(&self) -> usize {
        self.edges_b.len() - 1
    }

    /// The map as CSV: one line per cell with its bounds, count, good share and medians.
    pub fn to_csv(&self) -> String {
        let [a, b] = &self.env_names;
        let mut s = format!("{a}_lo,{a}_hi,{b}_lo,{b}_hi,samples,good");
        for v in &self.vars {
            s.push_str(&format!(",median_abs_err_{v}"));
        }
        s.push('\n');
        for r in 0..self.rows() {
            for c in 0..self.cols() {
                let i = r * self.cols() + c;
                s.push_str(&format!(
                    "{},{},{},{},{},{}",
                    self.edges_a[c],
                    self.edges_a[c + 1],
                    self.edges_b[r],
                    self.edges_b[r + 1],
                    self.count[i],
                    self.good[i]
                ));
                for m in &self.median {
                    s.push_str(&format!(",{}", m[i]));
                }
                s.push('\n');
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_bin_samples_and_the_bad_corner_shows() {
        let env = Environment::new(&[("a", 0.0, 1.0), ("b", 0.0, 1.0)], &[0.1, 0.1]).unwrap();
        let mut d = Dataset::empty(
            vec!["x".into()],
            vec!["a".into(), "b".into()],
            vec!["x".into()],
        );
        // Error 0.1 everywhere but 5.0 in the corner a, b > 0.5.
        for i in 0..20 {
            for j in 0..20 {
                let e = [(i as f64 + 0.5) / 20.0, (j as f64 + 0.5) / 20.0];
                let err = if e[0] > 0.5 && e[1] > 0.5 { 5.0 } else { 0.1 };
                d.push(&[1.0], &e, &[1.0 + err]);
            }
        }
        let m = ErrorMap::new(&d, &env, 0.5).unwrap();
        assert_eq!((m.cols(), m.rows()), (2, 2));
        assert_eq!(m.count, vec![100; 4]);
        assert_eq!(m.nominal_cell, 0);
        assert!((m.median[0][0] - 0.1).abs() < 1e-12 && (m.median[0][3] - 5.0).abs() < 1e-12);
        assert_eq!(m.good, vec![1.0, 1.0, 1.0, 0.0]);
        assert_eq!(m.to_csv().lines().count(), 5);
        assert!(ErrorMap::new(&d, &env, 0.0).is_err());
        assert!(
            ErrorMap::new(&d, &env, 1e-6).is_err(),
            "a million cells per axis"
        );
        assert!(
            ErrorMap::new(&d, &env, 0.04).is_err(),
            "one sample in the nominal cell"
        );
    }
}
