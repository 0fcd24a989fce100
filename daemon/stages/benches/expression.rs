//! Benchmark of the photo's expression on a fitted portrait
//! (`tests/fixtures/obama.jpg`, which smiles): the blendshape model on the
//! refit's landmarks, the expression rig built on the face, and M⁰ (the
//! smile taken off, some 60 model readings) once per photo; then per
//! stroke, the sketch's read of the expression (the mouth, eye and brow curves
//! posed by the rig, fitted back), what the read's weights ask of the
//! exaggeration (when they change), and the exaggeration with the
//! expression in its one solve, beside the exaggeration alone and the full
//! transfer it replaces (a second solve). Each a median over interleaved
//! rounds.
//!
//! `cargo bench -p caric-stages --bench expression [-- ROUNDS]` (default 50).

use std::path::Path;

use caric_imaging::{PhotoLimits, read_photo};
use caric_stages::caric_recon::{CaricRecon, Released};
use caric_stages::expression::{BlendshapeNet, ExpressionRig, FaceExpression, RigShape, blendshapes, neutral_face};
use caric_stages::sketch::{View, view_vertices};
use caric_stages::{ShapeRec, ShapeRecOptions};
use glam::Vec3;

mod common;
use common::{Step, print_table, time_round_robin, timed};

fn main() {
    let rounds = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(50usize);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let photo = read_photo(&root.join("tests/fixtures/obama.jpg"), PhotoLimits::default()).unwrap();
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let topology = sr.topology().clone();
    let fit = sr.run(&photo).unwrap().remove(0);
    let net = BlendshapeNet::load(&blendshapes::default_path()).unwrap();
    let canon = |v: &[[f32; 3]]| -> Vec<Vec3> { v.iter().map(|&p| fit.frame.to_canonical(Vec3::from(p))).collect() };
    let (base, irises) = (canon(&fit.landmarks.vtx2xyz), canon(&fit.landmarks.irises));
    let rig = ExpressionRig::new(&topology, &base).unwrap();
    // Per stroke: the face's expression, M⁰, and a pose's curves to read.
    let expression = FaceExpression::new(&topology, &fit, Some(&net)).unwrap();
    let m: Vec<[f64; 3]> = fit.mesh.vtx2xyz.iter().map(|p| p.map(f64::from)).collect();
    let neutral = expression.face_at(&topology, &m, expression.take_off());
    let neutral32: Vec<[f32; 3]> = neutral.iter().map(|p| p.map(|c| c as f32)).collect();
    let level = &topology.refined;
    let recon = CaricRecon::new(
        &topology,
        &neutral32,
        &fit.frame,
        &view_vertices(level, View::Front),
        &view_vertices(level, View::Side),
    )
    .unwrap();
    let pose = [(RigShape::JawOpen, 0.3), (RigShape::MouthSmileRight, 0.5)];
    let posed = expression.face_at(&topology, &m, &pose);
    let drawn = expression.posed_points(&topology, &m, &pose);
    let lambda: Vec<f64> = (0..recon.num_vertices())
        .map(|i| 1.0 + 0.2 * ((i % 7) as f64 / 7.0))
        .collect();
    let m0c = recon.exaggerate(&lambda).unwrap();
    let gradients = recon.gradients(&posed);
    let target = recon.expression_target(&posed);
    let mut steps: Vec<Step> = vec![
        (
            "blendshape model on the refit's 478 landmarks",
            timed(|| {
                std::hint::black_box(net.measure_landmarks(&fit.landmarks).unwrap());
            }),
        ),
        (
            "expression rig built on the face (every shape's harmonic field)",
            timed(|| drop(ExpressionRig::new(&topology, &base).unwrap())),
        ),
        (
            "M⁰: the photo's smile taken off (bisection on the model's reading)",
            timed(|| drop(neutral_face(&rig, &irises, &fit.frame, &net).unwrap())),
        ),
        (
            "per stroke: the sketch's read (mouth, eyes and brows drawn, all points)",
            timed(|| drop(expression.fit_drawn(&topology, &[], &drawn, &m))),
        ),
        (
            "per stroke: what the weights ask of the exaggeration (when they change)",
            timed(|| drop(recon.expression_target(&posed))),
        ),
        (
            "per stroke: M^e_c from λ, the expression in the one solve",
            timed(|| drop(recon.exaggerate_expressed(&lambda, &target, Released::NONE).unwrap())),
        ),
        (
            "for comparison: M⁰_c from λ alone (no expression)",
            timed(|| drop(recon.exaggerate(&lambda).unwrap())),
        ),
        (
            "for comparison: the full transfer onto M⁰_c (a second solve)",
            timed(|| drop(recon.restore(&m0c, &gradients, &posed).unwrap())),
        ),
    ];
    println!("the sketch's read: {} drawn points", drawn.len());
    let results = time_round_robin(rounds, &mut steps);
    print_table(
        &format!("the photo's expression, obama.jpg, {rounds} rounds"),
        &steps,
        &results,
    );
}
