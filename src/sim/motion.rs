//! The simulated subject's movement script: clinical arm angles as functions of time.
//!
//! Owns the timeline and the construction of segment orientations from clinical angles, written
//! independently of [`crate::kinematics`]'s angle extraction so that one can check the other.
//! Right arm, world = body frame at the T-pose (X anterior, Y superior, Z right).

use glam::{DQuat, DVec3};

/// Clinical angles of the right arm, degrees (see `docs/CONVENTIONS.md`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ArmAngles {
    /// Plane of elevation: 0 = abduction in the frontal plane, +90 = forward flexion.
    pub plane_deg: f64,
    /// Elevation: 0 = arm hanging, 90 = horizontal.
    pub elevation_deg: f64,
    /// Axial rotation of the upper arm, + = external.
    pub rotation_deg: f64,
    /// Elbow flexion, 0 = straight.
    pub elbow_deg: f64,
    /// Forearm rotation, 0 = palm down in the T-pose, + = supination.
    pub forearm_deg: f64,
}

impl ArmAngles {
    /// The angles in [`crate::kinematics::JointAngles::NAMES`] order.
    pub fn values(&self) -> [f64; 5] {
        [
            self.plane_deg,
            self.elevation_deg,
            self.rotation_deg,
            self.elbow_deg,
            self.forearm_deg,
        ]
    }

    /// The T-pose: arm horizontal to the side, elbow straight, palm down.
    pub const T_POSE: ArmAngles = ArmAngles::new(0.0, 90.0, 0.0, 0.0, 0.0);
    /// The N-pose: arm hanging, elbow straight, palm to the thigh.
    pub const N_POSE: ArmAngles = ArmAngles::new(0.0, 0.0, 0.0, 0.0, 0.0);

    /// Angles in field order: plane, elevation, rotation, elbow, forearm.
    pub const fn new(plane: f64, elevation: f64, rotation: f64, elbow: f64, forearm: f64) -> Self {
        ArmAngles {
            plane_deg: plane,
            elevation_deg: elevation,
            rotation_deg: rotation,
            elbow_deg: elbow,
            forearm_deg: forearm,
        }
    }

    /// Linear blend from `a` (s = 0) to `b` (s = 1), angle by angle.
    pub fn lerp(a: &ArmAngles, b: &ArmAngles, s: f64) -> ArmAngles {
        let f = |x: f64, y: f64| x + (y - x) * s;
        ArmAngles::new(
            f(a.plane_deg, b.plane_deg),
            f(a.elevation_deg, b.elevation_deg),
            f(a.rotation_deg, b.rotation_deg),
            f(a.elbow_deg, b.elbow_deg),
            f(a.forearm_deg, b.forearm_deg),
        )
    }
}

/// The elbow's two joint axes: flexion fixed in the upper arm, pronation fixed in the forearm.
///
/// The forearm relative to the upper arm is `R(flexion, elbow) · R(pronation, forearm)`, so both
/// rotations are the identity in the T-pose and the calibration poses stay exact. With the
/// nominal axes (upper-arm +Y, forearm +Z) this is `Ry(elbow) · Rz(forearm)`; tilted axes model
/// a real elbow (carrying angle, axes not perpendicular).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ElbowAxes {
    /// Unit flexion axis in the upper-arm segment frame.
    pub flexion: DVec3,
    /// Unit pronation/supination axis in the forearm segment frame.
    pub pronation: DVec3,
}

impl ElbowAxes {
    /// Upper-arm +Y and forearm +Z: the segment axes themselves.
    pub const NOMINAL: ElbowAxes = ElbowAxes {
        flexion: DVec3::Y,
        pronation: DVec3::Z,
    };

