//! Benchmark of shapeRec on `tests/fixtures/obama.jpg` (910×1137): detection,
//! mesh, subdivision, each and in total, and the sketch curves; medians over
//! repeated runs, printed as a Markdown table for BENCHMARKS.md.
//!
//! `cargo bench -p caric-stages --bench shape_rec [-- ITERATIONS]`

use std::path::Path;

use caric_imaging::{Border, PhotoLimits, read_photo, warp_affine};
use caric_stages::shape_rec::{FaceRoi, load_detector, load_mesh_model};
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
    let (det_input, mesh_input) = (vec![0.1f32; 128 * 128 * 3], vec![0.5f32; 192 * 192 * 3]);

    let crop = roi.crop_to_photo(192);
    // One ShapeRec per step that needs `&mut`, sharing the process's one pool.
    let new = || ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let (mut sr_det, mut sr_mesh, mut sr_total) = (new(), new(), new());
    let mut steps: Vec<Step> = vec![
        ("decode JPEG (not part of shapeRec)", timed(|| drop(caric_imaging::decode_photo(&bytes, PhotoLimits::default()).unwrap()))),
        ("BlazeFace model alone (ONNX Runtime)", timed(|| drop(detector.run(&[&det_input]).unwrap()))),
        ("landmark model alone (ONNX Runtime)", timed(|| drop(mesh_model.run(&[&mesh_input]).unwrap()))),
        ("aligned 192² crop alone (bilinear)", timed(|| drop(warp_affine(&photo, crop, 192, 192, Border::Replicate)))),
        ("detection (letterbox + BlazeFace + decode + NMS)", timed(|| drop(sr_det.detect(&photo).unwrap()))),
        ("mesh (aligned crop + landmark model + back-mapping)", timed(|| drop(sr_mesh.landmarks(&photo, &roi).unwrap()))),
        ("frame + subdivision (468 → 6,990 + 144 ring vertices)", timed(|| {
            let _ = sr.frame(&lm.vtx2xyz);
            drop(sr.subdivide(&lm.vtx2xyz, &fit.frame, photo.width(), photo.height()));
        })),
        ("sketch: front + side curves", timed(|| {
            drop(front_curves(&topo.refined, &fit.mesh.vtx2xyz));
            drop(side_curves(&topo.refined, &SideView { frame: fit.frame }, &fit.mesh.vtx2xyz));
        })),
    ];
    steps.push(("shapeRec total (`ShapeRec::run`)", timed(|| drop(sr_total.run(&photo).unwrap()))));
    let results = time_round_robin(n, &mut steps);
    let title = format!(
        "shapeRec on obama.jpg (910×1137), {n} rounds, one ONNX Runtime pool of {} threads",
        caric_stages::onnx::pool_threads()
    );
    print_table(&title, &steps, &results);
}
