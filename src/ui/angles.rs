//! Joint-angle pane: the five clinical angles with validity and range of motion, and a short
//! history chart of elbow flexion and shoulder elevation.
//!
//! An angle that is undefined right now (the plane of elevation while the arm hangs or points
//! straight up) is dimmed with a `?`, explained on the pane's bottom border; its right end
//! shows the drift-free inclinations of upper arm and forearm (from the vertical) when there
//! is room. Without angles the
//! pane says why: segments the config does not map, or no calibration yet. While a mapped
//! sensor is silent, the title says which one (its segment's last orientation is held).
//! Too short for borders (40×12), the table keeps a title line and drops range of motion.
//!
//! With both arms the table has a column per arm and their difference (`R−L`, the asymmetry a
//! clinician compares), then each arm's range of motion where the width allows (from 70
//! columns), and the chart draws both elbows. What degrades first as the pane shrinks: the
//! simulator's truth, the ranges of motion, the full angle names; the two arms and their
//! difference stay.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Axis, Block, Borders, Cell, Chart, Dataset, GraphType, Paragraph, Row, Table,
};

use super::theme::{Level, Theme};
use crate::app::{ANGLE_NAMES, AngleReading, App, HISTORY_S};

/// Below this pane width the angle names are abbreviated.
const NARROW_WIDTH: u16 = 60;
/// Abbreviated names, in [`ANGLE_NAMES`] order.
const SHORT_NAMES: [&str; 5] = ["sh plane", "sh elev", "sh rot", "elbow", "forearm"];

/// Range-of-motion text; a dash until a valid value has been seen.
fn rom(r: &AngleReading) -> String {
    if r.min_deg == 0.0 && r.max_deg == 0.0 && !r.valid {
        "      —".into()
    } else {
        format!("{:>6.1} … {:<6.1}", r.min_deg, r.max_deg)
    }
}

/// Columns the chart's border and y labels take.
const CHART_AXIS_COLS: u16 = 7;

/// Rows the chart needs to be worth drawing.
const CHART_MIN_ROWS: u16 = 6;
/// Rows of the bordered table: borders, column titles and the five angles.
const TABLE_ROWS: u16 = ANGLE_NAMES.len() as u16 + 3;
/// Below this pane width the range of motion is dropped.
const ROM_MIN_WIDTH: u16 = 44;

/// The explanation of a `?`, longest first.
const UNDEFINED_LEGEND: [&str; 2] = [
    " ? = plane undefined: arm near vertical ",
    " ? = undefined now ",
];

/// The pane title, naming mapped sensors that are silent.
fn title(app: &App) -> (String, bool) {
    let silent = app.silent_segments();
    let text = match silent.as_slice() {
        _ if app.arms.iter().all(|a| a.angles.is_none()) => {
            return (" joint angles ".into(), false);
        }
        [] => return (" joint angles ".into(), false),
        _ if app.no_data() => " joint angles: no data, last values ".into(),
        [one] => format!(" joint angles: no data from {one} "),
        many => format!(" joint angles: no data from {} sensors ", many.len()),
    };
    (text, true)
}

/// Draw the angle table and, if there is room, the history chart.
pub fn render(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let table_rows = TABLE_ROWS.min(area.height);
    let chart_rows = area.height.saturating_sub(table_rows);
    let [table_area, chart_area] = Layout::vertical([
        Constraint::Length(table_rows),
        Constraint::Length(if chart_rows >= CHART_MIN_ROWS {
            chart_rows
        } else {
            0
        }),
    ])
    .areas(area);
    render_table(frame, table_area, app, theme);
    if chart_area.height > 0 {
        render_chart(frame, chart_area, app, theme);
    }
}

/// Why there are no angles, as lines for the pane.
fn no_angles(app: &App, theme: &Theme) -> Vec<Line<'static>> {
    let warn = theme.level(Level::Warn);
    if !app.missing_segments.is_empty() {
        return vec![
            Line::styled(" no joint angles:", warn),
            Line::from(format!(
                " nothing mapped to {}",
                app.missing_segments.join(", ")
            )),
            Line::from(" map it with [[sensor]] in the config"),
            Line::styled(" (the list replaces the defaults)", theme.dim()),
        ];
    }
    vec![
        Line::styled(" not calibrated", warn),
        Line::from(" press c: T-pose, then N-pose"),
    ]
}

/// Which columns the table has at its width and height.
#[derive(Clone, Copy)]
struct Columns {
    /// No borders and no column titles (short panes).
    compact: bool,
    /// Abbreviated angle names.
    narrow: bool,
    /// Range of motion shown.
    rom: bool,
    /// Simulator truth shown.
    truth: bool,
}

