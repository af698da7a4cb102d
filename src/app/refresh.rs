//! Turning the engine's [`Status`] into the view model, once per frame: facts into the words
//! and rows the UI draws.
//!
//! Owns the translation from the status (health, filter states, calibration, kinematics) into
//! the plain view structs of [`App`]. Must not do I/O nor read the engine any other way.

use super::{
    AnglesView, App, ArmView, CalibrationView, ElbowView, FigureView, FilterView, GuidedView,
    HeadingView, LinkView, RecordingView, SensorView, ShoulderFilterView, ShoulderView,
};
use crate::calibration::Pose;
use crate::config::Config;
use crate::engine::status::{
    AnglesStatus, FilterStatus, GuidedStatus, HeadingStatus, MagStatus, SensorStatus, Status,
};
use crate::fusion::Mode;
use crate::kinematics::{BodySegment, JointPositions, SegmentOrientations, Side, forward};

/// One tracked arm's part of the status: its side, angles, truth and heading correction (one
/// arm: the top-level fields; both arms: `arms`).
type ArmParts<'a> = (
    Side,
    Option<&'a AnglesStatus>,
    Option<&'a AnglesStatus>,
    &'a HeadingStatus,
);

/// Every tracked arm's part of `s`, in body order.
fn arm_parts(s: &Status) -> Vec<ArmParts<'_>> {
    match &s.arms {
        Some(arms) => arms
            .values()
            .map(|a| {
                (
                    a.side,
                    a.angles.as_ref(),
                    a.sim_angles.as_ref(),
                    &a.heading_correction,
                )
            })
            .collect(),
        None => vec![(
            s.calibration.side.single().unwrap_or_default(),
            s.angles.as_ref(),
            s.sim_angles.as_ref(),
            &s.heading_correction,
        )],
    }
}

impl App {
    /// A fresh view model for `cfg`, showing `source` in the header.
    pub fn new(cfg: &Config, source: String) -> App {
        let arms = cfg
            .body()
            .arms
            .iter()
            .map(|model| ArmView {
                side: model.side,
                ghost: figure(&forward(model, &SegmentOrientations::IDENTITY)),
                ..ArmView::default()
            })
            .collect();
        App {
            source,
            arms,
            show_log: true,
            color: std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty()),
            thresholds: cfg.ui.thresholds.clone(),
            calibration: CalibrationView {
                heading_mode: cfg.calibration.heading.to_string(),
                ..CalibrationView::default()
            },
            ..App::default()
        }
    }

    /// Refresh every view from the engine's status `s` (its `t` is now). While frozen only
    /// time and the recording indicator move on (acquisition and recording go on).
    pub fn refresh(&mut self, s: &Status) {
        self.now_s = s.t;
        self.recording = s.recording.as_ref().map(|r| RecordingView {
            dir: r.dir.clone(),
            elapsed_s: r.elapsed_s,
            dropped: r.dropped,
            error: r.error.clone(),
        });
        if self.frozen {
            return;
        }
        self.refresh_sensors(s);
        self.refresh_link(s);
        self.refresh_boards(s);
        self.refresh_calibration(s);
        self.refresh_arms(s);
        self.refresh_setup(s);
    }

    /// Every arm's heading correction, angles, figure and truth.
    fn refresh_arms(&mut self, s: &Status) {
        let reset = std::mem::take(&mut self.reset_rom);
        for (side, angles, truth, heading) in arm_parts(s) {
            let i = match self.arms.iter().position(|a| a.side == side) {
                Some(i) => i,
                None => {
                    self.arms.push(ArmView {
                        side,
                        ..ArmView::default()
                    });
                    self.arms.len() - 1
                }
            };
            let arm = &mut self.arms[i];
            arm.heading = heading_view(heading);
            arm.truth = truth.map(AnglesStatus::values);
            arm.refresh_kinematics(s.t, angles, reset);
        }
    }

    fn refresh_link(&mut self, s: &Status) {
        let l = &s.link;
        let Some(protocol) = l.protocol else {
            return; // no link report yet
        };
        self.link = LinkView {
            state: if l.paused {
                "paused".into()
            } else {
                l.state.name().into()
            },
            reason: l.reason.clone(),
            protocol: protocol.to_string(),
            bytes: l.bytes,
            frames: l.frames,
            crc_errors: l.crc_errors,
            framing_errors: l.framing_errors,
            parse_errors: l.parse_errors,
            lost_frames: l.lost_frames,
            reconnects: l.reconnects,
            total_rate_hz: self
                .sensors
                .iter()
                .chain(&self.unmapped)
                .map(|s| s.rate_hz)
                .sum(),
        };
    }

    fn refresh_sensors(&mut self, s: &Status) {
        let cal_ago = s.calibration.made_at_s.map(|t| s.t - t);
        let order = |seg: &BodySegment| (seg.side, seg.segment.index());
        let mut mapped: Vec<(BodySegment, &SensorStatus)> = s
            .sensors
            .values()
            .filter_map(|h| Some((h.segment?, h)))
            .collect();
        mapped.sort_by_key(|(seg, _)| order(seg));
        self.sensors = mapped
            .iter()
            .map(|(seg, h)| SensorView {
                segment: seg.to_string(),
                quat_wxyz: h.quat,
                calibrated_ago_s: cal_ago,
                slot: h.slot.clone(),
                ..sensor_view(h)
            })
            .collect();
        self.unmapped = s
            .sensors
            .values()
            .filter(|h| h.samples > 0 && h.segment.is_none())
            .map(|h| SensorView {
                segment: UNMAPPED.into(),
                ..sensor_view(h)
            })
            .collect();
        self.missing_segments = s
            .setup
            .missing_segments
            .iter()
            .map(ToString::to_string)
            .collect();
        let mut filters: Vec<&FilterStatus> = s.filter.values().collect();
        filters.sort_by_key(|f| order(&f.segment));
        self.filters = filters.into_iter().map(filter_view).collect();
    }

    fn refresh_calibration(&mut self, s: &Status) {
        let st = &s.calibration;
        let c = &mut self.calibration;
        c.heading_mode = st.heading.to_string();
        c.calibrated_at_s = st.made_at_s;
        c.kind = st.kind.map_or(String::new(), |k| k.label().into());
        c.quality = st.quality.clone().unwrap_or_default();
        c.warnings = st.solve_warnings.len();
        c.needs_full = st.headings_unobservable;
        c.guided = st.guided.as_ref().and_then(guided_view);
        if let Some(mag) = &st.magnetometer {
            c.guided = Some(mag_view(mag, s));
        }
    }
}

