//! Magnetometer-free heading correction from the body's kinematic constraints.
//!
//! A 6-axis sensor (the MPU6050 DMP) knows its tilt from gravity but not its heading: every
//! sensor has its own earth frame, and each one turns slowly about the vertical (heading drift,
//! ≈1–10 °/min). Calibration fixes the headings once; afterwards the drift between the
//! upper-arm and forearm sensors goes straight into elbow flexion and forearm rotation.
//!
//! **Elbow** ([`ElbowHeading`]): the elbow is a 2-DOF joint (flexion about an axis fixed in the
//! upper arm, pronation/supination about an axis fixed in the forearm), so only one relative
//! heading of the two sensors' earth frames is consistent with its motion (Laidig, Lehmann,
//! Bégin, Seel, EMBC 2019). The filter estimates that heading offset δ continuously and
//! causally together with its drift rate and the two joint axes themselves (self-calibration,
//! in the spirit of Laidig, Weygers, Seel, Sensors 2022): a real elbow's axes are not the
//! calibrated segment axes (carrying angle, axes 5–15° from perpendicular). It works from
//! orientations alone and uses gyro rates when the stream has them. [`ElbowHeadingTrack`] runs
//! the same filter over a whole recording and smooths it (forward–backward) for offline use;
//! its causal mode reproduces the live output exactly.
//!
//! **Shoulder** ([`ShoulderHeading`]): the shoulder is a 3-DOF joint, no axis fixes the
//! torso/upper-arm heading; its drift moves shoulder plane and rotation. The filter estimates
//! the upper arm's heading offset against the torso and its drift rate from what does see it:
//! the **rigid constraint** (while the shoulder is still and the trunk leans or sways, both
//! sensors turn about one world axis, whose horizontal direction fixes the heading), the
//! **joint-centre constraint** (both sensors agree on the specific force at the glenohumeral
//! centre, Weygers et al. 2020; only a horizontal acceleration of the centre itself carries
//! heading information, so it speaks when the trunk moves the shoulder) and a
//! **range-of-motion prior** (headings that would put the arm behind the back or twist it
//! beyond its range are unlikely; Lehmann, Laidig, Deimel, Seel 2020). With none of them
//! (arm and trunk still, or the arm moving with a quiet trunk) it extrapolates its drift rate
//! (the rest lock: no measurement, no wandering) and its σ grows until the status says it
//! cannot see the heading: only then should the UI ask for a heading reset (`h`).
//! [`ShoulderHeadingTrack`] runs it over a recording, causal or smoothed (forward–backward).
//! [`ShoulderDrift`] is the older detector that only guessed the drift from the elbow's.
//!
//! # Caller's contract (live, replay and offline alike)
//!
//! Per sample, after `Calibration::apply`:
//! 1. Build an [`ElbowInput`] from the calibrated segment orientations `G_ua`, `G_fa` (world
//!    frame, +Y up) and, if the stream has gyros, each segment's angular velocity in its own
//!    segment frame (`calibration.mounting[i] * gyro_i`, rad/s; see [`segment_rate`]).
//! 2. `estimator.update(t_s, &input)` with the sample's time in seconds (non-decreasing); or,
//!    when the shoulder filter runs too, [`ElbowHeading::update_with_humeral_rotation`] with
//!    `shoulder_rotation` (rad) of the pose with the shoulder's correction applied: with it the
//!    filter tells the upper-arm skin's lag of axial rotation from a heading change
//!    (docs/VALIDATION.md, section 3, under soft-tissue artefact).
//! 3. Before kinematics: `G_fa ← estimator.forearm_correction() * G_fa` (a rotation about world
//!    +Y by δ). Torso and upper arm are untouched.
//!
//! When the calibration changes: a new solve (new mountings) → [`ElbowHeading::reset`]; only the
//! headings changed (heading reset `h`, or undoing one) → [`ElbowHeading::rebase`] with
//! `Δψ_forearm − Δψ_upper_arm`, which keeps the corrected forearm where it was. No
//! calibration → do not call it at all.
//!
//! # Caller's contract for the shoulder (live, replay and offline alike)
//!
//! Per sample, after `Calibration::apply`:
//! 1. Build a [`ShoulderInput`] from `G_t`, `G_ua` (world frame, +Y up) and, if the stream has
//!    them, each segment's gyro rate and accelerometer reading in its own segment frame
//!    (`calibration.mounting[i] * v`, see [`segment_rate`]; rad/s and m/s²).
//! 2. `shoulder.update(t_s, &input)` (times non-decreasing, seconds).
//! 3. Before kinematics, with `R = shoulder.upper_arm_correction()` (a rotation about world +Y
//!    by δ): `G_ua ← R · G_ua` and `G_fa ← R · G_fa` (after the elbow's own
//!    `forearm_correction()`, in either order: turns about +Y commute), or
//!    [`apply_heading_corrections`]. The torso is untouched.
//!
//! When the calibration changes: a new solve → [`ShoulderHeading::reset`]; a heading reset
//! (`h`) → [`ShoulderHeading::heading_reset`] with `Δψ_upper_arm − Δψ_torso` (the estimate is
//! rebased, then told the pose's heading is right to within the calibration's σ; the drift rate
//! is kept); undoing one → [`ShoulderHeading::rebase`] with the same difference. Ask the user
//! for `h` only when [`ShoulderHeadingStatus::cannot_see`] is true.
//!
//! Owns the estimators and their settings/status. Must not touch I/O, calibration state or the
//! UI; time is injected.

