//! Between the wire's messages and the pipeline's types: client fields
//! checked into domain values, results written as server events.

use caric_stages::refinement::EarOutlines;
use caric_stages::sketch::{FeatureCurves, PenSample, Tool, View};
use caric_wire::v1 as wire;
use caric_wire::v1::server_event::Event;

use crate::error::Refusal;
use crate::hub::Opened;
use crate::pipeline::{Applied, Update};

pub fn view(value: i32) -> Result<View, Refusal> {
    match wire::View::try_from(value) {
        Ok(wire::View::Front) => Ok(View::Front),
        Ok(wire::View::Side) => Ok(View::Side),
        _ => Err(Refusal::BadEvent(format!("view {value} is not VIEW_FRONT (1) or VIEW_SIDE (2)"))),
    }
}

pub fn tool(value: i32) -> Result<Tool, Refusal> {
    match wire::Tool::try_from(value) {
        Ok(wire::Tool::Erase) => Ok(Tool::Erase),
        Ok(wire::Tool::Draw) => Ok(Tool::Draw),
        _ => Err(Refusal::BadEvent(format!("tool {value} is not TOOL_ERASE (1) or TOOL_DRAW (2)"))),
    }
}

/// An EarEdit's outlines; both empty: no ear edit. The pipeline checks
/// the points.
pub fn ear(e: &wire::EarEdit) -> Option<EarOutlines> {
    let points = |p: &[wire::Point]| p.iter().map(|p| [p.x, p.y]).collect();
    (!e.traced.is_empty() || !e.redrawn.is_empty()).then(|| EarOutlines { traced: points(&e.traced), redrawn: points(&e.redrawn) })
}

/// The sketch engine checks the values (finite, in the view, time order).
pub fn sample(s: &wire::PenSample) -> PenSample {
    PenSample { x: s.x, y: s.y, pressure: s.pressure, t_ms: s.t_ms }
}

fn view_curves(view: View, curves: &FeatureCurves) -> wire::ViewCurves {
    let wire_view = match view {
        View::Front => wire::View::Front,
        View::Side => wire::View::Side,
    };
    let curves = curves
        .curves
        .iter()
        .map(|(name, c)| wire::Curve { name: (*name).into(), closed: c.closed, xy: c.points.concat() })
        .collect();
    wire::ViewCurves { view: wire_view.into(), curves }
}

fn timings(u: &Update) -> Vec<wire::StageTiming> {
    u.stage_timings().into_iter().map(|(stage, ms)| wire::StageTiming { stage: stage.into(), ms }).collect()
}

pub fn opened(o: &Opened) -> wire::ServerEvent {
    let faces = o
        .face
        .faces
        .iter()
        .map(|&([x0, y0, x1, y1], score)| wire::Face { x: x0, y: y0, width: x1 - x0, height: y1 - y0, score })
        .collect();
    let opened = wire::Opened {
        session_id: o.id.to_string(),
        photo_size: Some(wire::Size { width: o.face.width, height: o.face.height }),
        faces,
        front: Some(view_curves(View::Front, &o.update.front)),
        side: Some(view_curves(View::Side, &o.update.side)),
        token: o.token.to_string(),
        edits: o.edits,
    };
    wire::ServerEvent { event: Some(Event::Opened(opened)) }
}

/// The answer to an accepted edit, event `event_index`.
pub fn updated(event_index: u64, applied: &Applied) -> wire::ServerEvent {
    let updated = match applied {
        Applied::Superseded => wire::Updated { event_index, superseded: true, ..Default::default() },
        Applied::Updated(u) => wire::Updated {
            event_index,
            front: Some(view_curves(View::Front, &u.front)),
            side: Some(view_curves(View::Side, &u.side)),
            preview_jpeg: u.preview_jpeg.clone(),
            timings: timings(u),
            superseded: false,
            preview_dropped: false,
        },
    };
    wire::ServerEvent { event: Some(Event::Updated(updated)) }
}