/// The heading correction as the filter pane and the header show it.
fn heading_view(h: &HeadingStatus) -> HeadingView {
    HeadingView {
        mode: h.mode.to_string(),
        elbow: h.elbow.filter(|e| e.active).map(|e| ElbowView {
            offset_deg: e.offset_deg,
            sigma_deg: e.sigma_deg,
            drift_rate_deg_per_min: e.drift_deg_per_min,
            needs_motion: e.needs_motion,
        }),
        shoulder: h.shoulder.map(|s| ShoulderView {
            bound_deg: s.bound_deg,
            reset_due: s.reset_due,
            filter: s.state.map(|state| ShoulderFilterView {
                offset_deg: s.offset_deg.unwrap_or(0.0),
                sigma_deg: s.sigma_deg.unwrap_or(0.0),
                state: state.word(),
                tracking: state == crate::engine::status::ShoulderState::Tracking,
                updates: s
                    .updates
                    .map_or([0; 3], |u| [u.rigid, u.centre, u.range_of_motion]),
                last: s.last_measurement.map(|m| m.name()),
            }),
        }),
    }
}

impl ArmView {
    /// This arm's angles `a` at `t`: figure, readings (range of motion reset when `reset`),
    /// history.
    fn refresh_kinematics(&mut self, t: f64, a: Option<&AnglesStatus>, reset: bool) {
        let Some(a) = a else {
            self.figure = None;
            self.angles = None;
            return;
        };
        if let Some(p) = &a.positions {
            let v = glam::DVec3::from_array;
            self.figure = Some(FigureView {
                joints: [
                    glam::DVec3::ZERO,
                    v(p.neck),
                    v(p.shoulder),
                    v(p.elbow),
                    v(p.wrist),
                ],
            });
        }
        let values = [
            (a.shoulder_plane, a.plane_valid.unwrap_or(true)),
            (a.shoulder_elevation, true),
            (a.shoulder_rotation, true),
            (a.elbow_flexion, true),
            (a.forearm_rotation, true),
        ];
        let reset = reset || self.angles.is_none();
        let view = self.angles.get_or_insert_with(AnglesView::default);
        view.update(values, reset);
        view.isb_deg = a
            .isb
            .map(|isb| ([isb.plane, isb.elevation, isb.rotation], isb.valid));
        view.inclination_deg = a
            .humeral_inclination
            .zip(a.forearm_inclination)
            .map(Into::into);
        self.elbow_history.push(t, a.elbow_flexion);
        self.elevation_history.push(t, a.shoulder_elevation);
    }
}

fn figure(p: &JointPositions) -> FigureView {
    FigureView {
        joints: [glam::DVec3::ZERO, p.neck, p.shoulder, p.elbow, p.wrist],
    }
}

/// The health columns of a sensor's row.
fn sensor_view(h: &SensorStatus) -> SensorView {
    SensorView {
        id: h.id,
        state: h.state,
        rate_hz: h.rate_hz,
        nominal_rate_hz: h.nominal_rate_hz,
        samples: h.samples,
        lost: h.lost,
        invalid: h.invalid,
        norm_error: h.norm_error.unwrap_or(0.0),
        age_ms: h.age_ms.map(age_ms),
        ..SensorView::default()
    }
}

