//! The pipeline's heading correction of one arm: feeds its elbow filter from each arm sample,
//! keeps it consistent with the arm's calibration in force, and applies it before kinematics.
//!
//! Owns the bookkeeping between [`crate::heading`] and the calibration: which calibration the
//! filter's state refers to, and whether a change of calibration is a new solve (reset) or only
//! new headings (rebase). Must not own the maths.

use glam::DQuat;
use serde::Serialize;

use crate::calibration::{ArmCalibration, HeadingMode};
use crate::heading::{
    ElbowHeading, ElbowHeadingStatus, ElbowInput, HeadingCorrection, Settings, ShoulderDrift,
    ShoulderDriftSettings, ShoulderDriftStatus, segment_rate,
};
use crate::kinematics::{Segment, SegmentOrientations, wrap_pi};

/// Gyro readings of the two arm sensors this far apart in time are not used as a pair, s.
const MAX_GYRO_PAIR_AGE_S: f64 = 0.05;

/// What the filter pane and the headless JSON show about heading correction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HeadingCorrectionStatus {
    /// `calibration.heading_correction` in force.
    pub mode: HeadingCorrection,
    /// The elbow filter, when the mode is `elbow` and a calibration is in force.
    pub elbow: Option<ElbowHeadingStatus>,
    /// The shoulder drift detector, when a calibration with independent headings is in force.
    pub shoulder: Option<ShoulderDriftStatus>,
}

/// The calibration the filter's state refers to.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
struct Basis {
    mounting: [DQuat; 3],
    heading_rad: [f64; 3],
    independent: bool,
}

/// A sensor's latest gyro reading and its time.
type GyroReading = Option<(f64, [f64; 3])>;

/// Heading-correction state of a [`super::Pipeline`].
/// It serialises whole, so a recording can carry it in and a replay continue it.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct HeadingState {
    mode: HeadingCorrection,
    elbow: ElbowHeading,
    shoulder: ShoulderDrift,
    basis: Option<Basis>,
    gyro: [GyroReading; 2],
    /// Each arm sensor has a sample the filter has not seen: a pair is fed only when both do,
    /// so its two orientations are from the same acquisition cycle.
    fresh: [bool; 2],
}

impl HeadingState {
    /// State for `mode`, uncalibrated.
    pub fn new(mode: HeadingCorrection) -> Self {
        HeadingState {
            mode,
            elbow: ElbowHeading::new(Settings::DEFAULT),
            shoulder: ShoulderDrift::new(ShoulderDriftSettings::DEFAULT),
            basis: None,
            gyro: [None; 2],
            fresh: [false; 2],
        }
    }

    /// Switch the correction on or off. The filter runs either way once calibrated (so switching
    /// it on shows a current estimate at once); it is only applied when on.
    pub fn set_mode(&mut self, mode: HeadingCorrection) {
        self.mode = mode;
    }

    /// The calibration in force may have changed (after a solve, a heading reset, an undo or an
    /// adopted calibration): a new solve resets the filter, new headings only rebase it.
    pub fn sync(&mut self, calibration: Option<&ArmCalibration>, now_s: f64) {
        let new = calibration.map(|c| Basis {
            mounting: c.mounting,
            heading_rad: c.heading_rad,
            independent: c.heading_mode == HeadingMode::Independent,
        });
        if new == self.basis {
            return;
        }
        match (self.basis, new) {
            (_, None) => {
                self.elbow.reset();
                self.shoulder.clear();
            }
            (Some(old), Some(n)) if old.mounting == n.mounting => {
                let change = |s: Segment| n.heading_rad[s.index()] - old.heading_rad[s.index()];
                self.elbow.rebase(wrap_pi(
                    change(Segment::Forearm) - change(Segment::UpperArm),
                ));
                self.shoulder
                    .reset(now_s, self.elbow.correction().offset_rad);
            }
            (_, Some(_)) => {
                self.elbow.reset();
                self.shoulder.reset(now_s, 0.0);
            }
        }
        self.basis = new;
    }

    /// Note a sample of the sensor on `segment` at `t_s` and its gyro reading, if any (rad/s,
    /// sensor frame).
    pub fn note_sample(&mut self, segment: Segment, t_s: f64, gyro: Option<[f64; 3]>) {
        let i = match segment {
            Segment::UpperArm => 0,
            Segment::Forearm => 1,
            Segment::Torso => return,
        };
        self.gyro[i] = gyro.map(|g| (t_s, g));
        self.fresh[i] = true;
    }

    /// Feed the filter at `t_s` with the raw upper-arm and forearm orientations, once both
    /// sensors have a new sample (whatever the mode, once calibrated).
    pub fn update(&mut self, t_s: f64, calibration: &ArmCalibration, raw: [DQuat; 2]) {
        if self.basis.is_none() || self.fresh != [true; 2] {
            return;
        }
        self.fresh = [false; 2];
        let g = calibration.apply(&[DQuat::IDENTITY, raw[0], raw[1]]);
        let rates = match self.gyro {
            [Some((tu, wu)), Some((tf, wf))]
                if (tu - t_s).abs().max((tf - t_s).abs()) <= MAX_GYRO_PAIR_AGE_S =>
            {
                let m = calibration.mounting;
                Some([
                    segment_rate(m[Segment::UpperArm.index()], wu),
                    segment_rate(m[Segment::Forearm.index()], wf),
                ])
            }
            _ => None,
        };
        let input = ElbowInput {
            upper_arm: g.upper_arm,
            forearm: g.forearm,
            rates_segment_radps: rates,
        };
        self.elbow.update(t_s, &input);
        let c = self.elbow.correction();
        self.shoulder.update(t_s, c.offset_rad, c.sigma_rad);
    }

    /// Turn the forearm's world frame by the current estimate (no-op when off or uncalibrated).
    pub fn apply(&self, segments: &mut SegmentOrientations) {
        if self.mode == HeadingCorrection::Elbow && self.basis.is_some() {
            segments.forearm = (self.elbow.forearm_correction() * segments.forearm).normalize();
        }
    }

    /// For the filter pane and the headless JSON.
    pub fn status(&self) -> HeadingCorrectionStatus {
        let calibrated = self.basis.is_some();
        let independent = self.basis.is_some_and(|b| b.independent);
        HeadingCorrectionStatus {
            mode: self.mode,
            elbow: (self.mode == HeadingCorrection::Elbow && calibrated)
                .then(|| self.elbow.status()),
            shoulder: self.shoulder.status().filter(|_| independent),
        }
    }
}
