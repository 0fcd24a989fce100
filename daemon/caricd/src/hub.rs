//! The hub: the one task that owns the sessions and uploaded photos,
//! driven by typed messages over bounded channels, one a source — calls
//! from the streams and gRPC handlers ([`Call`]), what the streams saw and
//! the console's asking ([`Watch`]), pipeline work coming back ([`Done`]) —
//! and a timer for the timeouts. Pipeline work leaves it
//! for blocking threads (the session moves there and back), so the hub only
//! ever does bookkeeping and never waits on the pipeline.
//!
//! Each session has a queue of work (edits, syntheses, resumes), run one
//! item at a time; edits waiting together run as one batch, exaggerated
//! once for the newest (`LiveSession::apply_batch`): the newest edit always
//! wins, none is lost. A session is attached to at most one stream; its
//! answers go to that stream. A stream that breaks leaves its session
//! detached, to be resumed with its token until the idle timeout.
//!
//! A session is layered: the stages' `Session` (sketches → M_c), inside a
//! [`DrawSession`] (with its photo, preview and refinements; `pipeline`),
//! inside a [`LiveSession`] (with its journal; `live`), inside the hub's
//! [`HeldSession`] (with its queue, its stream and what the console sees).

use std::collections::{HashMap, VecDeque};
use std::ops::ControlFlow;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use caric_session::Stage;
use caric_stages::FaceChoice;
use caric_wire::v1 as wire;
use caric_wire::v1::ClientEvent;
use tokio::sync::{mpsc, oneshot};

use crate::error::{CallError, Refusal};
use crate::journal::{ClientMeta, Journal, JournalFace, SessionJournal};
use crate::key::Key;
use crate::live::LiveSession;
use crate::pipeline::{
    self, Applied, Choices, DrawEdit, DrawSession, FaceMesh, OpenedFace, PictureFormat, Pipeline, Synthesized, Update,
};
use crate::preview::PreviewRequest;
use crate::stats::Stats;
use crate::uploads::Uploads;

/// An edit's answer, for the stream attached to its session.
pub struct Answer {
    pub index: u64,
    pub result: Result<Applied, Refusal>,
}

/// A stream taking a session: where its answers go and, for an Attach
/// stream, where Send delivers its events.
pub struct Attachment {
    pub peer: String,
    pub answers: mpsc::UnboundedSender<Answer>,
    pub mailbox: Option<mpsc::Sender<ClientEvent>>,
}

/// A session opened or resumed.
pub struct Opened {
    pub id: Key,
    pub token: Key,
    pub face: OpenedFace,
    pub update: Update,
    pub choices: Choices,
    /// The face mesh, for a client that asked for it.
    pub mesh: Option<FaceMesh>,
    /// Accepted edits the session holds.
    pub edits: u64,
    /// The attachment's serial: the stream names itself by it.
    pub stream: u64,
}

/// Where an Open's photo comes from.
pub enum PhotoSource {
    Bytes(Vec<u8>),
    Uploaded(String),
}

/// A photo kept by Upload.
pub struct Uploaded {
    pub id: Key,
    pub sha256: String,
    pub width: u32,
    pub height: u32,
}

/// What a synthesis sends its client: progress, then the result.
pub type SynthesisSink = mpsc::Sender<SynthesisEvent>;

pub enum SynthesisEvent {
    StageDone(Stage, Duration),
    Finished(Result<Box<Synthesized>, Refusal>),
}

/// What a stream tells the hub it saw, for the monitor.
pub enum Observed {
    /// An event received; `drawing` if a stroke is open after it.
    Event {
        drawing: bool,
    },
    Refused,
    PreviewDrop,
    RoundTrip(Duration),
}

type Reply<T> = oneshot::Sender<Result<T, Refusal>>;
type CallReply<T> = oneshot::Sender<Result<T, CallError>>;

/// What the streams and the gRPC handlers ask of the hub.
enum Call {
    Open {
        photo: PhotoSource,
        face: FaceChoice,
        preview: Option<PreviewRequest>,
        attach: Attachment,
        reply: Reply<Opened>,
    },
    Resume {
        id: Key,
        token: Key,
        preview: Option<PreviewRequest>,
        attach: Attachment,
        reply: Reply<Opened>,
    },
    Submit {
        id: Key,
        stream: u64,
        index: u64,
        edit: DrawEdit,
    },
    Detach {
        id: Key,
        stream: u64,
        ended: bool,
    },
    Deliver {
        id: Key,
        token: Key,
        first_index: u64,
        events: Vec<ClientEvent>,
        reply: CallReply<()>,
    },
    Synthesize {
        id: Key,
        token: Key,
        format: PictureFormat,
        mesh: bool,
        sink: SynthesisSink,
        reply: CallReply<()>,
    },
    Upload {
        photo: Arc<Vec<u8>>,
        sha256: String,
        width: u32,
        height: u32,
        reply: CallReply<Uploaded>,
    },
}

/// What the streams saw, and the console's asking: statistics only.
enum Watch {
    Observe {
        id: Option<Key>,
        what: Observed,
    },
    Snapshot {
        reply: oneshot::Sender<(wire::Snapshot, u64)>,
    },
}

/// Pipeline work coming back from the blocking threads.
enum Done {
    /// `charged`: the memory it was charged while it opened.
    Opened {
        id: Key,
        token: Key,
        charged: u64,
        attach: Attachment,
        result: Result<(Box<LiveSession>, OpenedFace, Box<Update>), Refusal>,
        reply: Reply<Opened>,
    },
    /// `live` is `None` when the work panicked: the session is lost.
    QueuedWork {
        id: Key,
        live: Option<Box<LiveSession>>,
        outcome: WorkDone,
    },
}