/// The segment column of a sensor no `[[sensor]]` entry maps.
pub const UNMAPPED: &str = "unmapped";

/// Age in ms, rounded to 10 ms (finer only flickers).
fn age_ms(age_ms: f64) -> f64 {
    (age_ms / 10.0).round() * 10.0
}

fn filter_view(f: &FilterStatus) -> FilterView {
    let source = match f.source {
        Mode::Board => "board DMP",
        Mode::Host6d => "host 6D",
        Mode::Host9d => "host 9D",
    };
    FilterView {
        segment: f.segment.to_string(),
        source: source.into(),
        state: f.state.to_string(),
        at_rest: f.rest.unwrap_or(false),
        gyro_bias_dps: f.bias_dps,
        accel_rejected: f.accel_rejected_deg,
        mag: f.mag.map(|m| (m.norm_ut, m.dip_deg, m.disturbed)),
        mag_acquiring: f.mag.is_some_and(|m| m.acquiring),
        heading_drift_deg: f.drift_deg,
    }
}

/// How long the result of a guided calibration stays on screen, s.
const RESULT_SHOWN_S: f64 = 5.0;
/// How long a result with warnings stays on screen (time to read them), s.
const WARNED_RESULT_SHOWN_S: f64 = 12.0;

fn pose_hint(pose: Pose) -> (&'static str, &'static str) {
    match pose {
        Pose::TPose => (
            "T-pose",
            "upright, arms horizontal to the sides, palms down",
        ),
        Pose::NPose => ("N-pose", "arms hanging at the sides, palms to the thighs"),
    }
}

fn guided_view(g: &GuidedStatus) -> Option<GuidedView> {
    let view = |title: String, detail: String, progress: f64| {
        Some(GuidedView {
            title,
            detail,
            progress,
        })
    };
    match g {
        GuidedStatus::Countdown {
            pose,
            remaining_s,
            countdown_s,
        } => {
            let (name, hint) = pose_hint(*pose);
            let done = if *countdown_s > 0.0 {
                1.0 - remaining_s / countdown_s
            } else {
                1.0
            };
            view(
                format!("Get into the {name}: {remaining_s:.0} s"),
                hint.into(),
                done,
            )
        }
        GuidedStatus::Capturing {
            pose,
            progress,
            rejection,
        } => {
            let (name, _) = pose_hint(*pose);
            let detail = rejection
                .as_ref()
                .map_or("capturing… keep still".into(), |e| format!("again: {e}"));
            view(format!("Hold the {name} still"), detail, *progress)
        }
        GuidedStatus::Done {
            summary,
            warnings,
            since_s,
        } => {
            let shown_s = if warnings.is_empty() {
                RESULT_SHOWN_S
            } else {
                WARNED_RESULT_SHOWN_S
            };
            (*since_s < shown_s).then(|| done_view(summary, warnings))
        }
        GuidedStatus::Failed { why, since_s } if *since_s < RESULT_SHOWN_S => {
            view("Calibration failed".into(), why.clone(), 0.0)
        }
        GuidedStatus::Failed { .. } => None,
    }
}

/// A finished calibration: its summary and every warning on a line of its own (the overlay
/// wraps them; none is cut).
fn done_view(summary: &str, warnings: &[String]) -> GuidedView {
    let detail = std::iter::once(summary.to_string())
        .chain(warnings.iter().map(|w| format!("warning: {w}")))
        .collect::<Vec<_>>()
        .join("\n");
    let title = if warnings.is_empty() {
        "Calibrated"
    } else {
        "Calibrated, with warnings"
    };
    GuidedView {
        title: title.into(),
        detail,
        progress: 1.0,
    }
}

/// The magnetometer capture as an overlay: coverage per sensor and the weakest as progress.
fn mag_view(mag: &MagStatus, s: &Status) -> GuidedView {
    let name = |id: u8| {
        s.sensors
            .values()
            .find(|h| h.id == id)
            .and_then(|h| h.segment)
            .map_or_else(|| id.to_string(), |seg| seg.to_string())
    };
    let detail = mag
        .coverage
        .iter()
        .map(|(id, c)| format!("{} {:.0}%", name(*id), 100.0 * c))
        .collect::<Vec<_>>()
        .join(" · ");
    let weakest = mag.coverage.iter().map(|(_, c)| *c).fold(1.0, f64::min);
    GuidedView {
        title: format!(
            "Turn each sensor slowly in all directions ({:.0} s)",
            mag.elapsed_s
        ),
        detail,
        progress: (weakest / mag.target_coverage).min(1.0),
    }
}
