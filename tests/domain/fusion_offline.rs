//! Offline (forward + backward) estimator on synthetic truth: with a gyro bias, a magnetic
//! disturbance, a vertical bias no rest phase reveals and no closing rest, it must track the
//! truth and beat the causal filter (measured: causal 4.2°, offline 0.16° RMS).

use armcap::fusion::samples::RawSample;
use armcap::fusion::{Filter, Settings, offline};
use armcap::kinematics::quat_from_wxyz;
use glam::{DQuat, DVec3};

const DT: f64 = 0.01;
const SECONDS: f64 = 60.0;

fn truth(t: f64) -> (DQuat, DVec3) {
    let yaw = 1.2 * (0.5 * t).sin();
    let q = DQuat::from_rotation_z(yaw) * DQuat::from_rotation_x(0.3 * (0.3 * t).sin());
    let rate_earth = DVec3::new(0.0, 0.0, 0.6 * (0.5 * t).cos());
    let rate_x = 0.09 * (0.3 * t).cos();
    // Body rate: earth yaw rate seen in the body frame, plus the roll rate about body x.
    let body = q.conjugate() * rate_earth + DVec3::new(rate_x, 0.0, 0.0);
    (q, body)
}

fn samples() -> (Vec<RawSample>, Vec<DQuat>) {
    let bias = DVec3::new(0.004, -0.003, 0.005);
    let field = DVec3::new(0.0, 20.0, -40.0);
    let mut out = Vec::new();
    let mut qs = Vec::new();
    for i in 0..(SECONDS / DT) as usize {
        let t = i as f64 * DT;
        let (q, body) = truth(t);
        let extra = if (25.0..35.0).contains(&t) {
            DVec3::new(25.0, 0.0, 0.0)
        } else {
            DVec3::ZERO
        };
        let inv = q.conjugate();
        out.push(RawSample {
            sensor: None,
            t_s: t,
            gyro_radps: (body + bias).to_array(),
            accel_mps2: (inv * DVec3::new(0.0, 0.0, 9.81)).to_array(),
            mag_ut: (i % 4 == 0).then(|| (inv * (field + extra)).to_array()),
        });
        qs.push(q);
    }
    (out, qs)
}

fn rms_deg(est: &[[f64; 4]], truth: &[DQuat], from: usize) -> f64 {
    let sq: f64 = est[from..]
        .iter()
        .zip(&truth[from..])
        .map(|(e, q)| {
            let d = (quat_from_wxyz(*e).normalize() * q.conjugate()).normalize();
            (2.0 * d.w.abs().min(1.0).acos()).powi(2)
        })
        .sum();
    (sq / (est.len() - from) as f64).sqrt().to_degrees()
}

#[test]
fn offline_tracks_truth_and_beats_causal() {
    let (data, truth) = samples();
    let mut f = Filter::new(Settings::DEFAULT, DT);
    let causal: Vec<[f64; 4]> = data
        .iter()
        .map(|s| {
            f.update(s.gyro_radps, s.accel_mps2, s.mag_ut);
            f.quat_wxyz()
        })
        .collect();
    let off = offline::estimate(&data, DT, &Settings::DEFAULT);
    assert_eq!(off.quat_9d.len(), data.len());
    let from = (10.0 / DT) as usize;
    let (c, o) = (
        rms_deg(&causal, &truth, from),
        rms_deg(&off.quat_9d, &truth, from),
    );
    assert!(o < 1.0, "offline RMS {o}°");
    assert!(o < c, "offline {o}° should beat causal {c}°");
    let disturbed = (30.0 / DT) as usize;
    assert!(off.mag_excluded[disturbed], "disturbance not excluded");
}
