//! Where an `always` or `unsafe` requirement is definitely violated: the
//! plot area is cut into cells and the requirement evaluated on each with
//! interval arithmetic; shaded cells are merged into rectangles.

use super::span::{Rect, Span};
use super::{Axis, Var};
use crate::expr::{Bound, Truth};
use crate::geom::Interval;
use crate::hybrid::Layout;
use crate::reach::RequirementItem;
use crate::report::Report;

/// Raster columns.
const NX: usize = 100;
/// Raster rows.
const NY: usize = 75;
/// Subdivision of undecided cells, per axis.
const SUB: usize = 4;
/// Most work (cells times requirement source characters) spent shading.
const WORK: usize = 50_000_000;

/// Rectangles (in data coordinates, inside `xr` × `yr`) on which some
/// `always` item is false or some `unsafe` item true for every value of the
/// other variables in `hulls` (per layout slot) and every `t` in the horizon.
pub(crate) fn violation_cells(
    report: &Report,
    x: &Axis,
    y: &Axis,
    xr: Span,
    yr: Span,
    hulls: &[Interval],
) -> Vec<Rect> {
    let lay = layout(report);
    let items = violation_items(report, &lay);
    if items.is_empty() || xr.is_empty() || yr.is_empty() || hulls.len() != lay.len() {
        return Vec::new();
    }
    let slot = |v: Var| match v {
        Var::Time => 0,
        Var::State { agent, index } => lay.offset(agent) + index,
    };
    let (sx, sy) = (slot(x.var), slot(y.var));
    if sx >= lay.len() || sy >= lay.len() {
        return Vec::new();
    }
    let mut slots = hulls.to_vec();
    let h = report.scenario.horizon;
    if h.is_finite() && h > 0.0 {
        slots[0] = Interval::raw(0.0, h);
    }
    let mut verdict = Verdict {
        // A bound on the work (source characters evaluated, about): past it,
        // cells are left unshaded, which only ever under-states the violation.
        cost: items.iter().map(|(b, _)| b.source().len().max(1)).sum(),
        budget: WORK,
        items,
        slots,
        sx,
        sy,
    };
    let fine = fine_raster(&mut verdict, xr, yr);
    merge_runs(&fine, xr, yr)
}

/// The `always` and `unsafe` items of the report's requirement, bound to
/// the layout `lay`, each with the truth value that means "violated".
fn violation_items(report: &Report, lay: &Layout) -> Vec<(Bound, Truth)> {
    let resolve = |v: &crate::expr::VarRef| lay.resolve_global(v);
    report
        .requirement
        .items
        .iter()
        .filter_map(|it| match it {
            RequirementItem::Always(e) => Some((e.bind(&resolve).ok()?, Truth::False)),
            RequirementItem::Unsafe(e) => Some((e.bind(&resolve).ok()?, Truth::True)),
            RequirementItem::Boxes(_) | RequirementItem::Pipe(_) => None,
        })
        .collect()
}

/// Cell `i` of `n` equal cells of `s` (the last one ends exactly at `s.hi`).
fn cell(s: Span, n: usize, i: usize) -> [f64; 2] {
    let w = s.width() / n as f64;
    let lo = s.lo + w * i as f64;
    let hi = if i + 1 == n {
        s.hi
    } else {
        s.lo + w * (i + 1) as f64
    };
    [lo, hi]
}

/// The requirement evaluated on cells of the plotted slots, within a work budget.
struct Verdict {
    /// (bound expression, the truth value that means "violated")
    items: Vec<(Bound, Truth)>,
    /// Work one evaluation of every item costs.
    cost: usize,
    /// Work left.
    budget: usize,
    /// The value of every layout slot; the plotted ones are set per cell.
    slots: Vec<Interval>,
    /// The horizontal and vertical axes' slots.
    sx: usize,
    sy: usize,
}

impl Verdict {
    /// Whether the requirement is violated on the cell `xc` × `yc`
    /// (`Unknown` when undecided or out of budget).
    fn at(&mut self, xc: [f64; 2], yc: [f64; 2]) -> Truth {
        if self.budget < self.cost {
            return Truth::Unknown;
        }
        self.budget -= self.cost;
        self.slots[self.sx] = Interval::raw(xc[0], xc[1]);
        self.slots[self.sy] = Interval::raw(yc[0], yc[1]);
        let mut t = Truth::False; // "violated" as True / False / Unknown
        for (b, bad) in &self.items {
            let v = b.truth(&self.slots);
            let hit = if v == *bad {
                Truth::True
            } else if v == Truth::Unknown {
                Truth::Unknown
            } else {
                Truth::False
            };
            t = t.or(hit);
        }
        t
    }
}

