//! The calibration in force and its lifecycle: the guided captures (T+N, T-pose only, heading
//! reset), undo, calibrations adopted from elsewhere (a replayed session's, a subject
//! profile's), and the set-up checks of the calibration in force (arm boards swapped, wrong
//! side, from the motion after the solve).
//!
//! Every change of the calibration in force comes out as a [`CalibrationChange`] from the step
//! that made it (a solve from [`Calibrations::tick`], an undo, an adoption), so the engine
//! records, announces and applies it where it happens; nothing polls. Each calibration
//! remembers the sensor map it was made under: an undo never brings back one solved for
//! another map.
//!
//! Owns the guided machine, the undo stack with when and under which map each entry was made,
//! and the plausibility checks. Must not own the signal chain ([`crate::pipeline`], which is
//! handed the calibration in force) nor do I/O.

use glam::DQuat;

use crate::calibration::plausibility::{
    SetupFault, SideCheck, SideCheckSettings, SideVerdict, SwapCheck, SwapCheckSettings,
    SwapVerdict,
};
use crate::calibration::{
    self, Calibration, GuidedCalibration, GuidedKind, GuidedOutcome, Phase, Pose,
};
use crate::config::Config;
use crate::kinematics::{Arms, BodySegment, Segment, Side};
use crate::pipeline::{CalibrationRequest, Pipeline};
use crate::recording::session::{CalibrationOrigin, PoseTime};

/// The two arm boards' latest orientations are read as one instant when their sample times
/// differ by at most this much, s (boards of one device sample within a period of each other).
const ARM_PAIR_MAX_SKEW_S: f64 = 0.05;

/// A sensor map: (sensor id, segment), sorted.
pub type SensorMap = Vec<(u8, BodySegment)>;

/// The motion checks of one arm since the calibration in force.
#[derive(Debug)]
struct ArmChecks {
    side: Side,
    /// Whether its boards move as upper arm and forearm.
    swap: SwapCheck,
    /// Whether it rises in front of the body (the side is right).
    side_check: SideCheck,
}

impl ArmChecks {
    fn new(side: Side) -> ArmChecks {
        ArmChecks {
            side,
            swap: SwapCheck::new(SwapCheckSettings::DEFAULT),
            side_check: SideCheck::new(SideCheckSettings::DEFAULT),
        }
    }
}

/// The calibration in force changed.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationChange {
    /// How it came about.
    pub origin: CalibrationOrigin,
    /// The poses it was solved from, with their times (empty unless solved).
    pub poses: Vec<PoseTime>,
    /// When the calibration now in force was made, session time, s (an undo's is the earlier
    /// one's).
    pub made_at_s: f64,
}

/// A calibration in force, with when it was made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActiveCalibration<'a> {
    /// The solve.
    pub calibration: &'a Calibration,
    /// When it was made, s.
    pub at_s: f64,
}

/// When, and under which sensor map, an entry of the undo stack was made.
#[derive(Clone, Debug, PartialEq)]
struct Made {
    at_s: f64,
    map: SensorMap,
}

/// The calibration lifecycle; see the module docs.
#[derive(Debug)]
pub struct Calibrations {
    guided: GuidedCalibration,
    /// One entry per calibration on the guided machine's stack (current last).
    made: Vec<Made>,
    /// When the last guided sequence ended (calibrated or failed), s.
    finished_at_s: Option<f64>,
    countdown_s: f64,
    /// Capture window length, s (for the centre time of a capture).
    window_s: f64,
    /// The phase at the last tick, and the poses captured in the running sequence.
    last_phase: Phase,
    captured: Vec<(Pose, f64)>,
    /// The body's arms.
    arms: Arms,
    /// Each arm's motion checks, since the calibration in force.
    checks: Vec<ArmChecks>,
    /// When the motion check found a set-up mistake in the calibration in force, s.
    setup_fault_at_s: Option<f64>,
}

impl Calibrations {
    /// No calibration, for `cfg`'s body and calibration settings.
    pub fn new(cfg: &Config) -> Calibrations {
        let timing = calibration::GuidedSettings {
            countdown_s: cfg.calibration.countdown_s,
            capture_s: cfg.calibration.window_s,
            ..calibration::GuidedSettings::DEFAULT
        };
        Calibrations {
            guided: GuidedCalibration::new(cfg.body.arms(), cfg.calibration_settings(), timing),
            made: Vec::new(),
            finished_at_s: None,
            countdown_s: cfg.calibration.countdown_s,
            window_s: cfg.calibration.window_s,
            last_phase: Phase::Idle,
            captured: Vec::new(),
            arms: cfg.body.arms(),
            checks: cfg
                .body
                .arms()
                .sides()
                .iter()
                .map(|&s| ArmChecks::new(s))
                .collect(),
            setup_fault_at_s: None,
        }
    }

