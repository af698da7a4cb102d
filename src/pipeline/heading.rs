//! The pipeline's heading correction of one arm: feeds its shoulder and elbow filters from each
//! arm sample, keeps them consistent with the arm's calibration in force, and applies them
//! before kinematics.
//!
//! Owns the bookkeeping between [`crate::heading`] and the calibration: which calibration the
//! filters' state refers to, and whether a change of calibration is a new solve (reset), a
//! heading reset (`h`: the shoulder takes it as a measurement) or only new headings (rebase).
//! Must not own the maths.

use glam::DQuat;
use serde::Serialize;

use crate::calibration::{ArmCalibration, CalibrationMethod, HeadingMode};
use crate::heading::{
    Correction, ElbowHeading, ElbowHeadingStatus, ElbowInput, HeadingCorrection, Settings,
    ShoulderDrift, ShoulderDriftSettings, ShoulderDriftStatus, ShoulderHeading,
    ShoulderHeadingStatus, ShoulderInput, ShoulderSettings, apply_heading_corrections,
    segment_rate,
};
use crate::kinematics::{BodyModel, Segment, SegmentOrientations, joint_angles, wrap_pi};

/// Gyro readings of the arm's sensors this far apart in time are not used together, s.
const MAX_GYRO_PAIR_AGE_S: f64 = 0.05;

/// What the filter pane and the headless JSON show about heading correction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HeadingCorrectionStatus {
    /// `calibration.heading_correction` in force.
    pub mode: HeadingCorrection,
    /// The elbow filter, when the mode applies it and a calibration is in force.
    pub elbow: Option<ElbowHeadingStatus>,
    /// The shoulder filter, when the mode applies it and a calibration is in force.
    pub shoulder: Option<ShoulderHeadingStatus>,
    /// The shoulder drift bound, when a calibration with independent headings is in force.
    pub shoulder_drift: Option<ShoulderDriftStatus>,
}

/// The calibration the filters' state refers to.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
struct Basis {
    mounting: [DQuat; 3],
    heading_rad: [f64; 3],
    independent: bool,
}

/// A sensor's latest raw channels and their time: (t, gyro rad/s, accelerometer m/s²).
type RawReading = Option<(f64, [f64; 3], Option<[f64; 3]>)>;

/// Heading-correction state of a [`super::Pipeline`]'s arm.
/// It serialises whole, so a recording can carry it in and a replay continue it.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct HeadingState {
    mode: HeadingCorrection,
    elbow: ElbowHeading,
    /// The shoulder filter (absent in states recorded before it existed: a new one is made).
    #[serde(default, rename = "shoulder_filter")]
    shoulder: Option<ShoulderHeading>,
    #[serde(rename = "shoulder")]
    drift: ShoulderDrift,
    basis: Option<Basis>,
    /// Torso, upper arm, forearm ([`Segment::ALL`] order).
    #[serde(default)]
    raw: [RawReading; 3],
    /// The torso sensor's latest orientation (raw): kept here so a replay seeded with this
    /// state has it before the torso's first sample in the recording.
    #[serde(default)]
    torso: Option<DQuat>,
    /// The upper-arm and forearm sensors' latest orientations (raw): likewise, so a seeded
    /// replay pairs the first arm sample with the other arm sensor's last one, as live did.
    #[serde(default)]
    arm: [Option<DQuat>; 2],
    /// Each arm sensor has a sample the filter has not seen: a pair is fed only when both do,
    /// so its two orientations are from the same acquisition cycle.
    fresh: [bool; 2],
}

impl HeadingState {
    /// State for `mode` and the arm of `model`, uncalibrated.
    pub fn new(mode: HeadingCorrection, model: BodyModel) -> Self {
        HeadingState {
            mode,
            elbow: ElbowHeading::new(Settings::DEFAULT),
            shoulder: Some(ShoulderHeading::new(ShoulderSettings::DEFAULT, model)),
            drift: ShoulderDrift::new(ShoulderDriftSettings::DEFAULT),
            basis: None,
            raw: [None; 3],
            torso: None,
            arm: [None; 2],
            fresh: [false; 2],
        }
    }

    /// A state read from a recording for the arm of `model`: one recorded before the shoulder
    /// filter existed gets a fresh one.
    pub fn adopted(mut self, model: BodyModel) -> Self {
        self.shoulder
            .get_or_insert_with(|| ShoulderHeading::new(ShoulderSettings::DEFAULT, model));
        self
    }

    /// Switch the corrections on or off. The filters run either way once calibrated (so
    /// switching one on shows a current estimate at once); each is applied only when on.
    pub fn set_mode(&mut self, mode: HeadingCorrection) {
        self.mode = mode;
    }

    /// The calibration in force may have changed (after a solve, a heading reset, an undo or an
    /// adopted calibration): a new solve resets the filters, new headings only rebase them; a
    /// heading reset (same mountings, solved by `h`) is also the shoulder's measurement.
    pub fn sync(&mut self, calibration: Option<&ArmCalibration>, now_s: f64) {
        let new = calibration.map(|c| Basis {
            mounting: c.mounting,
            heading_rad: c.heading_rad,
            independent: c.heading_mode == HeadingMode::Independent,
        });
        if new == self.basis {
            return;
        }
        let heading_reset =
            calibration.is_some_and(|c| c.quality.method == CalibrationMethod::HeadingReset);
        match (self.basis, new) {
            (_, None) => {
                self.elbow.reset();
                self.drift.clear();
                self.shoulder_mut().reset();
            }
            (Some(old), Some(n)) if old.mounting == n.mounting => {
                let change = |s: Segment| n.heading_rad[s.index()] - old.heading_rad[s.index()];
                self.elbow.rebase(wrap_pi(
                    change(Segment::Forearm) - change(Segment::UpperArm),
                ));
                let shoulder = wrap_pi(change(Segment::UpperArm) - change(Segment::Torso));
                if heading_reset {
                    self.shoulder_mut().heading_reset(shoulder);
                } else {
                    self.shoulder_mut().rebase(shoulder);
                }
                self.drift.reset(now_s, self.elbow.correction().offset_rad);
            }
            (_, Some(_)) => {
                self.elbow.reset();
                self.drift.reset(now_s, 0.0);
                self.shoulder_mut().reset();
            }
        }
        self.basis = new;
    }

