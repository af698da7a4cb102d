//! Drift-free segment inclinations: the angle of the upper arm's and the forearm's long axes
//! from the world vertical. Each needs only its own segment's tilt, which a 6-axis sensor
//! measures from gravity without drift: no heading (a turn of any segment about world +Y leaves
//! it unchanged) and no torso. Shoulder elevation, by contrast, is measured from the torso's
//! long axis and moves with the torso's lean.
//!
//! Owns these two definitions (degrees, [0, 180]). Must not touch headings or calibration.

use glam::DVec3;

use super::rotation::angle_between_vectors;
use super::{BodyModel, SegmentOrientations};

/// The long axis (root joint → far joint) of an arm segment with orientation `g`: `G·(0, 0,
/// ±1)`, +Z for the right arm, −Z for the left (the segment vectors v3, v4).
fn long_axis(model: &BodyModel, g: glam::DQuat) -> DVec3 {
    g * DVec3::new(0.0, 0.0, model.side.z_sign())
}

/// Humeral inclination, degrees: the angle between the upper arm's long axis (shoulder →
/// elbow) and the downward vertical (world −Y). 0 = hanging, 90 = horizontal, 180 = straight
/// up.
pub fn humeral_inclination_deg(model: &BodyModel, g: &SegmentOrientations) -> f64 {
    angle_between_vectors(long_axis(model, g.upper_arm), DVec3::NEG_Y).to_degrees()
}

/// Forearm inclination, degrees: the angle between the forearm's long axis (elbow → wrist) and
/// the downward vertical (world −Y). 0 = pointing down, 90 = horizontal, 180 = pointing up.
pub fn forearm_inclination_deg(model: &BodyModel, g: &SegmentOrientations) -> f64 {
    angle_between_vectors(long_axis(model, g.forearm), DVec3::NEG_Y).to_degrees()
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_2;

    use glam::DQuat;

    use super::*;
    use crate::kinematics::{Side, mirror};

    fn pose(upper_arm: DQuat, forearm: DQuat) -> SegmentOrientations {
        SegmentOrientations {
            torso: DQuat::IDENTITY,
            upper_arm,
            forearm,
        }
    }

    fn both(model: &BodyModel, g: &SegmentOrientations) -> [f64; 2] {
        [
            humeral_inclination_deg(model, g),
            forearm_inclination_deg(model, g),
        ]
    }

    fn close(a: [f64; 2], b: [f64; 2]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn the_calibration_poses_and_the_arm_overhead_read_exactly() {
        let right = BodyModel::default();
        let t = SegmentOrientations::IDENTITY;
        assert!(close(both(&right, &t), [90.0, 90.0]), "T-pose");
        let down = DQuat::from_rotation_x(FRAC_PI_2);
        assert!(close(both(&right, &pose(down, down)), [0.0, 0.0]), "N-pose");
        // From the N-pose, elbow bent 90° (about upper-arm +Y): the forearm points forward.
        let bent = down * DQuat::from_rotation_y(FRAC_PI_2);
        assert!(close(both(&right, &pose(down, bent)), [0.0, 90.0]));
        // Arm straight up: −90° about X takes +Z to +Y.
        let up = DQuat::from_rotation_x(-FRAC_PI_2);
        assert!(close(both(&right, &pose(up, up)), [180.0, 180.0]));
        // 30° above the horizontal in the frontal plane: −30° about X tips +Z up.
        let raised = DQuat::from_rotation_x(-30f64.to_radians());
        assert!(close(both(&right, &pose(raised, down)), [120.0, 0.0]));
    }

    #[test]
    fn no_heading_and_no_torso_enters_and_the_left_arm_mirrors() {
        let right = BodyModel::default();
        let left = BodyModel {
            side: Side::Left,
            ..BodyModel::default()
        };
        let ua = DQuat::from_axis_angle(DVec3::new(0.3, -0.5, 0.8).normalize(), 1.1);
        let fa = ua * DQuat::from_rotation_y(1.2) * DQuat::from_rotation_z(0.4);
        let g = pose(ua, fa);
        let want = both(&right, &g);
        for heading in [-2.5, 0.3, 1.7] {
            let turn = DQuat::from_rotation_y(heading);
            let turned = SegmentOrientations {
                torso: DQuat::from_rotation_x(0.4) * turn,
                upper_arm: turn * ua,
                forearm: DQuat::from_rotation_y(heading * 0.7) * fa,
            };
            assert!(close(both(&right, &turned), want), "{heading}");
        }
        let mirrored = pose(mirror(ua), mirror(fa));
        assert!(close(both(&left, &mirrored), want));
    }
}
