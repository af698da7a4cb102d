//! Property and sign tests of every convention in `armcap::kinematics`: quaternion order and
//! q ≡ −q, the earth/body axis change, left/right mirror, and the physical meaning of each angle.

use std::f64::consts::FRAC_PI_2;

use armcap::calibration::{HeadingMode, Pose};
use armcap::kinematics::{
    BodyModel, JointAngles, Segment, SegmentOrientations, Side, earth_from_body, forward,
    joint_angles, mirror, quat_from_wxyz, quat_to_wxyz, twist_angle_z, wrap_pi,
};
use glam::{DQuat, DVec3, dvec3};
use proptest::prelude::*;

const TOL: f64 = 1e-9;

fn rot(axis: DVec3, deg: f64) -> DQuat {
    DQuat::from_axis_angle(axis.normalize(), deg.to_radians())
}

fn any_rotation() -> impl Strategy<Value = DQuat> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_filter("non-zero", |(a, b, c, d)| {
            a * a + b * b + c * c + d * d > 0.01
        })
        .prop_map(|(a, b, c, d)| DQuat::from_xyzw(a, b, c, d).normalize())
}

fn pose() -> impl Strategy<Value = SegmentOrientations> {
    (any_rotation(), any_rotation(), any_rotation()).prop_map(|(t, u, f)| SegmentOrientations {
        torso: t,
        upper_arm: u,
        forearm: f,
    })
}

fn angles_close(a: &JointAngles, b: &JointAngles) -> bool {
    let d = |x: f64, y: f64| ((x - y + 540.0).rem_euclid(360.0) - 180.0).abs() < 1e-6;
    d(a.shoulder_plane_deg, b.shoulder_plane_deg)
        && d(a.shoulder_elevation_deg, b.shoulder_elevation_deg)
        && d(a.shoulder_rotation_deg, b.shoulder_rotation_deg)
        && d(a.elbow_flexion_deg, b.elbow_flexion_deg)
        && d(a.forearm_rotation_deg, b.forearm_rotation_deg)
        && a.plane_valid == b.plane_valid
}

fn model(side: Side) -> BodyModel {
    BodyModel {
        side,
        ..BodyModel::default()
    }
}

fn arm(upper_arm: DQuat, forearm: DQuat) -> SegmentOrientations {
    SegmentOrientations {
        torso: DQuat::IDENTITY,
        upper_arm,
        forearm,
    }
}

#[test]
fn wire_order_is_scalar_first() {
    let q = quat_from_wxyz([0.1, 0.2, 0.3, 0.4]);
    assert_eq!((q.w, q.x, q.y, q.z), (0.1, 0.2, 0.3, 0.4));
    assert_eq!(quat_to_wxyz(q), [0.1, 0.2, 0.3, 0.4]);
}

#[test]
fn earth_from_body_maps_the_documented_axes() {
    let k = earth_from_body(0.0);
    assert!((k * DVec3::X - DVec3::Y).length() < TOL, "anterior → north");
    assert!((k * DVec3::Y - DVec3::Z).length() < TOL, "superior → up");
    assert!((k * DVec3::Z - DVec3::X).length() < TOL, "right → east");
    for deg in [-170.0_f64, -90.0, 30.0, 90.0, 180.0] {
        let psi = deg.to_radians();
        let facing = earth_from_body(psi) * DVec3::X;
        assert!((facing - dvec3(-psi.sin(), psi.cos(), 0.0)).length() < TOL);
        assert!((earth_from_body(psi) * DVec3::Y - DVec3::Z).length() < TOL);
    }
}

