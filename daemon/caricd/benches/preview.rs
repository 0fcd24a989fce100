//! The preview frame's parts on obama.jpg after the nose edit, at a
//! tablet's display size (455×568): the 3dWarping resample, and JPEG
//! encoding by `image` beside `jpeg-encoder`:
//! `cargo bench -p caricd --bench preview [-- RUNS]`.

use caric_imaging::image::codecs::jpeg::JpegEncoder;
use caric_imaging::{PhotoLimits, Plane, decode_photo};
use caric_stages::session::SessionEvent;
use caric_testkit::client::{nose_strokes, offline_session, photo_bytes};
use caric_testkit::timing::{fmt_ms, time};

fn main() {
    let runs: usize = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(50);
    let bytes = photo_bytes();
    let photo = Plane::from_rgb(&decode_photo(&bytes, PhotoLimits::default()).unwrap());
    let mut session = offline_session(&bytes);
    for (view, stroke) in nose_strokes() {
        session.apply(&SessionEvent::Stroke { view, stroke }).unwrap();
    }
    let (w, h) = (455, 568);
    let mut frame = None;
    let warp = time(runs, || frame = Some(session.preview(&photo, w, h, None).unwrap()));
    let rgb = frame.unwrap().to_rgb();
    let image_crate = time(runs, || {
        let mut jpeg = Vec::new();
        JpegEncoder::new_with_quality(&mut jpeg, 85).encode_image(&rgb).unwrap();
    });
    let jpeg_encoder = time(runs, || {
        let mut jpeg = Vec::new();
        jpeg_encoder::Encoder::new(&mut jpeg, 85)
            .encode(rgb.as_raw(), w as u16, h as u16, jpeg_encoder::ColorType::Rgb)
            .unwrap();
    });
    println!("| preview part, {w}×{h} | runs | wall median | p10 | p90 | CPU median |\n|---|---|---|---|---|---|");
    for (name, t) in [
        ("3dWarping resample", &warp),
        ("JPEG q85, image 0.25", &image_crate),
        ("JPEG q85, jpeg-encoder 0.7", &jpeg_encoder),
    ] {
        println!("{} {} |", t.row(name, t.wall, 2), fmt_ms(t.cpu[0], 2));
    }
}
