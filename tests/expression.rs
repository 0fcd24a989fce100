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

/// The face of `photo` in the canonical frame (468 base vertices, irises),
/// and the frame.
fn canonical_face(photo: &str) -> (Vec<glam::Vec3>, Vec<glam::Vec3>, caric_stages::shape_rec::FaceFrame) {
    let img = read_photo(&fixture(photo), PhotoLimits::default()).unwrap();
    let fit = ShapeRec::new(ShapeRecOptions::default())
        .unwrap()
        .run(&img)
        .unwrap()
        .remove(0);
    let canon = |v: &[[f32; 3]]| v.iter().map(|&p| fit.frame.to_canonical(glam::Vec3::from(p))).collect();
    (canon(&fit.landmarks.vtx2xyz), canon(&fit.landmarks.irises), fit.frame)
}

/// Each rig shape applied to a face of little expression (biden.jpg's fit;
/// its eyes, open, read a blink of 0.25–0.28), read back by the blendshape
/// model. What the issue asks and what holds: jawOpen, browInnerUp, pucker
/// and eye wide read w ± 0.15 at w = 0.5 and 1; a smile reads that on its
/// side, but the other side's smile rises with it (by up to 0.45); a blink
/// reads w ± 0.15 at 0.5 and 0.81–0.84 with the lids closed at 1 (the most
/// closed lids read on this face). Every other rig shape stays within 0.15
/// of its neutral reading.
#[test]
fn each_shape_of_the_rig_reads_as_itself() {
    use caric_stages::expression::{ExpressionRig, RigShape};
    let net = BlendshapeNet::load(&default_path()).unwrap();
    let topology = ShapeRec::new(ShapeRecOptions::default()).unwrap().topology().clone();
    let (base, irises, frame) = canonical_face("biden.jpg");
    let rig = ExpressionRig::new(&topology, &base).unwrap();
    let read = |face: &[glam::Vec3]| net.measure_canonical(&frame, face, &irises).unwrap();
    let neutral = read(&rig.apply(&[]));
    assert_eq!(rig.apply(&[]), base, "no weights, no change");

    // Sized like a real face: the jaw drops the chin 20–30 mm.
    let open = rig.apply(&[(RigShape::JawOpen, 1.0)]);
    let chin = open[152].y - base[152].y;
    let lips = open[14].y - open[13].y;
    println!("jawOpen at 1: chin {chin:.1} mm lower, inner lips {lips:.1} mm apart");
    assert!((20.0..=30.0).contains(&chin) && lips > 20.0, "chin {chin}, lips {lips}");
    // The upper face stays where it was.
    assert!(open[168].distance(base[168]) < 1e-3 && open[4].distance(base[4]) < 0.5);
    let corner = rig.apply(&[(RigShape::MouthSmileLeft, 1.0)])[291] - base[291];
    println!("mouthSmileLeft at 1: the corner moved {corner:?} mm");
    assert!(corner.y < -5.0 && corner.x > 2.0, "up and out: {corner:?}");

    for shape in RigShape::ALL {
        for w in [0.5f32, 1.0] {
            let s = read(&rig.apply(&[(shape, w)]));
            let own = s.get(shape.name()).unwrap();
            let others: Vec<String> = RigShape::ALL
                .iter()
                .filter(|&&o| o != shape)
                .map(|o| format!("{} {:.2}", o.name(), s.get(o.name()).unwrap()))
                .collect();
            println!("{} at {w}: {own:.2}; {}", shape.name(), others.join(", "));
            let blink = matches!(shape, RigShape::EyeBlinkLeft | RigShape::EyeBlinkRight);
            let floor = if blink && w == 1.0 { 0.78 } else { w - 0.15 };
            assert!(own >= floor && own <= w + 0.15, "{} at {w} reads {own}", shape.name());
            for other in RigShape::ALL.iter().filter(|&&o| o != shape) {
                let smiles = [RigShape::MouthSmileLeft, RigShape::MouthSmileRight];
                let bound = if smiles.contains(&shape) && smiles.contains(other) {
                    0.5
                } else {
                    0.15
                };
                let (got, was) = (s.get(other.name()).unwrap(), neutral.get(other.name()).unwrap());
                assert!(
                    got <= was + bound,
                    "{} at {w}: {} {was} → {got}",
                    shape.name(),
                    other.name()
                );
            }
        }
    }
}

