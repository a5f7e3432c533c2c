//! [`run`]: every analysis through one door.

use std::time::Instant;

use super::analysis::Analysis;
use super::darepc;
use super::driver::Driver;
use super::error::RunError;
use crate::analysis::{falsify_until, simulate, verify_until, SimulateOptions};
use crate::hybrid::Scenario;
use crate::report::{fnv1a_hex, Report};

/// Run `analysis` on `scn` under `driver`: the report at full detail (see
/// [`Report::compact`]; a `verify` report at the driver's
/// [`Driver::detail`], full by default), with the driver's source file as provenance and
/// the wall-clock time measured here.
pub fn run(scn: &Scenario, analysis: &Analysis, driver: &Driver) -> Result<Report, RunError> {
    let start = Instant::now();
    let stop = || driver.stop();
    let mut report = match analysis {
        Analysis::Simulate(opts) => {
            let res = driver.phase("simulating", None, |_| simulate(scn, opts));
            Report::from_simulate(scn, res, start.elapsed().as_secs_f64())
        }
        Analysis::Verify(spec) => {
            let res = driver.phase("verifying", None, |_| {
                verify_until(scn, &spec.options, &stop)
            })?;
            let display = simulate(
                scn,
                &SimulateOptions {
                    runs: spec.display_runs,
                    seed: Some(scn.seed),
                },
            );
            Report::from_verify_runs(scn, res, display.runs, driver.report_detail())
        }
        Analysis::Falsify(opts) => {
            let res = driver.phase("falsifying", None, |_| falsify_until(scn, opts, &stop))?;
            Report::from_falsify(scn, res)
        }
        Analysis::Darepc(spec) => darepc::run(scn, spec, driver)?,
    };
    if let Some(src) = driver.source_file() {
        report.scenario.file = Some(src.path.clone());
        report.scenario.file_hash = Some(fnv1a_hex(&src.text));
    }
    Ok(report)
}
