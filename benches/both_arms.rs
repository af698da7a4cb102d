//! What tracking both arms costs: the live chain (simulator wire bytes → frame decoder →
//! board quaternions → each arm's elbow heading estimator → calibration apply → kinematics →
//! output frames) with the five boards of both arms at 100 Hz, against the one-arm chain (three
//! boards at 100 Hz) in the same process; per sample and per second of stream, both calibrated
//! by one guided T+N calibration with the elbow heading correction on (one estimator per arm).
//!
//! After criterion's groups it prints medians of its own repetitions: µs per sample of each,
//! the ratio of a second of both arms to a second of one arm, and the share of one core each
//! needs at 100 Hz: `cargo bench --bench both_arms`. Owns nothing in the library.

#[path = "support/live.rs"]
mod live;

use std::time::Duration;

use armcap::config::Config;
use armcap::heading::HeadingCorrection;
use armcap::kinematics::Arms;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use live::Live;

/// Per-sensor rate, Hz.
const RATE_HZ: f64 = 100.0;
/// Samples per criterion iteration batch and per summary repetition: one second of five boards.
const SECOND_OF_BOTH: u64 = 500;
/// One second of three boards.
const SECOND_OF_ONE: u64 = 300;
/// Repetitions of the printed summary.
const REPEATS: usize = 15;

/// A body of `arms` at [`RATE_HZ`], both elbow estimators on (one for one arm).
fn config(arms: Arms) -> Config {
    let mut cfg = Config::with_arms(arms);
    cfg.simulator.rate_hz = RATE_HZ;
    cfg.calibration.heading_correction = Some(HeadingCorrection::Elbow);
    cfg.calibration.countdown_s = 1.0;
    cfg
}

/// A calibrated chain of `arms`, with its elbow estimators checked to run.
fn chain(arms: Arms) -> Live {
    let live = Live::calibrated(&config(arms));
    let sides = arms.sides();
    for &side in sides {
        assert!(
            live.h.engine.pipeline().arm_output(side).is_some(),
            "{side:?} arm calibrated"
        );
    }
    live
}

fn per_sample(c: &mut Criterion) {
    let mut g = c.benchmark_group("both_arms_per_sample");
    g.throughput(Throughput::Elements(1));
    for (arms, name) in [
        (Arms::Right, "one_arm_3x100Hz"),
        (Arms::Both, "both_arms_5x100Hz"),
    ] {
        let mut live = chain(arms);
        g.bench_function(name, |b| b.iter_custom(|n| live.samples(n)));
    }
    g.finish();
    summary();
}

/// Median of `REPEATS` runs of `samples` samples through `live`.
fn median(live: &mut Live, samples: u64) -> Duration {
    let mut v: Vec<Duration> = (0..REPEATS).map(|_| live.samples(samples)).collect();
    v.sort_unstable();
    v[v.len() / 2]
}

/// Medians of this process's own repetitions: µs per sample, the ratio, the share of a core.
fn summary() {
    let (mut one, mut both) = (chain(Arms::Right), chain(Arms::Both));
    let one_s = median(&mut one, SECOND_OF_ONE);
    let both_s = median(&mut both, SECOND_OF_BOTH);
    let us = |d: Duration, n: u64| d.as_secs_f64() * 1e6 / n as f64;
    let pct = |d: Duration| 100.0 * d.as_secs_f64();
    println!(
        "both_arms medians over {REPEATS} runs of one second of stream at {RATE_HZ} Hz: one arm \
         (3 boards) {one_s:?} = {:.2} µs/sample = {:.2} % of one core; both arms (5 boards, \
         two elbow estimators) {both_s:?} = {:.2} µs/sample = {:.2} % of one core; ratio \
         both/one {:.2} per second, {:.2} per sample",
        us(one_s, SECOND_OF_ONE),
        pct(one_s),
        us(both_s, SECOND_OF_BOTH),
        pct(both_s),
        both_s.as_secs_f64() / one_s.as_secs_f64(),
        us(both_s, SECOND_OF_BOTH) / us(one_s, SECOND_OF_ONE),
    );
}

fn criterion_config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(20)
}

criterion_group! { name = benches; config = criterion_config(); targets = per_sample }
criterion_main!(benches);
