//! The sessions table: one row a session, the selected one highlighted.

use caric_wire::v1::SessionInfo;
use ratatui::Frame;
use ratatui::layout::{Alignment, Constraint, Rect};
use ratatui::style::{Modifier, Style, Stylize};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Row, Table, TableState};

use super::format;
use crate::app::App;

/// Name, width and alignment of each column: numbers to the right.
const COLUMNS: [(&str, Constraint, Alignment); 10] = [
    ("session", Constraint::Length(8), Alignment::Left),
    ("peer", Constraint::Fill(1), Alignment::Left),
    ("photo", Constraint::Length(9), Alignment::Right),
    ("state", Constraint::Length(12), Alignment::Left),
    ("events", Constraint::Length(6), Alignment::Right),
    ("refused", Constraint::Length(7), Alignment::Right),
    ("superseded", Constraint::Length(10), Alignment::Right),
    ("drops", Constraint::Length(5), Alignment::Right),
    ("idle", Constraint::Length(6), Alignment::Right),
    ("last ms", Constraint::Length(7), Alignment::Right),
];

/// One row's cells, each aligned as its column.
fn aligned(cells: [String; 10]) -> Row<'static> {
    Row::new(
        cells
            .into_iter()
            .zip(COLUMNS)
            .map(|(text, (_, _, alignment))| Line::from(text).alignment(alignment)),
    )
}

pub fn draw(frame: &mut Frame, area: Rect, app: &App) {
    let sessions = app.sessions();
    let block = Block::bordered().title(format!(" sessions ({}) ", sessions.len()));
    if sessions.is_empty() {
        frame.render_widget(Paragraph::new(" no sessions").dim().block(block), area);
        return;
    }
    let header = aligned(COLUMNS.map(|(name, _, _)| name.to_owned())).style(super::heading());
    let table = Table::new(sessions.iter().map(row), COLUMNS.map(|(_, width, _)| width))
        .header(header)
        .block(block)
        .row_highlight_style(Style::new().add_modifier(Modifier::REVERSED))
        .highlight_symbol("▶ ");
    // Built afresh each frame: ratatui scrolls it to keep the selection in
    // view.
    let mut state = TableState::default().with_selected(app.selected.as_ref().map(|s| s.index));
    frame.render_stateful_widget(table, area, &mut state);
}

fn row(s: &SessionInfo) -> Row<'static> {
    let last = if s.last_timings.is_empty() {
        "—".into()
    } else {
        format::ms(s.last_timings.iter().map(|t| t.ms).sum())
    };
    aligned([
        format::short_id(&s.session_id).to_owned(),
        s.peer.clone(),
        format::size(s.photo_size.as_ref()),
        format::state(s.state),
        s.events.to_string(),
        s.refused.to_string(),
        s.superseded.to_string(),
        s.preview_drops.to_string(),
        format::duration_ms(s.idle_ms),
        last,
    ])
}
