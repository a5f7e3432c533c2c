//! The front door of the analyses: [`run`] takes a scenario, one typed
//! [`Analysis`] and a [`Driver`] (progress, time limit, cancellation,
//! provenance) and returns the [`Report`], the one result type of every
//! analysis, with how it ended ([`Termination`]).
//!
//! ```
//! use versa::prelude::*;
//! use versa::run::{run, Analysis, Driver, VerifySpec};
//!
//! let loaded = versa::scenario::from_str(
//!     r#"{ "name": "decay", "horizon": 1.0, "dt": 0.01,
//!          "agents": [{ "id": "a", "kind": "expr", "states": ["x"], "mode": "m",
//!                       "modes": { "m": { "flow": { "x": "-x" } } },
//!                       "init": { "x": [1.0, 1.1] } }],
//!          "requirement": { "always": ["a.x < 1.2"] } }"#,
//!     &Registry::with_builtins(),
//! )
//! .unwrap();
//! let spec = VerifySpec { options: VerifyOptions::default(), display_runs: 3 };
//! let report = run(&loaded.scenario, &Analysis::Verify(spec), &Driver::quiet()).unwrap();
//! assert_eq!(report.verdict, Verdict::Safe);
//! assert_eq!(report.termination, Termination::Completed);
//! assert_eq!(report.traces.len(), 3);
//!
//! // With no time left, nothing is analysed and nothing is called safe.
//! let late = Driver::quiet().time_limit(std::time::Duration::ZERO);
//! let spec = VerifySpec { options: VerifyOptions::default(), display_runs: 0 };
//! let report = run(&loaded.scenario, &Analysis::Verify(spec), &late).unwrap();
//! assert_eq!(report.verdict, Verdict::Unknown);
//! assert_eq!(report.termination, Termination::TimeLimit);
//! ```

mod analysis;
mod cache;
mod darepc;
mod driver;

use std::time::Instant;

pub use crate::analysis::{Stopped, Termination};
pub use analysis::{Analysis, DarepcSpec, DataSource, VerifySpec};
pub use darepc::samples as darepc_samples;
pub use driver::{Driver, Progress, Quiet, Source};

use crate::analysis::darepc::DarepcError;
use crate::analysis::{falsify_until, simulate, verify_until, SimulateOptions};
use crate::contracts::ContractError;
use crate::hybrid::Scenario;
use crate::reach::ReachError;
use crate::report::{fnv1a_hex, Report};

/// Why an analysis could not run to a report.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The reach engine (or settings it checks).
    #[error(transparent)]
    Reach(#[from] ReachError),
    /// DaRePC's settings, data or learning.
    #[error(transparent)]
    Darepc(#[from] DarepcError),
}

impl From<ContractError> for RunError {
    fn from(e: ContractError) -> RunError {
        RunError::Darepc(e.into())
    }
}

/// Run `analysis` on `scn` under `driver`: the report at full detail (see
/// [`Report::compact`]), with the driver's source file as provenance and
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
            Report::from_verify(scn, res, &display.runs)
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
