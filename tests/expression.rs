//! The photo's expression: MediaPipe's blendshape model, fed as MediaPipe
//! feeds it, read from MediaPipe's own landmarks and from the project's fit,
//! against the scores MediaPipe's FaceLandmarker gives for the fixture
//! photos (`tests/fixtures/mediapipe_ref.json`).

use caric_imaging::{PhotoLimits, read_photo};
use caric_stages::expression::blendshapes::default_path;
use caric_stages::expression::{BLENDSHAPE_NAMES, BlendshapeError, BlendshapeNet, Blendshapes, LANDMARK_SUBSET};
use caric_stages::{ShapeRec, ShapeRecOptions};
use caric_testkit::fixtures::{fixture, tests_dir};
use serde_json::Value;

const PHOTOS: [&str; 5] = [
    "astronaut.png",
    "obama.jpg",
    "obama3.jpg",
    "biden.jpg",
    "obama_tilted.jpg",
];

fn json(path: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// MediaPipe's first Face Landmarker face of `photo`: its 478 points (x, y)
/// and its scores, in the model's order (checked by name).
fn mediapipe_face(reference: &Value, photo: &str) -> (Vec<[f32; 2]>, Blendshapes) {
    let face = &reference["photos"][photo]["landmarker_faces"][0];
    let points = face["landmarks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap() as f32, p[1].as_f64().unwrap() as f32])
        .collect();
    let scores = face["blendshapes"].as_object().unwrap();
    let names: Vec<&str> = scores.keys().map(String::as_str).collect();
    assert_eq!(
        names, BLENDSHAPE_NAMES,
        "{photo}: MediaPipe's categories in another order"
    );
    let values: Vec<f32> = scores.values().map(|v| v.as_f64().unwrap() as f32).collect();
    (points, Blendshapes(values.try_into().unwrap()))
}

fn median(mut v: Vec<f32>) -> f32 {
    v.sort_by(f32::total_cmp);
    v[v.len() / 2]
}

#[test]
fn the_model_reads_the_landmarks_the_manifest_names() {
    let manifest = json(&tests_dir().join("../models/MANIFEST.json"));
    let input = &manifest["models"]["face_blendshapes"]["inputs"][0];
    let listed: Vec<usize> = input["landmarks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(listed, LANDMARK_SUBSET);
}

#[test]
fn fed_mediapipe_s_landmarks_the_model_gives_mediapipe_s_scores() {
    let net = BlendshapeNet::load(&default_path()).unwrap();
    let reference = json(&fixture("mediapipe_ref.json"));
    for photo in PHOTOS {
        let (points, theirs) = mediapipe_face(&reference, photo);
        let ours = net.measure(&points).unwrap();
        let worst = ours
            .0
            .iter()
            .zip(theirs.0)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        println!("{photo}: max |Δ| {worst:.2e} against MediaPipe's FaceLandmarker");
        // The reference landmarks are rounded to 0.01 px.
        assert!(worst <= 1e-3, "{photo}: {worst}");
    }
}

#[test]
fn from_the_project_s_own_fit_the_expression_is_mediapipe_s() {
    let net = BlendshapeNet::load(&default_path()).unwrap();
    let reference = json(&fixture("mediapipe_ref.json"));
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    for photo in PHOTOS {
        let img = read_photo(&fixture(photo), PhotoLimits::default()).unwrap();
        let fit = sr.run(&img).unwrap().remove(0);
        let ours = net.measure_landmarks(&fit.landmarks).unwrap();
        let (_, theirs) = mediapipe_face(&reference, photo);
        let d: Vec<f32> = ours.0.iter().zip(theirs.0).map(|(a, b)| (a - b).abs()).collect();
        let (worst, at) = d
            .iter()
            .enumerate()
            .map(|(k, &v)| (v, BLENDSHAPE_NAMES[k]))
            .fold((0.0, ""), |a, b| if b.0 > a.0 { b } else { a });
        let med = median(d.clone());
        let shown = [
            "jawOpen",
            "mouthSmileLeft",
            "mouthSmileRight",
            "eyeBlinkLeft",
            "browInnerUp",
        ]
        .map(|n| format!("{n} {:.2}/{:.2}", ours.get(n).unwrap(), theirs.get(n).unwrap()));
        println!(
            "{photo}: median |Δ| {med:.3}, max {worst:.3} ({at}); ours/MediaPipe's: {}",
            shown.join(", ")
        );
        assert!(med <= 0.05, "{photo}: median |Δ| {med}");
        assert!(ours.0.iter().all(|s| (0.0..=1.0).contains(s)), "{photo}: {ours:?}");
    }
}

#[test]
fn the_smile_of_the_smiling_fixture_is_read() {
    let net = BlendshapeNet::load(&default_path()).unwrap();
    let img = read_photo(&fixture("obama.jpg"), PhotoLimits::default()).unwrap();
    let fit = ShapeRec::new(ShapeRecOptions::default())
        .unwrap()
        .run(&img)
        .unwrap()
        .remove(0);
    let s = net.measure_landmarks(&fit.landmarks).unwrap();
    let smile = ["mouthSmileLeft", "mouthSmileRight"].map(|n| s.get(n).unwrap());
    assert!(smile.iter().all(|&v| v > 0.8), "smile {smile:?}");
    assert!(
        s.get("jawOpen").unwrap() < 0.3 && s.get("mouthPucker").unwrap() < 0.2,
        "{s:?}"
    );
    assert_eq!(s.get("tongueOut"), None);
    assert_eq!(s.named().count(), 51);
}

#[test]
fn landmarks_it_cannot_read_are_refused() {
    let net = BlendshapeNet::load(&default_path()).unwrap();
    assert!(matches!(
        net.measure(&[[0.0; 2]; 468]),
        Err(BlendshapeError::Landmarks(468))
    ));
    let mut points = vec![[100.0f32, 100.0]; 478];
    points[61] = [f32::NAN, 3.0];
    assert!(matches!(net.measure(&points), Err(BlendshapeError::NotFinite(61))));
    // An unused landmark may be anything.
    points[61] = [100.0, 100.0];
    points[2] = [f32::INFINITY, 0.0];
    assert!(net.measure(&points).is_ok());
    let img = read_photo(&fixture("obama.jpg"), PhotoLimits::default()).unwrap();
    let mut lm = ShapeRec::new(ShapeRecOptions::default())
        .unwrap()
        .run(&img)
        .unwrap()
        .remove(0)
        .landmarks;
    lm.irises.clear();
    assert!(matches!(net.measure_landmarks(&lm), Err(BlendshapeError::NoIrises)));
}
