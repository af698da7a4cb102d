//! The calibration solves: mountings M_i and headings K_i from captured poses, and the quality
//! report. Owns the model inversion `G_s = K_i⁻¹ · q_i · M_i⁻¹`; knows nothing of windows or time.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::calibration::plausibility::SetupFault;
use crate::calibration::{HeadingMode, Pose, PoseCapture, Settings};
use crate::kinematics::{
    Segment, SegmentOrientations, Side, earth_from_body, heading_from_anterior, rotation_angle,
    swing_twist_z, twist_angle_z, wrap_pi,
};

/// A T→N arm rotation smaller than this (degrees) cannot define an axis: the arm did not move.
const MIN_T_TO_N_ANGLE_DEG: f64 = 30.0;
/// A T→N rotation axis tilted more than this from horizontal (degrees) gives no usable heading.
const MAX_AXIS_TILT_DEG: f64 = 60.0;
/// The torso forward axis must be at most this far from horizontal (degrees) to give a heading.
const MAX_FORWARD_TILT_DEG: f64 = 75.0;
/// Warn when the T→N rotation differs from 90° by more than this (degrees).
const WARN_T_TO_N_ERROR_DEG: f64 = 15.0;
/// Warn when a T→N axis, or the torso forward axis, tilts more than this (degrees).
const WARN_TILT_DEG: f64 = 15.0;
/// Warn when heading estimates that should agree differ by more than this (degrees).
const WARN_HEADING_SPREAD_DEG: f64 = 10.0;
/// Warn when the torso-axis heading and the arm heading differ by more than this (degrees):
/// the N-pose was probably held with the arms up, or the torso sensor is worn differently.
const WARN_TORSO_VS_ARMS_DEG: f64 = 90.0;
/// Warn when a heading reset finds the pose this far (degrees) from the calibrated one.
const WARN_RESET_RESIDUAL_DEG: f64 = 10.0;
/// Torso and arms disagreeing on facing by more than this (degrees) is a mirrored swing: the
/// arm swung down the way the other arm does (`--side` wrong), not a sloppy N-pose.
const WRONG_SIDE_DEG: f64 = 135.0;
/// The torso board rotating more than this between T- and N-pose (degrees) while an arm
/// board did not is a torso board and an arm board on each other's segment.
const TORSO_SWAP_DEG: f64 = 45.0;
/// Warn when the torso turns more than this between T- and N-pose (degrees): the subject
/// bent or turned, and the facing direction is less certain.
const WARN_TORSO_T_TO_N_DEG: f64 = 20.0;

/// Which solve produced a calibration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationMethod {
    /// T-pose only.
    TPose,
    /// T-pose then N-pose.
    TPoseNPose,
    /// Headings re-solved from a fresh pose; mountings kept from an earlier solve.
    HeadingReset,
}

impl CalibrationMethod {
    /// What the operator reads: `T+N`, `T-pose only`, `heading reset`.
    pub fn label(self) -> &'static str {
        match self {
            CalibrationMethod::TPose => "T-pose only",
            CalibrationMethod::TPoseNPose => "T+N",
            CalibrationMethod::HeadingReset => "heading reset",
        }
    }
}

