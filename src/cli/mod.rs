//! The `versa` command line as a library: its flags, and the glue from a
//! command to an analysis, its result file, its plots and its summary.
//!
//! The `versa` binary is [`main_with`] over [`Registry::with_builtins`]. A
//! program that registers its own agent kinds gets the same command line,
//! with its kinds usable from JSON scenarios:
//!
//! ```no_run
//! use std::process::ExitCode;
//! use versa::scenario::Registry;
//!
//! fn main() -> ExitCode {
//!     let registry = Registry::with_builtins();
//!     // registry.register("my-agent", |params| { … });
//!     versa::cli::main_with(registry)
//! }
//! ```

mod args;
mod common;
mod contract;
mod darepc;
mod keypoint_data;
mod observer;
mod progress;
mod render;
mod render_lab;
mod summary;
mod track;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};

use crate::analysis::Verdict;
use crate::plot::{self, PlotOptions};
use crate::report::Report;
use crate::scenario::{Loaded, Registry, Request};
use common::{driver, load, load_only, sanitize, Common};

/// Simulation-based reachability for hybrid, vision-in-the-loop control systems.
#[derive(Parser)]
#[command(name = "versa", version, about)]
pub(crate) struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Exit with status 1 when the verdict is this (or worse: `unknown` also fails on `unsafe`).
    #[arg(long, global = true, value_enum)]
    fail_on: Option<FailOn>,
}

