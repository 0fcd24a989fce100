//! The views: pure functions of the `App`, drawn into a ratatui frame. The
//! header (link, uptime, rates and counters) and the key help frame
//! whichever view fills the middle.

mod detail;
mod format;
mod sessions;
mod stages;

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style, Stylize};
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

use crate::app::{App, Link, View};

/// Events-per-second samples the header's sparkline shows.
const RATE_SPARK: usize = 20;

/// Draws the whole screen.
pub fn draw(frame: &mut Frame, app: &App) {
    let [header, body, help] =
        Layout::vertical([Constraint::Length(4), Constraint::Fill(1), Constraint::Length(1)]).areas(frame.area());
    draw_header(frame, header, app);
    if app.snapshot.is_none() {
        let waiting = format!("waiting for the first snapshot from {}", app.addr);
        frame.render_widget(Paragraph::new(waiting).dim(), body);
    } else {
        match &app.view {
            View::Sessions => sessions::draw(frame, body, app),
            View::Detail(id) => detail::draw(frame, body, app, id),
            View::Stages => stages::draw(frame, body, app),
        }
    }
    let keys = " ↑↓/jk select · Enter detail · Esc back · Tab next view · q quit";
    frame.render_widget(Paragraph::new(keys).dim(), help);
}

fn draw_header(frame: &mut Frame, area: Rect, app: &App) {
    let link = match &app.link {
        Link::Connecting => Span::styled("connecting", Style::new().fg(Color::Yellow)),
        Link::Live => Span::styled("live", Style::new().fg(Color::Green)),
        Link::Reconnecting {
            error,
            retry_in,
            attempt,
        } => Span::styled(
            format!(
                "reconnecting in {} (attempt {attempt}): {error}",
                format::duration_ms(retry_in.as_secs_f64() * 1e3)
            ),
            Style::new().fg(Color::Red),
        ),
    };
    let uptime = app
        .snapshot
        .as_ref()
        .map_or("—".into(), |s| format::duration_ms(s.uptime_s * 1e3));
    let tabs = [
        ("sessions", matches!(app.view, View::Sessions)),
        ("detail", matches!(app.view, View::Detail(_))),
        ("stages", app.view == View::Stages),
    ]
    .into_iter()
    .flat_map(|(name, on)| [Span::raw(" "), if on { name.reversed().bold() } else { name.into() }]);
    let mut first = vec![
        " caricd ".bold(),
        app.addr.clone().into(),
        format!(" · up {uptime} ·").into(),
    ];
    first.extend(tabs);
    let rates: Vec<f64> = app.rates.iter().rev().take(RATE_SPARK).rev().copied().collect();
    let counters = app.snapshot.as_ref().map_or(String::new(), |s| {
        format!(
            "  preview drops {} · refused {} · errors {} · superseded {} · cancelled {}{}",
            s.preview_drops,
            s.refused,
            s.errors,
            s.superseded,
            s.cancelled,
            // Shown only when there are some: the operator has journals to look at.
            if s.set_aside > 0 {
                format!(" · set aside {} (see the log)", s.set_aside)
            } else {
                String::new()
            }
        )
    });
    let second = Line::from_iter([
        Span::raw(format!(
            " {:>6} events/s ",
            rates.last().map_or("—".into(), |r| format!("{r:.1}"))
        )),
        Span::styled(format::spark(&rates), Style::new().fg(Color::Cyan)),
        Span::raw(counters),
    ]);
    let rule = Line::from("─".repeat(area.width.into())).dim();
    frame.render_widget(
        Paragraph::new(vec![
            Line::from(first),
            Line::from(vec![" ".into(), link]),
            second,
            rule,
        ]),
        area,
    );
}

/// Style of a value against its budget: within, or over.
fn budget_style(ms: f64, budget_ms: f64) -> Style {
    if ms <= budget_ms {
        Style::new().fg(Color::Green)
    } else {
        Style::new().fg(Color::Red).add_modifier(Modifier::BOLD)
    }
}

/// Column-header style.
fn heading() -> Style {
    Style::new().add_modifier(Modifier::BOLD | Modifier::UNDERLINED)
}