    /// Axes tilted from nominal, degrees: the flexion axis `Rz(f₁) · Rx(f₀) · Y` (`f₀` tilts it
    /// toward the humerus's long axis, the carrying angle), the pronation axis
    /// `Rx(p₀) · Ry(p₁) · Z`.
    pub fn tilted(flexion_deg: [f64; 2], pronation_deg: [f64; 2]) -> ElbowAxes {
        let r = |d: f64| d.to_radians();
        ElbowAxes {
            flexion: DQuat::from_rotation_z(r(flexion_deg[1]))
                * DQuat::from_rotation_x(r(flexion_deg[0]))
                * DVec3::Y,
            pronation: DQuat::from_rotation_x(r(pronation_deg[0]))
                * DQuat::from_rotation_y(r(pronation_deg[1]))
                * DVec3::Z,
        }
    }
}

/// Segment orientations (torso, upper arm, forearm) in the world frame, right arm, with the
/// elbow turning about `axes` (exactly [`segments_from_angles`] for [`ElbowAxes::NOMINAL`]).
pub fn segments_with_elbow(torso: DQuat, a: &ArmAngles, axes: &ElbowAxes) -> [DQuat; 3] {
    let [torso, upper, forearm] = segments_from_angles(torso, a);
    if *axes == ElbowAxes::NOMINAL {
        return [torso, upper, forearm];
    }
    let elbow = DQuat::from_axis_angle(axes.flexion, a.elbow_deg.to_radians())
        * DQuat::from_axis_angle(axes.pronation, a.forearm_deg.to_radians());
    [torso, upper, (upper * elbow).normalize()]
}

/// Segment orientations (torso, upper arm, forearm) in the world frame, right arm.
pub fn segments_from_angles(torso: DQuat, a: &ArmAngles) -> [DQuat; 3] {
    let (phi, theta) = (a.plane_deg.to_radians(), a.elevation_deg.to_radians());
    let u = DVec3::new(
        theta.sin() * phi.sin(),
        -theta.cos(),
        theta.sin() * phi.cos(),
    );
    let swing = DQuat::from_rotation_arc(DVec3::Z, u.normalize());
    let upper_rel = swing * DQuat::from_rotation_z(a.rotation_deg.to_radians());
    let upper = (torso * upper_rel).normalize();
    let elbow = DQuat::from_rotation_y(a.elbow_deg.to_radians())
        * DQuat::from_rotation_z(a.forearm_deg.to_radians());
    [torso, upper, (upper * elbow).normalize()]
}

/// One key pose of a script: the angles reached at `t_s`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Key {
    /// Time the pose is reached, s.
    pub t_s: f64,
    /// The pose.
    pub angles: ArmAngles,
}

const fn key(t_s: f64, p: f64, e: f64, r: f64, el: f64, f: f64) -> Key {
    Key {
        t_s,
        angles: ArmAngles::new(p, e, r, el, f),
    }
}

