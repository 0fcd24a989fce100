//! caricInfer (§4.2, Table 1): the sketch and the face, flattened into maps
//! over the face's UV domain, → a λ map → one λ per vertex.
//!
//! The network (caricNet) is not built yet; until it is, λ comes from the
//! naiveDeform baseline ([`Exaggeration::NaiveDeform`]: λ = 1, so the handle
//! deformation alone shapes the caricature). The flattening it will read is
//! here: [`flatten`].

pub mod flatten;

pub use flatten::{Flattener, MAP_SIZE, SketchPoint};

/// Where λ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exaggeration {
    /// λ = 1: handle deformation alone (the paper's naiveDeform).
    NaiveDeform,
}

impl Exaggeration {
    /// λ for every vertex (`lambda: #V`, overwritten).
    pub fn infer(self, lambda: &mut [f64]) {
        match self {
            Exaggeration::NaiveDeform => lambda.fill(1.0),
        }
    }
}
