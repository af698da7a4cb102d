//! Kinematics: conventions, body model, forward kinematics and joint angles.
//!
//! Owns every geometric convention of armcap. Must not touch I/O, time, calibration state or the
//! UI; it is pure math on orientations that calibration has already expressed in the world frame.
//!
//! # Conventions (the single source of truth; docs/CONVENTIONS.md repeats them)
//! - Quaternions are Hamilton and unit. Files and the wire carry them scalar-first `[w, x, y, z]`;
//!   glam stores `x, y, z, w`. [`quat_from_wxyz`] / [`quat_to_wxyz`] are the only conversions.
//! - A sensor quaternion q maps sensor-frame vectors into that sensor's earth frame (z up):
//!   `v_earth = q · v_sensor · q⁻¹`. q and −q are the same orientation; every function here
//!   gives the same answer for either sign.
//! - Body frame: X anterior, Y superior, Z to the subject's right (right-handed), origin at the
//!   sternum sensor. After calibration the world frame is the body frame at the T-pose.
//! - A segment orientation G maps segment-frame vectors into the world frame; G = identity for
//!   every segment in the T-pose. In the N-pose each right-arm segment is `Rx(+90°)` (left:
//!   `Rx(−90°)`).
//! - Sensor model: `q_i = K_i · G_s · M_i`, with M_i the mounting (sensor → segment) and
//!   `K_i = earth_from_body(ψ_i)` (see [`earth_from_body`] for the exact axis mapping).
//! - Segment vectors (right arm): v1 = (0, L1, 0), v2 = (0, 0, L2) in the torso frame,
//!   v3 = (0, 0, L3) in the upper-arm frame, v4 = (0, 0, L4) in the forearm frame. The left arm
//!   negates the z components of v2, v3, v4 and is the mirror image of the right arm through the
//!   body's sagittal (XY) plane: a rotation (w, x, y, z) mirrors to (w, −x, −y, z) ([`mirror`]).
//! - Joint angles are in degrees; see [`JointAngles`] for each definition and sign. The
//!   drift-free inclinations ([`humeral_inclination_deg`], [`forearm_inclination_deg`]) are
//!   each arm segment's long axis from the world's downward vertical.
//!
//! ```
//! use armcap::kinematics::{BodyModel, SegmentOrientations, forward, joint_angles};
//! use glam::DQuat;
//!
//! // Right arm swung forward from the T-pose (+90° about Y takes +Z to +X), elbow bent 90°.
//! let upper_arm = DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
//! let g = SegmentOrientations {
//!     torso: DQuat::IDENTITY,
//!     upper_arm,
//!     forearm: upper_arm * DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2),
//! };
//! let model = BodyModel::default();
//! let a = joint_angles(&model, &g);
//! assert!((a.shoulder_plane_deg - 90.0).abs() < 1e-9); // forward flexion
//! assert!((a.shoulder_elevation_deg - 90.0).abs() < 1e-9);
//! assert!((a.elbow_flexion_deg - 90.0).abs() < 1e-9);
//! let p = forward(&model, &g);
//! assert!(p.elbow.x > 0.29); // the elbow is in front of the shoulder
//! ```

mod angles;
mod body;
mod forward;
mod inclination;
mod rotation;

use std::fmt;
use std::str::FromStr;

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

pub use angles::{IsbShoulder, JointAngles, PLANE_SINGULARITY_MARGIN_DEG, joint_angles};
pub use body::{Arms, Body, BodySegment};
pub use forward::{JointPositions, forward};
pub use inclination::{forearm_inclination_deg, humeral_inclination_deg};
pub use rotation::{
    angle_between_vectors, mirror, rotation_angle, swing_twist_z, twist_angle_z, wrap_pi,
};

/// Standard gravity, m/s² (ISO 80000-3): the one value every module uses (accelerometer
/// scaling, the simulated subject, the OpenSim model's gravity).
pub const GRAVITY_MPS2: f64 = 9.80665;

/// Scalar-first wire/file order `[w, x, y, z]` → glam quaternion. The only place this happens.
pub fn quat_from_wxyz(q: [f64; 4]) -> DQuat {
    DQuat::from_xyzw(q[1], q[2], q[3], q[0])
}

