//! Reading scripts: one record at a time ([`ScriptReader`]) or whole
//! ([`parse`], [`read`]).

use std::io::{self, BufRead};
use std::path::Path;

use serde_json::Value;

use crate::script::{Event, PhotoRef, RecordedStroke, SessionScript};
use crate::sequence::{compact_start, compact_time};
use crate::{PenSample, READS, Record, ScriptError, Sequence};

/// Reads a script one line at a time, checking every rule, and yields each
/// record with its line number (blank lines skipped). After the last record
/// it checks that the script may end there. It stops at the first error,
/// which it yields as its last item.
pub struct ScriptReader<R> {
    lines: io::Lines<R>,
    line: usize,
    sequence: Sequence,
    done: bool,
}

impl<R: BufRead> ScriptReader<R> {
    pub fn new(reader: R) -> Self {
        ScriptReader {
            lines: reader.lines(),
            line: 0,
            sequence: Sequence::new(),
            done: false,
        }
    }

    /// The order state after the records yielded so far.
    pub fn sequence(&self) -> &Sequence {
        &self.sequence
    }

    /// The order state, for appending to the script with
    /// [`crate::ScriptWriter::resume`]; its line is the last line read.
    pub fn into_sequence(mut self) -> Sequence {
        self.sequence.line = self.line;
        self.sequence
    }

    fn next_record(&mut self) -> Option<Result<(usize, Record), ScriptError>> {
        loop {
            let text = match self.lines.next() {
                None => return self.sequence.finish(self.line).err().map(Err),
                Some(Err(source)) => {
                    return Some(Err(ScriptError::Stream {
                        line: self.line + 1,
                        source,
                    }));
                }
                Some(Ok(text)) => text,
            };
            self.line += 1;
            let line = self.line;
            let header_expected = !self.sequence.has_header();
            if text.trim_matches([' ', '\t']).is_empty() {
                if header_expected {
                    return Some(Err(ScriptError::MissingHeader {
                        line,
                        found: "found a blank line".into(),
                    }));
                }
                continue;
            }
            let record = match Record::parse(&text, line) {
                Ok(record) => record,
                Err(e) if header_expected => return Some(Err(header_error(&text, line, e))),
                Err(e) => return Some(Err(e)),
            };
            return Some(self.sequence.accept(line, &record).map(|()| (line, record)));
        }
    }
}

/// The error for a first line that is not a valid header: a
/// header of another version (whatever else it holds) is reported as such.
fn header_error(text: &str, line: usize, error: ScriptError) -> ScriptError {
    if let Ok(Value::Object(o)) = serde_json::from_str::<Value>(text)
        && o.get("caricshop") == Some(&Value::String("session".into()))
        && let Some(version) = o.get("version")
        && !version.as_u64().is_some_and(|v| READS.contains(&v))
    {
        return ScriptError::UnsupportedVersion {
            line,
            found: version.to_string(),
        };
    }
    let found = match error {
        ScriptError::Syntax { message, .. } | ScriptError::Value { message, .. } => message,
        other => other.to_string(),
    };
    ScriptError::MissingHeader { line, found }
}

impl<R: BufRead> Iterator for ScriptReader<R> {
    type Item = Result<(usize, Record), ScriptError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let item = self.next_record();
        if !matches!(item, Some(Ok(_))) {
            self.done = true;
        }
        item
    }
}

/// Parses a whole script; `base_dir` is the directory the photo path is
/// relative to. Does not read the photo (see [`PhotoRef::load`], [`read`]).
pub fn parse(text: &str, base_dir: &Path) -> Result<SessionScript, ScriptError> {
    let mut photo = None;
    let mut face = 0;
    let mut face_box = None;
    let mut events = Vec::new();
    let mut event_lines = Vec::new();
    let mut open: Option<RecordedStroke> = None;
    let mut reader = ScriptReader::new(text.as_bytes());
    // The clock before each record, for the times a record leaves implicit.
    let mut clock = 0.0;
    while let Some(item) = reader.next() {
        let (line, record) = item?;
        match record {
            Record::Header { .. } => {}
            Record::Photo { path, sha256 } => {
                photo = Some(PhotoRef {
                    path: base_dir.join(&path),
                    sha256,
                    written: path,
                    line,
                });
            }
            Record::Face(f) => face = f,
            Record::FaceBox(b) => face_box = Some(b),
            Record::StrokeBegin { t, tool, view } => {
                open = Some(RecordedStroke {
                    tool,
                    view,
                    t_begin: t,
                    t_end: t,
                    samples: Vec::new(),
                });
                event_lines.push(line);
            }
            Record::Sample(s) => open.as_mut().expect("checked: inside a stroke").samples.push(s),
            Record::StrokeEnd { t } => {
                let mut stroke = open.take().expect("checked: inside a stroke");
                stroke.t_end = t;
                events.push(Event::Stroke(stroke));
            }
            Record::Stroke(s) => {
                let start = compact_start(clock, s.t);
                let samples: Vec<PenSample> = s
                    .points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| PenSample {
                        t_ms: compact_time(start, i),
                        x: p.x,
                        y: p.y,
                        pressure: p.p.unwrap_or(1.0),
                    })
                    .collect();
                let t_end = samples.last().expect("checked: at least one point").t_ms;
                events.push(Event::Stroke(RecordedStroke {
                    tool: s.tool,
                    view: s.view,
                    t_begin: start,
                    t_end,
                    samples,
                }));
                event_lines.push(line);
            }
            Record::View { view, t } => {
                events.push(Event::View {
                    t: t.unwrap_or(clock),
                    view,
                });
                event_lines.push(line);
            }
            Record::Undo { t } => {
                events.push(Event::Undo { t: t.unwrap_or(clock) });
                event_lines.push(line);
            }
            Record::Redo { t } => {
                events.push(Event::Redo { t: t.unwrap_or(clock) });
                event_lines.push(line);
            }
            Record::Mouth { template, t } => {
                events.push(Event::Mouth {
                    t: t.unwrap_or(clock),
                    template,
                });
                event_lines.push(line);
            }
            Record::Ear { outlines, t } => {
                events.push(Event::Ear {
                    t: t.unwrap_or(clock),
                    outlines,
                });
                event_lines.push(line);
            }
            Record::Exaggerate { t } => {
                events.push(Event::Exaggerate { t: t.unwrap_or(clock) });
                event_lines.push(line);
            }
            Record::Auto { strength, t } => {
                events.push(Event::Auto {
                    t: t.unwrap_or(clock),
                    strength,
                });
                event_lines.push(line);
            }
            Record::Expression { weights, t } => {
                events.push(Event::Expression {
                    t: t.unwrap_or(clock),
                    weights,
                });
                event_lines.push(line);
            }
        }
        clock = reader.sequence().clock();
    }
    let photo = photo.expect("checked: the reader refuses a script without a photo");
    Ok(SessionScript {
        photo,
        face,
        face_box,
        events,
        event_lines,
    })
}

/// Reads the script at `path`, parses it with the photo path relative to
/// its directory, and checks that the photo is there with the right hash.
pub fn read(path: &Path) -> Result<SessionScript, ScriptError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScriptError::Io {
        path: path.to_owned(),
        source,
    })?;
    let base = path.parent().unwrap_or(Path::new(""));
    let script = parse(&text, base)?;
    script.photo.load()?;
    Ok(script)
}
