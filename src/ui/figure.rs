//! Stick-figure pane: the arm chain on a Braille Canvas in front, side, top or orbit projection,
//! over a faint ghost of the T-pose reference. Before a calibration only the reference is drawn
//! (and the title says so); while no mapped sensor delivers data nothing is drawn but a
//! "no data" notice with the link state, so a picture always means live data.
//!
//! World frame: X anterior, Y up, Z to the subject's right. Projections (screen x, screen y):
//! front (camera in front of the subject) = (−Z, Y); side (camera at the subject's right) =
//! (X, Y); top (camera above, anterior up) = (Z, X); orbit = front after rotating the world by
//! the azimuth about Y and the elevation about the screen's horizontal axis.

use glam::{DQuat, DVec2, DVec3};
use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::Color;
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::canvas::{Canvas, Context, Line as CLine, Points};
use ratatui::widgets::{Block, Paragraph};

use super::theme::{Level, Theme};
use crate::app::{App, FigureView, View};

/// Half-width of the visible world, metres (fits a fully raised arm).
const HALF_EXTENT_M: f64 = 0.8;
/// Drawn length of the torso below the sternum, metres.
const TORSO_DROP_M: f64 = 0.45;

/// Project a world point for `view`.
pub fn project(view: View, azimuth_deg: f64, elevation_deg: f64, p: DVec3) -> DVec2 {
    match view {
        View::Front => DVec2::new(-p.z, p.y),
        View::Side => DVec2::new(p.x, p.y),
        View::Top => DVec2::new(p.z, p.x),
        View::Orbit => {
            let r = DQuat::from_rotation_x(elevation_deg.to_radians())
                * DQuat::from_rotation_y(azimuth_deg.to_radians());
            let q = r * p;
            DVec2::new(-q.z, q.y)
        }
    }
}

/// Axis labels (horizontal, vertical) of a view, so the operator knows the orientation.
pub fn axis_labels(view: View) -> (&'static str, &'static str) {
    match view {
        View::Front => ("← subject's right · left →", "up"),
        View::Side => ("← posterior · anterior →", "up"),
        View::Top => ("← left · right →", "anterior"),
        View::Orbit => ("←→ azimuth", "↑↓ elevation"),
    }
}

/// Segments to draw: (from, to) pairs of world points for a figure.
fn segments(f: &FigureView) -> Vec<(DVec3, DVec3)> {
    let [sternum, neck, shoulder, elbow, wrist] = f.joints;
    let down = (sternum - neck).normalize_or_zero() * TORSO_DROP_M;
    // The other shoulder, mirrored through the neck, makes the torso readable.
    let other = neck - (shoulder - neck);
    vec![
        (sternum + down, sternum),
        (sternum, neck),
        (neck, shoulder),
        (neck, other),
        (shoulder, elbow),
        (elbow, wrist),
    ]
}

fn draw(ctx: &mut Context, app: &App, f: &FigureView, color: Color) {
    let pr = |p| project(app.view, app.orbit_azimuth_deg, app.orbit_elevation_deg, p);
    for (a, b) in segments(f) {
        let (a, b) = (pr(a), pr(b));
        ctx.draw(&CLine {
            x1: a.x,
            y1: a.y,
            x2: b.x,
            y2: b.y,
            color,
        });
    }
}

/// Why there is nothing to draw, if so.
pub fn no_data_reason(app: &App) -> Option<String> {
    if !app.no_data() {
        return None;
    }
    let l = &app.link;
    Some(match (&l.reason, l.state.as_str()) {
        (Some(r), state) => format!("no data: {state}: {r}"),
        (None, "") => "no data: connecting".into(),
        (None, "connected") => "no data: no mapped sensor is streaming".into(),
        (None, state) => format!("no data: {state}"),
    })
}

/// Draw the "no data" notice `why` in a pane titled `title`.
pub fn render_no_data(frame: &mut Frame, area: Rect, title: &str, why: String, theme: &Theme) {
    let block = Block::bordered().title(Span::styled(title.to_string(), theme.accent()));
    let inner = block.inner(area);
    let top = inner.height.saturating_sub(2) / 2;
    let mut lines = vec![Line::raw(""); usize::from(top)];
    for l in super::popup::wrap(&why, usize::from(inner.width)) {
        lines.push(Line::styled(l, theme.level(Level::Warn)).centered());
    }
    frame.render_widget(Paragraph::new(lines).block(block), area);
}

/// The pane's border: view name (or "T-pose reference" before a calibration) and axes.
fn block(app: &App, theme: &Theme) -> Block<'static> {
    let (h_label, v_label) = axis_labels(app.view);
    let title = if app.arms.iter().any(|a| a.figure.is_some()) {
        format!(" figure: {} view ", app.view.name())
    } else {
        format!(" {} view: T-pose reference ", app.view.name())
    };
    Block::bordered()
        .title(Span::styled(title, theme.accent()))
        .title_bottom(Span::styled(
            format!(" {h_label} · {v_label} "),
            theme.dim(),
        ))
}

/// Draw the figure pane.
pub fn render(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    if let Some(why) = no_data_reason(app) {
        return render_no_data(frame, area, " figure ", why, theme);
    }
    let block = block(app, theme);
    let inner = block.inner(area);
    // Cells are about twice as tall as wide: keep metres square on screen.
    let aspect = f64::from(inner.width.max(1)) / (2.0 * f64::from(inner.height.max(1)));
    let (hx, hy) = if aspect >= 1.0 {
        (HALF_EXTENT_M * aspect, HALF_EXTENT_M)
    } else {
        (HALF_EXTENT_M, HALF_EXTENT_M / aspect)
    };
    let centre_y = if app.view == View::Top { 0.0 } else { -0.1 };
    let canvas = Canvas::default()
        .block(block)
        .marker(Marker::Braille)
        .x_bounds([-hx, hx])
        .y_bounds([centre_y - hy, centre_y + hy])
        .paint(|ctx| {
            for arm in &app.arms {
                draw(ctx, app, &arm.ghost, theme.ghost());
            }
            ctx.layer();
            for f in app.arms.iter().filter_map(|a| a.figure.as_ref()) {
                draw(ctx, app, f, theme.figure());
                let pts: Vec<(f64, f64)> = f.joints[1..]
                    .iter()
                    .map(|p| {
                        let q =
                            project(app.view, app.orbit_azimuth_deg, app.orbit_elevation_deg, *p);
                        (q.x, q.y)
                    })
                    .collect();
                ctx.draw(&Points {
                    coords: &pts,
                    color: theme.joint(),
                });
            }
        });
    frame.render_widget(canvas, area);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projections_put_the_right_arm_where_the_operator_expects() {
        let right = DVec3::Z;
        assert!(
            project(View::Front, 0.0, 0.0, right).x < 0.0,
            "front: subject's right on screen left"
        );
        assert!(
            project(View::Top, 0.0, 0.0, right).x > 0.0,
            "top: right on screen right"
        );
        assert!(
            project(View::Side, 0.0, 0.0, DVec3::X).x > 0.0,
            "side: anterior on screen right"
        );
        let o = project(View::Orbit, 0.0, 0.0, DVec3::new(0.3, 0.2, 0.1));
        assert_eq!(o, project(View::Front, 0.0, 0.0, DVec3::new(0.3, 0.2, 0.1)));
        let s = project(View::Orbit, 90.0, 0.0, DVec3::X);
        assert!(
            (s - DVec2::new(1.0, 0.0)).length() < 1e-9,
            "azimuth 90 looks from the side: {s}"
        );
    }
}
