//! caricd's sessions through a real daemon on 127.0.0.1: edits sent without
//! waiting (the newest wins, none is lost), a crash and restart in the
//! middle of a session (nothing accepted is lost), two sessions that never
//! see each other, Attach and Send, Upload, Synthesize (and a client that
//! leaves in the middle of one), and the Monitor stream.

use std::time::Duration;

use caric_imaging::{PhotoLimits, decode_photo};
use caric_stages::session::SessionEvent;
use caric_stages::sketch::View;
use caric_testkit::client::{
    Daemon, Draw, config, connect, curve, max_distance, nose_strokes, offline_session, opened, photo_bytes, refused,
    start, start_with, stroke_events, updated,
};
use caric_wire::v1::client_event::Event;
use caric_wire::v1::monitor_client::MonitorClient;
use caric_wire::v1::synthesis_progress::Progress;
use caric_wire::v1::{
    ClientEvent, ImageFormat, Open, PhotoChunk, PreviewKind, RefusalCode, SendRequest, SetView, Snapshot,
    SynthesizeRequest, Undo, Updated, WatchRequest, open,
};
use tokio_stream::StreamExt;
use tonic::Code;
use tonic::transport::Channel;

/// The nose after `u`, against the offline session's.
fn nose_distance(u: &Updated, offline: &caric_stages::session::Session) -> f32 {
    max_distance(
        curve(&u.front, "nose"),
        &offline.curves(View::Front).get("nose").unwrap().points,
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn strokes_sent_without_waiting_are_all_applied_and_the_newest_wins() {
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    let photo = photo_bytes();
    opened(draw.open(photo.clone()).await);
    let strokes = nose_strokes();
    // Both strokes, then an undo and a redo, before reading any answer.
    for (view, stroke) in &strokes {
        draw.send_stroke(*view, stroke).await;
    }
    draw.send(Event::Undo(Undo {})).await;
    draw.send(Event::Redo(caric_wire::v1::Redo {})).await;
    let mut answers = Vec::new();
    for _ in 0..4 {
        answers.push(updated(draw.answer().await));
    }
    assert_eq!(
        answers.iter().map(|u| u.event_index).collect::<Vec<_>>(),
        [3, 6, 7, 8],
        "one answer an edit, in order"
    );
    // The newest always carries the curves.
    let last = answers.last().unwrap();
    assert!(!last.superseded && last.front.is_some());
    for u in &answers {
        assert_eq!(
            u.superseded,
            u.front.is_none(),
            "a superseded answer carries no curves, any other does"
        );
    }
    // Replayed offline with the exaggerations where the daemon made them,
    // the curves are the same: no edit was lost or applied twice.
    let mut offline = offline_session(&photo);
    let edits: Vec<SessionEvent> = strokes
        .iter()
        .map(|(view, stroke)| SessionEvent::Stroke {
            view: *view,
            stroke: stroke.clone(),
        })
        .chain([SessionEvent::Undo, SessionEvent::Redo])
        .collect();
    for (edit, u) in edits.iter().zip(&answers) {
        offline.edit(edit).unwrap();
        if !u.superseded {
            offline.exaggerate().unwrap();
        }
    }
    assert!(nose_distance(last, &offline) < 1e-3);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_crash_in_the_middle_of_a_session_loses_no_accepted_stroke() {
    let config = config();
    let photo = photo_bytes();
    let strokes = nose_strokes();
    let mut offline = offline_session(&photo);

    let first = Daemon::start(config.clone());
    let mut draw = Draw::new(&mut connect(first.addr).await).await;
    let o = opened(draw.open(photo.clone()).await);
    let (view, stroke) = &strokes[0];
    let before_crash = updated(draw.stroke(*view, stroke).await);
    offline
        .apply(&SessionEvent::Stroke {
            view: *view,
            stroke: stroke.clone(),
        })
        .unwrap();
    first.kill();
    assert!(draw.next().await.is_err(), "the stream breaks with the daemon");

    // The same journal, a new daemon (and port).
    let second = Daemon::start(config);
    let mut draw = Draw::new(&mut connect(second.addr).await).await;
    let resumed = opened(draw.resume(&o.session_id, &o.token).await);
    assert_eq!(resumed.edits, 1, "the accepted stroke is there");
    assert_eq!(resumed.session_id, o.session_id);
    assert_eq!(
        curve(&resumed.front, "nose"),
        curve(&before_crash.front, "nose"),
        "and M_c is as its client last saw it"
    );
    let (view, stroke) = &strokes[1];
    let u = updated(draw.stroke(*view, stroke).await);
    assert_eq!(u.event_index, 3, "the resumed stream counts its own events from 0");
    offline
        .apply(&SessionEvent::Stroke {
            view: *view,
            stroke: stroke.clone(),
        })
        .unwrap();
    assert!(nose_distance(&u, &offline) < 1e-3, "the session goes on where it was");

    // End ends the session: it cannot be resumed any more.
    draw.end().await;
    assert!(draw.next().await.unwrap().is_none());
    let mut again = Draw::new(&mut connect(second.addr).await).await;
    assert_eq!(
        refused(again.resume(&o.session_id, &o.token).await).code(),
        RefusalCode::NoSession
    );
}

/// A crashed session's journal is a session script that rebuilds, offline
/// (as `carictl edit` does), exactly the M_c its client last saw: the
/// exaggerations where the daemon made them, its mouth and its face.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_crashed_session_s_journal_replays_offline_to_what_its_client_saw() {
    use caric_wire::v1::MouthTemplate;
    let config = config();
    let photo = photo_bytes();
    let first = Daemon::start(config.clone());
    let mut draw = Draw::new(&mut connect(first.addr).await).await;
    let o = opened(draw.open(photo.clone()).await);
    // Sent without waiting, so the daemon may exaggerate several at once.
    for (view, stroke) in &nose_strokes() {
        draw.send_stroke(*view, stroke).await;
    }
    for _ in 0..3 {
        draw.send(Event::Undo(Undo {})).await;
        draw.send(Event::Redo(caric_wire::v1::Redo {})).await;
    }
    let answers: Vec<Updated> = updates(&mut draw, 8).await;
    let last = answers.last().unwrap().clone();
    draw.send(Event::MouthTemplate(MouthTemplate { id: "obama".into() }))
        .await;
    updated(draw.answer().await);
    first.kill();

    let path = config.journal.join(&o.session_id).join("session.jsonl");
    let script = caric_session::read(&path).unwrap_or_else(|e| panic!("the journal is a session script: {e}"));
    let exaggerations = script
        .events
        .iter()
        .filter(|e| matches!(e, caric_session::Event::Exaggerate { .. }))
        .count();
    assert_eq!(
        exaggerations,
        answers.iter().filter(|u| !u.superseded).count(),
        "one mark an exaggeration"
    );
    let mut offline = offline_session(&photo);
    let replayed = offline.replay(&script);
    assert!(replayed.refused.is_empty(), "{:?}", replayed.refused);
    assert_eq!(replayed.mouth.as_deref(), Some("obama"));
    for name in ["nose", "silhouette", "lips_outer"] {
        let d = max_distance(
            curve(&last.front, name),
            &offline.curves(View::Front).get(name).unwrap().points,
        );
        assert!(d < 1e-3, "{name}: {d} px from what the client saw");
    }
}

/// The next `n` answers, each an update.
async fn updates(draw: &mut Draw, n: usize) -> Vec<Updated> {
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        out.push(updated(draw.answer().await));
    }
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_sessions_never_see_each_other() {
    let (addr, mut client) = start().await;
    let photo = photo_bytes();
    let mut a = Draw::new(&mut client).await;
    let mut b = Draw::new(&mut client).await;
    let oa = opened(a.open(photo.clone()).await);
    let ob = opened(b.open(photo.clone()).await);
    assert_ne!(oa.session_id, ob.session_id);
    assert_ne!(oa.token, ob.token);
    assert_ne!(oa.token, oa.session_id);
    let mut ua = None;
    for (view, stroke) in nose_strokes() {
        ua = Some(updated(a.stroke(view, &stroke).await));
    }
    assert_ne!(
        curve(&ua.unwrap().front, "nose"),
        curve(&ob.front, "nose"),
        "A's nose moved"
    );
    // B's curves are its own: switching view is an edit, and B's answer is
    // the unedited face's after it, as an offline session of its own gives.
    b.send(Event::SetView(SetView {
        view: caric_wire::v1::View::Side.into(),
    }))
    .await;
    let ub = updated(b.answer().await);
    let mut offline = offline_session(&photo);
    offline.apply(&SessionEvent::SwitchView(View::Side)).unwrap();
    assert!(nose_distance(&ub, &offline) < 1e-3);
    // B's token opens nothing of A's.
    let mut thief = Draw::new(&mut client).await;
    assert_eq!(
        refused(thief.resume(&oa.session_id, &ob.token).await).code(),
        RefusalCode::NoSession
    );
    let steal = SynthesizeRequest {
        session_id: oa.session_id.clone(),
        token: ob.token.clone(),
        ..Default::default()
    };
    assert_eq!(client.synthesize(steal).await.unwrap_err().code(), Code::NotFound);
    let send = SendRequest {
        session_id: oa.session_id.clone(),
        token: ob.token.clone(),
        first_event_index: 1,
        events: vec![],
    };
    assert_eq!(client.send(send).await.unwrap_err().code(), Code::NotFound);
    // The console sees both sessions, and neither token.
    let snapshot = first_snapshot(addr, |s| s.sessions.len() >= 2).await;
    let text = format!("{snapshot:?}");
    assert!(text.contains(&oa.session_id) && text.contains(&ob.session_id));
    assert!(!text.contains(&oa.token) && !text.contains(&ob.token));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn attach_and_send_drive_a_session_as_draw_does() {
    let (_, mut client) = start().await;
    let photo = photo_bytes();
    let open = Open {
        photo: Some(open::Photo::PhotoBytes(photo.clone())),
        ..Default::default()
    };
    let mut answers = client
        .attach(ClientEvent {
            event: Some(Event::Open(open)),
        })
        .await
        .unwrap()
        .into_inner();
    let next = |m: Option<caric_wire::v1::ServerEvent>| m.unwrap().event.unwrap();
    let o = opened(next(answers.message().await.unwrap()));
    let mut index = 1;
    let mut offline = offline_session(&photo);
    for (view, stroke) in nose_strokes() {
        let events: Vec<ClientEvent> = stroke_events(view, &stroke)
            .into_iter()
            .map(|e| ClientEvent { event: Some(e) })
            .collect();
        let n = events.len() as u64;
        let send = SendRequest {
            session_id: o.session_id.clone(),
            token: o.token.clone(),
            first_event_index: index,
            events,
        };
        client.send(send).await.unwrap();
        index += n;
        let u = updated(next(answers.message().await.unwrap()));
        assert_eq!(u.event_index, index - 1);
        offline.apply(&SessionEvent::Stroke { view, stroke }).unwrap();
        assert!(nose_distance(&u, &offline) < 1e-3);
    }
    // A Send sent twice (or lost) is refused whole.
    let undo = || {
        vec![ClientEvent {
            event: Some(Event::Undo(Undo {})),
        }]
    };
    let stale = SendRequest {
        session_id: o.session_id.clone(),
        token: o.token.clone(),
        first_event_index: index - 1,
        events: undo(),
    };
    assert_eq!(client.send(stale).await.unwrap_err().code(), Code::FailedPrecondition);
    let good = SendRequest {
        session_id: o.session_id.clone(),
        token: o.token.clone(),
        first_event_index: index,
        events: undo(),
    };
    client.send(good).await.unwrap();
    assert_eq!(updated(next(answers.message().await.unwrap())).event_index, index);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_uploaded_photo_opens_sessions_by_id() {
    let (_, mut client) = start().await;
    let photo = photo_bytes();
    let chunks: Vec<PhotoChunk> = photo
        .chunks(64 << 10)
        .map(|data| PhotoChunk {
            total_bytes: photo.len() as u64,
            data: data.to_vec(),
        })
        .collect();
    let uploaded = client.upload(tokio_stream::iter(chunks)).await.unwrap().into_inner();
    let sha256 = "0930e3aa8cae5920329c0c8cbc6a2ab70f47b0e67b432875beaa95cbf7e741f6";
    assert_eq!(uploaded.sha256, sha256, "the replay format's checksum of obama.jpg");
    let size = uploaded.photo_size.unwrap();
    let image = decode_photo(&photo, PhotoLimits::default()).unwrap();
    assert_eq!((size.width, size.height), image.dimensions());
    for _ in 0..2 {
        let mut draw = Draw::new(&mut client).await;
        draw.send(Event::Open(Open {
            photo: Some(open::Photo::PhotoId(uploaded.photo_id.clone())),
            ..Default::default()
        }))
        .await;
        opened(draw.answer().await);
    }
    let mut draw = Draw::new(&mut client).await;
    draw.send(Event::Open(Open {
        photo: Some(open::Photo::PhotoId("0".repeat(32))),
        ..Default::default()
    }))
    .await;
    let r = refused(draw.answer().await);
    assert_eq!(r.code(), RefusalCode::BadEvent);
    assert!(r.message.contains("no uploaded photo"), "{}", r.message);
    // Not a photo, and fewer bytes than announced, are refused.
    let text = PhotoChunk {
        total_bytes: 11,
        data: b"not a photo".to_vec(),
    };
    assert_eq!(
        client.upload(tokio_stream::iter([text])).await.unwrap_err().code(),
        Code::InvalidArgument
    );
    let short = PhotoChunk {
        total_bytes: 1000,
        data: photo[..10].to_vec(),
    };
    assert_eq!(
        client.upload(tokio_stream::iter([short])).await.unwrap_err().code(),
        Code::InvalidArgument
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn synthesize_streams_each_stage_then_the_picture_and_the_mesh() {
    let (_, mut client) = start().await;
    let photo = photo_bytes();
    let mut draw = Draw::new(&mut client).await;
    let o = opened(draw.open(photo.clone()).await);
    for (view, stroke) in nose_strokes() {
        updated(draw.stroke(view, &stroke).await);
    }
    let request = SynthesizeRequest {
        session_id: o.session_id.clone(),
        token: o.token.clone(),
        format: ImageFormat::Png.into(),
        include_mesh: true,
    };
    let mut progress = client.synthesize(request).await.unwrap().into_inner();
    let (mut stages, mut picture, mut mesh, mut done) = (Vec::new(), Vec::new(), Vec::new(), None);
    while let Some(p) = progress.message().await.unwrap() {
        assert!(done.is_none(), "nothing after Done");
        match p.progress.unwrap() {
            Progress::StageDone(t) => stages.push(t.stage),
            Progress::Picture(c) => {
                assert_eq!(c.offset, picture.len() as u64, "chunks in order");
                picture.extend(c.data);
                assert!(picture.len() as u64 <= c.total_bytes);
            }
            Progress::Mesh(c) => {
                assert_eq!(c.offset, mesh.len() as u64);
                mesh.extend(c.data);
            }
            Progress::Done(d) => done = Some(d),
        }
    }
    assert_eq!(
        stages,
        ["render", "detailEnhance", "3dWarping", "bgFusing", "reShading"]
    );
    let done = done.expect("Done ends the stream");
    let image = caric_imaging::image::load_from_memory_with_format(&picture, caric_imaging::image::ImageFormat::Png)
        .unwrap()
        .to_rgb8();
    let photo_image = decode_photo(&photo, PhotoLimits::default()).unwrap();
    assert_eq!(
        image.dimensions(),
        photo_image.dimensions(),
        "the photo's full resolution"
    );
    let size = done.picture_size.unwrap();
    assert_eq!((size.width, size.height), image.dimensions());
    // The face changed, the corners did not.
    let changed = image
        .as_raw()
        .iter()
        .zip(photo_image.as_raw())
        .filter(|(a, b)| a.abs_diff(**b) > 8)
        .count();
    assert!(changed > 1000, "only {changed} samples changed");
    assert_eq!(image.get_pixel(0, 0), photo_image.get_pixel(0, 0));
    let mesh = String::from_utf8(mesh).unwrap();
    let vertices = mesh.lines().filter(|l| l.starts_with("v ")).count();
    assert_eq!(vertices, mesh.lines().filter(|l| l.starts_with("vt ")).count());
    assert!(vertices > 1000 && mesh.lines().any(|l| l.starts_with("f ")));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_leaves_in_the_middle_of_a_synthesis_cancels_it() {
    let (addr, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    let o = opened(draw.open(photo_bytes()).await);
    let (view, stroke) = &nose_strokes()[0];
    updated(draw.stroke(*view, stroke).await);
    let request = SynthesizeRequest {
        session_id: o.session_id.clone(),
        token: o.token.clone(),
        ..Default::default()
    };
    let mut progress = client.synthesize(request).await.unwrap().into_inner();
    assert!(matches!(
        progress.message().await.unwrap().unwrap().progress,
        Some(Progress::StageDone(_))
    ));
    drop(progress);
    let snapshot = first_snapshot(addr, |s| s.cancelled >= 1).await;
    assert_eq!(snapshot.cancelled, 1);
    // The session goes on.
    draw.send(Event::Undo(Undo {})).await;
    updated(draw.answer().await);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn syntheses_are_one_a_session_and_capped_over_the_daemon() {
    let (_, mut client) = start_with(caricd::Config {
        max_syntheses: 1,
        ..config()
    })
    .await;
    let (mut a, mut b) = (Draw::new(&mut client).await, Draw::new(&mut client).await);
    let (oa, ob) = (opened(a.open(photo_bytes()).await), opened(b.open(photo_bytes()).await));
    let (view, stroke) = &nose_strokes()[0];
    updated(a.stroke(*view, stroke).await);
    let request = |o: &caric_wire::v1::Opened| SynthesizeRequest {
        session_id: o.session_id.clone(),
        token: o.token.clone(),
        ..Default::default()
    };
    let mut running = client.synthesize(request(&oa)).await.unwrap().into_inner();
    assert!(matches!(
        running.message().await.unwrap().unwrap().progress,
        Some(Progress::StageDone(_))
    ));
    let again = client.synthesize(request(&oa)).await.unwrap_err();
    assert_eq!(again.code(), Code::ResourceExhausted, "{again}");
    assert!(again.message().contains("under way already"), "{again}");
    let other = client.synthesize(request(&ob)).await.unwrap_err();
    assert_eq!(other.code(), Code::ResourceExhausted, "{other}");
    assert!(other.message().contains("syntheses are waiting or running"), "{other}");
    // Once the first is done (the daemon learns it just after its client
    // does), both may ask again.
    while running.message().await.unwrap().is_some() {}
    for o in [&ob, &oa] {
        let mut tries = 0;
        let mut progress = loop {
            match client.synthesize(request(o)).await {
                Ok(p) => break p.into_inner(),
                Err(e) if e.code() == Code::ResourceExhausted && tries < 40 => tries += 1,
                Err(e) => panic!("{e}"),
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        };
        while let Some(p) = progress.message().await.unwrap() {
            if let Some(Progress::Done(_)) = p.progress {
                break;
            }
        }
        while progress.message().await.unwrap().is_some() {}
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_resumed_session_tells_its_view_mouth_and_ear() {
    use caric_wire::v1::{EarEdit, MouthTemplate, Point, View as WireView};
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    let o = opened(draw.open(photo_bytes()).await);
    assert_eq!(
        (o.view(), o.mouth_template.as_str(), o.ear.clone()),
        (WireView::Front, "auto", None)
    );
    let point = |x, y| Point { x, y };
    let ear = EarEdit {
        traced: vec![point(300.0, 200.0), point(305.0, 260.0)],
        redrawn: vec![point(292.0, 198.0), point(296.0, 262.0)],
    };
    for event in [
        Event::MouthTemplate(MouthTemplate { id: "obama".into() }),
        Event::EarEdit(ear.clone()),
        Event::SetView(SetView {
            view: WireView::Side.into(),
        }),
    ] {
        draw.send(event).await;
        updated(draw.answer().await);
    }
    draw.close();
    assert!(draw.next().await.unwrap().is_none());
    let mut again = Draw::new(&mut client).await;
    let r = opened(again.resume(&o.session_id, &o.token).await);
    assert_eq!(
        (r.view(), r.mouth_template.as_str(), r.ear),
        (WireView::Side, "obama", Some(ear))
    );
    again.end().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_monitor_shows_sessions_latencies_and_counts() {
    let (addr, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    let o = opened(draw.open(photo_bytes()).await);
    for (view, stroke) in nose_strokes() {
        updated(draw.stroke(view, &stroke).await);
    }
    draw.send(Event::Redo(caric_wire::v1::Redo {})).await;
    refused(draw.answer().await);
    let snapshot = first_snapshot(addr, |s| s.sessions.iter().any(|i| i.events >= 8)).await;
    let info = snapshot.sessions.iter().find(|i| i.session_id == o.session_id).unwrap();
    assert_eq!(
        (info.events, info.refused),
        (8, 1),
        "open, two strokes of three events, one redo"
    );
    assert!(info.peer.starts_with("127.0.0.1:"), "{}", info.peer);
    assert_eq!(
        info.photo_size.unwrap().width,
        decode_photo(&photo_bytes(), PhotoLimits::default()).unwrap().width()
    );
    assert!(info.last_timings.iter().any(|t| t.stage == "caricInfer" && t.ms > 0.0));
    let count = |stage: &str| {
        snapshot
            .stages
            .iter()
            .find(|h| h.stage == stage)
            .map(|h| h.counts.iter().sum::<u64>())
            .unwrap()
    };
    assert_eq!(count("caricRecon"), 2);
    assert_eq!(count("expression"), 2, "the console sees the expression stage's time");
    assert_eq!(count("roundTrip"), 3, "Opened and two strokes (refusals are not timed)");
    assert_eq!(count("shapeRec"), 1);
    assert!(snapshot.refused >= 1 && snapshot.uptime_s > 0.0);
    // End ends the session: the next snapshots lose it.
    draw.end().await;
    assert!(draw.next().await.unwrap().is_none());
    first_snapshot(addr, |s| s.sessions.iter().all(|i| i.session_id != o.session_id)).await;
}

/// The first Monitor snapshot for which `wanted` holds (within 20 s).
async fn first_snapshot(addr: std::net::SocketAddr, wanted: impl Fn(&Snapshot) -> bool) -> Snapshot {
    let channel = Channel::from_shared(format!("http://{addr}"))
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut watch = MonitorClient::new(channel)
        .watch(WatchRequest { interval_ms: 50 })
        .await
        .unwrap()
        .into_inner();
    let found = tokio::time::timeout(Duration::from_secs(20), async {
        while let Some(s) = watch.next().await {
            let s = s.unwrap();
            if wanted(&s) {
                return s;
            }
        }
        panic!("the monitor stream ended");
    });
    found.await.expect("no snapshot showed it within 20 s")
}

/// A journalled session names its face by box as well as by number: after a
/// restart that numbers the faces differently (here, the number rewritten in
/// the journal), it resumes on the face it was opened on.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_journalled_session_keeps_its_face_when_the_faces_are_renumbered() {
    use caric_wire::v1::{Face, Open, client_event::Event, open};
    let config = config();
    let group = std::fs::read(caric_testkit::client::tests_dir().join("fixtures/group.jpg")).unwrap();
    let first = Daemon::start(config.clone());
    let mut draw = Draw::new(&mut connect(first.addr).await).await;
    let probe = opened(draw.open(group.clone()).await);
    let f: Face = probe.faces[2];
    let mut draw = Draw::new(&mut connect(first.addr).await).await;
    draw.send(Event::Open(Open {
        photo: Some(open::Photo::PhotoBytes(group)),
        face_index: 2,
        preview_size: None,
        face_box: None,
        ..Default::default()
    }))
    .await;
    let o = opened(draw.answer().await);
    assert_eq!(o.face_index, 2);
    first.kill();

    let dir = config.journal.join(&o.session_id);
    let script_path = dir.join("session.jsonl");
    let text = std::fs::read_to_string(&script_path).unwrap();
    let script = caric_session::parse(&text, &dir).unwrap();
    assert_eq!(script.face, 2);
    assert_eq!(
        script.face_box,
        Some([f.x, f.y, f.x + f.width, f.y + f.height]),
        "the journal records the face's box"
    );
    std::fs::write(&script_path, text.replace("{\"face\":2}", "{\"face\":0}")).unwrap();
    assert_eq!(
        caric_session::parse(&std::fs::read_to_string(&script_path).unwrap(), &dir)
            .unwrap()
            .face,
        0
    );

    let second = Daemon::start(config);
    let mut draw = Draw::new(&mut connect(second.addr).await).await;
    let resumed = opened(draw.resume(&o.session_id, &o.token).await);
    assert_eq!(resumed.face_index, 2, "found again by its box");
    assert_eq!(curve(&resumed.front, "silhouette"), curve(&o.front, "silhouette"));
}

/// Waits until the Monitor shows session `id` detached: the daemon has seen
/// its stream stop.
async fn detached(addr: std::net::SocketAddr, id: &str) {
    let state = caric_wire::v1::SessionState::Detached as i32;
    first_snapshot(addr, |s| {
        s.sessions.iter().any(|i| i.session_id == id && i.state == state)
    })
    .await;
}

/// Whether `path` is gone within 5 s (a journal is deleted off the hub's
/// task).
async fn gone(path: &std::path::Path) -> bool {
    for _ in 0..100 {
        if !path.exists() {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    false
}

/// Resumes `o` on a stream of a new connection: it holds `edits` edits.
/// Then End ends it: its journal goes, and it cannot be resumed again.
async fn resumes_then_ends(
    addr: std::net::SocketAddr,
    journal: &std::path::Path,
    o: &caric_wire::v1::Opened,
    edits: u64,
    how: &str,
) {
    let mut draw = Draw::new(&mut connect(addr).await).await;
    let resumed = opened(draw.resume(&o.session_id, &o.token).await);
    assert_eq!(
        resumed.edits, edits,
        "{how}: the session is there to resume, its stroke in it"
    );
    assert!(journal.join(&o.session_id).is_dir(), "{how}: and its journal");
    draw.end().await;
    assert!(
        draw.next().await.expect("End ends the stream cleanly").is_none(),
        "{how}: nothing after End"
    );
    let mut again = Draw::new(&mut connect(addr).await).await;
    assert_eq!(
        refused(again.resume(&o.session_id, &o.token).await).code(),
        RefusalCode::NoSession,
        "{how}: End ended it"
    );
    assert!(
        gone(&journal.join(&o.session_id)).await,
        "{how}: its journal is deleted"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_ends_only_on_end_however_its_stream_stops() {
    let config = config();
    let journal = config.journal.clone();
    let (addr, _) = start_with(config).await;
    let photo = photo_bytes();
    let (view, stroke) = nose_strokes().remove(0);

    // The client cancels its call (an HTTP/2 reset, CANCEL): the response
    // stream dropped, the connection kept.
    let mut client = connect(addr).await;
    let mut draw = Draw::new(&mut client).await;
    let o = opened(draw.open(photo.clone()).await);
    updated(draw.stroke(view, &stroke).await);
    drop(draw);
    detached(addr, &o.session_id).await;
    resumes_then_ends(addr, &journal, &o, 1, "cancelled").await;

    // The client closes its side without End, and reads the stream to its end.
    let mut draw = Draw::new(&mut client).await;
    let o = opened(draw.open(photo.clone()).await);
    updated(draw.stroke(view, &stroke).await);
    draw.close();
    assert!(draw.next().await.unwrap().is_none(), "the daemon ends the stream");
    detached(addr, &o.session_id).await;
    resumes_then_ends(addr, &journal, &o, 1, "closed without End").await;

    // The call's deadline passes.
    let (tx, rx) = tokio::sync::mpsc::channel(8);
    let mut request = tonic::Request::new(tokio_stream::wrappers::ReceiverStream::new(rx));
    request.set_timeout(Duration::from_secs(3));
    let mut answers = client.draw(request).await.unwrap().into_inner();
    let open = Open {
        photo: Some(open::Photo::PhotoBytes(photo.clone())),
        ..Default::default()
    };
    tx.send(ClientEvent {
        event: Some(Event::Open(open)),
    })
    .await
    .unwrap();
    let o = opened(answers.message().await.unwrap().unwrap().event.unwrap());
    for e in stroke_events(view, &stroke) {
        tx.send(ClientEvent { event: Some(e) }).await.unwrap();
    }
    updated(answers.message().await.unwrap().unwrap().event.unwrap());
    // At its deadline a gRPC client gives up on the call (grpc-go, grpcio and
    // grpc-web reset the stream); tonic's leaves that to its caller.
    assert!(
        tokio::time::timeout(Duration::from_secs(3), answers.message())
            .await
            .is_err(),
        "nothing more to answer"
    );
    drop((answers, tx));
    detached(addr, &o.session_id).await;
    resumes_then_ends(addr, &journal, &o, 1, "past its deadline").await;

    // The client's connection closes under it (its channel closed, its
    // process gone): the client talks through a TCP relay that is dropped.
    let relay = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let relay_addr = relay.local_addr().unwrap();
    let relaying = tokio::spawn(async move {
        let (mut near, _) = relay.accept().await.unwrap();
        let mut far = tokio::net::TcpStream::connect(addr).await.unwrap();
        let _ = tokio::io::copy_bidirectional(&mut near, &mut far).await;
    });
    let mut draw = Draw::new(&mut connect(relay_addr).await).await;
    let o = opened(draw.open(photo.clone()).await);
    updated(draw.stroke(view, &stroke).await);
    relaying.abort();
    // The daemon sees the connection close (HTTP/2 fails its open streams),
    // and the session waits for Resume with all of it there.
    detached(addr, &o.session_id).await;
    resumes_then_ends(addr, &journal, &o, 1, "connection closed").await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_attach_session_left_without_end_is_ended_after_the_grace_unless_resumed() {
    let config = caricd::Config {
        detach_grace_s: 2,
        ..config()
    };
    let journal = config.journal.clone();
    let (addr, mut client) = start_with(config).await;
    let photo = photo_bytes();
    let attach = |client: &mut caric_wire::v1::caric_client::CaricClient<Channel>| {
        let open = Open {
            photo: Some(open::Photo::PhotoBytes(photo.clone())),
            ..Default::default()
        };
        let mut client = client.clone();
        async move {
            client
                .attach(ClientEvent {
                    event: Some(Event::Open(open)),
                })
                .await
                .unwrap()
                .into_inner()
        }
    };

    // A tab closed: its Attach stream cancelled. Within the grace a reload
    // resumes the session (through Attach, as the page would)…
    let mut answers = attach(&mut client).await;
    let o = opened(answers.message().await.unwrap().unwrap().event.unwrap());
    drop(answers);
    detached(addr, &o.session_id).await;
    let resume = caric_wire::v1::Resume {
        session_id: o.session_id.clone(),
        token: o.token.clone(),
        preview_size: None,
        ..Default::default()
    };
    let mut again = client
        .attach(ClientEvent {
            event: Some(Event::Resume(resume)),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        opened(again.message().await.unwrap().unwrap().event.unwrap()).session_id,
        o.session_id,
        "a reload within the grace resumes it"
    );
    // …and the resumed one, left again, is ended once the grace is over:
    // its slot, its memory and its photo on disk given back.
    drop(again);
    detached(addr, &o.session_id).await;
    first_snapshot(addr, |s| s.sessions.iter().all(|i| i.session_id != o.session_id)).await;
    assert!(gone(&journal.join(&o.session_id)).await, "its journal is deleted");

    // A Draw session is not a tab: left without End, it outlasts the grace.
    let mut draw = Draw::new(&mut client).await;
    let d = opened(draw.open(photo.clone()).await);
    drop(draw);
    detached(addr, &d.session_id).await;
    tokio::time::sleep(Duration::from_secs(4)).await;
    resumes_then_ends(addr, &journal, &d, 0, "a Draw session past the grace").await;

    // End sent through Send ends an Attach session at once.
    let mut answers = attach(&mut client).await;
    let o = opened(answers.message().await.unwrap().unwrap().event.unwrap());
    let end = SendRequest {
        session_id: o.session_id.clone(),
        token: o.token.clone(),
        first_event_index: 1,
        events: vec![ClientEvent {
            event: Some(Event::End(caric_wire::v1::End {})),
        }],
    };
    client.send(end).await.unwrap();
    assert!(
        answers.message().await.unwrap().is_none(),
        "End ends the Attach stream cleanly"
    );
    assert!(
        gone(&journal.join(&o.session_id)).await,
        "and the session with its journal"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_that_does_not_restore_is_set_aside_and_the_others_serve() {
    let config = config();
    let journal = config.journal.clone();
    let photo = photo_bytes();
    let (view, stroke) = nose_strokes().remove(0);
    let first = Daemon::start(config.clone());
    let mut a = Draw::new(&mut connect(first.addr).await).await;
    let oa = opened(a.open(photo.clone()).await);
    updated(a.stroke(view, &stroke).await);
    let mut b = Draw::new(&mut connect(first.addr).await).await;
    let ob = opened(b.open(photo.clone()).await);
    first.kill();
    // B's journal still reads, but its replay cannot open its photo.
    std::fs::write(journal.join(&ob.session_id).join("photo"), b"not a photo").unwrap();

    let second = Daemon::start(config);
    let mut again = Draw::new(&mut connect(second.addr).await).await;
    assert_eq!(
        opened(again.resume(&oa.session_id, &oa.token).await).edits,
        1,
        "A is restored"
    );
    let mut lost = Draw::new(&mut connect(second.addr).await).await;
    assert_eq!(
        refused(lost.resume(&ob.session_id, &ob.token).await).code(),
        RefusalCode::NoSession,
        "B is not served"
    );
    assert!(
        journal.join(&ob.session_id).is_dir(),
        "B's journal is kept, to be looked at"
    );
    let snapshot = first_snapshot(second.addr, |s| {
        s.sessions.iter().any(|i| i.session_id == oa.session_id)
    })
    .await;
    assert_eq!(snapshot.set_aside, 1, "the console hears of it");
    again.end().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_journalled_photo_keeps_its_pixels_and_loses_its_metadata() {
    let config = config();
    let journal = config.journal.clone();
    let (_, mut client) = start_with(config).await;
    let photo = photo_bytes();
    let has = |hay: &[u8], needle: &[u8]| hay.windows(needle.len()).any(|w| w == needle);
    assert!(
        has(&photo, b"Exif") && has(&photo, b"ns.adobe.com/xap"),
        "the fixture carries EXIF and XMP"
    );
    let mut draw = Draw::new(&mut client).await;
    let o = opened(draw.open(photo.clone()).await);
    let kept = std::fs::read(journal.join(&o.session_id).join("photo")).unwrap();
    assert!(
        !has(&kept, b"Exif") && !has(&kept, b"ns.adobe.com/xap"),
        "neither is kept"
    );
    let limits = PhotoLimits::default();
    assert_eq!(
        decode_photo(&kept, limits).unwrap(),
        decode_photo(&photo, limits).unwrap(),
        "the same pixels"
    );
    draw.end().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_resumed_session_s_opened_carries_its_preview() {
    let (addr, mut client) = start().await;
    let photo = photo_bytes();
    let (view, stroke) = nose_strokes().remove(0);
    let mut draw = Draw::new(&mut client).await;
    let o = opened(
        draw.open_with_preview(photo.clone(), Some((455, 568)), PreviewKind::Jpeg)
            .await,
    );
    assert_eq!(
        caric_imaging::image::load_from_memory(&o.preview_jpeg).unwrap().width(),
        455,
        "Opened shows the photo at the size asked"
    );
    let u = updated(draw.stroke(view, &stroke).await);
    draw.close();
    assert!(draw.next().await.unwrap().is_none());
    let mut again = Draw::new(&mut connect(addr).await).await;
    let resume = caric_wire::v1::Resume {
        session_id: o.session_id.clone(),
        token: o.token.clone(),
        preview_size: Some(caric_wire::v1::Size {
            width: 455,
            height: 568,
        }),
        ..Default::default()
    };
    again.send(Event::Resume(resume)).await;
    let r = opened(again.answer().await);
    assert_eq!(
        r.preview_jpeg, u.preview_jpeg,
        "the resumed session's preview is its last, with the stroke"
    );
    assert_ne!(r.preview_jpeg, o.preview_jpeg);
    again.end().await;
}
