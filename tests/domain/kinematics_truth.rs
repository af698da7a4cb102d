//! Synthetic-truth suite: scripted and random arm poses, random mountings (any rotation),
//! random per-sensor headings, any facing direction, random sign flips; calibration through the
//! public API, then angles and positions compared with an independent construction.
#![allow(clippy::needless_range_loop)]

use armcap::calibration::{
    ArmCalibration, HeadingMode, Pose, Settings, capture_pose, solve_tpose, solve_tpose_npose,
};
use armcap::kinematics::{
    BodyModel, JointAngles, SegmentLengths, Side, forward, joint_angles, rotation_angle,
};
use glam::{DQuat, DVec3};

use crate::support::subject::{self, ArmPose, Rig, Rng, angle_diff_deg, positions, segments};

/// Samples per calibration window (±0.25 s at 100 Hz).
const WINDOW_SAMPLES: usize = 51;
/// Exact-data tolerances demanded by the issue.
const ANGLE_TOL_DEG: f64 = 0.2;
const POSITION_TOL_M: f64 = 0.002;

fn window(rig: &Rig, rng: &mut Rng, arm: ArmPose, noise_deg: f64) -> [Vec<DQuat>; 3] {
    let mut out: [Vec<DQuat>; 3] = Default::default();
    for _ in 0..WINDOW_SAMPLES {
        let q = rig.sense(
            &segments(DQuat::IDENTITY, arm, rig.left),
            rng,
            noise_deg,
            true,
        );
        for i in 0..3 {
            out[i].push(q[i]);
        }
    }
    out
}

fn calibrate(
    rig: &Rig,
    rng: &mut Rng,
    mode: HeadingMode,
    npose: bool,
    noise_deg: f64,
) -> ArmCalibration {
    let settings = Settings {
        heading_mode: mode,
        ..Settings::DEFAULT
    };
    let side = if rig.left { Side::Left } else { Side::Right };
    let t = window(rig, rng, ArmPose::T, noise_deg);
    let t = capture_pose(
        Pose::TPose,
        [&t[0], &t[1], &t[2]],
        settings.stillness_threshold_deg,
    )
    .expect("T-pose capture");
    if !npose {
        return solve_tpose(&t, side, &settings).expect("T-pose solve");
    }
    let n = window(rig, rng, ArmPose::N, noise_deg);
    let n = capture_pose(
        Pose::NPose,
        [&n[0], &n[1], &n[2]],
        settings.stillness_threshold_deg,
    )
    .expect("N-pose capture");
    solve_tpose_npose(&t, &n, side, &settings).expect("T+N solve")
}

fn random_arm(rng: &mut Rng) -> ArmPose {
    ArmPose {
        plane: rng.range(-80.0, 140.0),
        elevation: rng.range(2.0, 178.0),
        rotation: rng.range(-179.0, 179.0),
        flexion: rng.range(0.0, 150.0),
        forearm: rng.range(-179.0, 179.0),
    }
}

fn random_torso(rng: &mut Rng) -> DQuat {
    DQuat::from_rotation_y(rng.range(-1.2, 1.2))
        * DQuat::from_rotation_z(rng.range(-0.5, 0.5))
        * DQuat::from_rotation_x(rng.range(-0.35, 0.35))
}

/// Largest errors over a set of frames.
#[derive(Debug, Default)]
struct Errors {
    plane: f64,
    elevation: f64,
    rotation: f64,
    flexion: f64,
    forearm: f64,
    position_m: f64,
    sum_sq: f64,
    count: usize,
}

impl Errors {
    fn angles(&self) -> f64 {
        [
            self.plane,
            self.elevation,
            self.rotation,
            self.flexion,
            self.forearm,
        ]
        .into_iter()
        .fold(0.0, f64::max)
    }

    /// RMS over every compared angle.
    fn rms(&self) -> f64 {
        (self.sum_sq / self.count.max(1) as f64).sqrt()
    }

    fn track(&mut self, e: f64) -> f64 {
        self.sum_sq += e * e;
        self.count += 1;
        e
    }