    /// Feed one sensor's orientation (every one may be pushed; only capture windows keep it).
    pub fn push(&mut self, t_s: f64, segment: BodySegment, q: DQuat) {
        self.guided.push(t_s, segment, q);
    }

    /// Start, cancel or undo at `now_s`; an undo under sensor map `map` returns the change.
    pub fn request(
        &mut self,
        r: CalibrationRequest,
        now_s: f64,
        map: &SensorMap,
    ) -> Option<CalibrationChange> {
        match r {
            CalibrationRequest::Guided => self.guided.start(now_s),
            CalibrationRequest::TPoseOnly => self.guided.start_tpose_only(now_s),
            CalibrationRequest::HeadingReset => self.guided.start_heading_reset(now_s),
            CalibrationRequest::Cancel => self.guided.cancel(),
            CalibrationRequest::Undo => return self.undo(now_s, map),
            CalibrationRequest::Magnetometer => self.guided.cancel(),
        }
        None
    }

    /// Whether an undo under `map` would bring back a calibration (or none) made under it.
    pub fn can_undo(&self, map: &SensorMap) -> Result<(), String> {
        let Some(previous) = self.made.len().checked_sub(2).map(|i| &self.made[i]) else {
            return match self.made.len() {
                0 => Err("nothing to undo".into()),
                _ => Ok(()), // back to uncalibrated
            };
        };
        if previous.map != *map {
            return Err(
                "the calibration before this one was made for another sensor map: calibrate \
                 again (c)"
                    .into(),
            );
        }
        Ok(())
    }

    fn undo(&mut self, _now_s: f64, map: &SensorMap) -> Option<CalibrationChange> {
        if self.can_undo(map).is_err() || !self.guided.undo() {
            return None;
        }
        self.made.pop();
        self.changed();
        let made_at_s = self.made.last().map_or(0.0, |m| m.at_s);
        match self.made.last() {
            Some(m) => log::info!(
                "calibration: undone, back to the one made at {:.1} s",
                m.at_s
            ),
            None => log::info!("calibration: undone, now uncalibrated"),
        }
        Some(CalibrationChange {
            origin: CalibrationOrigin::Undo,
            poses: Vec::new(),
            made_at_s,
        })
    }

    /// Advance the guided machine at `now_s` under sensor map `map`; a solve returns the change.
    pub fn tick(&mut self, now_s: f64, map: &SensorMap) -> Option<CalibrationChange> {
        let outcome = self.guided.tick(now_s);
        if outcome.is_some() {
            self.finished_at_s = Some(now_s);
        }
        self.track_captures(now_s);
        match outcome {
            Some(GuidedOutcome::Calibrated(q)) => {
                log::info!("calibration: {}", q.summary());
                let poses = std::mem::take(&mut self.captured)
                    .into_iter()
                    .map(|(pose, t)| PoseTime { pose, t })
                    .collect();
                self.made.push(Made {
                    at_s: now_s,
                    map: map.clone(),
                });
                self.changed();
                Some(CalibrationChange {
                    origin: CalibrationOrigin::Solved,
                    poses,
                    made_at_s: now_s,
                })
            }
            Some(GuidedOutcome::Failed(_)) => {
                if let Some(seg) = self.guided.take_silent_sensor()
                    && let Some(&(id, _)) = map.iter().find(|(_, s)| *s == seg)
                {
                    self.guided.name_silent_sensor(seg, id);
                }
                if let Phase::Failed(why) = self.guided.phase() {
                    log::warn!("calibration failed: {why}");
                }
                None
            }
            None => None,
        }
    }

    /// Note when a pose window was accepted: the phase leaves `Capturing` without failing.
    fn track_captures(&mut self, now_s: f64) {
        let phase = self.guided.phase();
        if let Phase::Capturing { pose, .. } = &self.last_phase {
            let left = !matches!(&phase, Phase::Capturing { pose: p, .. } if p == pose);
            let failed = matches!(phase, Phase::Failed(_) | Phase::Idle);
            if left && !failed {
                self.captured.push((*pose, now_s - self.window_s / 2.0));
            }
        }
        if matches!(phase, Phase::Failed(_) | Phase::Idle) {
            self.captured.clear();
        }
        self.last_phase = phase;
    }

    /// Make `calibration` current (`None`: uncalibrated), made at `made_at_s` under `map`: a
    /// replayed session's recorded one, or a subject profile's (undo restores the previous).
    pub fn adopt(
        &mut self,
        calibration: Option<Calibration>,
        made_at_s: f64,
        map: &SensorMap,
    ) -> CalibrationChange {
        self.guided.adopt(calibration);
        self.made.push(Made {
            at_s: made_at_s,
            map: map.clone(),
        });
        self.changed();
        CalibrationChange {
            origin: CalibrationOrigin::Adopted,
            poses: Vec::new(),
            made_at_s,
        }
    }

