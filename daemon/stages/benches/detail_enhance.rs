//! Benchmark of detailEnhance on a face at 1080p: `tests/fixtures/obama.jpg`
//! scaled to 1080 rows and centred in a 1920×1080 frame, its fitted mesh with
//! a bigger nose (λ 1.6 at the tip) rendered from the frame (I^t_c), then
//! detailNet over the face's patches. Patches run on rayon's threads (one
//! ONNX session each); the rows compare one thread with two.
//!
//! `cargo bench -p caric-stages --bench detail_enhance [-- ROUNDS]` (default 20).

use std::path::Path;

use caric_imaging::image::RgbImage;
use caric_imaging::image::imageops::{self, FilterType};
use caric_imaging::{PhotoLimits, Plane, read_photo};
use caric_stages::caric_recon::CaricRecon;
use caric_stages::detail_enhance::{DetailNet, OVERLAP, PATCH, default_path, patch_origins};
use caric_stages::render::render;
use caric_stages::sketch::{View, view_vertices};
use caric_stages::{ShapeRec, ShapeRecOptions};

mod common;
use common::{Step, nose_bump, print_table, time_round_robin, timed};

fn main() {
    let rounds = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(20);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let portrait = read_photo(&root.join("tests/fixtures/obama.jpg"), PhotoLimits::default()).unwrap();
    let h = 1080;
    let w = portrait.width() * h / portrait.height();
    let mut photo = RgbImage::from_pixel(1920, 1080, caric_imaging::image::Rgb([90, 90, 90]));
    imageops::overlay(
        &mut photo,
        &imageops::resize(&portrait, w, h, FilterType::Triangle),
        i64::from((1920 - w) / 2),
        0,
    );
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let fit = sr.run(&photo).unwrap().remove(0);
    let topo = sr.topology().clone();
    let refined = &topo.refined;
    let nv = refined.num_vertices();
    let recon = CaricRecon::new(
        &topo,
        &fit.mesh.vtx2xyz,
        &fit.frame,
        &view_vertices(refined, View::Front),
        &view_vertices(refined, View::Side),
    )
    .unwrap();
    // The ring's λ is unused: exaggeration keeps it in place.
    let mc: Vec<[f32; 3]> = recon
        .exaggerate(&nose_bump(&fit, 0.6, 20.0))
        .unwrap()
        .iter()
        .map(|p| p.map(|c| c as f32))
        .collect();
    let uv: Vec<[f32; 2]> = fit.mesh.vtx2xyz[..nv].iter().map(|p| [p[0], p[1]]).collect();
    let texture = Plane::from_rgb(&photo);
    let face = render(&texture, &uv, None, &mc[..nv], &refined.tri2vtx, 1920, 1080);
    let patches = patch_origins(&face.mask).len();
    let (lo, hi) =
        face.mask
            .data
            .iter()
            .enumerate()
            .filter(|(_, m)| **m)
            .fold(([usize::MAX; 2], [0; 2]), |(lo, hi), (i, _)| {
                let p = [i % 1920, i / 1920];
                (
                    [lo[0].min(p[0]), lo[1].min(p[1])],
                    [hi[0].max(p[0] + 1), hi[1].max(p[1] + 1)],
                )
            });

    let pools: Vec<(usize, rayon::ThreadPool)> = [1, 2]
        .map(|n| (n, rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap()))
        .into();
    let nets: Vec<DetailNet> = pools
        .iter()
        .map(|(_, p)| p.install(|| DetailNet::load(&default_path()).unwrap()))
        .collect();
    let patch = vec![128.0f32; 3 * PATCH * PATCH];
    let names: Vec<String> = pools
        .iter()
        .map(|(n, _)| format!("detailEnhance, 1920×1080, {patches} patches, {n} rayon thread(s)"))
        .collect();
    let mut steps: Vec<Step<'_>> = Vec::new();
    steps.push((
        "one 128² patch through detailNet",
        timed(|| {
            std::hint::black_box(nets[0].residual(&patch).unwrap());
        }),
    ));
    for ((name, (_, pool)), net) in names.iter().zip(&pools).zip(&nets) {
        let (face, pool) = (&face, pool);
        steps.push((
            name.as_str(),
            timed(move || {
                std::hint::black_box(pool.install(|| net.enhance(&face.color, &face.mask).unwrap()));
            }),
        ));
    }
    let results = time_round_robin(rounds, &mut steps);
    print_table(
        &format!(
            "detailEnhance: face box {}×{} px in a 1920×1080 frame, {PATCH}² patches, {OVERLAP} px overlap; \
             ONNX Runtime threads per inference: {} (CARIC_ORT_THREADS); {rounds} rounds",
            hi[0] - lo[0],
            hi[1] - lo[1],
            caric_stages::onnx::pool_threads()
        ),
        &steps,
        &results,
    );
}
