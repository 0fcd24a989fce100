//! MediaPipe's blendshape model (`face_blendshapes.tflite` of the Face
//! Landmarker's task bundle, converted to ONNX: `models/README.md`), fed as
//! MediaPipe feeds it: x, y of 146 of the Face Landmarker's 478 landmarks
//! (irises included) in pixels of the photo. The model normalises their
//! position and scale itself.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use glam::Vec3;

use crate::onnx::{OnnxError, OnnxModel, TensorSpec};
use crate::shape_rec::{FaceFrame, Landmarks, NUM_IRIS_POINTS};

/// The bundled model, relative to the repository.
pub const BLENDSHAPES_FILE: &str = "models/face_blendshapes.onnx";

/// Where this build finds the bundled model.
pub fn default_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(BLENDSHAPES_FILE)
}

/// The model's scores, in its order: `_neutral`, then MediaPipe's 51 ARKit
/// names (ARKit's `tongueOut` is not among them).
pub const BLENDSHAPE_NAMES: [&str; 52] = [
    "_neutral",
    "browDownLeft",
    "browDownRight",
    "browInnerUp",
    "browOuterUpLeft",
    "browOuterUpRight",
    "cheekPuff",
    "cheekSquintLeft",
    "cheekSquintRight",
    "eyeBlinkLeft",
    "eyeBlinkRight",
    "eyeLookDownLeft",
    "eyeLookDownRight",
    "eyeLookInLeft",
    "eyeLookInRight",
    "eyeLookOutLeft",
    "eyeLookOutRight",
    "eyeLookUpLeft",
    "eyeLookUpRight",
    "eyeSquintLeft",
    "eyeSquintRight",
    "eyeWideLeft",
    "eyeWideRight",
    "jawForward",
    "jawLeft",
    "jawOpen",
    "jawRight",
    "mouthClose",
    "mouthDimpleLeft",
    "mouthDimpleRight",
    "mouthFrownLeft",
    "mouthFrownRight",
    "mouthFunnel",
    "mouthLeft",
    "mouthLowerDownLeft",
    "mouthLowerDownRight",
    "mouthPressLeft",
    "mouthPressRight",
    "mouthPucker",
    "mouthRight",
    "mouthRollLower",
    "mouthRollUpper",
    "mouthShrugLower",
    "mouthShrugUpper",
    "mouthSmileLeft",
    "mouthSmileRight",
    "mouthStretchLeft",
    "mouthStretchRight",
    "mouthUpperUpLeft",
    "mouthUpperUpRight",
    "noseSneerLeft",
    "noseSneerRight",
];

/// The Face Landmarker landmarks the model reads, in its order (MediaPipe's
/// `kLandmarksSubsetIdxs`; also in `models/MANIFEST.json`, which the tests
/// hold this to).
pub const LANDMARK_SUBSET: [usize; 146] = [
    0, 1, 4, 5, 6, 7, 8, 10, 13, 14, 17, 21, 33, 37, 39, 40, 46, 52, 53, 54, 55, 58, 61, 63, 65, 66, 67, 70, 78, 80,
    81, 82, 84, 87, 88, 91, 93, 95, 103, 105, 107, 109, 127, 132, 133, 136, 144, 145, 146, 148, 149, 150, 152, 153,
    154, 155, 157, 158, 159, 160, 161, 162, 163, 168, 172, 173, 176, 178, 181, 185, 191, 195, 197, 234, 246, 249, 251,
    263, 267, 269, 270, 276, 282, 283, 284, 285, 288, 291, 293, 295, 296, 297, 300, 308, 310, 311, 312, 314, 317, 318,
    321, 323, 324, 332, 334, 336, 338, 356, 361, 362, 365, 373, 374, 375, 377, 378, 379, 380, 381, 382, 384, 385, 386,
    387, 388, 389, 390, 397, 398, 400, 402, 405, 409, 415, 454, 466, 468, 469, 470, 471, 472, 473, 474, 475, 476, 477,
];

/// The Face Landmarker's landmark count: the 468 mesh vertices, then the
/// irises.
pub const NUM_LANDMARKER_POINTS: usize = 478;

const INPUT: i64 = LANDMARK_SUBSET.len() as i64;

