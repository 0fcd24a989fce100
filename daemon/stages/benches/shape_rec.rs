//! Benchmark of shapeRec on `tests/fixtures/obama.jpg` (910×1137): detection,
//! mesh, subdivision, each and in total, and the sketch curves; then the
//! detection pyramid on larger photos (the same portrait at 1537×1920, the
//! composed group photo at 12 MP); medians over repeated runs, printed as
//! Markdown tables for BENCHMARKS.md.
//!
//! `cargo bench -p caric-stages --bench shape_rec [-- ITERATIONS]`

use std::path::Path;

use caric_imaging::{Border, PhotoLimits, read_photo, warp_affine};
use caric_stages::shape_rec::{FaceRoi, REFIT_INPUT_SIZE, load_detector, load_mesh_model, load_refit_model};
use caric_stages::sketch::{SideView, front_curves, side_curves};
use caric_stages::{ShapeRec, ShapeRecOptions};
use glam::Vec2;

mod common;
use common::{Step, print_table, time_round_robin, timed};

fn main() {
    let n: usize = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(300);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/obama.jpg");
    let bytes = std::fs::read(&path).unwrap();
    let photo = read_photo(&path, PhotoLimits::default()).unwrap();
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let det = sr.detect(&photo).unwrap().remove(0);
    let roi = FaceRoi::from_detection(det.bbox, Vec2::from(det.keypoints[0]), Vec2::from(det.keypoints[1]));
    let lm = sr.landmarks(&photo, &roi).unwrap();
    let fit = sr.run(&photo).unwrap().remove(0);
    let topo = sr.topology().clone();
    let mut detector = load_detector().unwrap();
    let mut mesh_model = load_mesh_model().unwrap();
    let mut refit_model = load_refit_model().unwrap();
    let refit_input = vec![0.5f32; REFIT_INPUT_SIZE * REFIT_INPUT_SIZE * 3];
    let (det_input, mesh_input) = (vec![0.1f32; 128 * 128 * 3], vec![0.5f32; 192 * 192 * 3]);

    let crop = roi.crop_to_photo(192);
    // One ShapeRec per step that needs `&mut`, sharing the process's one pool.
    let new = || ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let (mut sr_det, mut sr_mesh, mut sr_refit, mut sr_total) = (new(), new(), new(), new());
    let letterbox_only = ShapeRecOptions {
        min_face_px: 2000.0,
        ..ShapeRecOptions::default()
    };
    let single = ShapeRecOptions {
        second_pass: false,
        ..letterbox_only
    };
    let (mut sr_letterbox, mut sr_single) = (ShapeRec::new(letterbox_only).unwrap(), ShapeRec::new(single).unwrap());
    let mut steps: Vec<Step> = vec![
        (
            "decode JPEG (not part of shapeRec)",
            timed(|| drop(caric_imaging::decode_photo(&bytes, PhotoLimits::default()).unwrap())),
        ),
        (
            "BlazeFace model alone (ONNX Runtime)",
            timed(|| drop(detector.run_shaped(&[(&[1, 128, 128, 3], &det_input)]).unwrap())),
        ),
        (
            "landmark model alone (ONNX Runtime)",
            timed(|| drop(mesh_model.run(&[&mesh_input]).unwrap())),
        ),
        (
            "Face Landmarker's model alone (the refit, 256²)",
            timed(|| drop(refit_model.run(&[&refit_input]).unwrap())),
        ),
        (
            "aligned 192² crop alone (bilinear)",
            timed(|| drop(warp_affine(&photo, crop, 192, 192, Border::Replicate))),
        ),
        (
            "detection, letterbox only (MediaPipe's; `min_face_px` 2000)",
            timed(|| drop(sr_letterbox.detect(&photo).unwrap())),
        ),
        (
            "detection pyramid, faces ≥ 48 px (default)",
            timed(|| drop(sr_det.detect(&photo).unwrap())),
        ),
        (
            "mesh (aligned crop + landmark model + back-mapping)",
            timed(|| drop(sr_mesh.landmarks(&photo, &roi).unwrap())),
        ),
        (
            "refit (crop from the landmarks + Face Landmarker's model)",
            timed(|| drop(sr_refit.refit(&photo, &FaceRoi::from_landmarks(&lm.vtx2xyz)).unwrap())),
        ),
        (
            "frame + subdivision (468 → 6,990 + 144 ring vertices)",
            timed(|| {
                let _ = sr.frame(&lm.vtx2xyz);
                drop(sr.subdivide(&lm.vtx2xyz, &fit.frame, photo.width(), photo.height()));
            }),
        ),
        (
            "sketch: front + side curves",
            timed(|| {
                drop(front_curves(&topo.refined, &fit.mesh.vtx2xyz));
                drop(side_curves(
                    &topo.refined,
                    &SideView { frame: fit.frame },
                    &fit.mesh.vtx2xyz,
                ));
            }),
        ),
    ];
    steps.push((
        "shapeRec total, MediaPipe's way (letterbox, one pass)",
        timed(|| drop(sr_single.run(&photo).unwrap())),
    ));
    steps.push((
        "shapeRec total (`ShapeRec::run`: pyramid, two passes)",
        timed(|| drop(sr_total.run(&photo).unwrap())),
    ));
    let results = time_round_robin(n, &mut steps);
    let title = format!(
        "shapeRec on obama.jpg (910×1137), {n} rounds, one ONNX Runtime pool of {} threads",
        caric_stages::onnx::pool_threads()
    );
    print_table(&title, &steps, &results);
    large_photos((n / 20).max(5));
}

/// The detection pyramid and shapeRec on photos larger than the portrait.
fn large_photos(n: usize) {
    use caric_imaging::image::{self, imageops};
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures");
    let portrait = read_photo(&fixtures.join("obama.jpg"), PhotoLimits::default()).unwrap();
    let tall = imageops::resize(&portrait, 1537, 1920, imageops::FilterType::Triangle);
    let group = read_photo(&fixtures.join("group.jpg"), PhotoLimits::default()).unwrap();
    let mut phone = image::RgbImage::from_pixel(4000, 3000, image::Rgb([120, 110, 100]));
    imageops::overlay(
        &mut phone,
        &imageops::resize(&group, 4000, 2500, imageops::FilterType::Triangle),
        0,
        250,
    );
    let new = || ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let (mut a, mut b, mut c, mut d) = (new(), new(), new(), new());
    let mut steps: Vec<Step> = vec![
        (
            "1537×1920 portrait: detection pyramid",
            timed(|| drop(a.detect(&tall).unwrap())),
        ),
        (
            "1537×1920 portrait: shapeRec total",
            timed(|| drop(b.run(&tall).unwrap())),
        ),
        (
            "4000×3000 group (7 faces, 120–625 px): detection pyramid",
            timed(|| drop(c.detect(&phone).unwrap())),
        ),
        (
            "4000×3000 group: shapeRec total",
            timed(|| drop(d.run(&phone).unwrap())),
        ),
    ];
    let results = time_round_robin(n, &mut steps);
    print_table(
        &format!("shapeRec on large photos, faces ≥ 48 px, {n} rounds"),
        &steps,
        &results,
    );
}