/// A quaternion whose norm differs from 1 by more than this is not a rotation but a damaged or
/// invalid sample (Q14 rounding is ~1e-4, two-decimal text output ~1e-2). The one validity rule
/// of every path, live and offline: such samples are counted as invalid and never used.
pub const MAX_QUAT_NORM_ERROR: f64 = 0.1;

/// Scalar-first `[w, x, y, z]` → unit quaternion, if it is a usable rotation: every component
/// finite and `| ‖q‖ − 1 | ≤` [`MAX_QUAT_NORM_ERROR`]. Normalised; either sign.
pub fn unit_quat_from_wxyz(q: [f64; 4]) -> Option<DQuat> {
    let q = quat_from_wxyz(q);
    let n = q.length();
    (q.is_finite() && (n - 1.0).abs() <= MAX_QUAT_NORM_ERROR).then(|| q / n)
}

/// glam quaternion → scalar-first `[w, x, y, z]`. The only place this happens.
pub fn quat_to_wxyz(q: DQuat) -> [f64; 4] {
    [q.w, q.x, q.y, q.z]
}

/// Fixed axis change body → earth at heading 0: body X (anterior) → earth +y (north),
/// body Y (superior) → earth +z (up), body Z (right) → earth +x (east).
/// This cyclic permutation is the rotation by +120° about (1, 1, 1)/√3.
const BODY_TO_EARTH_AXES: DQuat = DQuat::from_xyzw(0.5, 0.5, 0.5, 0.5);

/// K: body frame → a sensor's earth frame, for a body heading `heading_rad`.
///
/// `K(ψ) = Rz_earth(ψ) · A`, where A is the fixed axis change (body X → earth +y, body Y →
/// earth +z, body Z → earth +x). ψ is counter-clockwise seen from above: at ψ = 0 the subject
/// faces earth +y, at ψ = +90° earth −x. Facing direction in earth: (−sin ψ, cos ψ, 0).
pub fn earth_from_body(heading_rad: f64) -> DQuat {
    DQuat::from_rotation_z(heading_rad) * BODY_TO_EARTH_AXES
}

/// Inverse of the facing relation of [`earth_from_body`]: the heading ψ at which the body's
/// anterior axis points along the horizontal part of `anterior_earth`. `None` when that
/// direction is (nearly) vertical.
pub fn heading_from_anterior(anterior_earth: DVec3) -> Option<f64> {
    let horizontal = anterior_earth.x.hypot(anterior_earth.y);
    (horizontal > MIN_HORIZONTAL_NORM).then(|| (-anterior_earth.x).atan2(anterior_earth.y))
}

/// Below this horizontal length a direction is treated as vertical (no heading).
const MIN_HORIZONTAL_NORM: f64 = 1e-9;

/// Which arm the three sensors are on.
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Right arm: segment vectors along +Z.
    #[default]
    Right,
    /// Left arm: the mirror image; segment vectors along −Z.
    Left,
}

impl Side {
    /// +1 for the right arm, −1 for the left: the sign of the arm segment vectors' z component.
    pub fn z_sign(self) -> f64 {
        match self {
            Side::Right => 1.0,
            Side::Left => -1.0,
        }
    }

    /// Lowercase name as used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Side::Right => "right",
            Side::Left => "left",
        }
    }
}

impl FromStr for Side {
    type Err = ParseNameError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "right" => Ok(Side::Right),
            "left" => Ok(Side::Left),
            _ => Err(ParseNameError::new("side", s, "right, left")),
        }
    }
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not one of the accepted values.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} '{got}' (expected one of: {expected})")]
pub struct ParseNameError {
    /// What was being parsed ("side", "segment", …).
    pub what: &'static str,
    /// The rejected text.
    pub got: String,
    /// The accepted values, comma-separated.
    pub expected: &'static str,
}

impl ParseNameError {
    /// Build the error for `got` not being a valid `what`.
    pub fn new(what: &'static str, got: &str, expected: &'static str) -> Self {
        ParseNameError {
            what,
            got: got.to_owned(),
            expected,
        }
    }
}

