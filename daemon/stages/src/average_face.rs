//! The average face, the mean of the fitted faces (neutral: their
//! expressions taken off) and their mirror images in the canonical frame
//! ([`crate::shape_rec::frame`]: millimetres, 63 mm between the eye
//! centres): `models/average_face.json`, made by
//! `caric-datagen average-face` from the photos at hand. caricNet's sketch
//! inputs are displacements from its curves; "auto" exaggerates a face's
//! difference from it.

use serde::{Deserialize, Serialize};

use crate::face_topology::{FaceTopology, NUM_BASE_VERTICES};

pub const FORMAT: &str = "caricshop.average-face/1";

/// The file's contents.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AverageFaceFile {
    pub format: String,
    pub about: String,
    /// Faces in the mean, mirror images included.
    pub faces_averaged: usize,
    pub sources: Vec<AverageFaceSource>,
    /// `#468×3`, canonical mm.
    pub vertices: Vec<[f32; 3]>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AverageFaceSource {
    pub file: String,
    pub sha256: String,
    pub faces: usize,
}

/// The average face on the base and the refined mesh, canonical mm.
#[derive(Debug, Clone)]
pub struct AverageFace {
    /// `#468×3`.
    pub base: Vec<[f32; 3]>,
    /// `#V'×3`, the base subdivided like every fitted face.
    pub refined: Vec<[f32; 3]>,
}

impl AverageFace {
    /// The average face bundled with this build.
    pub fn bundled(topology: &FaceTopology) -> Result<Self, String> {
        Self::from_json(include_str!("../../../models/average_face.json"), topology)
    }

    pub fn from_json(text: &str, topology: &FaceTopology) -> Result<Self, String> {
        let file: AverageFaceFile = serde_json::from_str(text).map_err(|e| format!("models/average_face.json: {e}"))?;
        if file.format != FORMAT || file.vertices.len() != NUM_BASE_VERTICES {
            return Err(format!(
                "models/average_face.json: expected {FORMAT} with {NUM_BASE_VERTICES} vertices"
            ));
        }
        let refined = topology.subdivision.smooth.apply(&file.vertices);
        Ok(Self {
            base: file.vertices,
            refined,
        })
    }
}
