//! The look every figure shares: colours, the font and the legend's size,
//! the figure being drawn, and the drawing error type.

use plotters::prelude::*;

use super::data::Scene;
use super::Axis;

/// Tube colours per mode (tab10 without its blue and red, which mean
/// "requirement" and "violation" here).
pub(crate) const PALETTE: [RGBColor; 8] = [
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0x8c, 0x56, 0x4b),
    RGBColor(0xe3, 0x77, 0xc2),
    RGBColor(0x17, 0xbe, 0xcf),
    RGBColor(0xbc, 0xbd, 0x22),
    RGBColor(0x7f, 0x7f, 0x7f),
];
pub(crate) const REQ_BLUE: RGBColor = RGBColor(0x1f, 0x77, 0xb4);
pub(crate) const VIOLET_RED: RGBColor = RGBColor(0xd6, 0x27, 0x28);
pub(crate) const SIM_GREY: RGBColor = RGBColor(0x40, 0x40, 0x40);
pub(crate) const INK: RGBColor = RGBColor(0x20, 0x20, 0x20);

/// The figures' font family.
pub(crate) const FONT: &str = "sans-serif";
/// Legend text size in plotters units.
pub(crate) const LEGEND_SIZE: f64 = 16.5;

/// A drawing error, in words.
pub(crate) type Err = String;

/// A plotters error as an [`Err`].
pub(crate) fn err<E: std::fmt::Debug>(e: E) -> Err {
    format!("{e:?}")
}

/// A figure ready to draw.
pub(crate) struct Figure<'a> {
    pub(crate) scene: &'a Scene,
    pub(crate) x: &'a Axis,
    pub(crate) y: &'a Axis,
    pub(crate) title: &'a str,
    pub(crate) width: u32,
    pub(crate) height: u32,
}

/// The colour of the `k`-th tube (mode).
pub(crate) fn tube_colour(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

/// The width of `text` at `size` in the figure's font (px).
pub(crate) fn text_width(text: &str, size: f64) -> u32 {
    (FONT, size)
        .into_font()
        .box_size(text)
        .map_or(0, |(w, _)| w)
}