    fn add(&mut self, truth: ArmPose, a: &JointAngles) {
        if (15.0..=165.0).contains(&truth.elevation) {
            let e = self.track(angle_diff_deg(a.shoulder_plane_deg, truth.plane).abs());
            self.plane = self.plane.max(e);
        }
        let e = self.track((a.shoulder_elevation_deg - truth.elevation).abs());
        self.elevation = self.elevation.max(e);
        let e = self.track(angle_diff_deg(a.shoulder_rotation_deg, truth.rotation).abs());
        self.rotation = self.rotation.max(e);
        let e = self.track((a.elbow_flexion_deg - truth.flexion).abs());
        self.flexion = self.flexion.max(e);
        let e = self.track(angle_diff_deg(a.forearm_rotation_deg, truth.forearm).abs());
        self.forearm = self.forearm.max(e);
    }
}

/// Run `frames` random poses through the calibrated pipeline; largest errors.
fn run_session(
    rig: &Rig,
    cal: &ArmCalibration,
    rng: &mut Rng,
    frames: usize,
    noise_deg: f64,
    torso_moves: bool,
) -> Errors {
    let lengths = [0.21, 0.17, 0.31, 0.26];
    let model = BodyModel {
        side: cal.side,
        lengths: SegmentLengths {
            l1_m: lengths[0],
            l2_m: lengths[1],
            l3_m: lengths[2],
            l4_m: lengths[3],
        },
    };
    let mut errors = Errors::default();
    for _ in 0..frames {
        let truth = random_arm(rng);
        let torso = if torso_moves {
            random_torso(rng)
        } else {
            DQuat::IDENTITY
        };
        let g_true = segments(torso, truth, rig.left);
        let g = cal.apply(&rig.sense(&g_true, rng, noise_deg, true));
        errors.add(truth, &joint_angles(&model, &g));
        let p = forward(&model, &g);
        let p_true = positions(&g_true, lengths, rig.left);
        for (a, b) in [p.neck, p.shoulder, p.elbow, p.wrist].iter().zip(p_true) {
            errors.position_m = errors.position_m.max((*a - b).length());
        }
    }
    errors
}

/// The solved headings equal the rig's (K is fully identified, not just up to a common turn).
fn assert_headings(rig: &Rig, cal: &ArmCalibration, sensors: std::ops::Range<usize>) {
    for i in sensors {
        let d = subject::angle_diff_deg(
            cal.heading_rad[i].to_degrees(),
            rig.heading_rad[i].to_degrees(),
        );
        assert!(
            d.abs() < 1e-6,
            "sensor {i}: {:?} vs {:?}",
            cal.heading_rad,
            rig.heading_rad
        );
    }
}

fn assert_exact(errors: &Errors, what: &str) {
    assert!(errors.angles() < ANGLE_TOL_DEG, "{what}: {errors:?}");
    assert!(errors.position_m < POSITION_TOL_M, "{what}: {errors:?}");
}

#[test]
fn tpose_shared_recovers_truth_for_any_arm_mounting_and_facing() {
    let mut rng = Rng::new(1);
    for case in 0..20 {
        let left = case % 2 == 1;
        let rig = Rig::random(&mut rng, left, false, false);
        let cal = calibrate(&rig, &mut rng, HeadingMode::Shared, false, 0.0);
        assert!(!cal.quality.heading_unobservable);
        assert_headings(&rig, &cal, 0..3);
        let e = run_session(&rig, &cal, &mut rng, 50, 0.0, true);
        assert_exact(&e, &format!("case {case} left={left}"));
    }
}

