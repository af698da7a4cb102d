//! Rendering: `render(frame, &App)` draws the whole monitor. Pure: no I/O, no state changes.
//!
//! Layout (top to bottom), and the order in which panes collapse on small terminals:
//! ```text
//! ┌ header: source · link · rate · REC · calibration · heading ────────────────┐
//! │ sensor health (one row per sensor)                                          │
//! │ filter status            (hidden below 34 rows)                             │
//! │ joint angles + ROM   │ stick figure (front/side/top/3D)                     │
//! │ history chart        │   (chart hidden below 8 spare rows)                  │
//! │ log                      (toggle `l`; hidden below 30 rows)                 │
//! └ footer: key hints / message ────────────────────────────────────────────────┘
//! ```
//! Collapse order as the terminal shrinks: log, then filter pane (its state moves into a compact
//! column of the health table), then history chart, then the quaternion columns of the health
//! table (below 100 columns). At 80×24 the header, health (with filter state), angles, figure
//! and footer all remain; the header drops whole fields, least important first (link and its
//! reason, REC and FROZEN last). Below 30 rows `l` swaps the log in for the figure (or for the
//! angles when no figure fits). When the table does not fit (narrower than 64 columns or too
//! short), the sensors become one compact line each (id, segment, state, rate, age), so at 40×12
//! every sensor is still on screen. Overlays (calibration, questions) are centred on the panes
//! below the sensors, or on everything below the header when those are too short.

pub mod angles;
pub mod figure;
pub mod filter;
pub mod header;
pub mod health;
pub mod help;
pub mod log;
pub mod popup;
pub mod setup;
pub mod theme;

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};

use crate::app::App;
pub use theme::Theme;

/// Rows below which the log pane is hidden.
pub const LOG_MIN_ROWS: u16 = 30;
/// Rows below which the filter pane is hidden.
pub const FILTER_MIN_ROWS: u16 = 34;
/// Height of the log pane.
const LOG_ROWS: u16 = 8;
/// Rows the angles and figure need for the full layout; with fewer the sensors go compact.
const MAIN_MIN_ROWS: u16 = 8;
/// Narrower than this the sensor table goes compact (its columns would be cut).
pub const FULL_TABLE_WIDTH: u16 = 64;
/// A figure narrower than this is not drawn (the angles take the width).
const MIN_FIGURE_COLS: u16 = 16;
/// Rows an overlay needs inside the main panes; with fewer it uses everything below the header.
const OVERLAY_MIN_ROWS: u16 = 10;

/// The areas of the main screen for a terminal of `area`'s size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Areas {
    /// Header line.
    pub header: Rect,
    /// Sensor health table.
    pub health: Rect,
    /// The health table is in its compact form (one line per sensor, no column titles).
    pub compact: bool,
    /// Filter status table (zero-height when collapsed).
    pub filter: Rect,
    /// Joint angles (table + chart); empty when the log took its place.
    pub angles: Rect,
    /// Stick figure; empty when it does not fit or the log took its place.
    pub figure: Rect,
    /// Log (empty when hidden): below the panes, or swapped in for one on small screens.
    pub log: Rect,
    /// Where overlays are centred.
    pub overlay: Rect,
    /// Footer line.
    pub footer: Rect,
}

/// Where the log goes, as the operator last toggled it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LogToggle {
    /// Below the panes, on screens of at least [`LOG_MIN_ROWS`].
    pub below: bool,
    /// In place of a pane, on smaller screens.
    pub swapped: bool,
}

/// The main panes side by side: (angles, figure); the figure is empty when too narrow.
fn split_main(main: Rect) -> (Rect, Rect) {
    let mut left = (main.width * 11 / 20).clamp(40.min(main.width), 70);
    if main.width - left < MIN_FIGURE_COLS {
        left = main.width;
    }
    let [angles, figure] =
        Layout::horizontal([Constraint::Length(left), Constraint::Fill(1)]).areas(main);
    (angles, figure)
}

/// Compute the layout for `sensor_rows` rows of sensors.
pub fn areas(area: Rect, sensor_rows: u16, log: LogToggle) -> Areas {
    areas_with_boards(area, sensor_rows, 0, log)
}

