//! What the sub-commands share: the common flags of an analysis, loading
//! a scenario (with the contract a sensor waits for learned, with
//! progress), the driver of an analysis, and file names.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Result;
use clap::Args;

use super::progress;
use crate::report::Detail;
use crate::run::Driver;
use crate::scenario::{self, Loaded, Registry};

#[derive(Args)]
pub(super) struct Common {
    /// The scenario file.
    pub(super) scenario: PathBuf,
    /// Output directory (default: `out/<scenario name>`).
    #[arg(long)]
    pub(super) out: Option<PathBuf>,
    /// Keep every tube box and trace row in result.json (default: each tube merged to `--tube-boxes` boxes that enclose the originals, each trace thinned to `--trace-points` rows).
    #[arg(long)]
    pub(super) full_detail: bool,
    /// Most boxes per tube in result.json.
    #[arg(long, default_value_t = 300, conflicts_with = "full_detail", value_parser = clap::value_parser!(u64).range(1..))]
    pub(super) tube_boxes: u64,
    /// Most rows per trace in result.json (min/max decimation; at least 8 per value of a row are kept).
    #[arg(long, default_value_t = 500, conflicts_with = "full_detail", value_parser = clap::value_parser!(u64).range(1..))]
    pub(super) trace_points: u64,
    /// Stop the analysis after this many seconds (checked between refinement levels, DaRePC partitions and falsification generations): what is left is `unknown`, and result.json says `"termination": "time-limit"`.
    #[arg(long, value_name = "SECONDS", value_parser = seconds, allow_hyphen_values = true)]
    pub(super) time_limit: Option<f64>,
}

/// A time limit in seconds: finite and not negative.
fn seconds(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if (0.0..1e9).contains(&v) => Ok(v),
        Ok(v) => Err(format!("{v} is not a number of seconds in [0, 1e9)")),
        Err(_) => Err(format!("'{s}' is not a number of seconds")),
    }
}

impl Common {
    /// What result.json keeps.
    pub(super) fn detail(&self) -> Detail {
        if self.full_detail {
            Detail::FULL
        } else {
            let n = |v: u64| Some(usize::try_from(v).unwrap_or(usize::MAX));
            Detail {
                tube_boxes: n(self.tube_boxes),
                trace_points: n(self.trace_points),
            }
        }
    }
}

/// Load a scenario file as it is (a `contract` sensor without a file still waits for its contract).
pub(super) fn load_only(path: &Path, registry: &Registry) -> Result<Loaded> {
    scenario::load(path, registry).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// Load a scenario file and learn the contract a `contract` sensor without a file waits for (with progress).
pub(super) fn load(path: &Path, registry: &Registry) -> Result<Loaded> {
    let mut loaded = load_only(path, registry)?;
    loaded
        .learn_pending(&Driver::new(&progress::Bars::new()))
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(loaded)
}

/// The driver of `common`'s analysis: progress on `bars`, its time limit,
/// the scenario file as provenance, the result file's detail.
pub(super) fn driver<'a>(common: &Common, bars: &'a progress::Bars) -> Driver<'a> {
    let path = &common.scenario;
    let text = std::fs::read(path).unwrap_or_default();
    let driver = Driver::new(bars)
        .source(path.display().to_string(), text)
        .detail(common.detail());
    match common.time_limit {
        Some(s) => driver.time_limit(Duration::from_secs_f64(s)),
        None => driver,
    }
}

/// A budget check of a command-line override, as a load error would read.
pub(super) fn budget(path: &Path, r: Result<(), crate::hybrid::ScenarioError>) -> Result<()> {
    r.map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

pub(super) fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}