#[test]
fn tpose_npose_shared_needs_no_mounting_convention_at_all() {
    let mut rng = Rng::new(2);
    for case in 0..20 {
        let left = case % 2 == 1;
        let rig = Rig::random(&mut rng, left, false, true);
        let cal = calibrate(&rig, &mut rng, HeadingMode::Shared, true, 0.0);
        assert_headings(&rig, &cal, 0..3);
        let q = &cal.quality;
        let [ua, fa] = q.t_to_n_angle_deg.expect("T→N angles");
        assert!(
            (ua - 90.0).abs() < 1e-6 && (fa - 90.0).abs() < 1e-6,
            "{q:?}"
        );
        assert!(q.heading_spread_deg.expect("spread") < 1e-6);
        let e = run_session(&rig, &cal, &mut rng, 50, 0.0, true);
        assert_exact(&e, &format!("case {case} left={left}"));
    }
}

#[test]
fn tpose_npose_independent_recovers_per_sensor_headings() {
    let mut rng = Rng::new(3);
    for case in 0..20 {
        let left = case % 2 == 1;
        let rig = Rig::random(&mut rng, left, true, false);
        let cal = calibrate(&rig, &mut rng, HeadingMode::Independent, true, 0.0);
        assert_headings(&rig, &cal, 0..3);
        let e = run_session(&rig, &cal, &mut rng, 50, 0.0, true);
        assert_exact(&e, &format!("case {case} left={left}"));
    }
}

#[test]
fn segment_orientations_match_truth_exactly() {
    let mut rng = Rng::new(4);
    let rig = Rig::random(&mut rng, false, true, false);
    let cal = calibrate(&rig, &mut rng, HeadingMode::Independent, true, 0.0);
    for _ in 0..100 {
        let g_true = segments(random_torso(&mut rng), random_arm(&mut rng), false);
        let g = cal
            .apply(&rig.sense(&g_true, &mut rng, 0.0, true))
            .as_array();
        for i in 0..3 {
            assert!(rotation_angle(g[i], g_true[i]) < 1e-9);
        }
    }
}

#[test]
fn tpose_only_with_independent_headings_is_flagged_and_wrong_only_when_headings_differ() {
    let mut rng = Rng::new(5);
    let rig = Rig::random(&mut rng, false, true, false);
    let cal = calibrate(&rig, &mut rng, HeadingMode::Independent, false, 0.0);
    assert!(cal.quality.heading_unobservable);
    assert!(!cal.quality.warnings.is_empty());
    // T-pose-only still reads the T-pose itself exactly (calibration defines it).
    let g = cal.apply(&rig.sense(
        &segments(DQuat::IDENTITY, ArmPose::T, false),
        &mut rng,
        0.0,
        true,
    ));
    assert!(rotation_angle(g.upper_arm, DQuat::IDENTITY) < 1e-9);
}

#[test]
fn heading_reset_removes_yaw_drift_and_keeps_mountings() {
    let mut rng = Rng::new(6);
    for mode in [HeadingMode::Shared, HeadingMode::Independent] {
        let mut rig = Rig::random(&mut rng, false, mode == HeadingMode::Independent, false);
        let cal = calibrate(&rig, &mut rng, mode, true, 0.0);
        let drift = if mode == HeadingMode::Shared {
            [0.4; 3]
        } else {
            [0.3, -0.5, 0.2]
        };
        for i in 0..3 {
            rig.heading_rad[i] += drift[i];
        }
        let drifted = run_session(&rig, &cal, &mut rng, 30, 0.0, true);
        assert!(
            drifted.angles() > 5.0 || drifted.position_m > 0.02,
            "{mode:?}: drift not visible"
        );
        let t = window(&rig, &mut rng, ArmPose::T, 0.0);
        let capture = capture_pose(Pose::TPose, [&t[0], &t[1], &t[2]], 5.0).expect("capture");
        let reset = cal.heading_reset(&capture);
        assert_eq!(reset.mounting, cal.mounting);
        let changes = reset.quality.heading_change_deg.expect("changes");
        for i in 0..3 {
            assert!(
                (changes[i] - drift[i].to_degrees()).abs() < 1e-6,
                "{mode:?} {changes:?}"
            );
        }
        assert_exact(
            &run_session(&rig, &reset, &mut rng, 30, 0.0, true),
            &format!("{mode:?} reset"),
        );
    }
}

