//! Benchmarks of the kinematics core: one frame (calibration apply + joint angles + forward
//! kinematics) and `armcap process` throughput in rows per second.
//!
//! Run: `cargo bench --bench kinematics`.

use std::fmt::Write as _;
use std::hint::black_box;

use armcap::calibration::{Pose, Settings, capture_pose, solve_tpose};
use armcap::commands::process::{ProcessOptions, process_text};
use armcap::kinematics::{BodyModel, Side, earth_from_body, forward, joint_angles};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::DQuat;

/// Sample rate of the synthetic session (Hz).
const RATE_HZ: f64 = 100.0;
/// Length of the synthetic session (s): 3 sensors × 100 Hz × 60 s = 18 000 rows.
const SESSION_S: f64 = 60.0;

/// Raw quaternions at time t: still T-pose for the first second, then moving arms.
fn raw(t: f64) -> [DQuat; 3] {
    let k = earth_from_body(0.7);
    let torso = k * DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
    let s = (t - 1.0).max(0.0);
    let ua = k * DQuat::from_rotation_x(s.sin()) * DQuat::from_rotation_y(0.3 * s.cos());
    let fa = ua * DQuat::from_rotation_y(0.8 * (0.5 * s).sin().abs());
    [
        torso,
        ua * DQuat::from_rotation_z(0.4),
        fa * DQuat::from_rotation_x(-1.0),
    ]
}

fn session_csv() -> String {
    let mut csv = String::from("t,sensor,qw,qx,qy,qz\n");
    for i in 0..(SESSION_S * RATE_HZ) as usize {
        let t = i as f64 / RATE_HZ;
        for (name, q) in ["torso", "upper_arm", "forearm"].iter().zip(raw(t)) {
            let _ = writeln!(csv, "{t},{name},{},{},{},{}", q.w, q.x, q.y, q.z);
        }
    }
    csv
}

fn per_frame(c: &mut Criterion) {
    let window: Vec<[DQuat; 3]> = (0..51).map(|i| raw(0.25 + i as f64 * 0.01)).collect();
    let per_sensor: [Vec<DQuat>; 3] =
        std::array::from_fn(|s| window.iter().map(|q| q[s]).collect());
    let capture = capture_pose(
        Pose::TPose,
        [&per_sensor[0], &per_sensor[1], &per_sensor[2]],
        5.0,
    )
    .expect("still window");
    let calibration = solve_tpose(&capture, Side::Right, &Settings::DEFAULT).expect("solve");
    let model = BodyModel::default();
    let frame = raw(3.3);
    c.bench_function("kinematics/frame (apply + angles + forward)", |b| {
        b.iter(|| {
            let g = calibration.apply(black_box(&frame));
            (joint_angles(&model, &g), forward(&model, &g))
        })
    });
    c.bench_function("calibration/capture_pose (3 × 51 samples)", |b| {
        b.iter(|| {
            capture_pose(
                Pose::TPose,
                [&per_sensor[0], &per_sensor[1], &per_sensor[2]],
                5.0,
            )
        })
    });
}

fn process_throughput(c: &mut Criterion) {
    let csv = session_csv();
    let rows = csv.lines().count() as u64 - 1;
    let mut cfg = armcap::config::Config::default();
    cfg.calibration.heading = armcap::calibration::HeadingMode::Shared;
    cfg.calibration.heading_correction = Some(armcap::heading::HeadingCorrection::Off);
    let options = ProcessOptions {
        cfg,
        calibrate: vec![(Pose::TPose, 0.5)],
        aliases: Vec::new(),
        skip_invalid: false,
        causal: false,
        calibration: None,
    };
    let mut group = c.benchmark_group("process");
    group.throughput(Throughput::Elements(rows));
    group.sample_size(20);
    group.bench_function("rows (parse + calibrate + angles + write)", |b| {
        b.iter(|| {
            let mut out = Vec::with_capacity(csv.len() * 2);
            process_text(black_box(&csv), "bench.csv", &options, &mut out).expect("process")
        })
    });
    group.finish();
}

criterion_group!(benches, per_frame, process_throughput);
criterion_main!(benches);
