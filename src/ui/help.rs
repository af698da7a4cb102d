//! Footer key hints and the help overlay, both generated from [`crate::keymap::HELP`].
//!
//! The footer shows the keys that fit, most important first (in replay, the replay keys; on a
//! live source, recording), in the table's order. The help overlay lists every key: one column
//! when it fits (long descriptions wrapped), two columns on wide but short screens, else a
//! dense `key label` list. Must not bind keys: the keymap does.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::Style;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Clear, Paragraph};

use super::popup::{centered, wrap};
use super::theme::{Level, Theme};
use crate::app::App;
use crate::keymap::{HELP, KeyHelp};

/// Columns between the help's key column and its text, and between two help columns.
const GAP: usize = 2;
/// A help column with less room than this for its text is not worth reading.
const MIN_TEXT_COLS: usize = 16;
/// Largest number of help columns tried.
const MAX_COLUMNS: usize = 2;

/// Columns one footer hint takes: ` k label`.
fn hint_width(k: &KeyHelp) -> usize {
    Line::raw(format!(" {} {}", k.glyph, k.short)).width()
}

/// The keys the footer shows in `cols` columns: the lowest ranks that fit (stopping at the first
/// that does not, so a less important key never displaces a more important one), in table order.
/// While `recording`, keys rank as they do then (the marker key moves up).
pub fn footer_keys(replay: bool, recording: bool, cols: usize) -> Vec<&'static KeyHelp> {
    let mut order: Vec<(usize, &KeyHelp)> = HELP
        .iter()
        .enumerate()
        .filter(|(_, k)| k.context.applies(replay))
        .collect();
    let rank = |k: &KeyHelp| match k.rank_recording {
        Some(r) if recording => r,
        _ => k.rank,
    };
    order.sort_by_key(|(i, k)| (rank(k), *i));
    let mut used = 0;
    let mut kept = Vec::new();
    for (i, k) in order {
        used += hint_width(k);
        if used > cols {
            break;
        }
        kept.push((i, k));
    }
    kept.sort_by_key(|(i, _)| *i);
    kept.into_iter().map(|(_, k)| k).collect()
}

/// `text` cut to `cols` columns with `…` when longer (the whole text is in the log).
fn ellipsis(text: &str, cols: usize) -> String {
    if Line::raw(text).width() <= cols {
        return text.to_string();
    }
    let kept: String = text.chars().take(cols.saturating_sub(1)).collect();
    format!("{kept}…")
}

/// Draw the footer: a message if there is one, else key hints.
pub fn render_footer(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let line = match &app.message {
        Some(m) => Line::styled(
            ellipsis(m, usize::from(area.width)),
            theme.level(Level::Warn),
        ),
        None => {
            let mut spans = Vec::new();
            for k in footer_keys(app.replay, app.recording.is_some(), usize::from(area.width)) {
                spans.push(Span::styled(format!(" {}", k.glyph), theme.accent()));
                spans.push(Span::raw(format!(" {}", k.short)));
            }
            Line::from(spans)
        }
    };
    frame.render_widget(Paragraph::new(line), area);
}

/// Width of the key column.
fn key_cols() -> usize {
    HELP.iter()
        .map(|k| Line::raw(k.keys).width())
        .max()
        .unwrap_or(0)
}

/// One help entry as lines: the key right-aligned, its text wrapped beside it.
fn entry(k: &KeyHelp, text_cols: usize, style: Style) -> Vec<Line<'static>> {
    let kw = key_cols();
    wrap(k.long, text_cols)
        .into_iter()
        .enumerate()
        .map(|(i, l)| {
            let key = if i == 0 { k.keys } else { "" };
            Line::from(vec![
                Span::styled(format!(" {key:>kw$}{:GAP$}", ""), style),
                Span::raw(l),
            ])
        })
        .collect()
}

/// The help in `columns` columns of `text_cols` text each, if each entry is readable.
/// Style of a key in the help: highlighted where it works now, dimmed where it does not
/// (replay keys on a live source, recording keys in a replay).
fn key_style(k: &KeyHelp, replay: bool, theme: &Theme) -> Style {
    if k.context.applies(replay) {
        theme.accent()
    } else {
        theme.dim()
    }
}

fn columns(
    n: usize,
    inner_cols: usize,
    replay: bool,
    theme: &Theme,
) -> Option<Vec<Vec<Line<'static>>>> {
    let col = inner_cols.checked_sub(GAP * (n - 1))? / n;
    let text_cols = col.checked_sub(key_cols() + GAP + 1)?;
    if text_cols < MIN_TEXT_COLS {
        return None;
    }
    let per = HELP.len().div_ceil(n);
    Some(
        HELP.chunks(per)
            .map(|chunk| {
                chunk
                    .iter()
                    .flat_map(|k| entry(k, text_cols, key_style(k, replay, theme)))
                    .collect()
            })
            .collect(),
    )
}

