//! One drawing stream (a `Draw` call, or an `Attach` call fed by `Send`):
//! events in order, checked at the edge, strokes assembled from their
//! samples, each edit queued at the hub without waiting for the one before,
//! and every answer sent in the order of the events it answers.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use caric_stages::session::SessionEvent;
use caric_stages::sketch::{Stroke, View};
use caric_wire::v1::client_event::Event;
use caric_wire::v1::server_event::Event as Out;
use caric_wire::v1::{ClientEvent, ServerEvent, open};
use tokio::sync::mpsc;
use tokio_stream::{Stream, StreamExt};
use tonic::Status;

use crate::convert;
use crate::error::{CallError, Refusal};
use crate::hub::{Answer, Attachment, Hub, Observed, Opened, PhotoSource};
use crate::key::Key;
use crate::pipeline::DrawEdit;

/// The per-stream limits.
#[derive(Debug, Clone, Copy)]
pub struct DrawLimits {
    pub max_events: u64,
    pub max_stroke_samples: usize,
    pub idle_timeout: Duration,
}

/// Where a stream's answers go, bounded: a client that reads too slowly
/// loses preview frames, and then holds up its own stream.
pub type Outbox = mpsc::Sender<Result<ServerEvent, Status>>;

/// Serves one stream until it ends. `mailbox`: for an Attach stream, the
/// sender Send delivers to (`inbound` is its receiver).
pub async fn serve(
    hub: Hub,
    limits: DrawLimits,
    peer: String,
    mut inbound: impl Stream<Item = Result<ClientEvent, Status>> + Unpin,
    mailbox: Option<mpsc::Sender<ClientEvent>>,
    out: Outbox,
) {
    let mut stream = DrawStream {
        hub,
        limits,
        peer,
        mailbox,
        session: None,
        answers: None,
        stroke: None,
        events: 0,
        pending: VecDeque::new(),
        ending: false,
    };
    let result = stream.run(&mut inbound, &out).await;
    if let Some((id, serial)) = stream.session {
        // Only End ends the session; a stream that stopped any other way
        // (closed, cancelled, timed out, broken) leaves it to be resumed.
        let ended = result.is_ok() && stream.ending;
        stream.hub.detach(id, serial, ended).await;
        tracing::info!(session = ?id, events = stream.events, "{}", if ended { "closed" } else { "detached" });
    }
    if let Err(Some(status)) = result {
        let _ = out.send(Err(status)).await;
    }
}

/// An answered event, waiting for the events before it to be answered.
struct Pending {
    index: u64,
    received: Instant,
    answer: Option<ServerEvent>,
}

struct DrawStream {
    hub: Hub,
    limits: DrawLimits,
    peer: String,
    mailbox: Option<mpsc::Sender<ClientEvent>>,
    /// The session and this stream's attachment serial.
    session: Option<(Key, u64)>,
    answers: Option<mpsc::UnboundedReceiver<Answer>>,
    /// The stroke being drawn, and its view.
    stroke: Option<(View, Stroke)>,
    /// Events received so far (the next one's index).
    events: u64,
    /// Events to be answered, in order.
    pending: VecDeque<Pending>,
    /// End was received: nothing more is read, and once every answer is out
    /// the session ends.
    ending: bool,
}

impl DrawStream {
    /// `Ok` when the client sent End or closed its side and every answer
    /// went out;
    /// `Err(None)` when the client went away, `Err(Some(status))` to end the
    /// call with that status.
    async fn run(
        &mut self,
        inbound: &mut (impl Stream<Item = Result<ClientEvent, Status>> + Unpin),
        out: &Outbox,
    ) -> Result<(), Option<Status>> {
        let idle = self.limits.idle_timeout;
        let mut deadline = tokio::time::Instant::now() + idle;
        let mut reading = true;
        loop {
            if !reading && self.pending.is_empty() {
                return Ok(());
            }
            tokio::select! {
                next = inbound.next(), if reading => match next {
                    None => reading = false,
                    // A message over the size limit, or the stream broke:
                    // the client hears which, if it is still there.
                    Some(Err(status)) => {
                        tracing::debug!("the stream broke: {status}");
                        return Err(Some(status));
                    }
                    Some(Ok(event)) => {
                        deadline = tokio::time::Instant::now() + idle;
                        self.receive(event).await.map_err(|e| Some(e.into()))?;
                        reading = !self.ending;
                    }
                },
                answer = next_answer(&mut self.answers) => match answer {
                    Some(answer) => self.answered(answer),
                    // The hub let go of this stream: the session was resumed
                    // on another, or lost.
                    None => return Err(Some(Status::aborted("the session was taken up by another stream (Resume), or lost"))),
                },
                () = tokio::time::sleep_until(deadline), if reading => return Err(Some(CallError::Idle(idle).into())),
                () = out.closed() => return Err(None),
            }
            self.flush(out).await.map_err(|()| None)?;
        }
    }

