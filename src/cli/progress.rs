//! A spinner on stderr while an analysis runs, only when stderr is a terminal.

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};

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

/// Run `f` with a spinner labelled `what` whose callbacks print a line per
/// step above it and count `total` samples in its message.
pub fn steps<T>(
    what: &str,
    total: u64,
    f: impl FnOnce(&(dyn Fn(&str) + Sync), &(dyn Fn(u64) + Sync)) -> T,
) -> T {
    if !std::io::stderr().is_terminal() {
        return f(&|_| {}, &|_| {});
    }
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template(
            "{spinner} {msg} {elapsed} [{bar:20}] {pos}/{len} validation samples",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb.enable_steady_tick(Duration::from_millis(100));
    let out = f(&|line| pb.println(format!("  {line}")), &|n| pb.inc(n));
    pb.finish_and_clear();
    out
}
