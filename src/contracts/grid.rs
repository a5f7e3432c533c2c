//! The environment grid of DaRePC: E0 cut into cells, the kept set Ẽ as a
//! union of cells, and ShrinkEnv.
//!
//! **ShrinkEnv** scores every kept cell by how badly its samples fit the
//! current contract: for a sample the *ratio* is the largest, over the
//! observed dimensions, of |ŷ_d − M_c,d(x)| / M_r,d(x) (≤ 1: inside M(x)); a
//! cell's score is the q-quantile of its samples' ratios, with q the
//! contract's calibration level pr + ε. A score above 1 means the cell
//! conforms less than the contract aims for (it *violates*); a high score
//! below 1 means its samples sit near the edge of M(x) (it *widens* the
//! contract). Each call removes the `fraction` of the kept cells with the
//! highest scores among the cells with samples (at least one; ties go to the
//! cell farther from e_d), never the nominal cell; besides these it removes
//! every kept cell without samples (nothing supports the contract there, and
//! removing one alone would not change the contract). The kept set only
//! shrinks, and repeated calls end at the nominal cell alone.

use serde::{Deserialize, Serialize};

use super::{Contract, ContractError, Dataset, Environment};
use crate::geom::{BoxN, Interval, Rng};

/// One cell of the grid, as reported.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Grid index per environment parameter.
    pub index: Vec<usize>,
    /// The cell's box.
    pub bounds: BoxN,
    /// Whether it holds the nominal environment e_d.
    pub nominal: bool,
    /// Training samples in the cell.
    pub samples: usize,
    /// Fraction of those inside the final contract (`None` without samples).
    pub conformance: Option<f64>,
    /// The ShrinkEnv call (1-based) that removed it; `None`: kept in Ẽ.
    pub removed_at: Option<usize>,
    /// Its score when it was removed.
    pub score: Option<f64>,
}

/// E0 cut into a grid of cells, with the kept set.
#[derive(Clone, Debug)]
pub struct EnvGrid {
    env: Environment,
    sides: Vec<f64>,
    counts: Vec<usize>,
    cells: Vec<Cell>,
    nominal: usize,
    shrinks: usize,
}

impl EnvGrid {
    /// Cut `env` into cells of side `cell[i]` along parameter i (one value: every
    /// parameter); the last cell of a row is narrower when the side does not divide the range.
    pub fn new(env: &Environment, cell: &[f64]) -> Result<EnvGrid, ContractError> {
        let k = env.dim();
        let sides: Vec<f64> = match cell.len() {
            1 => vec![cell[0]; k],
            n if n == k => cell.to_vec(),
            n => {
                return Err(ContractError::invalid(
                    "darepc.cell",
                    format!("{n} sizes for {k} environment parameters (give 1 or {k})"),
                ))
            }
        };
        let mut counts = Vec::with_capacity(k);
        for (i, (iv, &s)) in env.bounds.intervals().iter().zip(&sides).enumerate() {
            let name = &env.names()[i];
            if !(s.is_finite() && s > 0.0) {
                return Err(ContractError::invalid(
                    "darepc.cell",
                    format!("the cell size of '{name}' must be a positive number, got {s}"),
                ));
            }
            // A tolerance keeps 0.7 / 0.05 at 14 cells, not 15.
            let n = ((iv.width() / s) - 1e-9).ceil().max(1.0);
            if n > 1000.0 {
                return Err(ContractError::invalid(
                    "darepc.cell",
                    format!("'{name}' would have {n} cells (at most 1000): use a larger cell size"),
                ));
            }
            counts.push(n as usize);
        }
        let total: usize = counts.iter().product();
        if total > 100_000 {
            return Err(ContractError::invalid(
                "darepc.cell",
                format!("{total} cells in all (at most 100000): use a larger cell size"),
            ));
        }
        let mut cells = Vec::with_capacity(total);
        for flat in 0..total {
            let index = unflatten(flat, &counts);
            let ivs = index
                .iter()
                .enumerate()
                .map(|(i, &j)| {
                    let iv = env.bounds.get(i);
                    let lo = iv.lo + j as f64 * sides[i];
                    let hi = if j + 1 == counts[i] {
                        iv.hi
                    } else {
                        (iv.lo + (j + 1) as f64 * sides[i]).min(iv.hi)
                    };
                    Interval::raw(lo, hi)
                })
                .collect();
            cells.push(Cell {
                index,
                bounds: env.bounds.with_intervals(ivs).expect("same dimension"),
                nominal: false,
                samples: 0,
                conformance: None,
                removed_at: None,
                score: None,
            });
        }
        let mut grid = EnvGrid {
            env: env.clone(),
            sides,
            counts,
            cells,
            nominal: 0,
            shrinks: 0,
        };
        grid.nominal = grid.cell_of(&env.nominal);
        grid.cells[grid.nominal].nominal = true;
        Ok(grid)
    }

