//! Benchmark of refinement (§6.2) at 1080p: filling an opened mouth from a
//! template and redrawing an ear's outline; medians over interleaved rounds,
//! printed as a Markdown table for BENCHMARKS.md.
//!
//! `cargo bench -p caric-stages --bench refinement [-- ROUNDS]` (default 40
//! rounds of each step, after 4 warm-up rounds).
//!
//! The frame is `tests/fixtures/obama.jpg` magnified 2× about the face into
//! 1920×1080 (a face ~480 px wide); its inner-lip loop, fitted by shapeRec,
//! opened to three times its height (a 216×179 px box), and an ear outline of
//! 100 px beside the face moved 10 px outward.

use std::path::Path;

use caric_imaging::{Border, PhotoLimits, Plane, RgbImage, read_photo, warp_affine};
use caric_stages::refinement::{MouthTemplate, ear_edit, mouth_fill};
use caric_stages::{CurveName, ShapeRec, ShapeRecOptions};
use glam::{Affine2, Vec2};

mod common;
use common::{Step, print_table, time_round_robin, timed};

const W: usize = 1920;
const H: usize = 1080;

fn main() {
    let rounds = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(40);
    let photo = read_photo(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/obama.jpg"),
        PhotoLimits::default(),
    )
    .unwrap();
    // Output (960, 540) reads the face's centre, (492, 273), at half scale.
    let dst_to_src = Affine2::from_translation(Vec2::new(492.0, 273.0))
        * Affine2::from_scale(Vec2::splat(0.5))
        * Affine2::from_translation(Vec2::new(-960.0, -540.0));
    let raw = warp_affine(&photo, dst_to_src, W, H, Border::Replicate);
    let data = raw.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let image = Plane::from_vec(W, H, data);
    let rgb: RgbImage = image.to_rgb();

    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let fit = sr.run(&rgb).unwrap().remove(0);
    let lips: Vec<[f32; 2]> = sr
        .topology()
        .refined
        .curve(CurveName::LipsInner)
        .vertices
        .iter()
        .map(|&v| [fit.mesh.vtx2xyz[v][0], fit.mesh.vtx2xyz[v][1]])
        .collect();
    let cy = lips.iter().map(|p| p[1]).sum::<f32>() / lips.len() as f32;
    let opened: Vec<[f32; 2]> = lips.iter().map(|p| [p[0], cy + 3.0 * (p[1] - cy)]).collect();
    let closed: Vec<[f32; 2]> = lips.iter().map(|p| [p[0], cy]).collect();
    let template = MouthTemplate::bundled().into_iter().next().unwrap();

    // The face's left edge, as the silhouette's leftmost point.
    let left = sr
        .topology()
        .refined
        .curve(CurveName::Silhouette)
        .vertices
        .iter()
        .map(|&v| fit.mesh.vtx2xyz[v])
        .fold([f32::INFINITY, 0.0], |a, p| if p[0] < a[0] { [p[0], p[1]] } else { a });
    let traced: Vec<[f32; 2]> = (0..16)
        .map(|k| (std::f32::consts::PI * (0.5 + k as f32 / 15.0)).sin_cos())
        .map(|(s, c)| [left[0] + 30.0 * c, left[1] + 50.0 * s])
        .collect();
    let redrawn: Vec<[f32; 2]> = traced.iter().map(|p| [p[0] - 10.0, p[1]]).collect();

    let mut steps: Vec<Step> = vec![
        (
            "mouth_fill, opened 216×179 px",
            timed(|| {
                std::hint::black_box(mouth_fill(&image, &opened, &template, None).unwrap());
            }),
        ),
        (
            "mouth_fill, closed (the copy alone)",
            timed(|| {
                std::hint::black_box(mouth_fill(&image, &closed, &template, None).unwrap());
            }),
        ),
        (
            "ear_edit, 100 px outline moved 10 px out",
            timed(|| {
                std::hint::black_box(ear_edit(&image, &traced, &redrawn).unwrap());
            }),
        ),
    ];
    let results = time_round_robin(rounds, &mut steps);
    print_table(&format!("refinement at {W}×{H}, {rounds} rounds"), &steps, &results);
}
