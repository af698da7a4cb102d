//! The original paper's two bench tests, reproduced in simulation with a realistic sensor model
//! (docs/VALIDATION.md): (1) one sensor rotated in a plane to 30/45/60/90°, read as shoulder
//! elevation; (2) two sensors on a hinge at 45/60/90/180° inter-segment angle, read as
//! 180° − elbow flexion. Every reading goes through the product's calibration and angles.
//!
//! Sensor model per sample: random mounting (any rotation), per-sensor heading (6-axis DMP) with
//! linear yaw drift, per-axis Gaussian orientation noise, Q14 quantisation; the bench's own
//! rotation axis misaligned from the calibrated body axes by a couple of degrees.
//!
//! Table for the docs:
//! `cargo test --release --test domain kinematics_validation -- --ignored --nocapture`.
#![allow(clippy::needless_range_loop)]

use armcap::calibration::{
    ArmCalibration, HeadingMode, Pose, Settings, average_orientation, capture_pose,
    solve_tpose_npose,
};
use armcap::heading::{ElbowHeading, ElbowInput, Settings as HeadingSettings};
use armcap::kinematics::{BodyModel, Side, joint_angles};
use glam::{DQuat, DVec3};

use crate::support::subject::{ArmPose, Rig, Rng, mirror, q14, segments};

/// Realistic sensor model parameters.
#[derive(Debug, Clone, Copy)]
struct SensorModel {
    /// Per-axis orientation noise, degrees (DMP quaternion noise at rest is ≈0.1–0.3°).
    noise_deg: f64,
    /// Standard deviation of each sensor's yaw drift rate, degrees per minute.
    drift_deg_per_min: f64,
    /// Misalignment of the bench's rotation axis from the calibrated body axis, degrees.
    bench_misalign_deg: f64,
    /// Readings average this many samples (1 s at 100 Hz); 1 = a single sample.
    samples_per_reading: usize,
    /// The yaw drift starts at this time, s (0: already during the calibration poses at 0 and
    /// 5 s; 5.5: only after them, to show what the calibration itself picks up).
    drift_from_s: f64,
    /// The arm on the bench: the left one's bench is the right one's mirror image (every
    /// segment orientation mirrored in the sagittal plane), calibrated and read as a left arm.
    side: Side,
}

const REALISTIC: SensorModel = SensorModel {
    noise_deg: 0.3,
    drift_deg_per_min: 1.0,
    bench_misalign_deg: 2.0,
    samples_per_reading: 100,
    drift_from_s: 0.0,
    side: Side::Right,
};

const RATE_HZ: f64 = 100.0;
/// Seconds between calibration and each successive reading (the operator sets the next angle).
const SECONDS_PER_ANGLE: f64 = 10.0;

/// One simulated bench: rig, drift rates, misaligned bench axis.
struct Bench {
    rig: Rig,
    drift_rad_per_s: [f64; 3],
    tilt: DQuat,
    model: SensorModel,
}

impl Bench {
    fn new(rng: &mut Rng, model: SensorModel) -> Bench {
        let rig = Rig::random(rng, false, true, false);
        let sd = model.drift_deg_per_min.to_radians() / 60.0;
        let axis = DVec3::new(rng.gauss(), rng.gauss(), rng.gauss()).normalize();
        Bench {
            rig,
            drift_rad_per_s: [rng.gauss() * sd, rng.gauss() * sd, rng.gauss() * sd],
            tilt: DQuat::from_axis_angle(axis, model.bench_misalign_deg.to_radians()),
            model,
        }
    }

