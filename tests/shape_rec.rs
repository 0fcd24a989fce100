//! shapeRec on the real photos in `tests/fixtures/`: the ONNX models against
//! TFLite's recorded outputs, the fitted landmarks against MediaPipe's own
//! Python solution, the geometry of the fit, rotated and multi-face photos,
//! and the astronaut's mission patch.

use std::path::PathBuf;

use caric_imaging::{Border, PhotoLimits, RgbImage, read_photo, warp_affine};
use caric_stages::shape_rec::{FaceFit, FaceRoi, load_detector, load_mesh_model, load_refit_model};
use caric_stages::{CurveName, ShapeRec, ShapeRecOptions};
use caric_testkit::fixtures::fixture;
use glam::{Affine2, Vec2, Vec3};
use serde_json::Value;

fn photo(name: &str) -> RgbImage {
    read_photo(&fixture(name), PhotoLimits::default()).unwrap()
}

fn json(name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(fixture(name)).unwrap()).unwrap()
}

fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

fn shape_rec() -> ShapeRec {
    ShapeRec::new(ShapeRecOptions::default()).unwrap()
}

const PORTRAITS: [&str; 5] = [
    "obama.jpg",
    "obama3.jpg",
    "biden.jpg",
    "astronaut.png",
    "obama_tilted.jpg",
];

/// Inter-ocular distance (between the eye-contour centres) of 468 landmarks.
fn interocular(sr: &ShapeRec, lm: &[[f32; 3]]) -> f32 {
    let base = &sr.topology().base;
    let centre = |c: CurveName| {
        let ids = &base.curve(c).vertices;
        ids.iter().map(|&i| Vec2::new(lm[i][0], lm[i][1])).sum::<Vec2>() / ids.len() as f32
    };
    centre(CurveName::LeftEye).distance(centre(CurveName::RightEye))
}

/// Mean and max 2D distance between two landmark sets, in units of `scale`.
fn landmark_error(a: &[[f32; 3]], b: &[[f32; 3]], scale: f32) -> (f32, f32) {
    let d: Vec<f32> = a
        .iter()
        .zip(b)
        .map(|(p, q)| Vec2::new(p[0] - q[0], p[1] - q[1]).length() / scale)
        .collect();
    (
        d.iter().sum::<f32>() / d.len() as f32,
        d.iter().copied().fold(0.0, f32::max),
    )
}

/// MediaPipe's landmarks in our pixel convention: MediaPipe reports `x·W`
/// with pixel centres at integers, ours are at half-integers.
fn reference_landmarks(photo: &str) -> Vec<Vec<[f32; 3]>> {
    mediapipe_points(photo, "faces")
}

/// The same for MediaPipe's Face Landmarker: 478 points each, the 468 mesh
/// vertices then the irises.
fn landmarker_points(photo: &str) -> Vec<Vec<[f32; 3]>> {
    mediapipe_points(photo, "landmarker_faces")
}

fn mediapipe_points(photo: &str, which: &str) -> Vec<Vec<[f32; 3]>> {
    let r = json("mediapipe_ref.json");
    r["photos"][photo][which]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let lm = f["landmarks"].as_array().unwrap();
            lm.iter().map(floats).map(|p| [p[0] + 0.5, p[1] + 0.5, p[2]]).collect()
        })
        .collect()
}

