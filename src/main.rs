//! The `versa` command line: a thin layer over the library ([`versa::cli`]).

use std::process::ExitCode;

fn main() -> ExitCode {
    versa::cli::main_with(versa::scenario::Registry::with_builtins())
}
