//! The learning state of DaRePC: the grid Ẽ, the samples in it and the
//! current contract M_Ẽ, learned first over E0 and again after each ShrinkEnv.

use std::sync::Arc;
use std::time::Instant;

use super::options::{DarepcError, DarepcOptions};
use super::result::{DarepcStats, Step};
use crate::analysis::perception::{ContractSetup, Perception};
use crate::contracts::{learn, Contract, ContractError, Dataset, EnvGrid};

/// The learning state: the grid, the data and the current contract.
pub(super) struct Learner<'a> {
    pub perception: &'a Perception,
    /// Every sample, drawn over E0.
    pub data: &'a Dataset,
    pub grid: EnvGrid,
    pub contract: Arc<Contract>,
    /// Bumped with every contract learned after the first.
    pub version: usize,
    /// The samples whose environment is in Ẽ.
    pub kept_data: Dataset,
    /// Why ShrinkEnv can no longer shrink, once it cannot.
    pub exhausted: Option<String>,
}

impl<'a> Learner<'a> {
    /// The grid over E0 and the first contract on the samples inside it
    /// (counted in `stats`).
    pub fn first(
        perception: &'a Perception,
        data: &'a Dataset,
        opts: &DarepcOptions,
        setup: &ContractSetup,
        stats: &mut DarepcStats,
    ) -> Result<Learner<'a>, DarepcError> {
        let grid = EnvGrid::new(&perception.environment, &opts.cell)?;
        let t = Instant::now();
        // Samples outside E0 (or with a non-finite environment) take no part.
        let kept_data = data.filter_env(|e| grid.keeps(e));
        if kept_data.is_empty() {
            return Err(
                ContractError::invalid("data", "no sample has its environment inside E0").into(),
            );
        }
        let first = learn_first(perception, &kept_data, data, setup)?;
        stats.learn_s += t.elapsed().as_secs_f64();
        stats.contracts_learned = 1;
        Ok(Learner {
            perception,
            data,
            grid,
            contract: Arc::new(first),
            version: 0,
            kept_data,
            exhausted: None,
        })
    }

    /// Learn M_Ẽ again on the samples left in Ẽ (a new version).
    pub fn relearn(&mut self) -> Result<(), ContractError> {
        self.kept_data = self.data.filter_env(|e| self.grid.keeps(e));
        let setup = self.perception.setup.as_ref().expect("checked");
        let mut opts = setup.learn.clone();
        // The fixed-data variant: ε follows from the samples left in Ẽ.
        opts.epsilon = None;
        let env = self.grid.kept_hull();
        let mut c = learn(
            &self.perception.agent_id,
            &self.kept_data,
            self.perception.region_of(self.data),
            env.bounds,
            &opts,
            None,
        )?;
        if self.grid.kept() < self.grid.cells().len() {
            c.cells = Some(self.grid.kept_boxes());
        }
        self.contract = Arc::new(c);
        self.version += 1;
        Ok(())
    }

    /// A step of the refinement on `partition`, with the grid and contract as they are now.
    pub fn step(&self, partition: &str, outcome: &str, reason: String) -> Step {
        Step {
            partition: partition.to_string(),
            outcome: outcome.to_string(),
            reason,
            kept_cells: self.grid.kept(),
            samples: self.contract.training.samples,
            conformance: self.contract.training.joint,
        }
    }
}

/// The first contract, over all of E0 (fixed-data variant), on `kept`; the region from `all`.
fn learn_first(
    perception: &Perception,
    kept: &Dataset,
    all: &Dataset,
    setup: &ContractSetup,
) -> Result<Contract, ContractError> {
    let mut opts = setup.learn.clone();
    opts.epsilon = None;
    learn(
        &perception.agent_id,
        kept,
        perception.region_of(all),
        perception.environment.bounds.clone(),
        &opts,
        None,
    )
}

/// Check that `data` has the scenario's states, environment and observations, and some samples.
pub(super) fn check_data(perception: &Perception, data: &Dataset) -> Result<(), ContractError> {
    let observed: Vec<&str> = perception
        .observer
        .observed()
        .iter()
        .map(|&i| perception.state_names[i].as_str())
        .collect();
    if data.state_names != perception.state_names
        || data.env_names != perception.environment.names()
        || data
            .observed
            .iter()
            .map(String::as_str)
            .ne(observed.iter().copied())
    {
        return Err(ContractError::invalid(
            "data",
            format!(
                "the data has states {:?}, environment {:?} and observations {:?}; the scenario needs {:?}, {:?} and {:?}",
                data.state_names,
                data.env_names,
                data.observed,
                perception.state_names,
                perception.environment.names(),
                observed
            ),
        ));
    }
    if data.is_empty() {
        return Err(ContractError::invalid("data", "no samples"));
    }
    Ok(())
}
