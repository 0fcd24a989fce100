//! How numbers read on screen.

use caric_wire::v1::{SessionState, Size};
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};

/// A latency in milliseconds, three significant digits or so.
pub fn ms(ms: f64) -> String {
    match ms {
        m if !m.is_finite() => "—".into(),
        m if m < 10.0 => format!("{m:.2}"),
        m if m < 100.0 => format!("{m:.1}"),
        m => format!("{m:.0}"),
    }
}

/// A span of time given in milliseconds: `350ms`, `12.3s`, `4m05s`,
/// `2h03m`.
pub fn duration_ms(ms: f64) -> String {
    if !ms.is_finite() || ms < 0.0 {
        return "—".into();
    }
    let s = ms / 1e3;
    // Whole seconds, minutes and hours, truncated (an age reads up, not
    // rounded).
    let whole = s as u64;
    match () {
        () if ms < 1e3 => format!("{ms:.0}ms"),
        () if s < 60.0 => format!("{s:.1}s"),
        () if s < 3600.0 => format!("{}m{:02}s", whole / 60, whole % 60),
        () => format!("{}h{:02}m", whole / 3600, whole / 60 % 60),
    }
}

/// `width×height`, or `—` for none.
pub fn size(size: Option<&Size>) -> String {
    size.map_or("—".into(), |s| format!("{}×{}", s.width, s.height))
}

/// A session's state as one word (a number the protocol does not know is
/// shown as such).
pub fn state(state: i32) -> String {
    match SessionState::try_from(state) {
        Ok(SessionState::Unspecified) => "?".into(),
        Ok(SessionState::Opening) => "opening".into(),
        Ok(SessionState::Idle) => "idle".into(),
        Ok(SessionState::Drawing) => "drawing".into(),
        Ok(SessionState::Updating) => "updating".into(),
        Ok(SessionState::Synthesizing) => "synthesizing".into(),
        Ok(SessionState::Detached) => "detached".into(),
        Err(_) => format!("state {state}"),
    }
}

/// Session ids are 32 hex digits; 8 tell the sessions of one daemon apart.
pub fn short_id(id: &str) -> &str {
    id.get(..8).unwrap_or(id)
}

const BLOCKS: [char; 8] = ['▁', '▂', '▃', '▄', '▅', '▆', '▇', '█'];

/// One block character a value, scaled to the largest (all lowest when
/// they are all 0).
pub fn spark(values: &[f64]) -> String {
    let top = values.iter().copied().filter(|v| v.is_finite()).fold(0.0, f64::max);
    values
        .iter()
        .map(|&v| {
            let level = if top > 0.0 && v.is_finite() {
                (v.max(0.0) / top * 7.0).round() as usize
            } else {
                0
            };
            BLOCKS[level.min(7)]
        })
        .collect()
}

/// A bar `width` cells wide whose middle is the budget: solid up to `p50`,
/// shaded on to `p99` (the same value for a single timing), `┊` at the
/// budget where the bar does not reach it; green within the budget, red
/// over it; cut at twice the budget, with `›` at the end.
pub fn budget_bar(p50: f64, p99: f64, budget: f64, width: usize) -> Line<'static> {
    // A NaN budget is none either.
    if budget.is_nan() || budget <= 0.0 || width < 2 {
        return Line::from(" ".repeat(width));
    }
    let budget_cell = width / 2;
    let cells = |ms: f64| {
        if ms.is_finite() {
            (ms.max(0.0) / budget * budget_cell as f64).round() as usize
        } else {
            0
        }
    };
    let (solid, shaded) = (cells(p50).min(width), cells(p99.max(p50)).min(width));
    let over = p99.max(p50) > 2.0 * budget;
    let bar: String = (0..width)
        .map(|i| match i {
            i if over && i == width - 1 => '›',
            i if i < solid => '█',
            i if i < shaded => '▒',
            i if i == budget_cell => '┊',
            _ => ' ',
        })
        .collect();
    let color = if p99.max(p50) <= budget {
        Color::Green
    } else if p50 <= budget {
        Color::Yellow
    } else {
        Color::Red
    };
    Line::from(Span::styled(bar, Style::new().fg(color)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_in_the_largest_sensible_unit() {
        assert_eq!(duration_ms(350.4), "350ms");
        assert_eq!(duration_ms(12_345.0), "12.3s");
        assert_eq!(duration_ms(245_000.0), "4m05s");
        assert_eq!(duration_ms(7_380_000.0), "2h03m");
        assert_eq!(duration_ms(f64::NAN), "—");
        assert_eq!(ms(0.4123), "0.41");
        assert_eq!(ms(42.26), "42.3");
        assert_eq!(ms(151.2), "151");
    }

    #[test]
    fn bars_put_the_budget_in_the_middle() {
        let text = |line: Line| line.spans.iter().map(|s| s.content.to_string()).collect::<String>();
        // Half the budget: a quarter of the bar, the budget marked.
        assert_eq!(text(budget_bar(5.0, 5.0, 10.0, 8)), "██  ┊   ");
        // p50 at the budget, p99 at 1.5×.
        assert_eq!(text(budget_bar(10.0, 15.0, 10.0, 8)), "████▒▒  ");
        // Over twice the budget: cut, and marked so.
        assert_eq!(text(budget_bar(30.0, 30.0, 10.0, 8)), "███████›");
        assert_eq!(text(budget_bar(5.0, 5.0, 0.0, 4)), "    ");
    }

    #[test]
    fn spark_scales_to_the_largest_value() {
        assert_eq!(spark(&[0.0, 3.5, 7.0]), "▁▅█");
        assert_eq!(spark(&[0.0, 0.0]), "▁▁");
        assert_eq!(spark(&[]), "");
    }
}