/// The pane's block: the title (warning style while a sensor is silent), and the `?` legend
/// when some angle is undefined.
fn block(app: &App, area: Rect, compact: bool, theme: &Theme) -> Block<'static> {
    let (title, silent) = title(app);
    let style = if silent {
        theme.level(Level::Warn)
    } else {
        theme.accent()
    };
    let block = if compact {
        Block::new().borders(Borders::TOP)
    } else {
        Block::bordered()
    }
    .title(Span::styled(title, style));
    let undefined = app
        .arms
        .iter()
        .filter_map(|a| a.angles.as_ref())
        .any(|a| a.readings.iter().any(|r| !r.valid));
    let legend = UNDEFINED_LEGEND
        .iter()
        .find(|l| l.chars().count() + 2 <= usize::from(area.width))
        .filter(|_| undefined);
    let used = legend.map_or(0, |l| l.chars().count());
    let block = match legend.map(|l| Span::styled(*l, theme.dim())) {
        Some(l) if compact => block.title(Line::from(l).right_aligned()),
        Some(l) => block.title_bottom(l),
        None => block,
    };
    match inclination_text(app) {
        Some(t) if !compact && used + t.chars().count() + 4 <= usize::from(area.width) => {
            block.title_bottom(Line::from(Span::styled(t, theme.dim())).right_aligned())
        }
        _ => block,
    }
}

/// The drift-free inclinations (long axes from the vertical) of every calibrated arm:
/// ` incl upper arm 32° forearm 85° `, with both arms ` incl R 32°/85° L 30°/80° `.
fn inclination_text(app: &App) -> Option<String> {
    let arms: Vec<(char, [f64; 2])> = app
        .arms
        .iter()
        .filter_map(|a| {
            let side = a.side.name().chars().next()?.to_ascii_uppercase();
            Some((side, a.angles.as_ref()?.inclination_deg?))
        })
        .collect();
    match arms.as_slice() {
        [] => None,
        [(_, [u, f])] if !app.both_arms() => {
            Some(format!(" incl upper arm {u:.0}° forearm {f:.0}° "))
        }
        arms => Some(
            arms.iter().fold(" incl".to_string(), |t, (side, [u, f])| {
                format!("{t} {side} {u:.0}°/{f:.0}°")
            }) + " ",
        ),
    }
}

fn angle_row<'a>(
    name: &'a str,
    r: &AngleReading,
    truth: Option<f64>,
    l: Columns,
    theme: &Theme,
) -> Row<'a> {
    let value = if r.valid {
        Span::raw(format!("{:>7.1}°", r.value_deg))
    } else {
        Span::styled(format!("{:>7.1}?", r.value_deg), theme.dim())
    };
    let mut cells = vec![Cell::from(name), Cell::from(value)];
    if l.rom {
        cells.push(Cell::from(Span::styled(rom(r), theme.dim())));
    }
    if let Some(t) = truth.filter(|_| l.truth) {
        cells.push(Cell::from(Span::styled(format!("{t:>7.1}"), theme.dim())));
    }
    Row::new(cells)
}

fn render_table(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let compact = area.height < TABLE_ROWS;
    let block = block(app, area, compact, theme);
    if app.arms.iter().all(|a| a.angles.is_none()) {
        let mut lines = no_angles(app, theme);
        if !compact {
            lines.insert(0, Line::from(""));
        }
        frame.render_widget(Paragraph::new(lines).block(block), area);
        return;
    }
    if app.both_arms() {
        return render_both(frame, area, app, block, compact, theme);
    }
    let arm = app.arm();
    let Some(angles) = &arm.angles else {
        return;
    };
    let l = Columns {
        compact,
        narrow: area.width < NARROW_WIDTH,
        rom: area.width >= ROM_MIN_WIDTH,
        truth: arm.truth.is_some() && !compact,
    };
    let names = if l.narrow { SHORT_NAMES } else { ANGLE_NAMES };
    let rows = names
        .iter()
        .zip(&angles.readings)
        .enumerate()
        .map(|(i, (name, r))| angle_row(name, r, arm.truth.map(|t| t[i]), l, theme));
    let mut header = vec!["", "now"];
    let mut widths = vec![
        Constraint::Length(if l.narrow { 8 } else { 19 }),
        Constraint::Length(9),
    ];
    if l.rom {
        header.push(if l.narrow { "ROM" } else { "range of motion" });
        widths.push(Constraint::Length(16));
    }
    if l.truth {
        header.push("    sim");
        widths.push(Constraint::Length(8));
    }
    let mut table = Table::new(rows, widths).block(block);
    if !l.compact {
        table = table.header(Row::new(header).style(theme.dim()));
    }
    frame.render_widget(table, area);
}

/// Minimum width for each arm's range of motion beside the two arms and their difference.
const BOTH_ROM_MIN_WIDTH: u16 = 70;

