//! The built-in network engine: ONNX models made of the operators the
//! committed keypoint networks use (`Conv`, `Relu`, nearest `Resize`,
//! channel `Concat`, `Identity`), decoded and run in pure Rust. A
//! convolution is im2col and one `matrixmultiply::sgemm`. Any other operator
//! or attribute is a clear error at load time, naming the node; such a model
//! runs on ONNX Runtime (cargo feature `onnxruntime`).

mod conv;
pub mod onnx;
mod plan;
mod proto;

pub use onnx::{Attribute, Model, Node, Tensor};
pub use plan::Plan;

/// The shape `[channels, height, width]` of one image's tensor (batch 1).
pub(crate) type Chw = [usize; 3];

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

/// A network on the built-in engine, compiled for one input shape.
#[derive(Clone, Debug)]
pub struct BuiltinNet {
    plan: Plan,
}

impl BuiltinNet {
    /// Decode the ONNX `bytes` and compile them for inputs of `shape` (`[1, c, h, w]`).
    pub fn load(bytes: &[u8], shape: [usize; 4]) -> Result<BuiltinNet, NetError> {
        let model = Model::decode(bytes)?;
        Ok(BuiltinNet {
            plan: Plan::compile(&model, shape)?,
        })
    }
}

impl Net for BuiltinNet {
    fn run(&self, input: &[f32]) -> Result<Vec<f32>, NetError> {
        self.plan.run(input)
    }
}

#[cfg(test)]
mod tests;
