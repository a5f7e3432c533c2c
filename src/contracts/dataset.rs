//! Data sets of ⟨x, e, ŷ⟩ samples: drawn in parallel from X̃ × Ẽ (uniformly,
//! or from states along closed-loop runs), stored as CSV with a header, and
//! filtered by environment so that later analyses reuse them ("contracts with
//! fixed training data").

use std::fmt::Write as _;
use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{io, ContractError, Environment, Observer};
use crate::geom::{rng_for, BoxN, Rng};

/// The first line of a data file.
const MAGIC: &str = "# versa dataset v1";

/// Where the sampled states come from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Distribution {
    /// Uniform over the state region X̃.
    #[default]
    Uniform,
    /// Uniform over the states of closed-loop runs from the initial set (the
    /// runs are supplied by the caller, e.g. with the ideal sensor).
    Trajectory,
    /// Every observation of closed-loop runs with the observer itself in the
    /// loop, from initial states uniform over the initial set, each run under
    /// one sampled environment (for stateful observers such as a filter, whose
    /// estimate depends on the path that led to the state: the paper's
    /// DroneRace data). Observations along one run are not independent.
    #[serde(rename = "closed-loop")]
    ClosedLoop,
}

/// How to draw a data set.
#[derive(Clone, Debug)]
pub struct SampleOptions<'a> {
    /// Number of samples.
    pub n: usize,
    /// Seed: sample i uses the stream (seed, i), so results do not depend on threads.
    pub seed: u64,
    /// Uniform over this box (the region X̃) when `pool` is `None`.
    pub region: &'a BoxN,
    /// States to draw from instead (the [`Distribution::Trajectory`] pool).
    pub pool: Option<&'a [Vec<f64>]>,
}

/// A data set: rows of state, environment and estimates.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// The agent's state names (columns of `x`).
    pub state_names: Vec<String>,
    /// Environment parameter names (columns of `e`).
    pub env_names: Vec<String>,
    /// Observed variables (columns of `y`).
    pub observed: Vec<String>,
    xs: Vec<f64>,
    es: Vec<f64>,
    ys: Vec<f64>,
    /// Per sample, the closed-loop run it was observed on, when the samples
    /// come in runs (closed-loop data): samples of one run are not
    /// independent, runs are.
    runs: Option<Vec<u64>>,
}

impl Dataset {
    /// An empty data set with these columns.
    pub fn empty(
        state_names: Vec<String>,
        env_names: Vec<String>,
        observed: Vec<String>,
    ) -> Dataset {
        Dataset {
            state_names,
            env_names,
            observed,
            xs: Vec::new(),
            es: Vec::new(),
            ys: Vec::new(),
            runs: None,
        }
    }

    /// Append an independent sample (a data set in runs takes
    /// [`Dataset::push_in_run`] only).
    pub fn push(&mut self, x: &[f64], e: &[f64], y: &[f64]) {
        debug_assert_eq!(x.len(), self.state_names.len());
        debug_assert!(self.runs.is_none(), "a data set in runs takes push_in_run");
        self.xs.extend_from_slice(x);
        self.es.extend_from_slice(e);
        self.ys.extend_from_slice(y);
    }

    /// Append a sample observed on closed-loop run `run` (every sample of a
    /// data set in runs must say its run).
    pub fn push_in_run(&mut self, run: u64, x: &[f64], e: &[f64], y: &[f64]) {
        debug_assert!(self.is_empty() || self.runs.is_some());
        let runs = self.runs.get_or_insert_with(Vec::new);
        runs.push(run);
        self.xs.extend_from_slice(x);
        self.es.extend_from_slice(e);
        self.ys.extend_from_slice(y);
    }

    /// The run of sample `i`, when the samples come in runs.
    pub fn run(&self, i: usize) -> Option<u64> {
        self.runs.as_ref().map(|r| r[i])
    }

