//! Refinement (§6.2): edits on the synthesized photo that the face mesh
//! cannot drive: filling an opened mouth from a template
//! ([`mouth_fill`]), and deforming an ear by re-drawing its outline
//! ([`ear_edit`]).

pub mod ear;
pub mod mouth;

pub use ear::{check_outlines, ear_edit};
pub use mouth::{MIN_OPENING_PX, MouthTemplate, eye_white, mean_opening, mouth_fill, opening_ratio};

use std::sync::{Arc, LazyLock};

use caric_imaging::Plane;

use crate::face_topology::{CurveName, FaceTopology};
use crate::warping_3d::WarpError;

/// The refinements asked for, applied to I_c in this order: the mouth
/// filled from a template, then an ear deformed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Refinement {
    pub mouth: MouthFill,
    pub ear: Option<EarOutlines>,
}

/// An ear as traced on the photo and as redrawn, both `#P×2` photo pixels.
pub use caric_session::EarOutlines;

/// Whether and with what the picture's mouth opening is filled.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum MouthFill {
    /// With the first bundled template, where the caricature has opened a
    /// mouth the photo has closed (opening ratio below [`CLOSED_RATIO`] in
    /// the photo, at least [`OPENED_RATIO`] in M_c): without it the
    /// opening shows the photo's closed lips stretched. An open mouth in
    /// the photo keeps its own teeth.
    #[default]
    Auto,
    /// Left as synthesized.
    Off,
    /// With this template (shared: a template is read-only, and a
    /// session's refinement is copied), whenever the mouth is open (its
    /// mean opening at least [`MIN_OPENING_PX`]).
    Template(Arc<MouthTemplate>),
}

/// [`MouthFill::Auto`]'s id, beside the templates' (`""`: off).
pub const AUTO_MOUTH: &str = "auto";

/// Below this opening ratio ([`opening_ratio`]) a photo's mouth is closed
/// (measured: biden.jpg 0.004, obama3.jpg's parted lips 0.037; the smiles
/// of astronaut.png and obama.jpg 0.12 and 0.15).
pub const CLOSED_RATIO: f32 = 0.06;
/// From this opening ratio on, M_c's mouth is open.
pub const OPENED_RATIO: f32 = 0.08;

static DEFAULT_TEMPLATE: LazyLock<Arc<MouthTemplate>> = LazyLock::new(|| Arc::new(MouthTemplate::bundled().remove(0)));

impl MouthFill {
    /// The fill a client names by `id`: [`AUTO_MOUTH`], `""` for none, or
    /// one of `templates`' ids.
    pub fn choose(id: &str, templates: &[Arc<MouthTemplate>]) -> Result<Self, RefinementError> {
        match id {
            AUTO_MOUTH => Ok(MouthFill::Auto),
            "" => Ok(MouthFill::Off),
            _ => templates
                .iter()
                .find(|t| t.id == id)
                .map(|t| MouthFill::Template(t.clone()))
                .ok_or_else(|| RefinementError::NoTemplate {
                    id: id.to_string(),
                    ids: templates.iter().map(|t| t.id.clone()).collect::<Vec<_>>().join(", "),
                }),
        }
    }

    /// The id [`MouthFill::choose`] takes back to this fill.
    pub fn id(&self) -> &str {
        match self {
            MouthFill::Auto => AUTO_MOUTH,
            MouthFill::Off => "",
            MouthFill::Template(t) => &t.id,
        }
    }
}

impl Refinement {
    /// The template [`Refinement::apply`] fills M_c's mouth with (`photo`,
    /// `mc`: `#V×3`, the fitted face and M_c in the pixels of a `width ×
    /// height` photo), `None` where it leaves the mouth as synthesized:
    /// what a client shows while the sketch opens the mouth.
    pub fn mouth_template(
        &self,
        topology: &FaceTopology,
        photo: &[[f32; 3]],
        mc: &[[f32; 3]],
        (width, height): (usize, usize),
    ) -> Option<&MouthTemplate> {
        // A closed mouth, or one outside the photo, is left as it is
        // whatever fills it.
        let lips = inner_lips(topology, mc);
        mouth::opening_window(&lips, width, height)?;
        match &self.mouth {
            MouthFill::Off => None,
            MouthFill::Template(t) => Some(t.as_ref()),
            MouthFill::Auto => (opening_ratio(&inner_lips(topology, photo)) < CLOSED_RATIO
                && opening_ratio(&lips) >= OPENED_RATIO)
                .then(|| DEFAULT_TEMPLATE.as_ref()),
        }
    }

    /// `image` (I_c, the photo's size) refined, `None` if nothing asked
    /// for applies to it; `photo: #V×3` is the fitted face and `mc: #V×3`
    /// M_c, both in its pixels: M_c's inner-lip loop is what the mouth
    /// template fills.
    pub fn apply(
        &self,
        image: &Plane<[f32; 3]>,
        topology: &FaceTopology,
        photo: &[[f32; 3]],
        mc: &[[f32; 3]],
    ) -> Result<Option<Plane<[f32; 3]>>, RefinementError> {
        let template = self.mouth_template(topology, photo, mc, image.size());
        if template.is_none() && self.ear.is_none() {
            return Ok(None);
        }
        let mut out = match template {
            Some(t) => {
                let lips = inner_lips(topology, mc);
                let eyes = [CurveName::RightEye, CurveName::LeftEye].map(|c| curve(topology, c, mc));
                mouth_fill(image, &lips, t, eye_white(image, &eyes))?
            }
            None => image.clone(),
        };
        if let Some(e) = &self.ear {
            out = ear_edit(&out, &e.traced, &e.redrawn)?;
        }
        Ok(Some(out))
    }
}

/// The inner-lip loop (`LipsInner` order, `#N×2` image pixels) of `mesh:
/// #V×3`, a face in the image's pixels: what [`mouth_fill`] fills.
pub fn inner_lips(topology: &FaceTopology, mesh: &[[f32; 3]]) -> Vec<[f32; 2]> {
    curve(topology, CurveName::LipsInner, mesh)
}

/// The curve `name` of `mesh: #V×3` in its image pixels, `#N×2`.
fn curve(topology: &FaceTopology, name: CurveName, mesh: &[[f32; 3]]) -> Vec<[f32; 2]> {
    topology
        .refined
        .curve(name)
        .vertices
        .iter()
        .map(|&v| [mesh[v][0], mesh[v][1]])
        .collect()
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
    #[error(
        "no mouth template {id:?} (there are {ids}; \"auto\" fills a mouth the caricature opened; the empty id, carictl's none, leaves it)"
    )]
    NoTemplate { id: String, ids: String },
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