#[test]
fn onnx_models_reproduce_tflite_outputs_on_fixture_crops() {
    let mut detector = load_detector().unwrap();
    let mut mesh = load_mesh_model().unwrap();
    let mut refit = load_refit_model().unwrap();
    let reference = json("model_ref/reference.json");
    let entries = reference["entries"].as_array().unwrap();
    assert!(entries.len() >= 10);
    for e in entries {
        let png = e["png"].as_str().unwrap();
        let img = read_photo(&fixture(&format!("model_ref/{png}")), PhotoLimits::default()).unwrap();
        let raw: Vec<f32> = img.as_raw().iter().map(|&v| f32::from(v)).collect();
        let want = &e["tflite"];
        match e["model"].as_str().unwrap() {
            "face_detection_short_range" => {
                let input: Vec<f32> = raw.iter().map(|v| v / 127.5 - 1.0).collect();
                let out = detector.run_shaped(&[(&[1, 128, 128, 3], &input)]).unwrap();
                // Relative: raw values reach 1e4 in the letterbox bars.
                let close = |r: f32, g: f32| (r - g).abs() <= 1e-3 * r.abs().max(1.0);
                let logits = floats(&want["classificators"]);
                assert_eq!(logits.len(), 896);
                for (i, (&r, &g)) in logits.iter().zip(&out[1]).enumerate() {
                    assert!(close(r, g), "{png}: logit {i}: tflite {r}, onnx {g}");
                }
                for row in want["regressors_top"].as_array().unwrap() {
                    let a = row["anchor"].as_u64().unwrap() as usize;
                    for (k, &r) in floats(&row["regressors"]).iter().enumerate() {
                        let g = out[0][a * 16 + k];
                        assert!(close(r, g), "{png}: anchor {a} coord {k}: tflite {r}, onnx {g}");
                    }
                }
            }
            name @ ("face_landmark" | "face_landmarks_detector") => {
                // The face-mesh model (468 points) or the Face Landmarker's (478).
                let (model, points) = if name == "face_landmark" {
                    (&mut mesh, 468)
                } else {
                    (&mut refit, 478)
                };
                let input: Vec<f32> = raw.iter().map(|v| v / 255.0).collect();
                let out = model.run(&[&input]).unwrap();
                let lm = floats(&want["landmarks"]);
                assert_eq!(lm.len(), 3 * points);
                let worst = lm.iter().zip(&out[0]).map(|(r, g)| (r - g).abs()).fold(0.0, f32::max);
                assert!(worst < 1e-3, "{png}: landmarks differ by {worst}");
                let logit = want["presence_logit"].as_f64().unwrap() as f32;
                assert!(
                    (logit - out[1][0]).abs() < 1e-3,
                    "{png}: presence {logit} vs {}",
                    out[1][0]
                );
            }
            other => panic!("unknown model {other}"),
        }
    }
}

/// The first pass is MediaPipe's own static-image face-mesh pipeline
/// (detection, crop, 468 landmarks) and matches it; the second refits with the
/// Face Landmarker's model from a crop around those landmarks, as MediaPipe
/// does from frame to frame: it stays close to MediaPipe's own Face Landmarker
/// (which crops from the detection) on frontal portraits, irises included, and
/// is a fixed point (a third pass from its landmarks moves them little). On
/// the tilted head the crops differ most, so only the fixed point is asserted
/// there.
#[test]
fn one_face_on_each_portrait_matching_mediapipe() {
    let mut first = ShapeRec::new(ShapeRecOptions {
        second_pass: false,
        ..ShapeRecOptions::default()
    })
    .unwrap();
    let mut both = shape_rec();
    for name in PORTRAITS {
        let fits = first.run(&photo(name)).unwrap();
        assert_eq!(fits.len(), 1, "{name}: faces found");
        let reference = reference_landmarks(name);
        assert_eq!(reference.len(), 1);
        let iod = interocular(&first, &reference[0]);
        let (mean, max) = landmark_error(&fits[0].landmarks.vtx2xyz, &reference[0], iod);
        eprintln!(
            "{name}: landmark error vs MediaPipe: mean {:.2} %, max {:.2} % of the inter-ocular distance ({iod:.0} px)",
            mean * 100.0,
            max * 100.0
        );
        assert!(mean < 0.005 && max < 0.015, "{name}: mean {mean}, max {max}");
        let refit = both.run(&photo(name)).unwrap();
        assert_eq!(refit.len(), 1, "{name}: faces found with the second pass");
        let landmarker = landmarker_points(name);
        assert_eq!(landmarker.len(), 1);
        let (mean2, max2) = landmark_error(&refit[0].landmarks.vtx2xyz, &landmarker[0][..468], iod);
        let (iris, _) = landmark_error(&refit[0].landmarks.irises, &landmarker[0][468..], iod);
        eprintln!(
            "{name}: after the second pass, vs MediaPipe's Face Landmarker: mean {:.2} %, max {:.2} %; irises {:.2} %",
            mean2 * 100.0,
            max2 * 100.0,
            iris * 100.0
        );
        assert_eq!(refit[0].landmarks.irises.len(), 10);
        if name != "obama_tilted.jpg" {
            assert!(
                mean2 < 0.025 && max2 < 0.08 && iris < 0.03,
                "{name}: second pass mean {mean2}, max {max2}, irises {iris}"
            );
        }
        let third = both
            .refit(&photo(name), &FaceRoi::from_landmarks(&refit[0].landmarks.vtx2xyz))
            .unwrap();
        let (moved, _) = landmark_error(&third.vtx2xyz, &refit[0].landmarks.vtx2xyz, iod);
        assert!(
            moved < 0.015,
            "{name}: a third pass moves the landmarks by {moved} of the inter-ocular distance"
        );
        // z is scaled like x: its spread matches the reference's.
        let spread = |lm: &[[f32; 3]]| {
            let zs: Vec<f32> = lm.iter().map(|p| p[2]).collect();
            zs.iter().copied().fold(f32::MIN, f32::max) - zs.iter().copied().fold(f32::MAX, f32::min)
        };
        let ratio = spread(&fits[0].landmarks.vtx2xyz) / spread(&reference[0]);
        assert!((ratio - 1.0).abs() < 0.05, "{name}: z spread ratio {ratio}");
    }
}

