//! The perception part of a scenario: the agent with an observer, the
//! environment set, the contract-learning settings, and the sensors that
//! need them (`contract`, `observer`).

use std::path::Path;
use std::sync::Arc;

use indexmap::IndexMap;
use serde_json::Value;

use super::build::{interval_of, state_box};
use super::registry::{ObserverContext, Params, Registry};
use super::spec::{AgentFile, ContractFile, EnvironmentFile, ScenarioFile, SensorFile};
use super::ScenarioError;
use crate::analysis::{simulate, SimulateOptions};
use crate::contracts::{
    learn, sample_with, Contract, ContractError, Dataset, Distribution, Environment, LearnOptions,
    ModelSpec, Observer, SampleOptions,
};
use crate::geom::{BoxN, Interval};
use crate::hybrid::Scenario;
use crate::sensors::{ContractSensor, Ideal, ObserverSensor, Sensor};

fn bad(field: impl Into<String>, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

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
            .flat_map(|r| r.traces[self.agent].points.iter().map(|p| p[1..].to_vec()))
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

fn number(v: &Value, field: &str) -> Result<f64, ScenarioError> {
    v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
        bad(
            field,
            format!("must be a finite number, got {}", super::echo(v)),
        )
    })
}

fn environment(e: &EnvironmentFile) -> Result<Environment, ScenarioError> {
    if e.params.is_empty() {
        return Err(bad(
            "environment.params",
            "at least one parameter is needed",
        ));
    }
    let mut ivs = Vec::new();
    for (k, v) in &e.params {
        ivs.push(interval_of(v, &format!("environment.params.{k}"))?);
    }
    if let Some(k) = e.nominal.keys().find(|k| !e.params.contains_key(*k)) {
        return Err(bad(
            format!("environment.nominal.{k}"),
            "not a parameter of environment.params",
        ));
    }
    let mut nominal = Vec::new();
    for k in e.params.keys() {
        let f = format!("environment.nominal.{k}");
        let v = e
            .nominal
            .get(k)
            .ok_or_else(|| bad(&f, "missing (every parameter needs a nominal value)"))?;
        nominal.push(number(v, &f)?);
    }
    let names: Vec<String> = e.params.keys().cloned().collect();
    let b = BoxN::new(names, ivs).map_err(|x| bad("environment.params", x.to_string()))?;
    Environment::from_box(b, nominal).map_err(contract_err)
}

/// A contract error as a scenario error (keeps the field).
pub(crate) fn contract_err(e: ContractError) -> ScenarioError {
    match e {
        ContractError::Invalid { field, message } => ScenarioError::Invalid { field, message },
        other => ScenarioError::Invalid {
            field: "contract".into(),
            message: other.to_string(),
        },
    }
}

