//! Joint angles: the stable angle columns and the ISB (Wu et al. 2005) shoulder decomposition.
//!
//! Owns the angle definitions and signs. Left-arm orientations are mirrored to their right-arm
//! equivalents first, so both arms read the same values for mirror-image poses.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::rotation::{angle_between_vectors, mirror, twist_angle_z};
use super::{BodyModel, SegmentOrientations, Side};

/// Shoulder plane (and ISB angles) are flagged invalid within this many degrees of elevation
/// 0° or 180°, where the plane of elevation is undefined (and the ISB Y-X'-Y'' set has its
/// gimbal lock). At 10° a 0.5° orientation error moves the plane by ≈3°.
pub const PLANE_SINGULARITY_MARGIN_DEG: f64 = 10.0;

/// ISB humerus frame relative to our upper-arm segment frame: ISB Y (proximal, along the
/// humerus) = segment −Z, ISB X = segment X, ISB Z = segment Y; i.e. `Rx(−90°)`. With it the ISB
/// humerus frame equals the thorax frame with the arm hanging (our N-pose).
const ISB_HUMERUS_FROM_SEGMENT_X_RAD: f64 = -std::f64::consts::FRAC_PI_2;

/// Joint angles in degrees. The first five fields are the stable contract (CSV columns).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointAngles {
    /// `atan2(u_x, u_z)`, u = upper-arm direction in the torso frame (left arm: `atan2(u_x,
    /// −u_z)`): 0 = abduction in the frontal plane, +90 = forward flexion; (−180, 180].
    pub shoulder_plane_deg: f64,
    /// Angle between the upper arm and −(torso Y): 0 hanging, 90 horizontal, 180 overhead.
    pub shoulder_elevation_deg: f64,
    /// Twist of `G_t⁻¹·G_ua` about the upper-arm +Z axis (swing-twist), (−180, 180]; 0 in the
    /// T-pose, positive = external rotation.
    pub shoulder_rotation_deg: f64,
    /// Angle between upper arm and forearm; 0 = straight, [0, 180].
    pub elbow_flexion_deg: f64,
    /// Twist of `G_ua⁻¹·G_fa` about the forearm +Z axis, (−180, 180]; 0 in the T-pose (palms
    /// down), positive = supination.
    pub forearm_rotation_deg: f64,
    /// False when the elevation is within [`PLANE_SINGULARITY_MARGIN_DEG`] of 0° or 180°: the
    /// plane is still a number but means little.
    pub plane_valid: bool,
    /// The ISB Y-X'-Y'' shoulder angles.
    pub isb: IsbShoulder,
    /// [`super::humeral_inclination_deg`]: the upper arm's long axis to the downward vertical,
    /// 0 hanging, 90 horizontal, 180 overhead; no heading drift moves it.
    #[serde(default)]
    pub humeral_inclination_deg: f64,
    /// [`super::forearm_inclination_deg`]: the forearm's long axis to the downward vertical;
    /// drift-free.
    #[serde(default)]
    pub forearm_inclination_deg: f64,
}

impl JointAngles {
    /// Names of the five contract angles, in the order of [`JointAngles::values`]: the CSV, MOT,
    /// OSC, LSL and JSON names. Written once, here.
    pub const NAMES: [&'static str; 5] = [
        "shoulder_plane",
        "shoulder_elevation",
        "shoulder_rotation",
        "elbow_flexion",
        "forearm_rotation",
    ];

    /// The five contract angles in [`JointAngles::NAMES`] order, degrees.
    pub fn values(&self) -> [f64; 5] {
        [
            self.shoulder_plane_deg,
            self.shoulder_elevation_deg,
            self.shoulder_rotation_deg,
            self.elbow_flexion_deg,
            self.forearm_rotation_deg,
        ]
    }
}

