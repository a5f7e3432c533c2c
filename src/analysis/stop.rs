//! Stopping an analysis early: a check the analyses call between units of
//! work (a refinement level of `verify`, a partition of DaRePC, a generation
//! of `falsify`), and why it stopped.

use serde::{Deserialize, Serialize};

/// Why an analysis stopped before its end.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stopped {
    /// Its time limit ran out.
    TimeLimit,
    /// It was cancelled.
    Cancelled,
}

impl Stopped {
    /// What a partition left unexplored says.
    pub fn reason(self) -> &'static str {
        match self {
            Stopped::TimeLimit => "not analysed: the time limit ran out first",
            Stopped::Cancelled => "not analysed: the analysis was cancelled first",
        }
    }
}

impl std::fmt::Display for Stopped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Stopped::TimeLimit => "time-limit",
            Stopped::Cancelled => "cancelled",
        })
    }
}

/// Asked between units of work: `Some` stops the analysis there. An
/// analysis stopped early never says `safe` of what it did not analyse.
pub type StopCheck<'a> = &'a (dyn Fn() -> Option<Stopped> + Sync);

/// The check that never stops.
pub fn never() -> Option<Stopped> {
    None
}

/// How an analysis ended: recorded in every report.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Termination {
    /// It ran to its own end, by its own rules (every partition decided or
    /// at its refinement bound, the whole budget, every run; stopping at the
    /// first counterexample where its settings say so).
    #[default]
    Completed,
    /// Its time limit ran out first: what was not analysed is `unknown`.
    TimeLimit,
    /// It was cancelled first: what was not analysed is `unknown`.
    Cancelled,
}

impl From<Option<Stopped>> for Termination {
    fn from(s: Option<Stopped>) -> Termination {
        match s {
            None => Termination::Completed,
            Some(Stopped::TimeLimit) => Termination::TimeLimit,
            Some(Stopped::Cancelled) => Termination::Cancelled,
        }
    }
}

impl std::fmt::Display for Termination {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Termination::Completed => "completed",
            Termination::TimeLimit => "stopped by the time limit",
            Termination::Cancelled => "cancelled",
        })
    }
}
