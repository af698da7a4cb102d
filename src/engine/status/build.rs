//! Making the [`Status`] from the engine's parts: one function per object of the status.
//!
//! Owns reading the engine's state into facts. Must not phrase anything for a screen (the TUI's
//! words are `App::refresh`'s) nor do I/O.

use super::{
    AbsentStatus, AnglesStatus, ArmCalibrationStatus, ArmStatus, AssignmentState, AssignmentStatus,
    CalibrationState, CalibrationStatus, ElbowStatus, FaultStatus, FilterPhase, FilterStatus,
    GuidedStatus, HeadingStatus, IdentifyStatus, IsbStatus, Keyed, LinkPhase, LinkStatus,
    MagFieldStatus, MagStatus, PositionsStatus, RecordingStatus, SensorStatus, SetupStatus,
    ShoulderState, ShoulderStatus, Status,
};
use crate::acquisition::LinkState;
use crate::calibration::Phase;
use crate::engine::Engine;
use crate::fusion::Mode;
use crate::kinematics::{ArmState, Arms, BodySegment, Side, quat_to_wxyz};

impl Engine {
    /// The session at `now_s` (session time): the one value every reader reads.
    pub fn status(&self, now_s: f64) -> Status {
        let p = self.pipeline();
        let arms = p.body().kind();
        let both = arms == Arms::Both;
        let first = arms.sides()[0];
        let truth = |side: Side| {
            self.truth_of(side)
                .map(|(t, v)| AnglesStatus::from_values(t, v))
        };
        Status {
            t: now_s,
            link: link_status(
                self.source_label(),
                self.link(),
                self.health().link_backlog_lost_frames(),
                self.boards(),
            ),
            sensors: Keyed(sensor_statuses(self, now_s)),
            calibration: calibration_status(self, now_s),
            angles: p
                .arm_output(first)
                .filter(|_| !both)
                .map(|o| measured_angles(now_s, &o)),
            filter: Keyed(filter_statuses(self, now_s)),
            heading_correction: match both {
                true => HeadingStatus {
                    mode: self.config().heading_correction_mode(),
                    elbow: None,
                    shoulder: None,
                },
                false => heading_status(self, first),
            },
            sim_angles: truth(first).filter(|_| !both),
            arms: both.then(|| {
                Keyed(
                    arms.sides()
                        .iter()
                        .map(|&side| (side.name().to_string(), arm_status(self, side, now_s)))
                        .collect(),
                )
            }),
            recording: self.recording().map(|(dir, st)| RecordingStatus {
                dir: dir.display().to_string(),
                written: st.written,
                dropped: st.dropped,
                error: st.last_error,
                elapsed_s: st.elapsed.as_secs_f64(),
            }),
            setup: setup_status(self, now_s),
            warnings: self
                .absent_sensors(now_s)
                .iter()
                .map(ToString::to_string)
                .chain(
                    self.boards()
                        .into_iter()
                        .flat_map(|b| b.conflicts.iter().map(ToString::to_string)),
                )
                .collect(),
        }
    }
}

/// One arm of a body with both arms.
fn arm_status(e: &Engine, side: Side, now_s: f64) -> ArmStatus {
    let cal = e
        .calibration()
        .and_then(|c| c.calibration.arm(side).cloned());
    ArmStatus {
        side,
        angles: e
            .pipeline()
            .arm_output(side)
            .map(|o| measured_angles(now_s, &o)),
        sim_angles: e
            .truth_of(side)
            .map(|(t, v)| AnglesStatus::from_values(t, v)),
        heading_correction: heading_status(e, side),
        calibration: cal.map(|c| ArmCalibrationStatus {
            quality: c.quality.summary(),
            warnings: c.quality.warnings.clone(),
            headings_unobservable: c.quality.heading_unobservable,
        }),
    }
}