    /// Handles event `self.events`: answered at once, queued at the hub, or
    /// (pen-down and moves) not answered unless refused.
    async fn receive(&mut self, event: ClientEvent) -> Result<(), CallError> {
        let index = self.events;
        self.events += 1;
        let received = Instant::now();
        // End is never over a limit: a client can always let go.
        let ends = matches!(event.event, Some(Event::End(_)));
        let result = if index >= self.limits.max_events && !ends {
            Err(Refusal::Limit(format!(
                "a stream takes at most {} events",
                self.limits.max_events
            )))
        } else {
            self.handle(event).await?
        };
        let id = self.session.map(|(id, _)| id);
        self.hub
            .observe(
                id,
                Observed::Event {
                    drawing: self.stroke.is_some(),
                },
            )
            .await;
        let answer = match result {
            Ok(Handled::Quiet) => return Ok(()),
            Ok(Handled::End) => {
                self.ending = true;
                return Ok(());
            }
            Ok(Handled::Answer(event)) => Some(*event),
            Ok(Handled::Edit(edit)) => {
                let (id, serial) = self
                    .session
                    .ok_or(CallError::Internal("an edit without a session".into()))?;
                self.hub.submit(id, serial, index, edit).await?;
                None
            }
            Err(refusal) => {
                tracing::debug!(session = ?id, index, "refused: {refusal}");
                self.hub.observe(id, Observed::Refused).await;
                Some(refusal.to_event(index))
            }
        };
        self.pending.push_back(Pending {
            index,
            received,
            answer,
        });
        Ok(())
    }

    fn answered(&mut self, answer: Answer) {
        let event = match &answer.result {
            Ok(applied) => convert::updated(answer.index, applied),
            Err(refusal) => refusal.to_event(answer.index),
        };
        if let Some(p) = self.pending.iter_mut().find(|p| p.index == answer.index) {
            p.answer = Some(event);
        }
    }

    /// Sends the answers that are next in order. `Err` if the client is gone.
    async fn flush(&mut self, out: &Outbox) -> Result<(), ()> {
        while self.pending.front().is_some_and(|p| p.answer.is_some()) {
            let p = self.pending.pop_front().expect("checked above");
            let mut event = p.answer.expect("checked above");
            let id = self.session.map(|(id, _)| id);
            if out.capacity() == 0
                && let Some(Out::Updated(updated)) = &mut event.event
                && (!updated.preview_jpeg.is_empty() || updated.warp.is_some())
            {
                updated.preview_jpeg = Vec::new();
                updated.warp = None;
                updated.preview_dropped = true;
                self.hub.observe(id, Observed::PreviewDrop).await;
            }
            let refused = matches!(event.event, Some(Out::Refused(_)));
            out.send(Ok(event)).await.map_err(|_| ())?;
            if !refused {
                self.hub.observe(id, Observed::RoundTrip(p.received.elapsed())).await;
            }
        }
        Ok(())
    }

    async fn handle(&mut self, event: ClientEvent) -> Result<Result<Handled, Refusal>, CallError> {
        let Some(event) = event.event else {
            return Ok(Err(Refusal::BadEvent("the event is empty".into())));
        };
        let edit = match event {
            Event::Open(open) => return self.open(open).await,
            Event::Resume(resume) => return self.resume(resume).await,
            // A stroke being drawn is dropped with the session; on a stream
            // that opened none, End just ends the stream.
            Event::End(_) => return Ok(Ok(Handled::End)),
            _ if self.session.is_none() => return Ok(Err(Refusal::NotOpen)),
            Event::StrokeBegin(begin) => return Ok(self.begin(&begin).map(|()| Handled::Quiet)),
            Event::StrokeMove(moved) => return Ok(self.extend(&moved.samples).map(|()| Handled::Quiet)),
            Event::StrokeEnd(end) => self.end(&end.samples),
            Event::SetView(v) => self
                .between_strokes()
                .and_then(|()| convert::view(v.view))
                .map(SessionEvent::SwitchView),
            Event::Undo(_) => self.between_strokes().map(|()| SessionEvent::Undo),
            Event::Auto(a) => self
                .between_strokes()
                .and_then(|()| convert::auto_strength(a.strength))
                .map(|strength| SessionEvent::Auto { strength }),
            Event::Redo(_) => self.between_strokes().map(|()| SessionEvent::Redo),
            Event::SetPreview(p) => {
                return Ok(self
                    .between_strokes()
                    .and_then(|()| convert::preview(p.size, 0, false, p.region))
                    .map(|asked| Handled::Edit(DrawEdit::Preview(asked))));
            }
            Event::SetExpression(e) => self
                .between_strokes()
                .and_then(|()| convert::expression_scores(&e.scores))
                .map(|scores| SessionEvent::Expression { scores }),
            Event::MouthTemplate(m) => {
                return Ok(self.between_strokes().map(|()| Handled::Edit(DrawEdit::Mouth(m.id))));
            }
            Event::EarEdit(e) => {
                return Ok(self
                    .between_strokes()
                    .map(|()| Handled::Edit(DrawEdit::Ear(convert::ear(&e)))));
            }
        };
        Ok(edit.map(|e| Handled::Edit(DrawEdit::Sketch(e))))
    }

