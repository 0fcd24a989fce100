//! `carictl edit` on the example scripts: each edit changes the face where
//! it draws and leaves the rest where it was; the streamed recording gives
//! the compact one's result; the mesh is written; a wrong photo is refused.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(path)
}

fn carictl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_carictl")).args(args).output().unwrap()
}

fn face(out: &Output) -> Value {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    v["faces"][0].clone()
}

fn fit() -> Value {
    face(&carictl(&[
        "fit",
        repo("tests/fixtures/obama.jpg").to_str().unwrap(),
        "--json",
    ]))
}

/// `carictl edit` on obama.jpg; `extra` may choose the caricInfer method.
fn edit(script: &str, extra: &[&str]) -> Value {
    let photo = repo("tests/fixtures/obama.jpg");
    let script = repo(&format!("tests/scripts/{script}"));
    let mut args = vec![
        "edit",
        photo.to_str().unwrap(),
        "--script",
        script.to_str().unwrap(),
        "--json",
    ];
    args.extend(extra);
    face(&carictl(&args))
}

fn points(face: &Value, key: &str) -> Vec<[f64; 2]> {
    face["curves"][key]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
}

fn width(face: &Value, key: &str) -> f64 {
    let p = points(face, key);
    p.iter().map(|q| q[0]).fold(f64::MIN, f64::max) - p.iter().map(|q| q[0]).fold(f64::MAX, f64::min)
}

fn mean_y(face: &Value, key: &str) -> f64 {
    let p = points(face, key);
    p.iter().map(|q| q[1]).sum::<f64>() / p.len() as f64
}

/// Largest distance a curve's points moved between two faces.
fn moved(a: &Value, b: &Value, key: &str) -> f64 {
    points(a, key)
        .iter()
        .zip(points(b, key))
        .map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt())
        .fold(0.0, f64::max)
}

const UNTOUCHED_PX: f64 = 0.5;

/// Handle deformation alone: what the sketch moves, and nothing else.
const NAIVE: &[&str] = &["--caricinfer", "naive"];

fn landmark(face: &Value, i: usize) -> [f64; 3] {
    let p = &face["landmarks"][i];
    [p[0].as_f64().unwrap(), p[1].as_f64().unwrap(), p[2].as_f64().unwrap()]
}

#[test]
fn with_caricnet_the_enlarged_nose_grows_in_3d_and_far_regions_stay() {
    let (before, after) = (fit(), edit("obama_enlarge_nose.jsonl", &[]));
    // The drawn outline is met, as with naiveDeform...
    assert!(width(&after, "nose") / width(&before, "nose") > 1.2);
    // ...and the network exaggerates the nose in depth too: the tip (4)
    // comes toward the camera relative to the nose's root between the eyes (168).
    let depth = |f: &Value| landmark(f, 168)[2] - landmark(f, 4)[2];
    assert!(
        depth(&after) > depth(&before) + 5.0,
        "nose depth {} → {} px",
        depth(&before),
        depth(&after)
    );
    // Far from the nose the face stays (the silhouette, the eyes' outer corners).
    assert!(
        moved(&before, &after, "silhouette") < 1.0,
        "silhouette moved {}",
        moved(&before, &after, "silhouette")
    );
    for i in [33, 263] {
        let (a, b) = (landmark(&before, i), landmark(&after, i));
        let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        assert!(d < 1.5, "eye corner {i} moved {d} px");
    }
}

#[test]
fn widening_the_jaw_widens_the_silhouette_only() {
    let (before, after) = (fit(), edit("obama_widen_jaw.jsonl", NAIVE));
    // The jaw's width: the silhouette below the mouth's corners (the temples
    // may be the face's widest part).
    let below = landmark(&before, 61)[1].max(landmark(&before, 291)[1]);
    let jaw = |f: &Value| {
        let p: Vec<[f64; 2]> = points(f, "silhouette").into_iter().filter(|q| q[1] > below).collect();
        p.iter().map(|q| q[0]).fold(f64::MIN, f64::max) - p.iter().map(|q| q[0]).fold(f64::MAX, f64::min)
    };
    let ratio = jaw(&after) / jaw(&before);
    assert!(ratio > 1.05, "jaw width ×{ratio}");
    for key in [
        "right_eye",
        "left_eye",
        "nose",
        "lips_outer",
        "right_eyebrow",
        "left_eyebrow",
    ] {
        assert!(
            moved(&before, &after, key) < UNTOUCHED_PX,
            "{key} moved {}",
            moved(&before, &after, key)
        );
    }
    // Landmarks follow the mesh: the jaw angles (58, 288) moved outward.
    let x = |f: &Value, i: usize| f["landmarks"][i][0].as_f64().unwrap();
    assert!(x(&after, 288) - x(&after, 58) > x(&before, 288) - x(&before, 58) + 15.0);
}