fn check_plausible(sr: &ShapeRec, name: &str, f: &FaceFit, width: u32, height: u32) {
    let lm = &f.landmarks.vtx2xyz;
    assert!(f.landmarks.presence > 0.99, "{name}: presence {}", f.landmarks.presence);
    assert!(f.detection.score > 0.5 && f.detection.score <= 1.0);
    // Landmarks lie in and around the detector's box.
    let [x0, y0, x1, y1] = f.detection.bbox;
    let (bw, bh) = (x1 - x0, y1 - y0);
    for p in lm {
        assert!(p.iter().all(|v| v.is_finite()));
        assert!(
            p[0] > x0 - 0.3 * bw && p[0] < x1 + 0.3 * bw && p[1] > y0 - 0.3 * bh && p[1] < y1 + 0.3 * bh,
            "{name}: {p:?} far from box"
        );
    }
    // In the canonical frame (mm): a human face's proportions.
    let c = |i: usize| f.frame.to_canonical(Vec3::from(lm[i]));
    let height_mm = c(152).y - c(10).y;
    assert!(
        (130.0..200.0).contains(&height_mm),
        "{name}: forehead-to-chin {height_mm} mm"
    );
    let eyes_z = (c(33).z + c(263).z) / 2.0;
    let nose_depth = eyes_z - c(1).z;
    assert!(
        (10.0..70.0).contains(&nose_depth),
        "{name}: nose tip {nose_depth} mm in front of the eye corners"
    );
    let width_mm = c(454).x - c(234).x;
    assert!((100.0..170.0).contains(&width_mm), "{name}: face width {width_mm} mm");
    // Mirror pairs are mirror images across the canonical plane x = 0.
    let topo = sr.topology();
    let asym: f32 = (0..468).map(|i| (c(i).x + c(topo.mirror[i]).x).abs()).sum::<f32>() / 468.0;
    assert!(asym < 4.0, "{name}: mean asymmetry {asym} mm");
    // The subdivided mesh: most triangles face the camera, as seen in the photo.
    let v = &f.mesh.vtx2xyz;
    let facing = topo
        .refined
        .tri2vtx
        .iter()
        .filter(|t| {
            let (a, b, cc) = (
                Vec2::new(v[t[0]][0], v[t[0]][1]),
                Vec2::new(v[t[1]][0], v[t[1]][1]),
                Vec2::new(v[t[2]][0], v[t[2]][1]),
            );
            (b - a).perp_dot(cc - a) < 0.0
        })
        .count();
    let share = facing as f32 / topo.refined.tri2vtx.len() as f32;
    assert!(
        share > 0.9,
        "{name}: only {share} of the refined triangles face the camera"
    );
    // The anchor ring lies outside the silhouette, each vertex beyond its own.
    let n = topo.refined.num_vertices();
    assert_eq!(v.len(), topo.num_skirted_vertices());
    let centre = Vec2::new(f.frame.translation.x, f.frame.translation.y);
    for (k, &s) in topo.skirt.ring2vtx.iter().enumerate() {
        let (ring, sil) = (Vec2::new(v[n + k][0], v[n + k][1]), Vec2::new(v[s][0], v[s][1]));
        assert!(
            ring.distance(centre) > sil.distance(centre) + 5.0 * f.frame.scale,
            "{name}: ring vertex {k} not outside"
        );
    }
    // Texture coordinates are the vertices' photo positions.
    for (p, t) in v.iter().zip(&f.mesh.vtx2tex) {
        assert!((t[0] * width as f32 - p[0]).abs() < 1e-2 && (t[1] * height as f32 - p[1]).abs() < 1e-2);
    }
}

