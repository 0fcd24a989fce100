//! Timings of Poisson blending at photo size:
//! `cargo bench -p caric-imaging --bench poisson`.
//!
//! A face-sized elliptical mask (radii 190 × 240 px, about 143k pixels) in
//! the middle of a 1920×1080 photo, dst and src two different textured
//! images; prints median (p10–p90) times, as OpenCV's `seamlessClone` was
//! timed for the same size (42–47 ms on this machine).

use std::hint::black_box;

use caric_imaging::Plane;
use caric_imaging::poisson::poisson_blend;
use caric_testkit::timing::time;

const W: usize = 1920;
const H: usize = 1080;

fn main() {
    let dst = textured(0.0);
    let src = textured(1.7);
    let mask = Plane::from_vec(
        W,
        H,
        (0..W * H)
            .map(|p| {
                let (x, y) = ((p % W) as f32 + 0.5 - 960.0, (p / W) as f32 + 0.5 - 540.0);
                (x / 190.0).powi(2) + (y / 240.0).powi(2) <= 1.0
            })
            .collect(),
    );
    let count = mask.data.iter().filter(|&&m| m).count();
    let runs = 30;
    let t = time(runs, || {
        black_box(poisson_blend(&dst, &src, &mask));
    });
    println!("{W}×{H}, mask of {count} pixels (ellipse 380×480), 3 channels\n");
    println!("| poisson_blend, one thread | runs | median | p10 | p90 |\n|---|---:|---:|---:|---:|");
    println!("{}\n{}", t.row("wall clock", t.wall, 2), t.row("on CPU", t.cpu, 2));
}

/// Smooth shading plus fine stripes, shifted by `phase`, so dst − src varies
/// along the mask's boundary.
fn textured(phase: f32) -> Plane<[f32; 3]> {
    let data = (0..W * H)
        .map(|p| {
            let (x, y) = ((p % W) as f32, (p / W) as f32);
            [
                128.0 + 80.0 * (0.004 * x + phase).sin() + 10.0 * (0.9 * y).sin(),
                100.0 + 0.1 * y + 40.0 * (0.003 * (x + y) - phase).cos(),
                150.0 + 60.0 * (0.005 * y * phase.cos()).sin() + 8.0 * (1.3 * x).cos(),
            ]
        })
        .collect();
    Plane::from_vec(W, H, data)
}