#[test]
fn enlarging_the_nose_enlarges_it_only() {
    let (before, after) = (fit(), edit("obama_enlarge_nose.jsonl", NAIVE));
    let ratio = width(&after, "nose") / width(&before, "nose");
    assert!(ratio > 1.2, "nose width ×{ratio}");
    for key in ["right_eye", "left_eye", "silhouette", "right_eyebrow", "left_eyebrow"] {
        assert!(
            moved(&before, &after, key) < UNTOUCHED_PX,
            "{key} moved {}",
            moved(&before, &after, key)
        );
    }
}

#[test]
fn raising_the_brows_raises_them_only() {
    let (before, after) = (fit(), edit("obama_raise_brows.jsonl", NAIVE));
    for key in ["right_eyebrow", "left_eyebrow"] {
        let up = mean_y(&before, key) - mean_y(&after, key);
        assert!((10.0..14.0).contains(&up), "{key} raised {up} px");
    }
    for key in ["right_eye", "left_eye", "nose", "lips_outer", "silhouette"] {
        assert!(
            moved(&before, &after, key) < UNTOUCHED_PX,
            "{key} moved {}",
            moved(&before, &after, key)
        );
    }
}

#[test]
fn the_streamed_recording_gives_the_compact_result_and_writes_the_mesh() {
    let obj = std::env::temp_dir().join(format!("carictl-edit-{}.obj", std::process::id()));
    let streamed = edit("obama_streamed_nose.jsonl", &["--mesh", obj.to_str().unwrap()]);
    let compact = edit("obama_enlarge_nose.jsonl", &[]);
    // (Both with caricNet, the default: it reads the sketch of the view the
    // session ends in, the same front sketch in both.)
    for key in ["nose", "silhouette", "lips_outer"] {
        assert!(
            moved(&streamed, &compact, key) < 0.05,
            "{key} differs by {}",
            moved(&streamed, &compact, key)
        );
    }
    let text = std::fs::read_to_string(&obj).unwrap();
    let count = |prefix: &str| text.lines().filter(|l| l.starts_with(prefix)).count();
    assert_eq!(count("v "), 6990 + 144);
    assert_eq!(count("vt "), 6990 + 144);
    assert_eq!(count("f "), 13632 + 288);
    // The first 468 vertices are the exaggerated landmarks, in OBJ's y-up frame.
    let v0: Vec<f64> = text.lines().find(|l| l.starts_with("v ")).unwrap()[2..]
        .split(' ')
        .map(|x| x.parse().unwrap())
        .collect();
    let lm0 = &streamed["landmarks"][0];
    assert!((v0[0] - lm0[0].as_f64().unwrap()).abs() < 0.01 && (v0[1] + lm0[1].as_f64().unwrap()).abs() < 0.01);
}

