//! The legend: its entries, its size, where it hides the least data, and
//! its drawing.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::span::{Rect, Span};
use super::style::{
    err, text_width, tube_colour, Err, Figure, FONT, INK, LEGEND_SIZE, REQ_BLUE, SIM_GREY,
    VIOLET_RED,
};

/// Legend padding, marker width, gap after a marker, gap between columns, row height (px).
const LEGEND_PAD: i32 = 7;
const LEGEND_MARKER: i32 = 24;
const LEGEND_GAP: i32 = 7;
const LEGEND_COL_GAP: i32 = 14;
const LEGEND_ROW: i32 = 19;
/// Inset of the legend from the plot area's edges (px).
const LEGEND_INSET: i32 = 6;

/// What a legend entry shows.
#[derive(Clone, Copy)]
pub(crate) enum Marker {
    Fill(RGBColor, f64),
    Line(RGBColor, u32),
    Dashed(RGBColor),
}

/// A legend's size (px) for `cols` columns, and its column width.
fn legend_box(entries: &[(String, Marker)], cols: usize) -> (i32, i32, i32) {
    let colw = entries
        .iter()
        .map(|(l, _)| LEGEND_MARKER + LEGEND_GAP + text_width(l, LEGEND_SIZE) as i32)
        .max()
        .unwrap_or(0);
    let rows = entries.len().div_ceil(cols.max(1)) as i32;
    let cols = cols as i32;
    (
        cols * colw + (cols - 1) * LEGEND_COL_GAP + 2 * LEGEND_PAD,
        rows * LEGEND_ROW + 2 * LEGEND_PAD,
        colw,
    )
}

impl Figure<'_> {
    /// The legend entries, in order.
    pub(crate) fn entries(&self, shaded: bool) -> Vec<(String, Marker)> {
        let s = self.scene;
        let mut v: Vec<(String, Marker)> = s
            .tube_labels
            .iter()
            .enumerate()
            .map(|(k, l)| (l.clone(), Marker::Fill(tube_colour(k), 0.45)))
            .collect();
        if s.init.is_some() {
            v.push(("initial set".into(), Marker::Dashed(INK)));
        }
        if s.traces.iter().any(|t| !t.violating) {
            v.push(("simulations".into(), Marker::Line(SIM_GREY, 1)));
        }
        if s.traces.iter().any(|t| t.violating) {
            v.push(("violating run".into(), Marker::Line(VIOLET_RED, 1)));
        }
        if !s.counterexample.is_empty() {
            v.push(("counterexample".into(), Marker::Line(VIOLET_RED, 3)));
        }
        if !s.req_boxes.is_empty() {
            v.push(("requirement R(t)".into(), Marker::Fill(REQ_BLUE, 0.25)));
        }
        if !s.pipe.is_empty() {
            v.push(("requirement: pipe".into(), Marker::Fill(REQ_BLUE, 0.25)));
        }
        if !s.obstacles.is_empty() {
            v.push(("gate frames".into(), Marker::Fill(INK, 0.75)));
        }
        if shaded {
            v.push(("violates requirement".into(), Marker::Fill(VIOLET_RED, 0.3)));
        }
        v
    }

    /// Where the legend goes in a plot area of `p` px for ranges `xr`, `yr`:
    /// the (possibly grown) vertical range and the legend's upper-left corner
    /// in the plot area and column count.
    pub(crate) fn place_legend(
        &self,
        xr: Span,
        yr: Span,
        p: (f64, f64),
        shaded: bool,
    ) -> (Span, (i32, i32, usize)) {
        let (pw, ph) = p;
        let entries = self.entries(shaded);
        let mut layouts = vec![1];
        if entries.len() >= 3 {
            layouts.push(2);
        }
        // (hidden data, preference rank, x, y, columns): corners first, then
        // edge middles, then the centre; one column before two.
        let place = |xr: Span, yr: Span, top_only: bool| {
            let mut best: Option<(f64, usize, i32, i32, usize)> = None;
            for &cols in &layouts {
                let (w, h, _) = legend_box(&entries, cols);
                if w as f64 > pw - 2.0 * LEGEND_INSET as f64 {
                    continue;
                }
                let xs = [
                    pw as i32 - w - LEGEND_INSET,
                    LEGEND_INSET,
                    (pw as i32 - w) / 2,
                ];
                let ys = [
                    LEGEND_INSET,
                    ph as i32 - h - LEGEND_INSET,
                    (ph as i32 - h) / 2,
                ];
                for (iy, &ly) in ys.iter().enumerate() {
                    if top_only && iy > 0 {
                        continue;
                    }
                    for (ix, &lx) in xs.iter().enumerate() {
                        let rank = [0, 0, 1, 0, 0, 1, 1, 1, 2][iy * 3 + ix] * 2 + cols - 1;
                        let r = (lx as f64, ly as f64, w as f64, h as f64);
                        let hid = self.hidden(r, (pw, ph), xr, yr);
                        let hid = if hid < 0.01 * r.2 * r.3 { 0.0 } else { hid };
                        if best.is_none_or(|b| (hid, rank) < (b.0, b.1)) {
                            best = Some((hid, rank, lx, ly, cols));
                        }
                    }
                }
            }
            best.unwrap_or((0.0, 0, LEGEND_INSET, LEGEND_INSET, 1))
        };
        let (hid, _, mut lx, mut ly, mut cols) = place(xr, yr, false);
        let mut yr = yr;
        if hid > 0.0 {
            // Every place hides data: make room above it, with the flattest layout.
            let h = layouts
                .iter()
                .map(|&c| legend_box(&entries, c).1)
                .min()
                .unwrap_or(0) as f64;
            let f = (h + 1.5 * LEGEND_INSET as f64) / ph;
            if f < 0.35 {
                yr.hi += yr.width() * f / (1.0 - f);
                (_, _, lx, ly, cols) = place(xr, yr, true);
            }
        }
        (yr, (lx, ly, cols))
    }

    /// How much data (in px², traces weighted per point) a legend at `l`
    /// (x, y, width, height in px) in a plot area of size `p` would hide.
    fn hidden(&self, l: (f64, f64, f64, f64), p: (f64, f64), xr: Span, yr: Span) -> f64 {
        let (lx, ly) = (l.0, l.1);
        let l = (l.2, l.3);
        let px = |x: f64| (x - xr.lo) / xr.width() * p.0;
        let py = |y: f64| (yr.hi - y) / yr.width() * p.1;
        let overlap = |r: &Rect| {
            let (x0, x1) = (px(r.x[0]).max(lx), px(r.x[1]).min(lx + l.0));
            let (y0, y1) = (py(r.y[1]).max(ly), py(r.y[0]).min(ly + l.1));
            (x1 - x0).max(0.0) * (y1 - y0).max(0.0)
        };
        let inside = |&(x, y): &(f64, f64)| {
            let (u, v) = (px(x), py(y));
            u >= lx && u <= lx + l.0 && v >= ly && v <= ly + l.1
        };
        let s = self.scene;
        let tubes: f64 = s.tubes.iter().map(|(_, r)| overlap(r)).sum();
        let reqs: f64 = s
            .req_boxes
            .iter()
            .filter_map(|r| r.clip(xr, yr))
            .map(|r| 0.05 * overlap(&r))
            .sum();
        let init = s.init.as_ref().map_or(0.0, overlap);
        let points = s
            .traces
            .iter()
            .flat_map(|t| t.segments.iter().flatten())
            .chain(s.counterexample.iter().flatten())
            .filter(|p| inside(p))
            .count() as f64;
        tubes + reqs + init + 20.0 * points
    }
}