    /// Samples of segment orientations `g` held around time `t_s`.
    fn hold(&self, rng: &mut Rng, g: &[DQuat; 3], t_s: f64, n: usize) -> [Vec<DQuat>; 3] {
        let mut out: [Vec<DQuat>; 3] = Default::default();
        for k in 0..n {
            let t = t_s + k as f64 / RATE_HZ;
            let mut rig = self.rig;
            let t_drift = (t - self.model.drift_from_s).max(0.0);
            for i in 0..3 {
                rig.heading_rad[i] += self.drift_rad_per_s[i] * t_drift;
            }
            let g = match self.model.side {
                Side::Left => g.map(mirror),
                Side::Right => *g,
            };
            let q = rig.sense(&g, rng, self.model.noise_deg, true).map(q14);
            for i in 0..3 {
                out[i].push(q[i]);
            }
        }
        out
    }

    /// T-pose at 0 s, N-pose at 5 s, independent headings (6-axis sensors).
    fn calibrate(&self, rng: &mut Rng) -> ArmCalibration {
        let settings = Settings {
            heading_mode: HeadingMode::Independent,
            ..Settings::DEFAULT
        };
        let t = self.hold(rng, &segments(DQuat::IDENTITY, ArmPose::T, false), 0.0, 51);
        let n = self.hold(rng, &segments(DQuat::IDENTITY, ArmPose::N, false), 5.0, 51);
        let t = capture_pose(Pose::TPose, [&t[0], &t[1], &t[2]], 5.0).expect("T capture");
        let n = capture_pose(Pose::NPose, [&n[0], &n[1], &n[2]], 5.0).expect("N capture");
        solve_tpose_npose(&t, &n, self.model.side, &settings).expect("solve")
    }

    /// One reading over the held samples, through the product's calibration and angle code:
    /// segment orientations averaged over the hold (sign-consistent), then the angle taken
    /// once. (Averaging the angle instead biases readings near 0° flexion upwards by the noise,
    /// as a magnitude always does.)
    fn read(
        &self,
        rng: &mut Rng,
        cal: &ArmCalibration,
        g: &[DQuat; 3],
        t_s: f64,
        f: impl Fn(&[DQuat; 3], Side) -> f64,
    ) -> f64 {
        let n = self.model.samples_per_reading;
        let s = self.hold(rng, g, t_s, n);
        let frames: Vec<[DQuat; 3]> = (0..n)
            .map(|k| cal.apply(&[s[0][k], s[1][k], s[2][k]]).as_array())
            .collect();
        let mean: [DQuat; 3] = std::array::from_fn(|i| {
            let seg: Vec<DQuat> = frames.iter().map(|fr| fr[i]).collect();
            average_orientation(&seg).expect("average")
        });
        f(&mean, self.model.side)
    }
}

fn model(side: Side) -> BodyModel {
    BodyModel {
        side,
        ..BodyModel::default()
    }
}

fn elevation(g: &[DQuat; 3], side: Side) -> f64 {
    let g = armcap::kinematics::SegmentOrientations::from_array(*g);
    joint_angles(&model(side), &g).shoulder_elevation_deg
}

fn inter_segment(g: &[DQuat; 3], side: Side) -> f64 {
    let g = armcap::kinematics::SegmentOrientations::from_array(*g);
    180.0 - joint_angles(&model(side), &g).elbow_flexion_deg
}

/// Test 1: from hanging, rotate the sensor arm in the frontal plane about the (misaligned)
/// bench axis to each angle. Returns (nominal, measured) pairs.
fn single_sensor(rng: &mut Rng, model: SensorModel) -> Vec<(f64, f64)> {
    let bench = Bench::new(rng, model);
    let cal = bench.calibrate(rng);
    let hanging = segments(DQuat::IDENTITY, ArmPose::N, false);
    let axis = bench.tilt * DVec3::X;
    [30.0_f64, 45.0, 60.0, 90.0]
        .iter()
        .enumerate()
        .map(|(k, &deg)| {
            let r = DQuat::from_axis_angle(axis, -deg.to_radians());
            let g = [hanging[0], r * hanging[1], r * hanging[2]];
            let t = 10.0 + SECONDS_PER_ANGLE * k as f64;
            (deg, bench.read(rng, &cal, &g, t, elevation))
        })
        .collect()
}

