//! One network behind an engine: the trait the engines implement.

/// Why a network could not be loaded or run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct NetError(pub String);

/// One network with a fixed input shape `[1, c, h, w]`: maps an input tensor
/// (row-major, f32) to its output tensor.
pub trait Net: Send + Sync {
    /// Run on one input of the network's input shape.
    fn run(&self, input: &[f32]) -> Result<Vec<f32>, NetError>;
}
