//! `update`: key navigation and how the selection follows the daemon's
//! sessions.

mod common;

use caric_tui::app::{Action, App, Link, Selection, View, update};
use caric_wire::v1::Snapshot;

fn with_sessions(ids: &[&str]) -> Snapshot {
    let sessions = ids.iter().map(|id| common::session(id, "127.0.0.1:1")).collect();
    Snapshot {
        sessions,
        ..common::snapshot()
    }
}

fn app_with(ids: &[&str]) -> App {
    let mut app = App::new("http://127.0.0.1:50051");
    update(&mut app, Action::Snapshot(with_sessions(ids)));
    app
}

fn selected(app: &App) -> Option<(&str, usize)> {
    app.selected
        .as_ref()
        .map(|Selection { id, index }| (id.as_str(), *index))
}

#[test]
fn the_table_is_ordered_by_id_and_the_first_row_selected() {
    let app = app_with(&["cc", "aa", "bb"]);
    let ids: Vec<&str> = app.sessions().iter().map(|s| s.session_id.as_str()).collect();
    assert_eq!(ids, ["aa", "bb", "cc"]);
    assert_eq!(selected(&app), Some(("aa", 0)));
    assert_eq!(app.link, Link::Live);
}

#[test]
fn selection_clamps_at_both_ends() {
    let mut app = app_with(&["aa", "bb", "cc"]);
    update(&mut app, Action::Up);
    assert_eq!(selected(&app), Some(("aa", 0)));
    for _ in 0..5 {
        update(&mut app, Action::Down);
    }
    assert_eq!(selected(&app), Some(("cc", 2)));
    update(&mut app, Action::First);
    assert_eq!(selected(&app), Some(("aa", 0)));
    update(&mut app, Action::Last);
    assert_eq!(selected(&app), Some(("cc", 2)));
}

#[test]
fn enter_on_an_empty_table_does_nothing() {
    let mut app = app_with(&[]);
    for action in [Action::Down, Action::Up, Action::Last, Action::Open] {
        update(&mut app, action);
    }
    assert_eq!(app.selected, None);
    assert_eq!(app.view, View::Sessions);
    // Nor before any snapshot.
    let mut waiting = App::new("http://127.0.0.1:50051");
    update(&mut waiting, Action::Open);
    assert_eq!(waiting.view, View::Sessions);
    // Tab skips the detail it has none for.
    update(&mut app, Action::NextView);
    assert_eq!(app.view, View::Stages);
}

#[test]
fn the_selected_session_stays_selected_when_rows_move() {
    let mut app = app_with(&["bb", "dd"]);
    update(&mut app, Action::Down);
    assert_eq!(selected(&app), Some(("dd", 1)));
    // Two sessions open before it: its row moves down two.
    update(&mut app, Action::Snapshot(with_sessions(&["dd", "aa", "cc", "bb"])));
    assert_eq!(selected(&app), Some(("dd", 3)));
    // The rows above it end: up again.
    update(&mut app, Action::Snapshot(with_sessions(&["dd", "ee"])));
    assert_eq!(selected(&app), Some(("dd", 0)));
}

#[test]
fn when_the_selected_session_ends_its_row_stays_selected() {
    let mut app = app_with(&["aa", "bb", "cc"]);
    update(&mut app, Action::Down);
    update(&mut app, Action::Snapshot(with_sessions(&["aa", "cc"])));
    assert_eq!(selected(&app), Some(("cc", 1)));
    // The last row ends: the one above it.
    update(&mut app, Action::Snapshot(with_sessions(&["aa"])));
    assert_eq!(selected(&app), Some(("aa", 0)));
    update(&mut app, Action::Snapshot(with_sessions(&[])));
    assert_eq!(selected(&app), None);
    // A session appears: selected at once.
    update(&mut app, Action::Snapshot(with_sessions(&["ff"])));
    assert_eq!(selected(&app), Some(("ff", 0)));
}

#[test]
fn detail_keeps_its_session_whatever_the_table_does() {
    let mut app = app_with(&["aa", "bb"]);
    update(&mut app, Action::Down);
    update(&mut app, Action::Open);
    assert_eq!(app.view, View::Detail("bb".into()));
    // The session ends: the detail says so rather than showing another.
    update(&mut app, Action::Snapshot(with_sessions(&["aa"])));
    assert_eq!(app.view, View::Detail("bb".into()));
    assert!(app.session("bb").is_none());
    // Moving in the detail view moves the detail with the selection.
    update(&mut app, Action::Snapshot(with_sessions(&["aa", "bb", "cc"])));
    assert_eq!(selected(&app), Some(("aa", 0)));
    update(&mut app, Action::Last);
    assert_eq!(app.view, View::Detail("cc".into()));
    update(&mut app, Action::Back);
    assert_eq!((&app.view, selected(&app)), (&View::Sessions, Some(("cc", 2))));
}

#[test]
fn tab_cycles_the_views_and_q_quits() {
    let mut app = app_with(&["aa", "bb"]);
    let mut seen = vec![];
    for _ in 0..3 {
        update(&mut app, Action::NextView);
        seen.push(app.view.clone());
    }
    assert_eq!(seen, [View::Detail("aa".into()), View::Stages, View::Sessions]);
    // The stages view has no rows: arrows leave the selection alone.
    update(&mut app, Action::NextView);
    update(&mut app, Action::NextView);
    update(&mut app, Action::Down);
    assert_eq!(selected(&app), Some(("aa", 0)));
    update(&mut app, Action::Back);
    assert_eq!(app.view, View::Sessions);
    assert!(!app.quit);
    update(&mut app, Action::Quit);
    assert!(app.quit);
}

#[test]
fn the_rate_history_is_bounded() {
    let mut app = App::new("http://127.0.0.1:50051");
    for k in 0..caric_tui::app::RATE_HISTORY + 10 {
        update(
            &mut app,
            Action::Snapshot(Snapshot {
                events_per_second: k as f64,
                ..common::snapshot()
            }),
        );
    }
    assert_eq!(app.rates.len(), caric_tui::app::RATE_HISTORY);
    assert_eq!(app.rates.back(), Some(&((caric_tui::app::RATE_HISTORY + 9) as f64)));
    assert_eq!(app.rates.front(), Some(&10.0));
}