/// Compute the layout for `sensor_rows` rows of sensors and a boards box of `board_rows` rows
/// under them (in the health area; 0 = none).
pub fn areas_with_boards(area: Rect, sensor_rows: u16, board_rows: u16, log: LogToggle) -> Areas {
    let table_rows = sensor_rows + 3;
    let health_rows = table_rows + board_rows;
    let compact = area.width < FULL_TABLE_WIDTH || area.height < health_rows + MAIN_MIN_ROWS + 2;
    let tall = area.height >= LOG_MIN_ROWS;
    let rows = |on: bool, n: u16| Constraint::Length(if on { n } else { 0 });
    let [header, health, filter, main, below, footer] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(if compact {
            sensor_rows + 1
        } else {
            health_rows
        }),
        rows(area.height >= FILTER_MIN_ROWS, table_rows),
        Constraint::Fill(1),
        rows(log.below && tall, LOG_ROWS),
        Constraint::Length(1),
    ])
    .areas(area);
    let (mut angles, mut figure) = split_main(main);
    let mut log_area = below;
    if log.swapped && !tall {
        let pane = if figure.width > 0 {
            &mut figure
        } else {
            &mut angles
        };
        log_area = std::mem::take(pane);
    }
    let body_rows = footer.y.saturating_sub(header.bottom());
    let body = Rect::new(area.x, header.bottom(), area.width, body_rows);
    Areas {
        header,
        health,
        compact,
        filter,
        angles,
        figure,
        log: log_area,
        overlay: if main.height >= OVERLAY_MIN_ROWS {
            main
        } else {
            body
        },
        footer,
    }
}

/// Draw the whole monitor from `app`.
pub fn render(frame: &mut Frame, app: &App) {
    let theme = Theme::new(app.color);
    let toggle = LogToggle {
        below: app.show_log,
        swapped: app.log_swapped,
    };
    // The boards box goes under the sensors table, where the full table fits.
    let boards = health::board_rows(app);
    let mut a = areas_with_boards(frame.area(), health::rows(app), boards, toggle);
    if a.compact && boards > 0 {
        a = areas(frame.area(), health::rows(app), toggle);
    }
    header::render(frame, a.header, app, &theme);
    if a.compact {
        health::render_compact(frame, a.health, app, &theme);
    } else {
        let boards = if a.health.height > boards { boards } else { 0 };
        let [sensors, board_box] =
            Layout::vertical([Constraint::Fill(1), Constraint::Length(boards)]).areas(a.health);
        health::render_with(frame, sensors, app, &theme, a.filter.height == 0);
        if boards > 0 {
            health::render_boards(frame, board_box, app, &theme);
        }
    }
    if a.filter.height > 0 {
        filter::render(frame, a.filter, app, &theme);
    }
    // Without a figure pane the angles pane says why there is no data (their values are old).
    let no_data = figure::no_data_reason(app).filter(|_| a.figure.is_empty());
    match no_data {
        Some(why) if !a.angles.is_empty() => {
            figure::render_no_data(frame, a.angles, " joint angles ", why, &theme);
        }
        _ if !a.angles.is_empty() => angles::render(frame, a.angles, app, &theme),
        _ => {}
    }
    if !a.figure.is_empty() {
        figure::render(frame, a.figure, app, &theme);
    }
    if !a.log.is_empty() {
        log::render(frame, a.log, &theme);
    }
    help::render_footer(frame, a.footer, app, &theme);
    if let Some(g) = &app.calibration.guided {
        popup::render_guided(frame, a.overlay, g, &theme);
    } else if let Some(o) = &app.setup.overlay {
        setup::render(frame, a.overlay, o, &theme);
    }
    if app.confirm_tpose {
        popup::render_tpose_question(frame, a.overlay, &theme);
    }
    if app.show_help {
        help::render_help(frame, frame.area(), app, &theme);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHOWN: LogToggle = LogToggle {
        below: true,
        swapped: false,
    };
    const SWAPPED: LogToggle = LogToggle {
        below: false,
        swapped: true,
    };

    #[test]
    fn l_puts_the_log_somewhere_at_every_size() {
        for (w, h) in [(40, 12), (60, 20), (80, 24), (120, 40), (200, 60)] {
            let area = Rect::new(0, 0, w, h);
            let shown = areas(area, 3, SHOWN);
            let swapped = areas(area, 3, SWAPPED);
            assert_ne!(
                shown.log.is_empty(),
                swapped.log.is_empty(),
                "{w}x{h}: `l` changes nothing"
            );
            for a in [shown, swapped] {
                assert!(a.health.height >= 4, "{w}x{h}: sensors squeezed: {a:?}");
                assert!(!a.angles.is_empty() || !a.log.is_empty(), "{w}x{h}");
                for r in [a.health, a.angles, a.figure, a.log, a.footer] {
                    assert!(area.contains(r.as_position()) || r.is_empty(), "{w}x{h}");
                }
            }
        }
    }
}
