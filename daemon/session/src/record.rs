//! Records: one line of a script each, parsed, checked and written.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{self, Write};

use serde::de::{self, Deserializer};
use serde::ser::{SerializeMap, SerializeSeq, Serializer};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::json::{json_type, some_f64, strict_json, typed};
use crate::{
    EarOutlines, MAX_AUTO_STRENGTH, PenSample, ScriptError, Tool, VERSION, View, expression_weights_error,
    is_auto_strength,
};

/// The record types of the current version, by their JSON key.
const RECORD_KEYS: &str = "photo, face, face_box, stroke_begin, sample, stroke_end, stroke, view, undo, redo, mouth, ear, exaggerate, auto, expression";

/// One point of a compact stroke: `[x, y]` (pressure `None`, meaning 1) or
/// `[x, y, p]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    pub x: f32,
    pub y: f32,
    pub p: Option<f32>,
}

/// The body of a compact `stroke` record, as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompactStroke {
    pub tool: Tool,
    pub view: View,
    /// The first point's time; `None`: 10 ms after the time before it.
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "some_f64")]
    pub t: Option<f64>,
    pub points: Vec<Point>,
}

/// One line of a script, as written (nothing resolved).
#[derive(Debug, Clone, PartialEq)]
pub enum Record {
    /// `{"caricshop":"session","version":N}`.
    Header { version: u64 },
    /// `{"photo":{"path":..,"sha256":..}}`; `path` as written, relative to
    /// the script's directory.
    Photo { path: String, sha256: String },
    /// `{"face":N}`.
    Face(usize),
    /// `{"face_box":[x0,y0,x1,y1]}` (version 2).
    FaceBox([f32; 4]),
    /// `{"stroke_begin":{"t":..,"tool":..,"view":..}}`.
    StrokeBegin { t: f64, tool: Tool, view: View },
    /// `{"sample":{"t":..,"x":..,"y":..,"p":..}}`.
    Sample(PenSample),
    /// `{"stroke_end":{"t":..}}`.
    StrokeEnd { t: f64 },
    /// `{"stroke":{..}}`, the compact form.
    Stroke(CompactStroke),
    /// `{"view":..,"t"?:..}`.
    View { view: View, t: Option<f64> },
    /// `{"undo":{"t"?:..}}`.
    Undo { t: Option<f64> },
    /// `{"redo":{"t"?:..}}`.
    Redo { t: Option<f64> },
    /// `{"mouth":{"template":..,"t"?:..}}` (version 2); `None`: no template.
    Mouth { template: Option<String>, t: Option<f64> },
    /// `{"ear":{"outlines":..,"t"?:..}}` (version 2); `None`: no ear edit.
    Ear {
        outlines: Option<EarOutlines>,
        t: Option<f64>,
    },
    /// `{"exaggerate":{"t"?:..}}` (version 2).
    Exaggerate { t: Option<f64> },
    /// `{"auto":{"strength":S,"t"?:..}}` (version 2): the caricature the
    /// face's difference from the average face suggests, drawn as one edit.
    Auto { strength: f64, t: Option<f64> },
    /// `{"expression":{"weights":{NAME:W,..},"t"?:..}}` (version 2): the
    /// face's expression set, shape by shape (the blendshape model's score
    /// wanted, 0 to 1; shapes not named keep theirs; `{}` gives the photo's
    /// back), as one edit.
    Expression {
        weights: BTreeMap<String, f64>,
        t: Option<f64>,
    },
}

