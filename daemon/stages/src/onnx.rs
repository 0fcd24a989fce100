//! ONNX models through ONNX Runtime, loaded once per process and checked
//! against the shapes the code expects, so a wrong file fails at start-up
//! with its name rather than mid-session.

use std::path::PathBuf;
use std::sync::OnceLock;

use ort::environment::Environment;
use ort::session::Session;
use ort::value::{TensorRef, ValueType};

#[derive(Debug, Clone, thiserror::Error)]
pub enum OnnxError {
    #[error("ONNX Runtime library not found at {0} (run models/install-onnxruntime.sh, or set ORT_DYLIB_PATH)")]
    RuntimeMissing(String),
    #[error("cannot start ONNX Runtime from {path}: {msg}")]
    RuntimeInit { path: String, msg: String },
    #[error("model {model}: {msg}")]
    Model { model: String, msg: String },
}

/// Where the ONNX Runtime library is: `ORT_DYLIB_PATH` if set, else the path
/// baked in at build time by `.cargo/config.toml` (the repo's `.ort/`).
pub fn runtime_path() -> Option<PathBuf> {
    std::env::var_os("ORT_DYLIB_PATH").map(PathBuf::from).or_else(|| option_env!("CARIC_ORT_DYLIB").map(PathBuf::from))
}

/// The process's ONNX Runtime environment, loaded on first use; later calls
/// return the first result.
pub fn environment() -> Result<&'static Environment, OnnxError> {
    static ENV: OnceLock<Result<Environment, OnnxError>> = OnceLock::new();
    ENV.get_or_init(|| {
        let path = runtime_path().ok_or_else(|| OnnxError::RuntimeMissing("(no path configured)".into()))?;
        let shown = path.display().to_string();
        if !path.is_file() {
            return Err(OnnxError::RuntimeMissing(shown));
        }
        let builder = ort::init_from(&path).map_err(|e| OnnxError::RuntimeInit { path: shown.clone(), msg: e.to_string() })?;
        builder.with_name("caricshop").build().map_err(|e| OnnxError::RuntimeInit { path: shown, msg: e.to_string() })
    })
    .as_ref()
    .map_err(Clone::clone)
}

/// The name and shape of one tensor a model must have.
#[derive(Debug, Clone, Copy)]
pub struct TensorSpec {
    pub name: &'static str,
    pub shape: &'static [i64],
}

/// A float32 model with one input and fixed, checked outputs.
pub struct OnnxModel {
    name: String,
    session: Session,
    input: TensorSpec,
    outputs: Vec<TensorSpec>,
}

impl OnnxModel {
    /// Builds a session from the model bytes and checks its signature.
    pub fn load(
        name: &str,
        bytes: &[u8],
        input: TensorSpec,
        outputs: &[TensorSpec],
        threads: usize,
    ) -> Result<Self, OnnxError> {
        let env = environment()?;
        let err = |msg: String| OnnxError::Model { model: name.to_string(), msg };
        let cannot = |e: String| err(format!("cannot load: {e}"));
        let mut builder = Session::builder(env)
            .map_err(|e| cannot(e.to_string()))?
            .with_intra_threads(threads.max(1))
            .map_err(|e| cannot(e.to_string()))?;
        let session = builder.commit_from_memory(bytes).map_err(|e| cannot(e.to_string()))?;
        let check = |kind: &str, found: &[ort::value::Outlet], want: &[TensorSpec]| -> Result<(), OnnxError> {
            if found.len() != want.len() {
                return Err(err(format!("has {} {kind}s, expected {}", found.len(), want.len())));
            }
            for spec in want {
                let outlet = found
                    .iter()
                    .find(|o| o.name() == spec.name)
                    .ok_or_else(|| err(format!("has no {kind} named {:?}", spec.name)))?;
                match outlet.dtype() {
                    ValueType::Tensor { ty: ort::value::TensorElementType::Float32, shape, .. }
                        if shape.iter().copied().eq(spec.shape.iter().copied()) => {}
                    other => return Err(err(format!("{kind} {:?} is {other:?}, expected float32 {:?}", spec.name, spec.shape))),
                }
            }
            Ok(())
        };
        check("input", session.inputs(), std::slice::from_ref(&input))?;
        check("output", session.outputs(), outputs)?;
        Ok(Self { name: name.to_string(), session, input, outputs: outputs.to_vec() })
    }

    /// Runs the model on `input` (row-major, the input spec's shape) and
    /// returns each output, in the order the outputs were specified.
    pub fn run(&mut self, input: &[f32]) -> Result<Vec<Vec<f32>>, OnnxError> {
        let model = self.name.clone();
        let err = |msg: String| OnnxError::Model { model: model.clone(), msg };
        let shape: Vec<usize> = self.input.shape.iter().map(|&d| d as usize).collect();
        let tensor = TensorRef::from_array_view((shape, input)).map_err(|e| err(format!("bad input: {e}")))?;
        let outs = self.session.run(ort::inputs![self.input.name => tensor]).map_err(|e| err(format!("inference failed: {e}")))?;
        self.outputs
            .iter()
            .map(|spec| {
                let (_, data) = outs[spec.name].try_extract_tensor::<f32>().map_err(|e| err(format!("output {}: {e}", spec.name)))?;
                Ok(data.to_vec())
            })
            .collect()
    }
}
