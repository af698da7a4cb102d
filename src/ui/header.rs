//! Header line: link (and why it is down), recording, freeze, calibration, a due shoulder
//! heading reset, rate (of every sensor that streams, mapped or not), sensors the config does
//! not map, source, heading mode. When the line is too narrow, whole fields are dropped, least
//! important first, never cut mid-word; only the disconnect reason is shortened (with an
//! ellipsis) when nothing else is left.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::Style;
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

use super::theme::{Level, Theme};
use crate::app::App;

/// Separator between fields.
const SEP: &str = " │ ";

/// `mm:ss` of a duration in seconds.
pub fn mmss(s: f64) -> String {
    let s = s.max(0.0) as u64;
    format!("{:02}:{:02}", s / 60, s % 60)
}

/// Short "age" text, e.g. `12 s`, `4 min`, `3 h`, `2 d`.
pub fn age(s: f64) -> String {
    let s = s.max(0.0);
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 172_800.0 {
        format!("{:.0} h", s / 3600.0)
    } else {
        format!("{:.0} d", s / 86_400.0)
    }
}

/// One header field: its text, style and rank (0 = kept longest).
struct Field {
    text: String,
    style: Style,
    rank: u8,
}

/// A field of `text` in `style` and `rank`.
fn field(text: String, style: Style, rank: u8) -> Field {
    Field { text, style, rank }
}

/// The link: its state and protocol, or why it is down.
fn link_field(app: &App, theme: &Theme) -> Field {
    let state = match app.link.state.as_str() {
        "" => "connecting",
        s => s,
    };
    let level = match state {
        "connected" => Level::Ok,
        "connecting" | "paused" => Level::Warn,
        _ => Level::Bad,
    };
    let text = match &app.link.reason {
        Some(r) => format!("{state}: {r}"),
        None => format!("{state} {}", app.link.protocol)
            .trim_end()
            .to_string(),
    };
    field(text, theme.level(level), 0)
}

/// The calibration in force (kind, age, warnings), or the prompt to make one.
fn calibration_field(app: &App, theme: &Theme) -> Field {
    let cal = &app.calibration;
    let Some(at) = cal.calibrated_at_s else {
        return field("uncalibrated: press c".into(), theme.level(Level::Warn), 3);
    };
    let (warned, level) = match cal.warnings {
        0 => (String::new(), Level::Ok),
        1 => (", 1 warning".into(), Level::Warn),
        n => (format!(", {n} warnings"), Level::Warn),
    };
    let remedy = if cal.needs_full { ": press c" } else { "" };
    let text = format!(
        "cal {} {} ago{warned}{}{remedy}",
        cal.kind,
        age(app.now_s - at),
        restored_hint(app)
    );
    field(text, theme.level(level), 3)
}

/// The fields in display order.
fn fields(app: &App, theme: &Theme) -> Vec<Field> {
    let rate = format!("{:.0} Hz", app.link.total_rate_hz + 0.0);
    let mut v = vec![
        field("armcap".into(), theme.accent(), 7),
        field(app.source.clone(), Style::default(), 5),
        link_field(app, theme),
        field(rate, Style::default(), 4),
    ];
    if !app.unmapped.is_empty() {
        let text = format!("{} unmapped", app.unmapped.len());
        v.push(field(text, theme.level(Level::Warn), 2));
    }
    if let Some(r) = &app.recording {
        let bad = r.error.is_some() || r.dropped > 0;
        let level = if bad { Level::Bad } else { Level::Ok };
        v.push(field(
            format!("● REC {}", mmss(r.elapsed_s)),
            theme.level(level),
            1,
        ));
    }
    v.push(calibration_field(app, theme));
    let due = app
        .arms
        .iter()
        .filter_map(|a| Some((a.side, a.heading.shoulder.filter(|s| s.reset_due)?)))
        .max_by(|a, b| a.1.bound_deg.total_cmp(&b.1.bound_deg));
    if let Some((side, s)) = due {
        // Plane and rotation carry the torso/upper-arm heading error; elevation does not (the
        // filter pane says so). Short enough to keep beside the link at 80 columns.
        let which = if app.both_arms() {
            format!("{side} ")
        } else {
            String::new()
        };
        let text = format!(
            "{which}shoulder may have drifted up to {:.0}°: h",
            s.bound_deg
        );
        v.push(field(text, theme.level(Level::Warn), 2));
    }
    let heading = format!("heading {}", app.calibration.heading_mode);
    v.push(field(heading, Style::default(), 6));
    if app.frozen {
        v.push(field("FROZEN".into(), theme.level(Level::Warn), 1));
    }
    v
}