/// A brow raised by the rig is a smooth bump over the forehead, not a tent
/// with a crease at each handle (the first brow fields, harmonic from four
/// points each within 25 mm, drew a peak at the outer brow's end): the ring
/// of vertices around the outer end (MediaPipe's 70 and 300, and the lower
/// edge's 46 and 276) moves at least 0.57 as far as the vertex itself (0.68
/// and 0.84 now; the tent's 0.42 at 70), and around the inner end (107) for
/// the inner rise (0.61; the tent's 0.52).
#[test]
fn a_raised_brow_is_a_bump_not_a_tent() {
    use caric_stages::expression::{ExpressionRig, RigShape};
    let topology = ShapeRec::new(ShapeRecOptions::default()).unwrap().topology().clone();
    let (base, _, _) = canonical_face("biden.jpg");
    let rig = ExpressionRig::new(&topology, &base).unwrap();
    let ring = |v: usize| -> Vec<usize> {
        let mut r: Vec<usize> = topology
            .base
            .tri2vtx
            .iter()
            .filter(|t| t.contains(&v))
            .flatten()
            .copied()
            .filter(|&u| u != v)
            .collect();
        r.sort_unstable();
        r.dedup();
        r
    };
    for (shape, v) in [
        (RigShape::BrowOuterUpRight, 70),
        (RigShape::BrowOuterUpLeft, 300),
        (RigShape::BrowOuterUpRight, 46),
        (RigShape::BrowOuterUpLeft, 276),
        (RigShape::BrowInnerUp, 107),
    ] {
        let d = rig.displacement(&[(shape, 1.0)]);
        let own = d[v].length();
        let around = ring(v).iter().map(|&u| d[u].length()).sum::<f32>() / ring(v).len() as f32;
        println!("{} at 1: vertex {v} {own:.1} mm, its ring {around:.1} mm", shape.name());
        assert!(around >= 0.57 * own, "{}: {around} mm around {own} mm", shape.name());
    }
}

#[test]
fn a_rig_is_refused_on_a_face_it_cannot_be_built_on() {
    use caric_stages::expression::{ExpressionRig, RigError};
    let topology = ShapeRec::new(ShapeRecOptions::default()).unwrap().topology().clone();
    let (mut base, _, _) = canonical_face("biden.jpg");
    assert!(matches!(
        ExpressionRig::new(&topology, &base[..400]),
        Err(RigError::Vertices(400))
    ));
    base[10].x = f32::NAN;
    assert!(matches!(ExpressionRig::new(&topology, &base), Err(RigError::NotFinite)));
}

/// M⁰: the smiling fixtures' smiles taken off until the model reads every
/// rig shape as neutral, their mouth corners lowered; a face that reads
/// neutral already is left exactly as it is.
#[test]
fn the_neutral_face_takes_the_photo_s_expression_off() {
    use caric_stages::expression::{ExpressionRig, RigShape, neutral_face, neutral_reading};
    let net = BlendshapeNet::load(&default_path()).unwrap();
    let topology = ShapeRec::new(ShapeRecOptions::default()).unwrap().topology().clone();
    for photo in ["obama.jpg", "astronaut.png", "biden.jpg", "obama3.jpg"] {
        let (base, irises, frame) = canonical_face(photo);
        let rig = ExpressionRig::new(&topology, &base).unwrap();
        let m0 = neutral_face(&rig, &irises, &frame, &net).unwrap();
        let show = |b: &Blendshapes| {
            RigShape::ALL
                .map(|s| format!("{} {:.2}", s.name(), b.get(s.name()).unwrap()))
                .join(", ")
        };
        println!(
            "{photo}: photo {}\n    M⁰ {} by {:?}",
            show(&m0.photo),
            show(&m0.neutral),
            m0.weights
        );
        for s in RigShape::ALL {
            assert!(
                m0.neutral.get(s.name()).unwrap() < neutral_reading(s),
                "{photo}: M⁰ {}",
                show(&m0.neutral)
            );
        }
        // The lips' outline does not fold: the outer corners stay outside the inner.
        let width = |a: usize, b: usize| m0.vtx2xyz[b].x - m0.vtx2xyz[a].x;
        assert!(width(61, 291) > width(78, 308) + 1.0, "{photo}: corners cross");
        let smiling = m0.photo.get("mouthSmileLeft").unwrap() > 0.5;
        if smiling {
            // The corners come down (y grows towards the chin).
            for c in [61, 291] {
                assert!(
                    m0.vtx2xyz[c].y > base[c].y + 2.0,
                    "{photo}: corner {c} {} → {}",
                    base[c].y,
                    m0.vtx2xyz[c].y
                );
            }
        } else if RigShape::ALL
            .iter()
            .all(|&s| m0.photo.get(s.name()).unwrap() < neutral_reading(s))
        {
            assert_eq!(m0.vtx2xyz, base, "{photo} reads neutral: M⁰ is M");
        } else {
            // A shape just over (obama3.jpg's mouth stretch, 0.16): taken
            // off, by little.
            let moved = m0
                .vtx2xyz
                .iter()
                .zip(&base)
                .map(|(a, b)| a.distance(*b))
                .fold(0.0, f32::max);
            assert!(moved < 0.5, "{photo}: M⁰ {moved} mm from M");
        }
    }
}
