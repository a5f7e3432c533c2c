//! `versa darepc`: sample the observer once over E0 (cached), run DaRePC,
//! validate with simulations, write result.json, the contract and the figures.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};

use crate::analysis::darepc::{
    convergence, darepc, validate_runs, DarepcResult, Hooks, Validation,
};
use crate::analysis::Verdict;
use crate::contracts::Dataset;
use crate::plot::{self, PlotOptions};
use crate::reach::RequirementItem;
use crate::report::{fnv1a_hex, Report};
use crate::report::{DarepcTiming, Detail};
use crate::scenario::Registry;

use super::{load_only, progress, sanitize};

/// What the data cache was drawn with; a cache is reused only when all match.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct CacheKey {
    /// Hash of the scenario without the sections that do not change the samples.
    scenario_hash: String,
    /// Hash of the `versa` executable: the observer (and its embedded networks) is part of it.
    binary_hash: String,
    samples: usize,
    seed: u64,
}

/// Settings from the command line.
pub struct Flags {
    /// What result.json keeps of the tubes and traces.
    pub detail: Detail,
    /// The scenario.
    pub scenario: PathBuf,
    /// Output directory.
    pub out: Option<PathBuf>,
    /// A data file to use instead of sampling.
    pub data: Option<PathBuf>,
    /// Samples over E0.
    pub samples: Option<usize>,
    /// Validation runs under Ẽ.
    pub inside: Option<usize>,
    /// Validation runs under E0 \ Ẽ.
    pub outside: Option<usize>,
    /// Resample even when the cache matches.
    pub resample: bool,
    /// Run the convergence study with these ShrinkEnv counts instead of DaRePC.
    pub convergence: Option<Vec<usize>>,
    /// Override the contract's pr.
    pub pr: Option<f64>,
}