/// Draw the legend with its upper-left corner at `at` (root pixels).
pub(crate) fn draw_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    entries: &[(String, Marker)],
    at: (i32, i32),
    cols: usize,
) -> Result<(), Err> {
    let (w, h, colw) = legend_box(entries, cols);
    let (x0, y0) = at;
    let frame = [(x0, y0), (x0 + w, y0 + h)];
    root.draw(&Rectangle::new(frame, WHITE.mix(0.85).filled()))
        .map_err(err)?;
    root.draw(&Rectangle::new(frame, BLACK.mix(0.3).stroke_width(1)))
        .map_err(err)?;
    let rows = entries.len().div_ceil(cols.max(1));
    let font = (FONT, LEGEND_SIZE)
        .into_font()
        .color(&INK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (i, (label, marker)) in entries.iter().enumerate() {
        let (c, r) = ((i / rows) as i32, (i % rows) as i32);
        let x = x0 + LEGEND_PAD + c * (colw + LEGEND_COL_GAP);
        let y = y0 + LEGEND_PAD + r * LEGEND_ROW + LEGEND_ROW / 2;
        let m = LEGEND_MARKER - 2;
        let swatch = [(x, y - 6), (x + m, y + 6)];
        match *marker {
            Marker::Fill(col, a) => {
                root.draw(&Rectangle::new(swatch, col.mix(a).filled()))
                    .map_err(err)?;
                root.draw(&Rectangle::new(
                    swatch,
                    col.mix((a + 0.3).min(1.0)).stroke_width(1),
                ))
                .map_err(err)?;
            }
            Marker::Line(col, width) => {
                root.draw(&PathElement::new(
                    vec![(x, y), (x + m, y)],
                    col.stroke_width(width),
                ))
                .map_err(err)?;
            }
            Marker::Dashed(col) => {
                for k in 0..3 {
                    let s = x + k * 8;
                    root.draw(&PathElement::new(
                        vec![(s, y), (s + 5, y)],
                        col.stroke_width(2),
                    ))
                    .map_err(err)?;
                }
            }
        }
        root.draw(&Text::new(
            label.clone(),
            (x + LEGEND_MARKER + LEGEND_GAP, y),
            font.clone(),
        ))
        .map_err(err)?;
    }
    Ok(())
}
