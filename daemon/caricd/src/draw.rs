//! One `Draw` stream: events in order, checked at the edge, strokes
//! assembled from their samples, each edit sent to the hub and answered
//! with `Updated` or `Refused`.

use std::time::Duration;

use caric_stages::session::SessionEvent;
use caric_stages::sketch::{Stroke, View};
use caric_wire::v1::client_event::Event;
use caric_wire::v1::{ClientEvent, ServerEvent, open};
use tokio::sync::mpsc;
use tonic::{Status, Streaming};

use crate::convert;
use crate::error::{CallError, Refusal};
use crate::hub::{Hub, SessionId};

/// The per-stream limits.
#[derive(Debug, Clone, Copy)]
pub struct DrawLimits {
    pub max_events: u64,
    pub max_stroke_samples: usize,
    pub idle_timeout: Duration,
}

/// Serves one stream until the client closes it, then drops its session.
pub async fn serve(hub: Hub, limits: DrawLimits, mut inbound: Streaming<ClientEvent>, out: mpsc::Sender<Result<ServerEvent, Status>>) {
    let mut stream = DrawStream { hub, limits, session: None, stroke: None, events: 0 };
    let result = stream.run(&mut inbound, &out).await;
    if let Some(id) = stream.session {
        stream.hub.close(id).await;
        tracing::info!(session = %id, events = stream.events, "closed");
    }
    if let Err(status) = result {
        let _ = out.send(Err(status)).await;
    }
}

struct DrawStream {
    hub: Hub,
    limits: DrawLimits,
    session: Option<SessionId>,
    /// The stroke being drawn, and its view.
    stroke: Option<(View, Stroke)>,
    /// Events received so far (the next one's index).
    events: u64,
}

impl DrawStream {
    async fn run(&mut self, inbound: &mut Streaming<ClientEvent>, out: &mpsc::Sender<Result<ServerEvent, Status>>) -> Result<(), Status> {
        let idle = self.limits.idle_timeout;
        loop {
            let next = tokio::time::timeout(idle, inbound.message()).await.map_err(|_| CallError::Idle(idle))?;
            let Some(event) = next? else { return Ok(()) };
            let index = self.events;
            self.events += 1;
            let answer = if index >= self.limits.max_events {
                Some(Err(Refusal::Limit(format!("a session takes at most {} events", self.limits.max_events))))
            } else {
                self.handle(index, event).await?
            };
            let answer = match answer {
                None => continue,
                Some(Ok(event)) => event,
                Some(Err(refusal)) => {
                    tracing::debug!(session = ?self.session.map(|id| id.to_string()), index, "refused: {refusal}");
                    refusal.to_event(index)
                }
            };
            if out.send(Ok(answer)).await.is_err() {
                // The client is gone.
                return Ok(());
            }
        }
    }

    /// Event `index`'s answer, if it has one (pen-down and moves have none
    /// unless refused).
    async fn handle(&mut self, index: u64, event: ClientEvent) -> Result<Option<Result<ServerEvent, Refusal>>, CallError> {
        let Some(event) = event.event else {
            return Ok(Some(Err(Refusal::BadEvent("the event is empty".into()))));
        };
        let edit = match event {
            Event::Open(open) => return Ok(Some(self.open(open).await?)),
            _ if self.session.is_none() => return Ok(Some(Err(Refusal::NotOpen))),
            Event::StrokeBegin(begin) => return Ok(self.begin(&begin).err().map(Err)),
            Event::StrokeMove(moved) => return Ok(self.extend(&moved.samples).err().map(Err)),
            Event::StrokeEnd(end) => self.end(&end.samples),
            Event::SetView(v) => self.between_strokes().and_then(|()| convert::view(v.view)).map(SessionEvent::SwitchView),
            Event::Undo(_) => self.between_strokes().map(|()| SessionEvent::Undo),
            Event::Redo(_) => self.between_strokes().map(|()| SessionEvent::Redo),
            Event::MouthTemplate(_) => Err(Refusal::Unimplemented("mouth templates")),
            Event::EarEdit(_) => Err(Refusal::Unimplemented("ear edits")),
            Event::Resume(_) => Err(Refusal::Unimplemented("resuming sessions")),
        };
        let (edit, id) = match (edit, self.session) {
            (Ok(edit), Some(id)) => (edit, id),
            (Err(refusal), _) => return Ok(Some(Err(refusal))),
            (Ok(_), None) => return Ok(Some(Err(Refusal::NotOpen))),
        };
        Ok(Some(self.hub.apply(id, edit).await?.map(|update| convert::updated(index, &update))))
    }

    async fn open(&mut self, open: caric_wire::v1::Open) -> Result<Result<ServerEvent, Refusal>, CallError> {
        if self.session.is_some() {
            return Ok(Err(Refusal::AlreadyOpen));
        }
        let photo = match open.photo {
            Some(open::Photo::PhotoBytes(bytes)) => bytes,
            Some(open::Photo::PhotoId(_)) => return Ok(Err(Refusal::Unimplemented("photo uploads (Open by photo_id)"))),
            None => return Ok(Err(Refusal::BadEvent("Open needs photo_bytes or photo_id".into()))),
        };
        // No size (or 0×0): no previews.
        let preview = open.preview_size.filter(|s| s.width != 0 || s.height != 0).map(|s| (s.width, s.height));
        let opened = self.hub.open(photo, open.face_index, preview).await?;
        Ok(opened.map(|opened| {
            tracing::info!(session = %opened.id, width = opened.face.width, height = opened.face.height, "opened");
            self.session = Some(opened.id);
            convert::opened(&opened)
        }))
    }

    fn begin(&mut self, begin: &caric_wire::v1::StrokeBegin) -> Result<(), Refusal> {
        self.between_strokes()?;
        let view = convert::view(begin.view)?;
        let tool = convert::tool(begin.tool)?;
        let sample = begin.sample.as_ref().ok_or_else(|| Refusal::BadEvent("StrokeBegin needs its first sample".into()))?;
        self.stroke = Some((view, Stroke { tool, samples: vec![convert::sample(sample)] }));
        Ok(())
    }

    fn extend(&mut self, samples: &[caric_wire::v1::PenSample]) -> Result<(), Refusal> {
        let max = self.limits.max_stroke_samples;
        let (_, stroke) = self.stroke.as_mut().ok_or(Refusal::StrokeOrder("pen samples without StrokeBegin"))?;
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
