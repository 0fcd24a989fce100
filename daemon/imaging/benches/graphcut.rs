//! Timings of the Boykov–Kolmogorov grid cut on a million pixels:
//! `cargo bench -p caric-imaging --bench graphcut`.
//!
//! A 1000×1000 4-connected grid, two capacity sets: a segmentation (terminal
//! capacities −10 ln p of a noisy blob image, n-links 20 exp(−ΔI²/2·0.1²)),
//! the kind of problem PyMaxflow's BK was timed on (360–390 ms here), and
//! uniformly random integer capacities 0–9 everywhere (harder: no structure).
//! Prints median (p10–p90) wall-clock and on-CPU times.

use std::hint::black_box;
use std::time::{Duration, Instant};

use caric_imaging::Plane;
use caric_imaging::graphcut::grid_cut;

const N: usize = 1000;

fn main() {
    let mut rnd = noise(0x9e37_79b9_7f4a_7c15);
    let image: Vec<f32> = (0..N * N)
        .map(|p| {
            let (x, y) = ((p % N) as f32, (p / N) as f32);
            let blobs = 0.5 + 0.35 * (0.013 * x).sin() * (0.011 * y + 0.5).cos();
            (blobs + 0.25 * (rnd() - 0.5)).clamp(0.0, 1.0)
        })
        .collect();
    let plane = |f: &dyn Fn(usize) -> f32| Plane::from_vec(N, N, (0..N * N).map(f).collect());
    let prob = |p: usize| image[p].clamp(0.05, 0.95);
    let link = |p: usize, q: usize| if q < N * N { 20.0 * (-(image[p] - image[q]).powi(2) / (2.0 * 0.01)).exp() } else { 0.0 };
    let segmentation = [
        plane(&|p| -10.0 * (1.0 - prob(p)).ln()),
        plane(&|p| -10.0 * prob(p).ln()),
        plane(&|p| link(p, p + 1)),
        plane(&|p| link(p, p + N)),
    ];
    let mut random = || Plane::from_vec(N, N, (0..N * N).map(|_| (rnd() * 10.0).floor()).collect());
    let random = [random(), random(), random(), random()];

    println!("{N}×{N} grid, 4-connected\n");
    println!("| capacities | flow | source side | runs | median | p10 | p90 | on CPU, median |\n|---|---:|---:|---:|---:|---:|---:|---:|");
    for (name, [s, t, r, d]) in [("segmentation", &segmentation), ("uniform random 0–9", &random)] {
        let cut = grid_cut(s, t, r, d).unwrap();
        let side = cut.source_side.data.iter().filter(|&&b| b).count();
        let runs = 9;
        let (wall, cpu) = times(runs, || {
            black_box(grid_cut(s, t, r, d).unwrap());
        });
        println!(
            "| {name} | {:.0} | {side} | {runs} | {} | {} | {} | {} |",
            cut.flow,
            ms(wall[runs / 2]),
            ms(wall[runs / 10]),
            ms(wall[runs * 9 / 10]),
            ms(cpu[runs / 2])
        );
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

/// A deterministic stream of numbers in [0, 1).
fn noise(seed: u64) -> impl FnMut() -> f32 {
    let mut s = seed;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32
    }
}
