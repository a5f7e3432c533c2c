//! DaRePC as a whole job: its data (drawn, cached or read), the refinement,
//! the validation runs with the real observer, and the report with its timing.

use std::time::Instant;

use super::analysis::{DarepcSpec, DataSource};
use super::cache::{self, CacheKey};
use super::driver::Driver;
use super::error::RunError;
use crate::analysis::darepc::{darepc, validate_runs, Hooks};
use crate::contracts::{ContractError, Dataset};
use crate::hybrid::Scenario;
use crate::report::{DarepcTiming, Report};

/// Run the DaRePC job `spec` on `scn`.
pub(super) fn run(scn: &Scenario, spec: &DarepcSpec, driver: &Driver) -> Result<Report, RunError> {
    let (p, opts) = (&spec.perception, &spec.options);
    let t = Instant::now();
    let (data, source) = samples(scn, spec, driver)?;
    let sampling_s = t.elapsed().as_secs_f64();
    driver
        .progress()
        .note(&format!("{} samples over E0 ({source})", data.len()));
    let t = Instant::now();
    let progress = driver.progress();
    progress.begin("DaRePC", Some(opts.validation as u64));
    let res = darepc(
        scn,
        p,
        &data,
        opts,
        &Hooks {
            log: &|line| progress.note(line),
            tick: &|n| progress.advance(n),
            stop: &|| driver.stop(),
        },
    );
    progress.end();
    let res = res?;
    let analysis_s = t.elapsed().as_secs_f64();
    // Validation runs: under Ẽ, and under E0 \ Ẽ unless a counterexample or
    // an Ẽ that kept every cell leaves none; none after a stop.
    let t = Instant::now();
    let all_kept = res.environment.kept == res.environment.cells.len();
    let outside = if res.counterexample.is_some() || all_kept {
        0
    } else {
        opts.runs.outside
    };
    let runs = opts.runs.inside + outside;
    let validation = (runs > 0 && res.stats.stopped.is_none()).then(|| {
        driver.phase(
            "validation runs with the observer",
            Some(runs as u64),
            |tick| validate_runs(scn, p, &res, &opts.runs, scn.seed, tick),
        )
    });
    let timing = DarepcTiming {
        sampling_s,
        analysis_s,
        validation_runs_s: t.elapsed().as_secs_f64(),
        total_s: driver.elapsed_s(),
        data: source.into(),
        samples: data.len(),
    };
    Ok(Report::from_darepc(scn, &res, validation.as_ref(), timing))
}

/// DaRePC's samples over E0 (`darepc.samples`, else the contract
/// settings' count, drawn from their seed) and where they came from:
/// `sampled`, `cache`, `file` or `given`. Without a source file in the
/// driver the cache has no key, and the samples are drawn.
pub fn samples(
    scn: &Scenario,
    spec: &DarepcSpec,
    driver: &Driver,
) -> Result<(Dataset, &'static str), RunError> {
    let p = &spec.perception;
    let setup = p.setup.as_ref().ok_or_else(|| {
        ContractError::invalid(
            "contract",
            "DaRePC learns contracts: add 'contract' settings",
        )
    })?;
    let (n, seed) = (spec.options.samples.unwrap_or(setup.samples), setup.seed);
    let draw = || {
        driver.phase(
            &format!("sampling the observer over E0 ({n})"),
            Some(n as u64),
            |tick| p.draw(scn, &p.environment, n, seed, tick),
        )
    };
    match &spec.data {
        DataSource::Given(d) => Ok((d.clone(), "given")),
        DataSource::File(path) => Ok((Dataset::read_csv(path)?, "file")),
        DataSource::Sample { cache: None, .. } => Ok((draw()?, "sampled")),
        DataSource::Sample {
            cache: Some(dir),
            resample,
        } => {
            let Some(src) = driver.source_file() else {
                return Ok((draw()?, "sampled"));
            };
            let key = CacheKey {
                scenario_hash: cache::sampling_hash(&src.text),
                binary_hash: cache::binary_hash(),
                samples: n,
                seed,
            };
            if !resample {
                if let Some(d) = cache::read(dir, &key) {
                    return Ok((d, "cache"));
                }
            }
            let d = draw()?;
            cache::write(dir, &key, &d)?;
            Ok((d, "sampled"))
        }
    }
}
