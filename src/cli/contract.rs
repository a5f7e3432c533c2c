//! `versa contract learn | check`: LearnContract on a scenario's observer,
//! and the conformance of a contract on a data file.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Subcommand;

use crate::contracts::{Conformance, Contract, Dataset};
use crate::plot::contract_band_svg;
use crate::scenario::Registry;

use super::common::{load_only, sanitize};
use super::progress;

/// The `contract` sub-commands.
#[derive(Subcommand)]
pub enum ContractCommand {
    /// Draw data with the scenario's observer and learn a perception contract.
    Learn {
        /// The scenario file (with an agent `observer`, an `environment` and `contract` settings).
        scenario: PathBuf,
        /// Output directory (default: `out/<scenario name>/contract`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Training samples (default: the scenario's, or Proposition 2's n).
        #[arg(long)]
        samples: Option<usize>,
        /// Sampling seed (default: the scenario's).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// The conformance of a contract on a data file.
    Check {
        /// A `contract.json` written by `versa contract learn`.
        contract: PathBuf,
        /// A data file (`training.csv`, `validation.csv`, or any with the same columns).
        #[arg(long)]
        data: PathBuf,
    },
}

/// Run a `contract` sub-command.
pub fn run(cmd: ContractCommand, registry: &Registry) -> Result<()> {
    match cmd {
        ContractCommand::Learn {
            scenario,
            out,
            samples,
            seed,
        } => learn(registry, &scenario, out, samples, seed),
        ContractCommand::Check { contract, data } => {
            let c = Contract::load(&contract)?;
            let d = Dataset::read_csv(&data)?;
            let conf = c.conformance(&d)?;
            println!(
                "versa contract check — {} on {}",
                contract.display(),
                data.display()
            );
            print_conformance("data", &c, &conf);
            Ok(())
        }
    }
}

fn learn(
    registry: &Registry,
    scenario: &Path,
    out: Option<PathBuf>,
    samples: Option<usize>,
    seed: Option<u64>,
) -> Result<()> {
    let loaded = load_only(scenario, registry)?;
    let mut p = loaded.perception.clone().with_context(|| {
        format!(
            "{}: no agent has an 'observer' to learn a contract for",
            scenario.display()
        )
    })?;
    let setup = p.setup.as_mut().with_context(|| {
        format!(
            "{}: add 'contract' settings (region, pr, epsilon, delta)",
            scenario.display()
        )
    })?;
    if let Some(n) = samples {
        if let Some(need) = setup.learn.samples_needed() {
            if n < need {
                anyhow::bail!("--samples {n} < {need}, the samples Proposition 2 needs at epsilon = {:?}, delta = {}", setup.learn.epsilon, setup.learn.delta);
            }
        }
        if n > crate::contracts::MAX_SAMPLES {
            anyhow::bail!(
                "--samples {n}: at most {} samples",
                crate::contracts::MAX_SAMPLES
            );
        }
        setup.samples = n;
    }
    if let Some(s) = seed {
        setup.seed = s;
    }
    let total = setup.samples.saturating_add(setup.validation) as u64;
    let n = setup.samples;
    super::common::budget(
        scenario,
        crate::scenario::budget::contract(&loaded.scenario, &p, n, "--samples"),
    )?;
    let t0 = std::time::Instant::now();
    let learned = progress::count("sampling the observer", total, |tick| {
        p.learn(&loaded.scenario, tick)
    })?;
    let secs = t0.elapsed().as_secs_f64();
    let dir = out.unwrap_or_else(|| {
        PathBuf::from("out")
            .join(sanitize(&loaded.scenario.name))
            .join("contract")
    });
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let c = &learned.contract;
    let mut written = vec![
        dir.join("contract.json"),
        dir.join("training.csv"),
        dir.join("validation.csv"),
    ];
    c.save(&written[0])?;
    learned.training.write_csv(&written[1])?;
    learned.validation.write_csv(&written[2])?;
    for (k, d) in c.dims.iter().enumerate() {
        let path = dir.join(format!("band-{}.svg", sanitize(&d.var)));
        std::fs::write(&path, contract_band_svg(c, &learned.training, k)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
        written.push(path);
    }
    println!(
        "versa contract learn — {} ({})",
        loaded.scenario.name,
        scenario.display()
    );
    println!(
        "  observer     {} on agent '{}'",
        p.observer.kind(),
        c.agent
    );
    println!("  environment  {}", c.environment_text());
    println!(
        "  samples      {} training, {} validation ({:.2} s)",
        learned.training.len(),
        learned.validation.len(),
        secs
    );
    println!(
        "  target       pr = {}, epsilon = {:.4}, delta = {}: calibrated to >= {:.4}",
        c.pr,
        c.epsilon,
        c.delta,
        c.pr + c.epsilon
    );
    for d in &c.dims {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..learned.training.len() {
            let r = d.radius_at(learned.training.x(i));
            lo = lo.min(r);
            hi = hi.max(r);
        }
        println!(
            "  radius {:<6} {:.4e} .. {:.4e} over the training states",
            d.var, lo, hi
        );
    }
    print_conformance("training", c, &c.training);
    if let Some(v) = &c.validation {
        print_conformance("validation", c, v);
    }
    println!(
        "  wrote        {}",
        written
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

fn print_conformance(what: &str, c: &Contract, k: &Conformance) {
    let per: Vec<String> = c
        .dims
        .iter()
        .zip(&k.per_dim)
        .map(|(d, f)| format!("{} {:.2} %", d.var, 100.0 * f))
        .collect();
    println!(
        "  {what:<12} joint conformance {:.2} % of {} ({}: >= {:.2} % with confidence {} %); per dimension: {}",
        100.0 * k.joint,
        k.samples,
        k.basis(),
        100.0 * k.lower_bound,
        crate::contracts::confidence_percent(k.delta),
        per.join(", ")
    );
}