/// A value cell: the reading, or `—` without one (that arm is not calibrated or silent).
fn value_cell(r: Option<&AngleReading>, theme: &Theme) -> Cell<'static> {
    match r {
        Some(r) if r.valid => Cell::from(format!("{:>7.1}°", r.value_deg)),
        Some(r) => Cell::from(Span::styled(format!("{:>7.1}?", r.value_deg), theme.dim())),
        None => Cell::from(Span::styled("      —", theme.dim())),
    }
}

/// Both arms side by side: each angle of the right and the left arm, their difference, and
/// each arm's range of motion when the pane is wide enough.
fn render_both(
    frame: &mut Frame,
    area: Rect,
    app: &App,
    block: Block<'static>,
    compact: bool,
    theme: &Theme,
) {
    let narrow = area.width < NARROW_WIDTH;
    let rom = area.width >= BOTH_ROM_MIN_WIDTH;
    let names = if narrow { SHORT_NAMES } else { ANGLE_NAMES };
    let readings: Vec<Option<&[AngleReading; 5]>> = app
        .arms
        .iter()
        .map(|a| a.angles.as_ref().map(|v| &v.readings))
        .collect();
    let rows = names.iter().enumerate().map(|(i, name)| {
        let at = |k: usize| readings.get(k).copied().flatten().map(|r| &r[i]);
        let mut cells = vec![
            Cell::from(*name),
            value_cell(at(0), theme),
            value_cell(at(1), theme),
        ];
        let diff = match (at(0), at(1)) {
            (Some(r), Some(l)) if r.valid && l.valid => {
                Cell::from(format!("{:>+7.1}°", r.value_deg - l.value_deg))
            }
            _ => Cell::from(Span::styled("      —", theme.dim())),
        };
        cells.push(diff);
        if rom {
            for k in 0..2 {
                let text = at(k).map_or("      —".into(), rom_text);
                cells.push(Cell::from(Span::styled(text, theme.dim())));
            }
        }
        Row::new(cells)
    });
    let side = |k: usize| app.arms.get(k).map_or("", |a| a.side.name());
    let mut header = vec![
        "".to_string(),
        format!("{:>8}", side(0)),
        format!("{:>8}", side(1)),
    ];
    header.push("     R−L".into());
    let mut widths = vec![
        Constraint::Length(if narrow { 8 } else { 19 }),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
    ];
    if rom {
        header.push(format!("{} range", side(0)));
        header.push(format!("{} range", side(1)));
        widths.extend([Constraint::Length(16), Constraint::Length(16)]);
    }
    let mut table = Table::new(rows, widths).block(block);
    if !compact {
        table = table.header(Row::new(header).style(theme.dim()));
    }
    frame.render_widget(table, area);
}

/// Range-of-motion text of one reading.
fn rom_text(r: &AngleReading) -> String {
    rom(r)
}

fn render_chart(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let series =
        |h: &crate::app::History| -> Vec<(f64, f64)> { h.points.iter().copied().collect() };
    let first = app.arm();
    // Both arms: both elbows; one arm: its elbow and its shoulder elevation.
    let (a, b, names) = match app.arms.as_slice() {
        [r, l, ..] => (
            series(&r.elbow_history),
            series(&l.elbow_history),
            [
                format!("{} elbow flexion", r.side),
                format!("{} elbow flexion", l.side),
            ],
        ),
        _ => (
            series(&first.elbow_history),
            series(&first.elevation_history),
            [
                "elbow flexion".to_string(),
                "shoulder elevation".to_string(),
            ],
        ),
    };
    // The newest point, not the clock: a frozen display keeps a still chart. Snapped to one
    // column so the whole chart shifts by whole cells (a sub-cell scroll repaints every cell,
    // most of a frame's terminal bytes over SSH).
    let newest = first.elbow_history.points.back().map_or(app.now_s, |p| p.0);
    let step = HISTORY_S / f64::from(area.width.saturating_sub(CHART_AXIS_COLS).max(1));
    let t1 = (newest / step).ceil() * step;
    let t0 = t1 - HISTORY_S;
    let [n0, n1] = names;
    let datasets = vec![
        Dataset::default()
            .name(n0)
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(theme.level(Level::Ok).fg(theme.series(0)))
            .data(&a),
        Dataset::default()
            .name(n1)
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(theme.level(Level::Ok).fg(theme.series(1)))
            .data(&b),
    ];
    let chart = Chart::new(datasets)
        .block(Block::bordered().title(Span::styled(" last 10 s ", theme.accent())))
        .x_axis(Axis::default().bounds([t0, t1]))
        .y_axis(
            Axis::default()
                .bounds([0.0, 180.0])
                .labels(["0°", "90°", "180°"])
                .style(theme.dim()),
        );
    frame.render_widget(chart, area);
}