/// Every key as `key label` pairs, flowed into lines of `cols` columns.
fn dense(cols: usize, replay: bool, theme: &Theme) -> Vec<Line<'static>> {
    let mut lines = vec![Line::default()];
    for k in HELP {
        let w = Line::raw(format!("{} {}  ", k.keys, k.short)).width();
        let full = lines.last().is_some_and(|l| l.width() + w > cols + GAP);
        if full {
            lines.push(Line::default());
        }
        if let Some(l) = lines.last_mut() {
            l.push_span(Span::styled(k.keys, key_style(k, replay, theme)));
            l.push_span(Span::raw(format!(" {}  ", k.short)));
        }
    }
    lines
}

/// Draw the help overlay with every key, fitted to `area`; keys that do nothing in this mode
/// (live or replay) are dimmed.
pub fn render_help(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let inner_cols = usize::from(area.width.saturating_sub(2));
    let inner_rows = usize::from(area.height.saturating_sub(2));
    let want_cols = 1 + key_cols() + GAP + HELP.iter().map(|k| k.long.len()).max().unwrap_or(0);
    let fitted = (1..=MAX_COLUMNS)
        .filter_map(|n| {
            columns(
                n,
                inner_cols.min(want_cols * n + GAP * (n - 1)),
                app.replay,
                theme,
            )
        })
        .find(|cols| cols.iter().all(|c| c.len() <= inner_rows));
    let block = Block::bordered()
        .title(Span::styled(" keys ", theme.accent()))
        .title_bottom(Span::styled(" ? or Esc closes ", theme.dim()));
    let (body, rows, width) = match fitted {
        Some(cols) => {
            let rows = cols.iter().map(Vec::len).max().unwrap_or(0);
            let width = cols.len() * (columns_width(&cols) + GAP) - GAP;
            (cols, rows, width)
        }
        None => {
            let lines = dense(inner_cols, app.replay, theme);
            let (rows, width) = (lines.len(), inner_cols);
            (vec![lines], rows, width)
        }
    };
    let popup = centered(area, width as u16 + 2, rows as u16 + 2);
    frame.render_widget(Clear, popup);
    let inner = block.inner(popup);
    frame.render_widget(block, popup);
    let n = body.len() as u32;
    let parts = Layout::horizontal((0..n).map(|_| Constraint::Ratio(1, n)))
        .spacing(GAP as u16)
        .split(inner);
    for (lines, r) in body.into_iter().zip(parts.iter()) {
        frame.render_widget(Paragraph::new(lines), *r);
    }
}

/// The widest line of any column.
fn columns_width(cols: &[Vec<Line>]) -> usize {
    cols.iter().flatten().map(Line::width).max().unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::keymap::KeyContext;

    #[test]
    fn the_footer_keeps_help_and_quit_and_adds_by_rank() {
        for replay in [false, true] {
            let mut last = 0;
            for cols in [10, 20, 40, 80, 120, 200, 400] {
                let keys = footer_keys(replay, false, cols);
                let width: usize = keys.iter().map(|k| hint_width(k)).sum();
                assert!(width <= cols, "{cols}: {width}");
                assert!(keys.len() >= last, "{cols}: fewer keys on a wider line");
                last = keys.len();
                if cols >= 20 {
                    assert!(keys.iter().any(|k| k.keys == "?"), "{cols}: no help key");
                }
                assert!(keys.iter().all(|k| k.context.applies(replay)));
            }
            let all = HELP.iter().filter(|k| k.context.applies(replay)).count();
            assert_eq!(
                footer_keys(replay, false, 400).len(),
                all,
                "a wide footer shows all"
            );
        }
        // While recording, the marker key stays at 80 columns (before: dropped for lack of room).
        assert!(!footer_keys(false, false, 80).iter().any(|k| k.keys == "m"));
        let recording_80 = footer_keys(false, true, 80);
        for k in ["m", "r", "?", "q"] {
            assert!(
                recording_80.iter().any(|s| s.glyph == k),
                "{k}: {recording_80:?}"
            );
        }
        let replay_80 = footer_keys(true, false, 80);
        for k in HELP.iter().filter(|k| k.context == KeyContext::Replay) {
            assert!(
                replay_80.iter().any(|s| s.keys == k.keys),
                "replay at 80 columns lacks {}",
                k.keys
            );
        }
    }
}