/// How good a calibration is; every figure in degrees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationQuality {
    /// The solve that produced it.
    pub method: CalibrationMethod,
    /// Largest sample-to-mean angle of each sensor in each pose used ([`Segment::ALL`] order).
    pub capture_spread_deg: Vec<[f64; 3]>,
    /// Upper-arm and forearm rotation between T- and N-pose (ideal 90).
    pub t_to_n_angle_deg: Option<[f64; 2]>,
    /// Tilt from horizontal of those rotation axes (ideal 0; ≈ the torso's forward lean).
    pub t_to_n_axis_tilt_deg: Option<[f64; 2]>,
    /// Largest difference between heading estimates that should agree (shared mode: the arm
    /// sensors' T→N estimates; heading reset: the three sensors').
    pub heading_spread_deg: Option<f64>,
    /// Tilt of the torso sensor's forward axis from horizontal in the T-pose: the torso's lean
    /// from vertical when the sensor is worn as configured.
    pub torso_tilt_deg: Option<f64>,
    /// Difference between the heading from the torso forward axis and from the arms.
    pub torso_vs_arms_heading_deg: Option<f64>,
    /// Heading reset: how far each sensor's heading moved.
    pub heading_change_deg: Option<[f64; 3]>,
    /// Heading reset: how far each sensor is from the pose after removing heading (drift in
    /// tilt, or a pose held differently).
    pub reset_residual_deg: Option<[f64; 3]>,
    /// True when `independent` headings were asked for but only a T-pose was given: the arm
    /// headings are unobservable and the shared assumption was used.
    pub heading_unobservable: bool,
    /// How far the torso board turned between T- and N-pose (ideal 0).
    #[serde(default)]
    pub torso_t_to_n_deg: Option<f64>,
    /// Set-up mistakes the plausibility checks point to, most likely first
    /// ([`crate::calibration::plausibility`]); their warnings lead [`Self::warnings`].
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub suspected: Vec<SetupFault>,
    /// Plain-language warnings, for the log and the UI (a suspected set-up mistake first).
    pub warnings: Vec<String>,
}

impl CalibrationQuality {
    fn new(method: CalibrationMethod, captures: &[&PoseCapture]) -> Self {
        CalibrationQuality {
            method,
            capture_spread_deg: captures.iter().map(|c| c.spread_deg).collect(),
            t_to_n_angle_deg: None,
            t_to_n_axis_tilt_deg: None,
            heading_spread_deg: None,
            torso_tilt_deg: None,
            torso_vs_arms_heading_deg: None,
            heading_change_deg: None,
            reset_residual_deg: None,
            heading_unobservable: false,
            torso_t_to_n_deg: None,
            suspected: Vec::new(),
            warnings: Vec::new(),
        }
    }

    /// One line for the status bar and the log.
    pub fn summary(&self) -> String {
        let mut parts = vec![self.method.label().to_string()];
        if let Some([ua, fa]) = self.t_to_n_angle_deg {
            parts.push(format!("arm swing T→N {ua:.1}°/{fa:.1}° (ideal 90°)"));
        }
        if let Some([t, ua, fa]) = self.heading_change_deg {
            parts.push(format!(
                "headings moved {t:+.1}°/{ua:+.1}°/{fa:+.1}° (torso/upper arm/forearm)"
            ));
        }
        if let Some(s) = self.heading_spread_deg {
            parts.push(format!("sensors' headings differ by {s:.1}°"));
        }
        if let Some(t) = self.torso_tilt_deg {
            parts.push(format!("torso tilt {t:.1}°"));
        }
        match self.warnings.len() {
            0 => {}
            1 => parts.push("1 warning".into()),
            n => parts.push(format!("{n} warnings")),
        }
        parts.join(", ")
    }

    fn warn(&mut self, message: String) {
        log::warn!("calibration: {message}");
        self.warnings.push(message);
    }

    /// Replace suspected mistake `old` by `new` (and its warning), if `old` is suspected.
    pub fn replace_suspect(&mut self, old: SetupFault, new: SetupFault) {
        if let Some(i) = self.suspected.iter().position(|f| *f == old) {
            let message = old.message();
            self.suspected.remove(i);
            self.warnings.retain(|w| *w != message);
            self.suspect(new);
        }
    }

    /// Record a suspected set-up mistake: its warning goes before the others (the headless
    /// report and the overlay show the first).
    pub fn suspect(&mut self, fault: SetupFault) {
        if self.suspected.contains(&fault) {
            return;
        }
        let message = fault.message();
        log::warn!("calibration: {message}");
        self.suspected.insert(0, fault);
        self.warnings.insert(0, message);
    }
}

