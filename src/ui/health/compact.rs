//! The sensors pane on screens too small for its table: a title line, then one line per sensor
//! (id, segment, state, rate, age; the filter state too when there is room; with both arms'
//! sided names on a narrow screen, the age gives way).

use ratatui::Frame;
use ratatui::layout::{Constraint, Rect};
use ratatui::text::Span;
use ratatui::widgets::{Block, Borders, Cell, Row, Table};

use super::{
    age_level, age_text, filter_cell_for, fitting, name_cells, rate_level, shown,
    single_sensor_hint, state_level, title,
};
use crate::app::App;
use crate::ui::theme::{Level, Theme};

/// Compact rows carry the filter cell from this pane width on.
const COMPACT_FILTER_WIDTH: u16 = 50;

/// One compact line per sensor under a title line: for screens too small for the table.
pub fn render_compact(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let with_filter = area.width >= COMPACT_FILTER_WIDTH;
    let segment_w = super::segment_width(shown(app).map(|s| s.segment.as_str()));
    // The sided names of two arms first: the age gives way when both do not fit.
    let with_age = 3 + segment_w + 8 + 6 + 6 + 4 <= area.width;
    let rows: Vec<Row> = shown(app)
        .map(|s| {
            let [id, segment] = name_cells(s, theme);
            let styled = |t: String, l: Level| Cell::from(Span::styled(t, theme.level(l)));
            let mut cells = vec![
                id,
                segment,
                styled(s.state.name().into(), state_level(s.state)),
                styled(format!("{:>3.0} Hz", s.rate_hz), rate_level(s, app)),
            ];
            if with_age {
                cells.push(styled(
                    s.age_ms.map_or("—".into(), age_text),
                    age_level(s, app),
                ));
            }
            if with_filter {
                cells.push(filter_cell_for(s, app, theme));
            }
            Row::new(cells)
        })
        .collect();
    let mut widths = vec![
        Constraint::Length(3),
        Constraint::Length(segment_w),
        Constraint::Length(8),
        Constraint::Length(6),
    ];
    if with_age {
        widths.push(Constraint::Length(6));
    }
    if with_filter {
        widths.push(Constraint::Length(12));
    }
    let hint = single_sensor_hint(app).and_then(|h| fitting(&h, area.width));
    let title = hint.map_or_else(|| title(app), str::to_string);
    let style = if hint.is_some() {
        theme.level(Level::Warn)
    } else {
        theme.accent()
    };
    let block = Block::new()
        .borders(Borders::TOP)
        .title(Span::styled(title, style));
    frame.render_widget(Table::new(rows, widths).block(block), area);
}
