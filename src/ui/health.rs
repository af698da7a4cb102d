//! Sensor-health pane: one row per sensor (device id, segment, health), coloured against the
//! configured thresholds; on screens too short for the filter pane, a compact filter column
//! (source and state) takes its place. Sensors the device streams but the config does not map
//! get rows of their own (segment `unmapped`), so nothing that arrives is invisible. On screens
//! too small for the table, one compact line per sensor (id, segment, state, rate, age). Wide
//! screens add the quaternion, the calibration age and the board's wiring slot; the row of the
//! board identify mode names is shown reversed.
//!
//! Must not change the column set of the full table beyond adding columns at its end.

use ratatui::Frame;
use ratatui::layout::{Constraint, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::Span;
use ratatui::widgets::{Block, Cell, Row, Table};

mod boards;
mod compact;
mod hint;

pub use boards::{render as render_boards, rows as board_rows};

pub use compact::render_compact;
use hint::{absent_hint, fitting, single_sensor_hint, title};

use super::header::age;
use super::theme::{Level, Theme, level_above};
use crate::app::{App, FilterView, SensorState, SensorView, UNMAPPED};

/// Below this width the quaternion columns are dropped.
const QUAT_MIN_WIDTH: u16 = 100;
/// Width of the segment column: a one-arm body's names (`upper_arm`) fit; a two-arm body's
/// sided names (`upper_arm_right`) widen it, so the two arms' rows never read alike.
pub const SEGMENT_MIN_WIDTH: u16 = 9;
/// The segment column never grows beyond this.
pub const SEGMENT_MAX_WIDTH: u16 = 15;

/// The segment column's width for `names`.
pub fn segment_width<'a>(names: impl Iterator<Item = &'a str>) -> u16 {
    let longest = names.map(|n| n.chars().count()).max().unwrap_or(0);
    (longest as u16).clamp(SEGMENT_MIN_WIDTH, SEGMENT_MAX_WIDTH)
}
/// Unmapped sensors shown as rows at most; more are counted in the title.
pub const MAX_UNMAPPED_ROWS: usize = 3;

/// Sensor rows the pane draws: the mapped ones, then at most [`MAX_UNMAPPED_ROWS`] unmapped.
pub fn rows(app: &App) -> u16 {
    (app.sensors.len().max(1) + app.unmapped.len().min(MAX_UNMAPPED_ROWS)) as u16
}

fn state_level(s: SensorState) -> Level {
    match s {
        SensorState::Ok => Level::Ok,
        SensorState::Settling | SensorState::Absent => Level::Warn,
        SensorState::Stale | SensorState::Error => Level::Bad,
    }
}

/// Age of the latest sample in units that fit six columns: `830ms`, `12.3s`, `4 min`.
pub fn age_text(ms: f64) -> String {
    if ms < 1000.0 {
        format!("{ms:.0}ms")
    } else if ms < 60_000.0 {
        format!("{:.1}s", ms / 1000.0)
    } else {
        age(ms / 1000.0)
    }
}

/// The filter pane in one cell: `DMP ok`, `6D conv`, `9D init`, `9D rest`.
fn filter_cell(f: &FilterView) -> (String, Level) {
    let source = match f.source.as_str() {
        "host 6D" => "6D",
        "host 9D" => "9D",
        _ => "DMP",
    };
    let (state, level) = match f.state.as_str() {
        "converged" if f.at_rest => ("rest", Level::Ok),
        "converged" => ("conv", Level::Ok),
        "initialising" => ("init", Level::Warn),
        "ok" => ("ok", Level::Ok),
        "settling" => ("settl", Level::Warn),
        "absent" => ("—", Level::Warn),
        _ => ("err", Level::Bad),
    };
    let disturbed = f.mag.is_some_and(|m| m.2);
    let level = if disturbed { Level::Warn } else { level };
    (
        format!("{source} {state}{}", if disturbed { " mag!" } else { "" }),
        level,
    )
}

/// Which optional columns a table has.
#[derive(Clone, Copy)]
struct Columns {
    wide: bool,
    filter: bool,
}

fn rate_level(s: &SensorView, app: &App) -> Level {
    let th = &app.thresholds;
    let rate_frac = if s.nominal_rate_hz > 0.0 {
        s.rate_hz / s.nominal_rate_hz
    } else {
        1.0
    };
    level_above(-rate_frac, -th.rate_warn_fraction, -th.rate_bad_fraction)
}

fn age_level(s: &SensorView, app: &App) -> Level {
    let th = &app.thresholds;
    s.age_ms.map_or(Level::Bad, |a| {
        level_above(a, th.age_warn_ms, th.age_bad_ms)
    })
}

/// The id and segment cells; an unmapped sensor's are dimmed.
fn name_cells<'a>(s: &SensorView, theme: &Theme) -> [Cell<'a>; 2] {
    let style = if s.segment == UNMAPPED {
        theme.dim()
    } else {
        ratatui::style::Style::default()
    };
    [
        Cell::from(Span::styled(s.id.to_string(), style)),
        Cell::from(Span::styled(s.segment.clone(), style)),
    ]
}