    fn shoulder_mut(&mut self) -> &mut ShoulderHeading {
        self.shoulder.get_or_insert_with(|| {
            ShoulderHeading::new(ShoulderSettings::DEFAULT, BodyModel::default())
        })
    }

    /// Note a sample of the sensor on `segment` at `t_s`: its orientation (raw, when usable)
    /// and its raw channels, if any (rad/s and m/s², sensor frame).
    pub fn note_sample(
        &mut self,
        segment: Segment,
        t_s: f64,
        orientation: Option<DQuat>,
        channels: (Option<[f64; 3]>, Option<[f64; 3]>),
    ) {
        let (gyro, accel) = channels;
        self.raw[segment.index()] = gyro.map(|g| (t_s, g, accel));
        match segment {
            Segment::UpperArm | Segment::Forearm => {
                let i = segment.index() - 1;
                self.fresh[i] = true;
                if orientation.is_some() {
                    self.arm[i] = orientation;
                }
            }
            Segment::Torso => {
                if orientation.is_some() {
                    self.torso = orientation;
                }
            }
        }
    }

    /// Feed the filters at `t_s` with the latest noted raw orientations of the torso, the
    /// upper arm and the forearm, once both arm sensors have a new sample (whatever the mode,
    /// once calibrated). With the shoulder's correction on, the elbow is told the humerus's
    /// axial rotation read with it.
    pub fn update(&mut self, t_s: f64, calibration: &ArmCalibration, model: &BodyModel) {
        let (Some(torso), [Some(ua), Some(fa)]) = (self.torso, self.arm) else {
            return;
        };
        let arm = [ua, fa];
        if self.basis.is_none() || self.fresh != [true; 2] {
            return;
        }
        self.fresh = [false; 2];
        let g = calibration.apply(&[torso, arm[0], arm[1]]);
        let m = calibration.mounting;
        let recent = |r: RawReading| r.filter(|(t, ..)| (t - t_s).abs() <= MAX_GYRO_PAIR_AGE_S);
        let [torso, ua, fa] = self.raw.map(recent);
        let rates = |a: RawReading, b: RawReading, i: [usize; 2]| {
            Some([segment_rate(m[i[0]], a?.1), segment_rate(m[i[1]], b?.1)])
        };
        let accel = torso
            .zip(ua)
            .and_then(|(t, u)| Some([segment_rate(m[0], t.2?), segment_rate(m[1], u.2?)]));
        let shoulder_input = ShoulderInput {
            torso: g.torso,
            upper_arm: g.upper_arm,
            rates_segment_radps: rates(torso, ua, [0, 1]),
            accel_segment_mps2: accel,
        };
        let shoulder = self.shoulder_mut();
        shoulder.update(t_s, &shoulder_input);
        let shoulder_correction = shoulder.correction();
        let input = ElbowInput {
            upper_arm: g.upper_arm,
            forearm: g.forearm,
            rates_segment_radps: rates(ua, fa, [1, 2]),
        };
        if self.mode.shoulder() {
            let turned = apply_heading_corrections(&g, &shoulder_correction, &Correction::NONE);
            let rotation = joint_angles(model, &turned)
                .shoulder_rotation_deg
                .to_radians();
            self.elbow
                .update_with_humeral_rotation(t_s, &input, Some(rotation));
        } else {
            self.elbow.update(t_s, &input);
        }
        let c = self.elbow.correction();
        self.drift.update(t_s, c.offset_rad, c.sigma_rad);
    }

    /// Turn the upper arm's and the forearm's world frames by the estimates in force (no-op
    /// when off or uncalibrated).
    pub fn apply(&self, segments: &mut SegmentOrientations) {
        if self.basis.is_none() {
            return;
        }
        let shoulder = match (&self.shoulder, self.mode.shoulder()) {
            (Some(s), true) => s.correction(),
            _ => Correction::NONE,
        };
        let elbow = if self.mode.elbow() {
            self.elbow.correction()
        } else {
            Correction::NONE
        };
        let g = apply_heading_corrections(segments, &shoulder, &elbow);
        if self.mode.shoulder() {
            segments.upper_arm = g.upper_arm.normalize();
        }
        segments.forearm = g.forearm.normalize();
    }

    /// For the filter pane and the headless JSON.
    pub fn status(&self) -> HeadingCorrectionStatus {
        let calibrated = self.basis.is_some();
        let independent = self.basis.is_some_and(|b| b.independent);
        HeadingCorrectionStatus {
            mode: self.mode,
            elbow: (self.mode.elbow() && calibrated).then(|| self.elbow.status()),
            shoulder: self
                .shoulder
                .as_ref()
                .filter(|_| self.mode.shoulder() && calibrated)
                .map(ShoulderHeading::status),
            shoulder_drift: self.drift.status().filter(|_| independent),
        }
    }
}