mod average;
mod constraint;
mod elbow;
mod linalg;
mod offline;
mod process;
mod shoulder;
mod shoulder_centre;
mod shoulder_constraint;
mod shoulder_filter;
mod shoulder_settings;
#[cfg(test)]
mod shoulder_synthetic;
mod shoulder_track;
#[cfg(test)]
mod synthetic;

use std::fmt;
use std::str::FromStr;

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::kinematics::ParseNameError;

pub use elbow::ElbowHeading;
pub use offline::{ElbowHeadingTrack, OfflineMode};
pub use shoulder::{ShoulderDrift, ShoulderDriftSettings, ShoulderDriftStatus};
pub use shoulder_filter::ShoulderHeading;
pub use shoulder_settings::{
    ShoulderHeadingStatus, ShoulderInput, ShoulderMeasurement, ShoulderSettings,
    ShoulderUpdateCounts, apply_heading_corrections,
};
pub use shoulder_track::ShoulderHeadingTrack;

/// Which heading corrections the pipeline applies (`calibration.heading_correction`,
/// `--heading-correction`): the elbow's and the shoulder's, each on or off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum HeadingCorrection {
    /// Both: the upper arm's heading from the shoulder's filter, the forearm's from the
    /// elbow's 2-DOF constraint on top of it.
    Both,
    /// Estimate the forearm's heading from the elbow's 2-DOF constraint only.
    Elbow,
    /// Estimate the upper arm's heading against the torso from the shoulder's filter only.
    Shoulder,
    /// Use the calibrated headings as they are.
    Off,
}

impl HeadingCorrection {
    /// Every value, in the order the flag lists them.
    pub const ALL: [HeadingCorrection; 4] = [
        HeadingCorrection::Both,
        HeadingCorrection::Elbow,
        HeadingCorrection::Shoulder,
        HeadingCorrection::Off,
    ];

    /// The elbow's correction is applied.
    pub fn elbow(self) -> bool {
        matches!(self, HeadingCorrection::Both | HeadingCorrection::Elbow)
    }

    /// The shoulder's correction is applied.
    pub fn shoulder(self) -> bool {
        matches!(self, HeadingCorrection::Both | HeadingCorrection::Shoulder)
    }

    /// Its name in config files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            HeadingCorrection::Both => "both",
            HeadingCorrection::Elbow => "elbow",
            HeadingCorrection::Shoulder => "shoulder",
            HeadingCorrection::Off => "off",
        }
    }
}

