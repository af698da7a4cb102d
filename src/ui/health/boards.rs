//! The wireless boards under the sensors: one row per board (address, state, sensors, rate,
//! lost frames, round trip, latency, clock offset and drift, RSSI, battery, a note), a conflict
//! of sensor ids at its foot, and what the UDP socket dropped in its title. Shown only for a
//! link with several boards, and only where the full table fits.
//!
//! Owns the boards box's columns and wording of its title lines. Must not change the columns of
//! the sensors table nor read anything but the view model.

use ratatui::Frame;
use ratatui::layout::{Constraint, Rect};
use ratatui::text::Span;
use ratatui::widgets::{Block, Cell, Row, Table};

use crate::app::{App, BoardRow};
use crate::ui::theme::{Level, Theme, level_above};

/// Board rows drawn at most.
pub const MAX_BOARD_ROWS: usize = 8;

/// Rows the boards box needs (borders and column titles included); 0 without boards.
pub fn rows(app: &App) -> u16 {
    match app.boards.rows.len() {
        0 => 0,
        n => n.min(MAX_BOARD_ROWS) as u16 + 3,
    }
}

fn state_level(state: &str) -> Level {
    match state {
        "live" => Level::Ok,
        "stale" | "moved" => Level::Warn,
        _ => Level::Bad,
    }
}

fn opt<T>(v: Option<T>, f: impl Fn(T) -> String) -> String {
    v.map_or_else(|| "—".into(), f)
}

fn cells<'a>(b: &BoardRow, app: &App, theme: &Theme) -> Vec<Cell<'a>> {
    let th = &app.thresholds;
    let lost_pct = 100.0 * b.lost_frames as f64 / (b.frames + b.lost_frames).max(1) as f64;
    let styled = |t: String, l: Level| Cell::from(Span::styled(t, theme.level(l)));
    vec![
        Cell::from(b.name.clone()),
        styled(b.state.clone(), state_level(&b.state)),
        Cell::from(b.sensors.clone()),
        Cell::from(format!("{:.0}", b.rate_hz)),
        styled(
            b.lost_frames.to_string(),
            level_above(lost_pct, th.lost_warn_percent, th.lost_bad_percent),
        ),
        Cell::from(opt(b.rtt_ms, |r| format!("{r:.1}"))),
        Cell::from(opt(b.latency_ms, |r| format!("{r:.1}"))),
        Cell::from(opt(b.offset_s, |o| format!("{o:+.3}"))),
        Cell::from(opt(b.drift_ppm, |d| format!("{d:+.0}"))),
        Cell::from(opt(b.rssi_dbm, |r| r.to_string())),
        Cell::from(opt(b.battery_mv, |v| format!("{:.2}", f64::from(v) / 1e3))),
        styled(
            b.note.clone().unwrap_or_default(),
            if b.bad { Level::Bad } else { Level::Warn },
        ),
    ]
}

/// Draw the boards box into `area`.
pub fn render(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let header = [
        "board", "state", "ids", "Hz", "lost", "rtt ms", "lat ms", "offset s", "ppm", "dBm", "V",
        "",
    ];
    let widths = [
        Constraint::Length(21),
        Constraint::Length(6),
        Constraint::Length(7),
        Constraint::Length(4),
        Constraint::Length(5),
        Constraint::Length(6),
        Constraint::Length(6),
        Constraint::Length(10),
        Constraint::Length(5),
        Constraint::Length(4),
        Constraint::Length(5),
        Constraint::Fill(1),
    ];
    let rows: Vec<Row> = app
        .boards
        .rows
        .iter()
        .take(MAX_BOARD_ROWS)
        .map(|b| Row::new(cells(b, app, theme)))
        .collect();
    let title = match app.boards.udp_dropped {
        Some((n, refused)) if n > 0 => {
            format!(" boards · {n} datagrams dropped ({refused} not allowed) ")
        }
        _ => " boards ".into(),
    };
    let mut block = Block::bordered().title(Span::styled(title, theme.accent()));
    if let Some(c) = app.boards.conflicts.first() {
        let without_advice = c.split(": give").next().unwrap_or(c);
        let text = [
            format!(" {c} "),
            format!(" {without_advice} "),
            " a sensor id is sent by two boards ".to_string(),
        ]
        .into_iter()
        .find(|t| t.chars().count() + 2 <= usize::from(area.width))
        .unwrap_or_default();
        block = block.title_bottom(Span::styled(text, theme.level(Level::Bad)));
    }
    let table = Table::new(rows, widths)
        .header(Row::new(header).style(theme.dim()))
        .block(block);
    frame.render_widget(table, area);
}