/// ISB (Wu et al. 2005) glenohumeral/thoracohumeral Y-X'-Y'' decomposition, degrees.
/// Humerus relative to thorax `= Ry(plane) · Rx(elevation) · Ry(axial_rotation)`, with the
/// humerus frame equal to the thorax frame with the arm hanging.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IsbShoulder {
    /// Plane of elevation (about thorax Y): 0 = abduction, +90 = forward flexion.
    pub plane_of_elevation_deg: f64,
    /// Elevation (about the rotated X'), ISB sign: negative = elevated; [−180, 0].
    pub elevation_deg: f64,
    /// Axial rotation (about humerus Y''), ISB sign: positive = internal rotation.
    pub axial_rotation_deg: f64,
    /// False near the gimbal lock (elevation within [`PLANE_SINGULARITY_MARGIN_DEG`] of 0 or
    /// ±180), where plane and axial rotation trade off.
    pub valid: bool,
}

/// Joint angles of `model` in the pose `g`. Never panics; singular poses give finite numbers
/// with the validity flags cleared.
pub fn joint_angles(model: &BodyModel, g: &SegmentOrientations) -> JointAngles {
    let shoulder_rel = g.torso.conjugate() * g.upper_arm;
    let elbow_rel = g.upper_arm.conjugate() * g.forearm;
    let (shoulder_rel, elbow_rel) = match model.side {
        Side::Right => (shoulder_rel, elbow_rel),
        Side::Left => (mirror(shoulder_rel), mirror(elbow_rel)),
    };
    let u = shoulder_rel * DVec3::Z;
    let elevation = u.x.hypot(u.z).atan2(-u.y).to_degrees();
    JointAngles {
        shoulder_plane_deg: u.x.atan2(u.z).to_degrees(),
        shoulder_elevation_deg: elevation,
        shoulder_rotation_deg: twist_angle_z(shoulder_rel).to_degrees(),
        elbow_flexion_deg: angle_between_vectors(DVec3::Z, elbow_rel * DVec3::Z).to_degrees(),
        forearm_rotation_deg: twist_angle_z(elbow_rel).to_degrees(),
        plane_valid: away_from_poles(elevation),
        isb: isb_shoulder(shoulder_rel),
        humeral_inclination_deg: super::humeral_inclination_deg(model, g),
        forearm_inclination_deg: super::forearm_inclination_deg(model, g),
    }
}

/// True when an elevation (degrees, 0..180) is clear of the plane singularities.
fn away_from_poles(elevation_deg: f64) -> bool {
    (PLANE_SINGULARITY_MARGIN_DEG..=180.0 - PLANE_SINGULARITY_MARGIN_DEG).contains(&elevation_deg)
}

