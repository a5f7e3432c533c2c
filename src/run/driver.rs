//! The driver of an analysis: progress, the time limit and cancellation,
//! and where the scenario came from.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::analysis::Stopped;
use crate::report::Detail;

/// Progress of a long analysis, in phases (drawing samples, the refinement,
/// validation runs). Every method defaults to doing nothing.
pub trait Progress: Sync {
    /// A phase called `label` begins, with `total` units of work (`None`: not counted).
    fn begin(&self, _label: &str, _total: Option<u64>) {}
    /// `n` more units of the current phase are done.
    fn advance(&self, _n: u64) {}
    /// A one-line note on a step (DaRePC: each partition's outcome).
    fn note(&self, _line: &str) {}
    /// The current phase has ended.
    fn end(&self) {}
}

/// No progress output.
pub struct Quiet;

impl Progress for Quiet {}

/// The scenario file an analysis ran from: recorded in the report, and the
/// key of DaRePC's data cache.
#[derive(Clone, Debug)]
pub struct Source {
    /// The file's path, as given.
    pub path: String,
    /// The file's bytes.
    pub text: Vec<u8>,
}

/// What runs an analysis: its progress, when it must stop, and its source.
///
/// ```
/// use std::time::Duration;
/// use versa::run::Driver;
///
/// let driver = Driver::quiet().time_limit(Duration::from_secs(60));
/// assert!(driver.stop().is_none());
/// ```
pub struct Driver<'a> {
    progress: &'a dyn Progress,
    limit: Option<Duration>,
    cancel: Option<&'a AtomicBool>,
    source: Option<Source>,
    detail: Detail,
    started: Instant,
}

impl Driver<'static> {
    /// A driver without progress output, time limit or cancellation.
    pub fn quiet() -> Driver<'static> {
        Driver::new(&Quiet)
    }
}

impl<'a> Driver<'a> {
    /// A driver reporting to `progress`; its clock starts now.
    pub fn new(progress: &'a dyn Progress) -> Driver<'a> {
        Driver {
            progress,
            limit: None,
            cancel: None,
            source: None,
            detail: Detail::FULL,
            started: Instant::now(),
        }
    }

    /// Stop the analysis once `limit` has passed since the driver was made.
    /// The analyses look between units of work (a refinement level, a
    /// partition, a generation, a phase), so a unit already begun finishes.
    pub fn time_limit(mut self, limit: Duration) -> Driver<'a> {
        self.limit = Some(limit);
        self
    }

    /// Stop the analysis once `flag` is set (e.g. from a signal handler or another thread).
    pub fn cancel_flag(mut self, flag: &'a AtomicBool) -> Driver<'a> {
        self.cancel = Some(flag);
        self
    }

    /// Record that the scenario came from the file `path` with bytes `text`.
    pub fn source(mut self, path: impl Into<String>, text: Vec<u8>) -> Driver<'a> {
        self.source = Some(Source {
            path: path.into(),
            text,
        });
        self
    }

    /// Bound the report to `detail` while it is built (default
    /// [`Detail::FULL`]): the same result as [`Report::compact`] afterwards,
    /// without holding a fine grid's traces and tubes at full detail twice.
    ///
    /// [`Report::compact`]: crate::report::Report::compact
    pub fn detail(mut self, detail: Detail) -> Driver<'a> {
        self.detail = detail;
        self
    }

    /// The detail the report is built at.
    pub fn report_detail(&self) -> Detail {
        self.detail
    }

    /// Whether the analysis must stop now, and why.
    pub fn stop(&self) -> Option<Stopped> {
        if self.cancel.is_some_and(|f| f.load(Ordering::Relaxed)) {
            return Some(Stopped::Cancelled);
        }
        if self.limit.is_some_and(|l| self.started.elapsed() >= l) {
            return Some(Stopped::TimeLimit);
        }
        None
    }

    /// The progress sink.
    pub fn progress(&self) -> &dyn Progress {
        self.progress
    }

    /// The scenario file, if the driver was told.
    pub fn source_file(&self) -> Option<&Source> {
        self.source.as_ref()
    }

    /// Seconds since the driver was made.
    pub fn elapsed_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// Run `f` as the phase `label` of `total` units; `f` gets the callback
    /// that advances it.
    pub fn phase<T>(
        &self,
        label: &str,
        total: Option<u64>,
        f: impl FnOnce(&(dyn Fn(u64) + Sync)) -> T,
    ) -> T {
        self.progress.begin(label, total);
        let out = f(&|n| self.progress.advance(n));
        self.progress.end();
        out
    }
}
