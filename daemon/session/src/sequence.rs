//! The order rules: which record may come where, and the clock.

use crate::{COMPACT_SAMPLE_INTERVAL_MS, READS, Record, ScriptError, View};

/// The order rules' state after some records: checks each next record
/// against the rules of FORMAT.md. Shared by [`crate::ScriptReader`] and
/// [`crate::ScriptWriter`], so what one writes the other reads.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    /// The last line accepted (or, after [`crate::ScriptReader::into_sequence`],
    /// the last line read).
    pub(crate) line: usize,
    /// The header's version, once read.
    version: Option<u64>,
    photo_line: Option<usize>,
    face_line: Option<usize>,
    face_box_line: Option<usize>,
    first_event_line: Option<usize>,
    stroke: Option<OpenStroke>,
    view: View,
    clock: f64,
    clock_line: usize,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct OpenStroke {
    line: usize,
    samples: usize,
}

impl Default for Sequence {
    fn default() -> Self {
        Self::new()
    }
}

/// The synthesised time of a compact stroke's first point, given the time
/// before it.
pub(crate) fn compact_start(clock: f64, t: Option<f64>) -> f64 {
    t.unwrap_or(clock + COMPACT_SAMPLE_INTERVAL_MS)
}

/// The synthesised time of a compact stroke's point `i`.
pub(crate) fn compact_time(start: f64, i: usize) -> f64 {
    start + COMPACT_SAMPLE_INTERVAL_MS * i as f64
}

impl Sequence {
    /// Before the header.
    pub fn new() -> Self {
        Sequence {
            line: 0,
            version: None,
            photo_line: None,
            face_line: None,
            face_box_line: None,
            first_event_line: None,
            stroke: None,
            view: View::Front,
            clock: 0.0,
            clock_line: 0,
        }
    }

    /// The last line accepted.
    pub fn line(&self) -> usize {
        self.line
    }

    /// The time reached so far, in ms (0 before any timed record).
    pub fn clock(&self) -> f64 {
        self.clock
    }

    /// The view displayed now.
    pub fn view(&self) -> View {
        self.view
    }

    /// The line of the `stroke_begin` of the stroke in progress, if any.
    pub fn open_stroke(&self) -> Option<usize> {
        self.stroke.map(|s| s.line)
    }

    /// Whether the header has been accepted.
    pub fn has_header(&self) -> bool {
        self.version.is_some()
    }