#[test]
fn t_and_n_pose_definitions() {
    assert_eq!(
        Pose::TPose.orientations(Side::Right),
        SegmentOrientations::IDENTITY
    );
    let n = Pose::NPose.orientations(Side::Right);
    assert!(
        (n.upper_arm * DVec3::Z - DVec3::NEG_Y).length() < TOL,
        "arm hangs"
    );
    assert!(
        (n.upper_arm * DVec3::NEG_Y - DVec3::NEG_Z).length() < TOL,
        "palm faces thigh"
    );
    let nl = Pose::NPose.orientations(Side::Left);
    assert!(
        (nl.upper_arm * DVec3::NEG_Z - DVec3::NEG_Y).length() < TOL,
        "left arm hangs"
    );
    let a = joint_angles(&model(Side::Left), &nl);
    assert!(a.shoulder_elevation_deg.abs() < TOL && a.shoulder_rotation_deg.abs() < TOL);
}

#[test]
fn elevation_and_plane_signs() {
    let right = model(Side::Right);
    let at = |g: DQuat| joint_angles(&right, &arm(g, g));
    let overhead = at(rot(DVec3::X, -90.0));
    assert!((overhead.shoulder_elevation_deg - 180.0).abs() < TOL && !overhead.plane_valid);
    // Swing the T-pose arm forward (+90° about Y takes +Z to +X): forward flexion, plane +90.
    let flexed = at(rot(DVec3::Y, 90.0));
    assert!((flexed.shoulder_plane_deg - 90.0).abs() < TOL);
    assert!((flexed.shoulder_elevation_deg - 90.0).abs() < TOL);
    let half = at(rot(DVec3::X, 45.0));
    assert!(
        (half.shoulder_elevation_deg - 45.0).abs() < TOL && half.shoulder_plane_deg.abs() < TOL
    );
}

#[test]
fn external_rotation_and_supination_are_positive() {
    let right = model(Side::Right);
    // Arm hanging, elbow at 90°, rotate +30° about the humerus +Z: forearm swings laterally.
    let ua = rot(DVec3::X, 90.0) * rot(DVec3::Z, 30.0);
    let fa = ua * rot(DVec3::Y, 90.0);
    let g = arm(ua, fa);
    let p = forward(&right, &g);
    assert!(
        (p.wrist - p.elbow).z > 0.0,
        "forearm points lateral (+Z, right)"
    );
    let a = joint_angles(&right, &g);
    assert!((a.shoulder_rotation_deg - 30.0).abs() < TOL);
    assert!((a.elbow_flexion_deg - 90.0).abs() < TOL);
    // T-pose palm down (normal −Y); +40° forearm twist turns the palm toward anterior.
    let sup = arm(DQuat::IDENTITY, rot(DVec3::Z, 40.0));
    assert!((sup.forearm * DVec3::NEG_Y).x > 0.0);
    assert!((joint_angles(&right, &sup).forearm_rotation_deg - 40.0).abs() < TOL);
}

#[test]
fn twist_range_is_half_open_at_180() {
    let a = joint_angles(
        &model(Side::Right),
        &arm(rot(DVec3::Z, 180.0), DQuat::IDENTITY),
    );
    assert!((a.shoulder_rotation_deg - 180.0).abs() < 1e-6);
    let b = joint_angles(
        &model(Side::Right),
        &arm(-rot(DVec3::Z, 180.0), DQuat::IDENTITY),
    );
    assert!((b.shoulder_rotation_deg - 180.0).abs() < 1e-6);
}

#[test]
fn names_parse_and_serialise_lowercase() {
    for s in Segment::ALL {
        assert_eq!(s.name().parse::<Segment>(), Ok(s));
        assert_eq!(
            serde_json::to_string(&s).expect("json"),
            format!("\"{}\"", s.name())
        );
    }
    assert!("elbow".parse::<Segment>().is_err());
    assert_eq!(
        serde_json::to_string(&Side::Left).expect("json"),
        "\"left\""
    );
    assert_eq!(
        serde_json::to_string(&HeadingMode::Independent).expect("json"),
        "\"independent\""
    );
    assert_eq!("shared".parse::<HeadingMode>(), Ok(HeadingMode::Shared));
    assert_eq!(
        serde_json::to_string(&Pose::NPose).expect("json"),
        "\"npose\""
    );
}