fn row<'a>(s: &SensorView, app: &App, theme: &Theme, cols: Columns) -> Row<'a> {
    let th = &app.thresholds;
    let lost_pct = 100.0 * s.lost as f64 / (s.samples.max(1)) as f64;
    let cell = |text: String, level: Level| Cell::from(Span::styled(text, theme.level(level)));
    let age_text = s.age_ms.map_or("—".into(), age_text);
    let [id, segment] = name_cells(s, theme);
    let mut cells = vec![
        id,
        segment,
        cell(s.state.name().into(), state_level(s.state)),
        cell(format!("{:.0}", s.rate_hz), rate_level(s, app)),
        cell(
            s.lost.to_string(),
            level_above(lost_pct, th.lost_warn_percent, th.lost_bad_percent),
        ),
        cell(
            s.invalid.to_string(),
            if s.invalid > 0 {
                Level::Warn
            } else {
                Level::Ok
            },
        ),
        match s.age_ms {
            Some(_) => cell(
                format!("{:.4}", s.norm_error),
                level_above(s.norm_error, th.norm_warn, th.norm_bad),
            ),
            None => Cell::from("—"),
        },
        cell(age_text, age_level(s, app)),
    ];
    if cols.filter {
        cells.push(filter_cell_for(s, app, theme));
    }
    if cols.wide && s.segment != UNMAPPED {
        // No quaternion yet (an absent sensor) is a dash, not a zero rotation.
        cells.push(Cell::from(s.quat_wxyz.map_or("—".into(), |q| {
            format!("{:+.3} {:+.3} {:+.3} {:+.3}", q[0], q[1], q[2], q[3])
        })));
        cells.push(Cell::from(s.calibrated_ago_s.map_or("—".into(), age)));
        cells.push(Cell::from(s.slot.clone().unwrap_or_else(|| "—".into())));
    }
    let identified = app.setup.identified.as_ref().is_some_and(|n| n.id == s.id);
    let row = Row::new(cells);
    if identified {
        row.style(Style::new().add_modifier(Modifier::REVERSED))
    } else {
        row
    }
}

/// The compact filter cell of a sensor (`—` for an unmapped or unfiltered one).
fn filter_cell_for<'a>(s: &SensorView, app: &App, theme: &Theme) -> Cell<'a> {
    let f = app.filters.iter().find(|f| f.segment == s.segment);
    let (text, level) = match f {
        Some(f) => filter_cell(f),
        None if s.segment == UNMAPPED => ("—".into(), Level::Ok),
        None => ("—".into(), Level::Warn),
    };
    Cell::from(Span::styled(text, theme.level(level)))
}

/// Every sensor row to draw: mapped, then the first unmapped ones.
fn shown(app: &App) -> impl Iterator<Item = &SensorView> {
    app.sensors
        .iter()
        .chain(app.unmapped.iter().take(MAX_UNMAPPED_ROWS))
}

/// Draw the health table (the filter pane is shown separately).
pub fn render(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    render_with(frame, area, app, theme, false);
}

/// Draw the health table; with `filter_column`, a compact filter-status column too (for
/// screens without room for the filter pane).
pub fn render_with(frame: &mut Frame, area: Rect, app: &App, theme: &Theme, filter_column: bool) {
    let cols = Columns {
        wide: area.width >= QUAT_MIN_WIDTH,
        filter: filter_column,
    };
    let mut header = vec![
        "id", "segment", "state", "Hz", "lost", "inval", "|q|-1", "age",
    ];
    let mut widths = vec![
        Constraint::Length(3),
        Constraint::Length(segment_width(shown(app).map(|s| s.segment.as_str()))),
        Constraint::Length(8),
        Constraint::Length(4),
        Constraint::Length(6),
        Constraint::Length(5),
        Constraint::Length(7),
        Constraint::Length(6),
    ];
    if cols.filter {
        header.push("filter");
        widths.push(Constraint::Length(12));
    }
    if cols.wide {
        header.extend(["quaternion w x y z", "calib", "slot"]);
        widths.extend([
            Constraint::Length(27),
            Constraint::Length(7),
            Constraint::Length(8),
        ]);
    }
    let rows: Vec<Row> = shown(app).map(|s| row(s, app, theme, cols)).collect();
    let mut block = Block::bordered().title(Span::styled(title(app), theme.accent()));
    let hint = single_sensor_hint(app)
        .and_then(|h| fitting(&h, area.width))
        .map(str::to_string)
        .or_else(|| absent_hint(app, area.width));
    if let Some(h) = hint {
        block = block.title_bottom(Span::styled(h, theme.level(Level::Warn)));
    }
    let table = Table::new(rows, widths)
        .header(Row::new(header).style(theme.dim()))
        .block(block);
    frame.render_widget(table, area);
}
