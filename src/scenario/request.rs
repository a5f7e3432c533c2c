//! The one place where a scenario file's analysis sections meet the
//! overrides of a command line (or a program): [`Loaded::analysis`] turns a
//! [`Request`] into a checked [`Analysis`], with the same budget checks a
//! file's own counts get, and errors naming the override (`--samples`).

use std::path::PathBuf;

use super::budget::{self, at_most, MAX_REFINEMENTS};
use super::build::Loaded;
use crate::hybrid::{invalid as bad, ScenarioError};
use crate::run::{Analysis, DarepcSpec, DataSource, VerifySpec};

/// An analysis to run with the file's settings, and what overrides them.
#[derive(Clone, Debug)]
pub enum Request {
    /// `simulate`: runs and seed (default: the file's `simulate` section).
    Simulate {
        /// Runs.
        runs: Option<usize>,
        /// Seed.
        seed: Option<u64>,
    },
    /// `verify`: the reach method, random samples per tube, most bisections.
    Verify {
        /// Reach method name.
        method: Option<String>,
        /// Uniformly random samples per tube.
        samples: Option<usize>,
        /// Most bisections of the initial set.
        max_refinements: Option<usize>,
    },
    /// `falsify`: simulations and seed.
    Falsify {
        /// Most simulations.
        budget: Option<usize>,
        /// Seed.
        seed: Option<u64>,
    },
    /// `darepc`: samples over E0, validation runs, and the data's source.
    Darepc {
        /// Samples over E0.
        samples: Option<usize>,
        /// Validation runs under Ẽ.
        runs_inside: Option<usize>,
        /// Validation runs under E0 \ Ẽ.
        runs_outside: Option<usize>,
        /// A data file to use instead of sampling.
        data: Option<PathBuf>,
        /// The data cache's directory (`None`: no cache).
        cache: Option<PathBuf>,
        /// Draw again even when the cache matches.
        resample: bool,
    },
}

impl Request {
    /// The request with every setting from the file.
    pub fn simulate() -> Request {
        Request::Simulate {
            runs: None,
            seed: None,
        }
    }

    /// `verify` with every setting from the file.
    pub fn verify() -> Request {
        Request::Verify {
            method: None,
            samples: None,
            max_refinements: None,
        }
    }

    /// `falsify` with every setting from the file.
    pub fn falsify() -> Request {
        Request::Falsify {
            budget: None,
            seed: None,
        }
    }

    /// `darepc` with every setting from the file, its samples drawn afresh.
    pub fn darepc() -> Request {
        Request::Darepc {
            samples: None,
            runs_inside: None,
            runs_outside: None,
            data: None,
            cache: None,
            resample: false,
        }
    }
}

impl Loaded {
    /// The analysis `req` asks for: the file's settings with the request's
    /// overrides, checked (counts against the budget, the method by name).
    pub fn analysis(&self, req: &Request) -> Result<Analysis, ScenarioError> {
        let scn = &self.scenario;
        match req {
            Request::Simulate { runs, seed } => {
                let mut opts = self.simulate.clone();
                if let Some(n) = *runs {
                    if n == 0 {
                        return Err(bad("--runs", "must be at least 1"));
                    }
                    budget::simulate(scn, n, "--runs")?;
                    opts.runs = n;
                }
                opts.seed = seed.or(opts.seed);
                Ok(Analysis::Simulate(opts))
            }
            Request::Verify {
                method,
                samples,
                max_refinements,
            } => {
                let mut opts = self.verify.clone();
                if let Some(m) = method {
                    if !crate::reach::method_names().contains(&m.as_str()) {
                        return Err(bad("--method", crate::reach::unknown_method(m)));
                    }
                    opts.method = m.clone();
                }
                if let Some(s) = *samples {
                    let max = crate::reach::dryvr::MAX_RANDOM_SAMPLES;
                    at_most("--samples", s, max, "random samples per tube")?;
                    opts.dryvr.random_samples = s;
                }
                if let Some(m) = *max_refinements {
                    let why = "each refinement can double the partitions";
                    at_most("--max-refinements", m, MAX_REFINEMENTS, why)?;
                    opts.max_refinements = m;
                }
                opts.validate().map_err(|e| e.under("verify"))?;
                budget::verify(scn, &opts, self.display_runs, "--samples")?;
                Ok(Analysis::Verify(VerifySpec {
                    options: opts,
                    display_runs: self.display_runs,
                }))
            }
            Request::Falsify { budget: b, seed } => {
                let mut opts = self.falsify.clone();
                if let Some(b) = *b {
                    opts.budget = b;
                }
                opts.seed = seed.or(opts.seed);
                opts.validate().map_err(|e| e.under("falsify"))?;
                if let Some(b) = *b {
                    budget::falsify(scn, b, "--budget")?;
                }
                Ok(Analysis::Falsify(opts))
            }
            Request::Darepc { .. } => self.darepc_analysis(req),
        }
    }