/// Test 2: arm horizontal (T-pose), forearm plate hinged about the (misaligned) vertical axis
/// to each inter-segment angle (180 = straight).
fn hinge(rng: &mut Rng, model: SensorModel) -> Vec<(f64, f64)> {
    let bench = Bench::new(rng, model);
    let cal = bench.calibrate(rng);
    let axis = bench.tilt * DVec3::Y;
    [45.0_f64, 60.0, 90.0, 180.0]
        .iter()
        .enumerate()
        .map(|(k, &deg)| {
            let fold = DQuat::from_axis_angle(axis, (180.0 - deg).to_radians());
            let g = [DQuat::IDENTITY, DQuat::IDENTITY, fold];
            let t = 10.0 + SECONDS_PER_ANGLE * k as f64;
            (deg, bench.read(rng, &cal, &g, t, inter_segment))
        })
        .collect()
}

/// Excitation between readings for the corrected hinge test: after the fold, the bench is lifted
/// and tilted up to this many degrees, first forward, then sideways, and put down again.
const EXCITE_DEG: f64 = 45.0;
/// Duration of each of the two tilts, s.
const EXCITE_S: f64 = 2.0;
/// Sample interval of the corrected hinge test's continuous timeline, s.
const DT_S: f64 = 1.0 / RATE_HZ;

/// The bench's pose at `t_s` in the corrected hinge test: folded from the previous angle to the
/// next over 1.5 s ending 4.5 s before each reading, tilted during the 4 s after (a pitch about
/// the anterior axis, then a roll about the upper-arm plate's long axis: whatever the fold,
/// one of them tips the hinge out of the vertical in a direction the correction can see), then
/// still.
fn corrected_pose(bench: &Bench, t_s: f64) -> [DQuat; 3] {
    let fold_of = |k: usize| (180.0 - HINGE_ANGLES.get(k).copied().unwrap_or(180.0)).to_radians();
    let k = (((t_s - 10.0) / SECONDS_PER_ANGLE).floor() + 1.0).max(0.0) as usize;
    let read_t = 10.0 + SECONDS_PER_ANGLE * k as f64;
    let ease = |s: f64| 0.5 - 0.5 * (std::f64::consts::PI * s.clamp(0.0, 1.0)).cos();
    let previous = if k == 0 { 0.0 } else { fold_of(k - 1) };
    let s_fold = ease((t_s - (read_t - 6.0)) / 1.5);
    let fold = previous + (fold_of(k) - previous) * s_fold;
    let bump = |start: f64| {
        let s = ((t_s - start) / EXCITE_S).clamp(0.0, 1.0);
        (std::f64::consts::PI * s).sin() * EXCITE_DEG.to_radians()
    };
    let tilt =
        DQuat::from_rotation_x(bump(read_t - 4.5)) * DQuat::from_rotation_z(bump(read_t - 2.5));
    let hinge = DQuat::from_axis_angle(bench.tilt * DVec3::Y, fold);
    [DQuat::IDENTITY, tilt, tilt * hinge]
}

/// The paper's hinge angles (inter-segment, 180 = straight).
const HINGE_ANGLES: [f64; 4] = [45.0, 60.0, 90.0, 180.0];

