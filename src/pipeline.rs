//! The live processing chain: acquisition events → per-sensor orientation (board quaternion or
//! host fusion) → calibration → kinematics, plus health accounting.
//!
//! One `Pipeline` serves the TUI, the headless monitor and replay, so they cannot disagree.
//! With `calibration.heading_correction = elbow` the forearm's heading is corrected from the
//! elbow's constraint before kinematics ([`crate::heading`], bookkeeping in `pipeline::heading`).
//! Pure and time-injected (`now_s` on the acquisition epoch's clock); no I/O, no terminal. The
//! keyboard's calibration actions arrive as [`CalibrationRequest`]s.

mod eventlog;
mod heading;
pub mod magcal;

use std::collections::BTreeMap;

use glam::DQuat;

pub use eventlog::EventLog;
pub use heading::HeadingCorrectionStatus;
pub use magcal::{MagCapture, MagProgress, MagResults};

use crate::acquisition::health::{HealthSettings, HealthTracker};
use crate::acquisition::{Event, LinkSnapshot, TimedSample};
use crate::calibration::Cue;
use crate::calibration::plausibility::{
    SetupFault, SideCheck, SideCheckSettings, SideVerdict, SwapCheck, SwapCheckSettings,
    SwapVerdict,
};
use crate::calibration::{self, Calibration, GuidedCalibration, GuidedOutcome};
use crate::config::Config;
use crate::fusion::magcal::MagCalibration;
use crate::fusion::{self, FilterSeed, Mode};
use crate::kinematics::{ArmState, BodyModel, Segment, forward, joint_angles, unit_quat_from_wxyz};
use crate::protocol::{Message, SampleFlags};

/// Fallback sample time for host fusion before the rate is known, s.
const DEFAULT_SAMPLE_TIME_S: f64 = 0.01;
/// The two arm boards' latest orientations are read as one instant when their sample times
/// differ by at most this much, s (boards of one device sample within a period of each other).
const ARM_PAIR_MAX_SKEW_S: f64 = 0.05;

/// What the operator asked of calibration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CalibrationRequest {
    /// T-pose then N-pose, guided.
    Guided,
    /// T-pose only.
    TPoseOnly,
    /// Re-solve headings from a fresh T-pose.
    HeadingReset,
    /// Cancel the running capture.
    Cancel,
    /// Restore the previous calibration.
    Undo,
    /// Guided magnetometer (hard/soft iron) calibration.
    Magnetometer,
}

/// One configured sensor and its orientation source.
#[derive(Debug)]
struct Slot {
    id: u8,
    segment: Segment,
    mode: Mode,
    filter: Option<fusion::Filter>,
    last_t_s: Option<f64>,
    /// Latest orientation (sensor → its earth frame), unit, if any valid one arrived.
    orientation: Option<DQuat>,
    /// Host time of [`Slot::orientation`], s.
    orientation_t_s: Option<f64>,
    /// The latest sample carried the device's SETTLING flag.
    settling: bool,
    /// The latest sample's gyro, rad/s, sensor frame (if it had one).
    gyro_radps: Option<[f64; 3]>,
    /// The host filter's heading offset when the current calibration was made, rad.
    delta_at_calibration: Option<f64>,
    /// Hard/soft-iron correction applied to this sensor's magnetometer.
    mag_cal: Option<MagCalibration>,
}

impl Slot {
    /// A sensor with nothing received yet.
    fn new(id: u8, segment: Segment, mode: Mode) -> Slot {
        Slot {
            id,
            segment,
            mode,
            filter: None,
            last_t_s: None,
            orientation: None,
            orientation_t_s: None,
            settling: false,
            gyro_radps: None,
            delta_at_calibration: None,
            mag_cal: None,
        }
    }
}

/// A finished guided calibration as the recording keeps it: which poses were captured when.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationRecord {
    /// Centre time of each pose window captured, in order (`tpose`, then `npose` if any), s.
    pub captures: Vec<(calibration::Pose, f64)>,
    /// True for a heading reset (mountings kept).
    pub heading_reset: bool,
    /// The solve's quality report.
    pub quality: calibration::CalibrationQuality,
}

