//! Intervals and boxes (hyperrectangles) over named dimensions.

mod boxn;
mod interval;
mod pipe;
mod sampling;
mod truth;

pub use boxn::BoxN;
pub use interval::Interval;
pub use pipe::{Obstacle, Pipe};
pub use sampling::{gaussian, halton, mix, rng_for, Rng};
pub use truth::Truth;

use thiserror::Error;

/// A number for a message: plain below a million (`0.01`, `1500`), in
/// exponent form above (`1e9`, `1.8446744073709552e19`), never 309 digits.
pub fn num<T: std::borrow::Borrow<f64>>(x: T) -> String {
    let x = *x.borrow();
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-5..1e6).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A byte count for a message: `512 bytes`, `8 MB`, `2.4 PB`.
pub fn bytes_text(b: f64) -> String {
    const UNITS: [(&str, f64); 6] = [
        ("EB", 1e18),
        ("PB", 1e15),
        ("TB", 1e12),
        ("GB", 1e9),
        ("MB", 1e6),
        ("kB", 1e3),
    ];
    if !b.is_finite() || b >= 1e21 {
        return format!("{} bytes", num(b));
    }
    for (u, s) in UNITS {
        if b >= s {
            let v = b / s;
            return if v >= 10.0 {
                format!("{v:.0} {u}")
            } else {
                format!("{v:.1} {u}").replace(".0 ", " ")
            };
        }
    }
    format!("{b:.0} bytes")
}

/// Errors from building or combining intervals and boxes.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum GeomError {
    /// An interval bound is NaN.
    #[error("interval bound is NaN ([{}, {}])", num(.lo), num(.hi))]
    NanBound {
        /// Lower bound given.
        lo: f64,
        /// Upper bound given.
        hi: f64,
    },
    /// Finite bounds whose width `hi - lo` overflows, or infinite bounds, where a finite box is needed.
    #[error("[{}, {}] is too wide: its width overflows (the bounds and their difference must be finite)", num(.lo), num(.hi))]
    Unbounded {
        /// Lower bound given.
        lo: f64,
        /// Upper bound given.
        hi: f64,
    },
    /// `lo > hi`.
    #[error("lower bound {} is greater than upper bound {}", num(.lo), num(.hi))]
    Inverted {
        /// Lower bound given.
        lo: f64,
        /// Upper bound given.
        hi: f64,
    },
    /// Two boxes over different dimensions were combined.
    #[error("boxes have different dimensions ({left:?} vs {right:?})")]
    DimensionMismatch {
        /// Dimensions of the left operand.
        left: Vec<String>,
        /// Dimensions of the right operand.
        right: Vec<String>,
    },
    /// A dimension name is not in the box.
    #[error("unknown dimension '{0}'")]
    UnknownDimension(String),
    /// A dimension name appears twice.
    #[error("duplicate dimension '{0}'")]
    DuplicateDimension(String),
    /// A box was given a dimension count that does not match its names.
    #[error("expected {expected} intervals, got {got}")]
    WrongLength {
        /// Number of names.
        expected: usize,
        /// Number of intervals.
        got: usize,
    },
}