impl Record {
    /// The record's JSON key (`"caricshop"` for the header).
    pub fn kind(&self) -> &'static str {
        match self {
            Record::Header { .. } => "caricshop",
            Record::Photo { .. } => "photo",
            Record::Face(_) => "face",
            Record::FaceBox(_) => "face_box",
            Record::StrokeBegin { .. } => "stroke_begin",
            Record::Sample(_) => "sample",
            Record::StrokeEnd { .. } => "stroke_end",
            Record::Stroke(_) => "stroke",
            Record::View { .. } => "view",
            Record::Undo { .. } => "undo",
            Record::Redo { .. } => "redo",
            Record::Mouth { .. } => "mouth",
            Record::Ear { .. } => "ear",
            Record::Exaggerate { .. } => "exaggerate",
            Record::Auto { .. } => "auto",
            Record::Expression { .. } => "expression",
        }
    }

    /// The version that introduced this record type.
    pub fn since_version(&self) -> u64 {
        match self {
            Record::FaceBox(_)
            | Record::Mouth { .. }
            | Record::Ear { .. }
            | Record::Exaggerate { .. }
            | Record::Auto { .. }
            | Record::Expression { .. } => 2,
            _ => 1,
        }
    }

    /// Parses one non-blank line (`line` is its number, for errors). Checks
    /// the syntax and the values, not the order (see [`Sequence`]).
    pub fn parse(text: &str, line: usize) -> Result<Record, ScriptError> {
        let value = strict_json(text).map_err(|message| ScriptError::Syntax { line, message })?;
        let Value::Object(object) = value else {
            return Err(ScriptError::Syntax {
                line,
                message: format!("a record is a JSON object, found {}", json_type(&value)),
            });
        };
        let record = from_object(object).map_err(|message| ScriptError::Syntax { line, message })?;
        record.check().map_err(|message| ScriptError::Value { line, message })?;
        Ok(record)
    }

    /// The record as one line of JSON, without the line ending. Numbers are
    /// written in their shortest exact form, so parsing the line gives the
    /// record back. Only records that [`Record::check`] accepts give a valid
    /// line (a NaN would be written as `null`); [`ScriptWriter`] checks.
    pub fn to_line(&self) -> String {
        serde_json::to_string(self).expect("a record always serializes")
    }

    /// Checks the values the syntax does not: times, pressures, the hash.
    pub fn check(&self) -> Result<(), String> {
        match self {
            Record::Header { .. } | Record::Face(_) => Ok(()),
            Record::FaceBox(b) => {
                if b.iter().all(|v| v.is_finite()) && b[2] > b[0] && b[3] > b[1] {
                    Ok(())
                } else {
                    Err(format!(
                        "face_box: {b:?} is not [x_min, y_min, x_max, y_max], finite, of positive size"
                    ))
                }
            }
            Record::Photo { path, sha256 } => {
                if path.is_empty() {
                    return Err("photo: path is empty".into());
                }
                if path.contains('\0') {
                    return Err("photo: path contains a NUL character".into());
                }
                if sha256.len() != 64 || !sha256.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b)) {
                    return Err(format!(
                        "photo: sha256 must be 64 lowercase hexadecimal digits, found {sha256:?}"
                    ));
                }
                Ok(())
            }
            Record::StrokeBegin { t, .. } | Record::StrokeEnd { t } => check_time(self.kind(), *t),
            Record::View { t, .. }
            | Record::Undo { t }
            | Record::Redo { t }
            | Record::Exaggerate { t }
            | Record::Mouth { t, .. } => check_optional_time(self.kind(), *t),
            Record::Auto { strength, t } => {
                check_optional_time("auto", *t)?;
                if !is_auto_strength(*strength) {
                    return Err(format!(
                        "auto: strength {strength} must be from 0 to {MAX_AUTO_STRENGTH}"
                    ));
                }
                Ok(())
            }
            Record::Expression { weights, t } => {
                check_optional_time("expression", *t)?;
                expression_weights_error(weights).map_or(Ok(()), Err)
            }
            Record::Ear { outlines, t } => {
                check_optional_time("ear", *t)?;
                for (name, points) in outlines
                    .iter()
                    .flat_map(|o| [("traced", &o.traced), ("redrawn", &o.redrawn)])
                {
                    for (i, p) in points.iter().enumerate() {
                        check_position(&format!("ear: {name} point {i}"), p[0], p[1])?;
                    }
                }
                Ok(())
            }
            Record::Sample(s) => {
                check_time("sample", s.t_ms)?;
                check_position("sample", s.x, s.y)?;
                check_pressure("sample", s.pressure)
            }
            Record::Stroke(s) => {
                if let Some(t) = s.t {
                    check_time("stroke", t)?;
                }
                if s.points.is_empty() {
                    return Err("stroke: a stroke needs at least one point".into());
                }
                for (i, p) in s.points.iter().enumerate() {
                    let what = format!("stroke point {i}");
                    check_position(&what, p.x, p.y)?;
                    if let Some(pressure) = p.p {
                        check_pressure(&what, pressure)?;
                    }
                }
                Ok(())
            }
        }
    }
}

fn check_time(what: &str, t: f64) -> Result<(), String> {
    if !t.is_finite() {
        return Err(format!("{what}: t is not finite"));
    }
    if t < 0.0 {
        return Err(format!(
            "{what}: t = {t} ms is negative (times count from the session's start)"
        ));
    }
    Ok(())
}