/// A calibration in force, with when it was made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActiveCalibration<'a> {
    /// The solve.
    pub calibration: &'a Calibration,
    /// When it was made, s.
    pub at_s: f64,
}

/// The processing chain; see the module docs.
#[derive(Debug)]
pub struct Pipeline {
    model: BodyModel,
    slots: Vec<Slot>,
    health: HealthTracker,
    guided: GuidedCalibration,
    /// When each calibration on the guided machine's stack was made (current last), s.
    made_at_s: Vec<f64>,
    /// When the last guided sequence ended (calibrated or failed), s.
    finished_at_s: Option<f64>,
    countdown_s: f64,
    mag_capture: Option<MagCapture>,
    mag_results: Option<MagResults>,
    events_log: EventLog,
    /// Capture window length, s (for the centre time of a capture).
    window_s: f64,
    /// The phase at the last tick, and the poses captured in the running sequence.
    last_phase: calibration::Phase,
    captured: Vec<(calibration::Pose, f64)>,
    records: Vec<CalibrationRecord>,
    link: Option<LinkSnapshot>,
    device: Option<crate::protocol::DeviceInfo>,
    /// Incremented whenever the calibration in force changes (solve, adopt, undo).
    generation: u64,
    heading: heading::HeadingState,
    /// Whether the arm boards move as upper arm and forearm, since the calibration in force.
    swap_check: SwapCheck,
    /// Whether the arm rises in front of the body (the side is right), since then.
    side_check: SideCheck,
    /// When the motion check found a set-up mistake in the calibration in force, s.
    setup_fault_at_s: Option<f64>,
}

impl Pipeline {
    /// A pipeline for `cfg`'s sensors, body and calibration settings.
    pub fn new(cfg: &Config) -> Self {
        let slots = cfg
            .sensors
            .iter()
            .map(|s| Slot::new(s.id, s.segment, s.fusion))
            .collect::<Vec<_>>();
        let mut health = HealthTracker::new(HealthSettings::DEFAULT);
        for s in &slots {
            health.expect(s.id);
        }
        let timing = calibration::GuidedSettings {
            countdown_s: cfg.calibration.countdown_s,
            capture_s: cfg.calibration.window_s,
            ..calibration::GuidedSettings::DEFAULT
        };
        let guided = GuidedCalibration::new(cfg.body.side, cfg.calibration_settings(), timing);
        Pipeline {
            model: cfg.body_model(),
            slots,
            health,
            guided,
            made_at_s: Vec::new(),
            finished_at_s: None,
            countdown_s: cfg.calibration.countdown_s,
            mag_capture: None,
            mag_results: None,
            events_log: EventLog::default(),
            window_s: cfg.calibration.window_s,
            last_phase: calibration::Phase::Idle,
            captured: Vec::new(),
            records: Vec::new(),
            link: None,
            device: None,
            generation: 0,
            heading: heading::HeadingState::new(cfg.calibration.heading_correction_mode()),
            swap_check: SwapCheck::new(SwapCheckSettings::DEFAULT),
            side_check: SideCheck::new(SideCheckSettings::DEFAULT),
            setup_fault_at_s: None,
        }
    }

    /// Take one acquisition event.
    pub fn on_event(&mut self, ev: &Event, now_s: f64) {
        self.health.on_event(ev, now_s);
        self.events_log.on_event(ev, now_s);
        match ev {
            Event::Sample(ts) => self.on_sample(ts),
            Event::Stats(s) => self.link = Some(s.clone()),
            Event::Device(Message::Hello(info)) => self.device = Some(info.clone()),
            _ => {}
        }
    }