/// Why a solve failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// A capture has no sensors of an arm the body has.
    #[error("the {side} arm's sensors are not in the capture")]
    MissingArm {
        /// The arm.
        side: Side,
    },
    /// One arm's solve failed (a body with both arms).
    #[error("{side} arm: {cause}")]
    OnArm {
        /// The arm.
        side: Side,
        /// Why.
        cause: Box<SolveError>,
    },
    /// A capture of the wrong pose was passed.
    #[error("expected a {expected} capture, got {got}")]
    WrongPose {
        /// The pose the solve needs.
        expected: Pose,
        /// The pose it was given.
        got: Pose,
    },
    /// The configured torso forward axis is zero or not finite.
    #[error("torso forward axis must be a finite non-zero vector")]
    InvalidForwardAxis,
    /// The torso forward axis points (nearly) vertically, so it gives no facing direction.
    #[error(
        "torso sensor forward axis is {tilt_deg:.0}° from horizontal: no facing direction \
         (check the configured forward axis, or use a T-pose + N-pose calibration)"
    )]
    TorsoForwardVertical {
        /// Its tilt from horizontal (degrees).
        tilt_deg: f64,
    },
    /// The torso board swung like an arm while an arm board stayed put: they are on each
    /// other's segment.
    #[error(
        "torso and {segment} look swapped: between T-pose and N-pose the torso board rotated \
         {torso_deg:.0}° and the {segment} board {arm_deg:.0}° (the other way round is expected). \
         Fix the sensor assignment (guided assignment `a`, or the [[sensor]] map)"
    )]
    TorsoSwapped {
        /// The arm segment whose board stayed still.
        segment: Segment,
        /// Torso board rotation, degrees.
        torso_deg: f64,
        /// That arm board's rotation, degrees.
        arm_deg: f64,
    },
    /// An arm sensor barely rotated between T- and N-pose.
    #[error("{segment} rotated only {angle_deg:.1}° between T-pose and N-pose (expected ≈90°)")]
    NoArmRotation {
        /// The arm sensor.
        segment: Segment,
        /// Its rotation (degrees).
        angle_deg: f64,
    },
    /// An arm sensor's T→N rotation axis is far from horizontal.
    #[error(
        "{segment} rotated about an axis {tilt_deg:.0}° from horizontal between T- and N-pose \
         (arms should swing down in the frontal plane)"
    )]
    AxisNotHorizontal {
        /// The arm sensor.
        segment: Segment,
        /// The axis tilt (degrees).
        tilt_deg: f64,
    },
}

/// A solved calibration: mounting M_i and heading ψ_i (K_i = earth_from_body(ψ_i)) per sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmCalibration {
    /// The arm the sensors are on.
    pub side: Side,
    /// Shared or independent headings.
    pub heading_mode: HeadingMode,
    /// M_i: sensor frame → segment frame, [`Segment::ALL`] order.
    pub mounting: [DQuat; 3],
    /// ψ_i in radians, [`Segment::ALL`] order (all equal in shared mode).
    pub heading_rad: [f64; 3],
    /// How good the solve was.
    pub quality: CalibrationQuality,
}

impl ArmCalibration {
    /// K_i of one sensor.
    pub fn earth_from_body(&self, segment: Segment) -> DQuat {
        earth_from_body(self.heading_rad[segment.index()])
    }

    /// Raw sensor quaternions (torso, upper arm, forearm) → segment orientations:
    /// `G_s = K_i⁻¹ · q_i · M_i⁻¹`, normalised (so Q14-rounded input that is not exactly unit
    /// does not shrink the skeleton). Either sign of each q_i is fine; a zero or non-finite
    /// input gives a non-finite orientation, never a panic.
    pub fn apply(&self, raw: &[DQuat; 3]) -> SegmentOrientations {
        SegmentOrientations::from_array(std::array::from_fn(|i| {
            let k = earth_from_body(self.heading_rad[i]);
            (k.conjugate() * raw[i] * self.mounting[i].conjugate()).normalize()
        }))
    }

    /// One raw sensor quaternion → its segment's orientation (see [`ArmCalibration::apply`]).
    pub fn apply_one(&self, segment: Segment, raw: DQuat) -> DQuat {
        let i = segment.index();
        let k = earth_from_body(self.heading_rad[i]);
        (k.conjugate() * raw * self.mounting[i].conjugate()).normalize()
    }