enum QueuedWork {
    Edit {
        stream: u64,
        index: u64,
        edit: DrawEdit,
    },
    Synthesize {
        format: PictureFormat,
        mesh: bool,
        sink: SynthesisSink,
    },
    Resume {
        stream: u64,
        preview: Option<PreviewRequest>,
        reply: Reply<Opened>,
    },
}

/// What a resumed session answers its new client with.
struct Resumption {
    update: Update,
    choices: Choices,
    mesh: Option<FaceMesh>,
    edits: u64,
}

enum WorkDone {
    Edits {
        stream: u64,
        answers: Vec<(u64, Result<Applied, Refusal>)>,
    },
    Synthesis {
        cancelled: bool,
        timings: Vec<(Stage, Duration)>,
    },
    Resumed {
        stream: u64,
        result: Result<Box<Resumption>, Refusal>,
        reply: Reply<Opened>,
    },
}

/// Which turns a pipeline job waits for.
#[derive(Clone, Copy)]
enum ThreadLane {
    /// Edits and resumes: the drawing loop.
    Edit,
    /// Opens: a tenth of a second and more.
    Open,
    /// Syntheses: up to seconds.
    Synthesis,
}

enum LiveSlot {
    Idle(Box<LiveSession>),
    /// On a blocking thread.
    Busy,
}

struct HeldSession {
    token: Key,
    slot: LiveSlot,
    queue: VecDeque<QueuedWork>,
    /// The stream it answers, with its serial.
    attached: Option<(u64, Attachment)>,
    /// The next index Send must start at (Attach streams).
    next_index: u64,
    /// When an Attach session left without End is ended (a closed tab),
    /// unless resumed first.
    grace_until: Option<Instant>,
    face: OpenedFace,
    /// The memory it is charged ([`pipeline::session_bytes`]).
    charged: u64,
    info: ConsoleInfo,
}

impl HeldSession {
    /// Its syntheses waiting or running.
    fn syntheses(&self) -> usize {
        usize::from(self.info.synthesizing)
            + self
                .queue
                .iter()
                .filter(|w| matches!(w, QueuedWork::Synthesize { .. }))
                .count()
    }
}

/// A session as the console sees it.
#[derive(Default)]
struct ConsoleInfo {
    peer: String,
    events: u64,
    refused: u64,
    superseded: u64,
    preview_drops: u64,
    drawing: bool,
    synthesizing: bool,
    last_timings: Vec<(Stage, f64)>,
    last_event: Option<Instant>,
}

/// A session read back from the journal, ready to serve.
pub struct RestoredSession {
    pub id: Key,
    pub token: Key,
    pub draw: Box<DrawSession>,
    pub face: OpenedFace,
    pub journal: SessionJournal,
}

/// The limits the hub keeps.
#[derive(Debug, Clone, Copy)]
pub struct HubLimits {
    pub max_sessions: usize,
    pub idle_timeout: Duration,
    /// How long an Attach session whose stream stopped without End waits
    /// to be resumed.
    pub detach_grace: Duration,
    /// Most syntheses queued or running over all sessions (one a session).
    pub max_syntheses: usize,
    /// How long a set-aside session's journal is kept.
    pub set_aside_retention: Duration,
    /// The memory the sessions may hold in all, bytes, each charged by
    /// its photo's size ([`pipeline::session_bytes`]).
    pub memory_budget: u64,
    /// The bytes of uploaded photos kept in all.
    pub max_stored_photo_bytes: u64,
}

/// A handle to the hub; cheap to clone.
#[derive(Clone)]
pub struct Hub {
    calls: mpsc::Sender<Call>,
    watch: mpsc::Sender<Watch>,
}

impl Hub {
    /// Starts the hub task with the sessions restored from `journal` (and
    /// the count of those set aside); it ends when every handle is dropped
    /// (or it panics: its task's handle says which).
    pub fn spawn(
        pipeline: Arc<Pipeline>,
        journal: Journal,
        limits: HubLimits,
        restored: Vec<RestoredSession>,
        set_aside: u64,
    ) -> (Self, tokio::task::JoinHandle<()>) {
        let (calls, calls_rx) = mpsc::channel(1024);
        let (watch, watch_rx) = mpsc::channel(1024);
        let (done, done_rx) = mpsc::channel(1024);
        let now = Instant::now();
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let sessions = restored
            .into_iter()
            .map(|r| {
                let token = r.token;
                let info = ConsoleInfo {
                    last_event: Some(now),
                    ..ConsoleInfo::default()
                };
                let live = Box::new(LiveSession {
                    draw: r.draw,
                    journal: r.journal,
                });
                let charged = pipeline::session_bytes(u64::from(r.face.width) * u64::from(r.face.height));
                let session = HeldSession {
                    token,
                    slot: LiveSlot::Idle(live),
                    queue: VecDeque::new(),
                    attached: None,
                    next_index: 1,
                    grace_until: None,
                    face: r.face,
                    charged,
                    info,
                };
                (r.id, session)
            })
            .collect();
        let state = State {
            pipeline,
            journal,
            limits,
            sessions,
            uploads: Uploads::new(limits.max_sessions, limits.max_stored_photo_bytes, limits.idle_timeout),
            opening: 0,
            opening_charged: 0,
            serials: 0,
            stats: Stats::default(),
            cancelled: 0,
            set_aside,
            started: now,
            set_aside_swept: now,
            edit_turns: Arc::new(tokio::sync::Semaphore::new(cores)),
            open_turns: Arc::new(tokio::sync::Semaphore::new(cores.saturating_sub(1).max(1))),
            synthesis_turns: Arc::new(tokio::sync::Semaphore::new(cores.saturating_sub(1).max(1))),
            done,
        };
        let task = tokio::spawn(state.run(calls_rx, watch_rx, done_rx));
        (Self { calls, watch }, task)
    }