    fn on_sample(&mut self, ts: &TimedSample) {
        let Some(slot) = self.slots.iter_mut().find(|s| s.id == ts.sample.sensor_id) else {
            return;
        };
        let q = match slot.mode {
            Mode::Board => board_orientation(ts),
            Mode::Host6d | Mode::Host9d => fuse(slot, ts),
        };
        if let (Some(cap), Some(m)) = (self.mag_capture.as_mut(), ts.sample.mag_ut) {
            if !ts.sample.flags.has(SampleFlags::MAG_STALE) {
                cap.push(slot.id, m);
            }
        }
        slot.last_t_s = Some(ts.host_time_s);
        slot.settling = ts.sample.flags.has(SampleFlags::SETTLING);
        slot.gyro_radps = ts.sample.gyro_radps;
        let segment = slot.segment;
        if let Some(q) = q {
            slot.orientation = Some(q);
            slot.orientation_t_s = Some(ts.host_time_s);
            self.guided.push(ts.host_time_s, segment, q);
            if segment != Segment::Torso {
                self.check_arm_motion(ts.host_time_s);
            }
        }
        self.feed_heading(segment, ts);
    }

    /// Give an arm sample to the heading correction (after its orientation was stored).
    fn feed_heading(&mut self, segment: Segment, ts: &TimedSample) {
        if segment == Segment::Torso {
            return;
        }
        self.heading
            .note_sample(segment, ts.host_time_s, ts.sample.gyro_radps);
        let arm = [Segment::UpperArm, Segment::Forearm].map(|s| self.raw_orientations_partial(s));
        if let (Some(cal), [Some(ua), Some(fa)]) = (self.guided.current(), arm) {
            self.heading.update(ts.host_time_s, cal, [ua, fa]);
        }
    }