#[test]
fn fitted_faces_have_plausible_geometry() {
    let mut sr = shape_rec();
    for name in PORTRAITS {
        let img = photo(name);
        let fits = sr.run(&img).unwrap();
        check_plausible(&sr, name, &fits[0], img.width(), img.height());
    }
}

#[test]
fn a_tilted_head_is_aligned_before_the_mesh_model() {
    // obama_tilted.jpg is obama.jpg turned 30° counter-clockwise; the loop
    // above matches it to MediaPipe, which only a crop turned with the eye
    // line and mapped back through the same rotation can do.
    let mut sr = shape_rec();
    let img = photo("obama_tilted.jpg");
    let fits = sr.run(&img).unwrap();
    assert_eq!(fits.len(), 1);
    let tilt = fits[0].roi.rotation.to_degrees();
    assert!(
        (tilt + 30.0).abs() < 4.0,
        "crop rotation {tilt}° for a head turned 30° counter-clockwise"
    );
    // The frame's x axis (subject's right to left) turns with the head.
    let x = fits[0].frame.rotation.x_axis;
    let angle = x.y.atan2(x.x).to_degrees();
    assert!((angle + 30.0).abs() < 4.0, "frame x axis at {angle}°");
}

#[test]
fn several_faces_are_all_found_largest_first() {
    // The head of a portrait beside a copy at 0.6 of its size.
    let img = photo("obama.jpg");
    let head = Affine2::from_translation(Vec2::new(240.0, 40.0));
    let big = warp_affine(&img, head, 500, 500, Border::Replicate);
    let small = warp_affine(
        &img,
        head * Affine2::from_scale(Vec2::splat(1.0 / 0.6)),
        300,
        300,
        Border::Replicate,
    );
    let mut canvas = RgbImage::from_pixel(800, 500, image_grey());
    let mut paste = |raster: &[f32], side: u32, x0: u32, y0: u32| {
        for (k, px) in raster.chunks_exact(3).enumerate() {
            let (x, y) = (k as u32 % side, k as u32 / side);
            canvas.put_pixel(
                x0 + x,
                y0 + y,
                caric_imaging::image::Rgb([px[0], px[1], px[2]].map(|v| v.round() as u8)),
            );
        }
    };
    paste(&big, 500, 0, 0);
    paste(&small, 300, 500, 100);
    let mut sr = shape_rec();
    let fits = sr.run(&canvas).unwrap();
    assert_eq!(fits.len(), 2);
    let area = |f: &FaceFit| f.detection.area();
    assert!(area(&fits[0]) > 2.0 * area(&fits[1]), "sorted by size, largest first");
    assert!(fits[0].detection.bbox[2] <= 520.0 && fits[1].detection.bbox[0] >= 480.0);
    let ratio = fits[1].frame.scale / fits[0].frame.scale;
    assert!((ratio - 0.6).abs() < 0.05, "scale ratio {ratio}");
    for f in &fits {
        check_plausible(&sr, "two faces", f, canvas.width(), canvas.height());
    }
}

fn image_grey() -> caric_imaging::image::Rgb<u8> {
    caric_imaging::image::Rgb([128, 128, 128])
}