/// The paper's sequence: T-pose 0–2 s, N-pose 3–5 s, then flexion/extension, abduction/adduction,
/// internal/external rotation, elbow flexion and forearm rotation, back to the T-pose; loops.
const SCRIPT: &[Key] = &[
    key(0.0, 0.0, 90.0, 0.0, 0.0, 0.0),
    key(2.0, 0.0, 90.0, 0.0, 0.0, 0.0),
    key(3.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    key(5.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    key(5.3, 90.0, 0.0, 0.0, 0.0, 0.0),
    key(7.3, 90.0, 150.0, 0.0, 0.0, 0.0),
    key(9.3, 90.0, 0.0, 0.0, 0.0, 0.0),
    key(9.6, 0.0, 0.0, 0.0, 0.0, 0.0),
    key(11.6, 0.0, 150.0, 0.0, 0.0, 0.0),
    key(13.6, 0.0, 90.0, 0.0, 90.0, 0.0),
    key(15.1, 0.0, 90.0, 60.0, 90.0, 0.0),
    key(18.1, 0.0, 90.0, -60.0, 90.0, 0.0),
    key(19.6, 0.0, 90.0, 0.0, 90.0, 0.0),
    key(21.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    key(23.0, 0.0, 0.0, 0.0, 140.0, 0.0),
    key(25.0, 0.0, 0.0, 0.0, 90.0, 0.0),
    key(26.5, 0.0, 0.0, 0.0, 90.0, 80.0),
    key(29.5, 0.0, 0.0, 0.0, 90.0, -80.0),
    key(31.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    key(33.0, 0.0, 90.0, 0.0, 0.0, 0.0),
];

/// Cosine easing of a fraction 0..1 (zero velocity at both ends).
pub fn ease(s: f64) -> f64 {
    0.5 - 0.5 * (std::f64::consts::PI * s.clamp(0.0, 1.0)).cos()
}

/// Length of one loop of the script, seconds.
pub fn period_s() -> f64 {
    SCRIPT.last().map_or(1.0, |k| k.t_s)
}

/// The arm's clinical angles at `t_s` (looping), eased between key poses.
pub fn angles_at(t_s: f64) -> ArmAngles {
    interpolate(SCRIPT, t_s)
}

/// Angles along `keys` at `t_s`, looping over the last key's time, eased between keys.
pub(super) fn interpolate(keys: &[Key], t_s: f64) -> ArmAngles {
    let period = keys.last().map_or(1.0, |k| k.t_s);
    let t = t_s.rem_euclid(period);
    let i = keys.partition_point(|k| k.t_s <= t);
    match (i.checked_sub(1).map(|j| &keys[j]), keys.get(i)) {
        (Some(a), Some(b)) => {
            let s = (t - a.t_s) / (b.t_s - a.t_s);
            ArmAngles::lerp(&a.angles, &b.angles, ease(s))
        }
        _ => keys.first().map_or(ArmAngles::T_POSE, |k| k.angles),
    }
}

/// Torso orientation at `t_s`: upright and still for the calibration poses, then a gentle sway.
pub fn torso_at(t_s: f64) -> DQuat {
    let t = t_s.rem_euclid(period_s());
    // Eased ramps: the sway starts and stops without a kink (a kink is an infinite angular
    // acceleration, an impulse in the sternum sensor's accelerometer).
    let ramp = ease((t - 5.0) / 2.0) * ease((31.0 - t) / 2.0);
    let lean = 4f64.to_radians() * ramp * (t * 0.5).sin();
    let twist = 6f64.to_radians() * ramp * (t * 0.3).sin();
    DQuat::from_rotation_y(twist) * DQuat::from_rotation_x(lean)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: DQuat, b: DQuat) -> bool {
        a.dot(b).abs() > 1.0 - 1e-12
    }

    #[test]
    fn t_pose_is_identity_and_n_pose_is_plus_90_about_x() {
        let t = segments_from_angles(DQuat::IDENTITY, &ArmAngles::T_POSE);
        assert!(t.iter().all(|q| close(*q, DQuat::IDENTITY)));
        let n = segments_from_angles(DQuat::IDENTITY, &ArmAngles::N_POSE);
        let rx90 = DQuat::from_rotation_x(90f64.to_radians());
        assert!(close(n[1], rx90) && close(n[2], rx90));
    }

    #[test]
    fn script_holds_the_calibration_poses() {
        for t in [0.0, 1.0, 1.99] {
            assert_eq!(angles_at(t), ArmAngles::T_POSE);
            assert!(close(torso_at(t), DQuat::IDENTITY));
        }
        for t in [3.0, 4.0, 4.99] {
            assert_eq!(angles_at(t), ArmAngles::N_POSE);
        }
        assert_eq!(angles_at(period_s()), ArmAngles::T_POSE);
    }

    #[test]
    fn forward_flexion_points_the_arm_anteriorly() {
        let s = segments_from_angles(DQuat::IDENTITY, &ArmAngles::new(90.0, 90.0, 0.0, 0.0, 0.0));
        assert!((s[1] * DVec3::Z - DVec3::X).length() < 1e-12);
        let e = segments_from_angles(DQuat::IDENTITY, &ArmAngles::new(0.0, 90.0, 0.0, 90.0, 0.0));
        assert!(
            (e[2] * DVec3::Z - DVec3::X).length() < 1e-12,
            "elbow flexion moves the hand forward"
        );
    }
}