    /// Feed the arm boards' calibrated orientations to the motion check; a swap it finds
    /// becomes a warning of the calibration in force.
    fn check_arm_motion(&mut self, t_s: f64) {
        let decided = self.swap_check.verdict().is_some() && self.side_check.verdict().is_some();
        let Some(cal) = self.guided.current().filter(|_| !decided) else {
            return;
        };
        let arm = |seg: Segment| {
            let s = self.slots.iter().find(|s| s.segment == seg)?;
            Some((s.orientation?, s.orientation_t_s?))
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
        let side = cal.side;
        let mut fault = None;
        if self.swap_check.push(t_s, ua, fa) == Some(SwapVerdict::Swapped) {
            fault = Some(SetupFault::ArmSensorsSwapped);
        }
        let side_open = self.side_check.verdict().is_none();
        if let Some(a) = self.output().filter(|_| side_open).map(|o| o.angles) {
            let verdict = self
                .side_check
                .push(t_s, a.shoulder_plane_deg, a.shoulder_elevation_deg);
            if verdict == Some(SideVerdict::Mirrored) {
                fault = Some(SetupFault::WrongSide { configured: side });
            }
        }
        if let Some(f) = fault {
            if let Some(q) = self.guided.current_quality_mut() {
                q.suspect(f);
            }
            self.setup_fault_at_s = Some(t_s);
        }
    }

    /// A new calibration is in force: the set-up checks start over for it, and the heading
    /// correction follows it (rebased or reset).
    fn calibration_changed(&mut self, now_s: f64) {
        self.generation += 1;
        self.heading.sync(self.guided.current(), now_s);
        self.swap_check = SwapCheck::new(SwapCheckSettings::DEFAULT);
        self.side_check = SideCheck::new(SideCheckSettings::DEFAULT);
        self.setup_fault_at_s = None;
        for s in &mut self.slots {
            s.delta_at_calibration = s.filter.as_ref().map(fusion::Filter::delta_rad);
        }
    }

    /// The motion check's verdict on the arm boards since the calibration in force.
    pub fn swap_verdict(&self) -> Option<SwapVerdict> {
        self.swap_check.verdict()
    }

    /// The side check's verdict since the calibration in force.
    pub fn side_verdict(&self) -> Option<SideVerdict> {
        self.side_check.verdict()
    }

    /// When the motion check found a set-up mistake in the calibration in force, s.
    pub fn setup_fault_at_s(&self) -> Option<f64> {
        self.setup_fault_at_s
    }

    /// Put the sensors on the segments of `map` (a confirmed assignment). Each segment keeps
    /// its orientation source; host filters, magnetometer calibrations and health follow the
    /// sensor ids. The calibration in force belonged to the old map: it is dropped (undo
    /// brings it back).
    pub fn remap(&mut self, map: &[(u8, Segment)], now_s: f64) {
        let mode_of = |slots: &[Slot], seg: Segment| {
            slots
                .iter()
                .find(|s| s.segment == seg)
                .map_or(Mode::Board, |s| s.mode)
        };
        let mut old = std::mem::take(&mut self.slots);
        for &(id, segment) in map {
            let mode = mode_of(&old, segment);
            let slot = match old.iter().position(|s| s.id == id) {
                Some(i) => old.swap_remove(i),
                None => Slot::new(id, segment, mode),
            };
            self.health.expect(id);
            self.slots.push(Slot {
                segment,
                mode,
                ..slot
            });
        }
        self.guided.cancel();
        if self.guided.current().is_some() {
            self.guided.adopt(None);
            self.made_at_s.push(now_s);
            self.calibration_changed(now_s);
        }
    }

    /// Handle an operator request.
    pub fn request(&mut self, r: CalibrationRequest, now_s: f64) {
        match r {
            CalibrationRequest::Guided => self.guided.start(now_s),
            CalibrationRequest::TPoseOnly => self.guided.start_tpose_only(now_s),
            CalibrationRequest::HeadingReset if self.guided.current().is_none() => {
                log::warn!("heading reset needs a calibration first (press c)");
            }
            CalibrationRequest::HeadingReset => self.guided.start_heading_reset(now_s),
            CalibrationRequest::Cancel if self.mag_capture.take().is_some() => {
                log::info!("magnetometer calibration cancelled");
            }
            CalibrationRequest::Cancel => self.guided.cancel(),
            CalibrationRequest::Magnetometer => self.start_mag_capture(now_s),
            CalibrationRequest::Undo => {
                if self.guided.undo() {
                    self.made_at_s.pop();
                    self.calibration_changed(now_s);
                    match self.made_at_s.last() {
                        Some(t) => {
                            log::info!("calibration: undone, back to the one made at {t:.1} s")
                        }
                        None => log::info!("calibration: undone, now uncalibrated"),
                    }
                } else {
                    log::info!("calibration: nothing to undo");
                }
            }
        }
    }

    fn start_mag_capture(&mut self, now_s: f64) {
        self.guided.cancel();
        let ids: Vec<u8> = self.slots.iter().map(|s| s.id).collect();
        self.mag_capture = Some(MagCapture::new(now_s, ids));
        log::info!("magnetometer calibration: turn each sensor slowly in all directions");
    }

    fn tick_mag_capture(&mut self, now_s: f64) {
        let Some(cap) = self.mag_capture.as_mut() else {
            return;
        };
        if !cap.tick(now_s) {
            return;
        }
        let results = cap.finish();
        self.mag_capture = None;
        for (id, r) in &results {
            match r {
                Ok(c) => {
                    log::info!(
                        "magnetometer {id}: |B| {:.1} µT, residual {:.2} µT",
                        c.field_ut,
                        c.residual_ut
                    );
                    if let Some(s) = self.slots.iter_mut().find(|s| s.id == *id) {
                        s.mag_cal = Some(*c);
                        s.filter = None; // restart fusion with the corrected field
                    }
                }
                Err(e) => log::warn!("magnetometer {id}: not calibrated: {e}"),
            }
        }
        self.mag_results = Some(results);
    }

    /// Use these magnetometer calibrations (e.g. loaded from disk), by sensor id.
    pub fn set_mag_calibrations(&mut self, cals: &BTreeMap<u8, MagCalibration>) {
        for s in &mut self.slots {
            if let Some(c) = cals.get(&s.id) {
                s.mag_cal = Some(*c);
            }
        }
    }

    /// The magnetometer calibrations in force, by sensor id.
    pub fn mag_calibrations(&self) -> BTreeMap<u8, MagCalibration> {
        self.slots
            .iter()
            .filter_map(|s| Some((s.id, s.mag_cal?)))
            .collect()
    }

    /// Results of a magnetometer capture that just finished (once).
    pub fn take_mag_results(&mut self) -> Option<MagResults> {
        self.mag_results.take()
    }

    /// The magnetometer capture in progress.
    pub fn mag_capture(&self) -> Option<&MagCapture> {
        self.mag_capture.as_ref()
    }

    /// Advance time-driven state (the guided calibrations).
    pub fn tick(&mut self, now_s: f64) {
        self.tick_mag_capture(now_s);
        let outcome = self.guided.tick(now_s);
        if outcome.is_some() {
            self.finished_at_s = Some(now_s);
        }
        self.track_captures(now_s);
        match outcome {
            Some(GuidedOutcome::Calibrated(q)) => {
                log::info!("calibration: {}", q.summary());
                let heading_reset = self.guided.kind() == calibration::GuidedKind::HeadingReset;
                self.records.push(CalibrationRecord {
                    captures: std::mem::take(&mut self.captured),
                    heading_reset,
                    quality: (*q).clone(),
                });
                self.made_at_s.push(now_s);
                self.calibration_changed(now_s);
            }
            Some(GuidedOutcome::Failed(why)) => log::warn!("calibration failed: {why}"),
            None => {}
        }
        self.heading.sync(self.guided.current(), now_s);
    }

    /// Note when a pose window was accepted: the phase leaves `Capturing` without failing.
    fn track_captures(&mut self, now_s: f64) {
        use calibration::Phase;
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

    /// Calibrations finished since the last call (for the recording's events).
    pub fn take_calibration_records(&mut self) -> Vec<CalibrationRecord> {
        std::mem::take(&mut self.records)
    }

    /// Make `calibration` current (`None`: uncalibrated), e.g. a recorded one during replay
    /// (undo restores the previous).
    pub fn adopt_calibration(&mut self, calibration: Option<Calibration>, now_s: f64) {
        self.guided.adopt(calibration);
        self.made_at_s.push(now_s);
        self.calibration_changed(now_s);
    }

    /// Changes whenever the calibration in force does (a solve, an adoption, an undo).
    pub fn calibration_generation(&self) -> u64 {
        self.generation
    }

    /// The state of every host filter, to seed a replay with (see [`FilterSeed`]).
    pub fn fusion_seeds(&self) -> Vec<FilterSeed> {
        self.slots
            .iter()
            .filter_map(|s| {
                Some(FilterSeed {
                    sensor_id: s.id,
                    last_t_s: s.last_t_s,
                    filter: s.filter.clone()?,
                })
            })
            .collect()
    }

    /// Continue sensor `seed.sensor_id`'s host filter from a recorded state.
    pub fn apply_fusion_seed(&mut self, seed: &FilterSeed) {
        if let Some(s) = self.slots.iter_mut().find(|s| s.id == seed.sensor_id) {
            s.filter = Some(seed.filter.clone());
            s.last_t_s = seed.last_t_s;
        }
    }

    /// Start the stream over (a replay seeking backwards): filters, orientations and health
    /// start fresh; the calibration in force is kept.
    pub fn restart_stream(&mut self) {
        for s in &mut self.slots {
            s.filter = None;
            s.last_t_s = None;
            s.orientation = None;
            s.orientation_t_s = None;
        }
        self.health = HealthTracker::new(HealthSettings::DEFAULT);
        for s in &self.slots {
            self.health.expect(s.id);
        }
        self.link = None;
    }

    /// Time of the latest valid orientation of the sensor on `segment`, s.
    pub fn orientation_time_s(&self, segment: Segment) -> Option<f64> {
        self.slots
            .iter()
            .find(|s| s.segment == segment)?
            .orientation_t_s
    }

    /// The latest gyro reading of the sensor on each segment ([`Segment::ALL`] order), rad/s.
    pub fn latest_gyro(&self) -> [Option<[f64; 3]>; 3] {
        Segment::ALL.map(|seg| {
            self.slots
                .iter()
                .find(|s| s.segment == seg)
                .and_then(|s| s.gyro_radps)
        })
    }

    /// True when any sensor's latest sample carried the device's SETTLING flag.
    pub fn any_settling(&self) -> bool {
        self.slots.iter().any(|s| s.settling)
    }

    /// The device's HELLO, if one arrived.
    pub fn device(&self) -> Option<&crate::protocol::DeviceInfo> {
        self.device.as_ref()
    }

    /// Where sensor `id` is wired, from the device's HELLO (armcap firmware).
    pub fn slot(&self, id: u8) -> Option<crate::protocol::BusSlot> {
        self.device
            .as_ref()?
            .sensors
            .iter()
            .find(|s| s.id == id)?
            .slot
    }

    /// Raw (uncalibrated) orientation of each segment's sensor, if all three have one.
    pub fn raw_orientations(&self) -> Option<[DQuat; 3]> {
        let mut out = [DQuat::IDENTITY; 3];
        for seg in Segment::ALL {
            out[seg.index()] = self.slots.iter().find(|s| s.segment == seg)?.orientation?;
        }
        Some(out)
    }

    /// The calibrated arm now, if calibrated and every sensor has reported.
    pub fn output(&self) -> Option<ArmState> {
        let raw = self.raw_orientations()?;
        let mut segments = self.guided.current()?.apply(&raw);
        self.heading.apply(&mut segments);
        Some(ArmState {
            segments,
            positions: forward(&self.model, &segments),
            angles: joint_angles(&self.model, &segments),
        })
    }

    /// Heading correction in force and the elbow filter's / shoulder detector's state.
    pub fn heading_correction_status(&self) -> HeadingCorrectionStatus {
        self.heading.status()
    }

    /// The heading correction's whole state, to seed a replay with (opaque JSON).
    pub fn heading_seed(&self) -> Option<serde_json::Value> {
        serde_json::to_value(&self.heading).ok()
    }

    /// Continue the heading correction from a recorded state; false if it does not parse.
    pub fn apply_heading_seed(&mut self, seed: &serde_json::Value) -> bool {
        match serde_json::from_value(seed.clone()) {
            Ok(state) => {
                self.heading = state;
                true
            }
            Err(_) => false,
        }
    }

    /// Switch the heading correction (`elbow` / `off`) at run time. The estimate keeps running
    /// while off, so switching on applies a current one at once.
    pub fn set_heading_correction(&mut self, mode: crate::heading::HeadingCorrection) {
        self.heading.set_mode(mode);
    }

    /// The body model.
    pub fn model(&self) -> &BodyModel {
        &self.model
    }

    /// Health accounting.
    pub fn health(&self) -> &HealthTracker {
        &self.health
    }

    /// The calibration in force.
    pub fn calibration(&self) -> Option<ActiveCalibration<'_>> {
        let calibration = self.guided.current()?;
        Some(ActiveCalibration {
            calibration,
            at_s: self.made_at_s.last().copied().unwrap_or(0.0),
        })
    }

    /// The guided calibration state machine (for its phase).
    pub fn guided(&self) -> &GuidedCalibration {
        &self.guided
    }

    /// What the guided calibrations currently ask of the subject, if anything.
    pub fn cue(&self) -> Option<Cue> {
        if self.mag_capture.is_some() {
            return Some(Cue::Rotate);
        }
        match self.guided.phase() {
            calibration::Phase::Countdown { pose, .. }
            | calibration::Phase::Capturing { pose, .. } => Some(match pose {
                calibration::Pose::TPose => Cue::TPose,
                calibration::Pose::NPose => Cue::NPose,
            }),
            _ => None,
        }
    }

    /// When the last guided sequence ended, s.
    pub fn guided_finished_at_s(&self) -> Option<f64> {
        self.finished_at_s
    }

    /// The guided countdown length, s.
    pub fn countdown_s(&self) -> f64 {
        self.countdown_s
    }

    /// Latest link report.
    pub fn link(&self) -> Option<&LinkSnapshot> {
        self.link.as_ref()
    }

    /// Orientation source and filter status of the sensor on `segment`.
    pub fn filter_status(&self, segment: Segment) -> Option<(Mode, Option<fusion::FilterStatus>)> {
        let s = self.slots.iter().find(|s| s.segment == segment)?;
        Some((s.mode, s.filter.as_ref().map(|f| f.status())))
    }

    /// Latest raw orientation of the sensor on `segment`, if any.
    pub fn raw_orientations_partial(&self, segment: Segment) -> Option<DQuat> {
        self.slots
            .iter()
            .find(|s| s.segment == segment)?
            .orientation
    }

    /// Nominal rate of sensor `id` from the device's HELLO, Hz (0 if unknown).
    pub fn nominal_rate_hz(&self, id: u8) -> f64 {
        self.device
            .as_ref()
            .and_then(|d| d.sensors.iter().find(|s| s.id == id))
            .map_or(0.0, |s| f64::from(s.rate_hz))
    }

    /// The board's own filter state for the sensor on `segment` (settling, ok, error code).
    pub fn board_state(&self, segment: Segment, now_s: f64) -> String {
        let Some(slot) = self.slots.iter().find(|s| s.segment == segment) else {
            return "absent".into();
        };
        match self.health.sensor(slot.id, now_s) {
            None => "absent".into(),
            Some(h) if h.samples == 0 => "absent".into(),
            Some(h) => match h.status.as_ref().filter(|st| st.err != 0) {
                Some(st) => format!("error 0x{:02x}", st.err),
                None if h.settling => "settling".into(),
                None => "ok".into(),
            },
        }
    }

    /// Heading drift of the sensor on `segment` since the last (heading) calibration, degrees:
    /// how far the host filter's magnetometer heading correction has moved since then. `None`
    /// for board quaternions (a 6-axis DMP cannot observe its own drift).
    pub fn heading_drift_deg(&self, segment: Segment) -> Option<f64> {
        let s = self.slots.iter().find(|s| s.segment == segment)?;
        let f = s.filter.as_ref().filter(|_| s.mode == Mode::Host9d)?;
        let base = s.delta_at_calibration?;
        Some(crate::kinematics::wrap_pi(f.delta_rad() - base).to_degrees())
    }

    /// Configured sensors as (id, segment).
    pub fn sensors(&self) -> impl Iterator<Item = (u8, Segment)> + '_ {
        self.slots.iter().map(|s| (s.id, s.segment))
    }