fn setup(c: &ContractFile, names: &[String], seed: u64) -> Result<ContractSetup, ScenarioError> {
    let d = LearnOptions::default();
    let learn = LearnOptions {
        pr: c.pr.unwrap_or(d.pr),
        epsilon: c.epsilon,
        delta: c.delta.unwrap_or(d.delta),
        centre: c.centre.clone().unwrap_or(ModelSpec {
            basis: d.centre.basis,
            inputs: None,
        }),
        radius: c.radius.clone().unwrap_or(ModelSpec {
            basis: d.radius.basis,
            inputs: None,
        }),
    };
    learn.validate().map_err(contract_err)?;
    for (f, spec) in [
        ("contract.centre.inputs", &learn.centre),
        ("contract.radius.inputs", &learn.radius),
    ] {
        if let Some(k) = spec
            .inputs
            .iter()
            .flatten()
            .find(|k| *k != crate::contracts::SELF && !names.contains(k))
        {
            return Err(bad(
                f,
                format!(
                    "unknown state '{k}' (states: {}, or \"self\")",
                    names.join(", ")
                ),
            ));
        }
    }
    let samples = match (c.samples, learn.samples_needed()) {
        (Some(0), _) => return Err(bad("contract.samples", "must be at least 1")),
        (Some(n), Some(need)) if n < need => {
            return Err(bad(
                "contract.samples",
                format!("{n} < {need}, the samples Proposition 2 needs for epsilon = {} and delta = {} (set epsilon to null for the fixed-data variant)", learn.epsilon.unwrap_or(0.0), learn.delta),
            ))
        }
        (Some(n), _) => n,
        (None, Some(need)) => need,
        (None, None) => return Err(bad("contract.samples", "with epsilon = null (fixed data) the number of samples must be given")),
    };
    let max = crate::contracts::MAX_SAMPLES;
    super::budget::at_most("contract.samples", samples, max, "samples drawn")?;
    if let Some(v) = c.validation {
        super::budget::at_most("contract.validation", v, max, "samples drawn")?;
    }
    let region = c
        .region
        .as_ref()
        .map(|m| state_box(m, names, "contract.region"))
        .transpose()?;
    if region.is_none() && c.distribution == Distribution::Uniform {
        return Err(bad(
            "contract.region",
            "the uniform distribution needs a region (or use \"distribution\": \"trajectory\")",
        ));
    }
    if c.runs.is_some() && c.distribution != Distribution::Trajectory {
        return Err(bad(
            "contract.runs",
            "only the trajectory distribution takes runs",
        ));
    }
    if c.per_run.is_some() && c.distribution != Distribution::ClosedLoop {
        return Err(bad(
            "contract.per_run",
            "only the closed-loop distribution takes per_run",
        ));
    }
    if c.per_run == Some(0) {
        return Err(bad("contract.per_run", "must be at least 1"));
    }
    let runs = c.runs.unwrap_or(50);
    if runs == 0 {
        return Err(bad("contract.runs", "must be at least 1"));
    }
    Ok(ContractSetup {
        learn,
        region,
        distribution: c.distribution.clone(),
        runs,
        per_run: c.per_run,
        samples,
        validation: match c.validation {
            Some(0) => {
                return Err(bad(
                    "contract.validation",
                    "must be at least 1 (the reported bound comes from fresh samples)",
                ))
            }
            Some(v) => v,
            None => samples,
        },
        seed: c.seed.unwrap_or(seed),
    })
}

/// Build the scenario's perception: the (single) agent with an observer.
pub(crate) fn perception(
    file: &ScenarioFile,
    states: &[Vec<String>],
    registry: &Registry,
) -> Result<Option<Perception>, ScenarioError> {
    let with: Vec<(usize, &AgentFile)> = file
        .agents
        .iter()
        .enumerate()
        .filter(|(_, a)| a.observer.is_some())
        .collect();
    let (i, a) = match with.as_slice() {
        [] => {
            if file.environment.is_some() {
                return Err(bad("environment", "no agent has an observer"));
            }
            if file.contract.is_some() {
                return Err(bad(
                    "contract",
                    "no agent has an observer to learn a contract for",
                ));
            }
            return Ok(None);
        }
        [one] => *one,
        [_, (j, _), ..] => {
            return Err(bad(
                format!("agents[{j}].observer"),
                "only one agent may have an observer",
            ))
        }
    };
    let o = a.observer.as_ref().expect("filtered");
    let env = environment(
        file.environment
            .as_ref()
            .ok_or_else(|| bad("environment", "an observer needs an environment set"))?,
    )?;
    let names = &states[i];
    let at = |f: &str| format!("agents[{i}].observer.{f}");
    if o.observes.is_empty() {
        return Err(bad(at("observes"), "must list at least one state"));
    }
    let mut observed = Vec::new();
    for s in &o.observes {
        let k = names.iter().position(|n| n == s).ok_or_else(|| {
            bad(
                at("observes"),
                format!("unknown state '{s}' (states: {})", names.join(", ")),
            )
        })?;
        if observed.contains(&k) {
            return Err(bad(at("observes"), format!("'{s}' is listed twice")));
        }
        observed.push(k);
    }
    let factory = registry.observer(&o.kind).ok_or_else(|| {
        bad(
            at("kind"),
            format!(
                "unknown observer kind '{}' (known: {})",
                o.kind,
                registry.observer_kinds().join(", ")
            ),
        )
    })?;
    let params = Params::new(&o.kind, &o.params, at("params"));
    let ctx = ObserverContext {
        params: &params,
        observed: &observed,
        state_names: names,
        environment: &env,
    };
    let observer = factory(&ctx)?;
    params.finish()?;
    let setup = file
        .contract
        .as_ref()
        .map(|c| setup(c, names, file.seed))
        .transpose()?;
    if let Some(s) = &setup {
        if observer.is_stateful() && s.distribution != Distribution::ClosedLoop {
            return Err(bad(
                "contract.distribution",
                format!(
                    "the '{}' observer is stateful (a filter): its data must come from closed-loop runs with it in the loop, \"distribution\": \"closed-loop\"",
                    o.kind
                ),
            ));
        }
    }
    Ok(Some(Perception {
        agent: i,
        agent_id: a.id.clone(),
        state_names: names.clone(),
        observer,
        environment: env,
        setup,
    }))
}

