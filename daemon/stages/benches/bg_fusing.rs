//! Timing of bgFusing at 1080p: `cargo bench -p caric-stages --bench bg_fusing`.
//!
//! A face-sized elliptical mask (radii 190 × 240 px) in a 1920×1080 photo,
//! two eye holes and a mouth kept from bg, fg a differently shaded copy of
//! the photo inside the mask. Prints median (p10–p90) wall-clock and on-CPU
//! times.

use std::hint::black_box;
use std::time::{Duration, Instant};

use caric_imaging::Plane;
use caric_stages::bg_fusing::{FusingParams, bg_fusing};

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
    let holes = [ellipse((890.0, 470.0), (35.0, 15.0)), ellipse((1030.0, 470.0), (35.0, 15.0)), ellipse((960.0, 660.0), (50.0, 12.0))];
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
    let (wall, cpu) = times(runs, || {
        black_box(bg_fusing(&fg, &mask, &bg, &keep_bg, &params).unwrap());
    });
    let fused = bg_fusing(&fg, &mask, &bg, &keep_bg, &params).unwrap();
    let count = fused.foreground.data.iter().filter(|&&f| f).count();
    println!("{W}×{H}, face mask of {} pixels, foreground chosen: {count} pixels\n", mask.data.iter().filter(|&&m| m).count());
    println!("| bg_fusing, one thread | runs | median | p10 | p90 |\n|---|---:|---:|---:|---:|");
    for (name, t) in [("wall clock", &wall), ("on CPU", &cpu)] {
        println!("| {name} | {runs} | {} | {} | {} |", ms(t[runs / 2]), ms(t[runs / 10]), ms(t[runs * 9 / 10]));
    }
}

/// Sorted wall-clock and on-CPU times of `runs` calls of `f`, after one to
/// warm caches.
fn times(runs: usize, mut f: impl FnMut()) -> (Vec<Duration>, Vec<Duration>) {
    f();
    let (mut wall, mut cpu): (Vec<Duration>, Vec<Duration>) = (0..runs)
        .map(|_| {
            let (start, on_cpu) = (Instant::now(), thread_cpu_time());
            f();
            (start.elapsed(), thread_cpu_time().saturating_sub(on_cpu))
        })
        .unzip();
    wall.sort_unstable();
    cpu.sort_unstable();
    (wall, cpu)
}

/// This thread's time on a CPU (Linux schedstat), which a machine shared with
/// other jobs inflates far less than wall-clock time.
fn thread_cpu_time() -> Duration {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap_or_default();
    Duration::from_nanos(stat.split_whitespace().next().and_then(|t| t.parse().ok()).unwrap_or(0))
}

fn ms(d: Duration) -> String {
    format!("{:.1} ms", d.as_secs_f64() * 1e3)
}
