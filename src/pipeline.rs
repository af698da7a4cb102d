//! The signal chain: per-sensor orientation (the board's quaternion or host fusion) → the
//! elbow heading correction → the calibration it is given → kinematics.
//!
//! One `Pipeline` serves live, replay and every offline run, inside the session engine. With
//! `calibration.heading_correction = elbow` the forearm's heading is corrected from the
//! elbow's constraint before kinematics ([`crate::heading`], bookkeeping in `pipeline::heading`).
//! Pure and time-injected (sample times on the session clock).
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
use crate::kinematics::{ArmState, BodyModel, Segment, forward, joint_angles, unit_quat_from_wxyz};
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

/// The signal chain; see the module docs.
#[derive(Debug)]
pub struct Pipeline {
    model: BodyModel,
    slots: Vec<Slot>,
    /// The calibration the engine put in force.
    calibration: Option<Calibration>,
    heading: heading::HeadingState,
}

impl Pipeline {
    /// A chain for `cfg`'s sensors, body and heading correction, uncalibrated.
    pub fn new(cfg: &Config) -> Self {
        Pipeline {
            model: cfg.body_model(),
            slots: cfg
                .sensors
                .iter()
                .map(|s| Slot::new(s.id, s.segment, s.fusion))
                .collect(),
            calibration: None,
            heading: heading::HeadingState::new(cfg.calibration.heading_correction_mode()),
        }
    }

    /// Take one sample: the orientation of its sensor's segment, when it gave a usable one
    /// (a sample of an unmapped sensor, or one with no usable orientation, gives `None`).
    pub fn on_sample(&mut self, ts: &TimedSample) -> Option<(Segment, DQuat)> {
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
        let segment = slot.segment;
        if let Some(q) = q {
            slot.orientation = Some(q);
            slot.orientation_t_s = Some(ts.host_time_s);
        }
        self.feed_heading(segment, ts);
        q.map(|q| (segment, q))
    }

    /// Give an arm sample to the heading correction (after its orientation was stored).
    fn feed_heading(&mut self, segment: Segment, ts: &TimedSample) {
        if segment == Segment::Torso {
            return;
        }
        self.heading
            .note_sample(segment, ts.host_time_s, ts.sample.gyro_radps);
        let arm = [Segment::UpperArm, Segment::Forearm].map(|s| self.raw_orientation(s));
        if let (Some(cal), [Some(ua), Some(fa)]) = (self.calibration.as_ref(), arm) {
            self.heading.update(ts.host_time_s, cal, [ua, fa]);
        }
    }

    /// Put `calibration` in force from session time `now_s` (`None`: uncalibrated). The
    /// heading correction follows it (rebased when only headings changed, else reset), and
    /// host filters note their heading offset (for the drift shown since then).
    pub fn set_calibration(&mut self, calibration: Option<&Calibration>, now_s: f64) {
        self.calibration = calibration.cloned();
        self.heading.sync(self.calibration.as_ref(), now_s);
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
    pub fn remap(&mut self, map: &[(u8, Segment)]) {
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
    pub fn orientation_time_s(&self, segment: Segment) -> Option<f64> {
        self.slot_of(segment)?.orientation_t_s
    }

    /// The latest gyro reading of the sensor on each segment ([`Segment::ALL`] order), rad/s.
    pub fn latest_gyro(&self) -> [Option<[f64; 3]>; 3] {
        Segment::ALL.map(|seg| self.slot_of(seg).and_then(|s| s.gyro_radps))
    }

    /// True when any sensor's latest sample carried the device's SETTLING flag.
    pub fn any_settling(&self) -> bool {
        self.slots.iter().any(|s| s.settling)
    }

    /// Raw (uncalibrated) orientation of each segment's sensor, if all three have one.
    pub fn raw_orientations(&self) -> Option<[DQuat; 3]> {
        let mut out = [DQuat::IDENTITY; 3];
        for seg in Segment::ALL {
            out[seg.index()] = self.slot_of(seg)?.orientation?;
        }
        Some(out)
    }

    /// Latest raw orientation of the sensor on `segment`, if any.
    pub fn raw_orientation(&self, segment: Segment) -> Option<DQuat> {
        self.slot_of(segment)?.orientation
    }

    /// The calibrated arm now, if calibrated and every sensor has reported.
    pub fn output(&self) -> Option<ArmState> {
        let raw = self.raw_orientations()?;
        let mut segments = self.calibration.as_ref()?.apply(&raw);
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

    /// Orientation source and filter status of the sensor on `segment`.
    pub fn filter_status(&self, segment: Segment) -> Option<(Mode, Option<fusion::FilterStatus>)> {
        let s = self.slot_of(segment)?;
        Some((s.mode, s.filter.as_ref().map(|f| f.status())))
    }

    /// Heading drift of the sensor on `segment` since the last (heading) calibration, degrees:
    /// how far the host filter's magnetometer heading correction has moved since then. `None`
    /// for board quaternions (a 6-axis DMP cannot observe its own drift).
    pub fn heading_drift_deg(&self, segment: Segment) -> Option<f64> {
        let s = self.slot_of(segment)?;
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
            .filter(|seg| self.slot_of(*seg).is_none())
            .collect()
    }

    fn slot_of(&self, segment: Segment) -> Option<&Slot> {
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