    /// Opens a session on face `face_index` of the photo, with previews at
    /// `preview` (width, height) if given, attached to `attach`.
    pub async fn open(
        &self,
        photo: PhotoSource,
        face: FaceChoice,
        preview: Option<PreviewRequest>,
        attach: Attachment,
    ) -> Result<Result<Opened, Refusal>, CallError> {
        self.call(|reply| Call::Open {
            photo,
            face,
            preview,
            attach,
            reply,
        })
        .await
    }

    /// Takes up session `id` (its token `token`) on a new stream.
    pub async fn resume(
        &self,
        id: Key,
        token: Key,
        preview: Option<PreviewRequest>,
        attach: Attachment,
    ) -> Result<Result<Opened, Refusal>, CallError> {
        self.call(|reply| Call::Resume {
            id,
            token,
            preview,
            attach,
            reply,
        })
        .await
    }

    /// Queues `edit` (event `index` of stream `stream`); its answer comes
    /// to the stream's attachment.
    pub async fn submit(&self, id: Key, stream: u64, index: u64, edit: DrawEdit) -> Result<(), CallError> {
        self.send(Call::Submit {
            id,
            stream,
            index,
            edit,
        })
        .await
    }

    /// Stream `stream` let go of session `id`: `ended` when its client
    /// closed it (the session ends), otherwise it broke (the session waits
    /// for Resume).
    pub async fn detach(&self, id: Key, stream: u64, ended: bool) {
        // A hub that is gone has dropped its sessions already.
        let _ = self.send(Call::Detach { id, stream, ended }).await;
    }

    /// Delivers Send's events to session `id`'s Attach stream.
    pub async fn deliver(
        &self,
        id: Key,
        token: Key,
        first_index: u64,
        events: Vec<ClientEvent>,
    ) -> Result<(), CallError> {
        self.call_checked(|reply| Call::Deliver {
            id,
            token,
            first_index,
            events,
            reply,
        })
        .await
    }

    /// Queues a synthesis of session `id`; progress and the result go to
    /// `sink`.
    pub async fn synthesize(
        &self,
        id: Key,
        token: Key,
        format: PictureFormat,
        mesh: bool,
        sink: SynthesisSink,
    ) -> Result<(), CallError> {
        self.call_checked(|reply| Call::Synthesize {
            id,
            token,
            format,
            mesh,
            sink,
            reply,
        })
        .await
    }

    /// Keeps an uploaded photo (checked and hashed already).
    pub async fn upload(
        &self,
        photo: Vec<u8>,
        sha256: String,
        (width, height): (u32, u32),
    ) -> Result<Uploaded, CallError> {
        let photo = Arc::new(photo);
        self.call_checked(|reply| Call::Upload {
            photo,
            sha256,
            width,
            height,
            reply,
        })
        .await
    }

    pub async fn observe(&self, id: Option<Key>, what: Observed) {
        let _ = self.watch.send(Watch::Observe { id, what }).await;
    }

    /// The daemon's state now, and the events received since it started
    /// (events_per_second is left for the watcher to fill in).
    pub async fn snapshot(&self) -> Result<(wire::Snapshot, u64), CallError> {
        let (reply, answer) = oneshot::channel();
        self.watch
            .send(Watch::Snapshot { reply })
            .await
            .map_err(|_| CallError::ShuttingDown)?;
        answer.await.map_err(|_| CallError::ShuttingDown)
    }

    async fn send(&self, call: Call) -> Result<(), CallError> {
        self.calls.send(call).await.map_err(|_| CallError::ShuttingDown)
    }

    async fn call<T>(&self, command: impl FnOnce(Reply<T>) -> Call) -> Result<Result<T, Refusal>, CallError> {
        let (reply, answer) = oneshot::channel();
        self.send(command(reply)).await?;
        answer.await.map_err(|_| CallError::ShuttingDown)
    }

    async fn call_checked<T>(&self, command: impl FnOnce(CallReply<T>) -> Call) -> Result<T, CallError> {
        let (reply, answer) = oneshot::channel();
        self.send(command(reply)).await?;
        answer.await.map_err(|_| CallError::ShuttingDown)?
    }
}

struct State {
    pipeline: Arc<Pipeline>,
    journal: Journal,
    limits: HubLimits,
    sessions: HashMap<Key, HeldSession>,
    uploads: Uploads,
    /// Sessions being opened, counted against `max_sessions`.
    opening: usize,
    /// The memory the sessions being opened are charged.
    opening_charged: u64,
    /// The last attachment serial given out.
    serials: u64,
    stats: Stats,
    cancelled: u64,
    /// Journalled sessions not restored at start.
    set_aside: u64,
    started: Instant,
    /// When set-aside journals past their retention were last deleted.
    set_aside_swept: Instant,
    /// Pipeline work runs first come first served in three lanes: edits
    /// with one turn a core (16 sessions' edits sharing 2 cores all at once
    /// would each take 8 times as long), and opens and syntheses each with
    /// one turn fewer, so that neither kind holds every core while edits
    /// wait, and an open never waits behind seconds of syntheses.
    edit_turns: Arc<tokio::sync::Semaphore>,
    open_turns: Arc<tokio::sync::Semaphore>,
    synthesis_turns: Arc<tokio::sync::Semaphore>,
    /// For pipeline work to report back.
    done: mpsc::Sender<Done>,
}

