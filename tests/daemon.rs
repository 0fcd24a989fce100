//! caricd on 127.0.0.1: a drawing stream gives the curves the offline
//! session gives; refused events (before open, not a photo, NaN and far-off
//! samples, an unknown mouth template) name their event and leave the
//! session usable; the health service answers, and reflection lists the
//! services.

use caric_imaging::{PhotoLimits, Plane, decode_photo};
use caric_stages::session::SessionEvent;
use caric_stages::sketch::View;
use caric_testkit::client::{
    Draw, curve, max_distance, nose_strokes, offline_session, opened, photo_bytes, refused, start, updated,
};
use caric_wire::v1::client_event::Event;
use caric_wire::v1::{
    Auto, MouthTemplate, PreviewKind, RefusalCode, SetExpression, SetPreview, SynthesizeRequest, Undo,
};
use tonic::transport::Channel;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stroke_pair_through_the_daemon_gives_the_offline_session_s_curves() {
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    let photo = photo_bytes();
    let mut offline = offline_session(&photo);

    let o = opened(draw.open(photo).await);
    assert_eq!(o.session_id.len(), 32);
    assert!(o.session_id.chars().all(|c| c.is_ascii_hexdigit()));
    let image = decode_photo(&photo_bytes(), PhotoLimits::default()).unwrap();
    let size = o.photo_size.unwrap();
    assert_eq!((size.width, size.height), (image.width(), image.height()));
    assert!(!o.faces.is_empty() && o.faces[0].width > 50.0 && o.faces[0].score > 0.5);
    let nose0 = curve(&o.front, "nose").to_vec();
    assert!(max_distance(&nose0, &offline.curves(View::Front).get("nose").unwrap().points) < 1e-3);
    assert!(!curve(&o.side, "profile").is_empty());

    let strokes = nose_strokes();
    let mut last = None;
    for (k, (view, stroke)) in strokes.iter().enumerate() {
        let u = updated(draw.stroke(*view, stroke).await);
        // Open is event 0; each stroke is begin, move, end.
        assert_eq!(u.event_index, 3 * k as u64 + 3);
        assert_eq!(
            u.timings.iter().map(|t| t.stage.as_str()).collect::<Vec<_>>(),
            ["sketch", "caricInfer", "caricRecon", "expression", "journal"]
        );
        offline
            .apply(&SessionEvent::Stroke {
                view: *view,
                stroke: stroke.clone(),
            })
            .unwrap();
        last = Some(u);
    }
    let u = last.unwrap();
    let nose = curve(&u.front, "nose");
    let expected = offline.curves(View::Front);
    let d = max_distance(nose, &expected.get("nose").unwrap().points);
    assert!(d < 1e-3, "the daemon's nose is {d} px from the offline session's");
    // The redraw moved the nose (the comparison is not of two unedited faces).
    let moved = nose.iter().zip(&nose0).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(moved > 2.0, "the nose moved only {moved} px");
    let side = offline.curves(View::Side);
    assert!(max_distance(curve(&u.side, "profile"), &side.get("profile").unwrap().points) < 1e-3);
}

