//! The photo's expression (§4.3): how much of each of MediaPipe's 52
//! blendshapes (ARKit's names: `jawOpen`, `mouthSmileLeft`, …) the face in
//! the photo shows, read from its Face Landmarker landmarks by MediaPipe's
//! own blendshape model ([`blendshapes`]).
//!
//! This is the measuring half of expression modeling; the rig that puts an
//! expression on the mesh and takes it off (the neutral face M⁰) is not
//! built yet.

pub mod blendshapes;

pub use blendshapes::{BLENDSHAPE_NAMES, BlendshapeError, BlendshapeNet, Blendshapes, LANDMARK_SUBSET};
