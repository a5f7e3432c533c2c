//! The convergence study of the paper's Section 5 (its Fig. 4): on one
//! pre-sampled data set, learn the contract after 0, 3, 6, … ShrinkEnv
//! calls and compare them — data left, conformance, radii, and whether each
//! contract nests inside the one before (as the convergence assumption of
//! Section 4.1 expects when Ẽ shrinks towards e_d).

use serde::{Deserialize, Serialize};

use crate::analysis::perception::Perception;
use crate::contracts::{
    learn, Conformance, Contract, ContractError, Dataset, EnvGrid, LearnOptions,
};
use crate::geom::BoxN;

/// One contract of the study.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Stage {
    /// ShrinkEnv calls before it.
    pub shrinks: usize,
    /// Cells kept.
    pub kept_cells: usize,
    /// Flat indices of the kept cells.
    pub cells: Vec<usize>,
    /// Training samples in Ẽ.
    pub samples: usize,
    /// Training conformance (with its Hoeffding bound).
    pub training: Conformance,
    /// Mean radius per observed dimension over the samples' states.
    pub mean_radius: Vec<f64>,
    /// The contract.
    pub contract: Contract,
}

/// The study's result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Convergence {
    /// The observed variables (order of `mean_radius`).
    pub vars: Vec<String>,
    /// One stage per requested ShrinkEnv count, in increasing order.
    pub stages: Vec<Stage>,
    /// `nested[k][d]`: over all sample states, the fraction where stage k+1's
    /// interval of dimension d lies inside stage k's.
    pub nested: Vec<Vec<f64>>,
}

/// Run the study: `rounds` ShrinkEnv counts (e.g. `[0, 3, 6]`; fewer stages
/// when the environment cannot shrink that often), each
/// ShrinkEnv removing `fraction` of the kept cells of a grid with sides `cell`,
/// scored against the contract of the previous round; contracts learned with
/// `opts` in the fixed-data variant.
pub fn convergence(
    perception: &Perception,
    data: &Dataset,
    cell: &[f64],
    fraction: f64,
    rounds: &[usize],
    opts: &LearnOptions,
) -> Result<Convergence, ContractError> {
    if rounds.is_empty() {
        return Err(ContractError::invalid(
            "rounds",
            "list at least one ShrinkEnv count",
        ));
    }
    let mut rounds = rounds.to_vec();
    rounds.sort_unstable();
    rounds.dedup();
    let mut opts = opts.clone();
    opts.epsilon = None;
    let mut study = Study::new(perception, data, cell, &opts)?;
    let mut stages: Vec<Stage> = Vec::new();
    for &r in &rounds {
        study.shrink_to(r, fraction);
        if stages.last().is_some_and(|s| s.shrinks == study.done) {
            continue;
        }
        stages.push(study.stage());
    }
    let nested = stages
        .windows(2)
        .map(|w| nested(&w[0].contract, &w[1].contract, data))
        .collect();
    Ok(Convergence {
        vars: study.contract.dims.iter().map(|d| d.var.clone()).collect(),
        stages,
        nested,
    })
}

/// The study's state: the grid after `done` ShrinkEnv calls, the samples
/// left in it and the contract learned on them.
struct Study<'a> {
    perception: &'a Perception,
    data: &'a Dataset,
    opts: &'a LearnOptions,
    region: BoxN,
    grid: EnvGrid,
    kept: Dataset,
    contract: Contract,
    done: usize,
    /// Only the nominal cell is left, or no contract can be learned on what
    /// a ShrinkEnv leaves: the study stops shrinking (the stages so far are kept).
    stuck: bool,
}

impl<'a> Study<'a> {
    /// The grid with sides `cell` over the environment and the first contract.
    fn new(
        perception: &'a Perception,
        data: &'a Dataset,
        cell: &[f64],
        opts: &'a LearnOptions,
    ) -> Result<Study<'a>, ContractError> {
        let grid = EnvGrid::new(&perception.environment, cell)?;
        let region = perception.region_of(data);
        let (kept, contract) = fit(perception, data, &region, &grid, opts)?;
        Ok(Study {
            perception,
            data,
            opts,
            region,
            grid,
            kept,
            contract,
            done: 0,
            stuck: false,
        })
    }

    /// ShrinkEnv (by `fraction` of the kept cells) and relearn until `r`
    /// calls are done or the study is stuck.
    fn shrink_to(&mut self, r: usize, fraction: f64) {
        while self.done < r && !self.stuck {
            let before = self.grid.clone();
            if self.grid.shrink(&self.kept, &self.contract, fraction) == 0 {
                self.stuck = true;
                break;
            }
            match fit(
                self.perception,
                self.data,
                &self.region,
                &self.grid,
                self.opts,
            ) {
                Ok(next) => (self.kept, self.contract) = next,
                Err(_) => {
                    self.grid = before;
                    self.stuck = true;
                    break;
                }
            }
            self.done += 1;
        }
    }

    /// The stage as it stands.
    fn stage(&self) -> Stage {
        let data = self.data;
        let n = data.len().max(1) as f64;
        let mean_radius = self
            .contract
            .dims
            .iter()
            .map(|d| (0..data.len()).map(|i| d.radius_at(data.x(i))).sum::<f64>() / n)
            .collect();
        let grid = &self.grid;
        Stage {
            shrinks: self.done,
            kept_cells: grid.kept(),
            cells: (0..grid.cells().len())
                .filter(|&c| grid.cells()[c].removed_at.is_none())
                .collect(),
            samples: self.kept.len(),
            training: self.contract.training.clone(),
            mean_radius,
            contract: self.contract.clone(),
        }
    }
}

/// The samples of `data` in the kept cells of `grid` and the contract
/// learned on them (over the kept hull, the state region `region`).
fn fit(
    perception: &Perception,
    data: &Dataset,
    region: &BoxN,
    grid: &EnvGrid,
    opts: &LearnOptions,
) -> Result<(Dataset, Contract), ContractError> {
    let kept = data.filter_env(|e| grid.keeps(e));
    let c = learn(
        &perception.agent_id,
        &kept,
        region.clone(),
        grid.kept_hull().bounds,
        opts,
        None,
    )?;
    Ok((kept, c))
}

/// Per dimension, over all sample states of `data`, the fraction where the
/// interval of `inner` lies inside that of `outer`.
fn nested(outer: &Contract, inner: &Contract, data: &Dataset) -> Vec<f64> {
    outer
        .dims
        .iter()
        .zip(&inner.dims)
        .map(|(o, i)| {
            let inside = (0..data.len())
                .filter(|&k| {
                    let x = data.x(k);
                    let (co, ro) = (o.centre.eval(x), o.radius_at(x));
                    let (ci, ri) = (i.centre.eval(x), i.radius_at(x));
                    ci - ri >= co - ro - 1e-12 && ci + ri <= co + ro + 1e-12
                })
                .count();
            inside as f64 / data.len().max(1) as f64
        })
        .collect()
}
