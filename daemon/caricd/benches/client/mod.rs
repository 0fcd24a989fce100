//! A drawing-stream client and the offline session to compare it with,
//! shared by caricd's bench and `tests/daemon.rs` (which includes this file
//! by path).

// Each includer uses a part.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use caric_imaging::{PhotoLimits, decode_photo};
use caric_stages::caric_infer::{CaricNet, CaricNetContext, Exaggeration, caricnet};
use caric_stages::replay;
use caric_stages::session::{Session, SessionEvent};
use caric_stages::sketch::{Stroke, Tool, View};
use caric_stages::{ShapeRec, ShapeRecOptions};
use caric_wire::v1::caric_client::CaricClient;
use caric_wire::v1::client_event::Event;
use caric_wire::v1::server_event::Event as Answer;
use caric_wire::v1::{ClientEvent, Open, PenSample, ServerEvent, Size, StrokeBegin, StrokeEnd, StrokeMove, open};
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::Streaming;
use tonic::transport::Channel;

/// caricd serving on 127.0.0.1 (a free port) with the default
/// configuration and a journal of its own, and a client of it.
pub async fn start() -> (std::net::SocketAddr, CaricClient<Channel>) {
    start_with(config()).await
}

/// The default configuration with a fresh journal directory.
pub fn config() -> caricd::Config {
    caricd::Config { journal: temp_dir("journal"), ..caricd::Config::default() }
}

/// A new, empty directory under the target's scratch space.
pub fn temp_dir(what: &str) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().subsec_nanos();
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{what}-{}-{nanos}-{n}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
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

/// One drawing stream, its events sent one by one.
pub struct Draw {
    tx: mpsc::Sender<ClientEvent>,
    rx: Streaming<ServerEvent>,
}

impl Draw {
    pub async fn new(client: &mut CaricClient<Channel>) -> Self {
        let (tx, rx) = mpsc::channel(64);
        let rx = client.draw(ReceiverStream::new(rx)).await.unwrap().into_inner();
        Self { tx, rx }
    }

    pub async fn send(&self, event: Event) {
        self.tx.send(ClientEvent { event: Some(event) }).await.unwrap();
    }

    pub async fn answer(&mut self) -> Answer {
        self.rx.message().await.unwrap().unwrap().event.unwrap()
    }

    /// Opens face 0 of the encoded `photo`, without previews; its answer.
    pub async fn open(&mut self, photo: Vec<u8>) -> Answer {
        self.open_with_preview(photo, None).await
    }

    /// Opens face 0 of the encoded `photo`, with previews at `preview`
    /// (width, height) if given; its answer.
    pub async fn open_with_preview(&mut self, photo: Vec<u8>, preview: Option<(u32, u32)>) -> Answer {
        let preview_size = preview.map(|(width, height)| Size { width, height });
        self.send(Event::Open(Open { photo: Some(open::Photo::PhotoBytes(photo)), face_index: 0, preview_size })).await;
        self.answer().await
    }

    /// Sends `stroke` as pen-down, moves and pen-up; the first answer.
    pub async fn stroke(&mut self, view: View, stroke: &Stroke) -> Answer {
        let samples: Vec<PenSample> =
            stroke.samples.iter().map(|s| PenSample { x: s.x, y: s.y, pressure: s.pressure, t_ms: s.t_ms }).collect();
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
        self.send(Event::StrokeBegin(StrokeBegin { tool: tool.into(), view: view.into(), sample: Some(*first) })).await;
        self.send(Event::StrokeMove(StrokeMove { samples: middle.to_vec() })).await;
        self.send(Event::StrokeEnd(StrokeEnd { samples: vec![*last] })).await;
        self.answer().await
    }
}

/// The repository's `tests/`, from the bench (daemon/caricd) or from it.
pub fn tests_dir() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    if here.ends_with("tests") { here.to_path_buf() } else { here.join("../../tests") }
}

pub fn photo_bytes() -> Vec<u8> {
    std::fs::read(tests_dir().join("fixtures/obama.jpg")).unwrap()
}

/// The first stroke pair of the nose script (erase, then redraw).
pub fn nose_strokes() -> Vec<(View, Stroke)> {
    let script = replay::read(&tests_dir().join("scripts/obama_enlarge_nose.jsonl")).unwrap();
    script.events[..2]
        .iter()
        .map(|e| match SessionEvent::from(e) {
            SessionEvent::Stroke { view, stroke } => (view, stroke),
            other => panic!("the script starts with two strokes, not {other:?}"),
        })
        .collect()
}

/// The session caricd opens on face 0 of `photo`, built without it:
/// caricNet as `carictl edit` builds it.
pub fn offline_session(photo: &[u8]) -> Session {
    let photo = decode_photo(photo, PhotoLimits::default()).unwrap();
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let fit = sr.run(&photo).unwrap().remove(0);
    let topology = sr.topology().clone();
    let context = Arc::new(CaricNetContext::bundled(&topology).unwrap());
    let exaggeration = Exaggeration::caricnet(CaricNet::load(&caricnet::default_path()).unwrap(), context, &fit);
    Session::new(topology, fit, photo.width(), photo.height(), exaggeration).unwrap()
}