/// Y-X'-Y'' decomposition (elevation branch ≤ 0) of the right-arm shoulder rotation.
fn isb_shoulder(shoulder_rel: DQuat) -> IsbShoulder {
    let h = shoulder_rel * DQuat::from_rotation_x(ISB_HUMERUS_FROM_SEGMENT_X_RAD);
    // Columns/rows needed: R·Y = (sβ sα, cβ, sβ cα); Yᵀ·R = (sβ sγ, cβ, −sβ cγ).
    let col_y = h * DVec3::Y;
    let row_y = h.conjugate() * DVec3::Y;
    let sin_beta = -col_y.x.hypot(col_y.z);
    let beta = sin_beta.atan2(col_y.y);
    let degenerate = sin_beta.abs() < f64::EPSILON.sqrt();
    let (alpha, gamma) = if degenerate {
        // Gimbal lock: only α + γ is defined; report it all as axial rotation.
        // Hanging (cos β = 1): h·X = (cos γ, 0, −sin γ); overhead (cos β = −1): (cos γ, 0, sin γ).
        let x = h * DVec3::X;
        (0.0, (-x.z * col_y.y.signum()).atan2(x.x))
    } else {
        ((-col_y.x).atan2(-col_y.z), (-row_y.x).atan2(row_y.z))
    };
    IsbShoulder {
        plane_of_elevation_deg: alpha.to_degrees(),
        elevation_deg: beta.to_degrees(),
        axial_rotation_deg: gamma.to_degrees(),
        valid: away_from_poles(-beta.to_degrees()),
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_2;

    use super::*;

    fn right() -> BodyModel {
        BodyModel::default()
    }

    fn arm(upper_arm: DQuat, forearm: DQuat) -> SegmentOrientations {
        SegmentOrientations {
            torso: DQuat::IDENTITY,
            upper_arm,
            forearm,
        }
    }

    #[test]
    fn t_pose_reads_zero_rotation_90_elevation() {
        let a = joint_angles(&right(), &SegmentOrientations::IDENTITY);
        assert!((a.shoulder_elevation_deg - 90.0).abs() < 1e-9);
        assert!(a.shoulder_plane_deg.abs() < 1e-9);
        assert!(a.shoulder_rotation_deg.abs() < 1e-9);
        assert!(a.elbow_flexion_deg.abs() < 1e-9 && a.forearm_rotation_deg.abs() < 1e-9);
        assert!(a.plane_valid && a.isb.valid);
        assert!((a.isb.elevation_deg + 90.0).abs() < 1e-9);
    }

    #[test]
    fn n_pose_is_zero_elevation_plane_invalid() {
        let down = DQuat::from_rotation_x(FRAC_PI_2);
        let a = joint_angles(&right(), &arm(down, down));
        assert!(a.shoulder_elevation_deg.abs() < 1e-9);
        assert!(!a.plane_valid && !a.isb.valid);
        assert!(a.shoulder_rotation_deg.abs() < 1e-9);
        assert!(a.isb.elevation_deg.abs() < 1e-6 && a.isb.axial_rotation_deg.abs() < 1e-6);
    }

    #[test]
    fn isb_recovers_its_own_construction() {
        let (alpha, beta, gamma) = (35.0_f64, -70.0_f64, 25.0_f64);
        let h = DQuat::from_rotation_y(alpha.to_radians())
            * DQuat::from_rotation_x(beta.to_radians())
            * DQuat::from_rotation_y(gamma.to_radians());
        let g_ua = h * DQuat::from_rotation_x(-ISB_HUMERUS_FROM_SEGMENT_X_RAD);
        let a = joint_angles(&right(), &arm(g_ua, g_ua));
        assert!((a.isb.plane_of_elevation_deg - alpha).abs() < 1e-9);
        assert!((a.isb.elevation_deg - beta).abs() < 1e-9);
        assert!((a.isb.axial_rotation_deg - gamma).abs() < 1e-9);
        // The ISB plane and elevation agree with the stable columns.
        assert!((a.shoulder_plane_deg - alpha).abs() < 1e-9);
        assert!((a.shoulder_elevation_deg + beta).abs() < 1e-9);
    }

    #[test]
    fn joint_angles_carry_the_inclinations() {
        let model = right();
        let g = arm(DQuat::IDENTITY, DQuat::from_rotation_x(FRAC_PI_2));
        let a = joint_angles(&model, &g);
        assert_eq!(
            a.humeral_inclination_deg,
            super::super::humeral_inclination_deg(&model, &g)
        );
        assert_eq!(
            a.forearm_inclination_deg,
            super::super::forearm_inclination_deg(&model, &g)
        );
        assert!((a.humeral_inclination_deg - 90.0).abs() < 1e-9);
        assert!(a.forearm_inclination_deg.abs() < 1e-9);
    }

    #[test]
    fn elbow_flexion_about_plus_y_moves_forearm_anteriorly() {
        let flex = DQuat::from_rotation_y(60_f64.to_radians());
        let a = joint_angles(&right(), &arm(DQuat::IDENTITY, flex));
        assert!((a.elbow_flexion_deg - 60.0).abs() < 1e-9);
        assert!((flex * DVec3::Z).x > 0.0);
    }
}
