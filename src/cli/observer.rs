//! `versa observer map`: where an observer fails over the environment box.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Subcommand;

use crate::contracts::ErrorMap;
use crate::plot::{error_map_svg, MapValue};
use crate::scenario::Registry;

use super::common::{load, sanitize};
use super::progress;

/// The `observer` sub-commands.
#[derive(Subcommand)]
pub enum ObserverCommand {
    /// The observer's error over a grid of the environment box: CSV and heat maps (SVG).
    Map {
        /// The scenario file (with an agent `observer`, a 2-D `environment` and `contract` settings for the states).
        scenario: PathBuf,
        /// Output directory (default: `out/<scenario name>/observer-map`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Cell size, in the environment parameters' units.
        #[arg(long, default_value_t = 0.1)]
        cell: f64,
        /// Observations in all (states from the contract's distribution, environments uniform over the box).
        #[arg(long, default_value_t = 2000)]
        samples: usize,
        /// Sampling seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// The observer in the closed loop: simulations from the initial set at
    /// one environment, and the estimation error along them.
    Track {
        /// The scenario file (with an agent `observer` and an `environment`).
        scenario: PathBuf,
        /// The environment, its parameters' values in order, comma-separated (default: nominal).
        #[arg(long, allow_hyphen_values = true)]
        env: Option<String>,
        /// Simulations.
        #[arg(long, default_value_t = 5)]
        runs: usize,
        /// Seed of the initial states and of the observer's runs.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
}

/// Run an `observer` sub-command.
pub fn run(cmd: ObserverCommand, registry: &Registry) -> Result<()> {
    match cmd {
        ObserverCommand::Map {
            scenario,
            out,
            cell,
            samples,
            seed,
        } => map(registry, &scenario, out, cell, samples, seed),
        ObserverCommand::Track {
            scenario,
            env,
            runs,
            seed,
        } => super::track::run(registry, &scenario, env.as_deref(), runs, seed),
    }
}

fn map(
    registry: &Registry,
    scenario: &Path,
    out: Option<PathBuf>,
    cell: f64,
    n: usize,
    seed: u64,
) -> Result<()> {
    if n == 0 {
        bail!("--samples must be at least 1");
    }
    if !(cell.is_finite() && cell > 0.0) {
        bail!("--cell must be positive, got {cell}");
    }
    let loaded = load(scenario, registry)?;
    let p = loaded
        .perception
        .clone()
        .with_context(|| format!("{}: no agent has an 'observer' to map", scenario.display()))?;
    if p.environment.dim() != 2 {
        bail!(
            "{}: an error map needs 2 environment parameters, the scenario has {}",
            scenario.display(),
            p.environment.dim()
        );
    }
    let t0 = std::time::Instant::now();
    let data = progress::count("observing", n as u64, |tick| {
        p.draw(&loaded.scenario, &p.environment, n, seed, tick)
    })?;
    let secs = t0.elapsed().as_secs_f64();
    let m = ErrorMap::new(&data, &p.environment, cell)?;
    let dir = out.unwrap_or_else(|| {
        PathBuf::from("out")
            .join(sanitize(&loaded.scenario.name))
            .join("observer-map")
    });
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let write = |name: &str, text: &str| -> Result<PathBuf> {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
        Ok(path)
    };
    let kind = p.observer.kind().to_string();
    let mut written = vec![write("map.csv", &m.to_csv())?];
    let title = format!("{kind}: as good as nominal, {n} observations");
    written.push(write(
        "good.svg",
        &error_map_svg(&m, MapValue::Good, &title)?,
    )?);
    for (k, v) in m.vars.iter().enumerate() {
        let title = format!("{kind}: median |error| of {v}");
        let svg = error_map_svg(&m, MapValue::Median(k), &title)?;
        written.push(write(&format!("error-{}.svg", sanitize(v)), &svg)?);
    }
    println!(
        "versa observer map — {} ({kind}), {n} observations in {secs:.1} s ({:.0}/s), {} × {} cells of {cell}",
        scenario.display(),
        n as f64 / secs.max(1e-9),
        m.cols(),
        m.rows()
    );
    let nominal = m.nominal_cell;
    let worst = (0..m.good.len())
        .filter(|&i| m.good[i].is_finite())
        .min_by(|&a, &b| m.good[a].total_cmp(&m.good[b]));
    print!("  nominal cell: median |error|");
    for (k, v) in m.vars.iter().enumerate() {
        print!(" {v} {:.4}", m.median[k][nominal]);
    }
    println!();
    if let Some(w) = worst {
        let (r, c) = (w / m.cols(), w % m.cols());
        println!(
            "  worst cell: {} [{:.2}, {:.2}], {} [{:.2}, {:.2}]: {:.0} % as good as nominal ({} samples)",
            m.env_names[0],
            m.edges_a[c],
            m.edges_a[c + 1],
            m.env_names[1],
            m.edges_b[r],
            m.edges_b[r + 1],
            100.0 * m.good[w],
            m.count[w]
        );
    }
    for w in &written {
        println!("  wrote {}", w.display());
    }
    Ok(())
}
