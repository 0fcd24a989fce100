//! `carictl replay` against a caricd serving in this process: the curves and
//! the caricature mesh it writes are the offline session's, the picture is
//! the photo's size, and a refused event is printed and fails the run.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use caric_stages::session::Session;
use caric_stages::sketch::View;
use caric_testkit::client::{offline_session, photo_bytes, tests_dir};
use serde_json::Value;

/// One caricd for every test here, on a free port, journalling into a
/// directory of its own.
fn daemon() -> SocketAddr {
    static ADDR: OnceLock<SocketAddr> = OnceLock::new();
    *ADDR.get_or_init(|| {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()
                .unwrap();
            rt.block_on(async {
                let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
                tx.send(listener.local_addr().unwrap()).unwrap();
                let config = caricd::Config {
                    journal: scratch("journal"),
                    ..Default::default()
                };
                caricd::serve(listener, config).await.unwrap();
            });
        });
        rx.recv().unwrap()
    })
}

/// A fresh directory under the target dir's tmp.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("carictl-replay-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn replay(script: &Path, out: &Path, more: &[&str]) -> Output {
    let output = Command::new(env!("CARGO_BIN_EXE_carictl"))
        .args(["replay", "--fast", "--addr", &format!("http://{}", daemon())])
        .arg(script)
        .arg("--out")
        .arg(out)
        .args(more)
        .output()
        .unwrap();
    eprintln!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// The largest distance between `written`'s points (curves.json's
/// `[[x, y], ...]`) and `expected`'s.
fn max_distance(written: &Value, expected: &[[f32; 2]]) -> f64 {
    let points = written.as_array().unwrap();
    assert_eq!(points.len(), expected.len());
    points
        .iter()
        .zip(expected)
        .map(|(p, q)| (p[0].as_f64().unwrap() - f64::from(q[0])).hypot(p[1].as_f64().unwrap() - f64::from(q[1])))
        .fold(0.0, f64::max)
}

/// Applies the script's events to `offline` and checks that `out`'s
/// curves.json holds its curves, every one of both views; the JSON.
fn assert_offline_curves(out: &Path, offline: &mut Session, script: &Path) -> Value {
    assert!(offline.replay(&caric_session::read(script).unwrap()).refused.is_empty());
    let written: Value = serde_json::from_str(&std::fs::read_to_string(out.join("curves.json")).unwrap()).unwrap();
    for (view, key) in [(View::Front, "front"), (View::Side, "side")] {
        let expected = offline.curves(view);
        let curves = written[key].as_array().unwrap();
        assert_eq!(curves.len(), expected.curves.len(), "{key}");
        for (name, curve) in &expected.curves {
            let c = curves
                .iter()
                .find(|c| c["name"] == *name)
                .unwrap_or_else(|| panic!("{key} has no {name}"));
            assert_eq!(c["closed"], curve.closed, "{key} {name}");
            let d = max_distance(&c["points"], &curve.points);
            assert!(d < 1e-3, "{key} {name} is {d} px from the offline session's");
        }
    }
    written
}