#[test]
fn the_astronauts_mission_patch_is_rejected() {
    let img = photo("astronaut.png");
    let on_patch = |x: f32, y: f32| (120.0..230.0).contains(&x) && (330.0..440.0).contains(&y);
    // At MediaPipe's threshold the detector does not fire on the patch (the
    // loop above finds one face); lowered, it does, and the landmark model's
    // presence score must throw that crop out.
    let options = ShapeRecOptions {
        min_detection_score: 0.05,
        ..ShapeRecOptions::default()
    };
    let mut sr = ShapeRec::new(options).unwrap();
    let dets = sr.detect(&img).unwrap();
    assert!(
        dets.iter()
            .any(|d| on_patch((d.bbox[0] + d.bbox[2]) / 2.0, (d.bbox[1] + d.bbox[3]) / 2.0)),
        "detections at a low threshold: {dets:?}"
    );
    let fits = sr.run(&img).unwrap();
    assert!(!fits.is_empty());
    for f in &fits {
        let lm = &f.landmarks.vtx2xyz;
        let (x, y) = (
            lm.iter().map(|p| p[0]).sum::<f32>() / 468.0,
            lm.iter().map(|p| p[1]).sum::<f32>() / 468.0,
        );
        assert!(!on_patch(x, y), "a face was fitted on the patch at ({x}, {y})");
    }
    let roi = FaceRoi {
        center: Vec2::new(173.0, 385.0),
        size: 120.0,
        rotation: 0.0,
    };
    let patch = sr.landmarks(&img, &roi).unwrap();
    assert!(patch.presence < 0.01, "presence on the patch {}", patch.presence);
}

fn eye_roll_deg(f: &FaceFit) -> f32 {
    let lm = &f.landmarks.vtx2xyz;
    let (a, b) = (
        lm[caric_stages::shape_rec::roi::RIGHT_EYE_OUTER],
        lm[caric_stages::shape_rec::roi::LEFT_EYE_OUTER],
    );
    (b[1] - a[1]).atan2(b[0] - a[0]).to_degrees()
}

/// tests/fixtures/group.jpg (make_group.py): seven heads with faces 48 to 250
/// px wide, rolled up to 43°, on a busy background; the letterbox alone sees
/// the smaller ones at 4 to 8 px.
#[test]
fn every_face_of_the_composed_group_is_found_where_it_was_put() {
    let truth = json("group.json");
    let faces = truth["faces"].as_array().unwrap();
    let mut sr = shape_rec();
    let img = photo("group.jpg");
    let fits = sr.run(&img).unwrap();
    assert_eq!(fits.len(), faces.len(), "faces found");
    let mut matched = vec![false; fits.len()];
    for face in faces {
        let c = Vec2::from_slice(&floats(&face["center"]));
        let width = face["width"].as_f64().unwrap() as f32;
        let roll = face["roll_deg"].as_f64().unwrap() as f32;
        let centre = |f: &FaceFit| {
            Vec2::new(
                f.detection.bbox[0] + f.detection.bbox[2],
                f.detection.bbox[1] + f.detection.bbox[3],
            ) * 0.5
        };
        let k = (0..fits.len())
            .min_by(|&a, &b| centre(&fits[a]).distance(c).total_cmp(&centre(&fits[b]).distance(c)))
            .unwrap();
        let f = &fits[k];
        assert!(!matched[k], "two planted faces matched one fit");
        matched[k] = true;
        assert!(
            centre(f).distance(c) < 0.25 * width,
            "face {width} px at {c}: nearest fit at {}",
            centre(f)
        );
        // A rolled face's upright box is wider than the face.
        let box_width = f.detection.bbox[2] - f.detection.bbox[0];
        assert!(
            (0.8..1.5).contains(&(box_width / width)),
            "face {width} px at {c}: box {box_width} px"
        );
        assert!(
            (eye_roll_deg(f) - roll).abs() < 4.0,
            "face {width} px at {c}: roll {}° for {roll}°",
            eye_roll_deg(f)
        );
        check_plausible(&sr, &format!("group face {width} px"), f, img.width(), img.height());
    }
    let areas: Vec<f32> = fits.iter().map(|f| f.detection.area()).collect();
    assert!(areas.windows(2).all(|w| w[0] >= w[1]), "largest first: {areas:?}");
    // The letterbox alone (faces from about 100 px here) finds the largest only.
    let mut coarse = ShapeRec::new(ShapeRecOptions {
        min_face_px: 2000.0,
        ..ShapeRecOptions::default()
    })
    .unwrap();
    assert!(coarse.run(&img).unwrap().len() <= 3);
}

