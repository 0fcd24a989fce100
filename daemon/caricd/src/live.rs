//! A live session: its pipeline state and its journal, which travel
//! together to the blocking threads. This module owns the order an edit
//! goes through — applied, journalled (durable), then exaggerated — and
//! the replay of a journal at start; `pipeline` computes, `journal` writes.

use std::time::Instant;

use caric_session::{Event, RecordedStroke};
use caric_stages::FaceChoice;
use caric_stages::refinement::AUTO_MOUTH;
use caric_stages::session::SessionEvent;

use crate::error::{JOURNAL_FAILED, Refusal};
use crate::journal::{self, SessionJournal};
use crate::pipeline::{Applied, DrawEdit, DrawSession, OpenedFace, Pipeline, SessionLimits, Update, encode_update};

pub struct LiveSession {
    pub draw: Box<DrawSession>,
    pub journal: SessionJournal,
}

impl LiveSession {
    /// Applies a batch of edits in order (each refused one changes
    /// nothing) and exaggerates once, after the newest accepted; the
    /// accepted ones are journalled before any is answered, and if their
    /// journal fails they are taken back and refused. One answer per edit,
    /// in order.
    pub fn apply_batch(
        &mut self,
        pipeline: &Pipeline,
        edits: &[(u64, DrawEdit)],
    ) -> Vec<(u64, Result<Applied, Refusal>)> {
        let LiveSession { draw, journal } = self;
        let mut answers = Vec::with_capacity(edits.len());
        let mut events = Vec::new();
        let before = draw.mark();
        let mut bytes = journal.bytes();
        let mut sketched = false;
        let SessionLimits {
            max_edits,
            max_journal_bytes,
        } = pipeline.session_limits();
        let mut previewed = false;
        for (index, edit) in edits {
            // A preview's change is not journalled (nor counted).
            let Some(event) = recorded(edit) else {
                let applied = pipeline.edit(draw, edit);
                previewed |= applied.is_ok();
                answers.push((*index, applied.map(|()| Applied::Superseded)));
                continue;
            };
            // Over a session's limits an edit is refused before it is applied.
            let size = SessionJournal::size_of(&event);
            let applied = if journal.count() + events.len() as u64 >= max_edits {
                Err(Refusal::Limit(format!("a session takes at most {max_edits} edits")))
            } else if bytes + size > max_journal_bytes {
                Err(Refusal::Limit(format!(
                    "a session's journal takes at most {} MiB of edits",
                    max_journal_bytes >> 20
                )))
            } else {
                pipeline.edit(draw, edit)
            };
            match applied {
                Ok(()) => {
                    sketched |= matches!(edit, DrawEdit::Sketch(_));
                    bytes += size;
                    events.push(event);
                    answers.push((*index, Ok(Applied::Superseded)));
                }
                Err(e) => answers.push((*index, Err(e))),
            }
        }
        if events.is_empty() && !previewed {
            return answers;
        }
        if sketched {
            events.push(Event::Exaggerate { t: 0.0 });
        }
        let newest = answers
            .iter()
            .rposition(|(_, a)| a.is_ok())
            .expect("an edit was accepted");
        let t = Instant::now();
        if let Err(e) = journal.append(&events) {
            // Not durable, so not accepted: the edits are taken back, and
            // each is refused.
            tracing::error!("journal: {e}");
            let rewound = draw.rewind(before);
            for (_, answer) in answers.iter_mut().filter(|(_, a)| a.is_ok()) {
                *answer = Err(Refusal::Internal(match &rewound {
                    Ok(()) => JOURNAL_FAILED.into(),
                    Err(e) => format!("{JOURNAL_FAILED}; {e}"),
                }));
            }
            return answers;
        }
        let journal_ms = (!events.is_empty()).then(|| t.elapsed().as_secs_f64() * 1e3);
        let result = (|| {
            if sketched {
                draw.session.exaggerate()?;
            }
            Ok(Update {
                journal_ms,
                ..encode_update(draw)?
            })
        })();
        answers[newest].1 = result.map(Applied::Updated);
        answers
    }
}

/// Restores a journalled session: opens its photo and replays its
/// script, exaggerating where it did. An edit the replay refuses means the
/// journal is not the session's.
pub fn restore(
    pipeline: &Pipeline,
    restored: &journal::JournalledSession,
) -> Result<(Box<DrawSession>, OpenedFace), Refusal> {
    let script = &restored.script;
    let choice = FaceChoice {
        index: script.face,
        bbox: script.face_box,
    };
    let (mut draw, face, _) = pipeline.open(&restored.photo, &choice, None)?;
    let replayed = draw.session.replay(script);
    if let Some((line, e)) = replayed.refused.first() {
        return Err(Refusal::Internal(format!(
            "the journal's line {line} was refused on replay: {e}"
        )));
    }
    let mouth = replayed.mouth.unwrap_or_else(|| AUTO_MOUTH.to_string());
    pipeline.edit(&mut draw, &DrawEdit::Mouth(mouth))?;
    pipeline.edit(&mut draw, &DrawEdit::Ear(replayed.ear))?;
    draw.set_preview(restored.meta.preview())?;
    Ok((draw, face))
}

