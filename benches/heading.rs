//! Benchmarks of the heading corrections: the live elbow and shoulder filters per input sample
//! (quaternions only, and with the raw channels), one full filter step, both filters together
//! per sample, the offline smoothers' throughput, and the live chain per sample and per UI
//! frame with both corrections, the elbow's alone, and none.
//!
//! Run: `cargo bench --bench heading`. The filter averages its input over 50 ms and steps once
//! per interval, so "per sample" at 100 Hz is one fifth of a step plus the averaging.

#[path = "support/live.rs"]
mod live;

use std::hint::black_box;
use std::time::Duration;

use armcap::fusion::Mode;
use armcap::heading::{
    Correction, ElbowHeading, ElbowHeadingTrack, ElbowInput, HeadingCorrection, OfflineMode,
    Settings, ShoulderHeading, ShoulderHeadingTrack, ShoulderInput, ShoulderSettings,
};
use armcap::kinematics::BodyModel;
use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main};
use glam::{DQuat, DVec3};
use live::Live;

/// Input rate of the synthetic arm, Hz.
const RATE_HZ: f64 = 100.0;
/// Samples in the synthetic session (10 minutes at 100 Hz).
const SESSION_SAMPLES: usize = 60_000;
/// One UI frame at 30 fps, s.
const FRAME_S: f64 = 1.0 / 30.0;

/// A moving arm (upper arm swinging, elbow flexing and turning) with a drifting forearm
/// heading, sample `k` at `RATE_HZ`.
fn input(k: usize, gyro: bool) -> (f64, ElbowInput) {
    let t = k as f64 / RATE_HZ;
    let ua = DQuat::from_rotation_y(0.8 * (0.23 * t).sin())
        * DQuat::from_rotation_x(0.3 + (0.31 * t).sin());
    let fa = ua
        * DQuat::from_rotation_y(1.2 + 0.9 * (0.9 * t).sin())
        * DQuat::from_rotation_z(1.1 * (0.7 * t).sin());
    let drift = DQuat::from_rotation_y(-0.002 * t);
    let rates = [DVec3::new(0.3, -0.2, 0.1), DVec3::new(-0.5, 0.8, 0.4)];
    (
        t,
        ElbowInput {
            upper_arm: ua,
            forearm: drift * fa,
            rates_segment_radps: gyro.then_some(rates),
        },
    )
}

/// Sample `k`'s time `t_s` in lap `k / SESSION_SAMPLES` of the session: time keeps increasing
/// across laps, s.
fn lap_time(k: usize, t_s: f64) -> f64 {
    t_s + (k / SESSION_SAMPLES) as f64 * SESSION_SAMPLES as f64 / RATE_HZ
}

/// Both offline modes of a track, as `causal` and `smoothed` in group `g`.
fn offline_modes(
    g: &mut BenchmarkGroup<'_, WallTime>,
    corrections: impl Fn(OfflineMode) -> Vec<Correction>,
) {
    for (name, mode) in [
        ("causal", OfflineMode::Causal),
        ("smoothed", OfflineMode::Smoothed),
    ] {
        g.bench_function(name, |b| b.iter(|| black_box(corrections(mode))));
    }
}

fn filter(c: &mut Criterion) {
    let mut g = c.benchmark_group("elbow_filter");
    g.throughput(Throughput::Elements(1));
    for (name, gyro, interval_s) in [
        (
            "per_sample_quaternions",
            false,
            Settings::DEFAULT.update_interval_s,
        ),
        ("per_sample_gyro", true, Settings::DEFAULT.update_interval_s),
        ("per_step_gyro", true, 0.0),
    ] {
        let settings = Settings {
            update_interval_s: interval_s,
            ..Settings::DEFAULT
        };
        let inputs: Vec<(f64, ElbowInput)> = (0..SESSION_SAMPLES).map(|k| input(k, gyro)).collect();
        g.bench_function(name, |b| {
            let mut f = ElbowHeading::new(settings);
            let mut k = 0;
            b.iter(|| {
                let (t, x) = &inputs[k % SESSION_SAMPLES];
                f.update(lap_time(k, *t), x);
                k += 1;
                black_box(f.correction())
            });
        });
    }
    g.finish();
}

