//! Intervals and boxes (hyperrectangles) over named dimensions.

mod boxn;
mod interval;
mod pipe;
mod sampling;

pub use boxn::BoxN;
pub use interval::Interval;
pub use pipe::{Obstacle, Pipe};
pub use sampling::{gaussian, halton, mix, rng_for, Rng};

use thiserror::Error;

/// Errors from building or combining intervals and boxes.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum GeomError {
    /// An interval bound is NaN.
    #[error("interval bound is NaN ([{lo}, {hi}])")]
    NanBound {
        /// Lower bound given.
        lo: f64,
        /// Upper bound given.
        hi: f64,
    },
    /// `lo > hi`.
    #[error("lower bound {lo} is greater than upper bound {hi}")]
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
