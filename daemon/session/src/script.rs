//! A whole script, every time resolved, and the photo it names.

use std::collections::BTreeMap;
use std::path::PathBuf;

use sha2::{Digest, Sha256};

use crate::{EarOutlines, PenSample, Record, ScriptError, Tool, VERSION, View, write_line};

/// The photo a script was made on.
#[derive(Debug, Clone, PartialEq)]
pub struct PhotoRef {
    /// The photo's path, resolved against the script's directory.
    pub path: PathBuf,
    /// SHA-256 of the photo's bytes, 64 lowercase hexadecimal digits.
    pub sha256: String,
    /// The path as the script wrote it.
    pub written: String,
    /// The photo line's number.
    pub line: usize,
}

impl PhotoRef {
    /// Reads the photo and checks its hash; returns its bytes.
    pub fn load(&self) -> Result<Vec<u8>, ScriptError> {
        let bytes = std::fs::read(&self.path).map_err(|source| ScriptError::PhotoUnreadable {
            line: self.line,
            path: self.path.clone(),
            source,
        })?;
        let actual = sha256_hex(&bytes);
        if actual != self.sha256 {
            return Err(ScriptError::PhotoHash {
                line: self.line,
                path: self.path.clone(),
                expected: self.sha256.clone(),
                actual,
            });
        }
        Ok(bytes)
    }
}

/// SHA-256 of `bytes` as 64 lowercase hexadecimal digits.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// A whole stroke, streamed or compact, every time resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedStroke {
    pub tool: Tool,
    pub view: View,
    /// Pen down, ms.
    pub t_begin: f64,
    /// Pen up, ms.
    pub t_end: f64,
    /// At least one; a compact point without pressure has pressure 1.
    pub samples: Vec<PenSample>,
}

/// One event of a session, with its time in ms.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    Stroke(RecordedStroke),
    /// Switch the displayed view.
    View {
        t: f64,
        view: View,
    },
    Undo {
        t: f64,
    },
    Redo {
        t: f64,
    },
    /// The mouth template's id, `None` for none.
    Mouth {
        t: f64,
        template: Option<String>,
    },
    /// The ear edit, `None` for none.
    Ear {
        t: f64,
        outlines: Option<EarOutlines>,
    },
    /// The caricature brought up to date.
    Exaggerate {
        t: f64,
    },
    /// "auto": the face's difference from the average face, exaggerated by
    /// `strength`, drawn as one sketch edit.
    Auto {
        t: f64,
        strength: f64,
    },
    /// The face's expression set, shape by shape (see [`Record::Expression`]).
    Expression {
        t: f64,
        weights: BTreeMap<String, f64>,
    },
}

impl Event {
    /// When the event happened (a stroke: when it began), ms.
    pub fn t(&self) -> f64 {
        match self {
            Event::Stroke(s) => s.t_begin,
            Event::View { t, .. }
            | Event::Undo { t }
            | Event::Redo { t }
            | Event::Mouth { t, .. }
            | Event::Ear { t, .. }
            | Event::Exaggerate { t }
            | Event::Auto { t, .. }
            | Event::Expression { t, .. } => *t,
        }
    }

    /// The event as script records (a stroke streamed), every time explicit.
    pub fn to_records(&self) -> Vec<Record> {
        match self {
            Event::Stroke(s) => std::iter::once(Record::StrokeBegin {
                t: s.t_begin,
                tool: s.tool,
                view: s.view,
            })
            .chain(s.samples.iter().copied().map(Record::Sample))
            .chain([Record::StrokeEnd { t: s.t_end }])
            .collect(),
            Event::View { t, view } => vec![Record::View {
                view: *view,
                t: Some(*t),
            }],
            Event::Undo { t } => vec![Record::Undo { t: Some(*t) }],
            Event::Redo { t } => vec![Record::Redo { t: Some(*t) }],
            Event::Mouth { t, template } => vec![Record::Mouth {
                template: template.clone(),
                t: Some(*t),
            }],
            Event::Ear { t, outlines } => vec![Record::Ear {
                outlines: outlines.clone(),
                t: Some(*t),
            }],
            Event::Exaggerate { t } => vec![Record::Exaggerate { t: Some(*t) }],
            Event::Auto { t, strength } => vec![Record::Auto {
                strength: *strength,
                t: Some(*t),
            }],
            Event::Expression { t, weights } => vec![Record::Expression {
                weights: weights.clone(),
                t: Some(*t),
            }],
        }
    }

    /// Whether the event changes the sketches, after which the caricature
    /// is brought up to date (FORMAT.md, "Exaggerate").
    pub fn is_sketch_edit(&self) -> bool {
        matches!(
            self,
            Event::Stroke(_)
                | Event::View { .. }
                | Event::Undo { .. }
                | Event::Redo { .. }
                | Event::Auto { .. }
                | Event::Expression { .. }
        )
    }
}

/// A parsed script.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionScript {
    pub photo: PhotoRef,
    /// Index into the photo's faces, largest first.
    pub face: usize,
    /// The face's detector box, where the script records it.
    pub face_box: Option<[f32; 4]>,
    pub events: Vec<Event>,
    /// The line each event starts on (a stroke's `stroke_begin` or `stroke`
    /// line), one per event, for messages about an event.
    pub event_lines: Vec<usize>,
}

impl SessionScript {
    /// Whether the script says where the caricature was brought up to date
    /// (it holds an `exaggerate` record); if not, it is after every sketch
    /// edit.
    pub fn marks_exaggerations(&self) -> bool {
        self.events.iter().any(|e| matches!(e, Event::Exaggerate { .. }))
    }

    /// Each event with its line and whether the caricature is brought up
    /// to date after it: at each `exaggerate` record where the script has
    /// them, after every sketch edit where it has none.
    pub fn steps(&self) -> impl Iterator<Item = (usize, &Event, bool)> {
        let marked = self.marks_exaggerations();
        self.events.iter().zip(&self.event_lines).map(move |(event, &line)| {
            let exaggerate = match event {
                Event::Exaggerate { .. } => true,
                e => !marked && e.is_sketch_edit(),
            };
            (line, event, exaggerate)
        })
    }

    /// The script as records, strokes streamed and every time explicit:
    /// parsing them gives the same photo, face and events.
    pub fn to_records(&self) -> Vec<Record> {
        let mut out = vec![
            Record::Header { version: VERSION },
            Record::Photo {
                path: self.photo.written.clone(),
                sha256: self.photo.sha256.clone(),
            },
            Record::Face(self.face),
        ];
        out.extend(self.face_box.map(Record::FaceBox));
        out.extend(self.events.iter().flat_map(Event::to_records));
        out
    }

    /// [`SessionScript::to_records`] as script text, one line each.
    pub fn to_jsonl(&self) -> String {
        let mut out = Vec::new();
        for record in self.to_records() {
            write_line(&mut out, &record).expect("writing to memory");
        }
        String::from_utf8(out).expect("JSON is UTF-8")
    }
}
