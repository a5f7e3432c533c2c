//! An observer's error map as a heat map over the two environment
//! parameters: one value per cell, coloured on a (log or linear) scale with
//! a colour bar, the value printed in each cell, and the nominal cell outlined.

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{err, FONT, INK};
use super::PlotError;
use crate::contracts::ErrorMap;

/// Colour-scale stops (viridis-like), low to high.
const STOPS: [(u8, u8, u8); 5] = [
    (0x44, 0x01, 0x54),
    (0x3b, 0x52, 0x8b),
    (0x21, 0x91, 0x8c),
    (0x5e, 0xc9, 0x62),
    (0xfd, 0xe7, 0x25),
];

/// The colour at `t` ∈ [0, 1] on the scale.
fn colour(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (t.floor() as usize).min(STOPS.len() - 2);
    let f = t - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Which cell values to draw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MapValue {
    /// The share of observations as good as the nominal's (linear scale 0–1; high is good).
    Good,
    /// The median absolute error of observed variable `k` (log scale; low is good).
    Median(usize),
}

/// A heat map over two environment parameters, ready to draw.
pub(crate) struct Grid<'a> {
    /// Title.
    pub title: &'a str,
    /// Axis names (columns, rows).
    pub names: [&'a str; 2],
    /// Column edges (first parameter).
    pub edges_a: &'a [f64],
    /// Row edges (second parameter).
    pub edges_b: &'a [f64],
    /// One value per cell, row-major with row = second parameter: `None`
    /// leaves the cell blank, NaN greys it (no data).
    pub values: Vec<Option<f64>>,
    /// Value → position on the colour scale [0, 1].
    pub scale: &'a dyn Fn(f64) -> f64,
    /// Value → its label in the cell.
    pub text: &'a dyn Fn(f64) -> String,
    /// Labels of the colour bar's ends.
    pub bar: (String, String),
    /// Line under the chart.
    pub footer: String,
    /// The nominal cell (outlined red).
    pub nominal: usize,
    /// Cells outlined in yellow, with their legend label.
    pub highlight: (Vec<usize>, &'a str),
}

/// Render one layer of `map` as an SVG string.
pub fn error_map_svg(map: &ErrorMap, value: MapValue, title: &str) -> Result<String, PlotError> {
    let vals: Vec<f64> = match value {
        MapValue::Good => map.good.clone(),
        MapValue::Median(k) => map
            .median
            .get(k)
            .cloned()
            .ok_or_else(|| PlotError::Draw(format!("no observed variable {k}")))?,
    };
    let finite: Vec<f64> = vals.iter().copied().filter(|v| v.is_finite()).collect();
    let (scale, label): (Box<dyn Fn(f64) -> f64>, String) = match value {
        MapValue::Good => (
            Box::new(|v: f64| v),
            "share as good as nominal (all variables within its 90th percentile)".into(),
        ),
        MapValue::Median(k) => {
            let pos: Vec<f64> = finite.iter().copied().filter(|v| *v > 0.0).collect();
            let lo = pos.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = pos.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let (lo, hi) = if lo.is_finite() && hi > lo {
                (lo.log10(), hi.log10())
            } else {
                (-1.0, 1.0)
            };
            (
                Box::new(move |v: f64| (v.max(1e-300).log10() - lo) / (hi - lo)),
                format!("median |error| of {} (log colour scale)", map.vars[k]),
            )
        }
    };
    let bar = match value {
        MapValue::Good => ("0%".to_string(), "100%".to_string()),
        MapValue::Median(_) => {
            let lo = finite
                .iter()
                .copied()
                .filter(|v| *v > 0.0)
                .fold(f64::INFINITY, f64::min);
            let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (short(lo), short(hi))
        }
    };
    let text = |v: f64| match value {
        MapValue::Good => format!("{:.0}%", 100.0 * v),
        MapValue::Median(_) => short(v),
    };
    draw_grid(&Grid {
        title,
        names: [map.env_names[0].as_str(), map.env_names[1].as_str()],
        edges_a: &map.edges_a,
        edges_b: &map.edges_b,
        values: vals.into_iter().map(Some).collect(),
        scale: &scale,
        text: &text,
        bar,
        footer: label,
        nominal: map.nominal_cell,
        highlight: (Vec::new(), ""),
    })
}

/// Draw a [`Grid`] as an SVG string.
pub(crate) fn draw_grid(g: &Grid) -> Result<String, PlotError> {
    let (a0, a1) = (g.edges_a[0], *g.edges_a.last().expect("edges"));
    let (b0, b1) = (g.edges_b[0], *g.edges_b.last().expect("edges"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (820, 590)).into_drawing_area();
        root.fill(&WHITE).map_err(err).map_err(PlotError::Draw)?;
        let (upper, footer) = root.split_vertically(560);
        let (main, bar) = upper.split_horizontally(720);
        let mut chart = ChartBuilder::on(&main)
            .caption(g.title, (FONT, 19.0).into_font().color(&INK))
            .margin(12)
            .x_label_area_size(46)
            .y_label_area_size(64)
            .build_cartesian_2d(a0..a1, b0..b1)
            .map_err(err)
            .map_err(PlotError::Draw)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(g.names[0])
            .y_desc(g.names[1])
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .label_style((FONT, 15.0))
            .axis_desc_style((FONT, 17.0))
            .draw()
            .map_err(err)
            .map_err(PlotError::Draw)?;
        draw_cells(&mut chart, g)?;
        draw_outlines(&mut chart, g)?;
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(INK)
            .label_font((FONT, 14.0))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)
            .map_err(PlotError::Draw)?;
        draw_colour_bar(&bar, g)?;
        footer
            .draw(&Text::new(
                g.footer.clone(),
                (76, 4),
                (FONT, 14.0).into_font().color(&INK),
            ))
            .map_err(err)
            .map_err(PlotError::Draw)?;
        root.present().map_err(err).map_err(PlotError::Draw)?;
    }
    Ok(svg)
}

/// The heat map's chart on its SVG drawing area.
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The corners of cell `i` of `g` (row-major, row = second parameter).
fn cell(g: &Grid, i: usize) -> [(f64, f64); 2] {
    let cols = g.edges_a.len() - 1;
    let (r, c) = (i / cols, i % cols);
    [
        (g.edges_a[c], g.edges_b[r]),
        (g.edges_a[c + 1], g.edges_b[r + 1]),
    ]
}

/// Every cell: blank, grey (no data) or coloured with its value printed in it.
fn draw_cells(chart: &mut Chart, g: &Grid) -> Result<(), PlotError> {
    let small = g.edges_a.len() - 1 > 12;
    for (i, v) in g.values.iter().enumerate() {
        let Some(v) = *v else {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    cell(g, i),
                    RGBColor(0xee, 0xee, 0xee).stroke_width(1),
                )))
                .map_err(err)
                .map_err(PlotError::Draw)?;
            continue;
        };
        let fill = if v.is_finite() {
            colour((g.scale)(v)).filled()
        } else {
            RGBColor(0xdd, 0xdd, 0xdd).filled()
        };
        let [(x0, y0), (x1, y1)] = cell(g, i);
        chart
            .draw_series(std::iter::once(Rectangle::new(cell(g, i), fill)))
            .map_err(err)
            .map_err(PlotError::Draw)?;
        if v.is_finite() {
            let t = (g.scale)(v);
            let ink = if t > 0.6 { BLACK } else { WHITE };
            let style = TextStyle::from((FONT, if small { 9.0 } else { 12.0 }).into_font())
                .color(&ink)
                .pos(plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Center,
                    plotters::style::text_anchor::VPos::Center,
                ));
            chart
                .draw_series(std::iter::once(Text::new(
                    (g.text)(v),
                    (0.5 * (x0 + x1), 0.5 * (y0 + y1)),
                    style,
                )))
                .map_err(err)
                .map_err(PlotError::Draw)?;
        }
    }
    Ok(())
}