    async fn open(&mut self, open: caric_wire::v1::Open) -> Result<Result<Handled, Refusal>, CallError> {
        if self.session.is_some() {
            return Ok(Err(Refusal::AlreadyOpen));
        }
        let face = match convert::face_choice(&open) {
            Ok(face) => face,
            Err(refusal) => return Ok(Err(refusal)),
        };
        let photo = match open.photo {
            Some(open::Photo::PhotoBytes(bytes)) => PhotoSource::Bytes(bytes),
            Some(open::Photo::PhotoId(id)) => PhotoSource::Uploaded(id),
            None => return Ok(Err(Refusal::BadEvent("Open needs photo_bytes or photo_id".into()))),
        };
        let preview = match convert::preview(open.preview_size, open.preview_kind, open.mesh, open.preview_region) {
            Ok(preview) => preview,
            Err(refusal) => return Ok(Err(refusal)),
        };
        let (attach, answers) = self.attachment();
        let opened = self.hub.open(photo, face, preview, attach).await?;
        Ok(opened.map(|opened| self.opened(opened, answers, "opened")))
    }

    async fn resume(&mut self, resume: caric_wire::v1::Resume) -> Result<Result<Handled, Refusal>, CallError> {
        if self.session.is_some() {
            return Ok(Err(Refusal::AlreadyOpen));
        }
        let (Some(id), Some(token)) = (Key::parse(&resume.session_id), Key::parse(&resume.token)) else {
            return Ok(Err(Refusal::NoSession));
        };
        let preview = match convert::preview(
            resume.preview_size,
            resume.preview_kind,
            resume.mesh,
            resume.preview_region,
        ) {
            Ok(preview) => preview,
            Err(refusal) => return Ok(Err(refusal)),
        };
        let (attach, answers) = self.attachment();
        let resumed = self.hub.resume(id, token, preview, attach).await?;
        Ok(resumed.map(|opened| self.opened(opened, answers, "resumed")))
    }

    fn attachment(&self) -> (Attachment, mpsc::UnboundedReceiver<Answer>) {
        let (tx, rx) = mpsc::unbounded_channel();
        (
            Attachment {
                peer: self.peer.clone(),
                answers: tx,
                mailbox: self.mailbox.clone(),
            },
            rx,
        )
    }

    fn opened(&mut self, opened: Opened, answers: mpsc::UnboundedReceiver<Answer>, what: &str) -> Handled {
        tracing::info!(session = ?opened.id, width = opened.face.width, height = opened.face.height, edits = opened.edits, "{what}");
        self.session = Some((opened.id, opened.stream));
        self.answers = Some(answers);
        Handled::Answer(Box::new(convert::opened(&opened)))
    }

    fn begin(&mut self, begin: &caric_wire::v1::StrokeBegin) -> Result<(), Refusal> {
        self.between_strokes()?;
        let view = convert::view(begin.view)?;
        let tool = convert::tool(begin.tool)?;
        let sample = begin
            .sample
            .as_ref()
            .ok_or_else(|| Refusal::BadEvent("StrokeBegin needs its first sample".into()))?;
        self.stroke = Some((
            view,
            Stroke {
                tool,
                samples: vec![convert::sample(sample)],
            },
        ));
        Ok(())
    }

    fn extend(&mut self, samples: &[caric_wire::v1::PenSample]) -> Result<(), Refusal> {
        let max = self.limits.max_stroke_samples;
        let (_, stroke) = self
            .stroke
            .as_mut()
            .ok_or(Refusal::StrokeOrder("pen samples without StrokeBegin"))?;
        if stroke.samples.len() + samples.len() > max {
            return Err(Refusal::Limit(format!("a stroke takes at most {max} samples")));
        }
        stroke.samples.extend(samples.iter().map(convert::sample));
        Ok(())
    }

    /// The finished stroke, its last `samples` added.
    fn end(&mut self, samples: &[caric_wire::v1::PenSample]) -> Result<SessionEvent, Refusal> {
        let no_stroke = Refusal::StrokeOrder("StrokeEnd without StrokeBegin");
        if self.stroke.is_none() {
            return Err(no_stroke);
        }
        self.extend(samples)?;
        let (view, stroke) = self.stroke.take().ok_or(no_stroke)?;
        Ok(SessionEvent::Stroke { view, stroke })
    }

    fn between_strokes(&self) -> Result<(), Refusal> {
        match self.stroke {
            Some(_) => Err(Refusal::StrokeOrder("a stroke is being drawn: end it first")),
            None => Ok(()),
        }
    }
}

/// What became of an event.
enum Handled {
    /// Pen-down or moves: no answer.
    Quiet,
    /// Answered now (Opened).
    Answer(Box<ServerEvent>),
    /// An edit for the session's pipeline, answered when it is done.
    Edit(DrawEdit),
    /// End: the session ends once the events before it are answered.
    End,
}

async fn next_answer(answers: &mut Option<mpsc::UnboundedReceiver<Answer>>) -> Option<Answer> {
    match answers {
        Some(rx) => rx.recv().await,
        None => std::future::pending().await,
    }
}
