//! Benchmark of the photo's expression on a fitted portrait
//! (`tests/fixtures/obama.jpg`, which smiles): the blendshape model on the
//! refit's landmarks, the expression rig built on the face, and M⁰ (the
//! smile taken off, some 60 model readings), each a median over interleaved
//! rounds. All of it is per photo, not per stroke.
//!
//! `cargo bench -p caric-stages --bench expression [-- ROUNDS]` (default 50).

use std::path::Path;

use caric_imaging::{PhotoLimits, read_photo};
use caric_stages::expression::{BlendshapeNet, ExpressionRig, blendshapes, neutral_face};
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
    let mut steps: Vec<Step> = vec![
        (
            "blendshape model on the refit's 478 landmarks",
            timed(|| {
                std::hint::black_box(net.measure_landmarks(&fit.landmarks).unwrap());
            }),
        ),
        (
            "expression rig built on the face (6 shapes, harmonic fields)",
            timed(|| drop(ExpressionRig::new(&topology, &base).unwrap())),
        ),
        (
            "M⁰: the photo's smile taken off (bisection on the model's reading)",
            timed(|| drop(neutral_face(&rig, &irises, &fit.frame, &net).unwrap())),
        ),
    ];
    let results = time_round_robin(rounds, &mut steps);
    print_table(
        &format!("the photo's expression, obama.jpg, {rounds} rounds"),
        &steps,
        &results,
    );
}
