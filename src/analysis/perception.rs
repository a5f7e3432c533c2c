//! The perception of a scenario's observing agent as an analysis input:
//! its observer under an environment set and the contract-learning
//! settings, with the data drawing (uniform, trajectory, closed-loop) and
//! LearnContract on it. The scenario loader builds it; learning is an
//! analysis step (`versa contract learn`, DaRePC), never a side effect.

use std::sync::Arc;

use super::{simulate, SimulateOptions};
use crate::contracts::ObserverSensor;
use crate::contracts::{
    learn, sample_with, Contract, ContractError, Dataset, Distribution, Environment, LearnOptions,
    Observer, SampleOptions,
};
use crate::geom::{BoxN, Interval};
use crate::hybrid::Scenario;
use crate::sensors::Ideal;

/// The perception of one agent: its observer under an environment set.
#[derive(Clone)]
pub struct Perception {
    /// Index of the agent with the observer.
    pub agent: usize,
    /// Its id.
    pub agent_id: String,
    /// Its state names.
    pub state_names: Vec<String>,
    /// The observer ĥ(x, e).
    pub observer: Arc<dyn Observer>,
    /// The environment set E0 with its nominal point.
    pub environment: Environment,
    /// Contract-learning settings, when the scenario has a `contract` section.
    pub setup: Option<ContractSetup>,
}

/// How to draw data and learn a contract.
#[derive(Clone, Debug)]
pub struct ContractSetup {
    /// LearnContract's settings.
    pub learn: LearnOptions,
    /// The state region X̃ (uniform distribution).
    pub region: Option<BoxN>,
    /// Where sampled states come from.
    pub distribution: Distribution,
    /// Closed-loop runs for the trajectory distribution.
    pub runs: usize,
    /// Observations kept per run for the closed-loop distribution (`None`: all).
    pub per_run: Option<usize>,
    /// Training samples.
    pub samples: usize,
    /// Validation samples.
    pub validation: usize,
    /// Sampling seed.
    pub seed: u64,
}

/// A learned contract with the data behind it.
pub struct Learned {
    /// The contract.
    pub contract: Contract,
    /// Training data.
    pub training: Dataset,
    /// Fresh validation data.
    pub validation: Dataset,
}

