//! A learned perception contract M(x) = ball(M_c(x), M_r(x)) per observed
//! dimension, its conformance on data, and (de)serialisation.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{io, ContractError, Dataset, Model};
use crate::geom::{num, BoxN, Interval};

/// The contract of one observed state variable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DimContract {
    /// The observed state variable.
    pub var: String,
    /// Its index in the agent's state.
    pub index: usize,
    /// The centre model M_c.
    pub centre: Model,
    /// The radius model M_r (clamped at 0 where it is negative).
    pub radius: Model,
}

impl DimContract {
    /// M_r(x) ≥ 0 (NaN where the model is undefined).
    pub fn radius_at(&self, x: &[f64]) -> f64 {
        let r = self.radius.eval(x);
        if r.is_nan() {
            r
        } else {
            r.max(0.0)
        }
    }

    /// Whether the estimate `y` lies in the contract's interval at `x` (never where a model is NaN).
    pub fn holds(&self, x: &[f64], y: f64) -> bool {
        (y - self.centre.eval(x)).abs() <= self.radius_at(x)
    }

    /// Sound bound on M_r over the box `x` (never negative).
    pub fn max_radius(&self, x: &[Interval]) -> f64 {
        let r = self.radius.eval_interval(x);
        if r.is_nan() {
            f64::INFINITY
        } else {
            r.hi.max(0.0)
        }
    }
}

/// Conformance of a contract on a data set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Conformance {
    /// Samples.
    pub samples: usize,
    /// Fraction of samples with every observed dimension inside M(x) at once.
    pub joint: f64,
    /// Per observed dimension, the fraction inside its interval.
    pub per_dim: Vec<f64>,
    /// Hoeffding lower bound on the true conformance at confidence 1 − δ:
    /// `joint − sqrt(ln(1/δ) / (2 n))` for independent samples; for samples
    /// in closed-loop runs, over the runs (the independent units): the mean
    /// of the runs' conformances minus `sqrt(ln(1/δ) / (2 runs))`.
    pub lower_bound: f64,
    /// The number of runs the bound counts, when the samples come in runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runs: Option<usize>,
    /// The δ of the bound.
    pub delta: f64,
}

impl Conformance {
    /// What the lower bound rests on: `Hoeffding`, or for samples in
    /// closed-loop runs `Hoeffding over N runs` (the runs are independent,
    /// the samples along one run are not).
    pub fn basis(&self) -> String {
        match self.runs {
            None => "Hoeffding".into(),
            Some(r) => {
                format!("Hoeffding over its {r} runs: samples along one run are not independent")
            }
        }
    }
}

/// A learned perception contract for one agent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contract {
    /// The agent's id.
    pub agent: String,
    /// The agent's state names (the models index into this state).
    pub state_names: Vec<String>,
    /// One contract per observed variable.
    pub dims: Vec<DimContract>,
    /// The environment set Ẽ the data came from (its bounding box when `cells` is set).
    pub environment: BoxN,
    /// When Ẽ is a union of grid cells (DaRePC), the cells; `environment` is their hull.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cells: Option<Vec<BoxN>>,
    /// The state region X̃ the data came from.
    pub region: BoxN,
    /// Target conformance pr.
    pub pr: f64,
    /// ε: the calibration aims at pr + ε.
    pub epsilon: f64,
    /// δ: confidence 1 − δ of the Hoeffding bound.
    pub delta: f64,
    /// Conformance on the training data.
    pub training: Conformance,
    /// Conformance on fresh validation samples, when they were drawn.
    pub validation: Option<Conformance>,
}

impl Contract {
    /// Whether every observed estimate `y` (in the contract's dimension order) lies in M(x).
    pub fn holds(&self, x: &[f64], y: &[f64]) -> bool {
        self.dims.iter().zip(y).all(|(d, &v)| d.holds(x, v))
    }

    /// Conformance on `data` (its observed variables must match the contract's).
    pub fn conformance(&self, data: &Dataset) -> Result<Conformance, ContractError> {
        let vars: Vec<&str> = self.dims.iter().map(|d| d.var.as_str()).collect();
        if data
            .observed
            .iter()
            .map(String::as_str)
            .ne(vars.iter().copied())
            || data.state_names != self.state_names
        {
            return Err(ContractError::invalid(
                "data",
                format!(
                    "the data observes {:?} over states {:?}; the contract {:?} over {:?}",
                    data.observed, data.state_names, vars, self.state_names
                ),
            ));
        }
        Ok(conformance(&self.dims, data, self.delta))
    }

    /// The environment set as text: `name in [lo, hi], …`, or the cells within that hull.
    pub fn environment_text(&self) -> String {
        let parts: Vec<String> = self
            .environment
            .names()
            .iter()
            .zip(self.environment.intervals())
            .map(|(n, i)| format!("{n} in [{}, {}]", readable(i.lo), readable(i.hi)))
            .collect();
        match &self.cells {
            None => parts.join(", "),
            Some(c) => format!(
                "in {} grid cells (listed in the contract file) within {}",
                c.len(),
                parts.join(", ")
            ),
        }
    }

