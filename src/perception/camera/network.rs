//! The keypoint networks (ONNX) and the engines that run them: the built-in
//! one ([`crate::perception::nn`], pure Rust, the default) and ONNX Runtime
//! (feature `onnxruntime`).

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::perception::nn::BuiltinNet;

use super::keypoint::{CROP, DETECTOR_STRIDE, KEYPOINTS, LOCATOR_H, LOCATOR_STRIDE, LOCATOR_W};
pub use super::net::{Net, NetError};

/// The committed locator network (models/runway-locator.onnx).
pub const LOCATOR_ONNX: &[u8] = include_bytes!("../../../models/runway-locator.onnx");
/// The committed keypoint detector (models/runway-keypoints.onnx).
pub const DETECTOR_ONNX: &[u8] = include_bytes!("../../../models/runway-keypoints.onnx");

/// The engine that runs the networks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Engine {
    /// The built-in engine ([`crate::perception::nn`]), pure Rust (always available).
    Builtin,
    /// ONNX Runtime through `ort`, loaded at run time from `ORT_DYLIB_PATH`
    /// (only with the cargo feature `onnxruntime`).
    OnnxRuntime,
}

impl Engine {
    /// Parse an engine name (`builtin`, `onnxruntime`).
    pub fn parse(name: &str) -> Option<Engine> {
        match name {
            "builtin" => Some(Engine::Builtin),
            "onnxruntime" => Some(Engine::OnnxRuntime),
            _ => None,
        }
    }
}

impl fmt::Display for Engine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Engine::Builtin => "builtin",
            Engine::OnnxRuntime => "onnxruntime",
        })
    }
}

/// Where a network comes from: the committed model or a file.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// Bytes compiled into the binary.
    Embedded(&'static [u8]),
    /// An ONNX file.
    File(PathBuf),
}

impl Source {
    fn bytes(&self) -> Result<std::borrow::Cow<'static, [u8]>, NetError> {
        match self {
            Source::Embedded(b) => Ok(std::borrow::Cow::Borrowed(b)),
            Source::File(p) => std::fs::read(p)
                .map(std::borrow::Cow::Owned)
                .map_err(|e| NetError(format!("cannot read {}: {e}", p.display()))),
        }
    }
}

/// Load a network for `engine` with input `shape`.
pub fn load(engine: Engine, src: &Source, shape: [usize; 4]) -> Result<Arc<dyn Net>, NetError> {
    match engine {
        Engine::Builtin => Ok(Arc::new(BuiltinNet::load(&src.bytes()?, shape)?)),
        Engine::OnnxRuntime => load_ort(src, shape),
    }
}

#[cfg(feature = "onnxruntime")]
fn load_ort(src: &Source, shape: [usize; 4]) -> Result<Arc<dyn Net>, NetError> {
    Ok(Arc::new(super::ort_net::OrtNet::load(
        &src.bytes()?,
        shape,
    )?))
}

#[cfg(not(feature = "onnxruntime"))]
fn load_ort(_: &Source, _: [usize; 4]) -> Result<Arc<dyn Net>, NetError> {
    Err(NetError(
        "this build has no ONNX Runtime: rebuild with `--features onnxruntime` (and set ORT_DYLIB_PATH)".into(),
    ))
}

/// The locator's input shape.
pub const LOCATOR_SHAPE: [usize; 4] = [1, 3, LOCATOR_H, LOCATOR_W];
/// The detector's input shape.
pub const DETECTOR_SHAPE: [usize; 4] = [1, 3, CROP, CROP];
/// The locator's heatmap (rows, columns).
pub const LOCATOR_MAP: (usize, usize) = (LOCATOR_H / LOCATOR_STRIDE, LOCATOR_W / LOCATOR_STRIDE);
/// The detector's heatmap side.
pub const DETECTOR_MAP: usize = CROP / DETECTOR_STRIDE;

/// The two networks of the runway pipeline.
#[derive(Clone)]
pub struct KeypointNets {
    /// The engine running them.
    pub engine: Engine,
    /// Runway-centre locator on the shrunken view.
    pub locator: Arc<dyn Net>,
    /// Keypoint detector on the full-resolution crop.
    pub detector: Arc<dyn Net>,
}

impl KeypointNets {
    /// The committed networks (compiled into the binary), or the two files in
    /// `dir` (`runway-locator.onnx`, `runway-keypoints.onnx`), on `engine`.
    pub fn load(engine: Engine, dir: Option<&Path>) -> Result<KeypointNets, NetError> {
        let (l, d) = match dir {
            None => (
                Source::Embedded(LOCATOR_ONNX),
                Source::Embedded(DETECTOR_ONNX),
            ),
            Some(dir) => (
                Source::File(dir.join("runway-locator.onnx")),
                Source::File(dir.join("runway-keypoints.onnx")),
            ),
        };
        Ok(KeypointNets {
            engine,
            locator: load(engine, &l, LOCATOR_SHAPE)?,
            detector: load(engine, &d, DETECTOR_SHAPE)?,
        })
    }

    /// Check output sizes: the locator gives one map, the detector [`KEYPOINTS`].
    pub fn check(&self) -> Result<(), NetError> {
        let l = self
            .locator
            .run(&vec![0.0; LOCATOR_SHAPE.iter().product()])?;
        let d = self
            .detector
            .run(&vec![0.0; DETECTOR_SHAPE.iter().product()])?;
        let want_l = LOCATOR_MAP.0 * LOCATOR_MAP.1;
        let want_d = KEYPOINTS * DETECTOR_MAP * DETECTOR_MAP;
        if l.len() != want_l || d.len() != want_d {
            return Err(NetError(format!(
                "unexpected network outputs: locator {} values (want {want_l}), detector {} (want {want_d})",
                l.len(),
                d.len()
            )));
        }
        Ok(())
    }
}

impl fmt::Debug for KeypointNets {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "KeypointNets({})", self.engine)
    }
}
