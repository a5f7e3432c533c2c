//! The contract band of one observed dimension over a state slice (the
//! paper's Fig. 4): the estimation error ŷ_d − x_d of samples near the slice
//! against the true x_d, with M_c − x_d and M_c ± M_r − x_d along the slice.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::style::{err, FONT, INK, REQ_BLUE, SIM_GREY};
use super::PlotError;
use crate::contracts::{Contract, Dataset, DimContract};
use crate::geom::BoxN;

/// Most sample points drawn.
const MAX_POINTS: usize = 3000;
/// Points of the band's curves.
const CURVE: usize = 200;

/// Render the band of the contract's dimension `dim` as an SVG string. The
/// slice runs along the observed variable over the contract's region, every
/// other state at the region's centre; samples are drawn when their other
/// model inputs lie within 10 % of the region's extent of the slice.
pub fn contract_band_svg(
    contract: &Contract,
    data: &Dataset,
    dim: usize,
) -> Result<String, PlotError> {
    let d = contract
        .dims
        .get(dim)
        .ok_or_else(|| PlotError::Draw(format!("no dimension {dim}")))?;
    let region = &contract.region;
    let centre = region.centre();
    let iv = region.get(d.index);
    let (lo, hi) = if iv.width() > 0.0 {
        (iv.lo, iv.hi)
    } else {
        (iv.lo - 1.0, iv.hi + 1.0)
    };
    let pts = slice_samples(d, region, &centre, data);
    let curve = band_curve(d, &centre, lo, hi);
    let (ylo, yhi) = error_range(&curve, &pts);
    let title = format!(
        "contract for {}: joint conformance {:.1} % on {} samples",
        d.var,
        100.0 * contract.training.joint,
        contract.training.samples
    );
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (800, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(err).map_err(PlotError::Draw)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 20.0).into_font().color(&INK))
            .margin(12)
            .x_label_area_size(46)
            .y_label_area_size(78)
            .build_cartesian_2d(lo..hi, ylo..yhi)
            .map_err(err)
            .map_err(PlotError::Draw)?;
        chart
            .configure_mesh()
            .x_desc(format!("true {}", d.var))
            .y_desc(format!("estimate − true {}", d.var))
            .label_style((FONT, 15.0))
            .axis_desc_style((FONT, 17.0))
            .light_line_style(RGBColor(0xee, 0xee, 0xee))
            .draw()
            .map_err(err)
            .map_err(PlotError::Draw)?;
        draw_samples(&mut chart, &pts, (ylo, yhi))?;
        draw_band(&mut chart, &curve)?;
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(0xaa, 0xaa, 0xaa))
            .label_font((FONT, 15.0))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(err)
            .map_err(PlotError::Draw)?;
        root.present().map_err(err).map_err(PlotError::Draw)?;
    }
    Ok(svg)
}

/// The band's chart: the true value against the estimation error.
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A sample near the slice: (true x_d, error ŷ_d − x_d, whether M(x) holds it).
type Sample = (f64, f64, bool);

/// A point of the band's curves along the slice: (x_d, M_c − x_d, its lower and upper edge).
type CurvePoint = (f64, f64, f64, f64);

/// The samples (at most [`MAX_POINTS`]) whose other model inputs lie within
/// 10 % of the region's extent of the slice through `centre`.
fn slice_samples(d: &DimContract, region: &BoxN, centre: &[f64], data: &Dataset) -> Vec<Sample> {
    let others: Vec<usize> = d
        .centre
        .index
        .iter()
        .chain(&d.radius.index)
        .copied()
        .filter(|&i| i != d.index)
        .collect();
    let near = |x: &[f64]| {
        others.iter().all(|&i| {
            let w = region.get(i).width();
            (x[i] - centre[i]).abs() <= 0.1 * w.max(f64::MIN_POSITIVE)
        })
    };
    let ki = data.observed.iter().position(|v| *v == d.var);
    let mut pts = Vec::new();
    if let Some(k) = ki {
        for i in 0..data.len() {
            let x = data.x(i);
            if near(x) {
                pts.push((
                    x[d.index],
                    data.y(i)[k] - x[d.index],
                    d.holds(x, data.y(i)[k]),
                ));
            }
            if pts.len() >= MAX_POINTS {
                break;
            }
        }
    }
    pts
}

