//! The caricshop pipeline. Stages are named after the rows of the paper's
//! Table 1 and are functions of earlier stages' results:
//!
//! * [`shape_rec`]: photo → fitted face (468 landmarks, 3D frame, subdivided
//!   mesh with texture coordinates); [`expression`]: its landmarks → the
//!   photo's expression (blendshape scores);
//! * [`sketch`]: fitted mesh → named 2D feature curves, frontal and side view;
//! * [`caric_infer`], [`caric_recon`]: the sketch → λ → the caricature mesh M_c
//!   ([`session`] drives them event by event);
//! * [`synthesis`]: photo, M and M_c → the caricature photo, through
//!   [`render`], [`detail_enhance`], [`warping_3d`], [`bg_fusing`] and
//!   [`re_shading`]; [`refinement`] edits the result (mouth, ears).
//!
//! Nothing here knows about servers or async runtimes.

pub mod average_face;
pub mod bg_fusing;
pub mod caric_infer;
pub mod caric_recon;
pub mod detail_enhance;
pub mod expression;
pub mod face_topology;
pub mod onnx;
pub mod re_shading;
pub mod refinement;
pub mod render;
pub mod session;
pub mod shape_rec;
pub mod sketch;
pub mod synthesis;
pub mod warping_3d;

pub use face_topology::{CurveName, FaceTopology};
pub use shape_rec::{FaceChoice, FaceFit, ShapeRec, ShapeRecError, ShapeRecOptions, choose_face};