impl FromStr for HeadingCorrection {
    type Err = ParseNameError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        HeadingCorrection::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                ParseNameError::new("heading correction", s, "both, elbow, shoulder, off")
            })
    }
}

impl fmt::Display for HeadingCorrection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One sample for the elbow filter: what `Calibration::apply` gave, plus optional gyro rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowInput {
    /// `G_ua`: upper-arm segment orientation in the world frame (+Y up).
    pub upper_arm: DQuat,
    /// `G_fa`: forearm segment orientation, before heading correction.
    pub forearm: DQuat,
    /// Angular velocity of [upper arm, forearm], each in its own segment frame, rad/s; `None`
    /// when the stream has no gyro (the DMP quaternion stream).
    pub rates_segment_radps: Option<[DVec3; 2]>,
}

/// A segment's angular velocity in its segment frame from a sensor-frame gyro reading, rad/s:
/// `mounting · ω` (mounting = the calibration's sensor → segment rotation).
pub fn segment_rate(mounting: DQuat, gyro_sensor_radps: [f64; 3]) -> DVec3 {
    mounting * DVec3::from_array(gyro_sensor_radps)
}

/// The forearm heading correction at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Correction {
    /// δ: turn the forearm's world frame by this about +Y, rad.
    pub offset_rad: f64,
    /// Standard deviation of δ, rad.
    pub sigma_rad: f64,
}

impl Correction {
    /// No correction.
    pub const NONE: Correction = Correction {
        offset_rad: 0.0,
        sigma_rad: 0.0,
    };

    /// `R_Y(δ)`, to multiply the forearm segment orientation by on the left.
    pub fn rotation(&self) -> DQuat {
        DQuat::from_rotation_y(self.offset_rad)
    }
}

/// What the filter pane and the headless JSON show about the elbow heading correction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ElbowHeadingStatus {
    /// The filter has had data since the last calibration.
    pub active: bool,
    /// Current forearm heading offset δ, degrees.
    pub offset_deg: f64,
    /// Its standard deviation (the confidence figure), degrees.
    pub sigma_deg: f64,
    /// Estimated relative drift rate of the two sensors, degrees per minute.
    pub drift_rate_deg_per_min: f64,
    /// The uncertainty is above `Settings::needs_motion_sigma_deg`: the arm should move
    /// (bend the elbow and turn the forearm with the arm in different directions).
    pub needs_motion: bool,
    /// Both segments are still (updates are thinned).
    pub at_rest: bool,
    /// Time since the last update that could move δ (arm moving, constraint sensitive to
    /// heading), s; `None` if there was none since calibration.
    pub last_update_age_s: Option<f64>,
    /// Estimated flexion axis's angle from the upper-arm +Y axis, degrees.
    pub flexion_axis_tilt_deg: f64,
    /// Estimated pronation axis's angle from the forearm +Z axis, degrees.
    pub pronation_axis_tilt_deg: f64,
    /// Estimated angle between the two axes, degrees (90 = perpendicular).
    pub axes_angle_deg: f64,
}

