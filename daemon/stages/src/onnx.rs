//! ONNX models through ONNX Runtime, loaded once per process and checked
//! against the shapes the code expects, so a wrong file fails at start-up
//! with its name rather than mid-session.

use std::path::PathBuf;
use std::sync::OnceLock;

use ort::environment::{Environment, GlobalThreadPoolOptions};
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
    std::env::var_os("ORT_DYLIB_PATH")
        .map(PathBuf::from)
        .or_else(|| option_env!("CARIC_ORT_DYLIB").map(PathBuf::from))
}

/// Threads each inference uses (the caller's own plus pool workers):
/// `CARIC_ORT_THREADS`, else one. On the two-core machines here, two threads
/// were faster only while the other core was idle and 1.7× slower whenever it
/// was not (BENCHMARKS.md); one thread per inference also lets concurrent
/// sessions run side by side.
pub fn pool_threads() -> usize {
    std::env::var("CARIC_ORT_THREADS")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or(1)
}

/// The process's ONNX Runtime environment, loaded on first use; later calls
/// return the first result. Every session shares its one thread pool: with a
/// pool per session, one model's idle workers spinning starved the next
/// model's on two cores (shapeRec 8.7 ms instead of about 4.5, BENCHMARKS.md).
pub fn environment() -> Result<&'static Environment, OnnxError> {
    static ENV: OnceLock<Result<Environment, OnnxError>> = OnceLock::new();
    ENV.get_or_init(|| {
        let path = runtime_path().ok_or_else(|| OnnxError::RuntimeMissing("(no path configured)".into()))?;
        let shown = path.display().to_string();
        if !path.is_file() {
            return Err(OnnxError::RuntimeMissing(shown));
        }
        let fail = |e: String| OnnxError::RuntimeInit {
            path: shown.clone(),
            msg: e,
        };
        // Loading the library must come before any other call into ort.
        let builder = ort::init_from(&path).map_err(|e| fail(e.to_string()))?;
        let pool = GlobalThreadPoolOptions::default()
            .with_intra_threads(pool_threads())
            .and_then(|p| p.with_inter_threads(1))
            .and_then(|p| p.with_flush_to_zero())
            .map_err(|e| fail(e.to_string()))?;
        builder
            .with_name("caricshop")
            .with_global_thread_pool(pool)
            .build()
            .map_err(|e| fail(e.to_string()))
    })
    .as_ref()
    .map_err(Clone::clone)
}

/// The name and shape of one tensor a model must have; −1 is a free dimension
/// (the model's own is symbolic), sized by each run's input.
#[derive(Debug, Clone, Copy)]
pub struct TensorSpec {
    pub name: &'static str,
    pub shape: &'static [i64],
}

/// A float32 model with checked inputs and outputs.
pub struct OnnxModel {
    name: String,
    session: Session,
    inputs: Vec<TensorSpec>,
    outputs: Vec<TensorSpec>,
}

