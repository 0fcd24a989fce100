//! Benchmark of the whole photo synthesis at 1080p (the paper's waitTime):
//! `tests/fixtures/obama.jpg` scaled to 1080 rows and centred in a 1920×1080
//! frame (edges replicated), its fit exaggerated by a λ bump on the nose,
//! then render → detailEnhance → 3dWarping → bgFusing → reShading, each
//! stage's median over interleaved rounds, and the per-photo set-up. Then the
//! extreme edits of two fixtures at their own size (`tests/scripts/
//! obama_extreme.jsonl` on the 910×1137 portrait, `obama3_extreme.jsonl` on
//! the 1434×2333 one: nose 80 % wider and 60 % longer, jaw 35 % wider, through
//! caricNet as a session applies them), where the warp has folds to relax
//! and the fused face is largest. Last, a portrait at 540×720 and the same
//! portrait at 2160×2880 (face about 1,100 px), back to back: how the wait
//! grows with the photo (issue: at most 3× for 16× the pixels).
//!
//! `cargo bench -p caric-stages --bench synthesis [-- ROUNDS] [sizes]`
//! (default 20 rounds; `sizes`: only the two sizes of one portrait).

use std::cell::RefCell;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use caric_imaging::{Border, PhotoLimits, Plane, RgbImage, read_photo, warp_affine};
use caric_stages::bg_fusing::{FusingParams, bg_fusing};
use caric_stages::caric_infer::{CaricNet, CaricNetContext, caricnet};
use caric_stages::caric_recon::CaricRecon;
use caric_stages::detail_enhance::{self, DetailNet};
use caric_stages::expression::{BlendshapeNet, blendshapes};
use caric_stages::session::{Infer, Session};
use caric_stages::sketch::{View, view_vertices};
use caric_stages::synthesis::{PhotoSynthesis, SynthesisStage};
use caric_stages::{FaceTopology, ShapeRec, ShapeRecOptions};
use glam::{Affine2, Vec2};

mod common;
use common::{Step, ms, nose_bump, print_table, time_round_robin, timed};