    /// Whether the samples come in closed-loop runs.
    pub fn in_runs(&self) -> bool {
        self.runs.is_some()
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.xs.len() / self.state_names.len().max(1)
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// State of sample `i`.
    pub fn x(&self, i: usize) -> &[f64] {
        let k = self.state_names.len();
        &self.xs[i * k..(i + 1) * k]
    }

    /// Environment of sample `i`.
    pub fn e(&self, i: usize) -> &[f64] {
        let k = self.env_names.len();
        &self.es[i * k..(i + 1) * k]
    }

    /// Estimates of sample `i`.
    pub fn y(&self, i: usize) -> &[f64] {
        let k = self.observed.len();
        &self.ys[i * k..(i + 1) * k]
    }

    /// All states, row-major.
    pub fn states(&self) -> &[f64] {
        &self.xs
    }

    /// The samples whose environment satisfies `keep`.
    pub fn filter_env(&self, keep: impl Fn(&[f64]) -> bool) -> Dataset {
        let mut out = Dataset::empty(
            self.state_names.clone(),
            self.env_names.clone(),
            self.observed.clone(),
        );
        for i in 0..self.len() {
            if keep(self.e(i)) {
                match self.run(i) {
                    Some(r) => out.push_in_run(r, self.x(i), self.e(i), self.y(i)),
                    None => out.push(self.x(i), self.e(i), self.y(i)),
                }
            }
        }
        out
    }

    /// The samples whose environment lies in the box `env`.
    pub fn within(&self, env: &BoxN) -> Dataset {
        self.filter_env(|e| env.contains_point(e))
    }

    /// Write as CSV: a magic line, a header `x.NAME,…,e.NAME,…,y.NAME,…`
    /// (led by a `run` column for data in runs), one row per sample.
    pub fn write_csv(&self, path: &Path) -> Result<(), ContractError> {
        let mut s = String::with_capacity(self.len() * 16 * (self.state_names.len() + 4));
        s.push_str(MAGIC);
        s.push('\n');
        let head: Vec<String> = self
            .runs
            .iter()
            .map(|_| "run".to_string())
            .chain(self.state_names.iter().map(|n| format!("x.{n}")))
            .chain(self.env_names.iter().map(|n| format!("e.{n}")))
            .chain(self.observed.iter().map(|n| format!("y.{n}")))
            .collect();
        s.push_str(&head.join(","));
        s.push('\n');
        for i in 0..self.len() {
            let mut first = true;
            if let Some(r) = self.run(i) {
                let _ = write!(s, "{r}");
                first = false;
            }
            for v in self.x(i).iter().chain(self.e(i)).chain(self.y(i)) {
                if !first {
                    s.push(',');
                }
                first = false;
                let _ = write!(s, "{v}");
            }
            s.push('\n');
        }
        std::fs::write(path, s).map_err(|e| io(path, e))
    }

    /// Read a file written by [`Dataset::write_csv`].
    pub fn read_csv(path: &Path) -> Result<Dataset, ContractError> {
        let text = std::fs::read_to_string(path).map_err(|e| io(path, e))?;
        Dataset::from_csv_str(&text, path)
    }

    /// Parse the text of a data file (untrusted input: every cell must be a
    /// finite number, and there must be at least one row); `path` names it in errors.
    pub fn from_csv_str(text: &str, path: &Path) -> Result<Dataset, ContractError> {
        let mut lines = text.lines();
        if lines.next().map(str::trim) != Some(MAGIC) {
            return Err(io(
                path,
                format!("not a versa data file (the first line must be `{MAGIC}`)"),
            ));
        }
        let head = lines
            .next()
            .ok_or_else(|| io(path, "missing the header line"))?;
        let (mut sn, mut en, mut on) = (Vec::new(), Vec::new(), Vec::new());
        let in_runs = head.split(',').next().map(str::trim) == Some("run");
        for (c, col) in head.split(',').enumerate().skip(in_runs as usize) {
            let col = col.trim();
            match col.split_once('.') {
                Some(("x", n)) if en.is_empty() && on.is_empty() => sn.push(n.to_string()),
                Some(("e", n)) if on.is_empty() => en.push(n.to_string()),
                Some(("y", n)) => on.push(n.to_string()),
                _ => {
                    return Err(io(
                        path,
                        format!(
                        "header column {} `{}`: expected x.NAME…, e.NAME…, y.NAME… in that order",
                        c + 1,
                        crate::text::echo(&col)
                    ),
                    ))
                }
            }
        }
        if sn.is_empty() || on.is_empty() {
            return Err(io(
                path,
                "the header needs at least one x.NAME and one y.NAME column",
            ));
        }
        for names in [&sn, &en, &on] {
            if let Some(n) = names
                .iter()
                .enumerate()
                .find(|(i, n)| n.is_empty() || names[..*i].contains(n))
            {
                return Err(io(
                    path,
                    format!(
                        "header: column name `{}` is empty or repeated",
                        crate::text::echo(n.1)
                    ),
                ));
            }
        }
        let w = in_runs as usize + sn.len() + en.len() + on.len();
        let mut d = Dataset::empty(sn, en, on);
        let mut row = Vec::with_capacity(w);
        for (l, line) in lines.enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            row.clear();
            for (c, f) in line.split(',').enumerate() {
                let v = f.trim().parse::<f64>().map_err(|_| {
                    io(
                        path,
                        format!(
                            "line {}: `{}` is not a number",
                            l + 3,
                            crate::text::echo(&f)
                        ),
                    )
                })?;
                // `NaN` and `inf` parse, but no sample has them: a NaN
                // counted in a conformance would say nothing about it.
                if !v.is_finite() {
                    let col = head.split(',').nth(c).map_or("?", str::trim);
                    return Err(io(
                        path,
                        format!(
                            "line {}, column `{}`: `{}` is not a finite number",
                            l + 3,
                            crate::text::echo(&col),
                            crate::text::echo(&f.trim())
                        ),
                    ));
                }
                row.push(v);
            }
            if row.len() != w {
                return Err(io(
                    path,
                    format!("line {}: {} fields, the header has {w}", l + 3, row.len()),
                ));
            }
            let row = &row[in_runs as usize..];
            let (a, b) = (d.state_names.len(), d.state_names.len() + d.env_names.len());
            if in_runs {
                let r = line.split(',').next().unwrap_or("").trim();
                let run = r.parse::<u64>().map_err(|_| {
                    io(
                        path,
                        format!(
                            "line {}: run `{}` is not a run number",
                            l + 3,
                            crate::text::echo(&r)
                        ),
                    )
                })?;
                d.push_in_run(run, &row[..a], &row[a..b], &row[b..]);
            } else {
                d.push(&row[..a], &row[a..b], &row[b..]);
            }
        }
        if d.is_empty() {
            return Err(io(
                path,
                "no data rows: a data file needs at least one sample below its header",
            ));
        }
        Ok(d)
    }
}

