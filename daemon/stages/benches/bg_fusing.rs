//! Timing of bgFusing at 1080p: `cargo bench -p caric-stages --bench bg_fusing`.
//!
//! A face-sized elliptical mask (radii 190 × 240 px) in a 1920×1080 photo,
//! two eye holes and a mouth kept from bg, fg a differently shaded copy of
//! the photo inside the mask. Prints median (p10–p90) wall-clock and on-CPU
//! times.

mod common;

use std::hint::black_box;

use caric_imaging::Plane;
use caric_stages::bg_fusing::{FusingParams, bg_fusing};
use common::time;

const W: usize = 1920;
const H: usize = 1080;

fn main() {
    let ellipse = |(cx, cy): (f32, f32), (rx, ry): (f32, f32)| {
        Plane::from_vec(
            W,
            H,
            (0..W * H)
                .map(|p| {
                    let (x, y) = ((p % W) as f32 + 0.5 - cx, (p / W) as f32 + 0.5 - cy);
                    (x / rx).powi(2) + (y / ry).powi(2) <= 1.0
                })
                .collect(),
        )
    };
    let mask = ellipse((960.0, 540.0), (190.0, 240.0));
    let holes = [
        ellipse((890.0, 470.0), (35.0, 15.0)),
        ellipse((1030.0, 470.0), (35.0, 15.0)),
        ellipse((960.0, 660.0), (50.0, 12.0)),
    ];
    let keep_bg = Plane::from_vec(W, H, (0..W * H).map(|p| holes.iter().any(|h| h.data[p])).collect());
    let photo = |phase: f32, gain: f32| {
        Plane::from_vec(
            W,
            H,
            (0..W * H)
                .map(|p| {
                    let (x, y) = ((p % W) as f32, (p / W) as f32);
                    [
                        gain * (120.0 + 70.0 * (0.01 * x + phase).sin() + 8.0 * (0.9 * y).sin()),
                        gain * (90.0 + 0.1 * y),
                        gain * (150.0 + 50.0 * (0.008 * (x - y) - phase).cos()),
                    ]
                })
                .collect(),
        )
    };
    let bg = photo(0.0, 1.0);
    let fg = photo(0.4, 1.1);
    let params = FusingParams::default();
    let runs = 15;
    let t = time(runs, || {
        black_box(bg_fusing(&fg, &mask, &bg, &keep_bg, &params).unwrap());
    });
    let fused = bg_fusing(&fg, &mask, &bg, &keep_bg, &params).unwrap();
    let count = fused.foreground.data.iter().filter(|&&f| f).count();
    println!(
        "{W}×{H}, face mask of {} pixels, foreground chosen: {count} pixels\n",
        mask.data.iter().filter(|&&m| m).count()
    );
    println!("| bg_fusing, one thread | runs | median | p10 | p90 |\n|---|---:|---:|---:|---:|");
    println!("{}\n{}", t.row("wall clock", t.wall, 1), t.row("on CPU", t.cpu, 1));
}