impl State {
    /// Serves until every handle is gone: one method a source, one a kind
    /// of message.
    async fn run(
        mut self,
        mut calls: mpsc::Receiver<Call>,
        mut watch: mpsc::Receiver<Watch>,
        mut done: mpsc::Receiver<Done>,
    ) {
        let mut tick = tokio::time::interval(SWEEP);
        loop {
            tokio::select! {
                call = calls.recv() => match call {
                    Some(call) => self.call(call),
                    None => return,
                },
                Some(watched) = watch.recv() => self.watch(watched),
                Some(finished) = done.recv() => self.done(finished),
                _ = tick.tick() => self.sweep(),
            }
        }
    }

    fn call(&mut self, call: Call) {
        match call {
            Call::Open {
                photo,
                face,
                preview,
                attach,
                reply,
            } => self.open(photo, face, preview, attach, reply),
            Call::Resume {
                id,
                token,
                preview,
                attach,
                reply,
            } => self.resume(id, token, preview, attach, reply),
            Call::Submit {
                id,
                stream,
                index,
                edit,
            } => self.submit(id, stream, index, edit),
            Call::Detach { id, stream, ended } => self.detach(id, stream, ended),
            Call::Deliver {
                id,
                token,
                first_index,
                events,
                reply,
            } => {
                let _ = reply.send(self.deliver(id, token, first_index, events));
            }
            Call::Synthesize {
                id,
                token,
                format,
                mesh,
                sink,
                reply,
            } => {
                let _ = reply.send(self.synthesize(id, token, format, mesh, sink));
            }
            Call::Upload {
                photo,
                sha256,
                width,
                height,
                reply,
            } => {
                let _ = reply.send(self.uploads.keep(photo).map(|id| Uploaded {
                    id,
                    sha256,
                    width,
                    height,
                }));
            }
        }
    }

    fn watch(&mut self, watched: Watch) {
        match watched {
            Watch::Observe { id, what } => self.observe(id, what),
            Watch::Snapshot { reply } => {
                let _ = reply.send((self.snapshot(), self.stats.events));
            }
        }
    }

    fn done(&mut self, finished: Done) {
        match finished {
            Done::Opened {
                id,
                token,
                charged,
                attach,
                result,
                reply,
            } => self.open_done(id, token, charged, attach, result, reply),
            Done::QueuedWork { id, live, outcome } => self.work_done(id, live, outcome),
        }
    }

    fn open_done(
        &mut self,
        id: Key,
        token: Key,
        charged: u64,
        attach: Attachment,
        result: Result<(Box<LiveSession>, OpenedFace, Box<Update>), Refusal>,
        reply: Reply<Opened>,
    ) {
        self.opening -= 1;
        self.opening_charged -= charged;
        let opened = result.map(|(live, face, update)| {
            self.stats.record(Stage::ShapeRec, face.shape_rec_ms);
            let stream = self.attach_serial();
            let info = ConsoleInfo {
                peer: attach.peer.clone(),
                last_event: Some(Instant::now()),
                ..ConsoleInfo::default()
            };
            let opened = Opened {
                id,
                token,
                face: face.clone(),
                update: *update,
                choices: live.draw.choices(),
                mesh: live.draw.face_mesh(),
                edits: 0,
                stream,
            };
            let attached = Some((stream, attach));
            let session = HeldSession {
                token,
                slot: LiveSlot::Idle(live),
                queue: VecDeque::new(),
                attached,
                next_index: 1,
                grace_until: None,
                face,
                charged,
                info,
            };
            self.sessions.insert(id, session);
            opened
        });
        let opened_id = opened.as_ref().ok().map(|o| o.id);
        // The stream that asked is gone: so is its session.
        if reply.send(opened).is_err()
            && let Some(id) = opened_id
        {
            self.end(id);
        }
    }

    fn resume(
        &mut self,
        id: Key,
        token: Key,
        preview: Option<PreviewRequest>,
        attach: Attachment,
        reply: Reply<Opened>,
    ) {
        let stream = self.attach_serial();
        let Some(session) = self.sessions.get_mut(&id).filter(|s| s.token.matches(&token)) else {
            let _ = reply.send(Err(Refusal::NoSession));
            return;
        };
        // The token proves the session is the client's: a stream still
        // attached is a broken one not yet noticed, and loses it.
        session.info.peer = attach.peer.clone();
        session.attached = Some((stream, attach));
        session.next_index = 1;
        session.grace_until = None;
        session.queue.push_back(QueuedWork::Resume { stream, preview, reply });
        self.pump(id);
    }

    fn submit(&mut self, id: Key, stream: u64, index: u64, edit: DrawEdit) {
        if let Some(session) = self.sessions.get_mut(&id) {
            session.queue.push_back(QueuedWork::Edit { stream, index, edit });
            self.pump(id);
        }
    }

