//! Progress on stderr while an analysis runs, only when stderr is a terminal.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};

use crate::run::Progress;

/// Run `f` with a spinner labelled `what`.
pub fn spin<T>(what: &str, f: impl FnOnce() -> T) -> T {
    if !std::io::stderr().is_terminal() {
        return f();
    }
    let pb = ProgressBar::new_spinner();
    pb.set_style(
        ProgressStyle::with_template("{spinner} {msg} {elapsed}").expect("valid template"),
    );
    pb.set_message(what.to_string());
    pb.enable_steady_tick(Duration::from_millis(100));
    let out = f();
    pb.finish_and_clear();
    out
}

/// Run `f` with a progress bar of `total` steps; `f` gets a callback that advances it.
pub fn count<T>(what: &str, total: u64, f: impl FnOnce(&(dyn Fn(u64) + Sync)) -> T) -> T {
    if !std::io::stderr().is_terminal() {
        return f(&|_| {});
    }
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed} (eta {eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    let out = f(&|n| pb.inc(n));
    pb.finish_and_clear();
    out
}

/// The driver's progress on stderr, only when stderr is a terminal: a bar
/// per counted phase, a spinner otherwise, notes printed above it.
pub struct Bars {
    bar: Mutex<Option<ProgressBar>>,
    terminal: bool,
}

impl Bars {
    /// Bars on stderr when it is a terminal; silent otherwise.
    pub fn new() -> Bars {
        Bars {
            bar: Mutex::new(None),
            terminal: std::io::stderr().is_terminal(),
        }
    }

    fn with(&self, f: impl FnOnce(&ProgressBar)) {
        if let Some(pb) = self.bar.lock().expect("a progress bar").as_ref() {
            f(pb);
        }
    }
}

impl Progress for Bars {
    fn begin(&self, label: &str, total: Option<u64>) {
        if !self.terminal {
            return;
        }
        let pb = match total {
            Some(n) => {
                let pb = ProgressBar::new(n);
                pb.set_style(
                    ProgressStyle::with_template(
                        "{spinner} {msg} [{bar:30}] {pos}/{len} {elapsed} (eta {eta})",
                    )
                    .expect("valid template")
                    .progress_chars("=> "),
                );
                pb
            }
            None => {
                let pb = ProgressBar::new_spinner();
                pb.set_style(
                    ProgressStyle::with_template("{spinner} {msg} {elapsed}")
                        .expect("valid template"),
                );
                pb
            }
        };
        pb.set_message(label.to_string());
        pb.enable_steady_tick(Duration::from_millis(100));
        if let Some(old) = self.bar.lock().expect("a progress bar").replace(pb) {
            old.finish_and_clear();
        }
    }

    fn advance(&self, n: u64) {
        self.with(|pb| pb.inc(n));
    }

    fn note(&self, line: &str) {
        self.with(|pb| pb.println(format!("  {line}")));
    }

    fn end(&self) {
        if let Some(pb) = self.bar.lock().expect("a progress bar").take() {
            pb.finish_and_clear();
        }
    }
}