    /// The environment set E0.
    pub fn environment(&self) -> &Environment {
        &self.env
    }

    /// The configured cell side per parameter.
    pub fn sides(&self) -> &[f64] {
        &self.sides
    }

    /// Keep exactly the cells with `kept[i]` (e.g. a result's Ẽ read back);
    /// `kept` has one entry per cell.
    pub fn set_kept(&mut self, kept: &[bool]) {
        assert_eq!(kept.len(), self.cells.len(), "one entry per cell");
        for (c, &k) in self.cells.iter_mut().zip(kept) {
            c.removed_at = if k {
                None
            } else {
                Some(c.removed_at.unwrap_or(0))
            };
        }
    }

    /// The same grid keeping exactly the cells this one removed (E0 \ Ẽ);
    /// it may lack the nominal cell, and may keep no cell at all.
    pub fn complement(&self) -> EnvGrid {
        let mut g = self.clone();
        let kept: Vec<bool> = self.cells.iter().map(|c| c.removed_at.is_some()).collect();
        g.set_kept(&kept);
        g
    }

    /// Cells per parameter.
    pub fn counts(&self) -> &[usize] {
        &self.counts
    }

    /// Every cell, kept or removed.
    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }

    /// ShrinkEnv calls so far.
    pub fn shrinks(&self) -> usize {
        self.shrinks
    }

    /// Number of kept cells.
    pub fn kept(&self) -> usize {
        self.cells.iter().filter(|c| c.removed_at.is_none()).count()
    }

    /// The flat index of the cell holding `e` (points on a shared face go to the upper cell; outside points to the nearest).
    pub fn cell_of(&self, e: &[f64]) -> usize {
        let mut flat = 0;
        for (i, &v) in e.iter().enumerate() {
            let iv = self.env.bounds.get(i);
            let n = self.counts[i];
            let side = self.sides[i];
            let mut j = (((v - iv.lo) / side).floor().max(0.0) as usize).min(n - 1);
            // Rounding can put a point on a face one cell off: correct by the bounds.
            while j > 0 && v < self.cells_lo(i, j) {
                j -= 1;
            }
            while j + 1 < n && v >= self.cells_lo(i, j + 1) {
                j += 1;
            }
            flat = flat * n + j;
        }
        flat
    }

    fn cells_lo(&self, param: usize, j: usize) -> f64 {
        let mut index = vec![0; self.counts.len()];
        index[param] = j;
        self.cells[flatten(&index, &self.counts)]
            .bounds
            .get(param)
            .lo
    }

    /// Whether `e` lies in a kept cell.
    pub fn keeps(&self, e: &[f64]) -> bool {
        self.env.bounds.contains_point(e) && self.cells[self.cell_of(e)].removed_at.is_none()
    }

    /// The kept cells' boxes.
    pub fn kept_boxes(&self) -> Vec<BoxN> {
        self.cells
            .iter()
            .filter(|c| c.removed_at.is_none())
            .map(|c| c.bounds.clone())
            .collect()
    }

    /// The bounding box of the kept cells, with the nominal point.
    pub fn kept_hull(&self) -> Environment {
        let mut hull: Option<BoxN> = None;
        for b in self.kept_boxes() {
            hull = Some(match hull {
                None => b,
                Some(h) => h.hull(&b).expect("same names"),
            });
        }
        // The hull, stretched to hold e_d (a complement grid may lack its cell).
        let n = &self.env.nominal;
        let b = match hull {
            None => BoxN::from_point(self.env.bounds.names_arc(), n).expect("same dimension"),
            Some(h) => {
                let ivs = h
                    .intervals()
                    .iter()
                    .zip(n)
                    .map(|(iv, &v)| Interval::raw(iv.lo.min(v), iv.hi.max(v)))
                    .collect();
                h.with_intervals(ivs).expect("same dimension")
            }
        };
        self.env
            .restricted(b)
            .expect("the box holds the nominal point")
    }

    /// A uniform random point of the kept set (cells weighted by their volume
    /// over the parameters of non-zero width); e_d when no cell is kept.
    pub fn sample_kept(&self, rng: &mut Rng) -> Vec<f64> {
        let kept = self.kept_boxes();
        if kept.is_empty() {
            return self.env.nominal.clone();
        }
        let vol = |b: &BoxN| {
            b.intervals()
                .iter()
                .map(Interval::width)
                .filter(|w| *w > 0.0)
                .product::<f64>()
        };
        let total: f64 = kept.iter().map(vol).sum();
        let mut u = rand::Rng::random_range(rng, 0.0..1.0) * total;
        for b in &kept {
            u -= vol(b);
            if u <= 0.0 {
                return b.sample_uniform(rng);
            }
        }
        kept.last().expect("a kept cell").sample_uniform(rng)
    }

    /// Count the samples of `data` per cell and their conformance to `contract`.
    pub fn record(&mut self, data: &Dataset, contract: &Contract) {
        let mut n = vec![0usize; self.cells.len()];
        let mut inside = vec![0usize; self.cells.len()];
        for i in 0..data.len() {
            let c = self.cell_of(data.e(i));
            n[c] += 1;
            inside[c] += contract.holds(data.x(i), data.y(i)) as usize;
        }
        for (c, cell) in self.cells.iter_mut().enumerate() {
            cell.samples = n[c];
            cell.conformance = (n[c] > 0).then(|| inside[c] as f64 / n[c] as f64);
        }
    }

    /// ShrinkEnv (see the module documentation): remove the worst `fraction`
    /// of the kept cells; returns how many were removed (0 when only the nominal cell is left).
    pub fn shrink(&mut self, data: &Dataset, contract: &Contract, fraction: f64) -> usize {
        let q = (contract.pr + contract.epsilon).clamp(0.0, 1.0);
        let mut ratios: Vec<Vec<f64>> = vec![Vec::new(); self.cells.len()];
        for i in 0..data.len() {
            let c = self.cell_of(data.e(i));
            if self.cells[c].removed_at.is_none() {
                ratios[c].push(ratio(contract, data.x(i), data.y(i)));
            }
        }
        let scored: Vec<(usize, f64, f64)> = self
            .cells
            .iter()
            .enumerate()
            .filter(|(c, cell)| cell.removed_at.is_none() && *c != self.nominal)
            .map(|(c, cell)| {
                let score = quantile(&mut ratios[c], q);
                let centre = cell.bounds.centre();
                (c, score, self.env.normalised_distance(&centre))
            })
            .collect();
        if scored.is_empty() {
            return 0;
        }
        // Cells without samples go with every call; the fraction is of the others.
        let (empty, mut scored): (Vec<_>, Vec<_>) = scored
            .into_iter()
            .partition(|&(c, _, _)| ratios[c].is_empty());
        scored.sort_by(|a, b| b.1.total_cmp(&a.1).then(b.2.total_cmp(&a.2)));
        let with_data = scored.len() + usize::from(!ratios[self.nominal].is_empty());
        let k = if scored.is_empty() {
            0
        } else {
            ((fraction * with_data as f64).ceil() as usize).clamp(1, scored.len())
        };
        self.shrinks += 1;
        for &(c, score, _) in empty.iter().chain(&scored[..k]) {
            self.cells[c].removed_at = Some(self.shrinks);
            self.cells[c].score = score.is_finite().then_some(score);
        }
        empty.len() + k
    }
}