    fn detach(&mut self, id: Key, stream: u64, ended: bool) {
        let Some(session) = self.sessions.get_mut(&id) else {
            return;
        };
        if session.attached.as_ref().is_some_and(|(s, _)| *s == stream) {
            let (_, attach) = session.attached.take().expect("checked above");
            session.info.drawing = false;
            if ended {
                self.end(id);
            } else if attach.mailbox.is_some() {
                session.grace_until = Some(Instant::now() + self.limits.detach_grace);
            }
        }
    }

    fn synthesize(
        &mut self,
        id: Key,
        token: Key,
        format: PictureFormat,
        mesh: bool,
        sink: SynthesisSink,
    ) -> Result<(), CallError> {
        let syntheses = self.sessions.values().map(HeldSession::syntheses).sum::<usize>();
        let session = self
            .sessions
            .get_mut(&id)
            .filter(|s| s.token.matches(&token))
            .ok_or(CallError::NoSession)?;
        if session.syntheses() > 0 {
            return Err(CallError::Limit(
                "a synthesis of this session is under way already".into(),
            ));
        }
        if syntheses >= self.limits.max_syntheses {
            return Err(CallError::Limit(format!(
                "{syntheses} syntheses are waiting or running, the most this daemon queues: try again shortly"
            )));
        }
        session.queue.push_back(QueuedWork::Synthesize { format, mesh, sink });
        self.pump(id);
        Ok(())
    }

    fn observe(&mut self, id: Option<Key>, what: Observed) {
        let info = id.and_then(|id| self.sessions.get_mut(&id)).map(|s| &mut s.info);
        match what {
            Observed::Event { drawing } => {
                self.stats.events += 1;
                if let Some(info) = info {
                    info.events += 1;
                    info.drawing = drawing;
                    info.last_event = Some(Instant::now());
                }
            }
            Observed::Refused => {
                self.stats.refused += 1;
                if let Some(info) = info {
                    info.refused += 1;
                }
            }
            Observed::PreviewDrop => {
                self.stats.preview_drops += 1;
                if let Some(info) = info {
                    info.preview_drops += 1;
                }
            }
            Observed::RoundTrip(d) => self.stats.record(Stage::RoundTrip, ms(d)),
        }
    }

    fn attach_serial(&mut self) -> u64 {
        self.serials += 1;
        self.serials
    }

    fn open(
        &mut self,
        photo: PhotoSource,
        face: FaceChoice,
        preview: Option<PreviewRequest>,
        attach: Attachment,
        reply: Reply<Opened>,
    ) {
        if self.sessions.len() + self.opening >= self.limits.max_sessions {
            let limit = Refusal::Limit(format!(
                "{} sessions are open, the most this daemon serves",
                self.limits.max_sessions
            ));
            let _ = reply.send(Err(limit));
            return;
        }
        let photo = match photo {
            PhotoSource::Bytes(bytes) => Arc::new(bytes),
            PhotoSource::Uploaded(id) => match self.uploads.get(&id) {
                Ok(bytes) => bytes,
                Err(refusal) => {
                    let _ = reply.send(Err(refusal));
                    return;
                }
            },
        };
        // Charged by the size its header declares; one that has none fails
        // its decode with the reason.
        let charged =
            caric_imaging::photo_size(&photo).map_or(0, |(w, h)| pipeline::session_bytes(u64::from(w) * u64::from(h)));
        let held = self.sessions.values().map(|s| s.charged).sum::<u64>() + self.opening_charged;
        if held + charged > self.limits.memory_budget {
            let mib = |b: u64| b >> 20;
            let why = format!(
                "this photo's session needs about {} MiB and the daemon's sessions hold {} of its {} MiB: try a smaller photo, or later",
                mib(charged),
                mib(held),
                mib(self.limits.memory_budget)
            );
            let _ = reply.send(Err(Refusal::Limit(why)));
            return;
        }
        let keys = Key::random().and_then(|id| Ok((id, Key::random()?)));
        let Ok((id, token)) = keys else {
            let _ = reply.send(Err(Refusal::Internal("no random session id".into())));
            return;
        };
        self.opening += 1;
        self.opening_charged += charged;
        let pipeline = self.pipeline.clone();
        let journal = self.journal.clone();
        self.off_runtime(
            ThreadLane::Open,
            move || {
                let (draw, face, update) = pipeline.open(&photo, &face, preview)?;
                let meta = ClientMeta::new(token.to_string(), preview);
                let chosen = JournalFace {
                    index: face.chosen,
                    bbox: face.faces[face.chosen].0,
                };
                let journal = journal
                    .create(id, &meta, &pipeline.kept_photo(&photo)?, chosen)
                    .map_err(|e| Refusal::journal(&e))?;
                Ok((Box::new(LiveSession { draw, journal }), face, Box::new(update)))
            },
            move |done| Done::Opened {
                id,
                token,
                charged,
                attach,
                result: done.unwrap_or_else(|_| Err(panicked())),
                reply,
            },
        );
    }