#[test]
fn a_script_on_another_photo_is_refused() {
    let out = carictl(&[
        "edit",
        repo("tests/fixtures/biden.jpg").to_str().unwrap(),
        "--script",
        repo("tests/scripts/obama_raise_brows.jsonl").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("is not the photo"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_missing_or_wrong_caricnet_model_is_named_before_any_work() {
    let photo = repo("tests/fixtures/obama.jpg");
    let script = repo("tests/scripts/obama_raise_brows.jsonl");
    let wrong = repo("models/face_landmark.onnx");
    for (model, expect) in [
        ("no/such/caricnet.onnx", "cannot read"),
        (wrong.to_str().unwrap(), "has 1 inputs, expected 5"),
    ] {
        let out = carictl(&[
            "edit",
            photo.to_str().unwrap(),
            "--script",
            script.to_str().unwrap(),
            "--caricinfer",
            "caricnet",
            "--caricnet",
            model,
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(err.contains(model) && err.contains(expect), "{err}");
    }
}

/// The nose script as version 2 with `more` records after it, in a
/// temporary file named after `name` (the photo by its absolute path).
fn nose_script_with(name: &str, more: &[&str]) -> PathBuf {
    let text = std::fs::read_to_string(repo("tests/scripts/obama_enlarge_nose.jsonl")).unwrap();
    let photo = serde_json::to_string(&repo("tests/fixtures/obama.jpg").canonicalize().unwrap()).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    lines[0] = caric_session::HEADER_LINE.into();
    lines[1] = lines[1].replace("\"../fixtures/obama.jpg\"", &photo);
    lines.extend(more.iter().map(|s| s.to_string()));
    let path = std::env::temp_dir().join(format!("carictl-edit-{}-{name}.jsonl", std::process::id()));
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    path
}

#[test]
fn the_script_s_mouth_refines_the_synthesis_and_an_unknown_one_is_named() {
    let photo = repo("tests/fixtures/obama.jpg");
    let run = |script: &Path, out: &Path| {
        carictl(&[
            "edit",
            photo.to_str().unwrap(),
            "--script",
            script.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let out = |name: &str| std::env::temp_dir().join(format!("carictl-edit-{}-{name}.png", std::process::id()));
    let unknown = run(
        &nose_script_with("nosuch", &[r#"{"mouth":{"template":"nosuch"}}"#]),
        &out("nosuch"),
    );
    let err = String::from_utf8_lossy(&unknown.stderr);
    assert_eq!(unknown.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no mouth template \"nosuch\"") && err.contains("obama"),
        "{err}"
    );

    let plain = run(&nose_script_with("plain", &[]), &out("plain"));
    assert!(plain.status.success(), "{}", String::from_utf8_lossy(&plain.stderr));
    // Chosen, then taken back, then chosen again: the last one counts.
    let mouth = [
        r#"{"mouth":{"template":"astronaut"}}"#,
        r#"{"mouth":{"template":null}}"#,
        r#"{"mouth":{"template":"obama"}}"#,
    ];
    let refined = run(&nose_script_with("mouth", &mouth), &out("mouth"));
    assert!(refined.status.success(), "{}", String::from_utf8_lossy(&refined.stderr));
    let flagged = carictl(&[
        "edit",
        photo.to_str().unwrap(),
        "--script",
        nose_script_with("flag", &[]).to_str().unwrap(),
        "--out",
        out("flag").to_str().unwrap(),
        "--mouth",
        "obama",
    ]);
    assert!(flagged.status.success(), "{}", String::from_utf8_lossy(&flagged.stderr));
    let (a, b, c) = (
        image::open(out("plain")).unwrap().to_rgb8(),
        image::open(out("mouth")).unwrap().to_rgb8(),
        image::open(out("flag")).unwrap().to_rgb8(),
    );
    // The mouth (closed here: a narrow opening) changed, and nothing else.
    let lips = points(&edit("obama_enlarge_nose.jsonl", &[]), "lips_outer");
    let (lo, hi) = lips.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| {
        ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])])
    });
    let changed: Vec<(u32, u32)> = a
        .enumerate_pixels()
        .filter(|&(x, y, p)| p.0.iter().zip(b.get_pixel(x, y).0).any(|(u, v)| u.abs_diff(v) > 8))
        .map(|(x, y, _)| (x, y))
        .collect();
    assert!(
        changed.len() > 20,
        "the script's mouth changed {} pixels",
        changed.len()
    );
    let near = |v: u32, lo: f64, hi: f64| (lo - 4.0..=hi + 4.0).contains(&f64::from(v));
    assert!(
        changed
            .iter()
            .all(|&(x, y)| near(x, lo[0], hi[0]) && near(y, lo[1], hi[1])),
        "only inside the lips {lo:?}..{hi:?}"
    );
    assert!(b == c, "the script's last mouth is the one --mouth gives");
}

/// `--json` gives M_c's expression (MediaPipe's names) and neutral face, read
/// as `carictl fit` reads the photo's: a nose edit on the smiling face keeps
/// the smile within 0.1 of the photo's (the issue's measure), and M⁰ of the
/// caricature takes the smile off.
#[test]
fn edit_json_gives_the_caricature_s_expression_and_neutral_face() {
    let (photo, caricature) = (fit(), edit("obama_enlarge_nose.jsonl", &[]));
    let (e0, e1) = (
        photo["expression"].as_object().unwrap(),
        caricature["expression"].as_object().unwrap(),
    );
    assert_eq!(e1.len(), 51);
    for name in ["mouthSmileLeft", "mouthSmileRight", "jawOpen"] {
        let (a, b) = (e0[name].as_f64().unwrap(), e1[name].as_f64().unwrap());
        assert!((a - b).abs() <= 0.1, "{name}: photo {a}, caricature {b}");
    }
    let (lm, m0) = (
        caricature["landmarks"].as_array().unwrap(),
        caricature["neutral"].as_array().unwrap(),
    );
    assert_eq!(m0.len(), 468);
    let y = |p: &Value| p[1].as_f64().unwrap();
    assert!(
        y(&m0[61]) > y(&lm[61]) + 3.0 && y(&m0[291]) > y(&lm[291]) + 3.0,
        "the caricature's smile comes off in M⁰"
    );
}
