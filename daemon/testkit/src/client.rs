//! A drawing-stream client of a caricd in this process, and the offline
//! session to compare it with: for caricd's bench, carictl's tests and the
//! workspace's.

use std::sync::Arc;

use caric_imaging::{PhotoLimits, decode_photo};
use caric_stages::caric_infer::{CaricNet, CaricNetContext, caricnet};
use caric_stages::expression::{BlendshapeNet, blendshapes};
use caric_stages::session::{Infer, Session, SessionEvent};
use caric_stages::sketch::{self, Stroke, Tool, View};
use caric_stages::{FaceChoice, ShapeRec, ShapeRecOptions};
use caric_wire::v1::caric_client::CaricClient;
use caric_wire::v1::client_event::Event;
use caric_wire::v1::server_event::Event as Answer;
use caric_wire::v1::{
    ClientEvent, End, Open, Opened, PenSample, PreviewKind, Refused, Resume, ServerEvent, Size, StrokeBegin, StrokeEnd,
    StrokeMove, Updated, ViewCurves, open,
};
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::Streaming;
use tonic::transport::Channel;

pub use crate::fixtures::{temp_dir, tests_dir};

/// caricd serving on 127.0.0.1 (a free port) with the default
/// configuration and a journal of its own, and a client of it.
pub async fn start() -> (std::net::SocketAddr, CaricClient<Channel>) {
    start_with(config()).await
}

/// The default configuration with a fresh journal directory.
pub fn config() -> caricd::Config {
    caricd::Config {
        journal: temp_dir("journal"),
        ..caricd::Config::default()
    }
}

/// caricd serving `config` on 127.0.0.1 (a free port), and a client of it.
pub async fn start_with(config: caricd::Config) -> (std::net::SocketAddr, CaricClient<Channel>) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(async move { caricd::serve(listener, config).await.unwrap() });
    (addr, connect(addr).await)
}

/// A client of the daemon at `addr`, once it answers (it loads its models
/// first).
pub async fn connect(addr: std::net::SocketAddr) -> CaricClient<Channel> {
    CaricClient::connect(format!("http://{addr}")).await.unwrap()
}

/// caricd in a runtime of its own, so that it can be stopped the way a
/// crash stops it: every task and socket dropped, nothing closed cleanly.
pub struct Daemon {
    pub addr: std::net::SocketAddr,
    runtime: Option<tokio::runtime::Runtime>,
}

impl Daemon {
    pub fn start(config: caricd::Config) -> Self {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        listener.set_nonblocking(true).unwrap();
        runtime.spawn(async move {
            let listener = tokio::net::TcpListener::from_std(listener).unwrap();
            caricd::serve(listener, config).await.unwrap()
        });
        Self {
            addr,
            runtime: Some(runtime),
        }
    }

    pub fn kill(mut self) {
        self.runtime.take().unwrap().shutdown_background();
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Some(runtime) = self.runtime.take() {
            runtime.shutdown_background();
        }
    }
}

/// One drawing stream, its events sent one by one.
pub struct Draw {
    tx: Option<mpsc::Sender<ClientEvent>>,
    rx: Streaming<ServerEvent>,
}

impl Draw {
    pub async fn new(client: &mut CaricClient<Channel>) -> Self {
        let (tx, rx) = mpsc::channel(64);
        let rx = client.draw(ReceiverStream::new(rx)).await.unwrap().into_inner();
        Self { tx: Some(tx), rx }
    }

    pub async fn send(&self, event: Event) {
        self.tx
            .as_ref()
            .expect("the stream is open")
            .send(ClientEvent { event: Some(event) })
            .await
            .unwrap();
    }

    pub async fn answer(&mut self) -> Answer {
        self.rx.message().await.unwrap().unwrap().event.unwrap()
    }

    /// The next message, or how the stream ended.
    pub async fn next(&mut self) -> Result<Option<ServerEvent>, tonic::Status> {
        self.rx.message().await
    }

    /// Closes the client's side without End: the daemon answers what was
    /// sent and ends the stream, and the session stays to be resumed.
    pub fn close(&mut self) {
        self.tx = None;
    }

    /// Sends End and closes the client's side: the daemon answers what was
    /// sent before, then ends the session and the stream.
    pub async fn end(&mut self) {
        self.send(Event::End(End {})).await;
        self.close();
    }

    /// Opens face 0 of the encoded `photo`, without previews; its answer.
    pub async fn open(&mut self, photo: Vec<u8>) -> Answer {
        self.open_with_preview(photo, None, PreviewKind::Jpeg).await
    }

    /// Opens face 0 of the encoded `photo`, with previews at `preview`
    /// (width, height) if given, as `kind`; its answer.
    pub async fn open_with_preview(
        &mut self,
        photo: Vec<u8>,
        preview: Option<(u32, u32)>,
        kind: PreviewKind,
    ) -> Answer {
        let preview_size = preview.map(|(width, height)| Size { width, height });
        self.send(Event::Open(Open {
            photo: Some(open::Photo::PhotoBytes(photo)),
            face_index: 0,
            preview_size,
            face_box: None,
            preview_kind: kind.into(),
            mesh: false,
            preview_region: None,
        }))
        .await;
        self.answer().await
    }

