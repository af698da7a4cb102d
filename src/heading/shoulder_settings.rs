//! Settings, input and status of the shoulder heading filter ([`super::ShoulderHeading`]).
//!
//! Owns the types the caller and the filter pane see. Must not hold filter state.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::Correction;
use crate::kinematics::SegmentOrientations;

/// Both heading corrections applied to calibrated segments: `G_ua ← R_Y(δ_s)·G_ua`,
/// `G_fa ← R_Y(δ_s)·R_Y(δ_e)·G_fa` (`δ_s` the shoulder's, `δ_e` the elbow's); the torso is
/// untouched.
pub fn apply_heading_corrections(
    g: &SegmentOrientations,
    shoulder: &Correction,
    elbow: &Correction,
) -> SegmentOrientations {
    let turn = shoulder.rotation();
    SegmentOrientations {
        torso: g.torso,
        upper_arm: turn * g.upper_arm,
        forearm: turn * elbow.rotation() * g.forearm,
    }
}

/// One sample for the shoulder filter: what `Calibration::apply` gave for the torso and the
/// upper arm, plus the raw channels when the stream has them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShoulderInput {
    /// `G_t`: torso segment orientation in the world frame (+Y up).
    pub torso: DQuat,
    /// `G_ua`: upper-arm segment orientation, before any heading correction.
    pub upper_arm: DQuat,
    /// Angular velocity of [torso, upper arm], each in its own segment frame, rad/s
    /// ([`super::segment_rate`]); `None` without gyros.
    pub rates_segment_radps: Option<[DVec3; 2]>,
    /// Specific force (accelerometer) of [torso, upper arm], each in its own segment frame,
    /// m/s² (`mounting · a`, [`super::segment_rate`] applies to any sensor-frame vector);
    /// `None` without accelerometers. Used only together with the rates.
    pub accel_segment_mps2: Option<[DVec3; 2]>,
}

/// Tuning of [`super::ShoulderHeading`]. Every field is optional in config files.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShoulderSettings {
    /// Interval between filter updates; faster input only advances the clock, s.
    pub update_interval_s: f64,
    /// Standard deviation of δ right after a calibration or a heading reset, °.
    pub initial_offset_sigma_deg: f64,
    /// Standard deviation of the drift rate right after a calibration, °/min.
    pub initial_rate_sigma_deg_per_min: f64,
    /// Random walk of δ: standard deviation of its unpredictable change over a minute (two
    /// sensors' heading walks), °/√min.
    pub offset_walk_deg_per_sqrt_min: f64,
    /// Random walk of the drift rate over a minute, (°/min)/√min.
    pub rate_walk_deg_per_min_per_sqrt_min: f64,
    /// Orientation noise of one update's mean orientation, per axis, ° (sensor noise over one
    /// update interval).
    pub orientation_noise_deg: f64,
    /// Rigid constraint: the shortest window over which both segments' rotations are
    /// compared, s.
    pub rigid_window_s: f64,
    /// Rigid constraint: the longest such window (the whole window the shoulder stayed still
    /// is used: a slow sway turns the trunk little per second), s. Longer than the filter's
    /// history (96 updates) is cut to it.
    pub rigid_window_max_s: f64,
    /// The shoulder counts as still over a window when its relative orientation moved by less
    /// than this (beyond what the heading's own uncertainty explains), °.
    pub rigid_still_deg: f64,
    /// Rigid constraint: rotation of the skin against the bone left over a still window (soft
    /// tissue), per axis, °.
    pub rigid_skin_deg: f64,
    /// Joint-centre constraint: noise of each sensor's specific force at the glenohumeral
    /// centre per axis (accelerometer, tilt error times gravity, lever errors), m/s².
    pub centre_noise_mps2: f64,
    /// Joint-centre constraint: acceleration of the glenohumeral centre against the sternum
    /// the torso side does not model (the scapula's motion), per axis, m/s².
    pub centre_scapula_mps2: f64,
    /// Distance of the upper-arm sensor from the shoulder along the humerus, as a fraction of
    /// the upper arm's length: the lever's starting guess (the fit refines it), 1.
    pub upper_arm_sensor_fraction: f64,
    /// Standard deviation of that guess per axis, m.
    pub lever_sigma_m: f64,
    /// Time over which the lever fit forgets old motion (a strap may slip), s.
    pub lever_memory_s: f64,
    /// Lowest and highest shoulder plane the range-of-motion prior allows with the arm raised
    /// (`shoulder_plane`: 0 abduction, +90 forward flexion), °.
    pub rom_plane_deg: [f64; 2],
    /// The plane range applies from this elevation up (lower, the arm may point anywhere), °.
    pub rom_plane_elevation_deg: f64,
    /// Lowest and highest shoulder rotation (`shoulder_rotation`, + external), °.
    pub rom_rotation_deg: [f64; 2],
    /// Standard deviation of the range-of-motion prior at a limit, °.
    pub rom_sigma_deg: f64,
    /// The range-of-motion prior is applied at most this often (poses a moment apart are one
    /// observation), s.
    pub rom_interval_s: f64,
    /// Both segments slower than this count as at rest, °/s.
    pub rest_rate_dps: f64,
    /// Innovations beyond this many standard deviations are clipped, 1.
    pub innovation_gate_sigma: f64,
    /// One update moves δ by at most this fraction of its standard deviation, 1.
    pub max_step_sigma: f64,
    /// Above this standard deviation the status says "needs motion" (lean or turn the trunk
    /// with the arm still, or move the arm), °.
    pub needs_motion_sigma_deg: f64,
    /// Above this standard deviation the filter cannot see the heading: the status asks for a
    /// heading reset (`h`), °.
    pub cannot_see_sigma_deg: f64,
}