    /// [`Loaded::analysis`] for a `darepc` request.
    fn darepc_analysis(&self, req: &Request) -> Result<Analysis, ScenarioError> {
        let Request::Darepc {
            samples,
            runs_inside,
            runs_outside,
            data,
            cache,
            resample,
        } = req
        else {
            unreachable!("a darepc request")
        };
        let p = super::options::darepc_perception(self.perception.as_ref())?.clone();
        let mut opts = self.darepc.clone();
        if let Some(n) = *samples {
            if n == 0 {
                return Err(bad("--samples", "must be at least 1"));
            }
            at_most(
                "--samples",
                n,
                crate::contracts::MAX_SAMPLES,
                "samples drawn",
            )?;
            opts.samples = Some(n);
        }
        if let Some(n) = *runs_inside {
            opts.runs.inside = n;
        }
        if let Some(n) = *runs_outside {
            opts.runs.outside = n;
        }
        if samples.is_some() || runs_inside.is_some() || runs_outside.is_some() {
            budget::darepc(&self.scenario, &p, &opts, "--samples")?;
        }
        let data = match data {
            Some(path) => DataSource::File(path.clone()),
            None => DataSource::Sample {
                cache: cache.clone(),
                resample: *resample,
            },
        };
        Ok(Analysis::Darepc(Box::new(DarepcSpec {
            perception: p,
            options: opts,
            data,
        })))
    }

    /// Learn the contract a `contract` sensor without a file waits for (see
    /// [`Loaded::learn_contract`]), as a phase of `driver`; `None` when no
    /// sensor waits for one.
    pub fn learn_pending(
        &mut self,
        driver: &crate::run::Driver,
    ) -> Result<Option<super::Learned>, crate::contracts::ContractError> {
        let Some(setup) = self.perception.as_ref().and_then(|p| p.setup.clone()) else {
            return Ok(None);
        };
        if self.contract_to_learn.is_none() {
            return Ok(None);
        }
        let total = (setup.samples + setup.validation) as u64;
        driver.phase("learning the contract", Some(total), |tick| {
            self.learn_contract(tick)
        })
    }

    /// Run `req` under `driver` (see [`crate::run::run`]): the report, with
    /// the file's preferred plot axes.
    pub fn run(
        &self,
        req: &Request,
        driver: &crate::run::Driver,
    ) -> Result<crate::report::Report, LoadedRunError> {
        let analysis = self.analysis(req)?;
        let mut report = crate::run::run(&self.scenario, &analysis, driver)?;
        report.plot = self.plot.clone();
        Ok(report)
    }
}

/// Why [`Loaded::run`] gave no report: its request, or the analysis.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadedRunError {
    /// The request's settings (the field is named).
    #[error(transparent)]
    Request(#[from] ScenarioError),
    /// The analysis.
    #[error(transparent)]
    Run(#[from] crate::run::RunError),
}
