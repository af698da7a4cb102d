//! The signal chain: per-sensor orientation (the board's quaternion or host fusion) → the
//! calibration it is given → the shoulder and elbow heading corrections → kinematics, for
//! every arm of the body.
//!
//! One `Pipeline` serves live, replay and every offline run, inside the session engine. The
//! sensors are slots keyed by their segment of the body; each tracked arm is an `ArmChain`
//! over three of them (the torso's shared), with its own heading corrections
//! (`calibration.heading_correction`): with `shoulder` (or `both`) each upper arm's heading
//! against the torso is estimated by the shoulder's filter (from orientations, gyros and
//! accelerometers) and turns the upper arm and the forearm; with `elbow` (or `both`) each
//! forearm's heading is corrected from its elbow's constraint, the elbow being told the
//! humerus's axial rotation read with the shoulder's correction ([`crate::heading`],
//! bookkeeping in `pipeline::heading`). Pure and time-injected (sample times on the session
//! clock).
//!
//! Owns the per-sensor slots and what flows through them. Must not own the calibration's
//! lifecycle (captures, undo, records, set-up checks), health accounting, the magnetometer
//! capture or set-up: those are the engine's, which hands this chain the calibration in force.

mod heading;

use std::collections::BTreeMap;

use glam::DQuat;

pub use heading::HeadingCorrectionStatus;

use crate::acquisition::TimedSample;
use crate::calibration::Calibration;
use crate::config::Config;
use crate::fusion::magcal::MagCalibration;
use crate::fusion::{self, FilterSeed, Mode};
use crate::kinematics::{
    ArmState, Body, BodyModel, BodySegment, BodyState, Segment, Side, forward, joint_angles,
    unit_quat_from_wxyz,
};
use crate::protocol::SampleFlags;

/// Fallback sample time for host fusion before the rate is known, s.
const DEFAULT_SAMPLE_TIME_S: f64 = 0.01;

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
    /// Its segment, resolved to its arm.
    segment: BodySegment,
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
    /// The latest sample's accelerometer, m/s², sensor frame (if it had one).
    accel_mps2: Option<[f64; 3]>,
    /// The host filter's heading offset when the current calibration was made, rad.
    delta_at_calibration: Option<f64>,
    /// Hard/soft-iron correction applied to this sensor's magnetometer.
    mag_cal: Option<MagCalibration>,
}

impl Slot {
    /// A sensor with nothing received yet.
    fn new(id: u8, segment: BodySegment, mode: Mode) -> Slot {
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
            accel_mps2: None,
            delta_at_calibration: None,
            mag_cal: None,
        }
    }
}

/// One tracked arm: its model and its heading correction.
#[derive(Debug)]
struct ArmChain {
    model: BodyModel,
    heading: heading::HeadingState,
}

/// The signal chain; see the module docs.
#[derive(Debug)]
pub struct Pipeline {
    body: Body,
    slots: Vec<Slot>,
    arms: Vec<ArmChain>,
    /// The calibration the engine put in force.
    calibration: Option<Calibration>,
}

impl Pipeline {
    /// A chain for `cfg`'s sensors, body and heading correction, uncalibrated.
    pub fn new(cfg: &Config) -> Self {
        let body = cfg.body();
        let mode = cfg.heading_correction_mode();
        Pipeline {
            arms: body
                .arms
                .iter()
                .map(|&model| ArmChain {
                    model,
                    heading: heading::HeadingState::new(mode, model),
                })
                .collect(),
            body,
            slots: cfg
                .sensor_map()
                .into_iter()
                .map(|(id, segment, mode)| Slot::new(id, segment, mode))
                .collect(),
            calibration: None,
        }
    }

    /// Take one sample: the orientation of its sensor's segment, when it gave a usable one
    /// (a sample of an unmapped sensor, or one with no usable orientation, gives `None`).
    pub fn on_sample(&mut self, ts: &TimedSample) -> Option<(BodySegment, DQuat)> {
        let slot = self
            .slots
            .iter_mut()
            .find(|s| s.id == ts.sample.sensor_id)?;
        let q = match slot.mode {
            Mode::Board => board_orientation(ts),
            Mode::Host6d | Mode::Host9d => fuse(slot, ts),
        };
        slot.last_t_s = Some(ts.host_time_s);
        slot.settling = ts.sample.flags.has(SampleFlags::SETTLING);
        slot.gyro_radps = ts.sample.gyro_radps;
        slot.accel_mps2 = ts.sample.accel_mps2;
        let segment = slot.segment;
        if let Some(q) = q {
            slot.orientation = Some(q);
            slot.orientation_t_s = Some(ts.host_time_s);
        }
        self.feed_heading(segment, ts, q);
        q.map(|q| (segment, q))
    }

