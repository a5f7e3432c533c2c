//! `versa observer track`: the observer in the closed loop at one
//! environment, and its estimation error along the simulations.

use std::path::Path;

use anyhow::{bail, Context, Result};

use crate::analysis::{simulate, SimulateOptions};
use crate::scenario::Registry;

use super::args::numbers;
use super::common::load;

/// The `q`-quantile of sorted values.
fn quantile(v: &[f64], q: f64) -> f64 {
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Simulate from X0 with the observer at `env` and print its errors.
pub fn run(
    registry: &Registry,
    scenario: &Path,
    env: Option<&str>,
    runs: usize,
    seed: u64,
) -> Result<()> {
    if runs == 0 {
        bail!("--runs must be at least 1");
    }
    let loaded = load(scenario, registry)?;
    let p = loaded.perception.clone().with_context(|| {
        format!(
            "{}: no agent has an 'observer' to track with",
            scenario.display()
        )
    })?;
    let names = p.environment.names();
    let e = match env {
        None => p.environment.nominal.clone(),
        Some(s) => {
            let v = numbers(s, "env")?;
            if v.len() != names.len() {
                bail!("--env: give {} (got {} numbers)", names.join(","), v.len());
            }
            for (k, (&x, n)) in v.iter().zip(names).enumerate() {
                let iv = p.environment.bounds.intervals()[k];
                if !x.is_finite() || !iv.contains(x) {
                    bail!("--env: {n} = {x} is outside [{}, {}]", iv.lo, iv.hi);
                }
            }
            v
        }
    };
    let (s, rec) = p.in_the_loop(&loaded.scenario, &e);
    let t0 = std::time::Instant::now();
    let res = simulate(
        &s,
        &SimulateOptions {
            runs,
            seed: Some(seed),
        },
    );
    let secs = t0.elapsed().as_secs_f64();
    let log = rec.take();
    let idx = p.observer.observed();
    let env_text: Vec<String> = names
        .iter()
        .zip(&e)
        .map(|(n, v)| format!("{n} {v}"))
        .collect();
    println!(
        "versa observer track — {} ({}), {}",
        scenario.display(),
        p.observer.kind(),
        env_text.join(", ")
    );
    let ok = res.runs.iter().filter(|r| r.satisfied).count();
    println!(
        "  runs         {ok} of {runs} satisfy the requirement; {} observations in {secs:.1} s",
        log.len()
    );
    if log.is_empty() {
        return Ok(());
    }
    println!("  |error|      median      p90      max");
    for &i in idx {
        let mut err: Vec<f64> = log.iter().map(|(_, x, y)| (y[i] - x[i]).abs()).collect();
        err.sort_by(f64::total_cmp);
        println!(
            "  {:<10} {:>9.4} {:>8.4} {:>8.4}",
            p.state_names[i],
            quantile(&err, 0.5),
            quantile(&err, 0.9),
            err[err.len() - 1]
        );
    }
    Ok(())
}