/// The centre and the edges of the band at [`CURVE`] points from `lo` to `hi`.
fn band_curve(d: &DimContract, centre: &[f64], lo: f64, hi: f64) -> Vec<CurvePoint> {
    let mut curve = Vec::with_capacity(CURVE);
    let mut x = centre.to_vec();
    for j in 0..CURVE {
        let v = lo + (hi - lo) * j as f64 / (CURVE - 1) as f64;
        x[d.index] = v;
        let c = d.centre.eval(&x) - v;
        let r = d.radius_at(&x);
        curve.push((v, c, c - r, c + r));
    }
    curve
}

/// The vertical range: the band and the bulk of the samples' errors, padded by 8 %.
fn error_range(curve: &[CurvePoint], pts: &[Sample]) -> (f64, f64) {
    let (mut ylo, mut yhi) = curve
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.2), b.max(p.3))
        });
    let mut errs: Vec<f64> = pts.iter().map(|p| p.1).collect();
    errs.sort_by(f64::total_cmp);
    if !errs.is_empty() {
        // Show the bulk of the data (the 1st to 99th percentile), not the far outliers.
        let q = |f: f64| errs[((errs.len() - 1) as f64 * f) as usize];
        ylo = ylo.min(q(0.01));
        yhi = yhi.max(q(0.99));
    }
    if !(ylo.is_finite() && yhi.is_finite()) || ylo >= yhi {
        ylo = -1.0;
        yhi = 1.0;
    }
    let pad = 0.08 * (yhi - ylo);
    (ylo - pad, yhi + pad)
}

/// The samples in view, grey inside M(x) and red outside, with their legend entries.
fn draw_samples(
    chart: &mut Chart,
    pts: &[Sample],
    (ylo, yhi): (f64, f64),
) -> Result<(), PlotError> {
    let inside: Vec<(f64, f64)> = pts
        .iter()
        .filter(|p| p.2 && p.1 >= ylo && p.1 <= yhi)
        .map(|p| (p.0, p.1))
        .collect();
    let outside: Vec<(f64, f64)> = pts
        .iter()
        .filter(|p| !p.2 && p.1 >= ylo && p.1 <= yhi)
        .map(|p| (p.0, p.1))
        .collect();
    chart
        .draw_series(
            inside
                .iter()
                .map(|&p| Circle::new(p, 2, SIM_GREY.mix(0.45).filled())),
        )
        .map_err(err)
        .map_err(PlotError::Draw)?
        .label("samples inside M(x)")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, SIM_GREY.filled()));
    chart
        .draw_series(
            outside
                .iter()
                .map(|&p| Circle::new(p, 2, RGBColor(0xd6, 0x27, 0x28).mix(0.6).filled())),
        )
        .map_err(err)
        .map_err(PlotError::Draw)?
        .label("samples outside")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, RGBColor(0xd6, 0x27, 0x28).filled()));
    Ok(())
}

/// The band M_c ± M_r (filled, with its edges) and the centre M_c, with their legend entries.
fn draw_band(chart: &mut Chart, curve: &[CurvePoint]) -> Result<(), PlotError> {
    let band: Vec<(f64, f64)> = curve
        .iter()
        .map(|p| (p.0, p.3))
        .chain(curve.iter().rev().map(|p| (p.0, p.2)))
        .collect();
    chart
        .draw_series(std::iter::once(Polygon::new(
            band,
            REQ_BLUE.mix(0.15).filled(),
        )))
        .map_err(err)
        .map_err(PlotError::Draw)?
        .label("M_c ± M_r (the contract)")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], REQ_BLUE.mix(0.3).filled()));
    for (k, style) in [
        (2usize, REQ_BLUE.stroke_width(2)),
        (3, REQ_BLUE.stroke_width(2)),
    ] {
        chart
            .draw_series(LineSeries::new(
                curve.iter().map(|p| (p.0, if k == 2 { p.2 } else { p.3 })),
                style,
            ))
            .map_err(err)
            .map_err(PlotError::Draw)?;
    }
    chart
        .draw_series(LineSeries::new(
            curve.iter().map(|p| (p.0, p.1)),
            REQ_BLUE.stroke_width(1),
        ))
        .map_err(err)
        .map_err(PlotError::Draw)?
        .label("M_c")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], REQ_BLUE.stroke_width(1)));
    Ok(())
}
