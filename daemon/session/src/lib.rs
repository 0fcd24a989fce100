//! The caricshop session format: the recorded, replayable form of a drawing
//! session, specified in `FORMAT.md` beside this crate (version 2; version 1
//! still read), the pen's types it records, and the [`Stage`]s a session's
//! timings name.
//!
//! It is a leaf: the stages, caricd and carictl all read and write sessions
//! through it, and it knows nothing of meshes, models or servers.
//!
//! * [`ScriptReader`] reads a script one line at a time, checking every rule,
//!   and yields each [`Record`] with its line number: for streaming a script
//!   to a daemon as it is read.
//! * [`parse`] and [`read`] assemble a whole script into a [`SessionScript`]:
//!   the photo, the face and the [`Event`]s, streamed strokes assembled into
//!   one [`RecordedStroke`] each, every time resolved.
//! * [`Record::to_line`], [`write_line`] and [`ScriptWriter`] write records;
//!   [`SessionScript::to_records`] and [`SessionScript::to_jsonl`] write a
//!   whole script back (reading that gives the same events).
//! * [`Sequence`] holds the order rules, shared by the reader and the writer
//!   so that what one writes the other reads.

use std::collections::BTreeMap;

mod error;
mod json;
mod pen;
mod reader;
mod record;
mod script;
mod sequence;
mod stage;
mod writer;

pub use error::ScriptError;
pub use pen::{EarOutlines, PenSample, Tool, View};
pub use reader::{ScriptReader, parse, read};
pub use record::{CompactStroke, Point, Record, write_line};
pub use script::{Event, PhotoRef, RecordedStroke, SessionScript, sha256_hex};
pub use sequence::Sequence;
pub use stage::Stage;
pub use writer::ScriptWriter;

/// The format version this crate writes.
pub const VERSION: u64 = 2;
/// The versions this crate reads.
pub const READS: [u64; 2] = [1, 2];

/// The strongest "auto" (`{"auto":{"strength":S}}`): the face's difference
/// from the average face at most tripled on top of itself.
pub const MAX_AUTO_STRENGTH: f64 = 2.0;

/// Whether `strength` is an auto's: finite, from 0 to [`MAX_AUTO_STRENGTH`].
pub fn is_auto_strength(strength: f64) -> bool {
    strength.is_finite() && (0.0..=MAX_AUTO_STRENGTH).contains(&strength)
}

/// The expression shapes an `expression` edit may set, by MediaPipe's
/// blendshape names: the expression rig's shapes.
pub const EXPRESSION_SHAPES: [&str; 13] = [
    "jawOpen",
    "mouthSmileLeft",
    "mouthSmileRight",
    "eyeBlinkLeft",
    "eyeBlinkRight",
    "browInnerUp",
    "mouthPucker",
    "eyeWideLeft",
    "eyeWideRight",
    "browOuterUpLeft",
    "browOuterUpRight",
    "mouthStretchLeft",
    "mouthStretchRight",
];

/// Why an `expression` edit's weights are not one: a name not in
/// [`EXPRESSION_SHAPES`], or a score not finite in [0, 1].
pub fn expression_weights_error(weights: &BTreeMap<String, f64>) -> Option<String> {
    weights.iter().find_map(|(name, &w)| {
        if !EXPRESSION_SHAPES.contains(&name.as_str()) {
            Some(format!(
                "expression: no shape {name:?} (the shapes: {})",
                EXPRESSION_SHAPES.join(", ")
            ))
        } else if !(w.is_finite() && (0.0..=1.0).contains(&w)) {
            Some(format!("expression: {name} {w} must be from 0 to 1"))
        } else {
            None
        }
    })
}

/// The header line of a script of the current version.
pub const HEADER_LINE: &str = r#"{"caricshop":"session","version":2}"#;

/// Milliseconds between the synthesised samples of a compact stroke, and
/// between the time before it and its first sample when it gives no `t`.
pub const COMPACT_SAMPLE_INTERVAL_MS: f64 = 10.0;

#[cfg(test)]
mod tests;