/// Test 2 with the elbow heading correction on (quaternions only, as from a DMP): the bench's
/// hinge is vertical, so heading drift is exactly a hinge rotation and no constraint can see it
/// while the bench lies on the table; between readings it is lifted and tilted, and the
/// correction estimates the drift then. Readings as in [`hinge`], on corrected orientations.
fn hinge_corrected(rng: &mut Rng, model: SensorModel) -> Vec<(f64, f64)> {
    let bench = Bench::new(rng, model);
    let cal = bench.calibrate(rng);
    let mut filter = ElbowHeading::new(HeadingSettings::DEFAULT);
    let mut feed = |rng: &mut Rng, t: f64| {
        let s = bench.hold(rng, &corrected_pose(&bench, t), t, 1);
        let g = cal.apply(&[s[0][0], s[1][0], s[2][0]]);
        let input = ElbowInput {
            upper_arm: g.upper_arm,
            forearm: g.forearm,
            rates_segment_radps: None,
        };
        filter.update(t, &input);
        let mut g = g.as_array();
        g[2] = filter.forearm_correction() * g[2];
        g
    };
    let mut t = 6.0;
    let mut out = Vec::new();
    for (k, deg) in HINGE_ANGLES.iter().enumerate() {
        let read_t = 10.0 + SECONDS_PER_ANGLE * k as f64;
        while t < read_t {
            feed(rng, t);
            t += DT_S;
        }
        let frames: Vec<[DQuat; 3]> = (0..model.samples_per_reading)
            .map(|_| {
                let g = feed(rng, t);
                t += DT_S;
                g
            })
            .collect();
        let mean: [DQuat; 3] = std::array::from_fn(|i| {
            let seg: Vec<DQuat> = frames.iter().map(|fr| fr[i]).collect();
            average_orientation(&seg).expect("average")
        });
        out.push((*deg, inter_segment(&mean, model.side)));
    }
    out
}

/// Per nominal angle: (nominal, mean |error| %, worst |error| %) over `trials` benches.
fn table(
    trials: usize,
    model: SensorModel,
    test: fn(&mut Rng, SensorModel) -> Vec<(f64, f64)>,
) -> Vec<(f64, f64, f64)> {
    let mut rng = Rng::new(2024);
    let mut acc: Vec<(f64, f64, f64)> = Vec::new();
    for _ in 0..trials {
        for (i, (nominal, measured)) in test(&mut rng, model).into_iter().enumerate() {
            let pct = 100.0 * (measured - nominal).abs() / nominal;
            if acc.len() <= i {
                acc.push((nominal, 0.0, 0.0));
            }
            acc[i].1 += pct / trials as f64;
            acc[i].2 = acc[i].2.max(pct);
        }
    }
    acc
}

/// Both bench tests, and the hinge with the heading correction on, on either arm: far below the
/// paper's errors (the left arm's bench is the right's mirror image, with sensors mounted at
/// random as on the right).
#[test]
fn bench_tests_stay_far_below_the_papers_errors() {
    for (name, test) in [
        (
            "single sensor",
            single_sensor as fn(&mut Rng, SensorModel) -> _,
        ),
        ("hinge", hinge),
        ("hinge, heading correction on", hinge_corrected),
    ] {
        let right = table(8, REALISTIC, test);
        let left = table(
            8,
            SensorModel {
                side: Side::Left,
                ..REALISTIC
            },
            test,
        );
        for (r, l) in right.iter().zip(&left) {
            let (nominal, mean_pct, worst_pct) = *l;
            assert!(
                worst_pct < 2.0,
                "{name}, left, at {nominal}°: worst {worst_pct:.2} %"
            );
            assert!(
                mean_pct < 1.0,
                "{name}, left, at {nominal}°: mean {mean_pct:.2} %"
            );
            assert!(
                r.2 < 2.0 && r.1 < 1.0,
                "{name}, right, at {nominal}°: {r:?}"
            );
        }
    }
}

/// Pessimistic model: 1° noise, yaw drift N(0, 5 °/min) per sensor, 1 s readings.
const PESSIMISTIC: SensorModel = SensorModel {
    noise_deg: 1.0,
    drift_deg_per_min: 5.0,
    ..REALISTIC
};

