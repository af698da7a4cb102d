//! The simulator's raw channels are consistent with its body's geometry: through the wire and
//! the decoder, each accelerometer reads the specific force of its own sensor's position (linear
//! acceleration minus gravity, sensor frame), and gyro plus accelerometer carried along the
//! rigid bone give the glenohumeral centre's; the skin artefact and the scapula do what their
//! settings say; the default subject is unchanged (rigid skin, fixed shoulder centre).
//!
//! The truth side is computed here from [`Simulator::body_pose_at`] by finite differences of
//! positions (a different step from the simulator's own), not from the wire.

use armcap::kinematics::rotation_angle;
use armcap::protocol::{Decoder, Message, frame::FrameDecoder};
use armcap::sim::{Scapula, SimMotion, SimSettings, Simulator, SoftTissue};
use glam::{DQuat, DVec3};

/// Sample rate of the simulated sensors, Hz.
const RATE_HZ: f64 = 100.0;
/// Gravity, m/s².
const G: f64 = 9.80665;
/// Step of this test's own second differences of positions, s.
const STEP_S: f64 = 4e-3;

/// One sensor's decoded raw sample.
#[derive(Clone, Copy, Debug)]
struct Raw {
    t_s: f64,
    accel: DVec3,
    gyro: DVec3,
}

/// Run `settings` for `seconds`; every sensor's raw samples with their times.
fn record(settings: SimSettings, seconds: f64) -> (Simulator, [Vec<Raw>; 3]) {
    let mut sim = Simulator::new(settings);
    let (mut dec, mut bytes, mut msgs) = (FrameDecoder::new(), Vec::new(), Vec::new());
    sim.advance(seconds, &mut bytes);
    dec.feed(&bytes, &mut msgs);
    let mut out: [Vec<Raw>; 3] = Default::default();
    for m in msgs {
        if let Message::Sample(s) = m {
            let i = usize::from(s.sensor_id);
            let n = out[i].len() as f64;
            let (Some(a), Some(w)) = (s.accel_mps2, s.gyro_radps) else {
                continue;
            };
            out[i].push(Raw {
                t_s: n / RATE_HZ + i as f64 / (3.0 * RATE_HZ),
                accel: DVec3::from_array(a),
                gyro: DVec3::from_array(w),
            });
        }
    }
    (sim, out)
}

fn varied(seed: u64) -> SimSettings {
    SimSettings {
        rate_hz: RATE_HZ,
        noise_deg: 0.0,
        seed,
        motion: SimMotion::Varied,
        ..SimSettings::default()
    }
}

/// Specific force of a point of the body at `t`, world frame, from its positions.
fn specific_force(
    sim: &Simulator,
    t: f64,
    point: impl Fn(&armcap::sim::BodyPose) -> DVec3,
) -> DVec3 {
    let p = [-STEP_S, 0.0, STEP_S].map(|d| point(&sim.body_pose_at(t + d)));
    (p[0] - 2.0 * p[1] + p[2]) / (STEP_S * STEP_S) + DVec3::Y * G
}

/// Sensor `i`'s orientation sensor → world at `t` (its skin times its mounting).
fn world_from_sensor(sim: &Simulator, i: usize, t: f64) -> DQuat {
    sim.body_pose_at(t).skins[i] * sim.true_mounting(i)
}

/// Per-component RMS of `errors`.
fn rms(errors: &[DVec3]) -> f64 {
    (errors.iter().map(|e| e.length_squared()).sum::<f64>() / (3.0 * errors.len() as f64)).sqrt()
}

