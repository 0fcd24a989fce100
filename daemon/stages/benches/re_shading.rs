//! Timings of reShading at 1080p on a synthetic face: a 1920×1080 photo with
//! a face-like relief of 640×800 pixels (so solved at k = 3), lit from the
//! upper left, its nose doubled in n_c; and the stage's two solves alone at
//! that downsampled size. Medians over interleaved rounds, as Markdown.
//!
//! `cargo bench -p caric-stages --bench re_shading [-- ROUNDS]` (default 40,
//! after a tenth as many warm-up rounds).

use std::hint::black_box;

use caric_imaging::poisson::poisson_blend;
use caric_imaging::sh_lighting::{ShFitParams, fit_sh_lighting};
use caric_imaging::{Plane, luma};
use caric_stages::re_shading::{ReShadingParams, re_shading};

mod common;
use caric_testkit::re_shading_scene::scene;
use common::{Step, print_table, time_round_robin, timed};

fn main() {
    let rounds: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(40);
    let full = scene(1920, 1080, 640.0);
    // The same face at a third of the size: what reShading solves on.
    let lo = scene(640, 360, 640.0 / 3.0);
    let grey = lo.photo.map(|&c| luma(c));
    let ones = Plane::filled(640, 360, [255.0f32]);
    let raw = lo.n.map(|v| [255.0 * (1.0 + 0.2 * v[0])]);

    let params = ReShadingParams::default();
    let unblurred = ReShadingParams { smooth: 0.0, ..params };
    let relight = |p: &ReShadingParams| {
        re_shading(
            &full.photo,
            &full.region,
            &full.n,
            &full.n_c,
            &full.face,
            &full.photo,
            p,
        )
        .unwrap()
    };
    let out = relight(&params);
    let changed = out.alpha.data.iter().filter(|&&a| a != 1.0).count();
    let mut steps: Vec<Step<'_>> = vec![
        (
            "re_shading, 1920×1080, face 640×800",
            timed(|| {
                black_box(relight(&params));
            }),
        ),
        (
            "the same, α not blurred (`smooth` 0)",
            timed(|| {
                black_box(relight(&unblurred));
            }),
        ),
        (
            "fit_sh_lighting alone, the face at 1/3",
            timed(|| {
                black_box(fit_sh_lighting(&grey, &lo.n, &lo.region, &ShFitParams::default()).unwrap());
            }),
        ),
        (
            "poisson_blend alone, α of the face at 1/3",
            timed(|| {
                black_box(poisson_blend(&ones, &raw, &lo.face));
            }),
        ),
    ];
    let results = time_round_robin(rounds, &mut steps);
    print_table(
        &format!(
            "reShading, {rounds} rounds, {} rayon threads (k = {}, {} pixels with α ≠ 1, α in [{:.3}, {:.3}])",
            rayon::current_num_threads(),
            out.factor,
            changed,
            out.alpha.data.iter().copied().fold(f32::INFINITY, f32::min),
            out.alpha.data.iter().copied().fold(0.0, f32::max),
        ),
        &steps,
        &results,
    );
}