/// Run `versa darepc`; returns the verdict (`None` for the convergence study).
pub fn run(f: Flags, registry: &Registry) -> Result<Option<Verdict>> {
    let t0 = Instant::now();
    let loaded = load_only(&f.scenario, registry)?;
    let p = loaded.perception.clone().with_context(|| {
        format!(
            "{}: DaRePC needs an agent with an 'observer' and an 'environment'",
            f.scenario.display()
        )
    })?;
    let setup = p.setup.clone().with_context(|| {
        format!(
            "{}: DaRePC learns contracts: add 'contract' settings",
            f.scenario.display()
        )
    })?;
    let mut opts = loaded.darepc.clone();
    if let Some(n) = f.samples {
        if n == 0 {
            bail!("--samples must be at least 1");
        }
        opts.samples = Some(n);
    }
    if let Some(n) = f.inside {
        opts.runs.inside = n;
    }
    if let Some(n) = f.outside {
        opts.runs.outside = n;
    }
    if let Some(n) = f.samples {
        let max = crate::contracts::MAX_SAMPLES;
        super::budget(
            &f.scenario,
            crate::scenario::budget::at_most("--samples", n, max, "samples drawn"),
        )?;
    }
    if f.samples.is_some() || f.inside.is_some() || f.outside.is_some() {
        super::budget(
            &f.scenario,
            crate::scenario::budget::darepc(&loaded.scenario, &p, &opts, "--samples"),
        )?;
    }
    let n = opts.samples.unwrap_or(setup.samples);
    let dir = f.out.clone().unwrap_or_else(|| {
        PathBuf::from("out")
            .join(sanitize(&loaded.scenario.name))
            .join("darepc")
    });
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let text = std::fs::read(&f.scenario).unwrap_or_default();
    let hash = fnv1a_hex(&text);
    // The data: a given file, the cache, or fresh samples over E0.
    let t = Instant::now();
    let (data, source) = match &f.data {
        Some(path) => (Dataset::read_csv(path)?, "file"),
        None => {
            let key = CacheKey {
                scenario_hash: sampling_hash(&text),
                binary_hash: binary_hash(),
                samples: n,
                seed: setup.seed,
            };
            let (csv, meta) = (dir.join("data.csv"), dir.join("data.json"));
            let hit = !f.resample
                && std::fs::read_to_string(&meta)
                    .ok()
                    .and_then(|s| serde_json::from_str::<CacheKey>(&s).ok())
                    .is_some_and(|k| k == key);
            if hit {
                (Dataset::read_csv(&csv)?, "cache")
            } else {
                let d = progress::count(
                    &format!("sampling the observer over E0 ({n})"),
                    n as u64,
                    |tick| p.draw(&loaded.scenario, &p.environment, n, setup.seed, tick),
                )?;
                d.write_csv(&csv)?;
                std::fs::write(&meta, serde_json::to_string_pretty(&key)? + "\n")
                    .with_context(|| format!("cannot write {}", meta.display()))?;
                (d, "sampled")
            }
        }
    };
    let sampling_s = t.elapsed().as_secs_f64();
    println!(
        "versa darepc — {} ({} samples over E0{})",
        f.scenario.display(),
        data.len(),
        match source {
            "cache" => ", from the cache".to_string(),
            "file" => format!(", from {}", f.data.as_ref().expect("a file").display()),
            _ => String::new(),
        }
    );
    if let Some(rounds) = &f.convergence {
        let mut learn = setup.learn.clone();
        if let Some(pr) = f.pr {
            learn.pr = pr;
        }
        learn.validate()?;
        return study(&p, &data, &opts, rounds, &learn, &dir).map(|_| None);
    }
    let t = Instant::now();
    let res = progress::steps("DaRePC", opts.validation as u64, |log, tick| {
        darepc(&loaded.scenario, &p, &data, &opts, &Hooks { log, tick })
    })?;
    let analysis_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let all_kept = res.environment.kept == res.environment.cells.len();
    let runs = opts.runs.inside
        + if res.counterexample.is_some() || all_kept {
            0
        } else {
            opts.runs.outside
        };
    let validation = (runs > 0).then(|| {
        progress::count("validation runs with the observer", runs as u64, |tick| {
            validate_runs(
                &loaded.scenario,
                &p,
                &res,
                &opts.runs,
                loaded.scenario.seed,
                tick,
            )
        })
    });
    let validation_runs_s = t.elapsed().as_secs_f64();
    let timing = DarepcTiming {
        sampling_s,
        analysis_s,
        validation_runs_s,
        total_s: t0.elapsed().as_secs_f64(),
        data: source.into(),
    };
    let mut report = Report::from_darepc(&loaded.scenario, &res, validation.as_ref(), timing);
    report.scenario.file = Some(f.scenario.display().to_string());
    report.scenario.file_hash = Some(hash);
    report.plot = loaded.plot.clone();
    // The file and the figures show the same (compacted) report.
    report.compact(f.detail);
    let written = write(&dir, &loaded, &res, &report)?;
    let timing = &report.darepc.as_ref().expect("a DaRePC report").timing;
    summary(&res, validation.as_ref(), timing, &written);
    Ok(Some(res.verdict))
}

/// The convergence study: contracts after the given ShrinkEnv counts, their band plots.
fn study(
    p: &crate::scenario::Perception,
    data: &Dataset,
    opts: &crate::analysis::DarepcOptions,
    rounds: &[usize],
    learn: &crate::contracts::LearnOptions,
    dir: &Path,
) -> Result<()> {
    let t = Instant::now();
    let c = progress::spin("learning the contracts", || {
        convergence(p, data, &opts.cell, opts.shrink_fraction, rounds, learn)
    })?;
    let mut written = vec![dir.join("convergence.json")];
    std::fs::write(&written[0], serde_json::to_string_pretty(&c)? + "\n")
        .with_context(|| format!("cannot write {}", written[0].display()))?;
    let mut grid = crate::contracts::EnvGrid::new(&p.environment, &opts.cell)?;
    println!(
        "versa darepc --convergence — {} samples, pr = {}, cells of {:?}, {:.1} s",
        data.len(),
        learn.pr,
        opts.cell,
        t.elapsed().as_secs_f64()
    );
    for s in &c.stages {
        let mut kept = vec![false; grid.cells().len()];
        for &i in &s.cells {
            kept[i] = true;
        }
        grid.set_kept(&kept);
        let own = data.filter_env(|e| grid.keeps(e));
        let radii: Vec<String> = c
            .vars
            .iter()
            .zip(&s.mean_radius)
            .map(|(v, r)| format!("{v} {r:.4}"))
            .collect();
        println!(
            "  ShrinkEnv {:>2}: {:>3} cells, {:>6} samples, conformance {:.2} % (>= {:.2} %), mean radius {}",
            s.shrinks,
            s.kept_cells,
            s.samples,
            100.0 * s.training.joint,
            100.0 * s.training.lower_bound,
            radii.join(", ")
        );
        for d in 0..c.vars.len() {
            let path = dir.join(format!(
                "band-{}-shrink{}.svg",
                sanitize(&c.vars[d]),
                s.shrinks
            ));
            std::fs::write(&path, plot::contract_band_svg(&s.contract, &own, d)?)
                .with_context(|| format!("cannot write {}", path.display()))?;
            written.push(path);
        }
    }
    for (k, n) in c.nested.iter().enumerate() {
        let v: Vec<String> = c
            .vars
            .iter()
            .zip(n)
            .map(|(v, f)| format!("{v} {:.1} %", 100.0 * f))
            .collect();
        println!(
            "  stage {} inside stage {} at: {}",
            c.stages[k + 1].shrinks,
            c.stages[k].shrinks,
            v.join(", ")
        );
    }
    for w in &written {
        println!("  wrote {}", w.display());
    }
    Ok(())
}

