//! Timings of Poisson blending at photo size:
//! `cargo bench -p caric-imaging --bench poisson`.
//!
//! A face-sized elliptical mask (radii 190 × 240 px, about 143k pixels) in
//! the middle of a 1920×1080 photo, dst and src two different textured
//! images; prints median (p10–p90) times, as OpenCV's `seamlessClone` was
//! timed for the same size (42–47 ms on this machine).

use std::hint::black_box;
use std::time::{Duration, Instant};

use caric_imaging::Plane;
use caric_imaging::poisson::poisson_blend;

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
    let (wall, cpu) = times(runs, || {
        black_box(poisson_blend(&dst, &src, &mask));
    });
    println!("{W}×{H}, mask of {count} pixels (ellipse 380×480), 3 channels\n");
    println!("| poisson_blend, one thread | runs | median | p10 | p90 |\n|---|---:|---:|---:|---:|");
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
    format!("{:.2} ms", d.as_secs_f64() * 1e3)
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