    /// Segments no configured sensor is mapped to (there are no joint angles without all
    /// three), in [`Segment::ALL`] order.
    pub fn unmapped_segments(&self) -> Vec<Segment> {
        Segment::ALL
            .into_iter()
            .filter(|seg| !self.slots.iter().any(|s| s.segment == *seg))
            .collect()
    }
}

/// The board's quaternion, normalised, or `None` if it is not a usable rotation (the one rule:
/// [`crate::kinematics::unit_quat_from_wxyz`]).
fn board_orientation(ts: &TimedSample) -> Option<DQuat> {
    unit_quat_from_wxyz(ts.sample.quat_wxyz?)
}

/// Run the slot's host filter on the sample's raw channels.
fn fuse(slot: &mut Slot, ts: &TimedSample) -> Option<DQuat> {
    let s = &ts.sample;
    let (gyro, accel) = (s.gyro_radps?, s.accel_mps2?);
    let mag = match slot.mode {
        Mode::Host9d if !s.flags.has(SampleFlags::MAG_STALE) => {
            s.mag_ut.map(|m| slot.mag_cal.map_or(m, |c| c.apply(m)))
        }
        _ => None,
    };
    let dt = slot
        .last_t_s
        .map(|t| ts.host_time_s - t)
        .filter(|d| *d > 0.0);
    let filter = slot.filter.get_or_insert_with(|| {
        fusion::Filter::new(
            fusion::Settings::DEFAULT,
            dt.unwrap_or(DEFAULT_SAMPLE_TIME_S),
        )
    });
    filter.update_dt(dt.unwrap_or(filter.sample_time_s()), gyro, accel, mag);
    let q = if slot.mode == Mode::Host9d {
        filter.quat_9d()
    } else {
        filter.quat_6d()
    };
    q.is_finite().then_some(q)
}
