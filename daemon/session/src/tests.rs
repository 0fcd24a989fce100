//! The format's rules, each through a script that breaks it, and the
//! example scripts of `tests/scripts`.

use std::path::{Path, PathBuf};

use crate::*;

const ZEROS: &str = "0000000000000000000000000000000000000000000000000000000000000000";
const OBAMA_SHA256: &str = "0930e3aa8cae5920329c0c8cbc6a2ab70f47b0e67b432875beaa95cbf7e741f6";

fn scripts_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/scripts")
}

fn example(name: &str) -> SessionScript {
    read(&scripts_dir().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Header and photo lines (lines 1 and 2), then `rest`.
fn script(rest: &str) -> String {
    format!("{HEADER_LINE}\n{{\"photo\":{{\"path\":\"p.jpg\",\"sha256\":\"{ZEROS}\"}}}}\n{rest}")
}

fn parse_str(text: &str) -> Result<SessionScript, ScriptError> {
    parse(text, Path::new("/base"))
}

#[track_caller]
fn fails(text: &str, line: usize, fragment: &str) -> ScriptError {
    let e = parse_str(text).expect_err("should be refused");
    let message = e.to_string();
    assert_eq!(e.line(), Some(line), "{message}");
    assert!(message.starts_with(&format!("line {line}: ")), "{message}");
    assert!(message.contains(fragment), "{message:?} should contain {fragment:?}");
    e
}

fn strokes(s: &SessionScript) -> Vec<&RecordedStroke> {
    s.events
        .iter()
        .filter_map(|e| match e {
            Event::Stroke(s) => Some(s),
            _ => None,
        })
        .collect()
}

fn check_compact_times(s: &RecordedStroke, start: f64) {
    assert_eq!(s.t_begin, start);
    for (i, sample) in s.samples.iter().enumerate() {
        assert_eq!(sample.t_ms, start + 10.0 * i as f64);
    }
    assert_eq!(s.t_end, s.samples.last().unwrap().t_ms);
}

// --- the example scripts -------------------------------------------------

#[test]
fn example_scripts_read_and_match_the_photo() {
    for name in [
        "obama_widen_jaw.jsonl",
        "obama_enlarge_nose.jsonl",
        "obama_raise_brows.jsonl",
        "obama_streamed_nose.jsonl",
    ] {
        let s = example(name);
        assert_eq!(s.photo.written, "../fixtures/obama.jpg", "{name}");
        assert_eq!(s.photo.sha256, OBAMA_SHA256, "{name}");
        assert_eq!(s.photo.line, 2, "{name}");
        assert!(
            s.photo.path.ends_with("tests/scripts/../fixtures/obama.jpg"),
            "{name}: {:?}",
            s.photo.path
        );
        assert_eq!(sha256_hex(&s.photo.load().unwrap()), OBAMA_SHA256);
        assert_eq!(s.face, 0, "{name}");
        assert_eq!(s.events.len(), s.event_lines.len());
        for st in strokes(&s) {
            assert!(!st.samples.is_empty());
            assert_eq!(st.view, View::Front);
            // in the 910×1137 photo, on the face
            for p in &st.samples {
                assert!(
                    (350.0..650.0).contains(&p.x) && (100.0..450.0).contains(&p.y),
                    "{name}: {p:?}"
                );
                assert!((0.0..=1.0).contains(&p.pressure));
            }
        }
    }
}

#[test]
fn widen_jaw_is_erase_draw_per_side_in_compact_time() {
    let s = example("obama_widen_jaw.jsonl");
    let st = strokes(&s);
    assert_eq!(s.events.len(), 4);
    assert_eq!(
        st.iter().map(|s| s.tool).collect::<Vec<_>>(),
        [Tool::Erase, Tool::Draw, Tool::Erase, Tool::Draw]
    );
    assert_eq!(s.event_lines, [4, 5, 6, 7]);
    // compact times: 10 ms after the previous event, 10 ms a point
    let mut clock = 0.0;
    for stroke in &st {
        check_compact_times(stroke, clock + 10.0);
        assert!(stroke.samples.iter().all(|p| p.pressure == 1.0));
        clock = stroke.t_end;
    }
    // first side on the image's right, second on its left; the draws
    // reach further out than the erased jaw line
    let max_x = |s: &RecordedStroke| s.samples.iter().map(|p| p.x).fold(f32::MIN, f32::max);
    let min_x = |s: &RecordedStroke| s.samples.iter().map(|p| p.x).fold(f32::MAX, f32::min);
    assert!(min_x(st[0]) > 500.0 && max_x(st[2]) < 500.0);
    assert!(max_x(st[1]) > max_x(st[0]) + 5.0);
    assert!(min_x(st[3]) < min_x(st[2]) - 5.0);
}

#[test]
fn raise_brows_draws_are_higher_and_closed() {
    let s = example("obama_raise_brows.jsonl");
    let st = strokes(&s);
    assert_eq!(
        st.iter().map(|s| s.tool).collect::<Vec<_>>(),
        [Tool::Erase, Tool::Draw, Tool::Erase, Tool::Draw]
    );
    for pair in st.chunks(2) {
        let mean_y = |s: &RecordedStroke| s.samples.iter().map(|p| p.y).sum::<f32>() / s.samples.len() as f32;
        let dy = mean_y(pair[0]) - mean_y(pair[1]);
        assert!((8.0..16.0).contains(&dy), "raised by {dy}");
        let (a, b) = (pair[1].samples[0], *pair[1].samples.last().unwrap());
        assert!((a.x - b.x).hypot(a.y - b.y) < 1.0);
    }
}

#[test]
fn streamed_nose_is_the_compact_nose_streamed() {
    let compact = example("obama_enlarge_nose.jsonl");
    let streamed = example("obama_streamed_nose.jsonl");
    let c = strokes(&compact);
    let s = strokes(&streamed);
    assert_eq!(c.len(), 2);
    assert_eq!(s.len(), 2);
    for (c, s) in c.iter().zip(&s) {
        assert_eq!(c.tool, s.tool);
        assert_eq!(c.view, s.view);
        let xy = |st: &RecordedStroke| st.samples.iter().map(|p| (p.x, p.y)).collect::<Vec<_>>();
        assert_eq!(xy(c), xy(s));
    }
    // streamed: tablet times and pressures, a view switch there and back,
    // an undo and a redo after the draw
    let kinds: Vec<String> = streamed
        .events
        .iter()
        .map(|e| match e {
            Event::Stroke(s) => format!("{:?}", s.tool),
            Event::View { view, .. } => format!("{view:?}"),
            Event::Undo { .. } => "Undo".into(),
            Event::Redo { .. } => "Redo".into(),
            other => panic!("a version 1 script has no {other:?}"),
        })
        .collect();
    assert_eq!(kinds, ["Erase", "Side", "Front", "Draw", "Undo", "Redo"]);
    let erase = s[0];
    assert_eq!(erase.t_begin, 1500.0);
    assert!(erase.samples.windows(2).all(|w| w[1].t_ms - w[0].t_ms == 8.0));
    assert!(erase.t_end > erase.samples.last().unwrap().t_ms);
    assert!(erase.samples.iter().any(|p| p.pressure < 0.5) && erase.samples.iter().any(|p| p.pressure > 0.7));
    let times: Vec<f64> = streamed.events.iter().map(Event::t).collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "{times:?}");
    assert_eq!(streamed.event_lines[0], 4);
}

#[test]
fn example_lines_round_trip_byte_for_byte() {
    for name in [
        "obama_widen_jaw.jsonl",
        "obama_enlarge_nose.jsonl",
        "obama_raise_brows.jsonl",
        "obama_streamed_nose.jsonl",
    ] {
        let text = std::fs::read_to_string(scripts_dir().join(name)).unwrap();
        for (i, line) in text.lines().enumerate() {
            let record = Record::parse(line, i + 1).unwrap();
            assert_eq!(record.to_line(), line, "{name} line {}", i + 1);
        }
    }
}

#[test]
fn written_scripts_read_back_to_the_same_events() {
    for name in [
        "obama_widen_jaw.jsonl",
        "obama_enlarge_nose.jsonl",
        "obama_raise_brows.jsonl",
        "obama_streamed_nose.jsonl",
    ] {
        let original = example(name);
        let text = original.to_jsonl();
        let again = parse(&text, &scripts_dir()).unwrap();
        assert_eq!(again.photo, original.photo, "{name}");
        assert_eq!(again.face, original.face, "{name}");
        assert_eq!(again.events, original.events, "{name}");
        // and writing is stable
        assert_eq!(again.to_jsonl(), text, "{name}");
    }
    // optional times, compact strokes and pressure defaults round-trip too
    let s = parse_str(&script(concat!(
        "{\"face\":2}\n",
        "{\"undo\":{}}\n",
        "{\"stroke\":{\"tool\":\"draw\",\"view\":\"front\",\"points\":[[1,2],[3.5,4,0.25]]}}\n",
        "{\"view\":\"side\"}\n",
        "{\"stroke\":{\"tool\":\"erase\",\"view\":\"side\",\"t\":100,\"points\":[[5,6]]}}\n",
        "{\"redo\":{}}\n",
    )))
    .unwrap();
    let again = parse_str(&s.to_jsonl()).unwrap();
    assert_eq!(again.events, s.events);
    assert_eq!(again.face, 2);
    assert_eq!(again.face_box, None);
}

#[test]
fn a_face_box_is_read_written_and_only_in_version_2() {
    let s = parse_str(&script(
        "{\"face\":1}\n{\"face_box\":[10,20.5,110,140]}\n{\"undo\":{}}\n",
    ))
    .unwrap();
    assert_eq!((s.face, s.face_box), (1, Some([10.0, 20.5, 110.0, 140.0])));
    let again = parse_str(&s.to_jsonl()).unwrap();
    assert_eq!(again, s);
    assert!(s.to_jsonl().starts_with(HEADER_LINE));
    // Version-1 scripts still read, without the new record.
    let v1 = "{\"caricshop\":\"session\",\"version\":1}\n";
    let photo = format!("{{\"photo\":{{\"path\":\"p.jpg\",\"sha256\":\"{ZEROS}\"}}}}\n");
    assert_eq!(parse_str(&format!("{v1}{photo}{{\"face\":1}}\n")).unwrap().face, 1);
    fails(
        &format!("{v1}{photo}{{\"face_box\":[0,0,1,1]}}\n"),
        3,
        "face_box is a version-2 record",
    );
    fails(
        &script("{\"face_box\":[0,0,0,1]}\n"),
        3,
        "not [x_min, y_min, x_max, y_max]",
    );
    fails(&script("{\"face_box\":[0,0,1]}\n"), 3, "face_box");
    fails(
        &script("{\"face_box\":[0,0,1,1]}\n{\"face_box\":[0,0,1,1]}\n"),
        4,
        "a second face_box line (the first is line 3)",
    );
    fails(
        &script("{\"undo\":{}}\n{\"face_box\":[0,0,1,1]}\n"),
        4,
        "face_box must come before the first event (line 3)",
    );
}

#[test]
fn mouths_ears_and_exaggerations_are_read_written_and_only_in_version_2() {
    let ear = "{\"ear\":{\"outlines\":{\"traced\":[[1,2],[3,4]],\"redrawn\":[[1,2.5],[3,4.5]]},\"t\":7}}";
    let text = script(&format!(
        "{{\"undo\":{{\"t\":5}}}}\n{{\"mouth\":{{\"template\":\"obama\"}}}}\n{ear}\n{{\"exaggerate\":{{}}}}\n{{\"mouth\":{{\"template\":null}}}}\n{{\"ear\":{{\"outlines\":null}}}}\n"
    ));
    let s = parse_str(&text).unwrap();
    let outlines = EarOutlines {
        traced: vec![[1.0, 2.0], [3.0, 4.0]],
        redrawn: vec![[1.0, 2.5], [3.0, 4.5]],
    };
    assert_eq!(
        s.events,
        [
            Event::Undo { t: 5.0 },
            Event::Mouth {
                t: 5.0,
                template: Some("obama".into())
            },
            Event::Ear {
                t: 7.0,
                outlines: Some(outlines)
            },
            Event::Exaggerate { t: 7.0 },
            Event::Mouth { t: 7.0, template: None },
            Event::Ear { t: 7.0, outlines: None },
        ]
    );
    assert_eq!(parse_str(&s.to_jsonl()).unwrap().events, s.events);

    let v1 = format!(
        "{{\"caricshop\":\"session\",\"version\":1}}\n{{\"photo\":{{\"path\":\"p.jpg\",\"sha256\":\"{ZEROS}\"}}}}\n"
    );
    for record in ["{\"mouth\":{\"template\":null}}", ear, "{\"exaggerate\":{}}"] {
        let kind = record[2..].split('"').next().unwrap();
        fails(
            &format!("{v1}{record}\n"),
            3,
            &format!("{kind} is a version-2 record; this script's header says version 1"),
        );
        let inside = script(&format!(
            "{{\"stroke_begin\":{{\"t\":1,\"tool\":\"draw\",\"view\":\"front\"}}}}\n{record}\n"
        ));
        fails(&inside, 4, &format!("{kind} inside the stroke begun on line 3"));
    }
    fails(&script("{\"mouth\":{}}\n"), 3, "missing field `template`");
    fails(&script("{\"mouth\":{\"template\":3}}\n"), 3, "mouth");
    fails(&script("{\"ear\":{}}\n"), 3, "missing field `outlines`");
    fails(&script("{\"ear\":{\"outlines\":{\"traced\":[[1,2]]}}}\n"), 3, "redrawn");
    fails(
        &script("{\"ear\":{\"outlines\":{\"traced\":[[1,2]],\"redrawn\":[[1e39,2]]}}}\n"),
        3,
        "ear: redrawn point 0",
    );
    fails(
        &script("{\"ear\":{\"outlines\":null,\"side\":\"left\"}}\n"),
        3,
        "unknown field `side`",
    );
    fails(
        &script("{\"undo\":{\"t\":9}}\n{\"exaggerate\":{\"t\":8}}\n"),
        4,
        "time 8 ms is earlier than 9 ms",
    );
}

#[test]
fn the_caricature_is_brought_up_to_date_at_the_marks_or_after_every_sketch_edit() {
    let stroke = "{\"stroke\":{\"tool\":\"erase\",\"view\":\"front\",\"points\":[[1,2]]}}";
    let edits =
        format!("{stroke}\n{{\"view\":\"side\"}}\n{{\"mouth\":{{\"template\":\"obama\"}}}}\n{{\"undo\":{{}}}}\n");
    let after = |s: &SessionScript| s.steps().map(|(line, _, up)| (line, up)).collect::<Vec<_>>();
    // Unmarked: after each stroke, view, undo and redo, not after a mouth.
    let unmarked = parse_str(&script(&edits)).unwrap();
    assert!(!unmarked.marks_exaggerations());
    assert_eq!(after(&unmarked), [(3, true), (4, true), (5, false), (6, true)]);
    // Marked (a journal's batches): only at the marks.
    let marked = parse_str(&script(&format!("{edits}{{\"exaggerate\":{{}}}}\n{{\"redo\":{{}}}}\n"))).unwrap();
    assert!(marked.marks_exaggerations());
    assert_eq!(
        after(&marked),
        [(3, false), (4, false), (5, false), (6, false), (7, true), (8, false)]
    );
}

// --- what the format means -----------------------------------------------

#[test]
fn implicit_times_follow_the_clock() {
    let s = parse_str(&script(concat!(
        "{\"view\":\"front\"}\n",
        "{\"stroke\":{\"tool\":\"draw\",\"view\":\"front\",\"points\":[[1,2],[3,4,0.5],[5,6]]}}\n",
        "{\"undo\":{}}\n",
        "{\"redo\":{\"t\":35}}\n",
        "{\"stroke\":{\"tool\":\"draw\",\"view\":\"front\",\"t\":40,\"points\":[[1,2],[3,4]]}}\n",
        "{\"view\":\"side\",\"t\":55.5}\n",
        "{\"view\":\"front\"}\n",
    )))
    .unwrap();
    assert_eq!(s.face, 0, "face defaults to 0");
    assert_eq!(
        s.events[0],
        Event::View {
            t: 0.0,
            view: View::Front
        }
    );
    let Event::Stroke(a) = &s.events[1] else { panic!() };
    check_compact_times(a, 10.0);
    assert_eq!(
        a.samples.iter().map(|p| p.pressure).collect::<Vec<_>>(),
        [1.0, 0.5, 1.0]
    );
    assert_eq!(s.events[2], Event::Undo { t: 30.0 });
    assert_eq!(s.events[3], Event::Redo { t: 35.0 });
    let Event::Stroke(b) = &s.events[4] else { panic!() };
    check_compact_times(b, 40.0);
    assert_eq!(
        s.events[5],
        Event::View {
            t: 55.5,
            view: View::Side
        }
    );
    assert_eq!(
        s.events[6],
        Event::View {
            t: 55.5,
            view: View::Front
        }
    );
    assert_eq!(s.event_lines, [3, 4, 5, 6, 7, 8, 9]);
}

#[test]
fn blank_lines_and_crlf_are_accepted() {
    let text = script("\n   \n{\"undo\":{}}\r\n\t\n{\"redo\":{}}");
    let s = parse_str(&text.replace("}\n{\"photo", "}\r\n{\"photo")).unwrap();
    assert_eq!(s.events, [Event::Undo { t: 0.0 }, Event::Redo { t: 0.0 }]);
    assert_eq!(s.event_lines, [5, 7]);
}

// --- every refusal, with its line ----------------------------------------

#[test]
fn header_errors() {
    fails(
        "",
        1,
        "expected the session header {\"caricshop\":\"session\",\"version\":2}",
    );
    fails(&format!("\n{HEADER_LINE}\n"), 1, "blank line");
    fails(
        &format!("{{\"photo\":{{\"path\":\"p.jpg\",\"sha256\":\"{ZEROS}\"}}}}\n"),
        1,
        "found a `photo` record",
    );
    fails("{\"caricshop\":\"project\",\"version\":1}\n", 1, "must be \"session\"");
    fails("{\"caricshop\":\"session\"}\n", 1, "expected the session header");
    fails(
        "{\"caricshop\":\"session\",\"version\":1,\"x\":2}\n",
        1,
        "expected the session header",
    );
    fails("not json\n", 1, "expected the session header");
    let e = fails(
        "{\"caricshop\":\"session\",\"version\":4}\n",
        1,
        "version 4 is not supported",
    );
    assert!(e.to_string().contains("supports versions 1 and 2"), "{e}");
    assert!(matches!(e, ScriptError::UnsupportedVersion { .. }));
    // a newer header may hold more: still a version message
    fails(
        "{\"caricshop\":\"session\",\"version\":3,\"created\":\"today\"}\n",
        1,
        "version 3 is not supported",
    );
    fails(
        "{\"caricshop\":\"session\",\"version\":1.5}\n",
        1,
        "version 1.5 is not supported",
    );
    fails(&script(&format!("{HEADER_LINE}\n")), 3, "a second header");
}

#[test]
fn syntax_errors() {
    fails(&script("// a comment\n"), 3, "not valid JSON");
    fails(
        &script("{\"undo\":{}} {\"redo\":{}}\n"),
        3,
        "not valid JSON: trailing characters",
    );
    fails(&script("[1,2]\n"), 3, "a record is a JSON object, found an array");
    fails(&script("{}\n"), 3, "empty object");
    fails(&script("{\"scribble\":{}}\n"), 3, "unknown record type `scribble`");
    fails(
        &script("{\"undo\":{},\"redo\":{}}\n"),
        3,
        "one record per line, found `redo`, `undo`",
    );
    fails(&script("{\"undo\":{},\"t\":5}\n"), 3, "only for `view`");
    fails(&script("{\"t\":5}\n"), 3, "a `t` alone is not a record");
    fails(
        &script("{\"view\":\"side\",\"tool\":\"draw\"}\n"),
        3,
        "found `tool` too",
    );
    fails(&script("{\"view\":\"top\"}\n"), 3, "view: unknown variant `top`");
    fails(&script("{\"undo\":{\"t\":null}}\n"), 3, "undo: invalid type: null");
    fails(&script("{\"undo\":{\"when\":1}}\n"), 3, "undo: unknown field `when`");
    fails(
        &script("{\"undo\":{\"t\":1,\"t\":2}}\n"),
        3,
        "the key `t` appears twice",
    );
    fails(
        &script("{\"undo\":{},\"undo\":{}}\n"),
        3,
        "the key `undo` appears twice",
    );
    fails(&script("{\"face\":0.0}\n"), 3, "face: invalid type: floating point");
    fails(&script("{\"face\":-1}\n"), 3, "face: invalid value");
    fails(
        &script("{\"stroke_begin\":{\"t\":0,\"tool\":\"pencil\",\"view\":\"front\"}}\n"),
        3,
        "unknown variant `pencil`",
    );
    fails(
        &script("{\"stroke_begin\":{\"t\":0,\"tool\":\"draw\"}}\n"),
        3,
        "stroke_begin: missing field `view`",
    );
    let text = script(
        "{\"stroke_begin\":{\"t\":0,\"tool\":\"draw\",\"view\":\"front\"}}\n{\"sample\":{\"t\":1,\"x\":1,\"y\":2,\"q\":1}}\n",
    );
    fails(&text, 4, "sample: unknown field `q`");
    let text = script(
        "{\"stroke_begin\":{\"t\":0,\"tool\":\"draw\",\"view\":\"front\"}}\n{\"sample\":{\"t\":1,\"x\":1,\"y\":2}}\n",
    );
    fails(&text, 4, "sample: missing field `p`");
    let text = script(
        "{\"stroke_begin\":{\"t\":0,\"tool\":\"draw\",\"view\":\"front\"}}\n{\"sample\":{\"t\":1,\"x\":1e400,\"y\":2,\"p\":1}}\n",
    );
    fails(&text, 4, "not valid JSON: number out of range");
    fails(
        &script("{\"stroke\":{\"tool\":\"draw\",\"view\":\"front\",\"points\":[[1,2,0.5,7]]}}\n"),
        3,
        "found 4 numbers",
    );
    fails(
        &script("{\"stroke\":{\"tool\":\"draw\",\"view\":\"front\",\"points\":[[1]]}}\n"),
        3,
        "found 1 numbers",
    );
    fails(
        &script("{\"stroke\":{\"tool\":\"draw\",\"view\":\"front\",\"points\":[[1,2]],\"width\":3}}\n"),
        3,
        "unknown field `width`",
    );
    fails(
        &format!("{HEADER_LINE}\n{{\"photo\":{{\"path\":\"p.jpg\"}}}}\n"),
        2,
        "photo: missing field `sha256`",
    );
}

#[test]
fn value_errors() {
    let begin = "{\"stroke_begin\":{\"t\":0,\"tool\":\"draw\",\"view\":\"front\"}}\n";
    let e = fails(
        &script(&format!(
            "{begin}{{\"sample\":{{\"t\":1,\"x\":1,\"y\":2,\"p\":1.5}}}}\n"
        )),
        4,
        "pressure p = 1.5 is outside 0..1",
    );
    assert!(matches!(e, ScriptError::Value { .. }));
    fails(
        &script(&format!(
            "{begin}{{\"sample\":{{\"t\":1,\"x\":1,\"y\":2,\"p\":-0.1}}}}\n"
        )),
        4,
        "outside 0..1",
    );
    fails(
        &script("{\"stroke_begin\":{\"t\":-1,\"tool\":\"draw\",\"view\":\"front\"}}\n"),
        3,
        "t = -1 ms is negative",
    );
    fails(
        &script("{\"view\":\"side\",\"t\":-0.5}\n"),
        3,
        "view: t = -0.5 ms is negative",
    );
    fails(
        &script("{\"stroke\":{\"tool\":\"draw\",\"view\":\"front\",\"points\":[]}}\n"),
        3,
        "at least one point",
    );
    fails(
        &script("{\"stroke\":{\"tool\":\"draw\",\"view\":\"front\",\"points\":[[1,2],[3,4,2]]}}\n"),
        3,
        "stroke point 1: pressure p = 2",
    );
    let bad_hash = format!(
        "{HEADER_LINE}\n{{\"photo\":{{\"path\":\"p.jpg\",\"sha256\":\"{}\"}}}}\n",
        ZEROS.to_uppercase().replace('0', "A")
    );
    fails(&bad_hash, 2, "64 lowercase hexadecimal digits");
    fails(
        &format!("{HEADER_LINE}\n{{\"photo\":{{\"path\":\"p.jpg\",\"sha256\":\"abc\"}}}}\n"),
        2,
        "64 lowercase hexadecimal digits",
    );
    fails(
        &format!("{HEADER_LINE}\n{{\"photo\":{{\"path\":\"\",\"sha256\":\"{ZEROS}\"}}}}\n"),
        2,
        "path is empty",
    );
}

#[test]
fn order_errors() {
    let begin = "{\"stroke_begin\":{\"t\":0,\"tool\":\"draw\",\"view\":\"front\"}}\n";
    let sample = "{\"sample\":{\"t\":1,\"x\":1,\"y\":2,\"p\":1}}\n";
    let end = "{\"stroke_end\":{\"t\":2}}\n";
    let photo = format!("{{\"photo\":{{\"path\":\"p.jpg\",\"sha256\":\"{ZEROS}\"}}}}\n");
    // preamble
    fails(
        &format!("{HEADER_LINE}\n{{\"undo\":{{}}}}\n{photo}"),
        2,
        "undo before the photo line",
    );
    fails(
        &format!("{HEADER_LINE}\n{begin}"),
        2,
        "stroke_begin before the photo line",
    );
    fails(
        &format!("{HEADER_LINE}\n{{\"face\":1}}\n"),
        2,
        "the file ends without a photo line",
    );
    fails(&format!("{HEADER_LINE}\n"), 1, "the file ends without a photo line");
    fails(&script(&photo), 3, "a second photo line (the first is line 2)");
    fails(
        &script("{\"face\":0}\n{\"face\":1}\n"),
        4,
        "a second face line (the first is line 3)",
    );
    fails(
        &script("{\"undo\":{}}\n{\"face\":1}\n"),
        4,
        "face must come before the first event (line 3)",
    );
    // strokes
    let e = fails(&script(&format!("\n\n\n\n{sample}")), 7, "sample outside a stroke");
    assert_eq!(
        e.to_string(),
        "line 7: sample outside a stroke (no stroke_begin before it)"
    );
    fails(&script(end), 3, "stroke_end outside a stroke");
    fails(
        &script(&format!("{begin}{sample}{end}{sample}")),
        6,
        "sample outside a stroke",
    );
    fails(
        &script(&format!("{begin}{sample}{begin}")),
        5,
        "stroke_begin inside the stroke begun on line 3; strokes do not nest",
    );
    fails(
        &script(&format!(
            "{begin}{{\"stroke\":{{\"tool\":\"draw\",\"view\":\"front\",\"points\":[[1,2]]}}}}\n"
        )),
        4,
        "stroke inside the stroke begun on line 3",
    );
    fails(
        &script(&format!("{begin}{sample}{{\"view\":\"side\"}}\n")),
        5,
        "view inside the stroke begun on line 3",
    );
    fails(
        &script(&format!("{begin}{{\"undo\":{{}}}}\n")),
        4,
        "undo inside the stroke begun on line 3",
    );
    fails(
        &script(&format!("{begin}{{\"redo\":{{}}}}\n")),
        4,
        "redo inside the stroke begun on line 3",
    );
    fails(
        &script(&format!("{begin}{{\"face\":0}}\n")),
        4,
        "face inside the stroke begun on line 3",
    );
    fails(
        &script(&format!("{begin}{end}")),
        4,
        "the stroke begun on line 3 ends without any sample",
    );
    let e = fails(
        &script(&format!("{begin}{sample}{sample}\n\n")),
        3,
        "the stroke begun here never ends",
    );
    assert!(matches!(e, ScriptError::UnterminatedStroke { line: 3 }));
    // views
    fails(
        &script("{\"stroke_begin\":{\"t\":0,\"tool\":\"draw\",\"view\":\"side\"}}\n"),
        3,
        "a stroke in the side view, but the front view is displayed; switch first with {\"view\":\"side\"}",
    );
    fails(
        &script("{\"view\":\"side\"}\n{\"stroke\":{\"tool\":\"erase\",\"view\":\"front\",\"points\":[[1,2]]}}\n"),
        4,
        "a stroke in the front view, but the side view is displayed",
    );
}

#[test]
fn time_errors() {
    let begin = |t: f64| format!("{{\"stroke_begin\":{{\"t\":{t},\"tool\":\"draw\",\"view\":\"front\"}}}}\n");
    let sample = |t: f64| format!("{{\"sample\":{{\"t\":{t},\"x\":1,\"y\":2,\"p\":1}}}}\n");
    let end = |t: f64| format!("{{\"stroke_end\":{{\"t\":{t}}}}}\n");
    let e = fails(
        &script(&format!("{}{}{}", begin(5.0), sample(6.0), sample(5.5))),
        5,
        "time 5.5 ms is earlier than 6 ms, the time reached at line 4",
    );
    assert!(matches!(
        e,
        ScriptError::TimeBackwards {
            line: 5,
            previous_line: 4,
            ..
        }
    ));
    fails(
        &script(&format!("{}{}", begin(5.0), sample(4.0))),
        4,
        "earlier than 5 ms",
    );
    fails(
        &script(&format!("{}{}{}", begin(5.0), sample(6.0), end(5.0))),
        5,
        "earlier than 6 ms",
    );
    fails(
        &script(&format!("{}{}{}{}", begin(5.0), sample(6.0), end(7.0), begin(6.5))),
        6,
        "earlier than 7 ms",
    );
    fails(
        &script("{\"undo\":{\"t\":20}}\n{\"view\":\"side\",\"t\":19}\n"),
        4,
        "earlier than 20 ms, the time reached at line 3",
    );
    // a compact stroke's synthesised times count: 3 points from 10 ms end at 30 ms
    let compact = "{\"stroke\":{\"tool\":\"draw\",\"view\":\"front\",\"points\":[[1,2],[3,4],[5,6]]}}\n";
    fails(
        &script(&format!("{compact}{{\"redo\":{{\"t\":29}}}}\n")),
        4,
        "time 29 ms is earlier than 30 ms, the time reached at line 3",
    );
    fails(
        &script(&format!(
            "{}{}{}{{\"stroke\":{{\"tool\":\"draw\",\"view\":\"front\",\"t\":1,\"points\":[[1,2]]}}}}\n",
            begin(5.0),
            sample(6.0),
            end(7.0)
        )),
        6,
        "time 1 ms",
    );
    // equal times are fine
    parse_str(&script(&format!(
        "{}{}{}{}{{\"undo\":{{\"t\":7}}}}\n",
        begin(7.0),
        sample(7.0),
        sample(7.0),
        end(7.0)
    )))
    .unwrap();
}

// --- files and photos ------------------------------------------------------

struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("caric-replay-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn read_checks_the_photo() {
    let dir = TempDir::new("photo");
    std::fs::create_dir_all(dir.0.join("img")).unwrap();
    std::fs::write(dir.0.join("img/face.jpg"), b"not really a jpeg").unwrap();
    let good = sha256_hex(b"not really a jpeg");
    let write_script = |sha: &str, path: &str| {
        let text =
            format!("{HEADER_LINE}\n{{\"photo\":{{\"path\":\"{path}\",\"sha256\":\"{sha}\"}}}}\n{{\"undo\":{{}}}}\n");
        std::fs::write(dir.0.join("s.jsonl"), text).unwrap();
    };
    write_script(&good, "img/face.jpg");
    let s = read(&dir.0.join("s.jsonl")).unwrap();
    assert_eq!(s.photo.path, dir.0.join("img/face.jpg"));
    assert_eq!(s.photo.load().unwrap(), b"not really a jpeg");

    write_script(ZEROS, "img/face.jpg");
    let e = read(&dir.0.join("s.jsonl")).unwrap_err();
    assert!(
        matches!(&e, ScriptError::PhotoHash { line: 2, actual, .. } if *actual == good),
        "{e}"
    );
    assert!(
        e.to_string().starts_with("line 2: the photo ")
            && e.to_string()
                .contains(&format!("has sha256 {good}, but the script says {ZEROS}")),
        "{e}"
    );

    write_script(&good, "img/missing.jpg");
    let e = read(&dir.0.join("s.jsonl")).unwrap_err();
    assert!(matches!(e, ScriptError::PhotoUnreadable { line: 2, .. }), "{e}");
    assert!(
        e.to_string().starts_with("line 2: cannot read the photo ") && e.to_string().contains("missing.jpg"),
        "{e}"
    );

    let e = read(&dir.0.join("absent.jsonl")).unwrap_err();
    assert!(
        matches!(e, ScriptError::Io { .. }) && e.to_string().contains("absent.jsonl"),
        "{e}"
    );
}

// --- streaming -------------------------------------------------------------

#[test]
fn reader_yields_numbered_records_and_stops_at_the_first_error() {
    let text = script("\n{\"undo\":{}}\n{\"sample\":{\"t\":1,\"x\":1,\"y\":2,\"p\":1}}\n{\"redo\":{}}\n");
    let items: Vec<_> = ScriptReader::new(text.as_bytes()).collect();
    assert_eq!(items.len(), 4);
    assert!(matches!(items[0], Ok((1, Record::Header { version: 2 }))));
    assert!(matches!(items[1], Ok((2, Record::Photo { .. }))));
    assert!(matches!(items[2], Ok((4, Record::Undo { t: None }))));
    assert_eq!(
        items[3].as_ref().unwrap_err().to_string(),
        "line 5: sample outside a stroke (no stroke_begin before it)"
    );
}

#[test]
fn writer_checks_and_resumes_a_journal() {
    let photo = Record::Photo {
        path: "p.jpg".into(),
        sha256: ZEROS.into(),
    };
    let mut w = ScriptWriter::new(Vec::new()).unwrap();
    w.write(&photo).unwrap();
    w.write(&Record::StrokeBegin {
        t: 10.0,
        tool: Tool::Draw,
        view: View::Front,
    })
    .unwrap();
    w.write(&Record::Sample(PenSample {
        t_ms: 11.0,
        x: 1.0,
        y: 2.0,
        pressure: 0.5,
    }))
    .unwrap();
    // refused records write nothing and change nothing
    let e = w.write(&Record::Undo { t: None }).unwrap_err();
    assert_eq!(
        e.to_string(),
        "line 5: undo inside the stroke begun on line 3; only sample and stroke_end may come before its stroke_end"
    );
    let e = w
        .write(&Record::Sample(PenSample {
            t_ms: f64::NAN,
            x: 1.0,
            y: 2.0,
            pressure: 0.5,
        }))
        .unwrap_err();
    assert!(matches!(e, ScriptError::Value { line: 5, .. }), "{e}");
    let e = w
        .write(&Record::Sample(PenSample {
            t_ms: 10.5,
            x: 1.0,
            y: 2.0,
            pressure: 0.5,
        }))
        .unwrap_err();
    assert!(matches!(e, ScriptError::TimeBackwards { line: 5, .. }), "{e}");
    assert_eq!(w.sequence().open_stroke(), Some(3));
    assert_eq!(w.sequence().clock(), 11.0);
    // a crash here leaves a journal that ends inside a stroke
    let cut = String::from_utf8(w.get_mut().clone()).unwrap();
    let e = parse_str(&cut).unwrap_err();
    assert!(matches!(e, ScriptError::UnterminatedStroke { line: 3 }), "{e}");
    // finishing the stroke, reading back and appending goes on where it left off
    w.write(&Record::StrokeEnd { t: 12.0 }).unwrap();
    let bytes = w.finish().unwrap();
    let mut reader = ScriptReader::new(&bytes[..]);
    let records: Vec<Record> = reader.by_ref().map(|r| r.unwrap().1).collect();
    assert_eq!(records.len(), 5);
    let mut w = ScriptWriter::resume(bytes.clone(), reader.into_sequence());
    w.write(&Record::View {
        view: View::Side,
        t: None,
    })
    .unwrap();
    let e = w
        .write(&Record::Stroke(CompactStroke {
            tool: Tool::Draw,
            view: View::Front,
            t: None,
            points: vec![Point {
                x: 0.0,
                y: 0.0,
                p: None,
            }],
        }))
        .unwrap_err();
    assert!(e.to_string().starts_with("line 7: a stroke in the front view"), "{e}");
    w.write(&Record::Stroke(CompactStroke {
        tool: Tool::Erase,
        view: View::Side,
        t: None,
        points: vec![Point {
            x: 0.0,
            y: 0.0,
            p: Some(0.2),
        }],
    }))
    .unwrap();
    let text = String::from_utf8(w.finish().unwrap()).unwrap();
    let s = parse_str(&text).unwrap();
    assert_eq!(s.events.len(), 3);
    assert_eq!(s.event_lines, [3, 6, 7]);
    let Event::Stroke(last) = &s.events[2] else { panic!() };
    assert_eq!(
        last.samples,
        [PenSample {
            t_ms: 22.0,
            x: 0.0,
            y: 0.0,
            pressure: 0.2
        }]
    );
    // a writer cannot finish a script without a photo
    let w = ScriptWriter::new(Vec::new()).unwrap();
    assert!(w.finish().unwrap_err().to_string().contains("without a photo line"));
}

#[test]
fn write_line_formats_every_record() {
    let records = [
        (Record::Header { version: 2 }, HEADER_LINE.to_string()),
        (
            Record::Photo {
                path: "a/b.jpg".into(),
                sha256: ZEROS.into(),
            },
            format!("{{\"photo\":{{\"path\":\"a/b.jpg\",\"sha256\":\"{ZEROS}\"}}}}"),
        ),
        (Record::Face(3), "{\"face\":3}".into()),
        (
            Record::FaceBox([1.0, 2.5, 30.0, 40.0]),
            "{\"face_box\":[1.0,2.5,30.0,40.0]}".into(),
        ),
        (
            Record::StrokeBegin {
                t: 1.0,
                tool: Tool::Erase,
                view: View::Side,
            },
            "{\"stroke_begin\":{\"t\":1.0,\"tool\":\"erase\",\"view\":\"side\"}}".into(),
        ),
        (
            Record::Sample(PenSample {
                t_ms: 1.5,
                x: -2.0,
                y: 3.25,
                pressure: 0.0,
            }),
            "{\"sample\":{\"t\":1.5,\"x\":-2.0,\"y\":3.25,\"p\":0.0}}".into(),
        ),
        (Record::StrokeEnd { t: 2.0 }, "{\"stroke_end\":{\"t\":2.0}}".into()),
        (
            Record::Stroke(CompactStroke {
                tool: Tool::Draw,
                view: View::Front,
                t: Some(4.0),
                points: vec![
                    Point {
                        x: 1.0,
                        y: 2.0,
                        p: None,
                    },
                    Point {
                        x: 3.0,
                        y: 4.0,
                        p: Some(0.5),
                    },
                ],
            }),
            "{\"stroke\":{\"tool\":\"draw\",\"view\":\"front\",\"t\":4.0,\"points\":[[1.0,2.0],[3.0,4.0,0.5]]}}".into(),
        ),
        (
            Record::View {
                view: View::Side,
                t: None,
            },
            "{\"view\":\"side\"}".into(),
        ),
        (
            Record::View {
                view: View::Front,
                t: Some(9.0),
            },
            "{\"view\":\"front\",\"t\":9.0}".into(),
        ),
        (Record::Undo { t: None }, "{\"undo\":{}}".into()),
        (Record::Redo { t: Some(0.125) }, "{\"redo\":{\"t\":0.125}}".into()),
        (
            Record::Mouth {
                template: Some("obama".into()),
                t: None,
            },
            "{\"mouth\":{\"template\":\"obama\"}}".into(),
        ),
        (
            Record::Mouth {
                template: None,
                t: Some(3.0),
            },
            "{\"mouth\":{\"template\":null,\"t\":3.0}}".into(),
        ),
        (
            Record::Ear {
                outlines: Some(EarOutlines {
                    traced: vec![[1.0, 2.0]],
                    redrawn: vec![[3.5, 4.0]],
                }),
                t: None,
            },
            "{\"ear\":{\"outlines\":{\"traced\":[[1.0,2.0]],\"redrawn\":[[3.5,4.0]]}}}".into(),
        ),
        (
            Record::Ear {
                outlines: None,
                t: Some(5.0),
            },
            "{\"ear\":{\"outlines\":null,\"t\":5.0}}".into(),
        ),
        (Record::Exaggerate { t: None }, "{\"exaggerate\":{}}".into()),
    ];
    for (record, line) in records {
        assert_eq!(record.to_line(), line);
        assert_eq!(Record::parse(&line, 1).unwrap(), record, "{line}");
        let mut out = Vec::new();
        write_line(&mut out, &record).unwrap();
        assert_eq!(out, format!("{line}\n").into_bytes());
    }
}

#[test]
fn the_documented_example_parses() {
    // the example in the module docs, verbatim
    let text = "{\"caricshop\":\"session\",\"version\":1}\n{\"photo\":{\"path\":\"../fixtures/obama.jpg\",\"sha256\":\"0930e3aa8cae5920329c0c8cbc6a2ab70f47b0e67b432875beaa95cbf7e741f6\"}}\n{\"face\":0}\n{\"stroke\":{\"tool\":\"erase\",\"view\":\"front\",\"points\":[[610.1,292.8],[609.4,299.6],[608.5,306.5]]}}\n{\"stroke_begin\":{\"t\":900.0,\"tool\":\"draw\",\"view\":\"front\"}}\n{\"sample\":{\"t\":900.0,\"x\":610.5,\"y\":286.1,\"p\":0.4}}\n{\"sample\":{\"t\":908.0,\"x\":614.0,\"y\":300.2,\"p\":0.7}}\n{\"stroke_end\":{\"t\":912.0}}\n{\"undo\":{}}\n{\"view\":\"side\",\"t\":2000.0}\n";
    let s = parse_str(text).unwrap();
    assert_eq!(s.photo.sha256, OBAMA_SHA256);
    let Event::Stroke(erase) = &s.events[0] else { panic!() };
    check_compact_times(erase, 10.0);
    let Event::Stroke(draw) = &s.events[1] else { panic!() };
    assert_eq!((draw.t_begin, draw.t_end, draw.samples.len()), (900.0, 912.0, 2));
    assert_eq!(s.events[2], Event::Undo { t: 912.0 });
    assert_eq!(
        s.events[3],
        Event::View {
            t: 2000.0,
            view: View::Side
        }
    );
}

#[test]
fn autos_are_read_written_sketch_edits_only_in_version_2_and_their_strength_is_checked() {
    let text = script("{\"auto\":{\"strength\":0.6,\"t\":4}}\n{\"auto\":{\"strength\":0}}\n");
    let s = parse_str(&text).unwrap();
    assert_eq!(
        s.events,
        [
            Event::Auto { t: 4.0, strength: 0.6 },
            Event::Auto { t: 4.0, strength: 0.0 }
        ]
    );
    assert!(
        s.events.iter().all(Event::is_sketch_edit),
        "an auto is exaggerated after, like a stroke"
    );
    assert_eq!(parse_str(&s.to_jsonl()).unwrap().events, s.events);
    let v1 = format!(
        "{{\"caricshop\":\"session\",\"version\":1}}\n{{\"photo\":{{\"path\":\"p.jpg\",\"sha256\":\"{ZEROS}\"}}}}\n"
    );
    fails(
        &format!("{v1}{{\"auto\":{{\"strength\":1}}}}\n"),
        3,
        "auto is a version-2 record; this script's header says version 1",
    );
    let inside =
        script("{\"stroke_begin\":{\"t\":1,\"tool\":\"draw\",\"view\":\"front\"}}\n{\"auto\":{\"strength\":1}}\n");
    fails(&inside, 4, "auto inside the stroke begun on line 3");
    for bad in ["-0.1", "2.5", "1e400"] {
        let e = parse_str(&script(&format!("{{\"auto\":{{\"strength\":{bad}}}}}\n"))).expect_err(bad);
        assert_eq!(e.line(), Some(3), "{e}");
    }
    fails(&script("{\"auto\":{}}\n"), 3, "missing field `strength`");
    fails(
        &script("{\"auto\":{\"strength\":1,\"face\":2}}\n"),
        3,
        "unknown field `face`",
    );
}

#[test]
fn expression_edits_are_read_written_sketch_edits_only_in_version_2_and_their_weights_are_checked() {
    let text = script(
        "{\"expression\":{\"weights\":{\"jawOpen\":0.5,\"mouthSmileLeft\":1},\"t\":4}}\n{\"expression\":{\"weights\":{}}}\n",
    );
    let s = parse_str(&text).unwrap();
    let set: std::collections::BTreeMap<String, f64> =
        [("jawOpen".to_string(), 0.5), ("mouthSmileLeft".to_string(), 1.0)].into();
    assert_eq!(
        s.events,
        [
            Event::Expression { t: 4.0, weights: set },
            Event::Expression {
                t: 4.0,
                weights: Default::default()
            }
        ]
    );
    assert!(s.events.iter().all(Event::is_sketch_edit));
    assert_eq!(parse_str(&s.to_jsonl()).unwrap().events, s.events);
    let v1 = format!(
        "{{\"caricshop\":\"session\",\"version\":1}}\n{{\"photo\":{{\"path\":\"p.jpg\",\"sha256\":\"{ZEROS}\"}}}}\n"
    );
    fails(
        &format!("{v1}{{\"expression\":{{\"weights\":{{}}}}}}\n"),
        3,
        "expression is a version-2 record; this script's header says version 1",
    );
    fails(
        &script("{\"expression\":{\"weights\":{\"tongueOut\":1}}}\n"),
        3,
        "no shape \"tongueOut\"",
    );
    for bad in ["-0.1", "1.5", "1e400"] {
        let e = parse_str(&script(&format!(
            "{{\"expression\":{{\"weights\":{{\"jawOpen\":{bad}}}}}}}\n"
        )))
        .expect_err(bad);
        assert_eq!(e.line(), Some(3), "{e}");
    }
    fails(&script("{\"expression\":{}}\n"), 3, "missing field `weights`");
    fails(
        &script("{\"expression\":{\"weights\":{\"jawOpen\":\"a\"}}}\n"),
        3,
        "invalid type",
    );
}