#[test]
fn each_accelerometer_reads_its_own_positions_specific_force() {
    for tissue in [SoftTissue::NONE, SoftTissue::TYPICAL] {
        let settings = SimSettings {
            soft_tissue: tissue,
            scapula: Scapula::TYPICAL,
            ..varied(3)
        };
        let (sim, raw) = record(settings, 60.0);
        for (i, samples) in raw.iter().enumerate() {
            let (mut errors, mut linear, mut largest) = (Vec::new(), Vec::new(), 0.0f64);
            for r in samples.iter().filter(|r| r.t_s > 6.0) {
                let truth = specific_force(&sim, r.t_s, |p| p.sensors_m[i]);
                errors.push(world_from_sensor(&sim, i, r.t_s) * r.accel - truth);
                linear.push(truth - DVec3::Y * G);
                largest = largest.max(r.accel.length());
            }
            let (e, a) = (rms(&errors), rms(&linear));
            eprintln!(
                "sensor {i}, {tissue:?}: error {e:.4} m/s², linear {a:.3} m/s², max |f| {largest:.2}"
            );
            // The wire's noise is 0.02 m/s² per axis.
            assert!(e < 0.03, "sensor {i}: {e} m/s²");
            // The trunk only sways slowly (millimetres per second squared at the sternum).
            let moving = if i == 0 { 0.001 } else { 0.1 };
            assert!(a > moving, "sensor {i}: the motion must show, {a} m/s²");
            assert!(largest < 2.0 * G, "within the ±2 g range: {largest}");
        }
    }
}

#[test]
fn both_sensors_agree_on_the_shoulder_centre_through_the_rigid_bones() {
    let (sim, raw) = record(varied(5), 60.0);
    for i in [0, 1] {
        let samples = &raw[i];
        let (mut errors, mut own) = (Vec::new(), Vec::new());
        for n in 1..samples.len() - 1 {
            let r = samples[n];
            if r.t_s < 6.0 {
                continue;
            }
            let q = world_from_sensor(&sim, i, r.t_s);
            let pose = sim.body_pose_at(r.t_s);
            let lever = q.conjugate() * (pose.glenohumeral_m - pose.sensors_m[i]);
            let alpha = (samples[n + 1].gyro - samples[n - 1].gyro) * (RATE_HZ / 2.0);
            let w = r.gyro;
            let at_centre = r.accel + alpha.cross(lever) + w.cross(w.cross(lever));
            let truth = specific_force(&sim, r.t_s, |p| p.glenohumeral_m);
            errors.push(q * at_centre - truth);
            own.push(q * r.accel - truth);
        }
        let (e, o) = (rms(&errors), rms(&own));
        eprintln!("sensor {i}: centre from the sensor {e:.4} m/s² (the sensor's own: {o:.3})");
        assert!(e < 0.1, "sensor {i}: {e} m/s²");
        if i == 1 {
            assert!(o > 0.1, "the lever terms matter: {o}");
        }
    }
}

#[test]
fn the_skin_and_the_scapula_move_as_configured_and_the_default_is_rigid() {
    let plain = Simulator::new(varied(7));
    let studied = Simulator::new(SimSettings {
        soft_tissue: SoftTissue::TYPICAL,
        scapula: Scapula::TYPICAL,
        ..varied(7)
    });
    let (mut skin_deg, mut shift_m, mut n) = (0.0f64, 0.0f64, 0usize);
    let mut mean_skin = 0.0;
    for k in 0..6000 {
        let t = 6.0 + k as f64 * 0.01;
        let p = plain.body_pose_at(t);
        assert_eq!(
            p.skins,
            plain.truth_at(t).segments,
            "default: the sensors ride their bones"
        );
        assert_eq!(p.bones, plain.truth_at(t).segments);
        let s = studied.body_pose_at(t);
        assert_eq!(
            s.bones,
            studied.truth_at(t).segments,
            "the truth stays the bones"
        );
        let a = rotation_angle(s.skins[1], s.bones[1]).to_degrees();
        skin_deg = skin_deg.max(a);
        mean_skin += a;
        n += 1;
        // The shoulder centre against the sternum sensor, in the torso frame.
        let rel = |b: &armcap::sim::BodyPose| {
            b.bones[0].conjugate() * (b.glenohumeral_m - b.sensors_m[0])
        };
        shift_m = shift_m.max((rel(&s) - rel(&p)).length());
    }
    mean_skin /= n as f64;
    eprintln!(
        "upper-arm skin: mean {mean_skin:.2}°, max {skin_deg:.2}°; GH shift max {shift_m:.3} m"
    );
    assert!(
        mean_skin > 1.0 && skin_deg > 5.0 && skin_deg < 20.0,
        "{mean_skin} {skin_deg}"
    );
    assert!(shift_m > 0.02 && shift_m < 0.04, "{shift_m}");
}