/// A torso swaying and an upper arm that alternates 10 s held still against it with 10 s of
/// swinging (so the rigid window, the joint-centre and the range-of-motion paths all run),
/// with a drifting upper-arm heading; rates and forces roughly those of such a motion.
fn shoulder_input(k: usize, raw: bool) -> (f64, ShoulderInput) {
    let t = k as f64 / RATE_HZ;
    let ta = if t.rem_euclid(20.0) < 10.0 { 10.0 } else { t };
    let torso = DQuat::from_rotation_y(0.3 * (0.3 * t).sin())
        * DQuat::from_rotation_x(0.08 * (0.7 * t).sin());
    let arm = DQuat::from_rotation_y(0.4 + 0.8 * (0.5 * ta).sin())
        * DQuat::from_rotation_x(-0.3 + 0.4 * (0.37 * ta).sin());
    let upper = torso * arm;
    let up = |q: DQuat| q.conjugate() * DVec3::Y * 9.81;
    let rates = [DVec3::new(0.05, 0.02, -0.03), DVec3::new(0.4, -0.6, 0.3)];
    let forces = [up(torso), up(upper) + DVec3::new(0.3, -0.2, 0.5)];
    (
        t,
        ShoulderInput {
            torso,
            upper_arm: DQuat::from_rotation_y(-0.002 * t) * upper,
            rates_segment_radps: raw.then_some(rates),
            accel_segment_mps2: raw.then_some(forces),
        },
    )
}

fn shoulder(c: &mut Criterion) {
    let mut g = c.benchmark_group("shoulder_filter");
    g.throughput(Throughput::Elements(1));
    let interval = ShoulderSettings::DEFAULT.update_interval_s;
    for (name, raw, interval_s) in [
        ("per_sample_quaternions", false, interval),
        ("per_sample_raw", true, interval),
        ("per_step_raw", true, 0.0),
    ] {
        let settings = ShoulderSettings {
            update_interval_s: interval_s,
            ..ShoulderSettings::DEFAULT
        };
        let inputs: Vec<(f64, ShoulderInput)> = (0..SESSION_SAMPLES)
            .map(|k| shoulder_input(k, raw))
            .collect();
        g.bench_function(name, |b| {
            let mut f = ShoulderHeading::new(settings, BodyModel::default());
            let mut k = 0;
            b.iter(|| {
                let (t, x) = &inputs[k % SESSION_SAMPLES];
                f.update(lap_time(k, *t), x);
                k += 1;
                black_box(f.correction())
            });
        });
    }
    // Both estimators on one sample, as a caller running both would (raw channels, and the
    // elbow told the humerus's rotation).
    let both: Vec<_> = (0..SESSION_SAMPLES)
        .map(|k| (shoulder_input(k, true), input(k, true)))
        .collect();
    g.bench_function("both_filters_per_sample_raw", |b| {
        let mut s = ShoulderHeading::new(ShoulderSettings::DEFAULT, BodyModel::default());
        let mut e = ElbowHeading::new(Settings::DEFAULT);
        let mut k = 0;
        b.iter(|| {
            let ((t, xs), (_, xe)) = &both[k % SESSION_SAMPLES];
            let now = lap_time(k, *t);
            s.update(now, xs);
            e.update_with_humeral_rotation(now, xe, Some(0.3 * (0.2 * t).sin()));
            k += 1;
            black_box((s.correction(), e.correction()))
        });
    });
    g.finish();
    let mut g = c.benchmark_group("shoulder_offline_10min");
    g.throughput(Throughput::Elements(SESSION_SAMPLES as u64));
    g.sample_size(10);
    let mut track = ShoulderHeadingTrack::new(ShoulderSettings::DEFAULT, BodyModel::default());
    for k in 0..SESSION_SAMPLES {
        let (t, x) = shoulder_input(k, true);
        track.push(t, x);
    }
    offline_modes(&mut g, |mode| track.corrections(mode));
    g.finish();
}

fn offline(c: &mut Criterion) {
    let mut g = c.benchmark_group("elbow_offline_10min");
    g.throughput(Throughput::Elements(SESSION_SAMPLES as u64));
    g.sample_size(10);
    let mut track = ElbowHeadingTrack::new(Settings::DEFAULT);
    for k in 0..SESSION_SAMPLES {
        let (t, x) = input(k, false);
        track.push(t, x);
    }
    offline_modes(&mut g, |mode| track.corrections(mode));
    g.finish();
}

fn chain(c: &mut Criterion) {
    for (name, mode) in [
        ("both", HeadingCorrection::Both),
        ("elbow", HeadingCorrection::Elbow),
        ("off", HeadingCorrection::Off),
    ] {
        let mut cfg = live::config(3, RATE_HZ, Mode::Board);
        cfg.calibration.heading_correction = Some(mode);
        let mut g = c.benchmark_group("live_board_heading_correction");
        g.throughput(Throughput::Elements(1));
        let mut per_sample = Live::calibrated(&cfg);
        g.bench_function(format!("per_sample_{name}"), |b| {
            b.iter_custom(|n| per_sample.samples(n))
        });
        let per_frame = (3.0 * RATE_HZ * FRAME_S).round() as u64;
        g.throughput(Throughput::Elements(per_frame));
        let mut frames = Live::calibrated(&cfg);
        g.bench_function(format!("per_frame_3x100Hz_{name}"), |b| {
            b.iter_custom(|n| (0..n).map(|_| frames.frame(FRAME_S)).sum())
        });
        g.finish();
    }
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(20)
}

criterion_group! { name = benches; config = config(); targets = filter, shoulder, offline, chain }
criterion_main!(benches);
