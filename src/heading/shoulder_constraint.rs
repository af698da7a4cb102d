//! The shoulder heading filter's measurement equations, with their gradients in the heading
//! offset δ (the rotation about world +Y that takes the upper-arm sensor's earth frame into the
//! torso sensor's).
//!
//! - **Agreement of two world vectors** (rigid and joint-centre constraints): a vector the torso
//!   sees as `v_t` and the upper arm as `v_u` is one physical vector when `R_Y(δ)·v_u = v_t`.
//!   Rigid: both segments' rotation over a window while the shoulder is still. Joint centre: the
//!   specific force at the glenohumeral centre. Only the horizontal parts say anything about δ.
//! - **Range of motion**: the shoulder plane and rotation of the corrected pose outside their
//!   physiological ranges (Lehmann, Laidig, Deimel, Seel, IFAC 2020): how far outside, and how
//!   that moves with δ.
//!
//! Owns the algebra only. Must not hold state or decide when a measurement is used.

use glam::{DQuat, DVec3};

use crate::kinematics::{BodyModel, SegmentOrientations, joint_angles, wrap_pi};

/// Step of the central difference that gives the range-of-motion gradient, rad.
const ROM_DIFFERENCE_RAD: f64 = 1e-4;

/// `R_Y(δ)·v_u − v_t` (expected 0) and its derivative in δ, `Y × R_Y(δ)·v_u`.
pub fn agreement(delta_rad: f64, torso: DVec3, upper_arm: DVec3) -> (DVec3, DVec3) {
    let turned = DQuat::from_rotation_y(delta_rad) * upper_arm;
    (turned - torso, DVec3::Y.cross(turned))
}

/// Length of the horizontal (world XZ) part of `v`.
pub fn horizontal(v: DVec3) -> f64 {
    v.x.hypot(v.z)
}

/// Physiological ranges of the shoulder, degrees (see [`super::ShoulderSettings`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ranges {
    /// Shoulder plane [lowest, highest] while the elevation is at least `plane_elevation_deg`.
    pub plane_deg: [f64; 2],
    /// Elevation from which the plane range applies.
    pub plane_elevation_deg: f64,
    /// Shoulder rotation [lowest, highest].
    pub rotation_deg: [f64; 2],
}

/// One range-of-motion violation: `residual` how far outside (rad; expected 0), `gradient` its
/// derivative in δ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Violation {
    /// Signed distance beyond the nearest limit, rad.
    pub residual: f64,
    /// d(residual)/dδ.
    pub gradient: f64,
}

/// The (plane, rotation) of the pose with the upper arm turned by δ, radians.
fn plane_and_rotation(model: &BodyModel, torso: DQuat, upper_arm: DQuat, delta: f64) -> [f64; 3] {
    let g = SegmentOrientations {
        torso,
        upper_arm: DQuat::from_rotation_y(delta) * upper_arm,
        forearm: upper_arm,
    };
    let a = joint_angles(model, &g);
    [
        a.shoulder_plane_deg.to_radians(),
        a.shoulder_rotation_deg.to_radians(),
        a.shoulder_elevation_deg,
    ]
}

/// The range-of-motion violations of the pose (plane, then rotation) at heading offset δ:
/// `None` for an angle inside its range (or the plane below its elevation).
pub fn range_violations(
    model: &BodyModel,
    ranges: &Ranges,
    torso: DQuat,
    upper_arm: DQuat,
    delta_rad: f64,
) -> [Option<Violation>; 2] {
    let at = |d: f64| plane_and_rotation(model, torso, upper_arm, d);
    let [plane, rotation, elevation] = at(delta_rad);
    let beyond = |angle: f64, [lo, hi]: [f64; 2]| {
        let (lo, hi) = (lo.to_radians(), hi.to_radians());
        if angle > hi {
            Some(angle - hi)
        } else if angle < lo {
            Some(angle - lo)
        } else {
            None
        }
    };
    let plane_out = (elevation >= ranges.plane_elevation_deg)
        .then(|| beyond(plane, ranges.plane_deg))
        .flatten();
    let rotation_out = beyond(rotation, ranges.rotation_deg);
    if plane_out.is_none() && rotation_out.is_none() {
        return [None, None];
    }
    let (lo, hi) = (
        at(delta_rad - ROM_DIFFERENCE_RAD),
        at(delta_rad + ROM_DIFFERENCE_RAD),
    );
    let slope = |i: usize| wrap_pi(hi[i] - lo[i]) / (2.0 * ROM_DIFFERENCE_RAD);
    [
        plane_out.map(|r| Violation {
            residual: r,
            gradient: slope(0),
        }),
        rotation_out.map(|r| Violation {
            residual: r,
            gradient: slope(1),
        }),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Side;

    #[test]
    fn agreement_vanishes_at_the_true_offset_and_its_gradient_matches_a_difference() {
        let v = DVec3::new(0.4, -0.2, 0.9);
        let delta = 0.7;
        let seen_by_arm = DQuat::from_rotation_y(-delta) * v;
        let (r, h) = agreement(delta, v, seen_by_arm);
        assert!(r.length() < 1e-12);
        let (r2, _) = agreement(delta + 1e-6, v, seen_by_arm);
        assert!(((r2 - r) / 1e-6 - h).length() < 1e-6);
        // A vertical vector says nothing: no gradient.
        assert!(agreement(0.3, DVec3::Y, DVec3::Y).1.length() < 1e-15);
    }

    #[test]
    fn a_turned_arm_behind_the_body_violates_the_plane_range_for_either_side() {
        let ranges = Ranges {
            plane_deg: [-60.0, 150.0],
            plane_elevation_deg: 60.0,
            rotation_deg: [-100.0, 110.0],
        };
        for side in [Side::Right, Side::Left] {
            let model = BodyModel {
                side,
                ..BodyModel::default()
            };
            let mirror = |q: DQuat| match side {
                Side::Right => q,
                Side::Left => crate::kinematics::mirror(q),
            };
            // Arm horizontal at plane −40° (allowed); turned by −30° it reads −70°.
            let arm = mirror(DQuat::from_rotation_y((-40f64).to_radians()));
            let ok = range_violations(&model, &ranges, DQuat::IDENTITY, arm, 0.0);
            assert_eq!(ok, [None, None], "{side:?}");
            let sign = side.z_sign();
            let turned = range_violations(
                &model,
                &ranges,
                DQuat::IDENTITY,
                arm,
                sign * -std::f64::consts::FRAC_PI_6,
            );
            let v = turned[0].expect("plane violation");
            assert!(
                (v.residual.to_degrees() + 10.0).abs() < 1e-3,
                "{side:?} {v:?}"
            );
            assert!((v.gradient - sign).abs() < 1e-6, "{side:?} {v:?}");
        }
    }
}
