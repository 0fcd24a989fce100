//! What a pen tablet draws with, as the format records it and the sketch
//! engine reads it: one type each, converted only at the wire's edge.

use serde::{Deserialize, Serialize};

/// Which end of the pen made a stroke.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Tool {
    Erase,
    Draw,
}

/// The two views a person draws in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum View {
    /// The photo itself.
    #[default]
    Front,
    /// The face turned to show its profile (§4.1, caricNet-side).
    Side,
}

impl View {
    /// The name used in files and on the wire.
    pub fn name(self) -> &'static str {
        match self {
            View::Front => "front",
            View::Side => "side",
        }
    }
}

/// One pen sample. In a script: `{"t":..,"x":..,"y":..,"p":..}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PenSample {
    /// Milliseconds; never decreasing within a stroke (in a script, since
    /// the session started and never decreasing across the file).
    #[serde(rename = "t")]
    pub t_ms: f64,
    /// The view's pixels, x right and y down.
    pub x: f32,
    pub y: f32,
    /// In [0, 1].
    #[serde(rename = "p")]
    pub pressure: f32,
}

/// An ear edit (the refinement of §6.2): its outline as traced on the photo
/// and as redrawn, photo pixels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EarOutlines {
    pub traced: Vec<[f32; 2]>,
    pub redrawn: Vec<[f32; 2]>,
}
