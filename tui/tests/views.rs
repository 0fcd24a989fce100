//! Snapshot tests: each view drawn for the fixture daemon state into a
//! TestBackend, the whole screen compared with `tests/snapshots/NAME.txt`.
//! `UPDATE_SNAPSHOTS=1` rewrites those files instead (review the diff).

mod common;

use std::time::Duration;

use caric_tui::app::{Action, App, Link, update};
use caric_tui::view;
use ratatui::Terminal;
use ratatui::backend::TestBackend;

const WIDTH: u16 = 110;
const HEIGHT: u16 = 16;

/// The screen as text, one line a row, trailing blanks cut.
fn render(app: &App) -> String {
    let mut terminal = Terminal::new(TestBackend::new(WIDTH, HEIGHT)).expect("a test terminal");
    terminal
        .draw(|frame| view::draw(frame, app))
        .expect("drawing into memory");
    let buffer = terminal.backend().buffer();
    let rows = buffer.content().chunks(usize::from(WIDTH));
    rows.map(|row| {
        row.iter()
            .map(|cell| cell.symbol())
            .collect::<String>()
            .trim_end()
            .to_owned()
            + "\n"
    })
    .collect()
}

fn assert_screen(name: &str, app: &App) {
    let screen = render(app);
    let path = format!("{}/tests/snapshots/{name}.txt", env!("CARGO_MANIFEST_DIR"));
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        std::fs::write(&path, &screen).expect("writing the snapshot");
        return;
    }
    let expected =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e} (UPDATE_SNAPSHOTS=1 writes it)"));
    assert!(
        screen == expected,
        "{name}: the screen differs from {path}\n--- expected\n{expected}--- drawn\n{screen}"
    );
}

/// The fixture after a few snapshots (for the events-per-second
/// sparkline), the second row selected.
fn live() -> App {
    let mut app = App::new("http://127.0.0.1:50051");
    for rate in [0.0, 40.0, 90.0, 120.0, 60.0] {
        update(
            &mut app,
            Action::Snapshot(caric_wire::v1::Snapshot {
                events_per_second: rate,
                ..common::snapshot()
            }),
        );
    }
    update(&mut app, Action::Snapshot(common::snapshot()));
    update(&mut app, Action::Down);
    app
}

#[test]
fn before_the_first_snapshot() {
    assert_screen("connecting", &App::new("http://127.0.0.1:50051"));
}

#[test]
fn sessions_table() {
    assert_screen("sessions", &live());
}

#[test]
fn sessions_table_without_sessions() {
    let mut app = App::new("http://127.0.0.1:50051");
    update(
        &mut app,
        Action::Snapshot(caric_wire::v1::Snapshot {
            sessions: vec![],
            ..common::snapshot()
        }),
    );
    assert_screen("sessions_empty", &app);
}

#[test]
fn session_detail() {
    let mut app = live();
    // The second row by id is the idle session.
    update(&mut app, Action::Up);
    update(&mut app, Action::Open);
    assert_screen("detail", &app);
}

#[test]
fn detail_of_a_session_that_ended() {
    let mut app = live();
    update(&mut app, Action::Open);
    let mut snapshot = common::snapshot();
    snapshot.sessions.retain(|s| !s.session_id.starts_with("c0ffee"));
    update(&mut app, Action::Snapshot(snapshot));
    assert_screen("detail_gone", &app);
}

#[test]
fn stages() {
    let mut app = live();
    update(&mut app, Action::NextView);
    update(&mut app, Action::NextView);
    assert_screen("stages", &app);
}

#[test]
fn reconnecting_keeps_the_last_snapshot_and_counts_down() {
    let mut app = live();
    let error = "Unavailable: tcp connect error: Connection refused (os error 111)".to_owned();
    update(
        &mut app,
        Action::Disconnected {
            error,
            retry_in: Duration::from_secs(2),
            attempt: 4,
        },
    );
    update(&mut app, Action::Tick(Duration::from_millis(500)));
    assert!(matches!(app.link, Link::Reconnecting { retry_in, .. } if retry_in == Duration::from_millis(1500)));
    assert_screen("reconnecting", &app);
}