#[test]
fn hinge_with_heading_correction() {
    // Realistic sensors: under 2 % in every bench, below the uncorrected errors on average.
    let corrected = table(8, REALISTIC, hinge_corrected);
    for (nominal, mean_pct, worst_pct) in &corrected {
        assert!(*worst_pct < 2.0, "{nominal}°: worst {worst_pct:.2} %");
        assert!(*mean_pct < 0.5, "{nominal}°: mean {mean_pct:.2} %");
    }
    // Realistic noise, 5 °/min drift (the hinge test that reads 12.9 % worst uncorrected):
    // under 2 % in these 8 benches; over 500, 2.1 % at 45° (docs/VALIDATION.md: the first
    // reading comes before the drift rate is known).
    let fast_drift = SensorModel {
        drift_deg_per_min: 5.0,
        ..REALISTIC
    };
    for (nominal, mean_pct, worst_pct) in &table(8, fast_drift, hinge_corrected) {
        assert!(
            *worst_pct < 2.0,
            "5 °/min, {nominal}°: worst {worst_pct:.2} %"
        );
        assert!(*mean_pct < 1.0, "5 °/min, {nominal}°: mean {mean_pct:.2} %");
    }
    // Pessimistic (1° noise): the correction removes most of the error, but not all.
    let corrected = table(8, PESSIMISTIC, hinge_corrected);
    let uncorrected = table(8, PESSIMISTIC, hinge);
    for (c, u) in corrected.iter().zip(&uncorrected) {
        assert!(
            c.1 < 0.75 * u.1,
            "{}°: mean {:.2} % vs {:.2} % uncorrected",
            c.0,
            c.1,
            u.1
        );
        assert!(c.1 < 1.5, "{}°: mean {:.2} %", c.0, c.1);
    }
    let worst = |t: &[(f64, f64, f64)]| t.iter().map(|r| r.2).fold(0.0, f64::max);
    assert!(
        worst(&corrected) < 0.5 * worst(&uncorrected),
        "{corrected:?} {uncorrected:?}"
    );
}

#[test]
fn readings_respond_to_the_bench_angle() {
    // Guard against a test that cannot fail: the readings must track the set angle.
    for side in [Side::Right, Side::Left] {
        let mut rng = Rng::new(5);
        let readings = single_sensor(&mut rng, SensorModel { side, ..REALISTIC });
        for w in readings.windows(2) {
            assert!(w[1].1 - w[0].1 > 10.0, "{side:?}: {readings:?}");
        }
    }
}

/// Prints the tables of docs/VALIDATION.md.
#[test]
#[ignore = "long: prints the validation tables"]
fn print_validation_tables() {
    let trials = 500;
    let single_sample = SensorModel {
        samples_per_reading: 1,
        ..REALISTIC
    };
    let noisy = PESSIMISTIC;
    let no_drift = SensorModel {
        drift_deg_per_min: 0.0,
        ..REALISTIC
    };
    let realistic_fast_drift = SensorModel {
        drift_deg_per_min: 5.0,
        ..REALISTIC
    };
    let after_calibration = SensorModel {
        drift_from_s: 5.5,
        ..noisy
    };
    for (label, model) in [
        ("realistic without yaw drift, 1 s average", no_drift),
        ("realistic, 1 s average", REALISTIC),
        (
            "realistic, 1 s average, left arm",
            SensorModel {
                side: Side::Left,
                ..REALISTIC
            },
        ),
        ("realistic, single sample", single_sample),
        (
            "realistic noise, 5°/min drift, 1 s average",
            realistic_fast_drift,
        ),
        ("pessimistic (1° noise, 5°/min drift), 1 s average", noisy),
        (
            "pessimistic, drift only after the calibration poses",
            after_calibration,
        ),
    ] {
        println!("\n### {label} ({trials} simulated benches)\n");
        println!("| test | nominal | mean error | worst error |\n|---|---|---|---|");
        for (name, test) in [
            (
                "single sensor",
                single_sensor as fn(&mut Rng, SensorModel) -> _,
            ),
            ("hinge", hinge),
            ("hinge, heading correction on", hinge_corrected),
        ] {
            for (nominal, mean_pct, worst_pct) in table(trials, model, test) {
                println!("| {name} | {nominal:.0}° | {mean_pct:.3} % | {worst_pct:.3} % |");
            }
        }
    }
}