/// The link from its latest report; `backlog_lost` of its lost frames were inside a connect
/// backlog.
fn link_status(
    source: &str,
    l: Option<&crate::acquisition::LinkSnapshot>,
    backlog_lost: u64,
    boards: Option<&crate::acquisition::boards::BoardsReport>,
) -> LinkStatus {
    let s = l.map(|l| l.stats).unwrap_or_default();
    let (boards, udp, dongle) = super::boards::views(boards);
    LinkStatus {
        source: source.to_string(),
        state: l.map_or(LinkPhase::Connecting, |l| match l.state {
            LinkState::Connecting => LinkPhase::Connecting,
            LinkState::Connected { .. } => LinkPhase::Connected,
            LinkState::Disconnected { .. } => LinkPhase::Disconnected,
            LinkState::Stopped => LinkPhase::Stopped,
        }),
        reason: l.and_then(|l| match &l.state {
            LinkState::Disconnected { reason } => Some(reason.clone()),
            _ => None,
        }),
        bytes: s.bytes,
        frames: s.frames,
        crc_errors: s.crc_errors,
        framing_errors: s.framing_errors,
        parse_errors: s.parse_errors,
        lost_frames: s.lost_frames.saturating_sub(backlog_lost),
        backlog_lost_frames: backlog_lost,
        undecodable_bytes: s.undecodable_bytes,
        reconnects: l.map_or(0, |l| l.reconnects),
        protocol: l.map(|l| l.protocol),
        paused: l.is_some_and(|l| l.paused),
        boards,
        udp,
        dongle,
    }
}

/// Every sensor the health tracker knows (the mapped ones are always known), in id order.
fn sensor_statuses(e: &Engine, now_s: f64) -> Vec<(String, SensorStatus)> {
    let p = e.pipeline();
    let mapped: std::collections::BTreeMap<u8, BodySegment> = p.sensors().collect();
    e.health()
        .snapshot(now_s)
        .sensors
        .iter()
        .map(|h| {
            let segment = mapped.get(&h.id).copied();
            let key = segment.map_or_else(|| format!("sensor{}", h.id), |s| s.to_string());
            let status = SensorStatus {
                id: h.id,
                segment,
                samples: h.samples,
                // The device clock gives the true rate; host receive times are bursty.
                rate_hz: h.device_rate_hz.unwrap_or(h.rate_hz),
                lost: h.lost,
                backlog: h.backlog,
                invalid: h.invalid,
                age_ms: h.age_s.map(|a| a * 1e3),
                norm_error_max: h.norm_error_max,
                slot: e.slot(h.id).map(|s| s.label()),
                state: h.state,
                nominal_rate_hz: e.nominal_rate_hz(h.id),
                norm_error: h.last_norm_error,
                quat: segment.and_then(|s| p.raw_orientation(s)).map(quat_to_wxyz),
            };
            (key, status)
        })
        .collect()
}

fn calibration_status(engine: &Engine, now_s: f64) -> CalibrationStatus {
    let cals = engine.calibrations();
    let phase = cals.phase();
    let running = matches!(phase, Phase::Countdown { .. } | Phase::Capturing { .. });
    let current = cals.current();
    let state = match (running || engine.mag_capture().is_some(), &current) {
        (true, _) => CalibrationState::Running,
        (false, Some(_)) => CalibrationState::Calibrated,
        (false, None) => CalibrationState::None,
    };
    let cal = current.as_ref().map(|c| c.calibration);
    let warnings = cal.map(crate::calibration::Calibration::warnings);
    let cfg = engine.config();
    let since = cals.finished_at_s().map(|t| now_s - t);
    CalibrationStatus {
        state,
        side: cfg.body.arms(),
        heading: cfg.calibration.heading,
        kind: cal.map(crate::calibration::Calibration::method),
        age_s: current.as_ref().map(|c| now_s - c.at_s),
        quality: cal.map(crate::calibration::Calibration::summary),
        warning: warnings.as_ref().and_then(|w| w.first().cloned()),
        prompt: phase.prompt().or_else(|| {
            engine
                .mag_capture()
                .map(|_| "turn each sensor slowly in all directions".to_string())
        }),
        solve_warnings: warnings.unwrap_or_default(),
        made_at_s: current.as_ref().map(|c| c.at_s),
        headings_unobservable: cal
            .is_some_and(crate::calibration::Calibration::heading_unobservable),
        guided: guided_status(&phase, cals.countdown_s(), since),
        magnetometer: engine.mag_capture().map(|cap| MagStatus {
            elapsed_s: cap.elapsed_s(now_s),
            coverage: cap.progress().iter().map(|m| (m.id, m.coverage)).collect(),
            target_coverage: crate::engine::magcal::TARGET_COVERAGE,
        }),
    }
}