    /// Takes up session `session_id`; the answer.
    pub async fn resume(&mut self, session_id: &str, token: &str) -> Answer {
        self.send(Event::Resume(Resume {
            session_id: session_id.into(),
            token: token.into(),
            preview_size: None,
            preview_kind: PreviewKind::Unspecified.into(),
            mesh: false,
            preview_region: None,
        }))
        .await;
        self.answer().await
    }

    /// Sends `stroke` as pen-down, moves and pen-up; the first answer.
    pub async fn stroke(&mut self, view: View, stroke: &Stroke) -> Answer {
        self.send_stroke(view, stroke).await;
        self.answer().await
    }

    /// Sends `stroke` as pen-down, moves and pen-up, not waiting for its
    /// answer.
    pub async fn send_stroke(&self, view: View, stroke: &Stroke) {
        for event in stroke_events(view, stroke) {
            self.send(event).await;
        }
    }
}

/// `stroke` as pen-down, one move with the middle samples, and pen-up.
pub fn stroke_events(view: View, stroke: &Stroke) -> Vec<Event> {
    let samples: Vec<PenSample> = stroke
        .samples
        .iter()
        .map(|s| PenSample {
            x: s.x,
            y: s.y,
            pressure: s.pressure,
            t_ms: s.t_ms,
        })
        .collect();
    let (first, rest) = samples.split_first().unwrap();
    let (last, middle) = rest.split_last().unwrap();
    let view = match view {
        View::Front => caric_wire::v1::View::Front,
        View::Side => caric_wire::v1::View::Side,
    };
    let tool = match stroke.tool {
        Tool::Erase => caric_wire::v1::Tool::Erase,
        Tool::Draw => caric_wire::v1::Tool::Draw,
    };
    vec![
        Event::StrokeBegin(StrokeBegin {
            tool: tool.into(),
            view: view.into(),
            sample: Some(*first),
        }),
        Event::StrokeMove(StrokeMove {
            samples: middle.to_vec(),
        }),
        Event::StrokeEnd(StrokeEnd { samples: vec![*last] }),
    ]
}

pub fn opened(answer: Answer) -> Opened {
    match answer {
        Answer::Opened(o) => o,
        other => panic!("expected Opened, got {other:?}"),
    }
}

pub fn updated(answer: Answer) -> Updated {
    match answer {
        Answer::Updated(u) => u,
        other => panic!("expected Updated, got {other:?}"),
    }
}

pub fn refused(answer: Answer) -> Refused {
    match answer {
        Answer::Refused(r) => r,
        other => panic!("expected Refused, got {other:?}"),
    }
}

/// Curve `name`'s points, `[x0, y0, x1, …]`.
pub fn curve<'a>(curves: &'a Option<ViewCurves>, name: &str) -> &'a [f32] {
    &curves
        .as_ref()
        .unwrap()
        .curves
        .iter()
        .find(|c| c.name == name)
        .unwrap()
        .xy
}

/// The largest distance between matching points of a wire curve and an
/// offline one.
pub fn max_distance(wire: &[f32], offline: &[[f32; 2]]) -> f32 {
    assert_eq!(wire.len(), 2 * offline.len());
    wire.chunks(2)
        .zip(offline)
        .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
        .fold(0.0, f32::max)
}

pub fn photo_bytes() -> Vec<u8> {
    std::fs::read(tests_dir().join("fixtures/obama.jpg")).unwrap()
}

/// The first stroke pair of the nose script (erase, then redraw).
pub fn nose_strokes() -> Vec<(View, Stroke)> {
    let script = caric_session::read(&tests_dir().join("scripts/obama_enlarge_nose.jsonl")).unwrap();
    script.events[..2]
        .iter()
        .map(|e| match SessionEvent::from_recorded(e) {
            Some(SessionEvent::Stroke { view, stroke }) => (view, stroke),
            other => panic!("the script starts with two strokes, not {other:?}"),
        })
        .collect()
}

/// A pen stroke through `pts` (view px), as a tablet sends it: even
/// pressure, a sample every 8 ms.
pub fn pen_stroke(view: View, tool: Tool, pts: &[[f32; 2]]) -> SessionEvent {
    let samples = pts
        .iter()
        .enumerate()
        .map(|(i, p)| sketch::PenSample {
            x: p[0],
            y: p[1],
            pressure: 0.8,
            t_ms: i as f64 * 8.0,
        })
        .collect();
    SessionEvent::Stroke {
        view,
        stroke: Stroke { tool, samples },
    }
}

/// The session caricd opens on face 0 of `photo`, built without it:
/// caricNet as `carictl edit` builds it.
pub fn offline_session(photo: &[u8]) -> Session {
    let photo = decode_photo(photo, PhotoLimits::default()).unwrap();
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let fits = sr.run(&photo).unwrap();
    let topology = sr.topology().clone();
    let context = Arc::new(CaricNetContext::bundled(&topology).unwrap());
    let infer = Infer::CaricNet(CaricNet::load(&caricnet::default_path()).unwrap(), context);
    let choice = FaceChoice { index: 0, bbox: None };
    let blendshapes = BlendshapeNet::load(&blendshapes::default_path()).unwrap();
    Session::on_face(
        topology,
        fits,
        &choice,
        photo.width(),
        photo.height(),
        infer,
        Some(&blendshapes),
    )
    .unwrap()
    .0
}