/// FNV-1a of the running executable (empty when it cannot be read): a
/// rebuilt `versa` may observe differently, so it does not reuse samples.
fn binary_hash() -> String {
    std::env::current_exe()
        .and_then(std::fs::read)
        .map(|b| fnv1a_hex(&b))
        .unwrap_or_default()
}

/// The hash of the scenario text without the sections sampling does not read
/// (`description`, `requirement`, `verify`, `simulate`, `falsify`, `plot`, `darepc`,
/// and the contract's fitting settings; the sample count is part of the key),
/// so that changing the analysis settings keeps the cached samples.
fn sampling_hash(text: &[u8]) -> String {
    match serde_json::from_slice::<serde_json::Value>(text) {
        Ok(serde_json::Value::Object(mut m)) => {
            for k in [
                "description",
                "requirement",
                "verify",
                "simulate",
                "falsify",
                "plot",
                "darepc",
            ] {
                m.remove(k);
            }
            if let Some(serde_json::Value::Object(c)) = m.get_mut("contract") {
                for k in ["pr", "epsilon", "delta", "centre", "radius", "validation"] {
                    c.remove(k);
                }
            }
            fnv1a_hex(serde_json::Value::Object(m).to_string().as_bytes())
        }
        _ => fnv1a_hex(text),
    }
}

/// Write result.json, the contract and the figures of `report`.
fn write(
    dir: &Path,
    loaded: &crate::scenario::Loaded,
    res: &DarepcResult,
    report: &Report,
) -> Result<Vec<PathBuf>> {
    let mut written = vec![dir.join("result.json"), dir.join("contract.json")];
    crate::report::json::write_file(&written[0], report)
        .with_context(|| format!("cannot write {}", written[0].display()))?;
    res.contract.save(&written[1])?;
    let env = dir.join("environment.svg");
    let title = format!(
        "DaRePC: Ẽ after {} ShrinkEnv ({} of {} cells kept)",
        res.stats.shrink_env,
        res.environment.kept,
        res.environment.cells.len()
    );
    if res.environment.counts.len() == 2 {
        std::fs::write(
            &env,
            plot::environment_map_svg(&res.environment, res.counterexample.as_ref(), &title)?,
        )
        .with_context(|| format!("cannot write {}", env.display()))?;
        written.push(env);
    } else {
        println!(
            "  (no environment map: it draws two environment parameters, this scenario has {})",
            res.environment.counts.len()
        );
    }
    // Tubes with the validation runs.
    let (x, y) = plot::default_axes(report);
    let mut axes = vec![(x.clone(), y.clone())];
    // Each variable a requirement box bounds, over time.
    for item in &loaded.scenario.requirement.items {
        if let RequirementItem::Boxes(pieces) = item {
            for (var, _) in pieces.iter().flat_map(|p| &p.bounds) {
                let pair = ("t".to_string(), var.clone());
                if !axes.contains(&pair) {
                    axes.push(pair);
                }
            }
        }
    }
    if x != "t" && !axes.contains(&("t".to_string(), y.clone())) {
        axes.push(("t".to_string(), y.clone()));
    }
    for (x, y) in axes {
        let path = dir.join(format!("tubes-{}-{}.svg", sanitize(&x), sanitize(&y)));
        plot::write_svg(
            report,
            &PlotOptions {
                x,
                y,
                ..PlotOptions::default()
            },
            &path,
        )?;
        written.push(path);
    }
    Ok(written)
}