    /// Re-solve only the headings from a fresh capture of a known pose, keeping the mountings:
    /// the quick fix for yaw drift. Shared mode averages the three sensors' headings.
    pub fn heading_reset(&self, capture: &PoseCapture) -> ArmCalibration {
        let pose = capture.pose.orientations(self.side).as_array();
        let k0_inv = earth_from_body(0.0).conjugate();
        let mut headings = [0.0; 3];
        let mut residual = [0.0; 3];
        for i in 0..3 {
            let b = capture.mean[i] * self.mounting[i].conjugate() * pose[i].conjugate() * k0_inv;
            let (swing, twist) = swing_twist_z(b);
            headings[i] = twist_angle_z(twist);
            residual[i] = rotation_angle(swing, DQuat::IDENTITY).to_degrees();
        }
        let mut quality = CalibrationQuality::new(CalibrationMethod::HeadingReset, &[capture]);
        // Only shared headings should agree; independent ones (a board's DMP) differ by
        // anything, so their spread says nothing.
        if self.heading_mode == HeadingMode::Shared {
            quality.heading_spread_deg = Some(max_difference_deg(&headings));
            warn_heading_spread(&mut quality, "the sensors");
            headings = [circular_mean(&headings); 3];
        }
        quality.heading_change_deg = Some(std::array::from_fn(|i| {
            wrap_pi(headings[i] - self.heading_rad[i]).to_degrees()
        }));
        quality.reset_residual_deg = Some(residual);
        if let Some((i, r)) = residual
            .iter()
            .enumerate()
            .find(|(_, r)| **r > WARN_RESET_RESIDUAL_DEG)
        {
            quality.warn(format!(
                "{} is {r:.1}° from the {} after heading reset (pose held differently?)",
                Segment::ALL[i],
                capture.pose
            ));
        }
        ArmCalibration {
            heading_rad: headings,
            quality,
            ..self.clone()
        }
    }

    fn from_headings(
        side: Side,
        heading_mode: HeadingMode,
        heading_rad: [f64; 3],
        tpose: &PoseCapture,
        quality: CalibrationQuality,
    ) -> ArmCalibration {
        let mounting = std::array::from_fn(|i| {
            (earth_from_body(heading_rad[i]).conjugate() * tpose.mean[i]).normalize()
        });
        ArmCalibration {
            side,
            heading_mode,
            mounting,
            heading_rad,
            quality,
        }
    }
}

/// Solve from a T-pose alone. The facing direction comes from the torso sensor's forward axis;
/// with `independent` headings the arm headings are unobservable, so the torso's is used for
/// all (and the quality report says so).
pub fn solve_tpose(
    tpose: &PoseCapture,
    side: Side,
    settings: &Settings,
) -> Result<ArmCalibration, SolveError> {
    expect_pose(tpose, Pose::TPose)?;
    let (heading, tilt_deg) = torso_forward_heading(tpose.mean[0], settings.torso_forward_axis)?;
    let mut quality = CalibrationQuality::new(CalibrationMethod::TPose, &[tpose]);
    note_torso_tilt(&mut quality, tilt_deg);
    if settings.heading_mode == HeadingMode::Independent {
        quality.heading_unobservable = true;
        quality.warn(
            "independent headings need an N-pose too: with a T-pose only the arm sensors' \
             headings are unobservable, so all sensors are assumed to share the torso's heading"
                .to_owned(),
        );
    }
    Ok(ArmCalibration::from_headings(
        side,
        settings.heading_mode,
        [heading; 3],
        tpose,
        quality,
    ))
}