    fn deliver(&mut self, id: Key, token: Key, first_index: u64, events: Vec<ClientEvent>) -> Result<(), CallError> {
        let session = self
            .sessions
            .get_mut(&id)
            .filter(|s| s.token.matches(&token))
            .ok_or(CallError::NoSession)?;
        let mailbox = match &session.attached {
            Some((
                _,
                Attachment {
                    mailbox: Some(mailbox), ..
                },
            )) => mailbox,
            _ => return Err(CallError::NotAttached),
        };
        if first_index != session.next_index {
            return Err(CallError::OutOfOrder {
                expected: session.next_index,
                got: first_index,
            });
        }
        if mailbox.capacity() < events.len() {
            return Err(CallError::Limit(format!(
                "{} events are waiting for the session already: send fewer at a time",
                mailbox.max_capacity() - mailbox.capacity()
            )));
        }
        session.next_index += events.len() as u64;
        for event in events {
            // Capacity was checked, and this task is the only sender.
            mailbox.try_send(event).map_err(|_| CallError::NotAttached)?;
        }
        Ok(())
    }

    /// Starts the session's next work if it is idle.
    fn pump(&mut self, id: Key) {
        let Some(session) = self.sessions.get_mut(&id) else {
            return;
        };
        if matches!(session.slot, LiveSlot::Busy) || session.queue.is_empty() {
            return;
        }
        let LiveSlot::Idle(mut live) = std::mem::replace(&mut session.slot, LiveSlot::Busy) else {
            unreachable!("checked above")
        };
        let work = session.queue.pop_front().expect("checked above");
        let lost = move |id| {
            move |done: Result<_, _>| match done {
                Ok((live, outcome)) => Done::QueuedWork {
                    id,
                    live: Some(live),
                    outcome,
                },
                Err(_) => Done::QueuedWork {
                    id,
                    live: None,
                    outcome: WorkDone::Synthesis {
                        cancelled: false,
                        timings: Vec::new(),
                    },
                },
            }
        };
        match work {
            QueuedWork::Edit { stream, index, edit } => {
                let mut batch = vec![(index, edit)];
                while let Some(QueuedWork::Edit { stream: s, .. }) = session.queue.front()
                    && *s == stream
                {
                    let Some(QueuedWork::Edit { index, edit, .. }) = session.queue.pop_front() else {
                        unreachable!("matched above")
                    };
                    batch.push((index, edit));
                }
                let indices: Vec<u64> = batch.iter().map(|(i, _)| *i).collect();
                let pipeline = self.pipeline.clone();
                self.off_runtime(
                    ThreadLane::Edit,
                    move || {
                        let answers = live.apply_batch(&pipeline, &batch);
                        (live, WorkDone::Edits { stream, answers })
                    },
                    move |done| match done {
                        Ok((live, outcome)) => Done::QueuedWork {
                            id,
                            live: Some(live),
                            outcome,
                        },
                        Err(_) => {
                            let answers = indices.into_iter().map(|i| (i, Err(panicked()))).collect();
                            Done::QueuedWork {
                                id,
                                live: None,
                                outcome: WorkDone::Edits { stream, answers },
                            }
                        }
                    },
                );
            }
            QueuedWork::Synthesize { format, mesh, sink } => {
                session.info.synthesizing = true;
                let pipeline = self.pipeline.clone();
                self.off_runtime(
                    ThreadLane::Synthesis,
                    move || {
                        // Its client left while it waited.
                        if sink.is_closed() {
                            return (
                                live,
                                WorkDone::Synthesis {
                                    cancelled: true,
                                    timings: Vec::new(),
                                },
                            );
                        }
                        let progress = |stage, took| {
                            // Full only if the client stopped reading:
                            // progress is not worth waiting for. Closed if it
                            // left: the rest is not worth doing.
                            let _ = sink.try_send(SynthesisEvent::StageDone(stage, took));
                            if sink.is_closed() {
                                ControlFlow::Break(())
                            } else {
                                ControlFlow::Continue(())
                            }
                        };
                        let result = pipeline.synthesize(&mut live.draw, format, mesh, progress, || !sink.is_closed());
                        let cancelled = sink.is_closed();
                        let timings = result.as_ref().map(|s| s.timings.clone()).unwrap_or_default();
                        let _ = sink.try_send(SynthesisEvent::Finished(result.map(Box::new)));
                        (live, WorkDone::Synthesis { cancelled, timings })
                    },
                    lost(id),
                );
            }
            QueuedWork::Resume { stream, preview, reply } => self.off_runtime(
                ThreadLane::Edit,
                move || {
                    let result = pipeline::resume(&mut live.draw, preview).map(|update| {
                        Box::new(Resumption {
                            update,
                            choices: live.draw.choices(),
                            mesh: live.draw.face_mesh(),
                            edits: live.journal.count(),
                        })
                    });
                    (live, WorkDone::Resumed { stream, result, reply })
                },
                lost(id),
            ),
        }
    }

