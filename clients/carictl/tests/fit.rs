//! `carictl fit` as a user runs it: JSON shape, overlay, and every kind of
//! bad input answered with a clear message and an exit code, never a panic.

use std::path::PathBuf;
use std::process::{Command, Output};

use caric_testkit::fixtures::fixture;
use serde_json::Value;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("carictl-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn carictl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_carictl")).args(args).output().unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn json_has_the_documented_shape() {
    let out = carictl(&["fit", fixture("obama.jpg").to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["image"]["width"], 910);
    assert_eq!(v["image"]["height"], 1137);
    let faces = v["faces"].as_array().unwrap();
    assert_eq!(faces.len(), 1);
    let f = &faces[0];
    let score = f["score"].as_f64().unwrap();
    assert!((0.9..=1.0).contains(&score));
    let b: Vec<f64> = f["box"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(b.len() == 4 && b[0] < b[2] && b[1] < b[3]);
    let lm = f["landmarks"].as_array().unwrap();
    assert_eq!(lm.len(), 468);
    assert!(lm.iter().all(|p| p.as_array().unwrap().len() == 3));
    // The photo's expression by MediaPipe's names: the smile MediaPipe reads
    // (0.95, 0.93 in tests/fixtures/mediapipe_ref.json), the mouth closed.
    let e = f["expression"].as_object().unwrap();
    assert_eq!(e.len(), 51);
    let w = |n: &str| e[n].as_f64().unwrap();
    assert!(
        w("mouthSmileLeft") > 0.8 && w("mouthSmileRight") > 0.8 && w("jawOpen") < 0.3,
        "{e:?}"
    );
    assert!(e.values().all(|v| (0.0..=1.0).contains(&v.as_f64().unwrap())));
    // M⁰, the smile taken off: the mouth corners lower, the nose where it was.
    let m0 = f["neutral"].as_array().unwrap();
    assert_eq!(m0.len(), 468);
    let y = |p: &Value| p[1].as_f64().unwrap();
    assert!(y(&m0[61]) > y(&lm[61]) + 3.0 && y(&m0[291]) > y(&lm[291]) + 3.0);
    assert_eq!(m0[1], lm[1]);
    // Nose tip (vertex 1) nearer the camera than the face's outline (234, 454).
    let z = |i: usize| lm[i][2].as_f64().unwrap();
    assert!(z(1) < z(234) && z(1) < z(454));
    for key in [
        "silhouette",
        "right_eye",
        "left_eye",
        "right_eyebrow",
        "left_eyebrow",
        "nose",
        "lips_outer",
        "lips_inner",
    ] {
        let c = f["curves"][key].as_array().unwrap_or_else(|| panic!("no curve {key}"));
        assert!(c.len() >= 40, "{key} has {} points", c.len());
        for p in c {
            let (x, y) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
            assert!(
                x > b[0] - 50.0 && x < b[2] + 50.0 && y > b[1] - 80.0 && y < b[3] + 50.0,
                "{key}: ({x}, {y})"
            );
        }
    }
    // The subject's left eye is on the image's right.
    let mean_x = |key: &str| {
        let c = f["curves"][key].as_array().unwrap();
        c.iter().map(|p| p[0].as_f64().unwrap()).sum::<f64>() / c.len() as f64
    };
    assert!(mean_x("left_eye") > mean_x("right_eye"));
    // Side view: the profile runs from forehead down to chin, nose in front (−u).
    let profile = f["side"]["profile"].as_array().unwrap();
    assert!(profile.len() > 50);
    let (top, bottom) = (
        profile[0][1].as_f64().unwrap(),
        profile[profile.len() - 1][1].as_f64().unwrap(),
    );
    assert!(top < bottom);
    let us: Vec<f64> = profile.iter().map(|p| p[0].as_f64().unwrap()).collect();
    let nose_u = us.iter().copied().fold(f64::MAX, f64::min);
    assert!(
        nose_u < us[0] && nose_u < us[us.len() - 1],
        "the nose sticks out of the profile"
    );
    assert!(f["side"]["left_eye"].is_array() && f["side"]["right_eye"].is_null());
}

#[test]
fn overlay_draws_the_curves_on_a_copy_of_the_photo() {
    let out_png = scratch("overlay.png");
    let out = carictl(&[
        "fit",
        fixture("astronaut.png").to_str().unwrap(),
        "--overlay",
        out_png.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("1 face(s)"));
    let drawn = image::open(&out_png).unwrap().into_rgb8();
    let photo = image::open(fixture("astronaut.png")).unwrap().into_rgb8();
    assert_eq!(drawn.dimensions(), photo.dimensions());
    let changed = drawn.pixels().zip(photo.pixels()).filter(|(a, b)| a != b).count();
    assert!(changed > 2000, "{changed} pixels drawn");
    // Far from the face (the bottom-right corner) nothing is drawn.
    for y in 450..512 {
        for x in 450..512 {
            assert_eq!(drawn.get_pixel(x, y), photo.get_pixel(x, y));
        }
    }
}

#[test]
fn a_photo_without_a_face_exits_with_code_two() {
    let path = scratch("grey.png");
    image::RgbImage::from_pixel(300, 200, image::Rgb([120, 130, 140]))
        .save(&path)
        .unwrap();
    let out = carictl(&["fit", path.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("no face found"));
}

#[test]
fn bad_photos_are_refused_clearly() {
    let obama = std::fs::read(fixture("obama.jpg")).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.jpg", Vec::new(), "empty"),
        ("text.jpg", b"this is not an image at all".to_vec(), "not an image"),
        ("truncated.jpg", obama[..obama.len() / 3].to_vec(), "cannot decode"),
    ];
    for (name, bytes, reason) in cases {
        let path = scratch(name);
        std::fs::write(&path, bytes).unwrap();
        let out = carictl(&["fit", path.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(1), "{name}: {}", stderr(&out));
        assert!(stderr(&out).contains(reason), "{name}: {}", stderr(&out));
        assert!(!stderr(&out).contains("panicked"));
    }
    let tiny = scratch("tiny.png");
    image::RgbImage::new(1, 1).save(&tiny).unwrap();
    let out = carictl(&["fit", tiny.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("1×1"), "{}", stderr(&out));

    let out = carictl(&["fit", fixture("obama.jpg").to_str().unwrap(), "--max-pixels", "1000000"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("over the limit of 1000000 pixels"),
        "{}",
        stderr(&out)
    );

    let out = carictl(&["fit", "no/such/photo.jpg"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("cannot read"), "{}", stderr(&out));
}

#[test]
fn a_missing_onnx_runtime_is_named_not_a_crash() {
    let out = Command::new(env!("CARGO_BIN_EXE_carictl"))
        .args(["fit", fixture("obama.jpg").to_str().unwrap()])
        .env("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = stderr(&out);
    assert!(
        err.contains("ONNX Runtime library not found at /nonexistent/libonnxruntime.so"),
        "{err}"
    );
    assert!(err.contains("models/install-onnxruntime.sh"));
}
