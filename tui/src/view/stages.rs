//! The stages: each stage's latency since the daemon started, p50 and p99
//! from its histogram against its budget, and the histogram's shape; the
//! `roundTrip` pseudo-stage last.

use caric_wire::v1::StageHistogram;
use ratatui::Frame;
use ratatui::layout::{Constraint, Rect};
use ratatui::style::Stylize;
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Row, Table};

use super::format;
use crate::app::App;
use crate::histogram::{self, Estimate};

/// The pseudo-stage: an edit's last event received to its answer sent.
const ROUND_TRIP: &str = "roundTrip";
/// Cells of the bar against the budget.
const BAR: u16 = 24;

pub fn draw(frame: &mut Frame, area: Rect, app: &App) {
    let stages = app.snapshot.as_ref().map_or(&[][..], |s| &s.stages);
    let block = Block::bordered().title(" stages since start: p50 █, p99 ▒, against the budget ┊ ");
    if stages.is_empty() {
        frame.render_widget(Paragraph::new(" no stage timed yet").dim().block(block), area);
        return;
    }
    let (round_trip, pipeline): (Vec<_>, Vec<_>) = stages.iter().partition(|h| h.stage == ROUND_TRIP);
    let header = Row::new(["stage", "count", "p50", "p99", "budget", "", "buckets"]).style(super::heading());
    let widths = [
        Constraint::Length(14),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(BAR),
        Constraint::Fill(1),
    ];
    let rows = pipeline.into_iter().chain(round_trip).map(row);
    frame.render_widget(Table::new(rows, widths).header(header).block(block), area);
}

fn row(h: &StageHistogram) -> Row<'static> {
    let count: u64 = h.counts.iter().sum();
    let cells = match (histogram::quantile(h, 0.5), histogram::quantile(h, 0.99)) {
        (Ok(Some(p50)), Ok(Some(p99))) => {
            let bar = format::budget_bar(lower_ms(p50), lower_ms(p99), h.budget_ms, BAR.into());
            [estimate(p50, h.budget_ms), estimate(p99, h.budget_ms), bar]
        }
        (Ok(_), Ok(_)) => ["—".into(), "—".into(), Line::default()],
        // The bar's room tells what is wrong.
        (Err(e), _) | (_, Err(e)) => ["—".into(), "—".into(), Line::from(e.to_string()).red()],
    };
    let [p50, p99, bar] = cells;
    let shape = format::spark(&h.counts.iter().map(|&c| c as f64).collect::<Vec<_>>());
    Row::new([
        h.stage.clone().into(),
        Line::from(count.to_string()),
        p50,
        p99,
        Line::from(format::ms(h.budget_ms)),
        bar,
        Line::from(shape).cyan(),
    ])
}

fn lower_ms(e: Estimate) -> f64 {
    match e {
        Estimate::Ms(ms) | Estimate::Above(ms) => ms,
    }
}

fn estimate(e: Estimate, budget_ms: f64) -> Line<'static> {
    let text = match e {
        Estimate::Ms(ms) => format::ms(ms),
        Estimate::Above(ms) => format!(">{}", format::ms(ms)),
    };
    Line::from(text).style(super::budget_style(lower_ms(e), budget_ms))
}
