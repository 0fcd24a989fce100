//! The hub: the one task that owns the drawing sessions, driven by typed
//! commands over a bounded channel. Pipeline work leaves it for blocking
//! threads (the session moves there and back), so the hub only ever does
//! bookkeeping and never waits on the pipeline.

use std::collections::HashMap;
use std::fmt;
use std::sync::Arc;

use caric_stages::session::SessionEvent;
use tokio::sync::{mpsc, oneshot};

use crate::error::{CallError, Refusal};
use crate::pipeline::{DrawSession, OpenedFace, Pipeline, Update, apply};

/// 128 random bits, written as 32 lowercase hex digits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SessionId([u8; 16]);

impl SessionId {
    fn random() -> Result<Self, getrandom::Error> {
        let mut bytes = [0; 16];
        getrandom::fill(&mut bytes)?;
        Ok(Self(bytes))
    }
}

impl fmt::Display for SessionId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.iter().try_for_each(|b| write!(f, "{b:02x}"))
    }
}

pub struct Opened {
    pub id: SessionId,
    pub face: OpenedFace,
    pub update: Update,
}

type Reply<T> = oneshot::Sender<Result<T, Refusal>>;

enum Command {
    Open { photo: Vec<u8>, face_index: u32, preview: Option<(u32, u32)>, reply: Reply<Opened> },
    Apply { id: SessionId, event: SessionEvent, reply: Reply<Update> },
    Close { id: SessionId },
    // Pipeline work coming back.
    OpenDone { result: Result<(Box<DrawSession>, OpenedFace, Update), Refusal>, reply: Reply<Opened> },
    /// `session` is `None` when the work panicked: the session is lost.
    ApplyDone { id: SessionId, session: Option<Box<DrawSession>>, result: Result<Update, Refusal>, reply: Reply<Update> },
}

enum Slot {
    Idle(Box<DrawSession>),
    /// On a blocking thread, applying an event.
    Busy,
}

/// A handle to the hub; cheap to clone.
#[derive(Clone)]
pub struct Hub {
    tx: mpsc::Sender<Command>,
}

impl Hub {
    /// Starts the hub task; it ends when every handle is dropped.
    pub fn spawn(pipeline: Arc<Pipeline>, max_sessions: usize) -> Self {
        let (tx, rx) = mpsc::channel(256);
        let state = State { pipeline, max_sessions, sessions: HashMap::new(), opening: 0, tx: tx.downgrade() };
        tokio::spawn(state.run(rx));
        Self { tx }
    }

    /// Opens a session on face `face_index` of the encoded photo, with
    /// previews at `preview` (width, height) if given.
    pub async fn open(&self, photo: Vec<u8>, face_index: u32, preview: Option<(u32, u32)>) -> Result<Result<Opened, Refusal>, CallError> {
        self.call(|reply| Command::Open { photo, face_index, preview, reply }).await
    }

    /// Applies `event` to session `id`.
    pub async fn apply(&self, id: SessionId, event: SessionEvent) -> Result<Result<Update, Refusal>, CallError> {
        self.call(|reply| Command::Apply { id, event, reply }).await
    }

    /// Drops session `id` (a no-op if it is gone).
    pub async fn close(&self, id: SessionId) {
        // A hub that is gone has dropped its sessions already.
        let _ = self.tx.send(Command::Close { id }).await;
    }

    async fn call<T>(&self, command: impl FnOnce(Reply<T>) -> Command) -> Result<Result<T, Refusal>, CallError> {
        let (reply, answer) = oneshot::channel();
        self.tx.send(command(reply)).await.map_err(|_| CallError::ShuttingDown)?;
        answer.await.map_err(|_| CallError::ShuttingDown)
    }
}

struct State {
    pipeline: Arc<Pipeline>,
    max_sessions: usize,
    sessions: HashMap<SessionId, Slot>,
    /// Sessions being opened, counted against `max_sessions`.
    opening: usize,
    /// For pipeline work to report back; weak so that the hub ends with its
    /// last handle.
    tx: mpsc::WeakSender<Command>,
}

impl State {
    async fn run(mut self, mut rx: mpsc::Receiver<Command>) {
        while let Some(command) = rx.recv().await {
            self.handle(command);
        }
    }

    fn handle(&mut self, command: Command) {
        match command {
            Command::Open { photo, face_index, preview, reply } => {
                if self.sessions.len() + self.opening >= self.max_sessions {
                    let limit = Refusal::Limit(format!("{} sessions are open, the most this daemon serves", self.max_sessions));
                    let _ = reply.send(Err(limit));
                    return;
                }
                self.opening += 1;
                let pipeline = self.pipeline.clone();
                self.off_runtime(
                    move || pipeline.open(&photo, face_index, preview),
                    |done| Command::OpenDone { result: done.unwrap_or_else(|_| Err(panicked())), reply },
                );
            }
            Command::OpenDone { result, reply } => {
                self.opening -= 1;
                let opened = result.and_then(|(session, face, update)| {
                    let id = SessionId::random().map_err(|e| Refusal::Internal(format!("no random session id: {e}")))?;
                    self.sessions.insert(id, Slot::Idle(session));
                    Ok(Opened { id, face, update })
                });
                let id = opened.as_ref().ok().map(|o| o.id);
                // The stream that asked is gone: so is its session.
                if reply.send(opened).is_err()
                    && let Some(id) = id
                {
                    self.sessions.remove(&id);
                }
            }
            Command::Apply { id, event, reply } => match self.sessions.get_mut(&id).map(|s| std::mem::replace(s, Slot::Busy)) {
                Some(Slot::Idle(mut session)) => self.off_runtime(
                    move || {
                        let result = apply(&mut session, &event);
                        (session, result)
                    },
                    move |done| match done {
                        Ok((session, result)) => Command::ApplyDone { id, session: Some(session), result, reply },
                        Err(_) => Command::ApplyDone { id, session: None, result: Err(panicked()), reply },
                    },
                ),
                // A stream waits for each answer before its next event.
                Some(Slot::Busy) => {
                    let _ = reply.send(Err(Refusal::Internal("the session is busy with an earlier event".into())));
                }
                None => {
                    let _ = reply.send(Err(Refusal::NotOpen));
                }
            },
            Command::ApplyDone { id, session, result, reply } => {
                match (self.sessions.get_mut(&id), session) {
                    (Some(slot), Some(session)) => *slot = Slot::Idle(session),
                    // Lost to a panic; or closed while it worked, and dropped.
                    _ => {
                        self.sessions.remove(&id);
                    }
                }
                let _ = reply.send(result);
            }
            Command::Close { id } => {
                self.sessions.remove(&id);
            }
        }
    }

    /// Runs `work` on a blocking thread and sends `done(its result)` back to
    /// the hub (an `Err` if it panicked).
    fn off_runtime<T: Send + 'static>(
        &self,
        work: impl FnOnce() -> T + Send + 'static,
        done: impl FnOnce(Result<T, tokio::task::JoinError>) -> Command + Send + 'static,
    ) {
        let tx = self.tx.clone();
        tokio::spawn(async move {
            let result = tokio::task::spawn_blocking(work).await;
            if let Err(e) = &result {
                tracing::error!("pipeline work panicked: {e}");
            }
            if let Some(tx) = tx.upgrade() {
                let _ = tx.send(done(result)).await;
            }
        });
    }
}

fn panicked() -> Refusal {
    Refusal::Internal("the pipeline panicked on this event; the session is lost".into())
}
