//! The photo's expression (§4.3): how much of each of MediaPipe's 52
//! blendshapes (ARKit's names: `jawOpen`, `mouthSmileLeft`, …) the face in
//! the photo shows, read from its Face Landmarker landmarks by MediaPipe's
//! own blendshape model ([`blendshapes`]).
//!
//! An expression rig ([`rig`]) puts expressions on the mesh, sized like a
//! real face's and checked with that model, and takes the photo's off: the
//! neutral face M⁰ ([`neutral`]). A session's expression
//! ([`face_expression`]): caricRecon exaggerates M⁰ and puts the expression
//! back by deformation transfer; the sketch's drawn lips, eyes and brows,
//! and its profile over the lips and chin, change it ([`FaceExpression::fit_drawn`]);
//! an expression edit sets it shape by shape
//! ([`FaceExpression::weights_for`]).

pub mod blendshapes;
pub mod face_expression;
pub mod neutral;
pub mod rig;

pub use blendshapes::{BLENDSHAPE_NAMES, BlendshapeError, BlendshapeNet, Blendshapes, LANDMARK_SUBSET};
pub use face_expression::{
    BOTH_BROWS_SHAPES, DrawnPoint, EXPRESSION_CURVES, FaceExpression, RigWeights, SIDE_SHAPES, SKETCHED_SHAPES,
    on_the_lips_or_below,
};
pub use neutral::{NeutralError, NeutralFace, neutral_face, neutral_of_fit, neutral_reading};
pub use rig::{ExpressionRig, RigError, RigShape};