/// Solve from a T-pose and an N-pose. Each arm sensor's T→N rotation is 90° about the body's
/// X axis, which fixes its heading (`independent`) or, combined, the common heading (`shared`,
/// where the torso forward axis is then not needed). The torso in `independent` mode still
/// takes its heading from its forward axis, and each arm sensor's rotation is read without its
/// turn about the vertical (6-axis heading drift between the captures; docs/CONVENTIONS.md).
pub fn solve_tpose_npose(
    tpose: &PoseCapture,
    npose: &PoseCapture,
    side: Side,
    settings: &Settings,
) -> Result<ArmCalibration, SolveError> {
    expect_pose(tpose, Pose::TPose)?;
    expect_pose(npose, Pose::NPose)?;
    let torso_deg = rotation_angle(tpose.mean[0], npose.mean[0]).to_degrees();
    let arms = [Segment::UpperArm, Segment::Forearm].map(|s| {
        let (t, n) = (tpose.mean[s.index()], npose.mean[s.index()]);
        arm_axis(s, t, n, side, settings.heading_mode)
    });
    let [ua, fa] = arms.map(|a| torso_swap(a, torso_deg));
    let (ua, fa) = (ua?, fa?);
    let torso = torso_forward_heading(tpose.mean[0], settings.torso_forward_axis);
    let mut quality = CalibrationQuality::new(CalibrationMethod::TPoseNPose, &[tpose, npose]);
    quality.t_to_n_angle_deg = Some([ua.angle_deg, fa.angle_deg]);
    quality.t_to_n_axis_tilt_deg = Some([ua.tilt_deg, fa.tilt_deg]);
    quality.torso_t_to_n_deg = Some(torso_deg);
    if torso_deg > WARN_TORSO_T_TO_N_DEG {
        quality.warn(format!(
            "the torso turned {torso_deg:.0}° between T- and N-pose (keep the trunk still)"
        ));
    }
    warn_arm_axes(&mut quality, &[ua, fa]);
    let arm_heading = heading_from_anterior(ua.axis + fa.axis).unwrap_or(ua.heading_rad);
    let headings = match settings.heading_mode {
        HeadingMode::Shared => {
            quality.heading_spread_deg =
                Some(max_difference_deg(&[ua.heading_rad, fa.heading_rad]));
            warn_heading_spread(&mut quality, "arm sensors");
            [arm_heading; 3]
        }
        HeadingMode::Independent => [torso.clone()?.0, ua.heading_rad, fa.heading_rad],
    };
    if let Ok((torso_heading, tilt_deg)) = torso {
        note_torso_tilt(&mut quality, tilt_deg);
        // Independent headings have no common frame to compare the torso's facing with.
        if settings.heading_mode == HeadingMode::Shared {
            note_torso_vs_arms(&mut quality, torso_heading, arm_heading, side);
        }
    }
    Ok(ArmCalibration::from_headings(
        side,
        settings.heading_mode,
        headings,
        tpose,
        quality,
    ))
}

fn expect_pose(capture: &PoseCapture, expected: Pose) -> Result<(), SolveError> {
    if capture.pose == expected {
        Ok(())
    } else {
        Err(SolveError::WrongPose {
            expected,
            got: capture.pose,
        })
    }
}

/// Heading (rad) of the body from the torso sensor's forward axis at the T-pose, and that
/// axis's tilt from horizontal (degrees).
fn torso_forward_heading(torso: DQuat, forward: DVec3) -> Result<(f64, f64), SolveError> {
    let norm = forward.length();
    if !norm.is_finite() || norm == 0.0 {
        return Err(SolveError::InvalidForwardAxis);
    }
    let anterior = torso * (forward / norm);
    let tilt_deg = anterior.z.atan2(anterior.x.hypot(anterior.y)).to_degrees();
    if tilt_deg.abs() > MAX_FORWARD_TILT_DEG {
        return Err(SolveError::TorsoForwardVertical { tilt_deg });
    }
    heading_from_anterior(anterior)
        .map(|h| (h, tilt_deg))
        .ok_or(SolveError::TorsoForwardVertical { tilt_deg })
}

/// One arm sensor's T→N rotation, read as a rotation about the body's anterior axis.
#[derive(Debug, Clone, Copy)]
struct ArmAxis {
    /// Rotation vector part (sin(angle/2)·axis) signed so it points anterior, earth frame.
    axis: DVec3,
    heading_rad: f64,
    angle_deg: f64,
    tilt_deg: f64,
}

