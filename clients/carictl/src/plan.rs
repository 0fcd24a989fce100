//! A recorded session as a tablet sends it: each edit (a stroke, a view
//! switch, an undo, a redo, a mouth, an ear) as wire events with the time
//! each goes out, pen samples batched the way a tablet flushes them. The
//! script's exaggerations are not sent: the daemon decides its own.

use caric_session::{EarOutlines, Event as Recorded, PenSample, RecordedStroke, SessionScript, Tool, View};
use caric_wire::v1 as wire;
use caric_wire::v1::client_event::Event;

/// What a client event is, for what is printed about it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Open,
    StrokeBegin,
    StrokeMove,
    StrokeEnd,
    SetView,
    Undo,
    Redo,
    Mouth,
    Ear,
    Auto,
    Expression,
}

impl Kind {
    /// The event's name as printed (the oneof field's name).
    pub fn name(self) -> &'static str {
        match self {
            Kind::Open => "open",
            Kind::StrokeBegin => "stroke_begin",
            Kind::StrokeMove => "stroke_move",
            Kind::StrokeEnd => "stroke_end",
            Kind::SetView => "view",
            Kind::Undo => "undo",
            Kind::Redo => "redo",
            Kind::Mouth => "mouth_template",
            Kind::Ear => "ear_edit",
            Kind::Auto => "auto",
            Kind::Expression => "set_expression",
        }
    }

    /// Whether the daemon answers it even when it is accepted (pen-down and
    /// moves are answered only when refused).
    pub fn always_answered(self) -> bool {
        !matches!(self, Kind::StrokeBegin | Kind::StrokeMove)
    }
}

/// One client event and when it goes out: ms after its edit starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Timed {
    pub at_ms: f64,
    pub kind: Kind,
    pub event: Event,
}

/// One edit: the events up to the one its answer names.
#[derive(Debug, Clone, PartialEq)]
pub struct Edit {
    /// When the edit started in the recorded session, ms.
    pub start_ms: f64,
    /// At least one, in sending order, `at_ms` non-decreasing.
    pub events: Vec<Timed>,
}

/// The script's edits; see [`edit`].
pub fn edits(script: &SessionScript, batch_ms: f64) -> Vec<Edit> {
    script.events.iter().filter_map(|event| edit(event, batch_ms)).collect()
}

/// One recorded event as an edit (`None` for an exaggeration, which is not
/// sent); the samples of a stroke after its first go out in batches
/// spanning less than `batch_ms` each (0: one sample a batch).
pub fn edit(event: &Recorded, batch_ms: f64) -> Option<Edit> {
    Some(match event {
        Recorded::Stroke(stroke) => stroke_edit(stroke, batch_ms),
        &Recorded::View { t, view } => single(
            t,
            Kind::SetView,
            Event::SetView(wire::SetView {
                view: wire_view(view).into(),
            }),
        ),
        &Recorded::Undo { t } => single(t, Kind::Undo, Event::Undo(wire::Undo {})),
        &Recorded::Redo { t } => single(t, Kind::Redo, Event::Redo(wire::Redo {})),
        Recorded::Mouth { t, template } => {
            let id = template.clone().unwrap_or_default();
            single(*t, Kind::Mouth, Event::MouthTemplate(wire::MouthTemplate { id }))
        }
        Recorded::Ear { t, outlines } => single(*t, Kind::Ear, Event::EarEdit(wire_ear(outlines.as_ref()))),
        &Recorded::Auto { t, strength } => single(t, Kind::Auto, Event::Auto(wire::Auto { strength })),
        Recorded::Expression { t, weights } => single(
            *t,
            Kind::Expression,
            Event::SetExpression(wire::SetExpression {
                scores: weights.iter().map(|(k, &v)| (k.clone(), v)).collect(),
            }),
        ),
        Recorded::Exaggerate { .. } => return None,
    })
}

/// An ear edit as the wire's: both outlines empty for none.
fn wire_ear(outlines: Option<&EarOutlines>) -> wire::EarEdit {
    let points = |ps: &[[f32; 2]]| ps.iter().map(|&[x, y]| wire::Point { x, y }).collect();
    outlines.map_or_else(wire::EarEdit::default, |o| wire::EarEdit {
        traced: points(&o.traced),
        redrawn: points(&o.redrawn),
    })
}

fn single(t: f64, kind: Kind, event: Event) -> Edit {
    Edit {
        start_ms: t,
        events: vec![Timed {
            at_ms: 0.0,
            kind,
            event,
        }],
    }
}

/// A stroke as pen-down with its first sample, moves, and pen-up with the
/// last batch: each batch goes out at its last sample's time, pen-up at the
/// stroke's end.
fn stroke_edit(stroke: &RecordedStroke, batch_ms: f64) -> Edit {
    let t0 = stroke.t_begin;
    // The format gives every stroke a sample; one without is sent as it
    // is, for the daemon to refuse.
    let (first, rest) = stroke
        .samples
        .split_first()
        .map_or((None, &[][..]), |(f, r)| (Some(f), r));
    let mut events = vec![Timed {
        at_ms: first.map_or(0.0, |f| f.t_ms - t0),
        kind: Kind::StrokeBegin,
        event: Event::StrokeBegin(wire::StrokeBegin {
            tool: wire_tool(stroke.tool).into(),
            view: wire_view(stroke.view).into(),
            sample: first.map(sample),
        }),
    }];
    let mut batches: Vec<Vec<&PenSample>> = Vec::new();
    for s in rest {
        match batches.last_mut() {
            Some(batch) if s.t_ms < batch[0].t_ms + batch_ms => batch.push(s),
            _ => batches.push(vec![s]),
        }
    }
    let last = batches.pop().unwrap_or_default();
    for batch in batches {
        let at_ms = batch[batch.len() - 1].t_ms - t0;
        let samples = batch.into_iter().map(sample).collect();
        events.push(Timed {
            at_ms,
            kind: Kind::StrokeMove,
            event: Event::StrokeMove(wire::StrokeMove { samples }),
        });
    }
    let samples = last.into_iter().map(sample).collect();
    let end = Timed {
        at_ms: stroke.t_end - t0,
        kind: Kind::StrokeEnd,
        event: Event::StrokeEnd(wire::StrokeEnd { samples }),
    };
    events.push(end);
    Edit { start_ms: t0, events }
}