fn check_optional_time(what: &str, t: Option<f64>) -> Result<(), String> {
    t.map_or(Ok(()), |t| check_time(what, t))
}

fn check_position(what: &str, x: f32, y: f32) -> Result<(), String> {
    if !x.is_finite() || !y.is_finite() {
        return Err(format!("{what}: position ({x}, {y}) is not finite"));
    }
    Ok(())
}

fn check_pressure(what: &str, p: f32) -> Result<(), String> {
    if !(0.0..=1.0).contains(&p) {
        return Err(format!("{what}: pressure p = {p} is outside 0..1"));
    }
    Ok(())
}

/// Writes `record` and a line ending to `w`, unchecked. Use [`ScriptWriter`]
/// to have the order rules checked too.
pub fn write_line<W: Write + ?Sized>(w: &mut W, record: &Record) -> io::Result<()> {
    let mut line = record.to_line();
    line.push('\n');
    w.write_all(line.as_bytes())
}
fn from_object(mut object: Map<String, Value>) -> Result<Record, String> {
    let keys: BTreeSet<String> = object.keys().cloned().collect();
    let key_list = || keys.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ");
    if object.is_empty() {
        return Err("an empty object is not a record".into());
    }
    if keys.contains("caricshop") || keys.contains("version") {
        if keys.len() != 2 || !keys.contains("caricshop") || !keys.contains("version") {
            return Err(format!(
                "a header has exactly the keys `caricshop` and `version`, found {}",
                key_list()
            ));
        }
        let caricshop = object.remove("caricshop").unwrap_or_default();
        if caricshop != Value::String("session".into()) {
            return Err(format!("header: `caricshop` must be \"session\", found {caricshop}"));
        }
        let version = typed::<u64>("header: version", object.remove("version").unwrap_or_default())?;
        return Ok(Record::Header { version });
    }
    if keys.contains("view") {
        if let Some(other) = keys.iter().find(|k| *k != "view" && *k != "t") {
            return Err(format!(
                "a view record has the keys `view` and, optionally, `t`; found `{other}` too"
            ));
        }
        let view = typed::<View>("view", object.remove("view").unwrap_or_default())?;
        let t = match object.remove("t") {
            Some(t) => Some(typed::<f64>("view: t", t)?),
            None => None,
        };
        return Ok(Record::View { view, t });
    }
    if keys.len() > 1 {
        if keys.contains("t") {
            return Err(format!(
                "a `t` beside the record is only for `view`; put it inside the record's object (found {})",
                key_list()
            ));
        }
        return Err(format!("one record per line, found {}", key_list()));
    }
    let (key, body) = object.into_iter().next().expect("one key");
    Ok(match key.as_str() {
        "photo" => {
            let b: PhotoBody = typed("photo", body)?;
            Record::Photo {
                path: b.path,
                sha256: b.sha256,
            }
        }
        "face" => Record::Face(typed("face", body)?),
        "face_box" => Record::FaceBox(typed("face_box", body)?),
        "stroke_begin" => {
            let b: BeginBody = typed("stroke_begin", body)?;
            Record::StrokeBegin {
                t: b.t,
                tool: b.tool,
                view: b.view,
            }
        }
        "sample" => Record::Sample(typed("sample", body)?),
        "stroke_end" => Record::StrokeEnd {
            t: typed::<EndBody>("stroke_end", body)?.t,
        },
        "stroke" => Record::Stroke(typed("stroke", body)?),
        "undo" => Record::Undo {
            t: typed::<OptionalTime>("undo", body)?.t,
        },
        "redo" => Record::Redo {
            t: typed::<OptionalTime>("redo", body)?.t,
        },
        "mouth" => {
            let b: MouthBody = typed("mouth", body)?;
            Record::Mouth {
                template: b.template,
                t: b.t,
            }
        }
        "ear" => {
            let b: EarBody = typed("ear", body)?;
            Record::Ear {
                outlines: b.outlines,
                t: b.t,
            }
        }
        "exaggerate" => Record::Exaggerate {
            t: typed::<OptionalTime>("exaggerate", body)?.t,
        },
        "auto" => {
            let b: AutoBody = typed("auto", body)?;
            Record::Auto {
                strength: b.strength,
                t: b.t,
            }
        }
        "expression" => {
            let b: ExpressionBody = typed("expression", body)?;
            Record::Expression {
                weights: b.weights,
                t: b.t,
            }
        }
        "t" => return Err("a `t` alone is not a record".into()),
        other => {
            return Err(format!(
                "unknown record type `{other}` (version {VERSION} has {RECORD_KEYS}; a newer version's file must say so in its header)"
            ));
        }
    })
}