/// A signed axis of a sensor's own frame (`--torso-forward`, `calibration.torso_forward_axis`),
/// spelled `+x`, `-x`, `+y`, `-y`, `+z`, `-z` (a bare `x` means `+x`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Axis {
    /// +x.
    PosX,
    /// −x.
    NegX,
    /// +y.
    PosY,
    /// −y.
    NegY,
    /// +z (the default torso forward axis: a board worn flat on the sternum, +z out).
    #[default]
    PosZ,
    /// −z.
    NegZ,
}

impl Axis {
    /// Every axis, in the order the messages list them.
    pub const ALL: [Axis; 6] = [
        Axis::PosX,
        Axis::NegX,
        Axis::PosY,
        Axis::NegY,
        Axis::PosZ,
        Axis::NegZ,
    ];

    /// The unit vector.
    pub fn vector(self) -> DVec3 {
        match self {
            Axis::PosX => DVec3::X,
            Axis::NegX => DVec3::NEG_X,
            Axis::PosY => DVec3::Y,
            Axis::NegY => DVec3::NEG_Y,
            Axis::PosZ => DVec3::Z,
            Axis::NegZ => DVec3::NEG_Z,
        }
    }

    /// The spelling in files and on the command line (`+z`).
    pub fn name(self) -> &'static str {
        match self {
            Axis::PosX => "+x",
            Axis::NegX => "-x",
            Axis::PosY => "+y",
            Axis::NegY => "-y",
            Axis::PosZ => "+z",
            Axis::NegZ => "-z",
        }
    }
}

impl FromStr for Axis {
    type Err = ParseNameError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bare = |a: Axis| a.name().strip_prefix('+') == Some(s);
        Axis::ALL
            .into_iter()
            .find(|a| a.name() == s || bare(*a))
            .ok_or_else(|| ParseNameError::new("axis", s, "+x -x +y -y +z -z"))
    }
}

impl TryFrom<String> for Axis {
    type Error = ParseNameError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<Axis> for String {
    fn from(a: Axis) -> String {
        a.name().to_string()
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The three segments of the chain, root first. Sensor ids map to these in config, never here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Segment {
    /// Thorax, carrying the sternum sensor (chain root).
    Torso,
    /// Humerus.
    UpperArm,
    /// Forearm.
    Forearm,
}

impl Segment {
    /// All segments in chain order (torso, upper arm, forearm); also the index order of arrays.
    pub const ALL: [Segment; 3] = [Segment::Torso, Segment::UpperArm, Segment::Forearm];

    /// snake_case name: "torso", "upper_arm", "forearm".
    pub fn name(self) -> &'static str {
        match self {
            Segment::Torso => "torso",
            Segment::UpperArm => "upper_arm",
            Segment::Forearm => "forearm",
        }
    }

    /// Position in [`Segment::ALL`] (0, 1, 2).
    pub fn index(self) -> usize {
        self as usize
    }
}

impl FromStr for Segment {
    type Err = ParseNameError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Segment::ALL
            .into_iter()
            .find(|seg| seg.name() == s)
            .ok_or_else(|| ParseNameError::new("segment", s, "torso, upper_arm or forearm"))
    }
}

impl TryFrom<String> for Segment {
    type Error = ParseNameError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<Segment> for String {
    fn from(s: Segment) -> String {
        s.name().to_string()
    }
}

impl fmt::Display for Segment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Segment lengths in metres (L1..L4 of the conventions).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentLengths {
    /// L1: sternum sensor → neck base, along torso +Y (m).
    pub l1_m: f64,
    /// L2: neck base → shoulder, along torso ±Z (m).
    pub l2_m: f64,
    /// L3: shoulder → elbow, along upper-arm ±Z (m).
    pub l3_m: f64,
    /// L4: elbow → wrist, along forearm ±Z (m).
    pub l4_m: f64,
}

impl SegmentLengths {
    /// An adult of average build: 0.20, 0.18, 0.30, 0.25 m.
    pub const DEFAULT: SegmentLengths = SegmentLengths {
        l1_m: 0.20,
        l2_m: 0.18,
        l3_m: 0.30,
        l4_m: 0.25,
    };