/// `dir/name`: a script on the test photo (by its absolute path) with
/// these event lines.
fn script_with(dir: &Path, name: &str, events: &[&str]) -> PathBuf {
    let photo = tests_dir().join("fixtures/obama.jpg");
    let mut text = format!(
        "{}\n{{\"photo\":{{\"path\":{},\"sha256\":\"{}\"}}}}\n",
        caric_session::HEADER_LINE,
        serde_json::to_string(&photo.canonicalize().unwrap()).unwrap(),
        caric_session::sha256_hex(&photo_bytes())
    );
    for line in events {
        text += line;
        text += "\n";
    }
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn replaying_the_nose_script_writes_the_offline_session_s_curves_and_mesh() {
    let script_path = tests_dir().join("scripts/obama_enlarge_nose.jsonl");
    let out = scratch("nose");
    let output = replay(&script_path, &out, &["--synthesize", "--mesh"]);
    assert_eq!(output.status.code(), Some(0));
    let stdout = String::from_utf8(output.stdout).unwrap();
    assert!(stdout.contains("answered 2: 0 refused"), "{stdout}");
    assert!(stdout.lines().any(|l| l.starts_with("synthesis total")), "{stdout}");

    let mut offline = offline_session(&photo_bytes());
    let before = offline.curves(View::Front).get("nose").unwrap().points.clone();
    let written = assert_offline_curves(&out, &mut offline, &script_path);
    // The script moved the nose: equal curves are not two unedited faces.
    let nose = &written["front"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "nose")
        .unwrap()["points"];
    assert!(max_distance(nose, &before) > 2.0);

    let picture = image::open(out.join("caricature.png")).unwrap();
    let photo = image::load_from_memory(&photo_bytes()).unwrap();
    assert_eq!((picture.width(), picture.height()), (photo.width(), photo.height()));
    // OBJ is y up, z toward the viewer: (x, -y, -z) of M_c's photo pixels.
    let obj = std::fs::read_to_string(out.join("caricature.obj")).unwrap();
    let vertices: Vec<[f32; 3]> = obj
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            let v: Vec<f32> = l.split(' ').map(|x| x.parse().unwrap()).collect();
            [v[0], -v[1], -v[2]]
        })
        .collect();
    let mc = offline.mesh();
    assert_eq!(vertices.len(), mc.len());
    let d = vertices
        .iter()
        .zip(mc)
        .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f32::max))
        .fold(0.0, f32::max);
    assert!(d < 1e-3, "the mesh is {d} px from the offline session's M_c");
}

#[test]
fn a_refused_event_is_printed_and_fails_the_run() {
    let dir = scratch("refused");
    // Nothing to undo on a fresh session; the redo after it is refused too.
    let script = script_with(&dir, "undo.jsonl", &["{\"undo\":{}}", "{\"redo\":{}}"]);
    let output = replay(&script, &dir.join("out"), &[]);
    assert_eq!(output.status.code(), Some(3));
    let stdout = String::from_utf8(output.stdout).unwrap();
    let refused: Vec<&str> = stdout
        .lines()
        .filter(|l| l.contains(" refused REFUSAL_CODE_"))
        .collect();
    assert_eq!(refused.len(), 2, "{stdout}");
    assert!(
        refused[0].trim_start().starts_with("1 undo") && refused[0].contains("NOTHING_TO_UNDO"),
        "{stdout}"
    );
    assert!(
        refused[1].trim_start().starts_with("2 redo") && refused[1].contains("NOTHING_TO_REDO"),
        "{stdout}"
    );
    assert!(stdout.contains("2 refused"), "{stdout}");
    assert!(String::from_utf8_lossy(&output.stderr).contains("2 event(s) refused"));
}

#[test]
fn a_flood_of_undo_and_redo_loses_nothing_and_ends_on_the_newest_curves() {
    // Sent at once, most of these wait behind each other: the daemon may
    // answer them superseded, but answers every one, and the last answer
    // carries the curves of the whole sequence.
    let dir = scratch("flood");
    let nose = std::fs::read_to_string(tests_dir().join("scripts/obama_enlarge_nose.jsonl")).unwrap();
    let strokes: Vec<&str> = nose.lines().filter(|l| l.starts_with("{\"stroke\"")).collect();
    assert_eq!(strokes.len(), 2);
    let flood = ["{\"undo\":{}}", "{\"redo\":{}}"].repeat(10);
    let script = script_with(&dir, "flood.jsonl", &[strokes, flood].concat());
    let output = replay(&script, &dir.join("out"), &[]);
    assert_eq!(output.status.code(), Some(0));
    let stdout = String::from_utf8(output.stdout).unwrap();
    assert!(stdout.contains("answered 22: 0 refused"), "{stdout}");
    let applied = stdout.lines().filter(|l| l.contains(" applied")).count();
    assert_eq!(applied, 22, "{stdout}");
    assert_offline_curves(&dir.join("out"), &mut offline_session(&photo_bytes()), &script);
}
