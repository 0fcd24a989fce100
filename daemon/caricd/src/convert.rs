//! Between the wire's messages and the pipeline's types: client fields
//! checked into domain values, results written as server events.

use std::collections::{BTreeMap, HashMap};

use caric_stages::FaceChoice;
use caric_stages::expression::RigShape;
use caric_stages::refinement::EarOutlines;
use caric_stages::sketch::{FeatureCurves, PenSample, Tool, View};
use caric_wire::v1 as wire;
use caric_wire::v1::server_event::Event;

use crate::error::Refusal;
use crate::hub::Opened;
use crate::pipeline::{Applied, Preview, Update};
use crate::preview::{PreviewKind, PreviewRequest};

pub fn view(value: i32) -> Result<View, Refusal> {
    match wire::View::try_from(value) {
        Ok(wire::View::Front) => Ok(View::Front),
        Ok(wire::View::Side) => Ok(View::Side),
        _ => Err(Refusal::BadEvent(format!(
            "view {value} is not VIEW_FRONT (1) or VIEW_SIDE (2)"
        ))),
    }
}

/// Previews as an Open or Resume asks for them: none without a size (or at
/// 0×0); the pipeline checks the size.
pub fn preview(
    size: Option<wire::Size>,
    kind: i32,
    mesh: bool,
    region: Option<wire::Region>,
) -> Result<Option<PreviewRequest>, Refusal> {
    let kind = match wire::PreviewKind::try_from(kind) {
        Ok(wire::PreviewKind::Unspecified | wire::PreviewKind::Jpeg) => PreviewKind::Jpeg,
        Ok(wire::PreviewKind::WarpField) => PreviewKind::WarpField,
        Err(_) => {
            return Err(Refusal::BadEvent(format!(
                "preview kind {kind} is not PREVIEW_KIND_JPEG (1) or PREVIEW_KIND_WARP_FIELD (2)"
            )));
        }
    };
    let region = region.map(|r| [r.x0, r.y0, r.x1, r.y1]);
    if let Some(r @ [x0, y0, x1, y1]) = region
        && !(r.iter().all(|c| c.is_finite()) && x0 < x1 && y0 < y1)
    {
        return Err(Refusal::BadEvent(format!(
            "preview region {r:?} must be finite with x0 < x1 and y0 < y1"
        )));
    }
    Ok(size.filter(|s| s.width != 0 || s.height != 0).map(|s| PreviewRequest {
        width: s.width,
        height: s.height,
        kind,
        mesh,
        region,
    }))
}

/// The preview's JPEG bytes and warp field as the wire carries them.
fn preview_parts(preview: &Preview) -> (Vec<u8>, Option<wire::WarpField>) {
    match preview {
        Preview::None => (Vec::new(), None),
        Preview::Jpeg(bytes) => (bytes.clone(), None),
        Preview::Field(f) => (
            Vec::new(),
            Some(wire::WarpField {
                x0: f.region.x0 as f32,
                y0: f.region.y0 as f32,
                x1: f.region.x1 as f32,
                y1: f.region.y1 as f32,
                columns: u32::try_from(f.columns).unwrap_or(u32::MAX),
                rows: u32::try_from(f.rows).unwrap_or(u32::MAX),
                displacement: f.displacement.iter().flat_map(|d| d.map(|c| c as f32)).collect(),
            }),
        ),
    }
}

/// An Auto's strength, checked as the session format checks it.
pub fn auto_strength(strength: f64) -> Result<f64, Refusal> {
    if caric_session::is_auto_strength(strength) {
        Ok(strength)
    } else {
        Err(Refusal::BadEvent(format!(
            "auto strength {strength} must be from 0 to {}",
            caric_session::MAX_AUTO_STRENGTH
        )))
    }
}

/// A SetExpression's scores, checked as the session format checks them.
pub fn expression_scores(scores: &HashMap<String, f64>) -> Result<Vec<(RigShape, f32)>, Refusal> {
    let sorted: BTreeMap<String, f64> = scores.iter().map(|(k, &v)| (k.clone(), v)).collect();
    if let Some(why) = caric_session::expression_weights_error(&sorted) {
        return Err(Refusal::BadEvent(why));
    }
    Ok(sorted
        .iter()
        .filter_map(|(name, &w)| RigShape::from_name(name).map(|s| (s, w as f32)))
        .collect())
}

pub fn tool(value: i32) -> Result<Tool, Refusal> {
    match wire::Tool::try_from(value) {
        Ok(wire::Tool::Erase) => Ok(Tool::Erase),
        Ok(wire::Tool::Draw) => Ok(Tool::Draw),
        _ => Err(Refusal::BadEvent(format!(
            "tool {value} is not TOOL_ERASE (1) or TOOL_DRAW (2)"
        ))),
    }
}

