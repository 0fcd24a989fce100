//! Benchmark of shapeRec on `tests/fixtures/obama.jpg` (910×1137): detection,
//! mesh, subdivision, each and in total, and the sketch curves; medians over
//! repeated runs, printed as a Markdown table for BENCHMARKS.md.
//!
//! `cargo bench -p caric-stages --bench shape_rec [-- ITERATIONS]`

use std::path::Path;
use std::time::Instant;

use caric_imaging::{PhotoLimits, read_photo};
use caric_stages::shape_rec::{FaceRoi, load_detector, load_mesh_model};
use caric_stages::sketch::{SideView, front_curves, side_curves};
use caric_stages::{ShapeRec, ShapeRecOptions};
use glam::Vec2;

/// Median, 10th and 90th percentile in ms of `f` over `n` runs after warm-up.
fn time(n: usize, mut f: impl FnMut()) -> [f64; 3] {
    for _ in 0..n.div_ceil(10) {
        f();
    }
    let mut ms: Vec<f64> = (0..n)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    [ms[n / 2], ms[n / 10], ms[n * 9 / 10]]
}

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

    let rows: Vec<(&str, [f64; 3])> = vec![
        ("decode JPEG (not part of shapeRec)", time(n / 5, || drop(caric_imaging::decode_photo(&bytes, PhotoLimits::default()).unwrap()))),
        ("BlazeFace model alone (ONNX Runtime)", time(n, || drop(detector.run(&det_input).unwrap()))),
        ("landmark model alone (ONNX Runtime)", time(n, || drop(mesh_model.run(&mesh_input).unwrap()))),
        ("detection (letterbox + BlazeFace + decode + NMS)", time(n, || drop(sr.detect(&photo).unwrap()))),
        ("mesh (aligned crop + landmark model + back-mapping)", time(n, || drop(sr.landmarks(&photo, &roi).unwrap()))),
        ("frame + subdivision (468 → 6,990 vertices)", time(n, || {
            let _ = sr.frame(&lm.vtx2xyz);
            drop(sr.subdivide(&lm.vtx2xyz, photo.width(), photo.height()));
        })),
        ("shapeRec total (`ShapeRec::run`)", time(n, || drop(sr.run(&photo).unwrap()))),
        ("sketch: front + side curves", time(n, || {
            drop(front_curves(&topo.refined, &fit.mesh.vtx2xyz));
            drop(side_curves(&topo.refined, &SideView { frame: fit.frame }, &fit.mesh.vtx2xyz));
        })),
    ];
    println!("shapeRec on obama.jpg (910×1137), {n} runs, one ONNX Runtime pool of {} threads", caric_stages::onnx::pool_threads());
    println!();
    println!("| step | median ms | p10 | p90 |");
    println!("|---|---|---|---|");
    for (name, [m, lo, hi]) in rows {
        println!("| {name} | {m:.3} | {lo:.3} | {hi:.3} |");
    }
}
