//! caricNet through ONNX Runtime: the flattened maps of one view → a λ map.
//! Made by `models/caricnet/train.py`; one network for both views, the view
//! given as an input (`models/caricnet/REPORT.md`).

use std::path::{Path, PathBuf};

use crate::onnx::{OnnxError, OnnxModel, TensorSpec};
use crate::sketch::View;

use super::MAP_SIZE;

/// The bundled model, relative to the repository.
pub const CARICNET_FILE: &str = "models/caricnet/caricnet.onnx";

/// Where this build finds the bundled model.
pub fn default_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(CARICNET_FILE)
}

const M: i64 = MAP_SIZE as i64;

/// How the face enters the network: caricNet's L_d, L_m, or the vertex
/// positions of the caricNet-Vertex ablation (`models/caricnet/REPORT.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaceEncoding {
    Laplacian,
    Position,
}

/// The face's maps, pixel-major as [`super::Flattener`] makes them.
#[derive(Debug, Clone, Copy)]
pub enum FaceMaps<'a> {
    Laplacian { ld: &'a [[f32; 3]], lm: &'a [[f32; 1]] },
    Position(&'a [[f32; 3]]),
}

pub struct CaricNet {
    model: OnnxModel,
    encoding: FaceEncoding,
}

impl CaricNet {
    /// Loads and checks the product's model at `path`: inputs `sd` 1×2×64×64,
    /// `sm` 1×1×64×64, `ld` 1×3×64×64, `lm` 1×1×64×64, `view` 1×1 (0 front,
    /// 1 side); output `lambda` 1×1×64×64. A missing, corrupt or wrong-shaped
    /// file is an error naming it.
    pub fn load(path: &Path) -> Result<Self, OnnxError> {
        Self::load_encoding(path, FaceEncoding::Laplacian)
    }

    /// [`CaricNet::load`] of a model taking the face as `encoding` (for
    /// `Position`: `pos` 1×3×64×64 in place of `ld`, `lm`).
    pub fn load_encoding(path: &Path, encoding: FaceEncoding) -> Result<Self, OnnxError> {
        let face: &[TensorSpec] = match encoding {
            FaceEncoding::Laplacian => &[
                TensorSpec {
                    name: "ld",
                    shape: &[1, 3, M, M],
                },
                TensorSpec {
                    name: "lm",
                    shape: &[1, 1, M, M],
                },
            ],
            FaceEncoding::Position => &[TensorSpec {
                name: "pos",
                shape: &[1, 3, M, M],
            }],
        };
        let mut inputs = vec![
            TensorSpec {
                name: "sd",
                shape: &[1, 2, M, M],
            },
            TensorSpec {
                name: "sm",
                shape: &[1, 1, M, M],
            },
        ];
        inputs.extend_from_slice(face);
        inputs.push(TensorSpec {
            name: "view",
            shape: &[1, 1],
        });
        let outputs = [TensorSpec {
            name: "lambda",
            shape: &[1, 1, M, M],
        }];
        Ok(Self {
            model: OnnxModel::load_file(path, &inputs, &outputs)?,
            encoding,
        })
    }

    pub fn encoding(&self) -> FaceEncoding {
        self.encoding
    }

    /// The λ map (`#64²`, row-major) for one view's maps (pixel-major, as
    /// [`super::Flattener`] makes them); `face` must be of the model's encoding.
    pub fn predict(
        &mut self,
        sd: &[[f32; 2]],
        sm: &[[f32; 1]],
        face: FaceMaps,
        view: View,
    ) -> Result<Vec<[f32; 1]>, OnnxError> {
        let v = [match view {
            View::Front => 0.0,
            View::Side => 1.0,
        }];
        let mut inputs = vec![channels_first(sd), channels_first(sm)];
        match (face, self.encoding) {
            (FaceMaps::Laplacian { ld, lm }, FaceEncoding::Laplacian) => {
                inputs.extend([channels_first(ld), channels_first(lm)])
            }
            (FaceMaps::Position(pos), FaceEncoding::Position) => inputs.push(channels_first(pos)),
            _ => {
                return Err(OnnxError::Model {
                    model: "caricNet".into(),
                    msg: format!("given face maps of another kind than its {:?} encoding", self.encoding),
                });
            }
        }
        let mut feed: Vec<&[f32]> = inputs.iter().map(Vec::as_slice).collect();
        feed.push(&v);
        let out = self.model.run(&feed)?;
        Ok(out[0].iter().map(|&x| [x]).collect())
    }
}

/// `#P×C` pixel-major → `C×#P` channel-major.
fn channels_first<const C: usize>(map: &[[f32; C]]) -> Vec<f32> {
    (0..C).flat_map(|c| map.iter().map(move |p| p[c])).collect()
}
