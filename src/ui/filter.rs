//! Filter-status pane: where each orientation comes from and whether its filter can be trusted;
//! its bottom line is the heading correction (the elbow filter's forearm offset and confidence,
//! the shoulder filter's upper-arm offset, confidence, state and measurements, or without it
//! the shoulder's drift bound).

use ratatui::Frame;
use ratatui::layout::{Constraint, Rect};
use ratatui::text::Span;
use ratatui::widgets::{Block, Cell, Row, Table};

use super::theme::{Level, Theme};
use crate::app::{App, FilterView, HeadingView};

fn row<'a>(f: &FilterView, theme: &Theme) -> Row<'a> {
    let dash = || "—".to_string();
    let state_level = if f.state == "converged" || f.state == "ok" {
        Level::Ok
    } else {
        Level::Warn
    };
    let bias = f
        .gyro_bias_dps
        .map_or_else(dash, |b| format!("{:+.2} {:+.2} {:+.2}", b[0], b[1], b[2]));
    let (acc, acc_level) = match f.accel_rejected {
        Some(e) => (format!("rej {e:.0}°"), Level::Warn),
        None => ("ok".into(), Level::Ok),
    };
    let (mag, mag_level) = match f.mag {
        Some((n, dip, _)) if f.mag_acquiring => (format!("{n:.0}µT {dip:.0}° ref?"), Level::Warn),
        Some((n, dip, true)) => (format!("{n:.0}µT {dip:.0}° DIST"), Level::Bad),
        Some((n, dip, false)) => (format!("{n:.0}µT {dip:.0}°"), Level::Ok),
        None => (dash(), Level::Ok),
    };
    let drift = f
        .heading_drift_deg
        .map_or_else(dash, |d| format!("{d:+.1}°"));
    Row::new(vec![
        Cell::from(f.segment.clone()),
        Cell::from(f.source.clone()),
        Cell::from(Span::styled(f.state.clone(), theme.level(state_level))),
        Cell::from(if f.at_rest { "rest" } else { "moving" }),
        Cell::from(bias),
        Cell::from(Span::styled(acc, theme.level(acc_level))),
        Cell::from(Span::styled(mag, theme.level(mag_level))),
        Cell::from(drift),
    ])
}

/// The heading-correction line: ` heading: elbow δ +3.1° ±0.4° (+0.9°/min) · shoulder ~2° `.
pub fn heading_line(h: &HeadingView) -> Option<(String, Level)> {
    if h.mode.is_empty() {
        return None;
    }
    let mut level = Level::Ok;
    let elbow = match (&h.elbow, h.mode.as_str()) {
        (_, "off" | "shoulder") => "elbow correction off".to_string(),
        (None, _) => "elbow correction starts at calibration".to_string(),
        (Some(e), _) => {
            let mut t = format!(
                "elbow δ {:+.1}° ±{:.1}° ({:+.1}°/min)",
                e.offset_deg, e.sigma_deg, e.drift_rate_deg_per_min
            );
            if e.needs_motion {
                t.push_str(": needs motion (bend the elbow, turn the forearm)");
                level = Level::Warn;
            }
            t
        }
    };
    let shoulder = h.shoulder.as_ref().map(|s| {
        if s.reset_due {
            level = Level::Warn;
        }
        match &s.filter {
            Some(f) => {
                if !f.tracking {
                    level = Level::Warn;
                }
                shoulder_filter_text(f)
            }
            None => format!(
                " · shoulder may have drifted ≤ {:.0}° (elevation unaffected)",
                s.bound_deg
            ),
        }
    });
    Some((
        format!(" heading: {elbow}{} ", shoulder.unwrap_or_default()),
        level,
    ))
}

/// The shoulder filter's part of the heading line:
/// ` · shoulder δ +1.2° ±0.8° tracking (rigid 40 centre 12 range 3, last rigid)`.
fn shoulder_filter_text(f: &crate::app::ShoulderFilterView) -> String {
    let advice = match f.state {
        "cannot see" => ": press h",
        "needs motion" => " (lean or turn the trunk, arm still)",
        _ => "",
    };
    let [rigid, centre, range] = f.updates;
    let last = f.last.map(|l| format!(", last {l}")).unwrap_or_default();
    format!(
        " · shoulder δ {:+.1}° ±{:.1}° {}{advice} (rigid {rigid} centre {centre} range {range}{last})",
        f.offset_deg, f.sigma_deg, f.state
    )
}

/// Every arm's heading line: the arm's alone, or with both arms each after its side
/// (`right: …  left: …`), at the worse level of the two.
fn heading_lines(app: &App) -> Option<(String, Level)> {
    if !app.both_arms() {
        return heading_line(&app.arm().heading);
    }
    let mut level = Level::Ok;
    let parts: Vec<String> = app
        .arms
        .iter()
        .filter_map(|a| {
            let (text, l) = heading_line(&a.heading)?;
            if l > level {
                level = l;
            }
            let text = text.trim().trim_start_matches("heading: ").to_string();
            Some(format!("{}: {text}", a.side))
        })
        .collect();
    (!parts.is_empty()).then(|| (format!(" heading {} ", parts.join(" │ ")), level))
}

/// Draw the filter table.
pub fn render(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let segments = super::health::segment_width(app.filters.iter().map(|f| f.segment.as_str()));
    let widths = [
        Constraint::Length(segments),
        Constraint::Length(9),
        Constraint::Length(12),
        Constraint::Length(6),
        Constraint::Length(17),
        Constraint::Length(8),
        Constraint::Length(14),
        Constraint::Length(7),
    ];
    let header = [
        "segment",
        "source",
        "filter",
        "motion",
        "gyro bias °/s",
        "accel",
        "mag |B| dip",
        "drift",
    ];
    let rows: Vec<Row> = app.filters.iter().map(|f| row(f, theme)).collect();
    let mut block = Block::bordered().title(Span::styled(" filters ", theme.accent()));
    if let Some((text, level)) = heading_lines(app) {
        block = block.title_bottom(Span::styled(text, theme.level(level)));
    }
    let table = Table::new(rows, widths)
        .header(Row::new(header).style(theme.dim()))
        .block(block);
    frame.render_widget(table, area);
}