#[derive(Clone, Copy, ValueEnum)]
enum FailOn {
    Unsafe,
    Unknown,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a scenario file and say what it holds.
    Check {
        /// The scenario file.
        scenario: PathBuf,
    },
    /// Seeded closed-loop simulations from random initial states.
    Simulate {
        #[command(flatten)]
        common: Common,
        /// Number of runs (default: the scenario's `simulate.runs`).
        #[arg(long)]
        runs: Option<usize>,
        /// Seed (default: the scenario's).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Reach tubes, transitions and the requirement: safe, unsafe or unknown.
    Verify {
        #[command(flatten)]
        common: Common,
        /// Reach method.
        #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(crate::reach::method_names()))]
        method: Option<String>,
        /// Uniformly random samples per tube.
        #[arg(long)]
        samples: Option<usize>,
        /// Most bisections of the initial set.
        #[arg(long)]
        max_refinements: Option<usize>,
    },
    /// Search the initial set for a violating run.
    Falsify {
        #[command(flatten)]
        common: Common,
        /// Most simulations.
        #[arg(long)]
        budget: Option<usize>,
        /// Seed (default: the scenario's).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// DaRePC: refine the environment set and the perception contract until
    /// the requirement is proved, or a counterexample is found; then validate with simulations.
    Darepc {
        #[command(flatten)]
        common: Common,
        /// A data file (`versa contract learn`'s CSV format) to use instead of sampling.
        #[arg(long)]
        data: Option<PathBuf>,
        /// Samples over E0 (default: the scenario's `darepc.samples`, else its contract's).
        #[arg(long)]
        samples: Option<usize>,
        /// Validation runs under environments of Ẽ (default: the scenario's, 30).
        #[arg(long)]
        runs_inside: Option<usize>,
        /// Validation runs under E0 \ Ẽ (default: the scenario's, 10).
        #[arg(long)]
        runs_outside: Option<usize>,
        /// Sample again even when the cached data matches.
        #[arg(long)]
        resample: bool,
        /// Reach method of each partition's check (default: the scenario's `verify.method`).
        #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(crate::reach::method_names()))]
        method: Option<String>,
        /// Instead of DaRePC, the convergence study: the contracts after these ShrinkEnv counts (e.g. `0,3,6`).
        #[arg(long, value_delimiter = ',')]
        convergence: Option<Vec<usize>>,
        /// The contract's pr in the convergence study (default: the scenario's).
        #[arg(long, requires = "convergence")]
        pr: Option<f64>,
    },
    /// Learn a perception contract, or check one against data.
    #[command(subcommand)]
    Contract(contract::ContractCommand),
    /// Examine a scenario's observer (perception) over its environment box.
    #[command(subcommand)]
    Observer(observer::ObserverCommand),
    /// Render the AutoLand camera's view of a state under an environment (PNG).
    Render {
        /// A scenario with the runway camera (an aircraft) or the lab camera (a quadrotor).
        scenario: PathBuf,
        /// The state: `x,y,z,psi,theta[,v]` for the aircraft, `x,y,z,psi` for the drone (default: the centre of the initial box).
        #[arg(long, allow_hyphen_values = true)]
        state: Option<String>,
        /// The environment: `ambient,sun` for the runway, `fog,ambient` for the lab (default: nominal).
        #[arg(long, allow_hyphen_values = true)]
        env: Option<String>,
        /// The PNG to write.
        #[arg(long)]
        out: PathBuf,
        /// Draw the runway keypoints.
        #[arg(long)]
        keypoints: bool,
        /// Run the perception pipeline (committed networks, built-in engine, default settings) on the view: draw its crop and keypoints, print its estimate.
        #[arg(long)]
        detect: bool,
        /// A 3 × 3 montage over the environment grid (runway: ambient 0.2, 0.7, 1.2 × sun −0.1, 0.25, 0.6; lab: ambient 0, −0.5, −1 × fog 0, 0.5, 1).
        #[arg(long)]
        grid: bool,
    },
    /// Render labelled views for training the keypoint networks (see models/README.md).
    KeypointData {
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Number of views.
        #[arg(long, default_value_t = 4000)]
        n: usize,
        /// Random seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Plot a result file.
    Plot {
        /// A `result.json` written by simulate, verify, falsify or darepc.
        result: PathBuf,
        /// Horizontal variable (`t` or `agent.state`).
        #[arg(long)]
        x: Option<String>,
        /// Vertical variable.
        #[arg(long)]
        y: Option<String>,
        /// Horizontal view `LO,HI` (default: the data and the requirement's bounds on `--x`).
        #[arg(long, value_name = "LO,HI", allow_hyphen_values = true, value_parser = plot::parse_range)]
        x_range: Option<(f64, f64)>,
        /// Vertical view `LO,HI`, e.g. `--y-range=-2,2` (default: as for `--x-range`).
        #[arg(long, value_name = "LO,HI", allow_hyphen_values = true, value_parser = plot::parse_range)]
        y_range: Option<(f64, f64)>,
        /// Another result on the same problem (e.g. from another reach
        /// method) whose tubes are drawn on top, each set labelled by its guarantee.
        #[arg(long, value_name = "RESULT")]
        over: Option<PathBuf>,
        /// The SVG to write.
        #[arg(long)]
        out: PathBuf,
    },
}

/// `versa`'s `main` with the agent and observer kinds of `registry`: parse
/// the process's arguments (printing help or a usage error as clap does),
/// run the command, and print an error and exit with status 2 on bad input.
pub fn main_with(registry: Registry) -> ExitCode {
    let cli = Cli::parse();
    match run(cli, &registry) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// Parse `args` (the program's name first, as from `std::env::args_os`) and
/// run the command with the kinds of `registry`, as the `versa` binary does:
/// `--help` and `--version` print and give success, a usage error prints
/// and gives status 2; `Err` is bad input or an I/O failure (the binary
/// prints it and exits with 2).
pub fn run_with<I, T>(args: I, registry: &Registry) -> Result<ExitCode>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    match Cli::try_parse_from(args) {
        Ok(cli) => run(cli, registry),
        Err(e) => {
            let _ = e.print();
            Ok(if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            })
        }
    }
}

/// As [`run_with`], returning the report the command wrote (`None` for a
/// command without one: `check`, `plot`, `render`, `contract`, the
/// convergence study, `--help`); a usage error is `Err` with clap's message.
///
/// ```no_run
/// use versa::scenario::Registry;
///
/// let args = ["versa", "verify", "scenarios/vanderpol.json", "--out", "/tmp/vdp"];
/// let report = versa::cli::report_with(args, &Registry::with_builtins()).unwrap().unwrap();
/// println!("{}: {}", report.verdict, report.guarantee);
/// ```
pub fn report_with<I, T>(args: I, registry: &Registry) -> Result<Option<Report>>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    match Cli::try_parse_from(args) {
        Ok(cli) => dispatch(cli.command, registry),
        Err(e) if !e.use_stderr() => {
            let _ = e.print();
            Ok(None)
        }
        Err(e) => Err(anyhow::anyhow!("{}", e.render())),
    }
}

/// Run a parsed command with the kinds of `registry`; `Err` is bad input or
/// an I/O failure (exit status 2).
pub(crate) fn run(cli: Cli, registry: &Registry) -> Result<ExitCode> {
    let Some(report) = dispatch(cli.command, registry)? else {
        return Ok(ExitCode::SUCCESS);
    };
    let verdict = report.verdict;
    let fails = match cli.fail_on {
        None => false,
        Some(FailOn::Unsafe) => verdict == Verdict::Unsafe,
        Some(FailOn::Unknown) => verdict != Verdict::Safe,
    };
    Ok(if fails {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// Run `command`: the report of an analysis (written with its plots and
/// summarised), `None` for a command without one.
fn dispatch(command: Command, registry: &Registry) -> Result<Option<Report>> {
    let report = match command {
        Command::Check { scenario } => {
            // Checking a file learns nothing: a contract to learn is named.
            let loaded = load_only(&scenario, registry)?;
            summary::check(&scenario, &loaded);
            return Ok(None);
        }
        Command::Darepc {
            common,
            data,
            samples,
            runs_inside,
            runs_outside,
            resample,
            method,
            convergence,
            pr,
        } => match darepc::run(
            &common,
            darepc::Flags {
                method,
                convergence,
                pr,
                data,
                samples,
                inside: runs_inside,
                outside: runs_outside,
                resample,
            },
            registry,
        )? {
            Some(r) => r,
            // The convergence study has no verdict.
            None => return Ok(None),
        },
        Command::Contract(cmd) => {
            contract::run(cmd, registry)?;
            return Ok(None);
        }
        Command::Observer(cmd) => {
            observer::run(cmd, registry)?;
            return Ok(None);
        }
        Command::Render {
            scenario,
            state,
            env,
            out,
            keypoints,
            detect,
            grid,
        } => {
            render::run(
                registry, &scenario, state, env, out, keypoints, detect, grid,
            )?;
            return Ok(None);
        }
        Command::KeypointData { out, n, seed } => {
            keypoint_data::run(&out, n, seed)?;
            return Ok(None);
        }
        Command::Plot {
            result,
            x,
            y,
            x_range,
            y_range,
            over,
            out,
        } => {
            let text = std::fs::read_to_string(&result)
                .with_context(|| format!("cannot read {}", result.display()))?;
            let over_text = over
                .as_ref()
                .map(|p| {
                    std::fs::read_to_string(p)
                        .with_context(|| format!("cannot read {}", p.display()))
                })
                .transpose()?;
            if let (Some(p), Some(o)) = (&over, &over_text) {
                crate::report::Report::from_json(o).map_err(|e| {
                    anyhow::anyhow!("{} (--over) is not a Versa result file: {e}", p.display())
                })?;
            }
            let opts = plot::PlotOptions {
                x: x.unwrap_or_default(),
                y: y.unwrap_or_default(),
                x_range: x_range.map(|(lo, hi)| [lo, hi]),
                y_range: y_range.map(|(lo, hi)| [lo, hi]),
                ..plot::PlotOptions::default()
            };
            let svg = match &over_text {
                Some(o) => plot::plot_result_over(&text, o, &opts),
                None => plot::plot_result_with(&text, &opts),
            };
            let svg = svg.map_err(|e| {
                let hint = if matches!(e, plot::PlotError::Input(_)) && is_darepc_result(&text) {
                    " (a `versa darepc` result written before this version: rerun it, or use the tubes-*.svg beside it)"
                } else {
                    ""
                };
                match e {
                    plot::PlotError::Input(_) => {
                        anyhow::anyhow!("{} is not a Versa result file: {e}{hint}", result.display())
                    }
                    _ => anyhow::anyhow!("{}: {e}", result.display()),
                }
            })?;
            std::fs::write(&out, svg).with_context(|| format!("cannot write {}", out.display()))?;
            println!("wrote {}", out.display());
            return Ok(None);
        }
        Command::Simulate { common, runs, seed } => {
            analyse_and_write(&common, registry, Request::Simulate { runs, seed })?
        }
        Command::Verify {
            common,
            method,
            samples,
            max_refinements,
        } => {
            let req = Request::Verify {
                method,
                samples,
                max_refinements,
            };
            analyse_and_write(&common, registry, req)?
        }
        Command::Falsify {
            common,
            budget,
            seed,
        } => analyse_and_write(&common, registry, Request::Falsify { budget, seed })?,
    };
    Ok(Some(report))
}

/// Whether `text` looks like the result file of `versa darepc`.
fn is_darepc_result(text: &str) -> bool {
    serde_json::from_str::<serde_json::Value>(text)
        .is_ok_and(|v| v.get("result").is_some() && v.get("timing").is_some())
}

/// Load the scenario of `common` and run `req` on it through the library's
/// front door, with progress bars, the time limit and the file as provenance.
fn analyse(common: &Common, registry: &Registry, req: &Request) -> Result<(Loaded, Report)> {
    let path = &common.scenario;
    let loaded = load(path, registry)?;
    let bars = progress::Bars::new();
    let driver = driver(common, &bars);
    let report = loaded
        .run(req, &driver)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok((loaded, report))
}

/// [`analyse`], then write the result file and plots and print the summary.
fn analyse_and_write(common: &Common, registry: &Registry, req: Request) -> Result<Report> {
    let (loaded, report) = analyse(common, registry, &req)?;
    finish(common, &loaded, report)
}

/// Write the result file and plots (compacted to the flags' detail), print
/// the summary; returns the report as written.
fn finish(common: &Common, loaded: &Loaded, mut report: Report) -> Result<Report> {
    report.compact(common.detail());
    let dir = common
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(sanitize(&loaded.scenario.name)));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let result = dir.join("result.json");
    crate::report::json::write_file(&result, &report)
        .with_context(|| format!("cannot write {}", result.display()))?;
    let mut written = vec![result];
    let (x, y) = plot::default_axes(&report);
    let mut axes = vec![(x.clone(), y.clone())];
    if x != "t" {
        axes.push(("t".to_string(), y.clone()));
    }
    for (x, y) in axes {
        let path = dir.join(format!("{}-{}.svg", sanitize(&x), sanitize(&y)));
        let opts = PlotOptions {
            x,
            y,
            ..PlotOptions::default()
        };
        plot::write_svg(&report, &opts, &path)?;
        written.push(path);
    }
    summary::print(&report, &written);
    Ok(report)
}