/// "auto" through the daemon: both views' curves as the offline session's
/// auto gives them; a strength out of range is refused and changes nothing;
/// one Undo takes the auto back.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_auto_is_answered_with_the_offline_session_s_curves_and_undone_in_one_step() {
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    let o = opened(draw.open(photo_bytes()).await);
    draw.send(Event::Auto(Auto { strength: 5.0 })).await;
    let r = refused(draw.answer().await);
    assert_eq!(r.code(), RefusalCode::BadEvent);
    assert!(r.message.contains("auto strength 5"), "{}", r.message);
    draw.send(Event::Auto(Auto { strength: 0.8 })).await;
    let u = updated(draw.answer().await);
    let mut offline = offline_session(&photo_bytes());
    offline.apply(&SessionEvent::Auto { strength: 0.8 }).unwrap();
    for (got, view, key) in [(&u.front, View::Front, "nose"), (&u.side, View::Side, "profile")] {
        let want = offline.curves(view);
        assert!(
            max_distance(curve(got, key), &want.get(key).unwrap().points) < 1e-3,
            "{key}"
        );
    }
    let pairs = |flat: &[f32]| flat.chunks(2).map(|p| [p[0], p[1]]).collect::<Vec<_>>();
    let opened_silhouette = pairs(curve(&o.front, "silhouette"));
    assert!(
        max_distance(curve(&u.front, "silhouette"), &opened_silhouette) > 2.0,
        "the auto moved the face"
    );
    draw.send(Event::Undo(Undo {})).await;
    let back = updated(draw.answer().await);
    // As the offline session undone (caricNet's λ of the unedited sketch).
    offline.apply(&SessionEvent::Undo).unwrap();
    let undone = offline.curves(View::Front);
    assert!(max_distance(curve(&back.front, "nose"), &undone.get("nose").unwrap().points) < 1e-3);
    assert!(
        max_distance(curve(&back.front, "silhouette"), &opened_silhouette) < 1.0,
        "one undo takes it back"
    );
    draw.end().await;
}

/// An expression edit through the daemon: unknown shapes and scores out of
/// range refused; jawOpen 0.6 answered with the offline session's curves
/// (the lips parted), one Undo takes it back.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_expression_edit_is_answered_with_the_offline_session_s_curves() {
    use caric_stages::expression::RigShape;
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    let o = opened(draw.open(photo_bytes()).await);
    let set = |pairs: &[(&str, f64)]| {
        Event::SetExpression(SetExpression {
            scores: pairs.iter().map(|&(k, v)| (k.to_string(), v)).collect(),
        })
    };
    for (bad, why) in [
        (("tongueOut", 0.5), "no shape \"tongueOut\""),
        (("jawOpen", 2.0), "jawOpen 2"),
    ] {
        draw.send(set(&[bad])).await;
        let r = refused(draw.answer().await);
        assert_eq!(r.code(), RefusalCode::BadEvent);
        assert!(r.message.contains(why), "{}", r.message);
    }
    draw.send(set(&[("jawOpen", 0.6)])).await;
    let u = updated(draw.answer().await);
    let mut offline = offline_session(&photo_bytes());
    offline
        .apply(&SessionEvent::Expression {
            scores: vec![(RigShape::JawOpen, 0.6)],
        })
        .unwrap();
    let want = offline.curves(View::Front);
    let lips = curve(&u.front, "lips_inner");
    assert!(max_distance(lips, &want.get("lips_inner").unwrap().points) < 1e-3);
    let pairs = |flat: &[f32]| flat.chunks(2).map(|p| [p[0], p[1]]).collect::<Vec<_>>();
    assert!(
        max_distance(lips, &pairs(curve(&o.front, "lips_inner"))) > 5.0,
        "the lips parted"
    );
    draw.send(Event::Undo(Undo {})).await;
    let back = updated(draw.answer().await);
    offline.apply(&SessionEvent::Undo).unwrap();
    let undone = offline.curves(View::Front);
    assert!(
        max_distance(
            curve(&back.front, "lips_inner"),
            &undone.get("lips_inner").unwrap().points
        ) < 1e-3
    );
    draw.end().await;
}