/// The group photos of `../shared/photos/` (their rights are not stated, so
/// they are read from there and not committed; `CARIC_SHARED_PHOTOS` names
/// another folder). Their real faces, checked by eye against dlib's HOG
/// detector (tests/scripts/landmarks_vs_dlib.py: 4, 1 and 3 faces, one of
/// group1's being the badge on a uniform): group1 and group3 three each,
/// group2 two within 60° of frontal and one in profile (dlib misses it too).
#[test]
fn the_faces_of_the_shared_group_photos_are_found() {
    let dir = std::env::var_os("CARIC_SHARED_PHOTOS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/photos"));
    if !dir.join("group1.jpg").is_file() {
        eprintln!(
            "SKIPPED: no group photos in {} (set CARIC_SHARED_PHOTOS)",
            dir.display()
        );
        return;
    }
    // Hand-checked face centres (photo pixels), frontal to 60° only.
    let truth: [(&str, &[[f32; 2]]); 3] = [
        ("group1.jpg", &[[513.0, 501.0], [945.0, 556.0], [1621.0, 305.0]]),
        ("group2.jpg", &[[1578.0, 310.0], [991.0, 366.0]]),
        ("group3.jpg", &[[1210.0, 376.0], [713.0, 493.0], [1593.0, 450.0]]),
    ];
    let mut sr = shape_rec();
    for (name, centres) in truth {
        let img = read_photo(&dir.join(name), PhotoLimits::default()).unwrap();
        let fits = sr.run(&img).unwrap();
        for c in centres {
            let found = fits.iter().any(|f| {
                let b = f.detection.bbox;
                Vec2::new(b[0] + b[2], b[1] + b[3]).distance(Vec2::from(*c) * 2.0) < 0.5 * (b[2] - b[0])
            });
            assert!(found, "{name}: no fit at {c:?}");
        }
        // Nothing else but the profile face may be fitted. (The fits'
        // geometry is not held to the portraits' bounds: a laughing face
        // rolled 30° is more than 4 mm asymmetric.)
        assert!(fits.len() <= 3, "{name}: {} fits", fits.len());
        assert!(fits.iter().all(|f| f.landmarks.presence > 0.99), "{name}");
    }
}

#[test]
fn a_recorded_face_box_names_its_face_whatever_its_index() {
    let mut sr = shape_rec();
    let fits = sr.run(&photo("group.jpg")).unwrap();
    assert!(fits.len() >= 4);
    for (k, f) in fits.iter().enumerate() {
        // The box as an older fit might have put it: a few pixels off.
        let b = f.detection.bbox;
        let w = b[2] - b[0];
        let moved = [b[0] + 0.1 * w, b[1] - 0.05 * w, b[2] + 0.1 * w, b[3]];
        let choice = caric_stages::FaceChoice {
            index: (k + 1) % fits.len(),
            bbox: Some(moved),
        };
        assert_eq!(caric_stages::choose_face(&fits, &choice), Some(k));
    }
    let nowhere = caric_stages::FaceChoice {
        index: 0,
        bbox: Some([0.0, 0.0, 20.0, 20.0]),
    };
    assert_eq!(
        caric_stages::choose_face(&fits, &nowhere),
        None,
        "a box over no face names none"
    );
    let by_index = caric_stages::FaceChoice { index: 2, bbox: None };
    assert_eq!(caric_stages::choose_face(&fits, &by_index), Some(2));
    let past = caric_stages::FaceChoice {
        index: fits.len(),
        bbox: None,
    };
    assert_eq!(caric_stages::choose_face(&fits, &past), None);
}