/// `stroke` with its samples retimed `1000 / rate` ms apart from its start
/// (a tablet sampling at `rate` Hz), the points unchanged.
pub fn retimed(stroke: &RecordedStroke, rate: f64) -> RecordedStroke {
    let mut out = stroke.clone();
    for (i, s) in out.samples.iter_mut().enumerate() {
        s.t_ms = stroke.t_begin + i as f64 * 1000.0 / rate;
    }
    out.t_end = out.samples.last().map_or(out.t_begin, |s| s.t_ms);
    out
}

fn sample(s: &PenSample) -> wire::PenSample {
    wire::PenSample {
        x: s.x,
        y: s.y,
        pressure: s.pressure,
        t_ms: s.t_ms,
    }
}

/// The format's view as the wire's.
pub fn wire_view(view: View) -> wire::View {
    match view {
        View::Front => wire::View::Front,
        View::Side => wire::View::Side,
    }
}

fn wire_tool(tool: Tool) -> wire::Tool {
    match tool {
        Tool::Erase => wire::Tool::Erase,
        Tool::Draw => wire::Tool::Draw,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stroke(times: &[f64]) -> RecordedStroke {
        let samples = times
            .iter()
            .enumerate()
            .map(|(i, &t_ms)| PenSample {
                t_ms,
                x: i as f32,
                y: 2.0 * i as f32,
                pressure: 0.5,
            })
            .collect();
        RecordedStroke {
            tool: Tool::Draw,
            view: View::Side,
            t_begin: 100.0,
            t_end: times[times.len() - 1] + 4.0,
            samples,
        }
    }

    /// Every sample's x, in the order sent.
    fn xs(edit: &Edit) -> Vec<f32> {
        edit.events
            .iter()
            .flat_map(|t| match &t.event {
                Event::StrokeBegin(b) => vec![b.sample.unwrap().x],
                Event::StrokeMove(m) => m.samples.iter().map(|s| s.x).collect(),
                Event::StrokeEnd(e) => e.samples.iter().map(|s| s.x).collect(),
                other => panic!("{other:?} in a stroke"),
            })
            .collect()
    }

    #[test]
    fn a_stroke_is_begin_batches_and_end_with_every_sample_once_in_order() {
        let s = stroke(&[100.0, 103.0, 106.0, 110.0, 116.0, 125.0, 130.0]);
        let e = stroke_edit(&s, 8.0);
        let kinds: Vec<Kind> = e.events.iter().map(|t| t.kind).collect();
        // 103..110 (under 8 ms from 103), 116 alone, 125..130 with the pen-up.
        assert_eq!(
            kinds,
            [Kind::StrokeBegin, Kind::StrokeMove, Kind::StrokeMove, Kind::StrokeEnd]
        );
        assert_eq!(xs(&e), [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let at: Vec<f64> = e.events.iter().map(|t| t.at_ms).collect();
        assert_eq!(at, [0.0, 10.0, 16.0, 34.0]);
        let Event::StrokeBegin(b) = &e.events[0].event else {
            panic!()
        };
        assert_eq!(
            (b.view(), b.tool(), b.sample.unwrap().t_ms),
            (wire::View::Side, wire::Tool::Draw, 100.0)
        );
    }

    #[test]
    fn batch_zero_sends_one_sample_a_move_and_a_lone_sample_ends_empty() {
        let e = stroke_edit(&stroke(&[100.0, 101.0, 102.0, 103.0]), 0.0);
        let sizes: Vec<usize> = e.events[1..]
            .iter()
            .map(|t| {
                xs(&Edit {
                    start_ms: 0.0,
                    events: vec![t.clone()],
                })
                .len()
            })
            .collect();
        assert_eq!(sizes, [1, 1, 1]);
        assert_eq!(e.events.last().unwrap().kind, Kind::StrokeEnd);
        let one = stroke_edit(&stroke(&[100.0]), 8.0);
        assert_eq!(
            one.events.iter().map(|t| t.kind).collect::<Vec<_>>(),
            [Kind::StrokeBegin, Kind::StrokeEnd]
        );
        assert_eq!(xs(&one), [0.0]);
        // No sample (not a valid script): sent without, not a panic.
        let mut none = stroke(&[100.0]);
        none.samples.clear();
        let e = stroke_edit(&none, 8.0);
        assert!(matches!(&e.events[0].event, Event::StrokeBegin(b) if b.sample.is_none()));
        assert_eq!(e.events.len(), 2);
    }

    #[test]
    fn retiming_spaces_samples_at_the_rate_and_keeps_the_points() {
        let s = stroke(&[100.0, 110.0, 120.0, 130.0]);
        let r = retimed(&s, 125.0);
        assert_eq!(
            r.samples.iter().map(|s| s.t_ms).collect::<Vec<_>>(),
            [100.0, 108.0, 116.0, 124.0]
        );
        assert_eq!(r.t_end, 124.0);
        assert!(
            r.samples
                .iter()
                .zip(&s.samples)
                .all(|(a, b)| (a.x, a.y, a.pressure) == (b.x, b.y, b.pressure))
        );
    }
}
