//! The keypoint networks (ONNX) and the engines that run them: `tract`
//! (pure Rust, the default) and ONNX Runtime (feature `onnxruntime`).

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use tract_onnx::prelude::*;

use super::keypoint::{CROP, DETECTOR_STRIDE, KEYPOINTS, LOCATOR_H, LOCATOR_STRIDE, LOCATOR_W};
pub use super::net::{Net, NetError};

/// The committed locator network (models/runway-locator.onnx).
pub const LOCATOR_ONNX: &[u8] = include_bytes!("../../../models/runway-locator.onnx");
/// The committed keypoint detector (models/runway-keypoints.onnx).
pub const DETECTOR_ONNX: &[u8] = include_bytes!("../../../models/runway-keypoints.onnx");

/// The engine that runs the networks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Engine {
    /// tract-onnx, pure Rust (always available).
    Tract,
    /// ONNX Runtime through `ort`, loaded at run time from `ORT_DYLIB_PATH`
    /// (only with the cargo feature `onnxruntime`).
    OnnxRuntime,
}

impl Engine {
    /// Parse an engine name (`tract`, `onnxruntime`).
    pub fn parse(name: &str) -> Option<Engine> {
        match name {
            "tract" => Some(Engine::Tract),
            "onnxruntime" => Some(Engine::OnnxRuntime),
            _ => None,
        }
    }
}

impl fmt::Display for Engine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Engine::Tract => "tract",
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

/// A network run by tract, optimised for its fixed input shape.
struct TractNet {
    plan: Arc<TypedRunnableModel>,
    shape: [usize; 4],
}

impl TractNet {
    fn load(src: &Source, shape: [usize; 4]) -> Result<TractNet, NetError> {
        let bytes = src.bytes()?;
        let err = |e: TractError| NetError(format!("tract: {e:#}"));
        let plan = tract_onnx::onnx()
            .model_for_read(&mut &bytes[..])
            .map_err(err)?
            .with_input_fact(0, f32::fact(shape).into())
            .map_err(err)?
            .into_optimized()
            .map_err(err)?
            .into_runnable()
            .map_err(err)?;
        Ok(TractNet { plan, shape })
    }
}

impl Net for TractNet {
    fn run(&self, input: &[f32]) -> Result<Vec<f32>, NetError> {
        let err = |e: TractError| NetError(format!("tract: {e:#}"));
        let t = Tensor::from_shape(&self.shape, input).map_err(err)?;
        let out = self.plan.run(tvec!(t.into()));
        clear_upper_vector_state();
        let out = out.map_err(err)?;
        let view = out[0].to_plain_array_view::<f32>().map_err(err)?;
        Ok(view.iter().copied().collect())
    }
}

/// tract's AVX-512 kernels can return with the upper halves of the vector
/// registers dirty; until a `vzeroupper`, every SSE instruction after them
/// pays a transition penalty (measured: the renderer ran 1.8× slower after one
/// network pass). Clear them, as compiled AVX code does on return.
pub(crate) fn clear_upper_vector_state() {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX (checked above), all `zero_upper` needs.
        unsafe { zero_upper() }
    }
}

/// `vzeroupper`, through the intrinsic (the compiler knows what it clobbers).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn zero_upper() {
    std::arch::x86_64::_mm256_zeroupper();
}

/// Load a network for `engine` with input `shape`.
pub fn load(engine: Engine, src: &Source, shape: [usize; 4]) -> Result<Arc<dyn Net>, NetError> {
    match engine {
        Engine::Tract => Ok(Arc::new(TractNet::load(src, shape)?)),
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
