//! One network behind an engine: the trait the engines implement (defined with the built-in engine).

pub use crate::perception::nn::{Net, NetError};
