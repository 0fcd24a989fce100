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

pub struct CaricNet {
    model: OnnxModel,
}

impl CaricNet {
    /// Loads and checks the model at `path`: inputs `sd` 1×2×64×64, `sm`
    /// 1×1×64×64, `ld` 1×3×64×64, `lm` 1×1×64×64, `view` 1×1 (0 front, 1
    /// side); output `lambda` 1×1×64×64. A missing, corrupt or wrong-shaped
    /// file is an error naming it.
    pub fn load(path: &Path) -> Result<Self, OnnxError> {
        let inputs = [
            TensorSpec { name: "sd", shape: &[1, 2, M, M] },
            TensorSpec { name: "sm", shape: &[1, 1, M, M] },
            TensorSpec { name: "ld", shape: &[1, 3, M, M] },
            TensorSpec { name: "lm", shape: &[1, 1, M, M] },
            TensorSpec { name: "view", shape: &[1, 1] },
        ];
        let outputs = [TensorSpec { name: "lambda", shape: &[1, 1, M, M] }];
        Ok(Self { model: OnnxModel::load_file(path, &inputs, &outputs)? })
    }

    /// The λ map (`#64²`, row-major) for one view's maps (pixel-major, as
    /// [`super::Flattener`] makes them).
    pub fn predict(
        &mut self,
        sd: &[[f32; 2]],
        sm: &[[f32; 1]],
        ld: &[[f32; 3]],
        lm: &[[f32; 1]],
        view: View,
    ) -> Result<Vec<[f32; 1]>, OnnxError> {
        let v = [match view {
            View::Front => 0.0,
            View::Side => 1.0,
        }];
        let (sd, sm, ld, lm) = (channels_first(sd), channels_first(sm), channels_first(ld), channels_first(lm));
        let out = self.model.run(&[&sd, &sm, &ld, &lm, &v])?;
        Ok(out[0].iter().map(|&x| [x]).collect())
    }
}

/// `#P×C` pixel-major → `C×#P` channel-major.
fn channels_first<const C: usize>(map: &[[f32; C]]) -> Vec<f32> {
    (0..C).flat_map(|c| map.iter().map(move |p| p[c])).collect()
}
