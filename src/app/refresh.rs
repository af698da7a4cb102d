//! Copying the pipeline's state into the view model, once per frame.
//!
//! Owns the translation from domain types (health, filter status, calibration, kinematics)
//! into the plain view structs the UI draws. Must not do I/O.

use super::{
    AnglesView, App, CalibrationView, ElbowView, FigureView, FilterView, GuidedView, HeadingView,
    LinkView, SensorState, SensorView, ShoulderView,
};
use crate::acquisition::health::{SensorHealth, SensorState as HealthState};
use crate::calibration::{Phase, Pose};
use crate::config::Config;
use crate::fusion::{FilterState, Mode};
use crate::kinematics::{JointPositions, Segment, SegmentOrientations, forward, quat_to_wxyz};
use crate::pipeline::magcal::TARGET_COVERAGE;
use crate::pipeline::{MagCapture, Pipeline};

impl App {
    /// A fresh view model for `cfg`, showing `source` in the header.
    pub fn new(cfg: &Config, source: String) -> App {
        let model = cfg.body_model();
        let ghost = figure(&forward(&model, &SegmentOrientations::IDENTITY));
        App {
            source,
            ghost,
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

    /// Refresh every view from `p` at `now_s`. Does nothing while frozen (but time moves on).
    pub fn refresh(&mut self, p: &Pipeline, now_s: f64) {
        self.now_s = now_s;
        if self.frozen {
            return;
        }
        self.refresh_sensors(p, now_s);
        self.refresh_link(p);
        self.refresh_calibration(p, now_s);
        self.refresh_heading(p);
        self.refresh_kinematics(p, now_s);
    }

    fn refresh_heading(&mut self, p: &Pipeline) {
        let h = p.heading_correction_status();
        self.heading = HeadingView {
            mode: h.mode.to_string(),
            elbow: h.elbow.filter(|e| e.active).map(|e| ElbowView {
                offset_deg: e.offset_deg,
                sigma_deg: e.sigma_deg,
                drift_rate_deg_per_min: e.drift_rate_deg_per_min,
                needs_motion: e.needs_motion,
            }),
            shoulder: h.shoulder.map(|s| ShoulderView {
                expected_deg: s.expected_deg,
                reset_due: s.reset_due,
            }),
        };
    }

    fn refresh_link(&mut self, p: &Pipeline) {
        let Some(l) = p.link() else { return };
        self.link = LinkView {
            state: if l.paused {
                "paused".into()
            } else {
                l.state.name().into()
            },
            reason: match &l.state {
                crate::acquisition::LinkState::Disconnected { reason } => Some(reason.clone()),
                _ => None,
            },
            protocol: l.protocol.to_string(),
            bytes: l.stats.bytes,
            frames: l.stats.frames,
            crc_errors: l.stats.crc_errors,
            framing_errors: l.stats.framing_errors,
            parse_errors: l.stats.parse_errors,
            lost_frames: l.stats.lost_frames,
            reconnects: l.reconnects,
            total_rate_hz: self
                .sensors
                .iter()
                .chain(&self.unmapped)
                .map(|s| s.rate_hz)
                .sum(),
        };
    }

    fn refresh_sensors(&mut self, p: &Pipeline, now_s: f64) {
        let cal_at = p.calibration().map(|c| c.at_s);
        self.sensors = p
            .sensors()
            .map(|(id, segment)| {
                let h = p.health().sensor(id, now_s);
                sensor_view(id, segment, h.as_ref(), p, cal_at.map(|t| now_s - t))
            })
            .collect();
        self.unmapped = p
            .health()
            .snapshot(now_s)
            .sensors
            .iter()
            .filter(|h| h.samples > 0 && !p.sensors().any(|(id, _)| id == h.id))
            .map(|h| unmapped_view(h, p))
            .collect();
        self.missing_segments = p
            .unmapped_segments()
            .iter()
            .map(|s| s.name().to_string())
            .collect();
        self.filters = Segment::ALL
            .iter()
            .filter_map(|seg| filter_view(*seg, p, now_s))
            .collect();
    }

    fn refresh_calibration(&mut self, p: &Pipeline, now_s: f64) {
        let c = &mut self.calibration;
        match p.calibration() {
            Some(a) => {
                c.calibrated_at_s = Some(a.at_s);
                c.kind = a.calibration.quality.method.label().into();
                c.quality = a.calibration.quality.summary();
                c.warnings = a.calibration.quality.warnings.len();
            }
            None => {
                c.calibrated_at_s = None;
                c.kind.clear();
                c.quality.clear();
                c.warnings = 0;
            }
        }
        let since = p.guided_finished_at_s().map(|t| now_s - t);
        c.guided = guided_view(&p.guided().phase(), p.countdown_s(), since);
        if let Some(cap) = p.mag_capture() {
            c.guided = Some(mag_view(cap, p, now_s));
        }
    }

    fn refresh_kinematics(&mut self, p: &Pipeline, now_s: f64) {
        let Some(out) = p.output() else {
            self.figure = None;
            self.angles = None;
            return;
        };
        self.figure = Some(figure(&out.positions));
        let a = &out.angles;
        let values = [
            (a.shoulder_plane_deg, a.plane_valid),
            (a.shoulder_elevation_deg, true),
            (a.shoulder_rotation_deg, true),
            (a.elbow_flexion_deg, true),
            (a.forearm_rotation_deg, true),
        ];
        let reset = std::mem::take(&mut self.reset_rom) || self.angles.is_none();
        let view = self.angles.get_or_insert_with(AnglesView::default);
        view.update(values, reset);
        let isb = &a.isb;
        view.isb_deg = Some((
            [
                isb.plane_of_elevation_deg,
                isb.elevation_deg,
                isb.axial_rotation_deg,
            ],
            isb.valid,
        ));
        self.elbow_history.push(now_s, a.elbow_flexion_deg);
        self.elevation_history.push(now_s, a.shoulder_elevation_deg);
    }
}

fn figure(p: &JointPositions) -> FigureView {
    FigureView {
        joints: [glam::DVec3::ZERO, p.neck, p.shoulder, p.elbow, p.wrist],
    }
}

fn sensor_view(
    id: u8,
    segment: Segment,
    h: Option<&SensorHealth>,
    p: &Pipeline,
    cal_ago: Option<f64>,
) -> SensorView {
    let orientation = p.raw_orientations_partial(segment);
    let Some(h) = h else {
        return SensorView {
            segment: segment.name().into(),
            id,
            ..SensorView::default()
        };
    };
    SensorView {
        segment: segment.name().into(),
        id,
        state: state_of(h.state),
        rate_hz: h.rate_hz,
        nominal_rate_hz: p.nominal_rate_hz(id),
        samples: h.samples,
        lost: h.lost,
        invalid: h.invalid,
        norm_error: h.last_norm_error.unwrap_or(0.0),
        age_ms: h.age_s.map(age_ms),
        quat_wxyz: orientation.map_or([0.0; 4], quat_to_wxyz),
        calibrated_ago_s: cal_ago,
        slot: p.slot(id).map(|s| s.label()),
    }
}

/// A sensor the device streams but the config does not map: its health only.
fn unmapped_view(h: &SensorHealth, p: &Pipeline) -> SensorView {
    SensorView {
        segment: UNMAPPED.into(),
        id: h.id,
        state: state_of(h.state),
        rate_hz: h.rate_hz,
        nominal_rate_hz: p.nominal_rate_hz(h.id),
        samples: h.samples,
        lost: h.lost,
        invalid: h.invalid,
        norm_error: h.last_norm_error.unwrap_or(0.0),
        age_ms: h.age_s.map(age_ms),
        ..SensorView::default()
    }
}

/// The segment column of a sensor no `[[sensor]]` entry maps.
pub const UNMAPPED: &str = "unmapped";

fn state_of(s: HealthState) -> SensorState {
    match s {
        HealthState::Absent => SensorState::Absent,
        HealthState::Error => SensorState::Error,
        HealthState::Stale => SensorState::Stale,
        HealthState::Settling => SensorState::Settling,
        HealthState::Ok => SensorState::Ok,
    }
}

/// Age in ms, rounded to 10 ms (finer only flickers).
fn age_ms(age_s: f64) -> f64 {
    (age_s * 100.0).round() * 10.0
}

fn filter_view(segment: Segment, p: &Pipeline, now_s: f64) -> Option<FilterView> {
    let (mode, status) = p.filter_status(segment)?;
    let source = match mode {
        Mode::Board => "board DMP",
        Mode::Host6d => "host 6D",
        Mode::Host9d => "host 9D",
    };
    let mut v = FilterView {
        segment: segment.name().into(),
        source: source.into(),
        ..FilterView::default()
    };
    match status {
        Some(s) => {
            v.state = match s.state {
                FilterState::Initialising => "initialising".into(),
                FilterState::Converged => "converged".into(),
            };
            v.at_rest = s.at_rest.value;
            let b = s.gyro_bias_radps.map(f64::to_degrees);
            v.gyro_bias_dps = Some(b);
            v.accel_rejected = s.accel_rejected.value.then_some(s.accel_error_deg);
            if s.heading_from_mag {
                v.mag = Some((s.mag_norm_ut, s.mag_dip_deg, s.mag_disturbed.value));
                v.mag_acquiring = s.mag_ref_norm_ut <= 0.0;
            }
        }
        None => v.state = p.board_state(segment, now_s),
    }
    v.heading_drift_deg = p.heading_drift_deg(segment);
    Some(v)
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

fn guided_view(phase: &Phase, countdown_s: f64, since_finish_s: Option<f64>) -> Option<GuidedView> {
    let shown_s = match phase {
        Phase::Done(q) if !q.warnings.is_empty() => WARNED_RESULT_SHOWN_S,
        _ => RESULT_SHOWN_S,
    };
    let recent = since_finish_s.is_some_and(|s| s < shown_s);
    let view = |title: String, detail: String, progress: f64| {
        Some(GuidedView {
            title,
            detail,
            progress,
        })
    };
    match phase {
        Phase::Idle => None,
        Phase::Countdown { pose, remaining_s } => {
            let (name, hint) = pose_hint(*pose);
            let done = if countdown_s > 0.0 {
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
        Phase::Capturing {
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
        Phase::Done(q) if recent => Some(done_view(q)),
        Phase::Failed(why) if recent => view("Calibration failed".into(), why.clone(), 0.0),
        Phase::Done(_) | Phase::Failed(_) => None,
    }
}

/// A finished calibration: its summary and every warning on a line of its own (the overlay
/// wraps them; none is cut).
fn done_view(q: &crate::calibration::CalibrationQuality) -> GuidedView {
    let detail = std::iter::once(q.summary())
        .chain(q.warnings.iter().map(|w| format!("warning: {w}")))
        .collect::<Vec<_>>()
        .join("\n");
    let title = if q.warnings.is_empty() {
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
fn mag_view(cap: &MagCapture, p: &Pipeline, now_s: f64) -> GuidedView {
    let progress = cap.progress();
    let name = |id: u8| {
        p.sensors()
            .find(|(i, _)| *i == id)
            .map_or_else(|| id.to_string(), |(_, s)| s.name().to_string())
    };
    let detail = progress
        .iter()
        .map(|m| format!("{} {:.0}%", name(m.id), 100.0 * m.coverage))
        .collect::<Vec<_>>()
        .join(" · ");
    let weakest = progress.iter().map(|m| m.coverage).fold(1.0, f64::min);
    GuidedView {
        title: format!(
            "Turn each sensor slowly in all directions ({:.0} s)",
            cap.elapsed_s(now_s)
        ),
        detail,
        progress: (weakest / TARGET_COVERAGE).min(1.0),
    }
}