fn guided_status(phase: &Phase, countdown_s: f64, since_s: Option<f64>) -> Option<GuidedStatus> {
    let since_s = since_s.unwrap_or(0.0);
    match phase {
        Phase::Idle => None,
        Phase::Countdown { pose, remaining_s } => Some(GuidedStatus::Countdown {
            pose: *pose,
            remaining_s: *remaining_s,
            countdown_s,
        }),
        Phase::Capturing {
            pose,
            progress,
            rejection,
        } => Some(GuidedStatus::Capturing {
            pose: *pose,
            progress: *progress,
            rejection: rejection.as_ref().map(ToString::to_string),
        }),
        Phase::Done(c) => Some(GuidedStatus::Done {
            summary: c.summary(),
            warnings: c.warnings(),
            since_s,
        }),
        Phase::Failed(why) => Some(GuidedStatus::Failed {
            why: why.clone(),
            since_s,
        }),
    }
}

/// The measured arm's angles, with what goes with them.
fn measured_angles(t: f64, o: &ArmState) -> AnglesStatus {
    let a = &o.angles;
    let v = |p: glam::DVec3| p.to_array();
    AnglesStatus {
        plane_valid: Some(a.plane_valid),
        isb: Some(IsbStatus {
            plane: a.isb.plane_of_elevation_deg,
            elevation: a.isb.elevation_deg,
            rotation: a.isb.axial_rotation_deg,
            valid: a.isb.valid,
        }),
        positions: Some(PositionsStatus {
            neck: v(o.positions.neck),
            shoulder: v(o.positions.shoulder),
            elbow: v(o.positions.elbow),
            wrist: v(o.positions.wrist),
        }),
        humeral_inclination: Some(a.humeral_inclination_deg),
        forearm_inclination: Some(a.forearm_inclination_deg),
        ..AnglesStatus::from_values(t, a.values())
    }
}

fn filter_statuses(e: &Engine, now_s: f64) -> Vec<(String, FilterStatus)> {
    let p = e.pipeline();
    p.sensors()
        .filter_map(|(_, seg)| {
            let (mode, status) = p.filter_status(seg)?;
            let mut r = FilterStatus {
                segment: seg,
                source: mode,
                state: board_phase(e, seg, now_s),
                rest: None,
                bias_dps: None,
                mag: None,
                drift_deg: p.heading_drift_deg(seg),
                accel_rejected_deg: None,
            };
            if let Some(s) = status.filter(|_| mode != Mode::Board) {
                r.state = match s.state {
                    crate::fusion::FilterState::Initialising => FilterPhase::Initialising,
                    crate::fusion::FilterState::Converged => FilterPhase::Converged,
                };
                r.rest = Some(s.at_rest.value);
                r.bias_dps = Some(s.gyro_bias_radps.map(f64::to_degrees));
                r.accel_rejected_deg = s.accel_rejected.value.then_some(s.accel_error_deg);
                r.mag = s.heading_from_mag.then_some(MagFieldStatus {
                    norm_ut: s.mag_norm_ut,
                    dip_deg: s.mag_dip_deg,
                    disturbed: s.mag_disturbed.value,
                    acquiring: s.mag_ref_norm_ut <= 0.0,
                });
            }
            Some((seg.to_string(), r))
        })
        .collect()
}

/// The board's own filter state for the sensor on `segment` (settling, ok, error code).
fn board_phase(e: &Engine, segment: BodySegment, now_s: f64) -> FilterPhase {
    let Some((id, _)) = e.pipeline().sensors().find(|(_, s)| *s == segment) else {
        return FilterPhase::Absent;
    };
    match e.health().sensor(id, now_s) {
        None => FilterPhase::Absent,
        Some(h) if h.samples == 0 => FilterPhase::Absent,
        Some(h) => match h.status.as_ref().filter(|st| st.err != 0) {
            Some(st) => FilterPhase::Error(st.err),
            None if h.settling => FilterPhase::Settling,
            None => FilterPhase::Ok,
        },
    }
}

/// The heading correction of the arm on `side`.
fn heading_status(engine: &Engine, side: Side) -> HeadingStatus {
    let st = engine.pipeline().heading_correction_status(side);
    let unobservable = engine
        .calibration()
        .and_then(|c| {
            c.calibration
                .arm(side)
                .map(|a| a.quality.heading_unobservable)
        })
        .unwrap_or(false);
    HeadingStatus {
        mode: st.mode,
        elbow: st.elbow.map(|e| ElbowStatus {
            applied: st.mode.elbow() && e.active,
            offset_deg: e.offset_deg,
            sigma_deg: e.sigma_deg,
            drift_deg_per_min: e.drift_rate_deg_per_min,
            needs_motion: e.needs_motion,
            last_update_age_s: e.last_update_age_s,
            active: e.active,
        }),
        shoulder: shoulder_status(&st, unobservable),
    }
}

