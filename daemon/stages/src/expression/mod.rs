//! The photo's expression (§4.3): how much of each of MediaPipe's 52
//! blendshapes (ARKit's names: `jawOpen`, `mouthSmileLeft`, …) the face in
//! the photo shows, read from its Face Landmarker landmarks by MediaPipe's
//! own blendshape model ([`blendshapes`]).
//!
//! An expression rig ([`rig`]) puts expressions on the mesh, sized like a
//! real face's and checked with that model. Not built yet: the neutral face
//! M⁰ (the photo's expression taken off through the rig), its exaggeration
//! with the expression put back, and expression from the sketch.

pub mod blendshapes;
pub mod rig;

pub use blendshapes::{BLENDSHAPE_NAMES, BlendshapeError, BlendshapeNet, Blendshapes, LANDMARK_SUBSET};
pub use rig::{ExpressionRig, RigError, RigShape};