/// max_d |ŷ_d − M_c,d(x)| / M_r,d(x): ≤ 1 exactly when the sample conforms.
pub fn ratio(contract: &Contract, x: &[f64], y: &[f64]) -> f64 {
    let mut worst: f64 = 0.0;
    for (d, &v) in contract.dims.iter().zip(y) {
        let r = d.radius_at(x);
        let e = (v - d.centre.eval(x)).abs();
        let q = if e <= r {
            if r > 0.0 {
                e / r
            } else {
                0.0
            }
        } else if r > 0.0 {
            e / r
        } else {
            f64::INFINITY
        };
        worst = worst.max(if q.is_nan() { f64::INFINITY } else { q });
    }
    worst
}

/// The q-quantile (nearest rank) of `v`; +∞ for no values.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::INFINITY;
    }
    // Nearest rank ⌈q·n⌉, guarded against q·n rounding just above an integer.
    let x = q * v.len() as f64;
    let r = if (x - x.round()).abs() < 1e-9 {
        x.round()
    } else {
        x.ceil()
    };
    let k = (r as usize).clamp(1, v.len()) - 1;
    let (_, x, _) = v.select_nth_unstable_by(k, f64::total_cmp);
    *x
}

fn unflatten(mut flat: usize, counts: &[usize]) -> Vec<usize> {
    let mut index = vec![0; counts.len()];
    for i in (0..counts.len()).rev() {
        index[i] = flat % counts[i];
        flat /= counts[i];
    }
    index
}