/// One sample: state, environment, estimates.
type Row = (Vec<f64>, Vec<f64>, Vec<f64>);

/// Draw `opts.n` samples ⟨x, e, ĥ(x, e)⟩ in parallel; `progress` is called with
/// the number of samples finished since its last call.
pub fn sample(
    observer: &dyn Observer,
    state_names: &[String],
    env: &Environment,
    opts: &SampleOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Dataset, ContractError> {
    sample_with(
        observer,
        state_names,
        env.names(),
        &|rng| env.sample(rng),
        opts,
        progress,
    )
}

/// [`sample`] with environments drawn by `draw_env` (e.g. uniform over a union of cells).
pub fn sample_with(
    observer: &dyn Observer,
    state_names: &[String],
    env_names: &[String],
    draw_env: &(dyn Fn(&mut Rng) -> Vec<f64> + Sync),
    opts: &SampleOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Dataset, ContractError> {
    let observed: Vec<String> = observer
        .observed()
        .iter()
        .map(|&i| state_names[i].clone())
        .collect();
    if opts.region.dim() != state_names.len() {
        return Err(ContractError::invalid(
            "contract.region",
            "the region must cover every state variable",
        ));
    }
    if let Some(p) = opts.pool {
        if p.is_empty() {
            return Err(ContractError::invalid(
                "contract.distribution",
                "no states to sample from",
            ));
        }
    }
    let no = observed.len();
    // Small chunks: a camera observation takes milliseconds, and rayon needs tasks to share.
    const CHUNK: usize = 32;
    let chunks: Vec<Result<Vec<Row>, ContractError>> = (0..opts.n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut out = Vec::with_capacity(CHUNK);
            for i in c * CHUNK..((c + 1) * CHUNK).min(opts.n) {
                let mut rng = rng_for(opts.seed, i as u64);
                let x = match opts.pool {
                    Some(p) => p[rand::Rng::random_range(&mut rng, 0..p.len())].clone(),
                    None => opts.region.sample_uniform(&mut rng),
                };
                let e = draw_env(&mut rng);
                if e.len() != env_names.len() {
                    return Err(ContractError::invalid(
                        "environment",
                        format!(
                            "an environment of {} values for the {} parameters {:?}",
                            e.len(),
                            env_names.len(),
                            env_names
                        ),
                    ));
                }
                let mut y = vec![0.0; no];
                observer.estimate(&x, &e, &mut y)?;
                out.push((x, e, y));
            }
            progress(out.len() as u64);
            Ok(out)
        })
        .collect();
    let mut d = Dataset::empty(state_names.to_vec(), env_names.to_vec(), observed);
    for c in chunks {
        for (x, e, y) in c? {
            d.push(&x, &e, &y);
        }
    }
    Ok(d)
}