/// A run's initial state, compactly.
fn fmt_start(init: &[Vec<f64>]) -> String {
    let agents: Vec<String> = init
        .iter()
        .map(|x| {
            let v: Vec<String> = x.iter().map(|v| format!("{v:.4}")).collect();
            format!("[{}]", v.join(", "))
        })
        .collect();
    agents.join("; ")
}

fn summary(res: &DarepcResult, v: Option<&Validation>, t: &DarepcTiming, written: &[PathBuf]) {
    let s = &res.stats;
    println!("  verdict: {}", res.verdict);
    println!(
        "  RefineState {} times, ShrinkEnv {} times; {} contracts learned; Ẽ keeps {} of {} cells",
        s.refine_state,
        s.shrink_env,
        s.contracts_learned,
        res.environment.kept,
        res.environment.cells.len()
    );
    println!(
        "  contract: {:.2} % of {} fresh samples over Ẽ, so the true conformance is >= {:.2} % at confidence {} % ({}); calibrated to {:.2} % on its {} training samples (target pr + ε′ = {:.2} %)",
        100.0 * res.validation.joint,
        res.validation.samples,
        100.0 * res.validation.lower_bound,
        crate::contracts::confidence_percent(res.contract.delta),
        res.validation.basis(),
        100.0 * res.training.joint,
        res.training.samples,
        100.0 * (res.contract.pr + res.contract.epsilon),
    );
    if let Some(c) = &res.counterexample {
        let b: Vec<String> = c
            .init
            .iter()
            .map(|b| {
                b.names()
                    .iter()
                    .zip(b.intervals())
                    .map(|(n, i)| format!("{n} [{:.4}, {:.4}]", i.lo, i.hi))
                    .collect::<Vec<_>>()
                    .join(", ")
            })
            .collect();
        println!(
            "  counterexample X_c (partition {}): {}; under {} cells",
            if c.partition.is_empty() {
                "X0"
            } else {
                &c.partition
            },
            b.join("; "),
            c.cells.len()
        );
        if let Some(cx) = &c.run {
            let r = &cx.run;
            println!(
                "  a run from X_c whose every observation lies in M violates R at t = {} (robustness {:.3}); start {}{}",
                r.violation_time
                    .map_or("–".to_string(), |t| format!("{t:.2} s")),
                r.robustness,
                fmt_start(&r.init),
                if cx.errors.is_empty() {
                    String::new()
                } else {
                    "; its observation errors are in result.json (darepc.counterexample.run.errors)"
                        .to_string()
                }
            );
        }
    }
    if let Some(v) = v {
        println!(
            "  {} runs from {} under Ẽ: {} satisfy R, {} inside the tubes, conformance along them {}",
            v.inside.len(),
            v.from,
            v.inside_satisfied,
            v.inside_tubes,
            v.inside_conformance
                .map_or("–".to_string(), |c| format!("{:.2} %", 100.0 * c))
        );
        if !v.outside.is_empty() {
            println!(
                "  {} runs under E0 \\ Ẽ: {} violate R",
                v.outside.len(),
                v.outside_violated
            );
        }
    }
    println!(
        "  time: {:.1} s (sampling {:.1} s{}, analysis {:.1} s, validation runs {:.1} s)",
        t.total_s,
        t.sampling_s,
        match t.data.as_str() {
            "cache" => " from the cache",
            "file" => " from the file",
            _ => "",
        },
        t.analysis_s,
        t.validation_runs_s
    );
    println!("  guarantee: {}", super::summary::guarantee(&res.guarantee));
    for w in written {
        println!("  wrote {}", w.display());
    }
}