fn arm_axis(
    segment: Segment,
    t: DQuat,
    n: DQuat,
    side: Side,
    mode: HeadingMode,
) -> Result<ArmAxis, SolveError> {
    let d = n * t.conjugate();
    let d = if d.w < 0.0 { -d } else { d };
    let axis = d.xyz() * side.z_sign();
    let angle_deg = (2.0 * axis.length().atan2(d.w)).to_degrees();
    if angle_deg < MIN_T_TO_N_ANGLE_DEG {
        return Err(SolveError::NoArmRotation { segment, angle_deg });
    }
    let tilt_deg = axis.z.atan2(axis.x.hypot(axis.y)).to_degrees();
    let swing = match mode {
        HeadingMode::Shared => axis,
        // A 6-axis sensor's heading drifts about the vertical between the captures: that turn
        // is the twist of `d = twist · swing`; the swing itself is about the (horizontal)
        // anterior axis, so `twist⁻¹ · d` is the swing free of drift (docs/CONVENTIONS.md).
        HeadingMode::Independent => {
            let (_, turn) = swing_twist_z(d);
            (turn.conjugate() * d).xyz() * side.z_sign()
        }
    };
    let heading_rad = heading_from_anterior(swing)
        .filter(|_| tilt_deg.abs() <= MAX_AXIS_TILT_DEG)
        .ok_or(SolveError::AxisNotHorizontal { segment, tilt_deg })?;
    Ok(ArmAxis {
        axis,
        heading_rad,
        angle_deg,
        tilt_deg,
    })
}

fn warn_arm_axes(quality: &mut CalibrationQuality, arms: &[ArmAxis; 2]) {
    for (segment, arm) in [Segment::UpperArm, Segment::Forearm].into_iter().zip(arms) {
        if (arm.angle_deg - 90.0).abs() > WARN_T_TO_N_ERROR_DEG {
            quality.warn(format!(
                "{segment} rotated {:.1}° between T- and N-pose (expected 90°)",
                arm.angle_deg
            ));
        }
        if arm.tilt_deg.abs() > WARN_TILT_DEG {
            quality.warn(format!(
                "{segment} T→N axis tilts {:.1}° from horizontal (leaning, or arm swung \
                 forward/back)",
                arm.tilt_deg
            ));
        }
    }
}

/// Warn when the headings of `who` (which should share one heading) disagree by much.
fn warn_heading_spread(quality: &mut CalibrationQuality, who: &str) {
    if let Some(s) = quality
        .heading_spread_deg
        .filter(|s| *s > WARN_HEADING_SPREAD_DEG)
    {
        quality.warn(format!(
            "{who} disagree on heading by {s:.1}° (headings not shared? try independent)"
        ));
    }
}

fn note_torso_tilt(quality: &mut CalibrationQuality, tilt_deg: f64) {
    quality.torso_tilt_deg = Some(tilt_deg);
    if tilt_deg.abs() > WARN_TILT_DEG {
        quality.warn(format!(
            "torso sensor forward axis is {tilt_deg:.1}° from horizontal (leaning, or worn \
             differently from the configured forward axis)"
        ));
    }
}

/// An arm board that did not rotate while the torso board did is a swap, not a lazy pose.
fn torso_swap(arm: Result<ArmAxis, SolveError>, torso_deg: f64) -> Result<ArmAxis, SolveError> {
    match arm {
        Err(SolveError::NoArmRotation { segment, angle_deg }) if torso_deg > TORSO_SWAP_DEG => {
            Err(SolveError::TorsoSwapped {
                segment,
                torso_deg,
                arm_deg: angle_deg,
            })
        }
        other => other,
    }
}

fn note_torso_vs_arms(quality: &mut CalibrationQuality, torso: f64, arms: f64, side: Side) {
    let diff = wrap_pi(torso - arms).to_degrees();
    quality.torso_vs_arms_heading_deg = Some(diff);
    if diff.abs() > WRONG_SIDE_DEG {
        quality.suspect(SetupFault::WrongSide { configured: side });
    } else if diff.abs() > WARN_TORSO_VS_ARMS_DEG {
        quality.warn(format!(
            "torso forward axis and arm swing disagree on facing by {diff:.0}° (N-pose held \
             with arms up, or torso sensor worn differently)"
        ));
    }
}

/// Largest pairwise wrapped difference between headings (degrees).
fn max_difference_deg(headings: &[f64]) -> f64 {
    let mut max: f64 = 0.0;
    for (i, a) in headings.iter().enumerate() {
        for b in &headings[i + 1..] {
            max = max.max(wrap_pi(a - b).abs());
        }
    }
    max.to_degrees()
}

/// Circular mean of angles (radians).
fn circular_mean(angles: &[f64]) -> f64 {
    let (s, c) = angles
        .iter()
        .fold((0.0, 0.0), |(s, c), a| (s + a.sin(), c + a.cos()));
    s.atan2(c)
}