#[test]
fn independent_headings_ignore_yaw_drift_between_the_t_and_the_n_pose() {
    // 6-axis sensors drift about the vertical between the two captures. With `independent`
    // headings each arm sensor's swing is read without that turn, so the solve gives the
    // T-pose's headings exactly and the session (with the headings of the T-pose) is exact;
    // reading the swing axis as measured would put about half the drift into each heading.
    let mut rng = Rng::new(12);
    let settings = Settings {
        heading_mode: HeadingMode::Independent,
        ..Settings::DEFAULT
    };
    for case in 0..8 {
        let left = case % 2 == 1;
        let mut rig = Rig::random(&mut rng, left, true, false);
        let side = if left { Side::Left } else { Side::Right };
        let t = window(&rig, &mut rng, ArmPose::T, 0.0);
        let t = capture_pose(Pose::TPose, [&t[0], &t[1], &t[2]], 5.0).expect("T capture");
        let at_t = rig.heading_rad;
        let drift = [
            rng.range(-3.0, 3.0),
            rng.range(-3.0, 3.0),
            rng.range(-3.0, 3.0),
        ];
        for i in 0..3 {
            rig.heading_rad[i] += drift[i].to_radians();
        }
        let n = window(&rig, &mut rng, ArmPose::N, 0.0);
        let n = capture_pose(Pose::NPose, [&n[0], &n[1], &n[2]], 5.0).expect("N capture");
        let cal = solve_tpose_npose(&t, &n, side, &settings).expect("solve");
        rig.heading_rad = at_t;
        assert_headings(&rig, &cal, 1..3);
        assert_exact(
            &run_session(&rig, &cal, &mut rng, 30, 0.0, false),
            &format!("case {case}, drift {drift:?}°"),
        );
    }
}

#[test]
fn noisy_sensors_give_bounded_errors() {
    let noise_deg = 0.5;
    let mut rng = Rng::new(7);
    let mut worst = Errors::default();
    for case in 0..12 {
        let left = case % 2 == 1;
        let (mode, npose, independent) = match case % 3 {
            0 => (HeadingMode::Shared, false, false),
            1 => (HeadingMode::Shared, true, false),
            _ => (HeadingMode::Independent, true, true),
        };
        let rig = Rig::random(&mut rng, left, independent, false);
        let cal = calibrate(&rig, &mut rng, mode, npose, noise_deg);
        let e = run_session(&rig, &cal, &mut rng, 100, noise_deg, true);
        worst.plane = worst.plane.max(e.plane);
        worst.elevation = worst.elevation.max(e.elevation);
        worst.rotation = worst.rotation.max(e.rotation);
        worst.flexion = worst.flexion.max(e.flexion);
        worst.forearm = worst.forearm.max(e.forearm);
        worst.position_m = worst.position_m.max(e.position_m);
        worst.sum_sq += e.sum_sq;
        worst.count += e.count;
    }
    // Two noisy sensors per joint at 0.5° per axis (≈0.87° per sensor): RMS ≈ 1°, worst of
    // 1200 frames a few degrees (the plane more near its singularity at 15° elevation);
    // positions within 2 cm at the wrist, 0.9 m down the chain.
    assert!(worst.rms() < 1.5, "rms {} {worst:?}", worst.rms());
    assert!(worst.elevation < 4.0 && worst.flexion < 4.0, "{worst:?}");
    assert!(worst.rotation < 7.0 && worst.forearm < 7.0, "{worst:?}");
    assert!(worst.plane < 12.0, "{worst:?}");
    assert!(worst.position_m < 0.02, "{worst:?}");
    assert!(worst.angles() > 0.1, "noise had no effect: {worst:?}");
}