fn main() {
    let rounds = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(20usize);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let photo = read_photo(&root.join("tests/fixtures/obama.jpg"), PhotoLimits::default()).unwrap();
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let topo = sr.topology().clone();
    let detailnet = DetailNet::load(&detail_enhance::default_path()).unwrap();
    let blendshapes = BlendshapeNet::load(&blendshapes::default_path()).unwrap();
    if std::env::args().any(|a| a == "sizes") {
        return sizes(&mut sr, &topo, &detailnet, &photo, rounds);
    }
    let (w, h) = (1920usize, 1080usize);
    let scale = h as f32 / photo.height() as f32;
    let offset = (w as f32 - photo.width() as f32 * scale) / 2.0;
    let to_src = Affine2::from_scale_angle_translation(Vec2::splat(scale), 0.0, Vec2::new(offset, 0.0)).inverse();
    let raw: Vec<u8> = warp_affine(&photo, to_src, w, h, Border::Replicate)
        .iter()
        .map(|&v| v.round() as u8)
        .collect();
    let frame = RgbImage::from_raw(w as u32, h as u32, raw).unwrap();

    let fit = sr.run(&frame).unwrap().remove(0);
    let level = &topo.refined;
    let recon = CaricRecon::new(
        &topo,
        &fit.mesh.vtx2xyz,
        &fit.frame,
        &view_vertices(level, View::Front),
        &view_vertices(level, View::Side),
    )
    .unwrap();
    let mc: Vec<[f32; 3]> = recon
        .exaggerate(&nose_bump(&fit, 0.5, 8.0))
        .unwrap()
        .iter()
        .map(|p| p.map(|c| c as f32))
        .collect();
    let plane = Plane::from_rgb(&frame);

    // Each stage's times, gathered from the total's rounds.
    let per_stage = RefCell::new(vec![Vec::new(); SynthesisStage::ALL.len()]);
    let per_photo = PhotoSynthesis::new(&topo, &fit.mesh.vtx2xyz, fit.frame, w, h).unwrap();
    let mut steps: Vec<Step> = vec![
        (
            "per photo, once: PhotoSynthesis::new (3dWarping factorization, regions)",
            timed(|| {
                std::hint::black_box(PhotoSynthesis::new(&topo, &fit.mesh.vtx2xyz, fit.frame, w, h).unwrap());
            }),
        ),
        (
            "**total wait** (all five stages)",
            total_wait(&per_photo, &topo, &plane, &mc, &detailnet, &per_stage),
        ),
    ];
    let results = time_round_robin(rounds, &mut steps);
    print_table(&format!("synthesis at {w}×{h}, {rounds} rounds"), &steps, &results);
    print_stages(&mut per_stage.borrow_mut());

    for (photo_name, script) in [
        ("obama.jpg", "obama_extreme.jsonl"),
        ("obama3.jpg", "obama3_extreme.jsonl"),
    ] {
        let photo = read_photo(&root.join("tests/fixtures").join(photo_name), PhotoLimits::default()).unwrap();
        let fit = sr.run(&photo).unwrap().remove(0);
        let (w, h) = (photo.width(), photo.height());
        let net = CaricNet::load(&caricnet::default_path()).unwrap();
        let context = Arc::new(CaricNetContext::bundled(&topo).unwrap());
        let mut session = Session::new(
            topo.clone(),
            fit.clone(),
            w,
            h,
            Infer::CaricNet(net, context),
            Some(&blendshapes),
        )
        .unwrap();
        let replayed = session.replay(&caric_session::read(&root.join("tests/scripts").join(script)).unwrap());
        assert!(replayed.refused.is_empty(), "{script}: {:?}", replayed.refused);
        let plane = Plane::from_rgb(&photo);
        let per_photo = PhotoSynthesis::new(&topo, &fit.mesh.vtx2xyz, fit.frame, w as usize, h as usize).unwrap();
        let per_stage = RefCell::new(vec![Vec::new(); SynthesisStage::ALL.len()]);
        let mut steps: Vec<Step> = vec![(
            "**total wait** (all five stages)",
            total_wait(&per_photo, &topo, &plane, session.mesh(), &detailnet, &per_stage),
        )];
        let results = time_round_robin(rounds, &mut steps);
        print_table(
            &format!("{script} on {photo_name} ({w}×{h}), {rounds} rounds"),
            &steps,
            &results,
        );
        print_stages(&mut per_stage.borrow_mut());
    }
    sizes(&mut sr, &topo, &detailnet, &photo, (rounds / 4).max(3));
}