/// After the age of a calibration restored from the subject profile: it was made in another
/// session, so the headings may have drifted since.
fn restored_hint(app: &App) -> &'static str {
    if app.setup.calibration_restored {
        " (restored: h resets heading)"
    } else {
        ""
    }
}

fn width(fields: &[Field]) -> usize {
    let text: usize = fields.iter().map(|f| f.text.chars().count()).sum();
    text + SEP.chars().count() * fields.len().saturating_sub(1)
}

/// Ranks that are never dropped before the link text has been shortened: link, REC, FROZEN.
const ALWAYS_RANK: u8 = 1;
/// The link text is not shortened below this many characters while REC/FROZEN could go.
const MIN_LINK_CHARS: usize = 16;

/// Drop whole fields of rank above `keep`, least important first, while the line is too wide.
fn drop_above(v: &mut Vec<Field>, keep: u8, max: usize) {
    while width(v) > max {
        let worst = v.iter().map(|f| f.rank).filter(|r| *r > keep).max();
        let Some(i) = worst.and_then(|w| v.iter().rposition(|f| f.rank == w)) else {
            return;
        };
        v.remove(i);
    }
}

/// Shorten the most important field (the link) to fit, but not below `floor` characters.
fn shorten_link(v: &mut [Field], max: usize, floor: usize) {
    let over = width(v).saturating_sub(max);
    let Some(f) = v.iter_mut().min_by_key(|f| f.rank).filter(|_| over > 0) else {
        return;
    };
    let len = f.text.chars().count();
    let keep = len.saturating_sub(over + 1).max(floor.min(len));
    if keep < len {
        f.text = f.text.chars().take(keep).chain(['…']).collect();
    }
}

/// Make the line fit `max` columns: drop the lesser fields, then shorten the link text, then
/// drop REC/FROZEN only if even a short link does not fit, then shorten the link further.
fn fit(mut v: Vec<Field>, max: usize) -> Vec<Field> {
    drop_above(&mut v, ALWAYS_RANK, max);
    shorten_link(&mut v, max, MIN_LINK_CHARS);
    drop_above(&mut v, 0, max);
    shorten_link(&mut v, max, 1);
    v
}

/// Draw the header.
pub fn render(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let kept = fit(fields(app, theme), usize::from(area.width));
    let mut spans = Vec::new();
    for (i, f) in kept.into_iter().enumerate() {
        if i > 0 {
            spans.push(Span::styled(SEP, theme.dim()));
        }
        spans.push(Span::styled(f.text, f.style));
    }
    frame.render_widget(Paragraph::new(Line::from(spans)), area);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texts(app: &App, w: usize) -> Vec<String> {
        fit(fields(app, &Theme::new(false)), w)
            .into_iter()
            .map(|f| f.text)
            .collect()
    }

    #[test]
    fn narrow_headers_drop_whole_fields_and_keep_link_rec_and_frozen() {
        let mut app = App::default();
        app.link.state = "disconnected".into();
        app.link.reason = Some("/dev/ttyACM0: no such device (unplugged?)".into());
        app.calibration.heading_mode = "independent".into();
        app.recording = Some(crate::app::RecordingView::default());
        app.frozen = true;
        app.unmapped = vec![crate::app::SensorView::default()];
        let wide = texts(&app, 200);
        assert_eq!(wide.len(), 9, "{wide:?}");
        for w in [80, 60, 40] {
            let t = texts(&app, w);
            assert!(width_of(&t) <= w, "{w}: {t:?}");
            assert!(
                t.iter().any(|f| f.starts_with("disconnected: ")),
                "{w}: {t:?}"
            );
            assert!(t.iter().any(|f| f.starts_with("● REC")), "{w}: {t:?}");
            assert!(t.contains(&"FROZEN".to_string()), "{w}: {t:?}");
            assert!(
                t.iter().all(|f| wide.contains(f) || f.ends_with('…')),
                "{t:?}"
            );
        }
        let t = texts(&app, 20);
        assert_eq!(t.len(), 1, "{t:?}");
        assert!(t[0].starts_with("disconn") && t[0].ends_with('…'), "{t:?}");
    }

    fn width_of(t: &[String]) -> usize {
        t.iter().map(|s| s.chars().count()).sum::<usize>() + 3 * t.len().saturating_sub(1)
    }

    #[test]
    fn ages_use_units_that_fit() {
        assert_eq!(age(59.0), "59 s");
        assert_eq!(age(600.0), "10 min");
        assert_eq!(age(20330.0), "6 h");
        assert_eq!(age(400_000.0), "5 d");
    }
}