    /// Give a sample to its arm's heading correction (after its orientation was stored); a
    /// torso sample to every arm's.
    fn feed_heading(&mut self, segment: BodySegment, ts: &TimedSample, q: Option<DQuat>) {
        let (t, s) = (ts.host_time_s, &ts.sample);
        let channels = (s.gyro_radps, s.accel_mps2);
        if segment.is_torso() {
            for chain in &mut self.arms {
                chain.heading.note_sample(Segment::Torso, t, q, channels);
            }
            return;
        }
        let arms = self.body.kind();
        let Some(side) = segment.side.or(arms.single()) else {
            return;
        };
        let cal = self.calibration.as_ref().and_then(|c| c.arm(side));
        let Some(chain) = self.arms.iter_mut().find(|a| a.model.side == side) else {
            return;
        };
        chain.heading.note_sample(segment.segment, t, q, channels);
        if let Some(cal) = cal {
            chain.heading.update(t, cal, &chain.model);
        }
    }

    /// Put `calibration` in force from session time `now_s` (`None`: uncalibrated). Each arm's
    /// heading correction follows its arm's solve (rebased when only headings changed, else
    /// reset), and host filters note their heading offset (for the drift shown since then).
    pub fn set_calibration(&mut self, calibration: Option<&Calibration>, now_s: f64) {
        self.calibration = calibration.cloned();
        for chain in &mut self.arms {
            let arm = self
                .calibration
                .as_ref()
                .and_then(|c| c.arm(chain.model.side));
            chain.heading.sync(arm, now_s);
        }
        for s in &mut self.slots {
            s.delta_at_calibration = s.filter.as_ref().map(fusion::Filter::delta_rad);
        }
    }

    /// The calibration in force.
    pub fn calibration(&self) -> Option<&Calibration> {
        self.calibration.as_ref()
    }

    /// Put the sensors on the segments of `map` (a confirmed assignment). Each segment keeps
    /// its orientation source; host filters and magnetometer calibrations follow the sensor
    /// ids.
    pub fn remap(&mut self, map: &[(u8, BodySegment)]) {
        let mode_of = |slots: &[Slot], seg: BodySegment| {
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
            self.slots.push(Slot {
                segment,
                mode,
                ..slot
            });
        }
    }