/// The sensor of agent `i` when its kind needs the perception (`contract`, `observer`), else `None`.
pub(crate) fn perception_sensor(
    s: &SensorFile,
    i: usize,
    states: &[String],
    perception: Option<&Perception>,
    scenario: &dyn Fn() -> Result<Scenario, ScenarioError>,
    base: Option<&Path>,
) -> Result<Option<Arc<dyn Sensor>>, ScenarioError> {
    let at = |f: &str| format!("agents[{i}].sensor.{f}");
    match s.kind.as_str() {
        "contract" => {
            if let Some(k) = s.stray_key(&["path"]) {
                return Err(bad(at(k), "a contract sensor takes only 'path'"));
            }
            let contract = match &s.path {
                Some(p) => {
                    let path = base.map_or_else(|| Path::new(p).to_path_buf(), |b| b.join(p));
                    let c = Contract::load(&path).map_err(|e| bad(at("path"), e.to_string()))?;
                    if c.state_names != states {
                        return Err(bad(
                            at("path"),
                            format!(
                                "the contract is over the states {:?} (agent '{}'); this agent's states are {:?}",
                                c.state_names, c.agent, states
                            ),
                        ));
                    }
                    c
                }
                None => {
                    let p = perception.filter(|p| p.agent == i).ok_or_else(|| {
                        bad(at("path"), "a contract sensor needs a 'path', or an observer and 'contract' settings to learn one")
                    })?;
                    if p.setup.is_none() {
                        return Err(bad("contract", "a contract sensor without 'path' learns from the 'contract' settings: add them"));
                    }
                    p.learn(&scenario()?, &|_| {})
                        .map_err(contract_err)?
                        .contract
                }
            };
            Ok(Some(Arc::new(ContractSensor::new(Arc::new(contract)))))
        }
        "observer" => {
            if let Some(k) = s.stray_key(&["env"]) {
                return Err(bad(at(k), "an observer sensor takes only 'env'"));
            }
            let p = perception.filter(|p| p.agent == i).ok_or_else(|| {
                bad(
                    at("kind"),
                    "an observer sensor needs the agent's 'observer' and an 'environment'",
                )
            })?;
            let env = match &s.env {
                None => p.environment.nominal.clone(),
                Some(m) => env_point(m, &p.environment, &at("env"))?,
            };
            Ok(Some(Arc::new(ObserverSensor::new(p.observer.clone(), env))))
        }
        _ => Ok(None),
    }
}

fn env_point(
    m: &IndexMap<String, Value>,
    env: &Environment,
    field: &str,
) -> Result<Vec<f64>, ScenarioError> {
    if let Some(k) = m.keys().find(|k| !env.names().contains(k)) {
        return Err(bad(format!("{field}.{k}"), "not an environment parameter"));
    }
    env.names()
        .iter()
        .zip(&env.nominal)
        .map(|(n, &d)| match m.get(n) {
            None => Ok(d),
            Some(v) => {
                let x = number(v, &format!("{field}.{n}"))?;
                let iv = env.bounds.by_name(n).expect("a parameter");
                if !iv.contains(x) {
                    return Err(bad(
                        format!("{field}.{n}"),
                        format!("{x} is outside [{}, {}]", iv.lo, iv.hi),
                    ));
                }
                Ok(x)
            }
        })
        .collect()
}