/// The shoulder's heading: the filter's figures when its correction is on (the `h` advice
/// only when it cannot see the heading), else the drift bound's.
fn shoulder_status(
    st: &crate::pipeline::HeadingCorrectionStatus,
    unobservable: bool,
) -> Option<ShoulderStatus> {
    let since_reset_s = st.shoulder_drift.map_or(0.0, |d| d.since_reset_s);
    if let Some(f) = st.shoulder {
        let state = if f.cannot_see {
            ShoulderState::CannotSee
        } else if f.needs_motion {
            ShoulderState::NeedsMotion
        } else {
            ShoulderState::Tracking
        };
        return Some(ShoulderStatus {
            expected_deg: f.sigma_deg,
            since_reset_s,
            reset_due: f.cannot_see && !unobservable,
            elevation_affected: false,
            bound_deg: 2.0 * f.sigma_deg,
            applied: f.active,
            state: Some(state),
            offset_deg: Some(f.offset_deg),
            sigma_deg: Some(f.sigma_deg),
            drift_deg_per_min: Some(f.drift_rate_deg_per_min),
            updates: Some(f.updates),
            last_measurement: f.last_measurement,
            last_update_age_s: f.last_update_age_s,
        });
    }
    st.shoulder_drift.map(|s| ShoulderStatus {
        expected_deg: s.expected_deg,
        since_reset_s: s.since_reset_s,
        reset_due: s.reset_due && !unobservable,
        elevation_affected: false,
        bound_deg: s.bound_deg,
        applied: false,
        state: None,
        offset_deg: None,
        sigma_deg: None,
        drift_deg_per_min: None,
        updates: None,
        last_measurement: None,
        last_update_age_s: None,
    })
}

fn setup_status(engine: &Engine, now_s: f64) -> SetupStatus {
    let p = engine.pipeline();
    let segment_of = |id: u8| p.sensors().find(|(i, _)| *i == id).map(|(_, s)| s);
    let identify = engine.identify_active().then(|| {
        let named = engine.identified();
        IdentifyStatus {
            sensor: named.map(|n| n.id),
            segment: named.and_then(|n| segment_of(n.id)),
            slot: named.and_then(|n| engine.slot(n.id)).map(|s| s.label()),
            rate_dps: named.map(|n| n.rate_dps),
            moving: named.is_some_and(|n| n.moving),
        }
    });
    let cals = engine.calibrations();
    let fault = cals.setup_fault_at_s().and_then(|at| {
        let cal = cals.current()?.calibration;
        let (side, fault) = *cal.suspected().first()?;
        let message = match cal.kind() {
            Arms::Both => format!("{side} arm: {}", fault.message()),
            _ => fault.message(),
        };
        Some(FaultStatus {
            message,
            age_s: now_s - at,
        })
    });
    SetupStatus {
        subject: engine.subject().map(|s| s.name.clone()),
        calibration_restored: engine.calibration_restored(),
        identify,
        assignment: assignment_status(engine.assignment()),
        fault,
        absent: engine
            .absent_sensors(now_s)
            .iter()
            .map(|a| AbsentStatus {
                id: a.id,
                segment: a.segment,
                sentence: a.to_string(),
            })
            .collect(),
        missing_segments: p.unmapped_segments(),
    }
}

fn assignment_status(phase: crate::setup::AssignmentPhase) -> AssignmentStatus {
    use crate::setup::AssignmentPhase as A;
    match phase {
        A::Idle => AssignmentStatus::default(),
        A::Step {
            step,
            segment,
            measuring,
            progress,
            rates,
            ..
        } => AssignmentStatus {
            state: AssignmentState::Running,
            step: Some(segment),
            message: Some(crate::setup::assign::instruction(segment)),
            step_index: Some(step),
            measuring,
            progress,
            rates,
            ..AssignmentStatus::default()
        },
        A::Proposed { proposal, .. } => AssignmentStatus {
            state: AssignmentState::Proposed,
            proposal: Some(proposal.map().iter().map(|(id, s)| (*s, *id)).collect()),
            ..AssignmentStatus::default()
        },
        A::Failed(why) => AssignmentStatus {
            state: AssignmentState::Failed,
            message: Some(why),
            ..AssignmentStatus::default()
        },
    }
}
