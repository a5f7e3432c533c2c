//! The convergence study of the paper's Section 5 (its Fig. 4): on one
//! pre-sampled data set, learn the contract after 0, 3, 6, … ShrinkEnv
//! calls and compare them — data left, conformance, radii, and whether each
//! contract nests inside the one before (as the convergence assumption of
//! Section 4.1 expects when Ẽ shrinks towards e_d).

use serde::{Deserialize, Serialize};

use super::EnvGrid;
use crate::analysis::Perception;
use crate::contracts::{learn, Conformance, Contract, ContractError, Dataset, LearnOptions};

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
    let mut grid = EnvGrid::new(&perception.environment, cell)?;
    let region = perception.region_of(data);
    let fit = |grid: &EnvGrid| -> Result<(Dataset, Contract), ContractError> {
        let kept = data.filter_env(|e| grid.keeps(e));
        let c = learn(
            &perception.agent_id,
            &kept,
            region.clone(),
            grid.kept_hull().bounds,
            &opts,
            None,
        )?;
        Ok((kept, c))
    };
    let (mut kept, mut contract) = fit(&grid)?;
    let mut stages: Vec<Stage> = Vec::new();
    let mut done = 0;
    // Stops early when only the nominal cell is left or no contract can be
    // learned on what a ShrinkEnv leaves; the stages so far are kept.
    let mut stuck = false;
    for &r in &rounds {
        while done < r && !stuck {
            let before = grid.clone();
            if grid.shrink(&kept, &contract, fraction) == 0 {
                stuck = true;
                break;
            }
            match fit(&grid) {
                Ok(next) => (kept, contract) = next,
                Err(_) => {
                    grid = before;
                    stuck = true;
                    break;
                }
            }
            done += 1;
        }
        if stages.last().is_some_and(|s| s.shrinks == done) {
            continue;
        }
        let n = data.len().max(1) as f64;
        let mean_radius = contract
            .dims
            .iter()
            .map(|d| (0..data.len()).map(|i| d.radius_at(data.x(i))).sum::<f64>() / n)
            .collect();
        stages.push(Stage {
            shrinks: done,
            kept_cells: grid.kept(),
            cells: (0..grid.cells().len())
                .filter(|&c| grid.cells()[c].removed_at.is_none())
                .collect(),
            samples: kept.len(),
            training: contract.training.clone(),
            mean_radius,
            contract: contract.clone(),
        });
    }
    let nested = stages
        .windows(2)
        .map(|w| {
            let (outer, inner) = (&w[0].contract, &w[1].contract);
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
        })
        .collect();
    Ok(Convergence {
        vars: contract.dims.iter().map(|d| d.var.clone()).collect(),
        stages,
        nested,
    })
}
