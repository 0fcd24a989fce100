//! Round trips of a drawing stream through caricd on 127.0.0.1, beside the
//! same edits applied to an offline session (the difference is what the
//! transport, the hub and the blocking hand-off add):
//! `cargo bench -p caricd --bench draw [-- ROUNDS]`.
//!
//! One round is the first stroke pair of `tests/scripts/obama_enlarge_nose.jsonl`
//! (erase, redraw) and two undos, back to the unedited face: four events,
//! each sent and its answer awaited. Prints a Markdown table of wall-clock
//! medians (p10, p90).

use caric_stages::session::SessionEvent;
use caric_testkit::client::{Draw, nose_strokes, offline_session, photo_bytes, start};
use caric_testkit::timing::row;
use caric_wire::v1::client_event::Event;
use caric_wire::v1::server_event::Event as Answer;
use caric_wire::v1::{PreviewKind, Undo};

fn main() {
    let rounds: usize = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(50);
    let photo = photo_bytes();
    let strokes = nose_strokes();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (_, mut client) = rt.block_on(start());
    // One stream without previews, one with them at half the photo's size.
    let mut opened = |preview| {
        rt.block_on(async {
            let mut draw = Draw::new(&mut client).await;
            assert!(matches!(
                draw.open_with_preview(photo.clone(), preview, PreviewKind::Jpeg).await,
                Answer::Opened(_)
            ));
            draw
        })
    };
    let mut stream = opened(None);
    let mut previewed = opened(Some((455, 568)));
    let four_events = |draw: &mut Draw| {
        rt.block_on(async {
            for (view, stroke) in &strokes {
                assert!(matches!(draw.stroke(*view, stroke).await, Answer::Updated(_)));
            }
            for _ in 0..2 {
                draw.send(Event::Undo(Undo {})).await;
                assert!(matches!(draw.answer().await, Answer::Updated(_)));
            }
        })
    };
    let mut session = offline_session(&photo);

    let rows = [
        row(
            "daemon: Open (decode + shapeRec + session), new stream",
            rounds.min(20),
            || {
                rt.block_on(async {
                    let mut draw = Draw::new(&mut client).await;
                    assert!(matches!(draw.open(photo.clone()).await, Answer::Opened(_)));
                });
            },
        ),
        row("daemon: erase + redraw + 2 undos (4 round trips)", rounds, || {
            four_events(&mut stream)
        }),
        row(
            "daemon: the same with a 455×568 JPEG preview after each",
            rounds,
            || four_events(&mut previewed),
        ),
        row("offline: the same 4 events, `Session::apply`", rounds, || {
            for (view, stroke) in &strokes {
                session
                    .apply(&SessionEvent::Stroke {
                        view: *view,
                        stroke: stroke.clone(),
                    })
                    .unwrap();
            }
            for _ in 0..2 {
                session.apply(&SessionEvent::Undo).unwrap();
            }
        }),
    ];
    println!("caricd Draw on obama.jpg (910×1137), loopback, caricNet\n");
    println!("| step | runs | median | p10 | p90 |\n|---|---|---|---|---|");
    for r in rows {
        println!("{r}");
    }
}