impl Serialize for Record {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(None)?;
        match self {
            Record::Header { version } => {
                m.serialize_entry("caricshop", "session")?;
                m.serialize_entry("version", version)?;
            }
            Record::Photo { path, sha256 } => m.serialize_entry(
                "photo",
                &PhotoBody {
                    path: path.clone(),
                    sha256: sha256.clone(),
                },
            )?,
            Record::Face(face) => m.serialize_entry("face", face)?,
            Record::FaceBox(b) => m.serialize_entry("face_box", b)?,
            Record::StrokeBegin { t, tool, view } => m.serialize_entry(
                "stroke_begin",
                &BeginBody {
                    t: *t,
                    tool: *tool,
                    view: *view,
                },
            )?,
            Record::Sample(sample) => m.serialize_entry("sample", sample)?,
            Record::StrokeEnd { t } => m.serialize_entry("stroke_end", &EndBody { t: *t })?,
            Record::Stroke(stroke) => m.serialize_entry("stroke", stroke)?,
            Record::View { view, t } => {
                m.serialize_entry("view", view)?;
                if let Some(t) = t {
                    m.serialize_entry("t", t)?;
                }
            }
            Record::Undo { t } => m.serialize_entry("undo", &OptionalTime { t: *t })?,
            Record::Redo { t } => m.serialize_entry("redo", &OptionalTime { t: *t })?,
            Record::Mouth { template, t } => m.serialize_entry(
                "mouth",
                &MouthBody {
                    template: template.clone(),
                    t: *t,
                },
            )?,
            Record::Ear { outlines, t } => m.serialize_entry(
                "ear",
                &EarBody {
                    outlines: outlines.clone(),
                    t: *t,
                },
            )?,
            Record::Exaggerate { t } => m.serialize_entry("exaggerate", &OptionalTime { t: *t })?,
            Record::Auto { strength, t } => m.serialize_entry(
                "auto",
                &AutoBody {
                    strength: *strength,
                    t: *t,
                },
            )?,
            Record::Expression { weights, t } => m.serialize_entry(
                "expression",
                &ExpressionBody {
                    weights: weights.clone(),
                    t: *t,
                },
            )?,
        }
        m.end()
    }
}

impl Serialize for Point {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(if self.p.is_some() { 3 } else { 2 }))?;
        seq.serialize_element(&self.x)?;
        seq.serialize_element(&self.y)?;
        if let Some(p) = self.p {
            seq.serialize_element(&p)?;
        }
        seq.end()
    }
}

impl<'de> Deserialize<'de> for Point {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        // Read as f64 and narrowed: a position too large for an f32 becomes
        // infinite and is refused by the check, with its point named.
        let v = Vec::<f64>::deserialize(d)?;
        match v[..] {
            [x, y] => Ok(Point {
                x: x as f32,
                y: y as f32,
                p: None,
            }),
            [x, y, p] => Ok(Point {
                x: x as f32,
                y: y as f32,
                p: Some(p as f32),
            }),
            _ => Err(de::Error::custom(format_args!(
                "a point is [x, y] or [x, y, p], found {} numbers",
                v.len()
            ))),
        }
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PhotoBody {
    path: String,
    sha256: String,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BeginBody {
    t: f64,
    tool: Tool,
    view: View,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct EndBody {
    t: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct OptionalTime {
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "some_f64")]
    t: Option<f64>,
}

/// `template` is required (`null` for none): a mouth record always says
/// which.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MouthBody {
    #[serde(deserialize_with = "required")]
    template: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "some_f64")]
    t: Option<f64>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct AutoBody {
    strength: f64,
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "some_f64")]
    t: Option<f64>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExpressionBody {
    weights: BTreeMap<String, f64>,
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "some_f64")]
    t: Option<f64>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct EarBody {
    #[serde(deserialize_with = "required")]
    outlines: Option<EarOutlines>,
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "some_f64")]
    t: Option<f64>,
}

/// An `Option` field that must be present, `null` allowed (serde treats a
/// missing `Option` as `None` unless its deserializer is given).
fn required<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<Option<T>, D::Error> {
    Option::<T>::deserialize(d)
}
