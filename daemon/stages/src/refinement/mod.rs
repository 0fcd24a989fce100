//! Refinement (§6.2): edits on the synthesized photo that the face mesh
//! cannot drive: filling an opened mouth from a template
//! ([`mouth_fill`]), and deforming an ear by re-drawing its outline
//! ([`ear_edit`]).

pub mod ear;
pub mod mouth;

pub use ear::{check_outlines, ear_edit};
pub use mouth::{MIN_OPENING_PX, MouthTemplate, mouth_fill};

use std::sync::Arc;

use caric_imaging::Plane;

use crate::face_topology::{CurveName, FaceTopology};
use crate::warping_3d::WarpError;

/// The refinements asked for, applied to I_c in this order: the mouth
/// filled from a template, then an ear deformed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Refinement {
    /// Shared: a template is read-only, and a session's refinement is
    /// copied (kept to be put back if its edits are refused).
    pub mouth: Option<Arc<MouthTemplate>>,
    pub ear: Option<EarOutlines>,
}

/// An ear as traced on the photo and as redrawn, both `#P×2` photo pixels.
pub use caric_session::EarOutlines;

impl Refinement {
    pub fn is_empty(&self) -> bool {
        self.mouth.is_none() && self.ear.is_none()
    }

    /// `image` (I_c, the photo's size) refined; `mc: #V×3` is M_c in its
    /// pixels, whose inner-lip loop the mouth template fills.
    pub fn apply(
        &self,
        image: &Plane<[f32; 3]>,
        topology: &FaceTopology,
        mc: &[[f32; 3]],
    ) -> Result<Plane<[f32; 3]>, RefinementError> {
        let mut out = image.clone();
        if let Some(t) = &self.mouth {
            let inner_lips: Vec<[f32; 2]> = topology
                .refined
                .curve(CurveName::LipsInner)
                .vertices
                .iter()
                .map(|&v| [mc[v][0], mc[v][1]])
                .collect();
            out = mouth_fill(&out, &inner_lips, t)?;
        }
        if let Some(e) = &self.ear {
            out = ear_edit(&out, &e.traced, &e.redrawn)?;
        }
        Ok(out)
    }
}

/// Why a refinement could not be applied.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RefinementError {
    #[error("{what} has {got} points; at least {min} are needed")]
    TooFewPoints { what: &'static str, got: usize, min: usize },
    #[error("{what} point {k} is not finite")]
    NonFinite { what: &'static str, k: usize },
    #[error("{what} point {k} lies outside the {width}×{height} image")]
    OutsideImage {
        what: &'static str,
        k: usize,
        width: usize,
        height: usize,
    },
    #[error("{what} has zero length")]
    ZeroLength { what: &'static str },
    #[error("{what} has {got} points, but {expected} are needed (one per point of the template's contour)")]
    Length {
        what: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("mouth template {id}: {reason}")]
    BadTemplate { id: String, reason: String },
    #[error(transparent)]
    Warp(#[from] WarpError),
}

/// `points: #P×2` checked to have at least `min` points, all finite.
fn check_points(what: &'static str, points: &[[f32; 2]], min: usize) -> Result<(), RefinementError> {
    if points.len() < min {
        return Err(RefinementError::TooFewPoints {
            what,
            got: points.len(),
            min,
        });
    }
    match points.iter().position(|p| !p[0].is_finite() || !p[1].is_finite()) {
        Some(k) => Err(RefinementError::NonFinite { what, k }),
        None => Ok(()),
    }
}

/// Component-wise min and max of `points: #P×2` (not empty).
fn bounds(points: &[[f32; 2]]) -> ([f32; 2], [f32; 2]) {
    points
        .iter()
        .fold(([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]), |(lo, hi), p| {
            ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])])
        })
}