    fn work_done(&mut self, id: Key, live: Option<Box<LiveSession>>, outcome: WorkDone) {
        let Some(session) = self.sessions.get_mut(&id) else {
            // It ended while this work ran.
            if let Some(live) = live {
                remove_journal(live.journal);
            }
            return;
        };
        let answers_to = |session: &HeldSession, stream: u64| {
            session
                .attached
                .as_ref()
                .filter(|(s, _)| *s == stream)
                .map(|(_, a)| a.answers.clone())
        };
        match outcome {
            WorkDone::Edits { stream, answers } => {
                let sink = answers_to(session, stream);
                for (index, result) in answers {
                    match &result {
                        Ok(Applied::Superseded) => {
                            session.info.superseded += 1;
                            self.stats.superseded += 1;
                        }
                        Ok(Applied::Updated(update)) => {
                            session.info.last_timings = update.stage_timings();
                            for &(stage, ms) in &session.info.last_timings {
                                self.stats.record(stage, ms);
                            }
                        }
                        Err(refusal) => {
                            session.info.refused += 1;
                            self.stats.refused += 1;
                            if matches!(refusal, Refusal::Internal(_)) {
                                self.stats.errors += 1;
                            }
                        }
                    }
                    // A stream that has gone (or was taken over) is not
                    // answered; its edits are kept all the same.
                    if let Some(sink) = &sink {
                        let _ = sink.send(Answer { index, result });
                    }
                }
            }
            WorkDone::Synthesis { cancelled, timings } => {
                session.info.synthesizing = false;
                for (stage, took) in timings {
                    self.stats.record(stage, ms(took));
                }
                if cancelled {
                    self.cancelled += 1;
                    tracing::info!(session = ?id, "synthesis cancelled: its client left");
                }
            }
            WorkDone::Resumed { stream, result, reply } => {
                let resumed = result.map(|resumed| {
                    let Resumption {
                        update,
                        choices,
                        mesh,
                        edits,
                    } = *resumed;
                    Opened {
                        id,
                        token: session.token,
                        face: session.face.clone(),
                        update,
                        choices,
                        mesh,
                        edits,
                        stream,
                    }
                });
                if reply.send(resumed).is_err() && answers_to(session, stream).is_some() {
                    session.attached = None;
                }
            }
        }
        match live {
            Some(live) => {
                session.slot = LiveSlot::Idle(live);
                self.pump(id);
            }
            None => {
                tracing::error!(session = ?id, "the session was lost to a panic; its journal is set aside");
                self.stats.errors += 1;
                self.set_aside += 1;
                self.sessions.remove(&id);
            }
        }
    }

    /// Ends session `id`: dropped, its journal deleted once its work is
    /// back (a busy session's journal goes with its `LiveSession`).
    fn end(&mut self, id: Key) {
        if let Some(session) = self.sessions.remove(&id)
            && let LiveSlot::Idle(live) = session.slot
        {
            remove_journal(live.journal);
        }
    }

    /// Ends sessions detached for longer than the idle timeout, and Attach
    /// sessions left without End for longer than the detach grace, and
    /// forgets photos unused as long as the idle timeout.
    fn sweep(&mut self) {
        let timeout = self.limits.idle_timeout;
        let now = Instant::now();
        let expired: Vec<(Key, &'static str)> = self
            .sessions
            .iter()
            .filter(|(_, s)| s.attached.is_none() && s.queue.is_empty())
            .filter_map(|(id, s)| {
                if s.grace_until.is_some_and(|t| now >= t) {
                    Some((
                        *id,
                        "ended: its Attach stream stopped without End and it was not resumed within the detach grace",
                    ))
                } else if s.info.last_event.is_none_or(|t| t.elapsed() > timeout) {
                    Some((*id, "ended: detached for longer than the idle timeout"))
                } else {
                    None
                }
            })
            .collect();
        for (id, why) in expired {
            tracing::info!(session = ?id, "{why}");
            self.end(id);
        }
        self.uploads.forget_unused();
        if self.set_aside_swept.elapsed() >= SET_ASIDE_SWEEP {
            self.set_aside_swept = now;
            let (journal, retention) = (self.journal.clone(), self.limits.set_aside_retention);
            let serving = self.sessions.keys().copied().collect();
            tokio::task::spawn_blocking(move || journal.remove_set_aside_and_log(&serving, retention));
        }
    }

    fn snapshot(&self) -> wire::Snapshot {
        let unix_ms = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_millis() as u64);
        let sessions = self
            .sessions
            .iter()
            .map(|(id, s)| {
                let state = if s.attached.is_none() {
                    wire::SessionState::Detached
                } else if s.info.synthesizing {
                    wire::SessionState::Synthesizing
                } else if matches!(s.slot, LiveSlot::Busy) {
                    wire::SessionState::Updating
                } else if s.info.drawing {
                    wire::SessionState::Drawing
                } else {
                    wire::SessionState::Idle
                };
                wire::SessionInfo {
                    session_id: id.to_string(),
                    peer: s.info.peer.clone(),
                    photo_size: Some(wire::Size {
                        width: s.face.width,
                        height: s.face.height,
                    }),
                    events: s.info.events,
                    refused: s.info.refused,
                    last_timings: s
                        .info
                        .last_timings
                        .iter()
                        .map(|&(stage, ms)| wire::StageTiming {
                            stage: stage.name().into(),
                            ms,
                        })
                        .collect(),
                    state: state.into(),
                    idle_ms: s.info.last_event.map_or(0.0, |t| ms(t.elapsed())),
                    superseded: s.info.superseded,
                    preview_drops: s.info.preview_drops,
                }
            })
            .collect();
        wire::Snapshot {
            unix_ms,
            sessions,
            stages: self.stats.histograms(),
            events_per_second: 0.0,
            preview_drops: self.stats.preview_drops,
            refused: self.stats.refused,
            errors: self.stats.errors,
            superseded: self.stats.superseded,
            uptime_s: self.started.elapsed().as_secs_f64(),
            cancelled: self.cancelled,
            set_aside: self.set_aside,
        }
    }

