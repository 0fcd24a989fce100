//! Timings of reShading at 1080p on a synthetic face: a 1920×1080 photo with
//! a face-like relief of 640×800 pixels (so solved at k = 3), lit from the
//! upper left, its nose doubled in n_c; and the stage's two solves alone at
//! that downsampled size. Medians over interleaved rounds, as Markdown.
//!
//! `cargo bench -p caric-stages --bench re_shading [-- ROUNDS]` (default 40,
//! after a tenth as many warm-up rounds).

use std::hint::black_box;

use caric_imaging::Plane;
use caric_imaging::poisson::poisson_blend;
use caric_imaging::sh_lighting::{ShFitParams, ShLight, fit_sh_lighting};
use caric_stages::re_shading::{ReShadingParams, re_shading};

mod common;
use common::{Step, print_table, time_round_robin, timed};

/// The synthetic inputs of reShading, `w×h`, the face `fw` wide and `1.25 fw` tall.
struct Scene {
    photo: Plane<[f32; 3]>,
    region: Plane<bool>,
    n: Plane<[f32; 3]>,
    n_c: Plane<[f32; 3]>,
    face: Plane<bool>,
}

fn normalize(v: [f32; 3]) -> [f32; 3] {
    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|c| c / len)
}

fn scene(w: usize, h: usize, fw: f32) -> Scene {
    let (cx, cy, fh) = (w as f32 / 2.0, h as f32 / 2.0, 1.25 * fw);
    // Depth (z into the photo) of a head with a nose of height `nose`·fw and cheekbones.
    let depth = |x: f32, y: f32, nose: f32| {
        let (u, v) = ((x - cx) / fw, (y - cy) / fh);
        let e = 1.0 - (u / 0.5).powi(2) - (v / 0.5).powi(2);
        let g = |ux: f32, vy: f32, sx: f32, sy: f32| (-((u - ux) / sx).powi(2) - ((v - vy) / sy).powi(2)).exp();
        (e > 0.1).then(|| -fw * (0.3 * e.sqrt() + nose * g(0.0, 0.05, 0.06, 0.16) + 0.04 * (g(-0.2, 0.1, 0.1, 0.1) + g(0.2, 0.1, 0.1, 0.1))))
    };
    let normals = |nose: f32| {
        Plane::from_vec(
            w,
            h,
            (0..w * h)
                .map(|p| {
                    let (x, y) = ((p % w) as f32 + 0.5, (p / w) as f32 + 0.5);
                    match (depth(x - 0.5, y, nose), depth(x + 0.5, y, nose), depth(x, y - 0.5, nose), depth(x, y + 0.5, nose)) {
                        (Some(l), Some(r), Some(u), Some(d)) => normalize([r - l, d - u, -1.0]),
                        _ => [0.0; 3],
                    }
                })
                .collect::<Vec<_>>(),
        )
    };
    let (n, n_c) = (normals(0.1), normals(0.2));
    let face = n.map(|v| v[2] < 0.0);
    let light = ShLight::directional(normalize([-0.6, -0.3, -0.74]), 0.8, 0.25);
    let photo = Plane::from_vec(
        w,
        h,
        (0..w * h).map(|p| if face.data[p] { [200.0, 150.0, 120.0].map(|c| c * light.shading(n.data[p])) } else { [90.0; 3] }).collect(),
    );
    let region = Plane::from_vec(
        w,
        h,
        (0..w * h)
            .map(|p| {
                let (u, v) = (((p % w) as f32 - cx) / fw, ((p / w) as f32 - cy) / fh);
                face.data[p] && v > -0.1 && v < 0.3 && u.abs() < 0.35
            })
            .collect(),
    );
    Scene { photo, region, n, n_c, face }
}

fn main() {
    let rounds: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(40);
    let full = scene(1920, 1080, 640.0);
    // The same face at a third of the size: what reShading solves on.
    let lo = scene(640, 360, 640.0 / 3.0);
    let grey = lo.photo.map(|[r, g, b]| 0.299 * r + 0.587 * g + 0.114 * b);
    let ones = Plane::filled(640, 360, [255.0f32]);
    let raw = lo.n.map(|v| [255.0 * (1.0 + 0.2 * v[0])]);

    let params = ReShadingParams::default();
    let out = re_shading(&full.photo, &full.region, &full.n, &full.n_c, &full.face, &full.photo, &params).unwrap();
    let changed = out.alpha.data.iter().filter(|&&a| a != 1.0).count();
    let mut steps: Vec<Step<'_>> = vec![
        (
            "re_shading, 1920×1080, face 640×800",
            timed(|| {
                black_box(re_shading(&full.photo, &full.region, &full.n, &full.n_c, &full.face, &full.photo, &params).unwrap());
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