proptest! {
    #[test]
    fn sign_of_any_quaternion_does_not_matter(g in pose(), flips in 0u8..8) {
        let flip = |q: DQuat, bit: u8| if flips & bit != 0 { -q } else { q };
        let h = SegmentOrientations {
            torso: flip(g.torso, 1),
            upper_arm: flip(g.upper_arm, 2),
            forearm: flip(g.forearm, 4),
        };
        for side in [Side::Right, Side::Left] {
            prop_assert!(angles_close(&joint_angles(&model(side), &g), &joint_angles(&model(side), &h)));
            let (p, q) = (forward(&model(side), &g), forward(&model(side), &h));
            prop_assert!((p.wrist - q.wrist).length() < TOL && (p.elbow - q.elbow).length() < TOL);
        }
    }

    #[test]
    fn left_arm_mirror_reads_the_same_angles(g in pose()) {
        let mirrored = SegmentOrientations {
            torso: mirror(g.torso),
            upper_arm: mirror(g.upper_arm),
            forearm: mirror(g.forearm),
        };
        let r = joint_angles(&model(Side::Right), &g);
        let l = joint_angles(&model(Side::Left), &mirrored);
        prop_assert!(angles_close(&r, &l), "{r:?} vs {l:?}");
        let (pr, pl) = (forward(&model(Side::Right), &g), forward(&model(Side::Left), &mirrored));
        let flip = |v: DVec3| dvec3(v.x, v.y, -v.z);
        prop_assert!((flip(pr.wrist) - pl.wrist).length() < TOL);
        prop_assert!((flip(pr.shoulder) - pl.shoulder).length() < TOL);
    }

    #[test]
    fn angles_depend_only_on_relative_orientation(g in pose(), r in any_rotation()) {
        let turned = SegmentOrientations {
            torso: r * g.torso,
            upper_arm: r * g.upper_arm,
            forearm: r * g.forearm,
        };
        let m = model(Side::Right);
        prop_assert!(angles_close(&joint_angles(&m, &g), &joint_angles(&m, &turned)));
    }

    #[test]
    fn twist_adds_about_z(q in any_rotation(), deg in -179.0..179.0f64) {
        let before = twist_angle_z(q);
        let after = twist_angle_z(q * rot(DVec3::Z, deg));
        prop_assert!(wrap_pi(after - before - deg.to_radians()).abs() < 1e-6);
    }

    #[test]
    fn angle_ranges_hold(g in pose()) {
        let a = joint_angles(&model(Side::Right), &g);
        prop_assert!((0.0..=180.0).contains(&a.shoulder_elevation_deg));
        prop_assert!((0.0..=180.0).contains(&a.elbow_flexion_deg));
        for v in [a.shoulder_plane_deg, a.shoulder_rotation_deg, a.forearm_rotation_deg] {
            prop_assert!(v > -180.0 && v <= 180.0, "{v}");
        }
        prop_assert!(a.isb.elevation_deg <= 0.0 && a.isb.elevation_deg >= -180.0);
    }

    #[test]
    fn elevation_matches_the_positions(g in pose()) {
        let m = model(Side::Right);
        let p = forward(&m, &g);
        let a = joint_angles(&m, &g);
        let down = -(g.torso * DVec3::Y);
        let arm_dir = p.elbow - p.shoulder;
        let e = arm_dir.normalize().dot(down).clamp(-1.0, 1.0).acos().to_degrees();
        prop_assert!((e - a.shoulder_elevation_deg).abs() < 1e-6);
        let f = arm_dir.normalize().dot((p.wrist - p.elbow).normalize()).clamp(-1.0, 1.0);
        prop_assert!((f.acos().to_degrees() - a.elbow_flexion_deg).abs() < 1e-6);
    }
}

#[test]
fn n_pose_is_rx_plus_90_and_rotation_reads_zero() {
    let n = rot(DVec3::X, 90.0);
    assert!((n * DVec3::Z - DVec3::NEG_Y).length() < TOL);
    assert!(twist_angle_z(DQuat::from_rotation_x(FRAC_PI_2)).abs() < TOL);
}