/// The highlighted cells (gold) and the nominal cell (red), with their legend entries.
fn draw_outlines(chart: &mut Chart, g: &Grid) -> Result<(), PlotError> {
    if !g.highlight.0.is_empty() {
        let gold = RGBColor(0xf0, 0xb4, 0x00);
        chart
            .draw_series(
                g.highlight
                    .0
                    .iter()
                    .map(|&i| Rectangle::new(cell(g, i), gold.stroke_width(2))),
            )
            .map_err(err)
            .map_err(PlotError::Draw)?
            .label(g.highlight.1)
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 14, y + 5)], gold.stroke_width(2))
            });
    }
    chart
        .draw_series(std::iter::once(Rectangle::new(
            cell(g, g.nominal),
            ShapeStyle::from(&RED).stroke_width(3),
        )))
        .map_err(err)
        .map_err(PlotError::Draw)?
        .label("nominal cell")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], RED.stroke_width(2)));
    Ok(())
}

/// The colour bar and the labels of its ends.
fn draw_colour_bar(bar: &DrawingArea<SVGBackend, Shift>, g: &Grid) -> Result<(), PlotError> {
    let steps = 40;
    let (_, h) = bar.dim_in_pixel();
    let (top, bottom) = (60i32, h as i32 - 60);
    for s in 0..steps {
        let t = s as f64 / (steps - 1) as f64;
        let y1 = bottom - ((bottom - top) as f64 * s as f64 / steps as f64) as i32;
        let y0 = bottom - ((bottom - top) as f64 * (s + 1) as f64 / steps as f64) as i32;
        bar.draw(&Rectangle::new([(10, y0), (34, y1)], colour(t).filled()))
            .map_err(err)
            .map_err(PlotError::Draw)?;
    }
    let font = (FONT, 13.0).into_font().color(&INK);
    bar.draw(&Text::new(g.bar.1.clone(), (8, top - 18), font.clone()))
        .map_err(err)
        .map_err(PlotError::Draw)?;
    bar.draw(&Text::new(g.bar.0.clone(), (8, bottom + 6), font.clone()))
        .map_err(err)
        .map_err(PlotError::Draw)?;
    Ok(())
}

/// An axis tick with no more digits than the grid needs and no "-0".
fn tick(v: &f64) -> String {
    let r = (v * 1e6).round() / 1e6;
    let r = if r == 0.0 { 0.0 } else { r };
    let s = format!("{r}");
    if s.contains('.') || s.contains('e') {
        s
    } else {
        format!("{s}.0")
    }
}

/// A number in three significant digits.
pub(crate) fn short(v: f64) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    let a = v.abs();
    if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}