    /// Whether the environment `e` lies in the contract's environment set.
    pub fn covers(&self, e: &[f64]) -> bool {
        match &self.cells {
            None => self.environment.contains_point(e),
            Some(c) => c.iter().any(|b| b.contains_point(e)),
        }
    }

    /// Write as pretty JSON.
    pub fn save(&self, path: &Path) -> Result<(), ContractError> {
        let s = serde_json::to_string_pretty(self).expect("a contract serialises");
        std::fs::write(path, s + "\n").map_err(|e| io(path, e))
    }

    /// Read a contract written by [`Contract::save`], checking its
    /// consistency; errors name the file and the field.
    pub fn load(path: &Path) -> Result<Contract, ContractError> {
        let s = std::fs::read_to_string(path).map_err(|e| io(path, e))?;
        Contract::from_json(&s).map_err(|e| match e {
            ContractError::Invalid { field, message } => ContractError::Invalid {
                field: format!("{}: {field}", path.display()),
                message,
            },
            other => other,
        })
    }

    /// Parse and check the text of a contract file (untrusted input: unknown
    /// keys, trailing text, out-of-range settings and inconsistent models are
    /// errors naming the field, e.g. `dims[0].centre.coef[2]`).
    pub fn from_json(text: &str) -> Result<Contract, ContractError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let c: Contract = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
            let path = e.path().to_string();
            ContractError::invalid(
                crate::text::clip(if path == "." { "(file)" } else { &path }, 200),
                crate::text::serde_message(&e.into_inner()),
            )
        })?;
        de.end().map_err(|e| {
            ContractError::invalid(
                "(file)",
                format!(
                    "unexpected text after the contract's JSON object at line {} column {}",
                    e.line(),
                    e.column()
                ),
            )
        })?;
        c.check().map_err(|e| match e {
            // Names from the file may be long: keep the message readable.
            ContractError::Invalid { field, message } => ContractError::Invalid {
                field: crate::text::clip(&field, 200),
                message: crate::text::clip(&message, 800),
            },
            other => other,
        })?;
        Ok(c)
    }

    /// The checks of [`Contract::from_json`] on a parsed contract.
    fn check(&self) -> Result<(), ContractError> {
        let bad = |f: &str, m: String| Err(ContractError::invalid(f, m));
        let names = &self.state_names;
        let n = names.len();
        if n == 0 {
            return bad("state_names", "at least one state is needed".into());
        }
        if let Some((i, s)) = names
            .iter()
            .enumerate()
            .find(|(i, s)| s.is_empty() || names[..*i].contains(s))
        {
            return bad(
                &format!("state_names[{i}]"),
                format!("'{}' is empty or repeated", crate::text::echo(s)),
            );
        }
        let open = |v: f64| v > 0.0 && v < 1.0;
        if !open(self.pr) {
            return bad("pr", format!("must be in (0, 1), got {}", num(self.pr)));
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0 && self.pr + self.epsilon <= 1.0) {
            return bad(
                "epsilon",
                format!(
                    "must be > 0 with pr + epsilon <= 1 (pr = {}), got {}",
                    num(self.pr),
                    num(self.epsilon)
                ),
            );
        }
        if !open(self.delta) {
            return bad(
                "delta",
                format!("must be in (0, 1), got {}", num(self.delta)),
            );
        }
        if self.dims.is_empty() {
            return bad("dims", "at least one observed variable is needed".into());
        }
        for (k, d) in self.dims.iter().enumerate() {
            let at = |f: &str| format!("dims[{k}].{f}");
            if self.dims[..k].iter().any(|o| o.var == d.var) {
                return bad(
                    &at("var"),
                    format!("'{}' has two contracts", crate::text::echo(&d.var)),
                );
            }
            if !(d.index < n && names[d.index] == d.var) {
                return bad(
                    &at("index"),
                    format!(
                        "{} is not the index of '{}' in state_names",
                        d.index,
                        crate::text::echo(&d.var)
                    ),
                );
            }
            for (what, m) in [("centre", &d.centre), ("radius", &d.radius)] {
                model_check(m, names)
                    .map_err(|(f, msg)| ContractError::invalid(at(&format!("{what}.{f}")), msg))?;
            }
        }
        for (what, b) in [("region", &self.region), ("environment", &self.environment)] {
            if b.first_unbounded().is_some() {
                return bad(what, "every bound and width must be finite".into());
            }
        }
        if self.region.names() != names.as_slice() {
            return bad(
                "region.names",
                format!(
                    "must be the state names {names:?}, got {:?}",
                    self.region.names()
                ),
            );
        }
        if let Some(cells) = &self.cells {
            if cells.is_empty() {
                return bad(
                    "cells",
                    "an empty list (leave 'cells' out for the whole environment box)".into(),
                );
            }
            for (k, c) in cells.iter().enumerate() {
                if c.names() != self.environment.names() || c.first_unbounded().is_some() {
                    return bad(
                        &format!("cells[{k}]"),
                        "must be a finite box over the environment's parameters".into(),
                    );
                }
            }
        }
        let conf = [
            ("training", Some(&self.training)),
            ("validation", self.validation.as_ref()),
        ];
        for (what, c) in conf {
            let Some(c) = c else { continue };
            let frac = |v: f64| (0.0..=1.0).contains(&v);
            let ok = frac(c.joint)
                && c.per_dim.len() == self.dims.len()
                && c.per_dim.iter().all(|v| frac(*v))
                && c.lower_bound.is_finite()
                && c.lower_bound <= 1.0
                && open(c.delta)
                && c.runs.is_none_or(|r| r >= 1 && r <= c.samples);
            if !ok {
                return bad(
                    what,
                    "inconsistent conformance (fractions in [0, 1], one per observed variable, delta in (0, 1), runs at most samples)".into(),
                );
            }
        }
        Ok(())
    }
}

