//! Header line: link (and why it is down), recording, freeze, a replay's playhead (position,
//! speed, paused, end), calibration, a due shoulder heading reset, rate (of every sensor that
//! streams, mapped or not), sensors the config does not map, source, heading mode. When the
//! line is too narrow, the least important field goes first: a field with shorter forms (a long
//! source path: its last component, then that cut short; the playhead in whole seconds) takes
//! them one by one before it is dropped, the others are dropped whole, never cut mid-word; only
//! the disconnect reason is shortened (with an ellipsis) when nothing else is left.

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

/// One header field: its text, style and rank (0 = kept longest), and shorter forms of the
/// text, longest first, that it takes one by one before it is dropped.
struct Field {
    text: String,
    style: Style,
    rank: u8,
    shorter: Vec<String>,
}

/// A field of `text` in `style` and `rank`, without shorter forms.
fn field(text: String, style: Style, rank: u8) -> Field {
    Field {
        text,
        style,
        rank,
        shorter: Vec::new(),
    }
}

/// Characters of a path's last component kept in its shortest form (`session-2026…`).
const PATH_STEM_CHARS: usize = 12;

/// The source (`simulator`, a port path, `replay DIR`), with shorter forms of a path: its
/// last component after `…/`, then that component cut to [`PATH_STEM_CHARS`], then (a replay)
/// without the word `replay`, which the playhead beside it says. In a replay the session
/// outranks the rate (a recorded rate, the same throughout).
fn source_field(app: &App) -> Field {
    let source = app.source.as_str();
    let (prefix, path) = match source.strip_prefix("replay ") {
        Some(path) => ("replay ", path),
        None => ("", source),
    };
    let path = path.trim_end_matches('/');
    let (dir, last) = match path.rsplit_once('/') {
        Some((_, last)) if !last.is_empty() => ("…/", last),
        _ => ("", path),
    };
    let mut shorter = Vec::new();
    if !dir.is_empty() {
        shorter.push(format!("{prefix}{dir}{last}"));
    }
    let stem = if last.chars().count() > PATH_STEM_CHARS + 1 {
        let stem: String = last.chars().take(PATH_STEM_CHARS).collect();
        format!("{stem}…")
    } else {
        last.to_string()
    };
    if stem != last {
        shorter.push(format!("{prefix}{dir}{stem}"));
    }
    if !prefix.is_empty() && app.playback.is_some() {
        shorter.push(format!("{dir}{stem}"));
    }
    let rank = if app.replay { 4 } else { 5 };
    Field {
        shorter,
        ..field(source.to_string(), Style::default(), rank)
    }
}

/// A replay's playhead: `12.3/75.4 s ×1, paused` (`, end` once there), in whole seconds
/// when the line is narrow (`12/75 s ×1 paused`, `75/75 s ×1 end`).
fn playback_field(app: &App, theme: &Theme) -> Option<Field> {
    let p = app.playback?;
    let (pos, end, speed) = (p.position_s, p.end_s, p.speed);
    let mut text = format!("{pos:.1}/{end:.1} s ×{speed}");
    if p.paused {
        text.push_str(", paused");
    }
    if p.at_end {
        text.push_str(", end");
    }
    let state = match (p.paused, p.at_end) {
        (_, true) => " end",
        (true, false) => " paused",
        (false, false) => "",
    };
    let short = format!("{pos:.0}/{end:.0} s ×{speed}{state}");
    let style = if p.paused || p.at_end {
        theme.level(Level::Warn)
    } else {
        Style::default()
    };
    Some(Field {
        shorter: vec![short],
        ..field(text, style, ALWAYS_RANK)
    })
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
    let mut v = vec![field("armcap".into(), theme.accent(), 7), source_field(app)];
    v.extend(playback_field(app, theme));
    v.push(link_field(app, theme));
    v.push(field(
        rate,
        Style::default(),
        if app.replay { 5 } else { 4 },
    ));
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
        .filter_map(|a| Some((a.side, a.heading.shoulder.as_ref().filter(|s| s.reset_due)?)))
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

/// Ranks that are never dropped before the link text has been shortened: link, REC, FROZEN,
/// a replay's playhead.
const ALWAYS_RANK: u8 = 1;
/// The link text is not shortened below this many characters while REC/FROZEN could go.
const MIN_LINK_CHARS: usize = 16;

/// Shorten, then drop, fields of rank above `keep`, least important first, while the line is
/// too wide: a field takes its shorter forms one by one before it goes.
fn drop_above(v: &mut Vec<Field>, keep: u8, max: usize) {
    while width(v) > max {
        let worst = v.iter().map(|f| f.rank).filter(|r| *r > keep).max();
        let Some(i) = worst.and_then(|w| v.iter().rposition(|f| f.rank == w)) else {
            return;
        };
        if v[i].shorter.is_empty() {
            v.remove(i);
        } else {
            v[i].text = v[i].shorter.remove(0);
        }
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

    #[test]
    fn a_replay_keeps_its_playhead_and_shortens_the_path_before_dropping_it() {
        let mut app = App::default();
        app.link.state = "connected".into();
        app.link.protocol = "frame".into();
        app.calibration.heading_mode = "independent".into();
        app.source = "replay recordings/session-20260101T120000123".into();
        app.replay = true;
        app.playback = Some(crate::app::PlaybackView {
            position_s: 12.34,
            end_s: 75.4,
            speed: 1.0,
            paused: true,
            at_end: false,
        });
        let mut sources = Vec::new();
        for w in (20..=200).rev() {
            let t = texts(&app, w);
            assert!(width_of(&t) <= w, "{w}: {t:?}");
            if w >= 40 {
                assert!(
                    t.iter()
                        .any(|f| f == "12.3/75.4 s ×1, paused" || f == "12/75 s ×1 paused"),
                    "{w}: {t:?}"
                );
            }
            if let Some(f) = t.iter().find(|f| f.contains("session-")) {
                if sources.last() != Some(f) {
                    sources.push(f.clone());
                }
            }
        }
        assert_eq!(
            sources,
            [
                "replay recordings/session-20260101T120000123",
                "replay …/session-20260101T120000123",
                "replay …/session-2026…",
                "…/session-2026…"
            ]
        );
        assert_eq!(
            texts(&app, 40),
            ["12.3/75.4 s ×1, paused", "connected frame"]
        );
        assert_eq!(texts(&app, 36), ["12/75 s ×1 paused", "connected frame"]);
        app.playback = app.playback.map(|p| crate::app::PlaybackView {
            position_s: 75.4,
            at_end: true,
            ..p
        });
        let t = texts(&app, 80);
        assert!(t.contains(&"75.4/75.4 s ×1, paused, end".into()), "{t:?}");
        assert_eq!(texts(&app, 40), ["75/75 s ×1 end", "connected frame"]);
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
