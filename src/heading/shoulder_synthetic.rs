//! Test support: an exact synthetic shoulder (no noise, a rigid skin) whose upper-arm heading
//! drifts, with every sensor's gyro and accelerometer computed from the geometry, for the
//! shoulder filter's and smoother's unit tests. Compiled for tests only.

use glam::{DQuat, DVec3};

use super::shoulder_centre::GRAVITY_MPS2;
use super::shoulder_settings::ShoulderInput;

/// Step of the central differences that give rates and accelerations, s.
const H: f64 = 1e-3;
/// The sternum sensor relative to the trunk's centre of rotation, torso frame, m.
const STERNUM_FROM_CENTRE_M: DVec3 = DVec3::new(0.10, 0.45, 0.0);
/// Sternum sensor → shoulder centre, torso frame (the default body model's L1, L2), m.
const SHOULDER_FROM_STERNUM_M: DVec3 = DVec3::new(0.0, 0.20, 0.18);
/// Shoulder centre → upper-arm sensor, upper-arm frame, m (0.24 down the arm, 4 cm off axis).
const SENSOR_FROM_SHOULDER_M: DVec3 = DVec3::new(0.0, 0.04, 0.24);

/// What the subject does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scenario {
    /// The arm swings at the shoulder (else it is held still against the torso).
    pub arm_moves: bool,
    /// The trunk leans and sways about horizontal axes (and turns a little).
    pub trunk_sways: bool,
    /// The trunk's centre shifts horizontally (as when stepping or shifting weight).
    pub trunk_shifts: bool,
}

/// The true heading offset of the upper arm's earth frame at `t_s`: 8° at calibration plus
/// 7.2 °/min, rad.
pub fn offset(t_s: f64) -> f64 {
    (8.0 + 0.12 * t_s).to_radians()
}

/// True torso and upper-arm orientations and the two sensors' positions at `t`.
fn pose(t: f64, s: Scenario) -> (DQuat, DQuat, DVec3, DVec3) {
    let sway = if s.trunk_sways { 1.0 } else { 0.0 };
    let torso = DQuat::from_rotation_y(0.3 * sway * (0.3 * t).sin())
        * DQuat::from_rotation_x(0.08 * sway * (0.7 * t).sin())
        * DQuat::from_rotation_z(0.06 * sway * (0.5 * t + 1.0).sin());
    let ta = if s.arm_moves { t } else { 10.0 };
    let arm = DQuat::from_rotation_y(0.4 + 0.8 * (0.5 * ta).sin())
        * DQuat::from_rotation_x(-0.3 + 0.4 * (0.37 * ta).sin())
        * DQuat::from_rotation_z(0.4 * (0.8 * ta).sin());
    let upper = (torso * arm).normalize();
    let shift = if s.trunk_shifts { 1.0 } else { 0.0 };
    let tau = std::f64::consts::TAU;
    let centre = DVec3::new(
        0.06 * (tau * 0.7 * t).sin(),
        0.02 * (tau * 1.1 * t).sin(),
        0.05 * (tau * 0.5 * t + 1.0).sin(),
    ) * shift;
    let sternum = centre + torso * STERNUM_FROM_CENTRE_M;
    let shoulder = sternum + torso * SHOULDER_FROM_STERNUM_M;
    (
        torso,
        upper,
        sternum,
        shoulder + upper * SENSOR_FROM_SHOULDER_M,
    )
}

/// The upper-arm sensor's true lever to the shoulder centre, upper-arm frame, m.
pub fn true_lever_m() -> DVec3 {
    -SENSOR_FROM_SHOULDER_M
}

/// Angular velocity in the segment frame turning `a` into `b` over `dt`.
fn body_rate(a: DQuat, b: DQuat, dt: f64) -> DVec3 {
    let d = a.conjugate() * b;
    let d = if d.w < 0.0 { -d } else { d };
    d.to_scaled_axis() / dt
}

/// The filter's input at `t`: the upper arm turned by −[`offset`] (its drifting earth frame);
/// with `raw`, exact gyro rates and accelerometer readings in the segment frames.
pub fn input(t: f64, s: Scenario, raw: bool) -> ShoulderInput {
    let (before, now, after) = (pose(t - H, s), pose(t, s), pose(t + H, s));
    let force = |q: DQuat, p: [DVec3; 3]| {
        let a = (p[0] - 2.0 * p[1] + p[2]) / (H * H);
        q.conjugate() * (a + DVec3::Y * GRAVITY_MPS2)
    };
    let rates = [
        body_rate(before.0, after.0, 2.0 * H),
        body_rate(before.1, after.1, 2.0 * H),
    ];
    let accel = [
        force(now.0, [before.2, now.2, after.2]),
        force(now.1, [before.3, now.3, after.3]),
    ];
    ShoulderInput {
        torso: now.0,
        upper_arm: DQuat::from_rotation_y(-offset(t)) * now.1,
        rates_segment_radps: raw.then_some(rates),
        accel_segment_mps2: raw.then_some(accel),
    }
}