/// Whether the synthesis will fill the mouth, answered with every edit so
/// that a page drawing its own preview shows the mouth the sketch opens:
/// not on biden.jpg's closed mouth as it is, yes with the jaw opened (the
/// `auto` fill), no longer once undone, and not with the fill off.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn each_answer_says_whether_the_mouth_will_be_filled() {
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    let biden = std::fs::read(caric_testkit::fixtures::fixture("biden.jpg")).unwrap();
    let o = opened(draw.open(biden).await);
    assert!(!o.mouth_filled, "a closed mouth as it is");
    let jaw = || {
        Event::SetExpression(SetExpression {
            scores: [("jawOpen".to_string(), 0.6)].into(),
        })
    };
    draw.send(jaw()).await;
    assert!(updated(draw.answer().await).mouth_filled, "the jaw opened");
    draw.send(Event::Undo(Undo {})).await;
    assert!(!updated(draw.answer().await).mouth_filled, "undone");
    draw.send(Event::MouthTemplate(MouthTemplate { id: String::new() }))
        .await;
    assert!(!updated(draw.answer().await).mouth_filled, "the fill off");
    draw.send(jaw()).await;
    assert!(!updated(draw.answer().await).mouth_filled, "opened with the fill off");
    draw.end().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn events_before_open_are_refused_and_the_stream_stays_usable() {
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    draw.send(Event::Undo(Undo {})).await;
    let r = refused(draw.answer().await);
    assert_eq!((r.event_index, r.code()), (0, RefusalCode::NotOpen));
    assert!(r.message.contains("Open"), "{}", r.message);
    let (view, stroke) = &nose_strokes()[0];
    let r = refused(draw.stroke(*view, stroke).await);
    assert_eq!(
        (r.event_index, r.code()),
        (1, RefusalCode::NotOpen),
        "the stroke's begin is refused first"
    );
    // Its move and end are refused too, each by its own index.
    for index in [2, 3] {
        assert_eq!(refused(draw.answer().await).event_index, index);
    }
    opened(draw.open(photo_bytes()).await);
    let r = refused({
        draw.send(Event::Undo(Undo {})).await;
        draw.answer().await
    });
    assert_eq!((r.event_index, r.code()), (5, RefusalCode::NothingToUndo));
    // A mouth template that is not bundled is refused by name.
    draw.send(Event::MouthTemplate(MouthTemplate { id: "nobody".into() }))
        .await;
    let r = refused(draw.answer().await);
    assert_eq!(r.code(), RefusalCode::BadEvent);
    assert!(r.message.contains("obama"), "it names those there are: {}", r.message);
    // An ear outline that cannot be warped is refused when sent, not at the
    // synthesis: one point, or a point off the photo.
    let point = |x, y| caric_wire::v1::Point { x, y };
    let outline = vec![point(300.0, 200.0), point(305.0, 260.0)];
    for (traced, says) in [
        (vec![point(300.0, 200.0)], "at least 2"),
        (vec![point(300.0, 200.0), point(1e5, 260.0)], "outside"),
    ] {
        draw.send(Event::EarEdit(caric_wire::v1::EarEdit {
            traced,
            redrawn: outline.clone(),
        }))
        .await;
        let r = refused(draw.answer().await);
        assert_eq!(r.code(), RefusalCode::BadEvent);
        assert!(r.message.contains(says), "{}", r.message);
    }
    updated(draw.stroke(*view, stroke).await);
    let status = client.synthesize(SynthesizeRequest::default()).await.unwrap_err();
    assert_eq!(status.code(), tonic::Code::NotFound, "no such session");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_non_image_photo_is_refused_with_a_clear_message() {
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    let r = refused(draw.open(b"GIF? no: plain text, not a photo".to_vec()).await);
    assert_eq!(r.code(), RefusalCode::BadPhoto);
    assert!(r.message.contains("not an image"), "{}", r.message);
    let mut truncated = photo_bytes();
    truncated.truncate(truncated.len() / 2);
    let r = refused(draw.open(truncated).await);
    assert_eq!((r.event_index, r.code()), (1, RefusalCode::BadPhoto));
    assert!(r.message.contains("end-of-image"), "{}", r.message);
    opened(draw.open(photo_bytes()).await);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn nan_and_far_off_samples_are_refused_and_the_session_stays_usable() {
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    opened(draw.open(photo_bytes()).await);
    let (view, stroke) = &nose_strokes()[0];
    for (bad, says) in [(f32::NAN, "not finite"), (1e30, "outside")] {
        let mut s = stroke.clone();
        s.samples[5].x = bad;
        let r = refused(draw.stroke(*view, &s).await);
        assert_eq!(r.code(), RefusalCode::BadStroke);
        assert!(
            r.message.contains(says) && r.message.contains("sample 5"),
            "{}",
            r.message
        );
    }
    let u = updated(draw.stroke(*view, stroke).await);
    assert_eq!(u.event_index, 9);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_health_service_answers_serving() {
    use tonic_health::pb::health_check_response::ServingStatus;
    use tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};
    let (addr, _) = start().await;
    let channel = Channel::from_shared(format!("http://{addr}"))
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut health = HealthClient::new(channel);
    for service in ["", "caricshop.v1.Caric", "caricshop.v1.Monitor"] {
        let status = health
            .check(HealthCheckRequest {
                service: service.into(),
            })
            .await
            .unwrap()
            .into_inner()
            .status();
        assert_eq!(status, ServingStatus::Serving, "{service:?}");
    }
}

/// Lists the services through one reflection version's generated client
/// (v1 and v1alpha have the same shape in different modules).
macro_rules! assert_reflection_lists_the_services {
    ($version:ident) => {{
        use tonic_reflection::pb::$version::ServerReflectionRequest;
        use tonic_reflection::pb::$version::server_reflection_client::ServerReflectionClient;
        use tonic_reflection::pb::$version::server_reflection_request::MessageRequest;
        use tonic_reflection::pb::$version::server_reflection_response::MessageResponse;
        let (addr, _) = start().await;
        let channel = Channel::from_shared(format!("http://{addr}"))
            .unwrap()
            .connect()
            .await
            .unwrap();
        let request = ServerReflectionRequest {
            host: String::new(),
            message_request: Some(MessageRequest::ListServices(String::new())),
        };
        let mut answers = ServerReflectionClient::new(channel)
            .server_reflection_info(tokio_stream::iter([request]))
            .await
            .unwrap()
            .into_inner();
        let Some(MessageResponse::ListServicesResponse(list)) =
            answers.message().await.unwrap().unwrap().message_response
        else {
            panic!("not a service list");
        };
        let names: Vec<&str> = list.service.iter().map(|s| s.name.as_str()).collect();
        for service in ["caricshop.v1.Caric", "caricshop.v1.Monitor", "grpc.health.v1.Health"] {
            assert!(names.contains(&service), "{service} not in {names:?}");
        }
    }};
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn server_reflection_lists_the_services() {
    assert_reflection_lists_the_services!(v1);
}

/// The same through v1alpha, which stock clients (grpcio-reflection, older
/// grpcurl) speak.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn server_reflection_v1alpha_lists_the_services_too() {
    assert_reflection_lists_the_services!(v1alpha);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_opened_with_a_preview_size_gets_the_warped_photo_at_that_size() {
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    // A bad size is refused and the stream stays usable.
    let r = refused(
        draw.open_with_preview(photo_bytes(), Some((0, 300)), PreviewKind::Jpeg)
            .await,
    );
    assert!(r.message.contains("preview size"), "{}", r.message);
    opened(
        draw.open_with_preview(photo_bytes(), Some((455, 568)), PreviewKind::Jpeg)
            .await,
    );
    let mut offline = offline_session(&photo_bytes());
    let photo = Plane::from_rgb(&decode_photo(&photo_bytes(), PhotoLimits::default()).unwrap());
    for (view, stroke) in nose_strokes() {
        let u = updated(draw.stroke(view, &stroke).await);
        offline.apply(&SessionEvent::Stroke { view, stroke }).unwrap();
        let frame = caric_imaging::image::load_from_memory(&u.preview_jpeg)
            .unwrap()
            .to_rgb8();
        assert_eq!(frame.dimensions(), (455, 568));
        assert!(u.timings.iter().any(|t| t.stage == "preview"));
        // The offline session's own preview, up to JPEG's loss.
        let want = offline.preview(&photo, 455, 568, None).unwrap().to_rgb();
        let mean: f64 = frame
            .as_raw()
            .iter()
            .zip(want.as_raw())
            .map(|(&a, &b)| f64::from(a.abs_diff(b)))
            .sum::<f64>()
            / frame.as_raw().len() as f64;
        assert!(mean < 3.0, "mean |JPEG − offline preview| {mean}");
    }
}

/// A JPEG preview frame is `want` (the offline session's preview) at its
/// size, within the JPEG's loss (mean |Δ| < 3 levels).
fn assert_jpeg_is(jpeg: &[u8], want: &Plane<[f32; 3]>) {
    let frame = caric_imaging::image::load_from_memory(jpeg).unwrap().to_rgb8();
    assert_eq!(frame.dimensions(), (want.width as u32, want.height as u32));
    let mean = frame
        .as_raw()
        .iter()
        .zip(want.to_rgb().as_raw())
        .map(|(&a, &b)| f64::from(a.abs_diff(b)))
        .sum::<f64>()
        / frame.as_raw().len() as f64;
    assert!(mean < 3.0, "mean |JPEG − offline preview| {mean}");
}

/// JPEG previews are capped at a megapixel; a client zoomed in asks for the
/// part it shows (`preview_region`), which is that part of the whole
/// preview, at the size asked; a region off the photo is refused.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_preview_region_is_that_part_of_the_warped_photo_and_previews_are_capped() {
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    let open = |w: u32, h: u32, region: Option<[f32; 4]>| caric_wire::v1::Open {
        photo: Some(caric_wire::v1::open::Photo::PhotoBytes(photo_bytes())),
        preview_size: Some(caric_wire::v1::Size { width: w, height: h }),
        preview_region: region.map(|[x0, y0, x1, y1]| caric_wire::v1::Region { x0, y0, x1, y1 }),
        ..Default::default()
    };
    draw.send(Event::Open(open(1100, 1000, None))).await;
    let r = refused(draw.answer().await);
    assert!(r.message.contains("1048576 pixels"), "{}", r.message);
    draw.send(Event::Open(open(400, 500, Some([300.0, 200.0, 700.0, 1200.0]))))
        .await;
    let r = refused(draw.answer().await);
    assert!(r.message.contains("must lie in the 910×1137 photo"), "{}", r.message);
    let region = [300.0, 200.0, 700.0, 700.0];
    draw.send(Event::Open(open(400, 500, Some(region)))).await;
    opened(draw.answer().await);
    let mut offline = offline_session(&photo_bytes());
    let photo = Plane::from_rgb(&decode_photo(&photo_bytes(), PhotoLimits::default()).unwrap());
    let (view, stroke) = nose_strokes().remove(0);
    let u = updated(draw.stroke(view, &stroke).await);
    offline.apply(&SessionEvent::Stroke { view, stroke }).unwrap();
    let part = offline.preview(&photo, 400, 500, Some(region)).unwrap();
    assert_jpeg_is(&u.preview_jpeg, &part);
    // The region at 1:1 is the whole preview's pixels there.
    let whole = offline.preview(&photo, 910, 1137, None).unwrap();
    let mut worst = 0.0f32;
    for y in 0..500 {
        for x in 0..400 {
            let (a, b) = (part.data[y * 400 + x], whole.data[(200 + y) * 910 + 300 + x]);
            worst = worst.max((0..3).map(|c| (a[c] - b[c]).abs()).fold(0.0, f32::max));
        }
    }
    assert!(worst < 0.5, "the region is the whole preview's part: max |Δ| {worst}");
}

/// A client that zooms asks for previews of what it shows from then on
/// (SetPreview): answered with that part of the current M_c's warp, the
/// offline session's; a region off the photo is refused and changes
/// nothing; 0×0 stops the previews.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn set_preview_changes_the_previews_part_and_size_mid_session() {
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    draw.send(Event::Open(caric_wire::v1::Open {
        photo: Some(caric_wire::v1::open::Photo::PhotoBytes(photo_bytes())),
        preview_size: Some(caric_wire::v1::Size {
            width: 455,
            height: 568,
        }),
        ..Default::default()
    }))
    .await;
    opened(draw.answer().await);
    let mut offline = offline_session(&photo_bytes());
    let photo = Plane::from_rgb(&decode_photo(&photo_bytes(), PhotoLimits::default()).unwrap());
    let (view, stroke) = nose_strokes().remove(0);
    let u = updated(draw.stroke(view, &stroke).await);
    offline.apply(&SessionEvent::Stroke { view, stroke }).unwrap();
    let size = |jpeg: &[u8]| caric_imaging::image::load_from_memory(jpeg).unwrap().to_rgb8();
    assert_eq!(size(&u.preview_jpeg).dimensions(), (455, 568));
    let set = |w: u32, h: u32, region: Option<[f32; 4]>| {
        Event::SetPreview(SetPreview {
            size: Some(caric_wire::v1::Size { width: w, height: h }),
            region: region.map(|[x0, y0, x1, y1]| caric_wire::v1::Region { x0, y0, x1, y1 }),
        })
    };
    draw.send(set(400, 500, Some([300.0, 200.0, 700.0, 1200.0]))).await;
    let r = refused(draw.answer().await);
    assert!(r.message.contains("must lie in the 910×1137 photo"), "{}", r.message);
    let region = [300.0, 200.0, 700.0, 700.0];
    draw.send(set(400, 500, Some(region))).await;
    let u = updated(draw.answer().await);
    let part = offline.preview(&photo, 400, 500, Some(region)).unwrap();
    assert_jpeg_is(&u.preview_jpeg, &part);
    // Not an edit: nothing to undo but the stroke.
    draw.send(Event::Undo(Undo {})).await;
    let back = updated(draw.answer().await);
    assert_eq!(size(&back.preview_jpeg).dimensions(), (400, 500), "the region stays");
    draw.send(Event::Undo(Undo {})).await;
    refused(draw.answer().await);
    draw.send(set(0, 0, None)).await;
    let u = updated(draw.answer().await);
    assert!(u.preview_jpeg.is_empty(), "0×0: no previews");
    draw.end().await;
}

/// A client that draws the preview itself (the tablet page) asks for the
/// warp field: no JPEG comes, and the field, smoothed as the protocol says,
/// warps the photo into the daemon's own preview. Asking for the mesh too,
/// it gets the face mesh once and M_c with every answer, the offline
/// session's.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_asking_for_the_warp_field_gets_what_draws_the_preview() {
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    let open = |kind: i32| caric_wire::v1::Open {
        photo: Some(caric_wire::v1::open::Photo::PhotoBytes(photo_bytes())),
        preview_size: Some(caric_wire::v1::Size {
            width: 455,
            height: 568,
        }),
        preview_kind: kind,
        mesh: true,
        ..Default::default()
    };
    draw.send(Event::Open(open(7))).await;
    let r = refused(draw.answer().await);
    assert!(r.message.contains("preview kind 7"), "{}", r.message);
    draw.send(Event::Open(open(PreviewKind::WarpField.into()))).await;
    let o = opened(draw.answer().await);
    assert!(o.preview_jpeg.is_empty(), "no JPEG for a warp-field client");
    let mesh = o.mesh.as_ref().expect("Opened carries the face mesh");
    let n = mesh.photo_xyz.len() / 3;
    assert!(n > 1000 && mesh.photo_xyz.len() == 3 * n, "{n} vertices");
    assert!(mesh.triangles.len().is_multiple_of(3) && mesh.triangles.iter().all(|&v| (v as usize) < n));
    assert_eq!((mesh.axes.len(), mesh.centre.len()), (9, 3));
    assert!(
        mesh.px_per_mm > 0.5 && mesh.px_per_mm < 10.0,
        "obama: {} px a mm",
        mesh.px_per_mm
    );
    assert_eq!(o.mesh_xyz, mesh.photo_xyz, "unedited, M_c is M");
    let unedited = field(o.warp.as_ref().expect("Opened carries the warp"));
    assert!(
        unedited.displacement.iter().flatten().all(|d| d.abs() < 1e-3),
        "nothing drawn yet: no warp"
    );
    let mut offline = offline_session(&photo_bytes());
    let photo = Plane::from_rgb(&decode_photo(&photo_bytes(), PhotoLimits::default()).unwrap());
    for (view, stroke) in nose_strokes() {
        let u = updated(draw.stroke(view, &stroke).await);
        offline.apply(&SessionEvent::Stroke { view, stroke }).unwrap();
        assert!(u.preview_jpeg.is_empty());
        assert!(u.timings.iter().any(|t| t.stage == "preview"));
        let offline_mc: Vec<f32> = offline.mesh()[..n].iter().flatten().copied().collect();
        assert_eq!(u.mesh_xyz, offline_mc, "M_c with the answer, the offline session's");
        let f = field(u.warp.as_ref().expect("Updated carries the warp"));
        assert!(
            f.displacement.iter().flatten().any(|d| d.abs() > 1.0),
            "the nose edit warps the photo"
        );
        // Smoothed onto 8 px cells, as the daemon's JPEG preview at about
        // half the photo's size is: that preview, to float rounding.
        let ours = f.smoothed(2).resample(&photo, 455, 568);
        let want = offline.preview(&photo, 455, 568, None).unwrap();
        let mean = ours
            .data
            .iter()
            .zip(&want.data)
            .map(|(a, b)| (0..3).map(|c| f64::from((a[c] - b[c]).abs())).sum::<f64>())
            .sum::<f64>()
            / (3 * ours.data.len()) as f64;
        assert!(mean < 0.05, "mean |field's warp − daemon's preview| {mean}");
    }
}