fn flatten(index: &[usize], counts: &[usize]) -> usize {
    index.iter().zip(counts).fold(0, |f, (&j, &n)| f * n + j)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env() -> Environment {
        Environment::new(&[("ambient", 0.2, 1.2), ("sun", -0.1, 0.6)], &[1.0, 0.0]).unwrap()
    }

    #[test]
    fn autoland_grid_has_20_by_14_cells_and_finds_the_nominal() {
        let g = EnvGrid::new(&env(), &[0.05]).unwrap();
        assert_eq!(g.counts(), &[20, 14]);
        let n = &g.cells()[g.cell_of(&[1.0, 0.0])];
        assert!(n.nominal);
        assert!(n.bounds.contains_point(&[1.0, 0.0]));
        // Every cell finds itself from its centre, and the cells tile E0.
        let mut area = 0.0;
        for (i, c) in g.cells().iter().enumerate() {
            assert_eq!(g.cell_of(&c.bounds.centre()), i);
            area += c
                .bounds
                .intervals()
                .iter()
                .map(Interval::width)
                .product::<f64>();
        }
        assert!((area - 0.7).abs() < 1e-9);
    }

    #[test]
    fn uneven_sides_leave_a_narrow_last_cell() {
        let g = EnvGrid::new(&env(), &[0.3, 0.3]).unwrap();
        assert_eq!(g.counts(), &[4, 3]);
        let last = g.cells().last().unwrap();
        assert!((last.bounds.get(0).width() - 0.1).abs() < 1e-9);
        assert!((last.bounds.get(1).width() - 0.1).abs() < 1e-9);
        assert_eq!(g.cell_of(&[1.15, 0.55]), g.cells().len() - 1);
        assert_eq!(g.cell_of(&[0.49, 0.19]), 0);
        assert_eq!(g.cell_of(&[0.5, 0.2]), 3 + 1);
    }

    #[test]
    fn bad_cell_sizes_name_the_field() {
        for cell in [vec![0.0], vec![f64::NAN], vec![0.1, 0.1, 0.1], vec![1e-6]] {
            let e = EnvGrid::new(&env(), &cell).unwrap_err().to_string();
            assert!(e.starts_with("darepc.cell"), "{e}");
        }
    }

    #[test]
    fn kept_samples_are_uniform_over_kept_cells() {
        let mut g = EnvGrid::new(&env(), &[0.5, 0.35]).unwrap();
        // Remove the cell without the nominal on the low-ambient side by hand.
        g.shrinks = 1;
        let low = g.cell_of(&[0.3, 0.0]);
        g.cells[low].removed_at = Some(1);
        let mut rng = crate::geom::rng_for(1, 2);
        let mut hits = vec![0usize; g.cells().len()];
        for _ in 0..4000 {
            let e = g.sample_kept(&mut rng);
            assert!(g.keeps(&e));
            hits[g.cell_of(&e)] += 1;
        }
        assert_eq!(hits[low], 0);
        for (c, &h) in hits.iter().enumerate() {
            if c != low {
                assert!((h as f64 - 4000.0 / 3.0).abs() < 150.0, "{hits:?}");
            }
        }
    }
}