/// The violated cells of the fine grid (`NX·SUB` × `NY·SUB`, row-major):
/// coarse cells, and the finer grid inside the undecided ones so the
/// boundary of the violating region is drawn closely.
fn fine_raster(verdict: &mut Verdict, xr: Span, yr: Span) -> Vec<bool> {
    let (fx, fy) = (NX * SUB, NY * SUB);
    let mut fine = vec![false; fx * fy];
    for j in 0..NY {
        let yc = cell(yr, NY, j);
        for i in 0..NX {
            let xc = cell(xr, NX, i);
            let v = verdict.at(xc, yc);
            for (dj, di) in (0..SUB).flat_map(|dj| (0..SUB).map(move |di| (dj, di))) {
                let (fi, fj) = (i * SUB + di, j * SUB + dj);
                fine[fj * fx + fi] = match v {
                    Truth::True => true,
                    Truth::False => false,
                    Truth::Unknown => verdict.at(cell(xr, fx, fi), cell(yr, fy, fj)) == Truth::True,
                };
            }
        }
    }
    fine
}

/// The violated cells of the fine grid merged into rectangles: runs along
/// each row, and runs of the same columns in consecutive rows.
fn merge_runs(fine: &[bool], xr: Span, yr: Span) -> Vec<Rect> {
    let (fx, fy) = (NX * SUB, NY * SUB);
    let mut out: Vec<Rect> = Vec::new();
    // Runs of the previous row, to merge vertically identical runs.
    let mut prev: Vec<(usize, usize, usize)> = Vec::new(); // (col0, col1, index in out)
    for j in 0..fy {
        let yc = cell(yr, fy, j);
        let mut next = Vec::new();
        let mut i = 0;
        while i < fx {
            if !fine[j * fx + i] {
                i += 1;
                continue;
            }
            let c0 = i;
            while i < fx && fine[j * fx + i] {
                i += 1;
            }
            let c1 = i;
            match prev.iter().find(|(a, b, _)| *a == c0 && *b == c1) {
                Some(&(_, _, k)) => {
                    out[k].y[1] = yc[1];
                    next.push((c0, c1, k));
                }
                None => {
                    out.push(Rect {
                        x: [cell(xr, fx, c0)[0], cell(xr, fx, c1 - 1)[1]],
                        y: yc,
                    });
                    next.push((c0, c1, out.len() - 1));
                }
            }
        }
        prev = next;
    }
    out
}

/// The joint variable layout of the report's agents (slot 0 is `t`).
pub(crate) fn layout(report: &Report) -> Layout {
    Layout::new(
        report.agents.iter().map(|a| a.id.clone()).collect(),
        report
            .agents
            .iter()
            .map(|a| a.state_names.clone())
            .collect(),
    )
}

/// Per layout slot, the hull of every tube box and trace value
/// (`Interval::ENTIRE` for a variable without data).
pub(crate) fn slot_hulls(report: &Report) -> Vec<Interval> {
    let lay = layout(report);
    let mut spans = vec![Span::EMPTY; lay.len()];
    let ids: std::collections::HashMap<&str, usize> = report
        .agents
        .iter()
        .enumerate()
        .map(|(i, a)| (a.id.as_str(), i))
        .collect();
    let agent = |id: &str| ids.get(id).copied();
    for n in report
        .partitions
        .iter()
        .filter_map(|p| p.tree.as_ref())
        .flat_map(|t| &t.nodes)
    {
        for na in &n.agents {
            let Some(a) = agent(&na.agent) else { continue };
            let (off, dim) = (lay.offset(a), report.agents[a].state_names.len());
            for i in 0..na.boxes.len() {
                let (t0, t1) = na.boxes.time(i);
                spans[0].add(t0);
                spans[0].add(t1);
                for (j, (l, h)) in na
                    .boxes
                    .lo(i)
                    .iter()
                    .zip(na.boxes.hi(i))
                    .take(dim)
                    .enumerate()
                {
                    spans[off + j].add(*l);
                    spans[off + j].add(*h);
                }
            }
        }
    }
    let cex = report.counterexample.iter().flat_map(|c| &c.run.traces);
    let rows = report
        .traces
        .iter()
        .map(|r| {
            (
                &r.agent,
                r.points.iter().map(Vec::as_slice).collect::<Vec<_>>(),
            )
        })
        .chain(cex.map(|t| (&t.agent, t.rows().collect())));
    for (id, points) in rows {
        let Some(a) = agent(id) else { continue };
        let (off, dim) = (lay.offset(a), report.agents[a].state_names.len());
        for row in points {
            if let Some(t) = row.first() {
                spans[0].add(*t);
            }
            for (j, v) in row.iter().skip(1).take(dim).enumerate() {
                spans[off + j].add(*v);
            }
        }
    }
    spans
        .into_iter()
        .map(|s| {
            if s.is_empty() {
                Interval::ENTIRE
            } else {
                Interval::raw(s.lo, s.hi)
            }
        })
        .collect()
}