/// An EarEdit's outlines; both empty: no ear edit. The pipeline checks
/// the points.
pub fn ear(e: &wire::EarEdit) -> Option<EarOutlines> {
    let points = |p: &[wire::Point]| p.iter().map(|p| [p.x, p.y]).collect();
    (!e.traced.is_empty() || !e.redrawn.is_empty()).then(|| EarOutlines {
        traced: points(&e.traced),
        redrawn: points(&e.redrawn),
    })
}

/// The sketch engine checks the values (finite, in the view, time order).
pub fn sample(s: &wire::PenSample) -> PenSample {
    PenSample {
        x: s.x,
        y: s.y,
        pressure: s.pressure,
        t_ms: s.t_ms,
    }
}

fn wire_view(view: View) -> wire::View {
    match view {
        View::Front => wire::View::Front,
        View::Side => wire::View::Side,
    }
}

fn view_curves(view: View, curves: &FeatureCurves) -> wire::ViewCurves {
    let curves = curves
        .curves
        .iter()
        .map(|(name, c)| wire::Curve {
            name: (*name).into(),
            closed: c.closed,
            xy: c.points.concat(),
        })
        .collect();
    wire::ViewCurves {
        view: wire_view(view).into(),
        curves,
    }
}

fn timings(u: &Update) -> Vec<wire::StageTiming> {
    u.stage_timings()
        .into_iter()
        .map(|(stage, ms)| wire::StageTiming {
            stage: stage.name().into(),
            ms,
        })
        .collect()
}

/// The face an Open names: its index, or its box where one is given, which
/// must be a finite box of positive size.
pub fn face_choice(open: &wire::Open) -> Result<FaceChoice, Refusal> {
    let index = usize::try_from(open.face_index).unwrap_or(usize::MAX);
    let Some(b) = &open.face_box else {
        return Ok(FaceChoice { index, bbox: None });
    };
    let bbox = [b.x, b.y, b.x + b.width, b.y + b.height];
    if !(bbox.iter().all(|v| v.is_finite()) && b.width > 0.0 && b.height > 0.0) {
        return Err(Refusal::BadEvent(format!(
            "face_box {b:?} is not a finite box of positive size"
        )));
    }
    Ok(FaceChoice {
        index,
        bbox: Some(bbox),
    })
}

pub fn opened(o: &Opened) -> wire::ServerEvent {
    let faces = o
        .face
        .faces
        .iter()
        .map(|&([x0, y0, x1, y1], score)| wire::Face {
            x: x0,
            y: y0,
            width: x1 - x0,
            height: y1 - y0,
            score,
        })
        .collect();
    let (preview_jpeg, warp) = preview_parts(&o.update.preview);
    let opened = wire::Opened {
        session_id: o.id.to_string(),
        photo_size: Some(wire::Size {
            width: o.face.width,
            height: o.face.height,
        }),
        faces,
        front: Some(view_curves(View::Front, &o.update.front)),
        side: Some(view_curves(View::Side, &o.update.side)),
        token: o.token.to_string(),
        edits: o.edits,
        face_index: u32::try_from(o.face.chosen).unwrap_or(u32::MAX),
        preview_jpeg,
        warp,
        mesh: o.mesh.as_ref().map(|m| wire::FaceMesh {
            triangles: m.triangles.clone(),
            photo_xyz: m.photo_xyz.clone(),
            axes: m.axes.to_vec(),
            centre: m.centre.to_vec(),
            px_per_mm: m.px_per_mm,
        }),
        mesh_xyz: o.update.mesh_xyz.clone().unwrap_or_default(),
        mouth_filled: o.update.mouth_filled,
        view: wire_view(o.choices.view).into(),
        mouth_template: o.choices.mouth.clone(),
        ear: o.choices.ear.as_ref().map(|ear| {
            let points = |p: &[[f32; 2]]| p.iter().map(|&[x, y]| wire::Point { x, y }).collect();
            wire::EarEdit {
                traced: points(&ear.traced),
                redrawn: points(&ear.redrawn),
            }
        }),
    };
    wire::ServerEvent {
        event: Some(Event::Opened(opened)),
    }
}

/// The answer to an accepted edit, event `event_index`.
pub fn updated(event_index: u64, applied: &Applied) -> wire::ServerEvent {
    let updated = match applied {
        Applied::Superseded => wire::Updated {
            event_index,
            superseded: true,
            ..Default::default()
        },
        Applied::Updated(u) => {
            let (preview_jpeg, warp) = preview_parts(&u.preview);
            wire::Updated {
                event_index,
                front: Some(view_curves(View::Front, &u.front)),
                side: Some(view_curves(View::Side, &u.side)),
                preview_jpeg,
                timings: timings(u),
                superseded: false,
                preview_dropped: false,
                warp,
                mesh_xyz: u.mesh_xyz.clone().unwrap_or_default(),
                mouth_filled: u.mouth_filled,
            }
        }
    };
    wire::ServerEvent {
        event: Some(Event::Updated(updated)),
    }
}
