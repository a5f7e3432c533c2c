//! The ONNX Runtime engine (cargo feature `onnxruntime`): `ort` with the library loaded at run time from `ORT_DYLIB_PATH`.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use ort::environment::Environment;
use ort::session::Session;
use ort::value::TensorRef;

use super::net::{Net, NetError};

/// The network's input and output names.
const INPUT: &str = "image";
const OUTPUT: &str = "heatmaps";

/// What to do when ONNX Runtime cannot be found or loaded.
const HOW_TO: &str = "set ORT_DYLIB_PATH to the libonnxruntime.so shipped in the Python wheel \
     (`pip install onnxruntime`; it is libonnxruntime.so.<version> in the package's capi/ folder)";

/// The process's one ONNX Runtime environment (`ort` allows no second one), made by the first
/// successful [`OrtNet::load`]; after a failure the next load tries again.
static ENVIRONMENT: Mutex<Option<Environment>> = Mutex::new(None);

/// Lock a mutex, taking over its data if a thread panicked while holding it (the data here, an
/// environment handle or idle sessions, are valid whatever the panic).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The ONNX Runtime environment, loading the library from `ORT_DYLIB_PATH` on first use.
fn environment() -> Result<Environment, NetError> {
    let mut slot = lock(&ENVIRONMENT);
    if let Some(env) = slot.as_ref() {
        return Ok(env.clone());
    }
    let path = match std::env::var_os("ORT_DYLIB_PATH") {
        Some(p) if !p.is_empty() => PathBuf::from(p),
        _ => {
            return Err(NetError(format!(
                "ONNX Runtime: ORT_DYLIB_PATH is not set; {HOW_TO}"
            )))
        }
    };
    // A relative path is taken from the working directory when the file is there (`ort` itself
    // would look beside the executable first).
    let path = match std::path::absolute(&path) {
        Ok(abs) if path.is_relative() && abs.is_file() => abs,
        _ => path,
    };
    let env = ort::init_from(&path)
        .map_err(|e| load_error(&path, &e))?
        .with_name("versa")
        .with_telemetry(false)
        .build()
        .map_err(|e| load_error(&path, &e))?;
    *slot = Some(env.clone());
    Ok(env)
}

fn load_error(path: &Path, e: &dyn std::fmt::Display) -> NetError {
    let missing = if path.is_absolute() && !path.exists() {
        " (no such file)"
    } else {
        ""
    };
    NetError(format!(
        "ONNX Runtime: cannot load {}{missing} (from ORT_DYLIB_PATH): {e}; {HOW_TO}",
        path.display()
    ))
}

fn ort_error(what: &str, e: impl std::fmt::Display) -> NetError {
    NetError(format!("ONNX Runtime: {what}: {e}"))
}

/// A session for `model` that runs on the calling thread alone (one intra-op thread, sequential
/// graph execution): callers parallelise across inputs.
fn new_session(env: &Environment, model: &[u8]) -> Result<Session, NetError> {
    let err = |e: ort::Error<_>| ort_error("cannot configure a session", e);
    Session::builder(env)
        .map_err(|e| ort_error("cannot create a session", e))?
        .with_intra_threads(1)
        .map_err(err)?
        .with_inter_threads(1)
        .map_err(err)?
        .with_parallel_execution(false)
        .map_err(err)?
        .commit_from_memory(model)
        .map_err(|e| ort_error("cannot load the network", e))
}

/// Check that `dims` (from the model; negative where dynamic) admits `shape`.
fn admits(dims: &[i64], shape: &[usize]) -> bool {
    dims.len() == shape.len()
        && dims
            .iter()
            .zip(shape)
            .all(|(&d, &s)| d < 0 || d as usize == s)
}

/// A network run by ONNX Runtime on the CPU, with input `image` of a fixed shape and output
/// `heatmaps`.
///
/// `ort` runs a session through `&mut`, so [`Net::run`] takes an idle session from a pool (making
/// one when all are busy) and gives it back afterwards: concurrent calls each get their own
/// session, and the pool grows to the largest number of calls made at once.
pub struct OrtNet {
    env: Environment,
    model: Vec<u8>,
    shape: [usize; 4],
    idle: Mutex<Vec<Session>>,
}

impl OrtNet {
    /// Build a session from ONNX bytes for a network with fixed input shape `shape`
    /// ([1, c, h, w], input named "image", one output "heatmaps").
    ///
    /// Fails, without panicking, when ORT_DYLIB_PATH is unset or the library does not load,
    /// when the bytes are not a valid model, or when its input and output are not as above.
    pub fn load(bytes: &[u8], shape: [usize; 4]) -> Result<OrtNet, NetError> {
        let env = environment()?;
        let session = new_session(&env, bytes)?;
        let input = session
            .inputs()
            .iter()
            .find(|i| i.name() == INPUT)
            .ok_or_else(|| {
                NetError(format!(
                    "ONNX Runtime: the network has no input named `{INPUT}`"
                ))
            })?;
        match input.dtype().tensor_shape() {
            Some(dims) if admits(dims, &shape) => {}
            dims => {
                return Err(NetError(format!(
                    "ONNX Runtime: the network's input `{INPUT}` has shape {:?}, not {shape:?}",
                    dims.map(|d| d.to_vec())
                )))
            }
        }
        if !session.outputs().iter().any(|o| o.name() == OUTPUT) {
            return Err(NetError(format!(
                "ONNX Runtime: the network has no output named `{OUTPUT}`"
            )));
        }
        Ok(OrtNet {
            env,
            model: bytes.to_vec(),
            shape,
            idle: Mutex::new(vec![session]),
        })
    }

    /// Run one input on `session`.
    fn infer(&self, session: &mut Session, input: &[f32]) -> Result<Vec<f32>, NetError> {
        let tensor = TensorRef::from_array_view((self.shape, input))
            .map_err(|e| ort_error("cannot make the input tensor", e))?;
        let outputs = session
            .run(ort::inputs![INPUT => tensor])
            .map_err(|e| ort_error("inference failed", e))?;
        let heatmaps = outputs
            .get(OUTPUT)
            .ok_or_else(|| NetError(format!("ONNX Runtime: no output `{OUTPUT}`")))?;
        let (_, data) = heatmaps
            .try_extract_tensor::<f32>()
            .map_err(|e| ort_error(&format!("output `{OUTPUT}` is not an f32 tensor"), e))?;
        Ok(data.to_vec())
    }
}

impl Net for OrtNet {
    fn run(&self, input: &[f32]) -> Result<Vec<f32>, NetError> {
        let len: usize = self.shape.iter().product();
        if input.len() != len {
            return Err(NetError(format!(
                "ONNX Runtime: the input has {} values, the network takes {:?} = {len}",
                input.len(),
                self.shape
            )));
        }
        let idle = lock(&self.idle).pop();
        let mut session = match idle {
            Some(s) => s,
            None => new_session(&self.env, &self.model)?,
        };
        let out = self.infer(&mut session, input);
        lock(&self.idle).push(session);
        out
    }
}
