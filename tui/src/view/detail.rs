//! One session: its counters, and its last stage timings each against the
//! stage's budget.

use caric_wire::v1::StageTiming;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::Stylize;
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Row, Table};

use super::format;
use crate::app::App;

/// Cells of the bar against the budget.
const BAR: u16 = 24;

pub fn draw(frame: &mut Frame, area: Rect, app: &App, id: &str) {
    let block = Block::bordered().title(format!(" session {id} "));
    let Some(s) = app.session(id) else {
        let gone = " the daemon no longer has this session (closed, or timed out); Esc for the table";
        frame.render_widget(Paragraph::new(gone).dim().block(block), area);
        return;
    };
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let [counters, timings] = Layout::vertical([Constraint::Length(3), Constraint::Fill(1)]).areas(inner);
    let lines = vec![
        Line::from(format!(
            " peer {} · photo {} · state {} · idle for {}",
            s.peer,
            format::size(s.photo_size.as_ref()),
            format::state(s.state),
            format::duration_ms(s.idle_ms)
        )),
        Line::from(format!(
            " events {} · refused {} · superseded {} · preview drops {}",
            s.events, s.refused, s.superseded, s.preview_drops
        )),
    ];
    frame.render_widget(Paragraph::new(lines), counters);
    if s.last_timings.is_empty() {
        frame.render_widget(Paragraph::new(" no edit applied yet").dim(), timings);
        return;
    }
    let budget = |stage: &str| {
        app.snapshot
            .as_ref()?
            .stages
            .iter()
            .find(|h| h.stage == stage)
            .map(|h| h.budget_ms)
    };
    let header = Row::new(["stage", "ms", "budget", "of budget", "against the budget (┊)"]).style(super::heading());
    let rows = s.last_timings.iter().map(|t| timing_row(t, budget(&t.stage)));
    let total: f64 = s.last_timings.iter().map(|t| t.ms).sum();
    let total = Row::new(["total".to_owned(), format::ms(total)]).bold();
    let widths = [
        Constraint::Length(14),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(9),
        Constraint::Length(BAR),
    ];
    frame.render_widget(Table::new(rows.chain([total]), widths).header(header), timings);
}

fn timing_row(t: &StageTiming, budget: Option<f64>) -> Row<'static> {
    let Some(budget) = budget.filter(|b| *b > 0.0) else {
        return Row::new([t.stage.clone(), format::ms(t.ms), "—".into()]);
    };
    let share = format!("{:.0}%", t.ms / budget * 100.0);
    Row::new([
        Line::from(t.stage.clone()),
        Line::from(format::ms(t.ms)).style(super::budget_style(t.ms, budget)),
        Line::from(format::ms(budget)),
        Line::from(share),
        format::budget_bar(t.ms, t.ms, budget, BAR.into()),
    ])
}
