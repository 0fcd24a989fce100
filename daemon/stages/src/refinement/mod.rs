//! Refinement (§6.2): edits on the synthesized photo that the face mesh
//! cannot drive: filling an opened mouth from a template
//! ([`mouth_fill`]), and deforming an ear by re-drawing its outline
//! ([`ear_edit`]).

pub mod ear;
pub mod mouth;

pub use ear::ear_edit;
pub use mouth::{MIN_OPENING_PX, MouthTemplate, mouth_fill};

use caric_imaging::Plane;

use crate::warping_3d::WarpError;

/// Why a refinement could not be applied.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RefinementError {
    #[error("{what} has {got} points; at least {min} are needed")]
    TooFewPoints { what: &'static str, got: usize, min: usize },
    #[error("{what} point {k} is not finite")]
    NonFinite { what: &'static str, k: usize },
    #[error("{what} point {k} lies outside the {width}×{height} image")]
    OutsideImage { what: &'static str, k: usize, width: usize, height: usize },
    #[error("{what} has zero length")]
    ZeroLength { what: &'static str },
    #[error("{what} has {got} points, but {expected} are needed (one per point of the template's contour)")]
    Length { what: &'static str, got: usize, expected: usize },
    #[error("mouth template {id}: {reason}")]
    BadTemplate { id: String, reason: String },
    #[error(transparent)]
    Warp(#[from] WarpError),
}

/// `points: #P×2` checked to have at least `min` points, all finite.
fn check_points(what: &'static str, points: &[[f32; 2]], min: usize) -> Result<(), RefinementError> {
    if points.len() < min {
        return Err(RefinementError::TooFewPoints { what, got: points.len(), min });
    }
    match points.iter().position(|p| !p[0].is_finite() || !p[1].is_finite()) {
        Some(k) => Err(RefinementError::NonFinite { what, k }),
        None => Ok(()),
    }
}

/// Component-wise min and max of `points: #P×2` (not empty).
fn bounds(points: &[[f32; 2]]) -> ([f32; 2], [f32; 2]) {
    points.iter().fold(([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]), |(lo, hi), p| {
        ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])])
    })
}

/// `[x0, y0, x1, y1]`: the pixels overlapping the box `lo`–`hi` (px),
/// clipped to `image`; `None` if that leaves none.
fn pixel_box<T>(lo: [f32; 2], hi: [f32; 2], image: &Plane<T>) -> Option<[usize; 4]> {
    let clip = |v: f32, n: usize| (v.max(0.0) as usize).min(n);
    let (x0, y0) = (clip(lo[0].floor(), image.width), clip(lo[1].floor(), image.height));
    let (x1, y1) = (clip(hi[0].ceil(), image.width), clip(hi[1].ceil(), image.height));
    (x0 < x1 && y0 < y1).then_some([x0, y0, x1, y1])
}

/// The pixels `x0..x1 × y0..y1` of `image`.
fn crop<T: Copy>(image: &Plane<T>, [x0, y0, x1, y1]: [usize; 4]) -> Plane<T> {
    let data = (y0..y1).flat_map(|y| image.data[y * image.width + x0..y * image.width + x1].iter().copied()).collect();
    Plane::from_vec(x1 - x0, y1 - y0, data)
}