    /// Runs `work` on a blocking thread when its lane has a turn free, and
    /// sends `report(its result)` back to the hub (an `Err` if it panicked).
    fn off_runtime<T: Send + 'static>(
        &self,
        lane: ThreadLane,
        work: impl FnOnce() -> T + Send + 'static,
        report: impl FnOnce(Result<T, tokio::task::JoinError>) -> Done + Send + 'static,
    ) {
        let done = self.done.clone();
        let turns = match lane {
            ThreadLane::Edit => self.edit_turns.clone(),
            ThreadLane::Open => self.open_turns.clone(),
            ThreadLane::Synthesis => self.synthesis_turns.clone(),
        };
        tokio::spawn(async move {
            // Closed never: the hub owns the semaphores.
            let _turn = turns.acquire_owned().await;
            let result = tokio::task::spawn_blocking(work).await;
            if let Err(e) = &result {
                tracing::error!("pipeline work panicked: {e}");
            }
            // A hub that has stopped has dropped the session already.
            let _ = done.send(report(result)).await;
        });
    }
}

/// How often the sessions' timeouts are looked at.
const SWEEP: Duration = Duration::from_secs(1);

/// How often journals set aside past their retention are looked for (and
/// at start).
const SET_ASIDE_SWEEP: Duration = Duration::from_secs(3600);

fn remove_journal(journal: SessionJournal) {
    tokio::task::spawn_blocking(move || {
        if let Err(e) = journal.remove() {
            tracing::warn!("{e}");
        }
    });
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn panicked() -> Refusal {
    Refusal::Internal("the pipeline panicked on this event; the session is lost".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use caric_stages::session::SessionEvent;

    /// A hub on a fresh journal, with the default limits but `limits`.
    fn hub(root: &std::path::Path, limits: impl FnOnce(&mut HubLimits)) -> Hub {
        let config = Config::default();
        let pipeline = Arc::new(Pipeline::load(&config).unwrap());
        let mut hub_limits = HubLimits {
            max_sessions: 4,
            idle_timeout: Duration::from_secs(60),
            detach_grace: Duration::from_secs(60),
            max_syntheses: 1,
            set_aside_retention: Duration::from_secs(3600),
            memory_budget: 4 << 30,
            max_stored_photo_bytes: 1 << 30,
        };
        limits(&mut hub_limits);
        Hub::spawn(pipeline, Journal::open(root).unwrap(), hub_limits, Vec::new(), 0).0
    }

    fn attachment() -> (Attachment, mpsc::UnboundedReceiver<Answer>) {
        let (answers, rx) = mpsc::unbounded_channel();
        (
            Attachment {
                peer: "test".into(),
                answers,
                mailbox: None,
            },
            rx,
        )
    }

    fn photo() -> Vec<u8> {
        std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/obama.jpg")).unwrap()
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_session_answers_its_stream_survives_a_broken_one_and_ends_on_end() {
        let root = crate::journal::tests::scratch("hub");
        let hub = hub(&root, |_| {});
        let (attach, mut answers) = attachment();
        let o = hub
            .open(
                PhotoSource::Bytes(photo()),
                FaceChoice { index: 0, bbox: None },
                None,
                attach,
            )
            .await
            .unwrap()
            .unwrap();
        assert_eq!((o.edits, o.choices.view), (0, caric_stages::sketch::View::Front));
        assert!(
            root.join(o.id.to_string()).join("session.jsonl").exists(),
            "journalled at open"
        );
        hub.submit(
            o.id,
            o.stream,
            1,
            DrawEdit::Sketch(SessionEvent::SwitchView(caric_stages::sketch::View::Side)),
        )
        .await
        .unwrap();
        let answer = answers.recv().await.unwrap();
        assert!(matches!((answer.index, &answer.result), (1, Ok(Applied::Updated(_)))));
        // A stream that broke leaves the session to be resumed, with its edit.
        hub.detach(o.id, o.stream, false).await;
        let (attach, _answers) = attachment();
        let wrong = hub.resume(o.id, o.id, None, attachment().0).await.unwrap();
        assert!(matches!(wrong, Err(Refusal::NoSession)), "another key is not its token");
        let r = hub.resume(o.id, o.token, None, attach).await.unwrap().unwrap();
        assert_eq!((r.edits, r.choices.view), (1, caric_stages::sketch::View::Side));
        // End ends it: its journal goes, and it cannot be resumed.
        hub.detach(o.id, r.stream, true).await;
        let gone = hub.resume(o.id, o.token, None, attachment().0).await.unwrap();
        assert!(matches!(gone, Err(Refusal::NoSession)));
        for _ in 0..50 {
            if !root.join(o.id.to_string()).exists() {
                break;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        assert!(!root.join(o.id.to_string()).exists(), "its journal is deleted");
        std::fs::remove_dir_all(root).unwrap();
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn opens_are_held_to_the_memory_budget_until_a_session_ends() {
        let root = crate::journal::tests::scratch("hub");
        // obama.jpg is charged about 255 MiB.
        let hub = hub(&root, |l| l.memory_budget = 300 << 20);
        let face = || FaceChoice { index: 0, bbox: None };
        let first = hub
            .open(PhotoSource::Bytes(photo()), face(), None, attachment().0)
            .await
            .unwrap()
            .unwrap();
        let over = hub
            .open(PhotoSource::Bytes(photo()), face(), None, attachment().0)
            .await
            .unwrap();
        assert!(
            matches!(&over, Err(Refusal::Limit(m)) if m.contains("of its 300 MiB")),
            "{:?}",
            over.err().map(|e| e.to_string())
        );
        hub.detach(first.id, first.stream, true).await;
        hub.open(PhotoSource::Bytes(photo()), face(), None, attachment().0)
            .await
            .unwrap()
            .unwrap();
        std::fs::remove_dir_all(root).unwrap();
    }
}