    /// Use this hard/soft-iron calibration for sensor `id` (its host filter starts over with
    /// the corrected field).
    pub fn set_mag_calibration(&mut self, id: u8, cal: MagCalibration) {
        if let Some(s) = self.slots.iter_mut().find(|s| s.id == id) {
            s.mag_cal = Some(cal);
            s.filter = None;
        }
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

    /// Start the stream over (a replay seeking backwards): filters and orientations start
    /// fresh; the calibration in force is kept.
    pub fn restart_stream(&mut self) {
        for s in &mut self.slots {
            s.filter = None;
            s.last_t_s = None;
            s.orientation = None;
            s.orientation_t_s = None;
        }
    }

    /// Time of the latest valid orientation of the sensor on `segment`, s.
    pub fn orientation_time_s(&self, segment: BodySegment) -> Option<f64> {
        self.slot_of(segment)?.orientation_t_s
    }

    /// The latest gyro reading of the sensor on each segment of the arm on `side`
    /// ([`Segment::ALL`] order), rad/s.
    pub fn latest_gyro(&self, side: Side) -> [Option<[f64; 3]>; 3] {
        self.body
            .kind()
            .arm_segments(side)
            .map(|seg| self.slot_of(seg).and_then(|s| s.gyro_radps))
    }

    /// The latest accelerometer reading of the sensor on each segment of the arm on `side`
    /// ([`Segment::ALL`] order), m/s².
    pub fn latest_accel(&self, side: Side) -> [Option<[f64; 3]>; 3] {
        self.body
            .kind()
            .arm_segments(side)
            .map(|seg| self.slot_of(seg).and_then(|s| s.accel_mps2))
    }

    /// True when any sensor's latest sample carried the device's SETTLING flag.
    pub fn any_settling(&self) -> bool {
        self.slots.iter().any(|s| s.settling)
    }

    /// Raw (uncalibrated) orientation of the sensors of the arm on `side` (torso, upper arm,
    /// forearm), if all three have one.
    pub fn raw_orientations(&self, side: Side) -> Option<[DQuat; 3]> {
        let [t, ua, fa] = self
            .body
            .kind()
            .arm_segments(side)
            .map(|seg| self.raw_orientation(seg));
        Some([t?, ua?, fa?])
    }

    /// Latest raw orientation of the sensor on `segment`, if any.
    pub fn raw_orientation(&self, segment: BodySegment) -> Option<DQuat> {
        self.slot_of(segment)?.orientation
    }

    /// The calibrated arm on `side` now, if calibrated and its three sensors have reported.
    pub fn arm_output(&self, side: Side) -> Option<ArmState> {
        let chain = self.arms.iter().find(|a| a.model.side == side)?;
        let raw = self.raw_orientations(side)?;
        let mut segments = self.calibration.as_ref()?.arm(side)?.apply(&raw);
        chain.heading.apply(&mut segments);
        Some(ArmState {
            side,
            segments,
            positions: forward(&chain.model, &segments),
            angles: joint_angles(&chain.model, &segments),
        })
    }

    /// The calibrated body now: every arm, if calibrated and every arm's sensors have
    /// reported.
    pub fn output(&self) -> Option<BodyState> {
        let arms = self
            .arms
            .iter()
            .map(|a| self.arm_output(a.model.side))
            .collect::<Option<Vec<_>>>()?;
        Some(BodyState { arms })
    }

    /// Heading correction in force and the elbow filter's / shoulder detector's state of the
    /// arm on `side` (the first arm's mode when there is no such arm).
    pub fn heading_correction_status(&self, side: Side) -> HeadingCorrectionStatus {
        let chain = self
            .arms
            .iter()
            .find(|a| a.model.side == side)
            .unwrap_or(&self.arms[0]);
        chain.heading.status()
    }

    /// Every arm's heading correction status, in body order.
    pub fn heading_correction_statuses(&self) -> Vec<(Side, HeadingCorrectionStatus)> {
        self.arms
            .iter()
            .map(|a| (a.model.side, a.heading.status()))
            .collect()
    }

    /// The heading correction's whole state, to seed a replay with (opaque JSON): the arm's
    /// state for one arm, a list of them (body order) for both.
    pub fn heading_seed(&self) -> Option<serde_json::Value> {
        match self.arms.as_slice() {
            [one] => serde_json::to_value(&one.heading).ok(),
            arms => serde_json::to_value(arms.iter().map(|a| &a.heading).collect::<Vec<_>>()).ok(),
        }
    }

    /// Continue the heading correction from a recorded state; false if it does not parse or
    /// is not of this body's arms.
    pub fn apply_heading_seed(&mut self, seed: &serde_json::Value) -> bool {
        let states: Vec<heading::HeadingState> = match seed {
            serde_json::Value::Array(_) => match serde_json::from_value(seed.clone()) {
                Ok(v) => v,
                Err(_) => return false,
            },
            _ => match serde_json::from_value(seed.clone()) {
                Ok(one) => vec![one],
                Err(_) => return false,
            },
        };
        if states.len() != self.arms.len() {
            return false;
        }
        for (chain, state) in self.arms.iter_mut().zip(states) {
            chain.heading = state.adopted(chain.model);
        }
        true
    }

    /// Switch the heading corrections (`both` / `elbow` / `shoulder` / `off`) at run time. The
    /// estimates keep running while off, so switching one on applies a current one at once.
    pub fn set_heading_correction(&mut self, mode: crate::heading::HeadingCorrection) {
        for chain in &mut self.arms {
            chain.heading.set_mode(mode);
        }
    }

    /// The body: its arms and their lengths.
    pub fn body(&self) -> &Body {
        &self.body
    }

    /// The model of the first arm (the only one of a one-arm body).
    pub fn model(&self) -> &BodyModel {
        self.body.primary()
    }

    /// Orientation source and filter status of the sensor on `segment`.
    pub fn filter_status(
        &self,
        segment: BodySegment,
    ) -> Option<(Mode, Option<fusion::FilterStatus>)> {
        let s = self.slot_of(segment)?;
        Some((s.mode, s.filter.as_ref().map(|f| f.status())))
    }

    /// Heading drift of the sensor on `segment` since the last (heading) calibration, degrees:
    /// how far the host filter's magnetometer heading correction has moved since then. `None`
    /// for board quaternions (a 6-axis DMP cannot observe its own drift).
    pub fn heading_drift_deg(&self, segment: BodySegment) -> Option<f64> {
        let s = self.slot_of(segment)?;
        let f = s.filter.as_ref().filter(|_| s.mode == Mode::Host9d)?;
        let base = s.delta_at_calibration?;
        Some(crate::kinematics::wrap_pi(f.delta_rad() - base).to_degrees())
    }

    /// Configured sensors as (id, segment).
    pub fn sensors(&self) -> impl Iterator<Item = (u8, BodySegment)> + '_ {
        self.slots.iter().map(|s| (s.id, s.segment))
    }

    /// Segments of the body no configured sensor is mapped to (an arm has no joint angles
    /// without its three), in body order.
    pub fn unmapped_segments(&self) -> Vec<BodySegment> {
        self.body
            .kind()
            .segments()
            .into_iter()
            .filter(|seg| self.slot_of(*seg).is_none())
            .collect()
    }

    fn slot_of(&self, segment: BodySegment) -> Option<&Slot> {
        self.slots.iter().find(|s| s.segment == segment)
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