#[test]
fn scripted_reach_reads_the_scripted_angles() {
    // A scripted reach: abduct, flex forward, rotate, bend the elbow, supinate.
    let script = [
        (0.0, 30.0, 0.0, 0.0, 0.0),
        (0.0, 90.0, 0.0, 0.0, 0.0),
        (45.0, 90.0, 20.0, 45.0, 30.0),
        (90.0, 90.0, -30.0, 90.0, 60.0),
        (90.0, 150.0, 10.0, 120.0, -45.0),
        (30.0, 60.0, 60.0, 10.0, 80.0),
    ];
    let mut rng = Rng::new(8);
    for left in [false, true] {
        let rig = Rig::random(&mut rng, left, false, true);
        let cal = calibrate(&rig, &mut rng, HeadingMode::Shared, true, 0.0);
        let model = BodyModel {
            side: cal.side,
            ..BodyModel::default()
        };
        for (plane, elevation, rotation, flexion, forearm) in script {
            let arm = ArmPose {
                plane,
                elevation,
                rotation,
                flexion,
                forearm,
            };
            let g =
                cal.apply(&rig.sense(&segments(DQuat::IDENTITY, arm, left), &mut rng, 0.0, true));
            let a = joint_angles(&model, &g);
            let mut e = Errors::default();
            e.add(arm, &a);
            assert!(e.angles() < 1e-6, "{arm:?} → {a:?}");
            // Forward flexion points the elbow anteriorly (+X) for either arm.
            if plane == 90.0 && elevation == 90.0 {
                let p = forward(&model, &g);
                assert!((p.elbow - p.shoulder).normalize().dot(DVec3::X) > 0.99);
            }
        }
    }
}

#[test]
fn sensor_noise_alone_never_trips_the_stillness_check_but_motion_does() {
    let mut rng = Rng::new(9);
    let threshold = Settings::DEFAULT.stillness_threshold_deg;
    for _ in 0..200 {
        let rig = Rig::random(&mut rng, false, true, true);
        let w = window(&rig, &mut rng, ArmPose::T, 1.0);
        let c = capture_pose(Pose::TPose, [&w[0], &w[1], &w[2]], threshold);
        assert!(c.is_ok(), "1° per-axis noise rejected: {c:?}");
    }
    // The forearm flexing by 12° over the half-second window is caught and named.
    let rig = Rig::random(&mut rng, false, false, true);
    let mut w: [Vec<DQuat>; 3] = Default::default();
    for k in 0..WINDOW_SAMPLES {
        let arm = ArmPose {
            flexion: 12.0 * k as f64 / WINDOW_SAMPLES as f64,
            ..ArmPose::T
        };
        let q = rig.sense(&segments(DQuat::IDENTITY, arm, false), &mut rng, 0.5, true);
        for i in 0..3 {
            w[i].push(q[i]);
        }
    }
    match capture_pose(Pose::TPose, [&w[0], &w[1], &w[2]], threshold) {
        Err(armcap::calibration::CaptureError::Moving { segment, .. }) => {
            assert_eq!(segment, armcap::kinematics::Segment::Forearm.into())
        }
        other => panic!("motion not caught: {other:?}"),
    }
}

#[test]
fn unnormalised_and_invalid_raw_input_is_handled() {
    let mut rng = Rng::new(10);
    let rig = Rig::random(&mut rng, false, false, true);
    let cal = calibrate(&rig, &mut rng, HeadingMode::Shared, true, 0.0);
    let model = BodyModel::default();
    let g_true = segments(DQuat::IDENTITY, random_arm(&mut rng), false);
    let raw = rig.sense(&g_true, &mut rng, 0.0, false);
    let scaled = raw.map(|q| q * 0.9993);
    let (a, b) = (
        forward(&model, &cal.apply(&raw)),
        forward(&model, &cal.apply(&scaled)),
    );
    assert!((a.wrist - b.wrist).length() < 1e-12);
    let bad = [raw[0], DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0), raw[2]];
    // A zero quaternion is reported as a non-finite orientation (never a panic), and the
    // other segments are unaffected.
    let g = cal.apply(&bad);
    assert!(!g.upper_arm.is_finite() && g.torso.is_finite() && g.forearm.is_finite());
    let _ = joint_angles(&model, &g);
}