impl Perception {
    /// Draw `n` samples under the environment set `env` with `seed` (states per the setup's distribution).
    pub fn draw(
        &self,
        scenario: &Scenario,
        env: &Environment,
        n: usize,
        seed: u64,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Dataset, ContractError> {
        self.draw_with(scenario, &|rng| env.sample(rng), n, seed, progress)
    }

    /// [`Perception::draw`] with environments from `draw_env` (named as the environment set's parameters).
    pub fn draw_with(
        &self,
        scenario: &Scenario,
        draw_env: &(dyn Fn(&mut crate::geom::Rng) -> Vec<f64> + Sync),
        n: usize,
        seed: u64,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Dataset, ContractError> {
        let setup = self.setup.as_ref().ok_or_else(|| {
            ContractError::invalid("contract", "the scenario has no contract settings")
        })?;
        let pool = match setup.distribution {
            Distribution::Uniform => None,
            Distribution::Trajectory => Some(self.trajectory_pool(scenario, setup)),
            Distribution::ClosedLoop => {
                return self.closed_loop_data(scenario, setup, draw_env, n, seed, progress)
            }
        };
        let region = match (&setup.region, &pool) {
            (Some(r), _) => r.clone(),
            (None, Some(p)) => hull(&self.state_names, p.iter().map(Vec::as_slice)),
            (None, None) => {
                return Err(ContractError::invalid(
                    "contract.region",
                    "the uniform distribution needs a region",
                ))
            }
        };
        let opts = SampleOptions {
            n,
            seed,
            region: &region,
            pool: pool.as_deref(),
        };
        sample_with(
            self.observer.as_ref(),
            &self.state_names,
            self.environment.names(),
            draw_env,
            &opts,
            progress,
        )
    }

    /// `scenario` with this agent observing through the observer at `e`,
    /// and the recorder of what it observes.
    pub fn in_the_loop(
        &self,
        scenario: &Scenario,
        e: &[f64],
    ) -> (Scenario, Arc<crate::sensors::Recorder>) {
        let rec = Arc::new(crate::sensors::Recorder::new(Arc::new(
            ObserverSensor::new(self.observer.clone(), e.to_vec()),
        )));
        let mut s = scenario.clone();
        s.agents[self.agent].sensor = rec.clone();
        (s, rec)
    }

    /// `n` observations from closed-loop runs with the observer in the loop:
    /// run i starts from a state uniform over the initial set and runs under
    /// one environment, both drawn from `rng_for(seed, i)`; its observations
    /// (all, or `per_run` of them stratified in time) are taken in time
    /// order, runs in index order, until there are `n`.
    fn closed_loop_data(
        &self,
        scenario: &Scenario,
        setup: &ContractSetup,
        draw_env: &(dyn Fn(&mut crate::geom::Rng) -> Vec<f64> + Sync),
        n: usize,
        seed: u64,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Dataset, ContractError> {
        use rayon::prelude::*;
        let idx = self.observer.observed();
        let observed: Vec<String> = idx.iter().map(|&i| self.state_names[i].clone()).collect();
        let mut d = Dataset::empty(
            self.state_names.clone(),
            self.environment.names().to_vec(),
            observed,
        );
        let boxes = scenario.init_boxes();
        let batch = 2 * rayon::current_num_threads().max(1);
        let mut next = 0u64;
        while d.len() < n {
            let runs: Vec<(Vec<f64>, Vec<crate::sensors::Record>)> = (next..next + batch as u64)
                .into_par_iter()
                .map(|i| {
                    let mut rng = crate::geom::rng_for(seed, i);
                    let x0: Vec<Vec<f64>> =
                        boxes.iter().map(|b| b.sample_uniform(&mut rng)).collect();
                    let e = draw_env(&mut rng);
                    let (s, rec) = self.in_the_loop(scenario, &e);
                    crate::hybrid::simulate_run(&s, &x0, crate::geom::mix(seed, i));
                    let mut log = rec.take();
                    if let Some(k) = setup.per_run.filter(|&k| k < log.len()) {
                        // One observation from each of k equal stretches of the run.
                        let len = log.len();
                        let picks: Vec<usize> = (0..k)
                            .map(|j| {
                                let u: f64 = rand::Rng::random(&mut rng);
                                (((j as f64 + u) * len as f64 / k as f64) as usize).min(len - 1)
                            })
                            .collect();
                        log = picks.into_iter().map(|p| log[p].clone()).collect();
                    }
                    progress(log.len() as u64);
                    (e, log)
                })
                .collect();
            next += batch as u64;
            let before = d.len();
            for (run, (e, log)) in (next - batch as u64..).zip(runs) {
                for (_, x, y) in log {
                    if d.len() == n {
                        break;
                    }
                    // With a region, it is the contract's domain: keep what lies in it.
                    if setup.region.as_ref().is_some_and(|r| !r.contains_point(&x)) {
                        continue;
                    }
                    let est: Vec<f64> = idx.iter().map(|&i| y[i]).collect();
                    d.push_in_run(run, &x, &e, &est);
                }
            }
            if d.len() == before {
                return Err(ContractError::invalid(
                    "contract.distribution",
                    "a batch of closed-loop runs gave no observation (in contract.region, if given): does the agent have a controller, and do its runs enter the region?",
                ));
            }
        }
        Ok(d)
    }

    /// The states of closed-loop runs with the ideal sensor from the initial set.
    fn trajectory_pool(&self, scenario: &Scenario, setup: &ContractSetup) -> Vec<Vec<f64>> {
        let mut s = scenario.clone();
        s.agents[self.agent].sensor = Arc::new(Ideal);
        let res = simulate(
            &s,
            &SimulateOptions {
                runs: setup.runs,
                seed: Some(setup.seed),
            },
        );
        res.runs
            .iter()
            .flat_map(|r| r.traces[self.agent].rows().map(|p| p[1..].to_vec()))
            .filter(|x| x.iter().all(|v| v.is_finite()))
            .collect()
    }

    /// The state region the contract covers: the setup's, or the hull of the data.
    pub fn region_of(&self, data: &Dataset) -> BoxN {
        match self.setup.as_ref().and_then(|s| s.region.clone()) {
            Some(r) => r,
            None => hull(&self.state_names, (0..data.len()).map(|i| data.x(i))),
        }
    }

    /// LearnContract on `training` (over environment set `env`), validated on `validation`.
    pub fn learn_on(
        &self,
        training: &Dataset,
        validation: &Dataset,
        env: &Environment,
    ) -> Result<Contract, ContractError> {
        let setup = self.setup.as_ref().ok_or_else(|| {
            ContractError::invalid("contract", "the scenario has no contract settings")
        })?;
        learn(
            &self.agent_id,
            training,
            self.region_of(training),
            env.bounds.clone(),
            &setup.learn,
            Some(validation),
        )
    }

    /// Draw training and validation data over E0 and learn a contract.
    pub fn learn(
        &self,
        scenario: &Scenario,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Learned, ContractError> {
        let setup = self.setup.as_ref().ok_or_else(|| {
            ContractError::invalid("contract", "the scenario has no contract settings")
        })?;
        let training = self.draw(
            scenario,
            &self.environment,
            setup.samples,
            setup.seed,
            progress,
        )?;
        let validation = self.draw(
            scenario,
            &self.environment,
            setup.validation,
            crate::geom::mix(setup.seed, 0x7a11d),
            progress,
        )?;
        let contract = self.learn_on(&training, &validation, &self.environment)?;
        Ok(Learned {
            contract,
            training,
            validation,
        })
    }
}

/// The bounding box of some states (a zero box where there are none).
fn hull<'a>(names: &[String], rows: impl Iterator<Item = &'a [f64]>) -> BoxN {
    let k = names.len();
    let mut lo = vec![f64::INFINITY; k];
    let mut hi = vec![f64::NEG_INFINITY; k];
    for r in rows {
        for j in 0..k {
            lo[j] = lo[j].min(r[j]);
            hi[j] = hi[j].max(r[j]);
        }
    }
    let ivs = lo
        .into_iter()
        .zip(hi)
        .map(|(l, h)| {
            if l <= h {
                Interval::raw(l, h)
            } else {
                Interval::point(0.0)
            }
        })
        .collect();
    BoxN::new(names.to_vec(), ivs).expect("names and intervals match")
}
