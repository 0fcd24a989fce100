//! Timings of the Boykov–Kolmogorov grid cut on a million pixels:
//! `cargo bench -p caric-imaging --bench graphcut`.
//!
//! A 1000×1000 4-connected grid, two capacity sets: a segmentation (terminal
//! capacities −10 ln p of a noisy blob image, n-links 20 exp(−ΔI²/2·0.1²)),
//! the kind of problem PyMaxflow's BK was timed on (360–390 ms here), and
//! uniformly random integer capacities 0–9 everywhere (harder: no structure).
//! Prints median (p10–p90) wall-clock and on-CPU times.

use std::hint::black_box;

use caric_imaging::Plane;
use caric_imaging::graphcut::grid_cut;
use caric_testkit::noise::unit_f32 as noise;
use caric_testkit::timing::{fmt_ms, time};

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
    let link = |p: usize, q: usize| {
        if q < N * N {
            20.0 * (-(image[p] - image[q]).powi(2) / (2.0 * 0.01)).exp()
        } else {
            0.0
        }
    };
    let segmentation = [
        plane(&|p| -10.0 * (1.0 - prob(p)).ln()),
        plane(&|p| -10.0 * prob(p).ln()),
        plane(&|p| link(p, p + 1)),
        plane(&|p| link(p, p + N)),
    ];
    let mut random = || Plane::from_vec(N, N, (0..N * N).map(|_| (rnd() * 10.0).floor()).collect());
    let random = [random(), random(), random(), random()];

    println!("{N}×{N} grid, 4-connected\n");
    println!(
        "| capacities | flow | source side | runs | median | p10 | p90 | on CPU, median |\n|---|---:|---:|---:|---:|---:|---:|---:|"
    );
    for (name, [s, t, r, d]) in [("segmentation", &segmentation), ("uniform random 0–9", &random)] {
        let cut = grid_cut(s, t, r, d).unwrap();
        let side = cut.source_side.data.iter().filter(|&&b| b).count();
        let runs = 9;
        let timing = time(runs, || {
            black_box(grid_cut(s, t, r, d).unwrap());
        });
        let [median, p10, p90] = timing.wall.map(|d| fmt_ms(d, 1));
        println!(
            "| {name} | {:.0} | {side} | {runs} | {median} | {p10} | {p90} | {} |",
            cut.flow,
            fmt_ms(timing.cpu[0], 1)
        );
    }
}
