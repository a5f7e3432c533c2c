//! The front door of the analyses: [`run`] takes a scenario, one typed
//! [`Analysis`] and a [`Driver`] (progress, time limit, cancellation,
//! provenance) and returns the [`Report`](crate::report::Report), the one result type of every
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
mod error;
mod front;

pub use crate::analysis::{Stopped, Termination};
pub use analysis::{Analysis, DarepcSpec, DataSource, VerifySpec};
pub use darepc::samples as darepc_samples;
pub use driver::{Driver, Progress, Quiet, Source};
pub use error::RunError;
pub use front::run;
