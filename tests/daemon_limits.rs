//! caricd's limits and security on 127.0.0.1: oversized messages, too many
//! sessions or events, a flood of moves, unknown enums, an idle stream; the
//! bearer token and TLS, and the refusal to serve off loopback without
//! them; and a fuzz of the event handling (proptest). Every bad input gets
//! its status or refusal, and the daemon goes on serving.

use caric_testkit::client::{
    Daemon, Draw, config, connect, opened, photo_bytes, refused, start, start_with, temp_dir, updated,
};
use caric_wire::connect::Target;
use caric_wire::v1::caric_client::CaricClient;
use caric_wire::v1::client_event::Event;
use caric_wire::v1::server_event::Event as Answer;
use caric_wire::v1::{
    ClientEvent, EarEdit, MouthTemplate, Open, PenSample, PhotoChunk, Point, Redo, RefusalCode, Resume, SetView, Size,
    StrokeBegin, StrokeEnd, StrokeMove, Undo, View, open,
};
use proptest::prelude::*;
use tonic::Code;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_message_over_the_size_limit_ends_its_call_and_the_daemon_goes_on() {
    let photo = photo_bytes();
    let limit = photo.len() / 2;
    let (_, mut client) = start_with(caricd::Config {
        max_message_bytes: limit,
        ..config()
    })
    .await;
    let mut draw = Draw::new(&mut client).await;
    draw.send(Event::Open(Open {
        photo: Some(open::Photo::PhotoBytes(photo)),
        ..Default::default()
    }))
    .await;
    let status = draw.next().await.unwrap_err();
    assert_eq!(status.code(), Code::OutOfRange, "{status}");
    // A new stream is served.
    let mut draw = Draw::new(&mut client).await;
    draw.send(Event::Undo(Undo {})).await;
    assert_eq!(refused(draw.answer().await).code(), RefusalCode::NotOpen);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_s_edits_are_limited_over_all_its_streams() {
    let (_, mut client) = start_with(caricd::Config {
        max_edits_per_session: 2,
        ..config()
    })
    .await;
    let view = |v: View| Event::SetView(SetView { view: v as i32 });
    let mut draw = Draw::new(&mut client).await;
    let o = opened(draw.open(photo_bytes()).await);
    draw.send(view(View::Side)).await;
    updated(draw.answer().await);
    draw.send(view(View::Front)).await;
    updated(draw.answer().await);
    draw.send(view(View::Side)).await;
    let r = refused(draw.answer().await);
    assert_eq!((r.event_index, r.code()), (3, RefusalCode::Limit), "{}", r.message);
    assert!(r.message.contains("at most 2 edits"), "{}", r.message);
    // A new stream does not start a new count.
    draw.close();
    assert!(draw.next().await.unwrap().is_none());
    let mut again = Draw::new(&mut client).await;
    assert_eq!(opened(again.resume(&o.session_id, &o.token).await).edits, 2);
    again.send(view(View::Side)).await;
    assert_eq!(
        refused(again.answer().await).code(),
        RefusalCode::Limit,
        "the session's third edit, on its second stream"
    );
    again.end().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sessions_and_events_over_their_limits_are_refused_by_name() {
    let (_, mut client) = start_with(caricd::Config {
        max_sessions: 1,
        max_events_per_stream: 4,
        ..config()
    })
    .await;
    let mut first = Draw::new(&mut client).await;
    opened(first.open(photo_bytes()).await);
    let mut second = Draw::new(&mut client).await;
    let r = refused(second.open(photo_bytes()).await);
    assert_eq!(r.code(), RefusalCode::Limit);
    assert!(r.message.contains("1 sessions"), "{}", r.message);
    // Events 1–3 are served, the fifth event is over the limit.
    for _ in 1..4 {
        first.send(Event::Undo(Undo {})).await;
        assert_eq!(refused(first.answer().await).code(), RefusalCode::NothingToUndo);
    }
    first.send(Event::Undo(Undo {})).await;
    let r = refused(first.answer().await);
    assert_eq!((r.event_index, r.code()), (4, RefusalCode::Limit));
    // Once the first session ends, another may open.
    first.end().await;
    assert!(first.next().await.unwrap().is_none());
    opened(second.open(photo_bytes()).await);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flood_of_moves_is_bounded_per_stroke_and_the_stream_goes_on() {
    let max = 2_000;
    let (_, mut client) = start_with(caricd::Config {
        max_stroke_samples: max,
        ..config()
    })
    .await;
    let (tx, rx) = tokio::sync::mpsc::channel(1024);
    let mut answers = client
        .draw(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .unwrap()
        .into_inner();
    let send = |event| ClientEvent { event: Some(event) };
    tx.send(send(Event::Open(Open {
        photo: Some(open::Photo::PhotoBytes(photo_bytes())),
        ..Default::default()
    })))
    .await
    .unwrap();
    assert!(matches!(
        answers.message().await.unwrap().unwrap().event,
        Some(Answer::Opened(_))
    ));
    // Event 1 is the pen-down, 2..=moves+1 one move of one sample each,
    // then the pen-up and an undo.
    let moves = 3 * max;
    let sample = |i: usize| PenSample {
        x: 300.0 + (i % 100) as f32,
        y: 300.0,
        pressure: 0.5,
        t_ms: i as f64,
    };
    let begin = StrokeBegin {
        tool: caric_wire::v1::Tool::Erase.into(),
        view: caric_wire::v1::View::Front.into(),
        sample: Some(sample(0)),
    };
    // Sent while the answers are read: refusals do not wait for the flood
    // to end.
    let flood = tokio::spawn(async move {
        tx.send(send(Event::StrokeBegin(begin))).await.unwrap();
        for i in 1..=moves {
            tx.send(send(Event::StrokeMove(StrokeMove {
                samples: vec![sample(i)],
            })))
            .await
            .unwrap();
        }
        tx.send(send(Event::StrokeEnd(StrokeEnd { samples: vec![] })))
            .await
            .unwrap();
        tx.send(send(Event::Undo(Undo {}))).await.unwrap();
    });
    let last = moves as u64 + 3;
    let mut refusals = Vec::new();
    loop {
        let answer = answers.message().await.unwrap().unwrap().event.unwrap();
        let (index, code) = match &answer {
            Answer::Refused(r) => (r.event_index, r.code()),
            Answer::Updated(u) => (u.event_index, RefusalCode::Unspecified),
            Answer::Opened(_) => panic!("a second Opened"),
        };
        if index <= moves as u64 + 1 {
            assert_eq!(code, RefusalCode::Limit, "only moves over the limit are answered");
            refusals.push(index);
        } else if index == last {
            break;
        }
    }
    flood.await.unwrap();
    // The pen-down's sample and max − 1 moves fit; every later move is
    // refused.
    let expected: Vec<u64> = (max as u64 + 1..=moves as u64 + 1).collect();
    assert_eq!(refusals.len(), expected.len());
    assert_eq!(refusals, expected);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unknown_views_and_tools_are_refused_and_the_session_stays_usable() {
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    opened(draw.open(photo_bytes()).await);
    draw.send(Event::SetView(SetView { view: 7 })).await;
    let r = refused(draw.answer().await);
    assert_eq!((r.event_index, r.code()), (1, RefusalCode::BadEvent));
    assert!(r.message.contains("view 7"), "{}", r.message);
    draw.send(Event::SetView(SetView { view: 0 })).await;
    assert_eq!(refused(draw.answer().await).code(), RefusalCode::BadEvent);
    let begin = StrokeBegin {
        tool: 9,
        view: caric_wire::v1::View::Front.into(),
        sample: Some(PenSample::default()),
    };
    draw.send(Event::StrokeBegin(begin)).await;
    let r = refused(draw.answer().await);
    assert!(r.message.contains("tool 9"), "{}", r.message);
    draw.send(Event::SetView(SetView {
        view: caric_wire::v1::View::Side.into(),
    }))
    .await;
    assert_eq!(updated(draw.answer().await).event_index, 4);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_idle_stream_is_closed_with_deadline_exceeded() {
    let (_, mut client) = start_with(caricd::Config {
        idle_timeout_s: 1,
        ..config()
    })
    .await;
    let mut draw = Draw::new(&mut client).await;
    opened(draw.open(photo_bytes()).await);
    let status = draw.next().await.unwrap_err();
    assert_eq!(status.code(), Code::DeadlineExceeded, "{status}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_a_token_every_call_but_health_needs_it() {
    let token = "correct-horse-battery-staple";
    let (addr, mut anonymous) = start_with(caricd::Config {
        token: Some(token.into()),
        ..config()
    })
    .await;
    let status = anonymous.attach(ClientEvent::default()).await.unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated);
    let wrong = Target {
        token: Some("correct-horse-battery-stapler".into()),
        ..Target::new(format!("http://{addr}"))
    };
    let mut wrong = CaricClient::new(wrong.connect().await.unwrap());
    assert_eq!(
        wrong.attach(ClientEvent::default()).await.unwrap_err().code(),
        Code::Unauthenticated
    );
    health(Target::new(format!("http://{addr}"))).await;
    let right = Target {
        token: Some(token.into()),
        ..Target::new(format!("http://{addr}"))
    };
    draw_once(right).await;
}

/// A self-signed certificate for `localhost` and its key, as PEM files in a
/// fresh directory named after `name`.
fn self_signed(name: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = temp_dir(name);
    let cert = rcgen::generate_simple_self_signed(vec!["localhost".into()]).unwrap();
    let (cert_path, key_path) = (dir.join("cert.pem"), dir.join("key.pem"));
    std::fs::write(&cert_path, cert.cert.pem()).unwrap();
    std::fs::write(&key_path, cert.signing_key.serialize_pem()).unwrap();
    (cert_path, key_path)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn over_tls_a_client_that_trusts_the_certificate_draws() {
    let (cert_path, key_path) = self_signed("tls");
    let config = caricd::Config {
        tls_cert: Some(cert_path.clone()),
        tls_key: Some(key_path),
        token: Some("t0ken".into()),
        ..config()
    };
    let daemon = Daemon::start(config);
    let port = daemon.addr.port();
    let target = Target {
        ca: Some(cert_path),
        token: Some("t0ken".into()),
        ..Target::new(format!("https://localhost:{port}"))
    };
    health(target.clone()).await;
    draw_once(target).await;
    // Plain HTTP/2 to a TLS port gets nowhere.
    let plain = Target::new(format!("http://127.0.0.1:{port}"));
    let mut plain = tonic_health::pb::health_client::HealthClient::new(plain.connect_lazy().unwrap());
    assert!(
        plain
            .check(tonic_health::pb::HealthCheckRequest::default())
            .await
            .is_err()
    );
}

/// Whether the daemon closes `stream` (EOF or reset) within `within`.
async fn closed_within(stream: &mut tokio::net::TcpStream, within: std::time::Duration) -> bool {
    use tokio::io::AsyncReadExt;
    let mut byte = [0u8; 1];
    matches!(
        tokio::time::timeout(within, stream.read(&mut byte)).await,
        Ok(Ok(0) | Err(_))
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_connection_over_the_cap_is_closed_at_once_and_a_freed_slot_serves() {
    use std::time::Duration;
    let daemon = Daemon::start(caricd::Config {
        max_connections: 2,
        ..config()
    });
    let addr = daemon.addr;
    health(Target::new(format!("http://{addr}"))).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    // Two silent connections hold both slots; a third is closed.
    let mut held = vec![
        tokio::net::TcpStream::connect(addr).await.unwrap(),
        tokio::net::TcpStream::connect(addr).await.unwrap(),
    ];
    tokio::time::sleep(Duration::from_millis(300)).await;
    let mut third = tokio::net::TcpStream::connect(addr).await.unwrap();
    assert!(
        closed_within(&mut third, Duration::from_secs(5)).await,
        "the third connection is closed"
    );
    assert!(
        !closed_within(&mut held[0], Duration::from_millis(300)).await,
        "the held ones stay open"
    );
    // One closes: a client is served again.
    held.pop();
    tokio::time::sleep(Duration::from_millis(300)).await;
    health(Target::new(format!("http://{addr}"))).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_open_over_the_memory_budget_is_refused_until_a_session_ends() {
    // obama.jpg (1.03 MP) is charged about 255 MiB: one fits, two do not.
    let (_, mut client) = start_with(caricd::Config {
        memory_budget_mib: 400,
        ..config()
    })
    .await;
    let mut first = Draw::new(&mut client).await;
    opened(first.open(photo_bytes()).await);
    let mut second = Draw::new(&mut client).await;
    let r = refused(second.open(photo_bytes()).await);
    assert_eq!(r.code(), RefusalCode::Limit, "{}", r.message);
    assert!(r.message.contains("of its 400 MiB"), "{}", r.message);
    first.end().await;
    assert!(first.next().await.unwrap().is_none());
    let mut third = Draw::new(&mut client).await;
    opened(third.open(photo_bytes()).await);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn uploads_are_capped_at_once_in_time_and_in_the_bytes_kept() {
    let config = caricd::Config {
        max_concurrent_uploads: 1,
        max_stored_photos_mib: 1,
        upload_chunk_timeout_s: 3,
        ..config()
    };
    let (_, mut client) = start_with(config).await;
    let photo = photo_bytes();
    let whole = || {
        tokio_stream::iter([PhotoChunk {
            total_bytes: photo.len() as u64,
            data: photo.clone(),
        }])
    };
    // An upload that has sent its first chunk and waits holds the one slot.
    let (tx, rx) = tokio::sync::mpsc::channel(1);
    tx.send(PhotoChunk {
        total_bytes: photo.len() as u64,
        data: photo[..1000].to_vec(),
    })
    .await
    .unwrap();
    let mut slow = client.clone();
    let held = tokio::spawn(async move { slow.upload(tokio_stream::wrappers::ReceiverStream::new(rx)).await });
    tokio::time::sleep(std::time::Duration::from_secs(1)).await;
    let busy = client.upload(whole()).await.unwrap_err();
    assert_eq!(busy.code(), Code::ResourceExhausted, "{busy}");
    tx.send(PhotoChunk {
        total_bytes: photo.len() as u64,
        data: photo[1000..].to_vec(),
    })
    .await
    .unwrap();
    drop(tx);
    held.await.unwrap().unwrap();
    // An upload that stops sending is ended after its chunk timeout.
    let (stall, rx) = tokio::sync::mpsc::channel(1);
    stall
        .send(PhotoChunk {
            total_bytes: photo.len() as u64,
            data: photo[..1000].to_vec(),
        })
        .await
        .unwrap();
    let started = std::time::Instant::now();
    let stalled = client
        .upload(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .unwrap_err();
    assert_eq!(stalled.code(), Code::DeadlineExceeded, "{stalled}");
    assert!(
        started.elapsed() >= std::time::Duration::from_millis(2900),
        "not before its timeout"
    );
    drop(stall);
    // 1 MiB of 280 kB photos: three are kept in all (one already), the next refused.
    for _ in 0..2 {
        client.upload(whole()).await.unwrap();
    }
    let full = client.upload(whole()).await.unwrap_err();
    assert_eq!(full.code(), Code::ResourceExhausted, "{full}");
    assert!(full.message().contains("up to 1 MiB"), "{full}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_connection_s_open_calls_are_capped_and_the_next_waits_its_turn() {
    use std::time::Duration;
    let (_, mut client) = start_with(caricd::Config {
        max_streams_per_connection: 1,
        ..config()
    })
    .await;
    let mut first = Draw::new(&mut client).await;
    first.send(Event::Undo(Undo {})).await;
    assert_eq!(refused(first.answer().await).code(), RefusalCode::NotOpen);
    // A second call on the same connection is held back by HTTP/2 itself.
    let mut same = client.clone();
    let second = tokio::spawn(async move {
        let mut draw = Draw::new(&mut same).await;
        draw.send(Event::Undo(Undo {})).await;
        refused(draw.answer().await).code()
    });
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert!(!second.is_finished(), "the second call waits while the first is open");
    first.close();
    assert!(first.next().await.unwrap().is_none());
    let code = tokio::time::timeout(Duration::from_secs(5), second)
        .await
        .expect("served once the first ended")
        .unwrap();
    assert_eq!(code, RefusalCode::NotOpen);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tls_handshake_that_does_not_finish_is_dropped() {
    use std::time::{Duration, Instant};
    let (cert_path, key_path) = self_signed("tls-timeout");
    let config = caricd::Config {
        tls_cert: Some(cert_path.clone()),
        tls_key: Some(key_path),
        tls_handshake_timeout_s: 1,
        token: Some("t0ken".into()),
        ..config()
    };
    let daemon = Daemon::start(config);
    let target = Target {
        ca: Some(cert_path),
        token: Some("t0ken".into()),
        ..Target::new(format!("https://localhost:{}", daemon.addr.port()))
    };
    health(target.clone()).await;
    // A client that connects and says nothing.
    let mut silent = tokio::net::TcpStream::connect(daemon.addr).await.unwrap();
    let t = Instant::now();
    assert!(
        closed_within(&mut silent, Duration::from_secs(5)).await,
        "the silent handshake is dropped"
    );
    assert!(
        t.elapsed() >= Duration::from_millis(900),
        "not before its timeout: {:?}",
        t.elapsed()
    );
    health(target).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn off_loopback_the_daemon_will_not_serve_without_tls_and_a_token() {
    for config in [
        config(),
        caricd::Config {
            token: Some("t".into()),
            ..config()
        },
    ] {
        let listener = tokio::net::TcpListener::bind("0.0.0.0:0").await.unwrap();
        let e = caricd::serve(listener, config).await.unwrap_err();
        assert!(matches!(e, caricd::ServeError::Security(_)), "{e}");
        assert!(e.to_string().contains("--insecure"), "{e}");
    }
}

async fn health(target: Target) {
    use tonic_health::pb::health_check_response::ServingStatus;
    use tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};
    let channel = loop {
        // The daemon loads its models before it listens for TLS.
        match target.connect().await {
            Ok(c) => break c,
            Err(_) => tokio::time::sleep(std::time::Duration::from_millis(100)).await,
        }
    };
    let status = HealthClient::new(channel)
        .check(HealthCheckRequest::default())
        .await
        .unwrap()
        .into_inner()
        .status();
    assert_eq!(status, ServingStatus::Serving);
}

async fn draw_once(target: Target) {
    let mut client = CaricClient::new(target.connect().await.unwrap());
    let (tx, rx) = tokio::sync::mpsc::channel(4);
    let mut answers = client
        .draw(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .unwrap()
        .into_inner();
    let open = Open {
        photo: Some(open::Photo::PhotoBytes(photo_bytes())),
        ..Default::default()
    };
    tx.send(ClientEvent {
        event: Some(Event::Open(open)),
    })
    .await
    .unwrap();
    assert!(matches!(
        answers.message().await.unwrap().unwrap().event,
        Some(Answer::Opened(_))
    ));
}

// ---------------------------------------------------------------- fuzzing

fn float() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => 0.0f32..700.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(-1e30f32),
        1 => any::<f32>(),
    ]
}

fn sample() -> impl Strategy<Value = PenSample> {
    (
        float(),
        float(),
        float(),
        prop_oneof![Just(0.0), any::<f64>(), 0.0f64..1e4],
    )
        .prop_map(|(x, y, pressure, t_ms)| PenSample { x, y, pressure, t_ms })
}

fn event() -> impl Strategy<Value = ClientEvent> {
    let enum_value = -2i32..5;
    let event = prop_oneof![
        2 => (enum_value.clone(), enum_value.clone(), proptest::option::of(sample()))
            .prop_map(|(tool, view, sample)| Event::StrokeBegin(StrokeBegin { tool, view, sample })),
        4 => proptest::collection::vec(sample(), 0..8).prop_map(|samples| Event::StrokeMove(StrokeMove { samples })),
        2 => proptest::collection::vec(sample(), 0..3).prop_map(|samples| Event::StrokeEnd(StrokeEnd { samples })),
        1 => enum_value.clone().prop_map(|view| Event::SetView(SetView { view })),
        1 => Just(Event::Undo(Undo {})),
        1 => Just(Event::Redo(Redo {})),
        1 => ".{0,8}".prop_map(|id| Event::MouthTemplate(MouthTemplate { id })),
        1 => Just(Event::EarEdit(EarEdit { traced: vec![Point { x: 1.0, y: 2.0 }], redrawn: vec![] })),
        1 => (".{0,40}", ".{0,40}", enum_value.clone())
            .prop_map(|(session_id, token, preview_kind)| Event::Resume(Resume { session_id, token, preview_size: None, preview_kind, mesh: true, preview_region: None })),
        1 => (proptest::collection::vec(any::<u8>(), 0..64), 0u32..3, 0u32..5000, 0u32..5000, enum_value.clone()).prop_map(|(bytes, face_index, width, height, preview_kind)| {
            Event::Open(Open { photo: Some(open::Photo::PhotoBytes(bytes)), face_index, preview_size: Some(Size { width, height }), face_box: None, preview_kind, mesh: face_index == 1, preview_region: (face_index == 2).then_some(caric_wire::v1::Region { x0: 10.0, y0: 10.0, x1: width as f32, y1: height as f32 }) })
        }),
    ];
    proptest::option::weighted(0.97, event).prop_map(|event| ClientEvent { event })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    /// Any sequence of events, after a real Open or without one: every
    /// answer names an event sent, in order, the stream ends cleanly when
    /// the client closes it, and the last event (an Undo) is answered.
    #[test]
    fn any_event_sequence_is_answered_in_order_and_never_breaks_the_stream(
        open_first in any::<bool>(),
        events in proptest::collection::vec(event(), 0..40),
    ) {
        let (runtime, daemon) = fuzz_daemon();
        runtime.block_on(async {
            let mut client = connect(daemon.addr).await;
            let mut draw = Draw::new(&mut client).await;
            let mut sent = 0u64;
            if open_first {
                opened(draw.open(photo_bytes()).await);
                sent += 1;
            }
            for e in &events {
                draw.send(e.event.clone().unwrap_or(Event::Undo(Undo {}))).await;
            }
            // An empty event is sent as one too.
            sent += events.len() as u64;
            draw.send(Event::Undo(Undo {})).await;
            let last = sent;
            draw.end().await;
            let mut previous = None;
            let mut answered_last = false;
            while let Some(message) = draw.next().await.expect("the stream ends cleanly") {
                let index = match message.event.expect("every message is an answer") {
                    Answer::Opened(_) => continue,
                    Answer::Updated(u) => u.event_index,
                    Answer::Refused(r) => r.event_index,
                };
                assert!(index <= last, "answer to event {index}, but only {} were sent", last + 1);
                assert!(previous.is_none_or(|p| index > p), "answers in order");
                previous = Some(index);
                answered_last |= index == last;
            }
            assert!(answered_last, "the final Undo is answered");
        });
    }
}

/// One daemon for every fuzz case (loading models once), in a runtime the
/// cases share.
fn fuzz_daemon() -> &'static (tokio::runtime::Runtime, Daemon) {
    static DAEMON: std::sync::OnceLock<(tokio::runtime::Runtime, Daemon)> = std::sync::OnceLock::new();
    DAEMON.get_or_init(|| (tokio::runtime::Runtime::new().unwrap(), Daemon::start(config())))
}