    /// Checks `record`, at `line`, against the values' and the order rules
    /// and, if it passes, advances the state. A refused record leaves the
    /// state as it was.
    pub fn accept(&mut self, line: usize, record: &Record) -> Result<(), ScriptError> {
        record.check().map_err(|message| ScriptError::Value { line, message })?;
        let mut next = self.clone();
        next.line = line;
        let order = |message: String| ScriptError::Order { line, message };
        let kind = record.kind();

        let Some(version) = self.version else {
            return match record {
                Record::Header { version } if READS.contains(version) => {
                    next.version = Some(*version);
                    *self = next;
                    Ok(())
                }
                Record::Header { version } => Err(ScriptError::UnsupportedVersion {
                    line,
                    found: version.to_string(),
                }),
                _ => Err(ScriptError::MissingHeader {
                    line,
                    found: format!("found a `{kind}` record"),
                }),
            };
        };

        if let Some(open) = self.stroke {
            match record {
                Record::Sample(_) | Record::StrokeEnd { .. } => {}
                Record::StrokeBegin { .. } | Record::Stroke(_) => {
                    return Err(order(format!(
                        "{kind} inside the stroke begun on line {}; strokes do not nest",
                        open.line
                    )));
                }
                _ => {
                    return Err(order(format!(
                        "{kind} inside the stroke begun on line {}; only sample and stroke_end may come before its stroke_end",
                        open.line
                    )));
                }
            }
        }

        match record {
            Record::Header { .. } => return Err(order("a second header; the header is line 1 only".into())),
            _ if record.since_version() > version => {
                let since = record.since_version();
                return Err(order(format!(
                    "{kind} is a version-{since} record; this script's header says version {version}"
                )));
            }
            Record::Photo { .. } | Record::Face(_) | Record::FaceBox(_) => {
                let seen = match record {
                    Record::Photo { .. } => &mut next.photo_line,
                    Record::Face(_) => &mut next.face_line,
                    _ => &mut next.face_box_line,
                };
                if let Some(first) = *seen {
                    return Err(order(format!("a second {kind} line (the first is line {first})")));
                }
                if let Some(first) = self.first_event_line {
                    return Err(order(format!("{kind} must come before the first event (line {first})")));
                }
                *seen = Some(line);
            }
            _ => {
                if self.photo_line.is_none() {
                    return Err(order(format!(
                        "{kind} before the photo line; the photo must come before any event"
                    )));
                }
                next.first_event_line.get_or_insert(line);
            }
        }

        let advance = |next: &mut Sequence, t: f64| -> Result<(), ScriptError> {
            if t < next.clock {
                return Err(ScriptError::TimeBackwards {
                    line,
                    t,
                    previous: next.clock,
                    previous_line: next.clock_line,
                });
            }
            next.clock = t;
            next.clock_line = line;
            Ok(())
        };
        match record {
            Record::Header { .. } | Record::Photo { .. } | Record::Face(_) | Record::FaceBox(_) => {}
            Record::StrokeBegin { t, view, .. } => {
                check_view(line, *view, self.view)?;
                advance(&mut next, *t)?;
                next.stroke = Some(OpenStroke { line, samples: 0 });
            }
            Record::Sample(s) => {
                let Some(open) = &mut next.stroke else {
                    return Err(order("sample outside a stroke (no stroke_begin before it)".into()));
                };
                open.samples += 1;
                advance(&mut next, s.t_ms)?;
            }
            Record::StrokeEnd { t } => {
                let Some(open) = next.stroke.take() else {
                    return Err(order("stroke_end outside a stroke (no stroke_begin before it)".into()));
                };
                if open.samples == 0 {
                    return Err(order(format!(
                        "the stroke begun on line {} ends without any sample",
                        open.line
                    )));
                }
                advance(&mut next, *t)?;
            }
            Record::Stroke(s) => {
                check_view(line, s.view, self.view)?;
                let start = compact_start(self.clock, s.t);
                advance(&mut next, start)?;
                advance(&mut next, compact_time(start, s.points.len() - 1))?;
            }
            Record::View { view, t } => {
                if let Some(t) = t {
                    advance(&mut next, *t)?;
                }
                next.view = *view;
            }
            Record::Undo { t }
            | Record::Redo { t }
            | Record::Mouth { t, .. }
            | Record::Ear { t, .. }
            | Record::Exaggerate { t }
            | Record::Auto { t, .. }
            | Record::Expression { t, .. } => {
                if let Some(t) = t {
                    advance(&mut next, *t)?;
                }
            }
        }
        *self = next;
        Ok(())
    }

    /// Checks that a script may end here: a header and a photo line, and no
    /// stroke left open. `last_line` is the file's last line, for the errors.
    pub fn finish(&self, last_line: usize) -> Result<(), ScriptError> {
        if self.version.is_none() {
            return Err(ScriptError::MissingHeader {
                line: last_line.max(1),
                found: "the file is empty".into(),
            });
        }
        if let Some(open) = self.stroke {
            return Err(ScriptError::UnterminatedStroke { line: open.line });
        }
        if self.photo_line.is_none() {
            return Err(ScriptError::Order {
                line: last_line,
                message: "the file ends without a photo line".into(),
            });
        }
        Ok(())
    }
}

fn check_view(line: usize, stroke: View, shown: View) -> Result<(), ScriptError> {
    if stroke != shown {
        return Err(ScriptError::Order {
            line,
            message: format!(
                "a stroke in the {} view, but the {} view is displayed; switch first with {{\"view\":\"{}\"}}",
                stroke.name(),
                shown.name(),
                stroke.name()
            ),
        });
    }
    Ok(())
}
