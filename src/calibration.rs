//! Calibration: pose capture, the mounting/heading solves, and the guided capture state machine.
//!
//! Owns how the unknown mountings M_i and headings K_i of the sensor model
//! `q_i = K_i · G_s · M_i` are found from held poses, and how good the result is. Pure and
//! time-injected: no I/O, no clock, no UI. Geometry conventions live in [`crate::kinematics`].
//!
//! - [`capture_pose`]: sign-consistent average of each sensor over a window, rejected when any
//!   sensor moves (orientation spread above [`Settings::stillness_threshold_deg`]).
//! - [`solve_tpose`], [`solve_tpose_npose`], [`Calibration::heading_reset`]: the solves.
//! - [`GuidedCalibration`]: countdown → capture → (N-pose) → solve, for the monitor's keys.
//! - [`plausibility`]: set-up mistakes (arm boards swapped, wrong side) named with their cause.

mod body;
mod capture;
mod guided;
pub mod plausibility;
mod solve;
mod timeline;

use std::fmt;
use std::str::FromStr;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::kinematics::{ParseNameError, SegmentOrientations, Side};

pub use body::{BodyCapture, Calibration, SensorCapture, solve_body_tpose, solve_body_tpose_npose};
pub use capture::{
    CaptureError, PoseCapture, SPREAD_SMOOTHING_SAMPLES, average_orientation, capture_body,
    capture_pose,
};
pub use guided::{GuidedCalibration, GuidedKind, GuidedOutcome, GuidedSettings, Phase};
pub use solve::{
    ArmCalibration, CalibrationMethod, CalibrationQuality, SolveError, solve_tpose,
    solve_tpose_npose,
};
pub use timeline::Timeline;

/// A sample this little outside a pose window still counts as in it, s: `T ± 0.25` must take
/// the samples printed as exactly that (0.55 − 0.3 is 0.25000000000000006 in f64).
pub const WINDOW_EDGE_S: f64 = 1e-9;

/// The one window rule of every re-solve from `POSE@T` (a session's `--calibrate`, a CSV's,
/// a session recorded with pose times only): a sample at `t_s` belongs to the window
/// `centre_s ± half_s`, edges included.
pub fn in_window(t_s: f64, centre_s: f64, half_s: f64) -> bool {
    (t_s - centre_s).abs() <= half_s + WINDOW_EDGE_S
}

/// What a guided calibration (or the guided sensor assignment) asks of the subject: said on
/// screen, and sent to the device as a CUE frame ([`crate::protocol::frame::encode_cue`]) that
/// the simulated subject follows and real firmware ignores.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cue {
    /// Get into the T-pose and hold it.
    TPose,
    /// Get into the N-pose and hold it.
    NPose,
    /// Take each sensor off and turn it slowly in all directions (magnetometer calibration).
    Rotate,
    /// Swing the whole arm at the shoulder, elbow kept still (sensor assignment).
    MoveUpperArm,
    /// Bend and straighten the elbow, upper arm kept still (sensor assignment).
    MoveForearm,
    /// Lean the trunk forward and back, arm relaxed (sensor assignment).
    LeanTorso,
    /// Swing the left arm at the shoulder, elbow kept still (assignment, both arms tracked:
    /// [`Cue::MoveUpperArm`] is then the right arm's).
    MoveLeftUpperArm,
    /// Bend and straighten the left elbow (assignment, both arms tracked).
    MoveLeftForearm,
}

/// Whether the sensors' earth frames share one heading. The default is
/// [`HeadingMode::DEFAULT`], its one owner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum HeadingMode {
    /// One heading for all sensors (magnetometer fusion).
    Shared,
    /// Each sensor has its own heading (6-axis fusion, e.g. the MPU6050 DMP).
    Independent,
}

impl HeadingMode {
    /// The default: `independent`, right for the stock source (every board's DMP has its own
    /// heading from power-on); a magnetometer set-up (`host-9d`) says `shared`.
    pub const DEFAULT: HeadingMode = HeadingMode::Independent;
}

impl Default for HeadingMode {
    fn default() -> Self {
        HeadingMode::DEFAULT
    }
}

impl FromStr for HeadingMode {
    type Err = ParseNameError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "shared" => Ok(HeadingMode::Shared),
            "independent" => Ok(HeadingMode::Independent),
            _ => Err(ParseNameError::new(
                "heading mode",
                s,
                "shared, independent",
            )),
        }
    }
}

impl fmt::Display for HeadingMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            HeadingMode::Shared => "shared",
            HeadingMode::Independent => "independent",
        })
    }
}

/// A calibration pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Pose {
    /// Arms horizontal to the sides, elbows straight, palms down: every segment identity.
    #[serde(rename = "tpose")]
    TPose,
    /// Arms hanging, palms facing the thighs: arm segments `Rx(+90°)` (left arm `Rx(−90°)`).
    #[serde(rename = "npose")]
    NPose,
}

impl Pose {
    /// "tpose" / "npose".
    pub fn name(self) -> &'static str {
        match self {
            Pose::TPose => "tpose",
            Pose::NPose => "npose",
        }
    }

    /// The segment orientations G_s the subject holds in this pose.
    pub fn orientations(self, side: Side) -> SegmentOrientations {
        match self {
            Pose::TPose => SegmentOrientations::IDENTITY,
            Pose::NPose => {
                let down =
                    glam::DQuat::from_rotation_x(side.z_sign() * std::f64::consts::FRAC_PI_2);
                SegmentOrientations {
                    torso: glam::DQuat::IDENTITY,
                    upper_arm: down,
                    forearm: down,
                }
            }
        }
    }
}

impl FromStr for Pose {
    type Err = ParseNameError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "tpose" => Ok(Pose::TPose),
            "npose" => Ok(Pose::NPose),
            _ => Err(ParseNameError::new("pose", s, "tpose, npose")),
        }
    }
}

impl fmt::Display for Pose {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Calibration settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// Unit vector, torso-sensor frame, that points anterior when the sensor is worn
    /// (default +z: board flat on the sternum, chip side out). Sets the body's facing direction
    /// whenever the arm sensors cannot (T-pose only; the torso in `independent` mode).
    pub torso_forward_axis: DVec3,
    /// Shared or independent sensor headings.
    pub heading_mode: HeadingMode,
    /// A capture is rejected when a sensor's spread exceeds this (degrees). The spread is the
    /// largest angle between the window mean and a 5-sample running mean, so white noise is cut
    /// by √5 first: with 1° per-axis noise (worse than a DMP's ≈0.1–0.5°) it stays near 2°,
    /// while a subject who moves more than ≈10° within the window is rejected.
    pub stillness_threshold_deg: f64,
    /// Half-width of a pose window (s): the pose is held over `T ± window_half_s`.
    pub window_half_s: f64,
}

impl Settings {
    /// Torso forward +z, [`HeadingMode::DEFAULT`] headings, 5° stillness threshold, ±0.25 s
    /// window.
    pub const DEFAULT: Settings = Settings {
        torso_forward_axis: DVec3::Z,
        heading_mode: HeadingMode::DEFAULT,
        stillness_threshold_deg: 5.0,
        window_half_s: 0.25,
    };
}

impl Default for Settings {
    fn default() -> Self {
        Self::DEFAULT
    }
}