/// `edit` as the journal records it (its times are the journal's to set);
/// `None` for what is not journalled.
fn recorded(edit: &DrawEdit) -> Option<Event> {
    let t = 0.0;
    Some(match edit {
        DrawEdit::Preview(_) => return None,
        DrawEdit::Mouth(id) => Event::Mouth {
            t,
            template: (!id.is_empty()).then(|| id.clone()),
        },
        DrawEdit::Ear(ear) => Event::Ear {
            t,
            outlines: ear.clone(),
        },
        DrawEdit::Sketch(SessionEvent::Stroke { view, stroke }) => Event::Stroke(RecordedStroke {
            tool: stroke.tool,
            view: *view,
            t_begin: t,
            t_end: t,
            samples: stroke.samples.clone(),
        }),
        DrawEdit::Sketch(SessionEvent::SwitchView(view)) => Event::View { t, view: *view },
        DrawEdit::Sketch(SessionEvent::Undo) => Event::Undo { t },
        DrawEdit::Sketch(SessionEvent::Redo) => Event::Redo { t },
        DrawEdit::Sketch(SessionEvent::Auto { strength }) => Event::Auto { t, strength: *strength },
        DrawEdit::Sketch(SessionEvent::Expression { scores }) => Event::Expression {
            t,
            weights: scores
                .iter()
                .map(|&(s, w)| (s.name().to_string(), f64::from(w)))
                .collect(),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::journal::{ClientMeta, Journal, JournalFace};
    use crate::key::Key;
    use caric_stages::sketch::{PenSample, Stroke, Tool, View};

    /// An erase stroke along points `from..to` of the front view's jaw line.
    fn erase(draw: &DrawSession, from: usize, to: usize) -> DrawEdit {
        let curves = draw.session.curves(View::Front);
        let points = &curves.curves[0].1.points[from..to];
        let samples = points
            .iter()
            .enumerate()
            .map(|(i, p)| PenSample {
                x: p[0],
                y: p[1],
                pressure: 0.5,
                t_ms: 16.0 * i as f64,
            })
            .collect();
        DrawEdit::Sketch(SessionEvent::Stroke {
            view: View::Front,
            stroke: Stroke {
                tool: Tool::Erase,
                samples,
            },
        })
    }

    #[test]
    fn edits_whose_journal_fails_are_taken_back_and_refused() {
        let pipeline = Pipeline::load(&Config::default()).unwrap();
        let photo = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/obama.jpg")).unwrap();
        let (draw, _, _) = pipeline
            .open(&photo, &FaceChoice { index: 0, bbox: None }, None)
            .unwrap();
        let root = crate::journal::tests::scratch("live");
        let meta = ClientMeta::new("t".into(), None);
        let face = JournalFace {
            index: 0,
            bbox: [0.0, 0.0, 1.0, 1.0],
        };
        let journal = Journal::open(&root)
            .unwrap()
            .create(Key::random().unwrap(), &meta, &photo, face)
            .unwrap();
        let mut live = LiveSession { draw, journal };

        let first = erase(&live.draw, 2, 8);
        let answers = live.apply_batch(&pipeline, &[(0, first)]);
        assert!(matches!(answers[0].1, Ok(Applied::Updated(_))));
        let state = |draw: &DrawSession| {
            (
                draw.session.sketch(View::Front).curves(),
                draw.session.mesh().to_vec(),
                draw.choices(),
            )
        };
        let accepted = state(&live.draw);

        // A batch the disk cannot take: a stroke, two undos (of it and of
        // the accepted one), a mouth.
        live.journal.on_full_disk(1, false);
        let undo = || DrawEdit::Sketch(SessionEvent::Undo);
        let batch = [
            (1, erase(&live.draw, 10, 16)),
            (2, undo()),
            (3, undo()),
            (4, DrawEdit::Mouth("obama".into())),
        ];
        let answers = live.apply_batch(&pipeline, &batch);
        for (index, answer) in &answers {
            let Err(e) = answer else {
                panic!("edit {index} accepted without its journal")
            };
            assert!(e.to_string().contains(JOURNAL_FAILED), "edit {index}: {e}");
        }
        assert!(
            state(&live.draw) == accepted,
            "the refused edits changed nothing, the mouth included"
        );
        assert_eq!(live.journal.count(), 1);

        // The history is the accepted one: the first stroke can be undone
        // once, and nothing redone.
        let front = |draw: &DrawSession| {
            (
                draw.session.sketch(View::Front).can_undo(),
                draw.session.sketch(View::Front).can_redo(),
            )
        };
        assert_eq!(front(&live.draw), (true, false));
        let answers = live.apply_batch(&pipeline, &[(5, undo())]);
        assert!(answers[0].1.is_ok());
        assert_eq!(front(&live.draw), (false, true));
        assert_eq!(live.journal.count(), 2);
        std::fs::remove_dir_all(root).unwrap();
    }
}