/// Tuning of [`ElbowHeading`]. Every field is optional in config files.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    /// Interval between filter updates; faster input only advances the clock, s.
    pub update_interval_s: f64,
    /// Standard deviation of δ right after a calibration (calibration heading error), °.
    pub initial_offset_sigma_deg: f64,
    /// Standard deviation of the drift rate right after a calibration, °/min.
    pub initial_rate_sigma_deg_per_min: f64,
    /// Standard deviation of each joint axis's tilt from its segment axis before any motion, °.
    pub axis_tilt_sigma_deg: f64,
    /// Standard deviation of the cosine of the angle between the axes before any motion, 1.
    pub axis_cosine_sigma: f64,
    /// Random walk of δ: standard deviation of its unpredictable change over a minute, °/√min.
    pub offset_walk_deg_per_sqrt_min: f64,
    /// Random walk of the drift rate over a minute, (°/min)/√min.
    pub rate_walk_deg_per_min_per_sqrt_min: f64,
    /// Random walk of the axes (soft tissue, strap slip) over a minute, °/√min.
    pub axis_walk_deg_per_sqrt_min: f64,
    /// Noise of the orientation constraint per update, ° (sensor noise and soft tissue).
    pub orientation_noise_deg: f64,
    /// Noise of the angular-rate constraint per update, °/s.
    pub gyro_noise_dps: f64,
    /// Further angular-rate constraint noise per unit of angular speed (model error), 1.
    pub gyro_relative_noise: f64,
    /// Timing mismatch between the two sensors' samples: orientation noise grows by this times
    /// the angular speed, s.
    pub timing_skew_s: f64,
    /// Soft tissue: the fraction of each turn of the humerus about itself that the skin under
    /// the upper-arm sensor misses (a state, learnt: the skin's turn against the bone, which
    /// with the humerus vertical is indistinguishable from a heading change, follows it),
    /// standard deviation before any motion, 1. The angular-rate constraints allow for this
    /// much of the axial rate too.
    pub skin_axial_lag: f64,
    /// Soft tissue: the random part of the skin's turn, as a fraction of each turn of the
    /// humerus (what a constant lag does not explain), 1.
    pub skin_turn_noise: f64,
    /// Soft tissue: without the humerus's axial rotation from the caller, the skin state
    /// follows the upper-arm sensor's own turns (which also carry the trunk's turns and the
    /// arm's path) and returns toward the bone over this time, s.
    pub skin_memory_s: f64,
    /// Soft tissue: rotation of the upper-arm sensor's skin about axes across the humerus
    /// (muscle bulge, wobble), standard deviation per axis, °: orientation constraint noise.
    pub skin_tilt_deg: f64,
    /// An axis is learned only while the joint turns about it at least this fast, °/s.
    pub joint_motion_dps: f64,
    /// Below this flexion and pronation rate the joint counts as frozen: both segments must
    /// then turn about one axis (the rigid constraint), °/s.
    pub rigid_joint_dps: f64,
    /// Both segments slower than this count as at rest, °/s.
    pub rest_rate_dps: f64,
    /// At rest, the orientation constraint is used only this often (repeated still samples
    /// are not independent information), s.
    pub rest_update_interval_s: f64,
    /// Innovations beyond this many standard deviations are clipped, 1.
    pub innovation_gate_sigma: f64,
    /// One update moves δ by at most this fraction of its standard deviation, 1.
    pub max_step_sigma: f64,
    /// Above this standard deviation the status says "needs motion", °.
    pub needs_motion_sigma_deg: f64,
}

impl Settings {
    /// Defaults tuned on simulated 6-axis sessions (docs/VALIDATION.md, section 4).
    pub const DEFAULT: Settings = Settings {
        update_interval_s: 0.05,
        initial_offset_sigma_deg: 5.0,
        initial_rate_sigma_deg_per_min: 20.0,
        axis_tilt_sigma_deg: 12.0,
        axis_cosine_sigma: 0.25,
        offset_walk_deg_per_sqrt_min: 1.0,
        rate_walk_deg_per_min_per_sqrt_min: 0.5,
        axis_walk_deg_per_sqrt_min: 0.05,
        orientation_noise_deg: 1.0,
        gyro_noise_dps: 2.0,
        gyro_relative_noise: 0.05,
        timing_skew_s: 0.005,
        skin_axial_lag: 0.1,
        skin_turn_noise: 0.02,
        skin_memory_s: 120.0,
        skin_tilt_deg: 1.0,
        joint_motion_dps: 15.0,
        rigid_joint_dps: 4.0,
        rest_rate_dps: 5.0,
        rest_update_interval_s: 1.0,
        innovation_gate_sigma: 3.0,
        max_step_sigma: 0.5,
        needs_motion_sigma_deg: 2.0,
    };
}

impl Default for Settings {
    fn default() -> Self {
        Self::DEFAULT
    }
}