impl ShoulderSettings {
    /// Defaults tuned on simulated 6-axis sessions (docs/VALIDATION.md, the shoulder study).
    pub const DEFAULT: ShoulderSettings = ShoulderSettings {
        update_interval_s: 0.05,
        initial_offset_sigma_deg: 5.0,
        initial_rate_sigma_deg_per_min: 10.0,
        offset_walk_deg_per_sqrt_min: 1.5,
        rate_walk_deg_per_min_per_sqrt_min: 0.5,
        orientation_noise_deg: 0.2,
        rigid_window_s: 1.0,
        rigid_window_max_s: 4.0,
        rigid_still_deg: 0.3,
        rigid_skin_deg: 0.1,
        centre_noise_mps2: 0.2,
        centre_scapula_mps2: 0.1,
        upper_arm_sensor_fraction: 0.8,
        lever_sigma_m: 0.05,
        lever_memory_s: 300.0,
        rom_plane_deg: [-60.0, 150.0],
        rom_plane_elevation_deg: 60.0,
        rom_rotation_deg: [-100.0, 110.0],
        rom_sigma_deg: 5.0,
        rom_interval_s: 0.5,
        rest_rate_dps: 3.0,
        innovation_gate_sigma: 3.0,
        max_step_sigma: 0.5,
        needs_motion_sigma_deg: 2.0,
        cannot_see_sigma_deg: 5.0,
    };
}

impl Default for ShoulderSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// How many updates each measurement made since the last reset.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShoulderUpdateCounts {
    /// Rigid constraint (shoulder still, trunk turning about a horizontal axis).
    pub rigid: u64,
    /// Joint-centre constraint (the glenohumeral centre accelerating horizontally).
    pub centre: u64,
    /// Range-of-motion prior (the pose outside the shoulder's range).
    pub range_of_motion: u64,
}

/// A measurement of the shoulder heading filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShoulderMeasurement {
    /// Rigid constraint (shoulder still, trunk turning about a horizontal axis).
    Rigid,
    /// Joint-centre constraint (the glenohumeral centre accelerating horizontally).
    Centre,
    /// Range-of-motion prior (the pose outside the shoulder's range).
    RangeOfMotion,
}

impl ShoulderMeasurement {
    /// Its name in the status and the filter pane.
    pub fn name(self) -> &'static str {
        match self {
            ShoulderMeasurement::Rigid => "rigid",
            ShoulderMeasurement::Centre => "centre",
            ShoulderMeasurement::RangeOfMotion => "range_of_motion",
        }
    }
}

/// What the filter pane and the headless JSON show about the shoulder heading correction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ShoulderHeadingStatus {
    /// The filter has had data since the last calibration.
    pub active: bool,
    /// Current upper-arm heading offset δ, degrees.
    pub offset_deg: f64,
    /// Its standard deviation (the confidence figure), degrees.
    pub sigma_deg: f64,
    /// Estimated relative drift rate of the torso and upper-arm sensors, degrees per minute.
    pub drift_rate_deg_per_min: f64,
    /// σ is above `ShoulderSettings::needs_motion_sigma_deg`: the shoulder would like motion.
    pub needs_motion: bool,
    /// σ is above `ShoulderSettings::cannot_see_sigma_deg`: the filter cannot see the heading
    /// any more; ask for a heading reset (`h`). Shoulder plane and rotation may be off by about
    /// σ; elevation is not affected.
    pub cannot_see: bool,
    /// Both segments are still.
    pub at_rest: bool,
    /// Time since the last update that moved δ, s; `None` if there was none since calibration.
    pub last_update_age_s: Option<f64>,
    /// The upper-arm sensor's lever to the shoulder centre the fit has learnt, upper-arm
    /// segment frame, m.
    pub upper_arm_lever_m: [f64; 3],
    /// Updates per measurement since the last reset.
    pub updates: ShoulderUpdateCounts,
    /// The measurement that last moved δ since the last reset, if any.
    pub last_measurement: Option<ShoulderMeasurement>,
}