#[derive(Debug, Clone, thiserror::Error)]
pub enum BlendshapeError {
    #[error("the blendshape model reads the Face Landmarker's {NUM_LANDMARKER_POINTS} landmarks, not {0}")]
    Landmarks(usize),
    #[error("the face's landmarks have no irises: the expression is read from the refit's 478 points")]
    NoIrises,
    #[error("landmark {0} is not a finite point")]
    NotFinite(usize),
    #[error(transparent)]
    Model(#[from] OnnxError),
}

/// One face's 52 scores, each in [0, 1], in [`BLENDSHAPE_NAMES`] order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blendshapes(pub [f32; 52]);

impl Blendshapes {
    /// The score of the blendshape `name` (MediaPipe's name), if it is one.
    pub fn get(&self, name: &str) -> Option<f32> {
        BLENDSHAPE_NAMES.iter().position(|&n| n == name).map(|k| self.0[k])
    }

    /// `(name, score)` of every blendshape but `_neutral`.
    pub fn named(&self) -> impl Iterator<Item = (&'static str, f32)> + '_ {
        BLENDSHAPE_NAMES.iter().copied().zip(self.0).skip(1)
    }
}

/// The blendshape model through ONNX Runtime.
pub struct BlendshapeNet {
    model: Mutex<OnnxModel>,
}

impl BlendshapeNet {
    /// Loads and checks the model at `path`: input 1×146×2, output 52. A
    /// missing, corrupt or wrong-shaped file is an error naming it.
    pub fn load(path: &Path) -> Result<Self, OnnxError> {
        let inputs = [TensorSpec {
            name: "serving_default_input_points:0",
            shape: &[1, INPUT, 2],
        }];
        let outputs = [TensorSpec {
            name: "StatefulPartitionedCall:0",
            shape: &[52],
        }];
        Ok(Self {
            model: Mutex::new(OnnxModel::load_file(path, &inputs, &outputs)?),
        })
    }

    /// The scores of a face whose Face Landmarker landmarks are `points:
    /// #478×2` (photo pixels: the 468 mesh vertices, then the 10 iris
    /// points).
    pub fn measure(&self, points: &[[f32; 2]]) -> Result<Blendshapes, BlendshapeError> {
        if points.len() != NUM_LANDMARKER_POINTS {
            return Err(BlendshapeError::Landmarks(points.len()));
        }
        let mut input = Vec::with_capacity(2 * LANDMARK_SUBSET.len());
        for &v in &LANDMARK_SUBSET {
            if !points[v].iter().all(|c| c.is_finite()) {
                return Err(BlendshapeError::NotFinite(v));
            }
            input.extend(points[v]);
        }
        // A poisoned lock only means another caller panicked; the session is intact.
        let mut model = self.model.lock().unwrap_or_else(|e| e.into_inner());
        let out = model.run(&[&input])?.remove(0);
        Ok(Blendshapes(std::array::from_fn(|k| out[k])))
    }

    /// [`BlendshapeNet::measure`] of a face in the canonical frame (`base:
    /// #468×3` and `irises: #10×3`, mm), seen in the photo through `frame`.
    pub fn measure_canonical(
        &self,
        frame: &FaceFrame,
        base: &[Vec3],
        irises: &[Vec3],
    ) -> Result<Blendshapes, BlendshapeError> {
        let points: Vec<[f32; 2]> = base
            .iter()
            .chain(irises)
            .map(|&c| {
                let p = frame.to_photo(c);
                [p.x, p.y]
            })
            .collect();
        self.measure(&points)
    }

    /// [`BlendshapeNet::measure`] of a fit's landmarks; refused for
    /// landmarks without irises (the first pass alone).
    pub fn measure_landmarks(&self, landmarks: &Landmarks) -> Result<Blendshapes, BlendshapeError> {
        if landmarks.irises.len() != NUM_IRIS_POINTS {
            return Err(BlendshapeError::NoIrises);
        }
        let points: Vec<[f32; 2]> = landmarks
            .vtx2xyz
            .iter()
            .chain(&landmarks.irises)
            .map(|p| [p[0], p[1]])
            .collect();
        self.measure(&points)
    }
}