    /// L1..L4 as fractions of body height H, from the segment-length proportions of Drillis
    /// and Contini as tabulated in Winter, *Biomechanics and Motor Control of Human Movement*
    /// (4th ed., Wiley 2009, Fig. 4.1): L1 = shoulder height 0.818 H − chest height 0.720 H;
    /// L2 = half the shoulder width 0.259 H; L3 = upper arm 0.186 H; L4 = forearm 0.146 H.
    pub const HEIGHT_FRACTIONS: [f64; 4] = [0.818 - 0.720, 0.259 / 2.0, 0.186, 0.146];

    /// The lengths as an array `[L1, L2, L3, L4]`.
    pub fn as_array(&self) -> [f64; 4] {
        [self.l1_m, self.l2_m, self.l3_m, self.l4_m]
    }

    /// Lengths from an array `[L1, L2, L3, L4]`.
    pub fn from_array([l1_m, l2_m, l3_m, l4_m]: [f64; 4]) -> SegmentLengths {
        SegmentLengths {
            l1_m,
            l2_m,
            l3_m,
            l4_m,
        }
    }

    /// The lengths of a subject `height_m` tall ([`Self::HEIGHT_FRACTIONS`]).
    pub fn from_height(height_m: f64) -> SegmentLengths {
        Self::from_array(Self::HEIGHT_FRACTIONS.map(|f| f * height_m))
    }
}

impl Default for SegmentLengths {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The body model: which arm, and how long its segments are.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BodyModel {
    /// Which arm carries the sensors.
    pub side: Side,
    /// Segment lengths.
    pub lengths: SegmentLengths,
}

/// The calibrated arm at one instant: what kinematics makes of the segment orientations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState {
    /// Which arm.
    pub side: Side,
    /// Calibrated segment orientations (world = body at the T-pose).
    pub segments: SegmentOrientations,
    /// Joint positions, metres.
    pub positions: JointPositions,
    /// Joint angles, degrees.
    pub angles: JointAngles,
}

/// The calibrated body at one instant: every tracked arm, in body order (right first).
#[derive(Clone, Debug, PartialEq)]
pub struct BodyState {
    /// One entry per arm; never empty.
    pub arms: Vec<ArmState>,
}

impl BodyState {
    /// The arm on `side`.
    pub fn arm(&self, side: Side) -> Option<&ArmState> {
        self.arms.iter().find(|a| a.side == side)
    }

    /// The first arm (the only one of a one-arm body).
    pub fn primary(&self) -> &ArmState {
        &self.arms[0]
    }
}

/// Orientation G_s of each segment in the world frame (world = body frame at the T-pose).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentOrientations {
    /// G_torso.
    pub torso: DQuat,
    /// G_upper_arm.
    pub upper_arm: DQuat,
    /// G_forearm.
    pub forearm: DQuat,
}

impl SegmentOrientations {
    /// Every segment at identity: the T-pose.
    pub const IDENTITY: SegmentOrientations = SegmentOrientations {
        torso: DQuat::IDENTITY,
        upper_arm: DQuat::IDENTITY,
        forearm: DQuat::IDENTITY,
    };

    /// The orientation of one segment.
    pub fn get(&self, segment: Segment) -> DQuat {
        match segment {
            Segment::Torso => self.torso,
            Segment::UpperArm => self.upper_arm,
            Segment::Forearm => self.forearm,
        }
    }

    /// As an array in [`Segment::ALL`] order.
    pub fn as_array(&self) -> [DQuat; 3] {
        [self.torso, self.upper_arm, self.forearm]
    }

    /// From an array in [`Segment::ALL`] order.
    pub fn from_array(g: [DQuat; 3]) -> Self {
        SegmentOrientations {
            torso: g[0],
            upper_arm: g[1],
            forearm: g[2],
        }
    }
}

impl Default for SegmentOrientations {
    fn default() -> Self {
        Self::IDENTITY
    }
}