/// The wire's warp field as the stages hold it, for obama.jpg (910×1137).
fn field(w: &caric_wire::v1::WarpField) -> caric_stages::warping_3d::WarpField {
    assert_eq!(w.displacement.len(), 2 * (w.columns * w.rows) as usize);
    caric_stages::warping_3d::WarpField {
        width: 910,
        height: 1137,
        region: caric_imaging::Rect {
            x0: w.x0 as usize,
            y0: w.y0 as usize,
            x1: w.x1 as usize,
            y1: w.y1 as usize,
        },
        columns: w.columns as usize,
        rows: w.rows as usize,
        displacement: w
            .displacement
            .chunks(2)
            .map(|d| [f64::from(d[0]), f64::from(d[1])])
            .collect(),
        distortion: caric_geometry::DistortionReport {
            violations: 0,
            rounds: 0,
            scale: 1.0,
        },
    }
}

/// Open's face_box names the face by overlap whatever face_index says, and
/// Opened says which face that is; a box over no face, or not a box, is
/// refused and the stream stays usable.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_face_box_opens_the_face_it_overlaps() {
    use caric_wire::v1::{Face, Open, open};
    let group = std::fs::read(caric_testkit::client::tests_dir().join("fixtures/group.jpg")).unwrap();
    let (_, mut client) = start().await;
    let mut draw = Draw::new(&mut client).await;
    let first = opened(draw.open(group.clone()).await);
    assert!(first.faces.len() >= 4, "{} faces", first.faces.len());
    assert_eq!(first.face_index, 0);
    let f = first.faces[2];
    let mut draw = Draw::new(&mut client).await;
    let open_at = |face_box: Face| {
        Event::Open(Open {
            photo: Some(open::Photo::PhotoBytes(group.clone())),
            face_index: 0,
            preview_size: None,
            face_box: Some(face_box),
            ..Default::default()
        })
    };
    draw.send(open_at(Face {
        x: 5.0,
        y: 5.0,
        width: 20.0,
        height: 20.0,
        score: 0.0,
    }))
    .await;
    let r = refused(draw.answer().await);
    assert_eq!(r.code(), RefusalCode::NoFace);
    assert!(r.message.contains("overlaps the box"), "{}", r.message);
    draw.send(open_at(Face { width: -1.0, ..f })).await;
    assert!(refused(draw.answer().await).message.contains("positive size"));
    draw.send(open_at(Face {
        x: f.x + 0.1 * f.width,
        ..f
    }))
    .await;
    let second = opened(draw.answer().await);
    assert_eq!(second.face_index, 2);
    // The session is on that face: its silhouette lies around the box.
    let sil = curve(&second.front, "silhouette");
    let (cx, cy) = (
        sil.iter().step_by(2).sum::<f32>() / (sil.len() / 2) as f32,
        sil.iter().skip(1).step_by(2).sum::<f32>() / (sil.len() / 2) as f32,
    );
    assert!(
        (cx - (f.x + f.width / 2.0)).abs() < 0.5 * f.width && (cy - (f.y + f.height / 2.0)).abs() < 0.6 * f.height,
        "silhouette centre ({cx}, {cy}) for box {f:?}"
    );
}