    /// The sensor map became `map` (a confirmed assignment) at `now_s`: a running sequence
    /// stops, and a calibration made under another map is dropped (undo cannot bring it back
    /// under this map). A map that did not change keeps the calibration.
    pub fn remapped(&mut self, now_s: f64, map: &SensorMap) -> Option<CalibrationChange> {
        self.guided.cancel();
        let current = self.made.last()?;
        if current.map == *map || self.guided.current().is_none() {
            return None;
        }
        self.guided.adopt(None);
        self.made.push(Made {
            at_s: now_s,
            map: map.clone(),
        });
        self.changed();
        Some(CalibrationChange {
            origin: CalibrationOrigin::Undo,
            poses: Vec::new(),
            made_at_s: now_s,
        })
    }

    /// A new calibration is in force: the set-up checks start over for it.
    fn changed(&mut self) {
        for c in &mut self.checks {
            *c = ArmChecks::new(c.side);
        }
        self.setup_fault_at_s = None;
    }

    /// Feed the calibrated orientations of the boards of the arm `segment` belongs to (from
    /// `p`) at `t_s` to its motion checks; a mistake they find becomes a warning of that arm's
    /// calibration in force.
    pub fn check_arm_motion(&mut self, t_s: f64, segment: BodySegment, p: &Pipeline) {
        let arms = self.arms;
        let Some(i) = self.checks.iter().position(|c| segment.belongs_to(c.side)) else {
            return;
        };
        let c = &mut self.checks[i];
        let side = c.side;
        let decided = c.swap.verdict().is_some() && c.side_check.verdict().is_some();
        let Some(cal) = self
            .guided
            .current()
            .and_then(|b| b.arm(side))
            .filter(|_| !decided)
        else {
            return;
        };
        let arm = |seg: Segment| {
            let seg = BodySegment::of(seg, side, arms);
            Some((p.raw_orientation(seg)?, p.orientation_time_s(seg)?))
        };
        let (Some((ua, t_ua)), Some((fa, t_fa))) = (arm(Segment::UpperArm), arm(Segment::Forearm))
        else {
            return;
        };
        if (t_ua - t_fa).abs() > ARM_PAIR_MAX_SKEW_S {
            return;
        }
        let ua = cal.apply_one(Segment::UpperArm, ua);
        let fa = cal.apply_one(Segment::Forearm, fa);
        let mut fault = None;
        if c.swap.push(t_s, ua, fa) == Some(SwapVerdict::Swapped) {
            fault = Some(SetupFault::ArmSensorsSwapped);
        }
        let side_open = c.side_check.verdict().is_none();
        if let Some(a) = p.arm_output(side).filter(|_| side_open).map(|o| o.angles) {
            let verdict = c
                .side_check
                .push(t_s, a.shoulder_plane_deg, a.shoulder_elevation_deg);
            if verdict == Some(SideVerdict::Mirrored) {
                fault = Some(SetupFault::WrongSide { configured: side });
            }
        }
        if let Some(f) = fault {
            if let Some(body) = self.guided.current_mut() {
                if let Some(arm) = body.arm_mut(side) {
                    arm.quality.suspect(f);
                }
                body.settle_side_faults();
            }
            self.setup_fault_at_s = Some(t_s);
        }
    }

    /// The calibration in force.
    pub fn current(&self) -> Option<ActiveCalibration<'_>> {
        let calibration = self.guided.current()?;
        Some(ActiveCalibration {
            calibration,
            at_s: self.made.last().map_or(0.0, |m| m.at_s),
        })
    }

    /// The guided machine's phase.
    pub fn phase(&self) -> Phase {
        self.guided.phase()
    }

    /// The running sequence's kind.
    pub fn kind(&self) -> GuidedKind {
        self.guided.kind()
    }

    /// When the last guided sequence ended, s.
    pub fn finished_at_s(&self) -> Option<f64> {
        self.finished_at_s
    }

    /// The guided countdown length, s.
    pub fn countdown_s(&self) -> f64 {
        self.countdown_s
    }

    /// The motion check's verdict on the first arm's boards since the calibration in force.
    pub fn swap_verdict(&self) -> Option<SwapVerdict> {
        self.checks[0].swap.verdict()
    }

    /// The side check's verdict on the first arm since the calibration in force.
    pub fn side_verdict(&self) -> Option<SideVerdict> {
        self.checks[0].side_check.verdict()
    }

    /// The motion checks' verdicts on the arm on `side`: (boards swapped?, side?).
    pub fn arm_verdicts(&self, side: Side) -> Option<(Option<SwapVerdict>, Option<SideVerdict>)> {
        let c = self.checks.iter().find(|c| c.side == side)?;
        Some((c.swap.verdict(), c.side_check.verdict()))
    }

    /// When the motion check found a set-up mistake in the calibration in force, s.
    pub fn setup_fault_at_s(&self) -> Option<f64> {
        self.setup_fault_at_s
    }
}