impl OnnxModel {
    /// Reads the model file at `path` and loads it (errors name the file).
    pub fn load_file(path: &std::path::Path, inputs: &[TensorSpec], outputs: &[TensorSpec]) -> Result<Self, OnnxError> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| OnnxError::Model {
            model: name.clone(),
            msg: format!("cannot read: {e}"),
        })?;
        Self::load(&name, &bytes, inputs, outputs)
    }

    /// Builds a session from the model bytes and checks its signature.
    pub fn load(name: &str, bytes: &[u8], inputs: &[TensorSpec], outputs: &[TensorSpec]) -> Result<Self, OnnxError> {
        let env = environment()?;
        let err = |msg: String| OnnxError::Model {
            model: name.to_string(),
            msg,
        };
        let cannot = |e: String| err(format!("cannot load: {e}"));
        let mut builder = Session::builder(env).map_err(|e| cannot(e.to_string()))?;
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
                    ValueType::Tensor {
                        ty: ort::value::TensorElementType::Float32,
                        shape,
                        ..
                    } if shape.iter().copied().eq(spec.shape.iter().copied()) => {}
                    other => {
                        return Err(err(format!(
                            "{kind} {:?} is {other:?}, expected float32 {:?}",
                            spec.name, spec.shape
                        )));
                    }
                }
            }
            Ok(())
        };
        check("input", session.inputs(), inputs)?;
        check("output", session.outputs(), outputs)?;
        Ok(Self {
            name: name.to_string(),
            session,
            inputs: inputs.to_vec(),
            outputs: outputs.to_vec(),
        })
    }

    /// Runs the model on `inputs` (each row-major in its spec's shape, in the
    /// order the inputs were specified) and returns each output, in the order
    /// the outputs were specified. Every input's shape must be fixed.
    pub fn run(&mut self, inputs: &[&[f32]]) -> Result<Vec<Vec<f32>>, OnnxError> {
        if let Some(free) = self.inputs.iter().find(|s| s.shape.iter().any(|&d| d < 0)) {
            let msg = format!(
                "input {} has free dimensions {:?}: give its shape (run_shaped)",
                free.name, free.shape
            );
            return Err(OnnxError::Model {
                model: self.name.clone(),
                msg,
            });
        }
        let shapes: Vec<Vec<usize>> = self
            .inputs
            .iter()
            .map(|s| s.shape.iter().map(|&d| d as usize).collect())
            .collect();
        let shaped: Vec<(&[usize], &[f32])> = shapes.iter().map(Vec::as_slice).zip(inputs.iter().copied()).collect();
        self.run_shaped(&shaped)
    }

    /// [`OnnxModel::run`] with each input's shape given, which must agree with
    /// its spec wherever the spec's dimension is fixed.
    pub fn run_shaped(&mut self, inputs: &[(&[usize], &[f32])]) -> Result<Vec<Vec<f32>>, OnnxError> {
        let model = self.name.clone();
        let err = |msg: String| OnnxError::Model {
            model: model.clone(),
            msg,
        };
        if inputs.len() != self.inputs.len() {
            return Err(err(format!(
                "given {} inputs, expects {}",
                inputs.len(),
                self.inputs.len()
            )));
        }
        let mut feed: Vec<(std::borrow::Cow<'_, str>, ort::session::SessionInputValue<'_>)> =
            Vec::with_capacity(inputs.len());
        for (spec, &(shape, data)) in self.inputs.iter().zip(inputs) {
            let fits =
                shape.len() == spec.shape.len() && shape.iter().zip(spec.shape).all(|(&n, &d)| d < 0 || n as i64 == d);
            if !fits {
                return Err(err(format!(
                    "input {} given shape {shape:?}, expects {:?}",
                    spec.name, spec.shape
                )));
            }
            let tensor = TensorRef::from_array_view((shape.to_vec(), data))
                .map_err(|e| err(format!("bad input {}: {e}", spec.name)))?;
            feed.push((spec.name.into(), tensor.into()));
        }
        let outs = self
            .session
            .run(feed)
            .map_err(|e| err(format!("inference failed: {e}")))?;
        self.outputs
            .iter()
            .map(|spec| {
                let (_, data) = outs[spec.name]
                    .try_extract_tensor::<f32>()
                    .map_err(|e| err(format!("output {}: {e}", spec.name)))?;
                Ok(data.to_vec())
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DETECTOR: &[u8] = include_bytes!("../../../models/face_detection_short_range.onnx");
    const INPUT: TensorSpec = TensorSpec {
        name: "input",
        shape: &[1, -1, -1, 3],
    };

    fn message(r: Result<OnnxModel, OnnxError>) -> String {
        match r {
            Ok(_) => panic!("loaded"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn a_model_that_is_not_what_the_code_expects_fails_with_its_name() {
        let outputs = [
            TensorSpec {
                name: "regressors",
                shape: &[1, -1, 16],
            },
            TensorSpec {
                name: "classificators",
                shape: &[1, -1, 1],
            },
        ];
        assert!(OnnxModel::load("detector", DETECTOR, &[INPUT], &outputs).is_ok());
        // A free dimension is not a fixed one.
        let fixed = TensorSpec {
            name: "input",
            shape: &[1, 128, 128, 3],
        };
        assert!(message(OnnxModel::load("models/x.onnx", DETECTOR, &[fixed], &outputs)).contains("[1, 128, 128, 3]"));
        let corrupt = message(OnnxModel::load("models/x.onnx", &DETECTOR[..1000], &[INPUT], &outputs));
        assert!(corrupt.starts_with("model models/x.onnx: cannot load"), "{corrupt}");
        let wrong_input = TensorSpec {
            name: "input",
            shape: &[1, 3, 128, 128],
        };
        let shape = message(OnnxModel::load("models/x.onnx", DETECTOR, &[wrong_input], &outputs));
        assert!(
            shape.contains("models/x.onnx") && shape.contains("[1, 3, 128, 128]"),
            "{shape}"
        );
        let missing = message(OnnxModel::load(
            "models/x.onnx",
            DETECTOR,
            &[INPUT],
            &[
                outputs[0],
                TensorSpec {
                    name: "scores",
                    shape: &[1, 896, 1],
                },
            ],
        ));
        let absent = message(OnnxModel::load_file(
            std::path::Path::new("models/none.onnx"),
            &[INPUT],
            &outputs,
        ));
        assert!(absent.starts_with("model models/none.onnx: cannot read"), "{absent}");
        assert!(missing.contains("no output named \"scores\""), "{missing}");
    }

    #[test]
    fn a_free_dimension_takes_each_runs_size_and_a_fixed_one_is_checked() {
        let outputs = [
            TensorSpec {
                name: "regressors",
                shape: &[1, -1, 16],
            },
            TensorSpec {
                name: "classificators",
                shape: &[1, -1, 1],
            },
        ];
        let mut m = OnnxModel::load("detector", DETECTOR, &[INPUT], &outputs).unwrap();
        let input = vec![0.0f32; 32 * 48 * 3];
        let out = m.run_shaped(&[(&[1, 32, 48, 3], &input)]).unwrap();
        assert_eq!(out[1].len(), 4 * 6 * 2 + 2 * 3 * 6);
        let wrong = m.run_shaped(&[(&[2, 32, 48, 3], &input)]).err().unwrap().to_string();
        assert!(wrong.contains("[2, 32, 48, 3]"), "{wrong}");
    }
}