/// The 540×720 window of `portrait` around its face, and that window scaled
/// 4× (2160×2880), each fitted and exaggerated by the nose bump, synthesized
/// in turn.
fn sizes(sr: &mut ShapeRec, topo: &FaceTopology, detailnet: &DetailNet, portrait: &RgbImage, rounds: usize) {
    use caric_imaging::image::imageops;
    let b = sr.run(portrait).unwrap().remove(0).detection.bbox;
    let (cx, cy) = (((b[0] + b[2]) / 2.0) as i64, ((b[1] + b[3]) / 2.0) as i64);
    let (x0, y0) = (
        (cx - 270).clamp(0, i64::from(portrait.width()) - 540),
        (cy - 330).clamp(0, i64::from(portrait.height()) - 720),
    );
    let small = imageops::crop_imm(portrait, x0 as u32, y0 as u32, 540, 720).to_image();
    let large = imageops::resize(&small, 2160, 2880, imageops::FilterType::Triangle);
    let cases: Vec<(String, RgbImage)> = vec![("540×720".into(), small), ("2160×2880".into(), large)];
    let prepared: Vec<_> = cases
        .iter()
        .map(|(name, img)| {
            let fit = sr.run(img).unwrap().remove(0);
            let level = &topo.refined;
            let recon = CaricRecon::new(
                topo,
                &fit.mesh.vtx2xyz,
                &fit.frame,
                &view_vertices(level, View::Front),
                &view_vertices(level, View::Side),
            )
            .unwrap();
            let mc: Vec<[f32; 3]> = recon
                .exaggerate(&nose_bump(&fit, 0.5, 8.0))
                .unwrap()
                .iter()
                .map(|p| p.map(|c| c as f32))
                .collect();
            let per_photo = PhotoSynthesis::new(
                topo,
                &fit.mesh.vtx2xyz,
                fit.frame,
                img.width() as usize,
                img.height() as usize,
            )
            .unwrap();
            let face = (fit.detection.bbox[2] - fit.detection.bbox[0]).round();
            (
                format!("{name} (face box {face} px): total wait"),
                Plane::from_rgb(img),
                mc,
                per_photo,
            )
        })
        .collect();
    let per_stage: Vec<RefCell<Vec<Vec<f64>>>> = prepared
        .iter()
        .map(|_| RefCell::new(vec![Vec::new(); SynthesisStage::ALL.len()]))
        .collect();
    let mut steps: Vec<Step> = prepared
        .iter()
        .zip(&per_stage)
        .map(|((name, plane, mc, per_photo), stages)| {
            (name.as_str(), total_wait(per_photo, topo, plane, mc, detailnet, stages))
        })
        .collect();
    let results = time_round_robin(rounds, &mut steps);
    print_table(
        &format!("one portrait at two sizes, nose bump, {rounds} rounds"),
        &steps,
        &results,
    );
    for stages in &per_stage {
        print_stages(&mut stages.borrow_mut());
    }

    // bgFusing alone on the large one's inputs: the seam cut at full
    // resolution against the coarse cut with its refinement (the default).
    let (_, plane, mc, per_photo) = &prepared[1];
    let s = per_photo.synthesize(topo, plane, mc, detailnet, |_, _| ()).unwrap();
    let bg = s.warped.clone();
    let full = FusingParams {
        cut_size: usize::MAX,
        ..FusingParams::default()
    };
    let mut steps: Vec<Step> = vec![
        (
            "bgFusing, the seam cut at full resolution",
            timed(|| drop(bg_fusing(&s.enhanced, &s.face, &bg, &s.keep_bg, &full).unwrap())),
        ),
        (
            "bgFusing, cut on cells then refined along the seam (default)",
            timed(|| drop(bg_fusing(&s.enhanced, &s.face, &bg, &s.keep_bg, &FusingParams::default()).unwrap())),
        ),
    ];
    let results = time_round_robin(rounds * 2, &mut steps);
    print_table(
        &format!(
            "bgFusing on the 2160×2880 portrait's {}×{} window, {} rounds",
            s.window.width(),
            s.window.height(),
            rounds * 2
        ),
        &steps,
        &results,
    );
}

/// A step timing one whole synthesis of `mc`, each stage's time pushed to
/// `per_stage`.
fn total_wait<'a>(
    per_photo: &'a PhotoSynthesis,
    topo: &'a FaceTopology,
    plane: &'a Plane<[f32; 3]>,
    mc: &'a [[f32; 3]],
    detailnet: &'a DetailNet,
    per_stage: &'a RefCell<Vec<Vec<f64>>>,
) -> Box<dyn FnMut() -> f64 + 'a> {
    Box::new(move || {
        let t = Instant::now();
        let s = per_photo.synthesize(topo, plane, mc, detailnet, |_, _| {}).unwrap();
        let total = ms(t);
        for (k, (_, d)) in s.timings.iter().enumerate() {
            per_stage.borrow_mut()[k].push(d.as_secs_f64() * 1e3);
        }
        total
    })
}

/// Each stage's median, p10 and p90 over `per_stage: #stages × rounds` ms.
fn print_stages(per_stage: &mut [Vec<f64>]) {
    println!("| stage (from the total's rounds, warm-up included) | median ms | p10 | p90 |");
    println!("|---|---|---|---|");
    for (stage, v) in SynthesisStage::ALL.iter().zip(per_stage.iter_mut()) {
        v.sort_by(f64::total_cmp);
        println!(
            "| {} | {:.1} | {:.1} | {:.1} |",
            stage.name(),
            v[v.len() / 2],
            v[v.len() / 10],
            v[v.len() * 9 / 10]
        );
    }
    println!();
}