/// A model's consistency against the state names: `(field, message)` on failure.
fn model_check(m: &Model, names: &[String]) -> Result<(), (String, String)> {
    let n = names.len();
    let k = m.index.len();
    if m.inputs.len() != k || m.mean.len() != k || m.scale.len() != k {
        return Err((
            "index".into(),
            format!(
                "inputs, index, mean and scale must have one entry per input (got {}, {k}, {}, {})",
                m.inputs.len(),
                m.mean.len(),
                m.scale.len()
            ),
        ));
    }
    for (j, (&i, name)) in m.index.iter().zip(&m.inputs).enumerate() {
        if m.index[..j].contains(&i) {
            return Err((format!("index[{j}]"), format!("input {i} is listed twice")));
        }
        if !(i < n && names[i] == *name) {
            return Err((
                format!("index[{j}]"),
                format!(
                    "{i} is not the index of '{}' in state_names",
                    crate::text::echo(name)
                ),
            ));
        }
    }
    // k distinct inputs among the states: the feature count cannot overflow.
    let want = m.basis.count(k);
    if m.coef.len() != want {
        return Err((
            "coef".into(),
            format!("{} coefficients for {want} features", m.coef.len()),
        ));
    }
    for (f, v) in [("coef", &m.coef), ("mean", &m.mean), ("scale", &m.scale)] {
        if let Some(j) = v.iter().position(|x| !x.is_finite()) {
            return Err((format!("{f}[{j}]"), "must be a finite number".into()));
        }
    }
    if let Some(j) = m.scale.iter().position(|s| *s <= 0.0) {
        return Err((format!("scale[{j}]"), "must be positive".into()));
    }
    Ok(())
}

/// Joint and per-dimension conformance of `dims` on `data`.
pub(crate) fn conformance(dims: &[DimContract], data: &Dataset, delta: f64) -> Conformance {
    let n = data.len();
    let mut per = vec![0usize; dims.len()];
    let mut joint = 0usize;
    for i in 0..n {
        let (x, y) = (data.x(i), data.y(i));
        let mut all = true;
        for (k, d) in dims.iter().enumerate() {
            if d.holds(x, y[k]) {
                per[k] += 1;
            } else {
                all = false;
            }
        }
        joint += all as usize;
    }
    let frac = |c: usize| if n == 0 { 0.0 } else { c as f64 / n as f64 };
    let j = frac(joint);
    let by_run = data.in_runs().then(|| run_conformance(dims, data));
    let lower_bound = match &by_run {
        _ if n == 0 => 0.0,
        None => j - super::hoeffding_epsilon(n, delta),
        Some(c) => {
            c.iter().sum::<f64>() / c.len() as f64 - super::hoeffding_epsilon(c.len(), delta)
        }
    };
    Conformance {
        samples: n,
        joint: j,
        per_dim: per.into_iter().map(frac).collect(),
        lower_bound,
        runs: by_run.map(|c| c.len()),
        delta,
    }
}

/// Per closed-loop run (in order of first appearance), the fraction of its
/// samples inside M(x) in every dimension.
fn run_conformance(dims: &[DimContract], data: &Dataset) -> Vec<f64> {
    let mut runs: Vec<(u64, usize, usize)> = Vec::new();
    let mut at = std::collections::HashMap::new();
    for i in 0..data.len() {
        let r = data.run(i).expect("a data set in runs");
        let k = *at.entry(r).or_insert_with(|| {
            runs.push((r, 0, 0));
            runs.len() - 1
        });
        let (x, y) = (data.x(i), data.y(i));
        runs[k].1 += dims.iter().zip(y).all(|(d, &v)| d.holds(x, v)) as usize;
        runs[k].2 += 1;
    }
    runs.iter()
        .map(|&(_, ok, all)| ok as f64 / all as f64)
        .collect()
}

/// A bound for reading: grid edges like `-1 + 4 · 0.2` print as `-0.2`, not
/// `-0.19999999999999996` (rounded to nine decimals, never `-0`).
fn readable(v: f64) -> f64 {
    let r = (v * 1e9).round() / 1e9;
    if r == 0.0 {
        0.0
    } else {
        r
    }
}
