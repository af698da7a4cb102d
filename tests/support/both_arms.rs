//! A synthetic session of a body with both arms (five sensors: torso, upper_arm_right,
//! forearm_right, upper_arm_left, forearm_left) whose poses are known: the input of the
//! both-arms export, ROM and interop tests.
//!
//! The subject holds a T-pose (0–2 s) and an N-pose (3–5 s), then moves both arms, each its
//! own way (the left arm slower and over a smaller range than the right), with the torso
//! leaning and turning a little. Sensors follow the model `q_i = K_i · G_s · M_i` of
//! [`super::subject`] (independent headings, fixed mountings), quantised to Q14 on the wire,
//! 100 Hz on one device clock. Markers at [`MARKERS`].

use glam::{DQuat, DVec3};

use super::subject::{ArmPose, k_of, mirror};

/// Per-sensor rate, Hz.
pub const RATE_HZ: f64 = 100.0;
/// Session time of the T-pose and N-pose the calibration is solved at, s.
pub const TPOSE_S: f64 = 1.0;
/// See [`TPOSE_S`].
pub const NPOSE_S: f64 = 4.0;
/// Markers (session time, label): they cut the session into three intervals.
pub const MARKERS: [(f64, &str); 2] = [(8.0, "lift"), (12.0, "reach")];
/// Right arm L1..L4, m.
pub const RIGHT_M: [f64; 4] = [0.2, 0.18, 0.3, 0.25];
/// Left arm L1..L4, m (a longer upper arm and shoulder girdle than the right).
pub const LEFT_M: [f64; 4] = [0.2, 0.19, 0.32, 0.24];

/// Smooth step from 0 (at `a`) to 1 (at `b`).
fn ramp(t: f64, a: f64, b: f64) -> f64 {
    let x = ((t - a) / (b - a)).clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

fn mix(a: ArmPose, b: ArmPose, s: f64) -> ArmPose {
    let m = |x: f64, y: f64| x + (y - x) * s;
    ArmPose {
        plane: m(a.plane, b.plane),
        elevation: m(a.elevation, b.elevation),
        rotation: m(a.rotation, b.rotation),
        flexion: m(a.flexion, b.flexion),
        forearm: m(a.forearm, b.forearm),
    }
}

/// The arms' movement after the N-pose (`left` moves slower, over a smaller range).
fn moving(t: f64, left: bool) -> ArmPose {
    let u = t - 5.0;
    let (w, elev, flex, plane) = if left {
        (0.9, 35.0, 30.0, 20.0)
    } else {
        (1.6, 60.0, 55.0, 35.0)
    };
    ArmPose {
        plane: plane * (0.7 * w * u).sin().abs(),
        elevation: elev * (1.0 - (w * u).cos()),
        rotation: 15.0 * (0.5 * w * u).sin(),
        flexion: 10.0 + flex * (1.0 - (1.3 * w * u).cos()),
        forearm: 25.0 * (0.8 * w * u).sin(),
    }
}

/// The true arm poses at session time `t`: `(right, left)`, right-arm sense.
pub fn pose_at(t: f64) -> (ArmPose, ArmPose) {
    let arm = |left: bool| {
        if t < 5.0 {
            mix(ArmPose::T, ArmPose::N, ramp(t, 2.2, 2.8))
        } else {
            mix(ArmPose::N, moving(t, left), ramp(t, 5.0, 5.5))
        }
    };
    (arm(false), arm(true))
}

/// The true torso orientation at `t` (still until 5 s, then a little lean and turn).
pub fn torso_at(t: f64) -> DQuat {
    let s = ramp(t, 5.0, 5.5);
    let u = (t - 5.0).max(0.0);
    DQuat::from_rotation_y(s * 0.15 * (0.4 * u).sin()) * DQuat::from_rotation_z(s * 0.1 * u.sin())
}

/// An arm's segment orientations relative to the torso, `[upper_arm, forearm]` (the left arm's
/// mirrored through the sagittal plane).
fn arm_relative(arm: ArmPose, left: bool) -> [DQuat; 2] {
    let g = super::subject::segments(DQuat::IDENTITY, arm, false);
    if left {
        [mirror(g[1]), mirror(g[2])]
    } else {
        [g[1], g[2]]
    }
}

/// The true segment orientations `[torso, right upper arm, right forearm, left upper arm,
/// left forearm]` at `t` (world ← segment).
pub fn segments_at(t: f64) -> [DQuat; 5] {
    let torso = torso_at(t);
    let (r, l) = pose_at(t);
    let [rua, rfa] = arm_relative(r, false);
    let [lua, lfa] = arm_relative(l, true);
    [torso, torso * rua, torso * rfa, torso * lua, torso * lfa]
}

/// The sensor mountings M_i (torso: sensor +z anterior, rolled).
fn mountings() -> [DQuat; 5] {
    let torso = DQuat::from_rotation_x(0.4) * DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
    let m = |x: f64, y: f64, z: f64| DQuat::from_scaled_axis(DVec3::new(x, y, z));
    [
        torso,
        m(0.3, -1.2, 0.5),
        m(-0.8, 0.2, 1.9),
        m(1.1, 0.4, -0.6),
        m(0.2, 2.2, 0.3),
    ]
}

/// Every sensor's own heading, rad (independent: board fusion without a magnetometer).
const HEADINGS_RAD: [f64; 5] = [0.4, -1.1, 2.0, 0.9, -2.6];

/// The sensor quaternions at `t`, ids 0..5.
pub fn sensors_at(t: f64) -> [DQuat; 5] {
    let g = segments_at(t);
    let m = mountings();
    std::array::from_fn(|i| k_of(HEADINGS_RAD[i]) * g[i] * m[i])
}

fn q14(q: DQuat) -> [i16; 4] {
    let q = if q.w < 0.0 { -q } else { q };
    [q.w, q.x, q.y, q.z].map(|c| (c * 16384.0).round() as i16)
}

/// The meta of the session: both arms, the five-sensor map, both arms' lengths, no
/// configuration snapshot (the built-in defaults apply with these body fields).
fn meta(t0: f64) -> armcap::recording::session::SessionMeta {
    use armcap::kinematics::Arms;
    let mut meta = armcap::recording::session::SessionMeta::new(
        "synthetic both arms",
        armcap::protocol::Protocol::Frame,
        t0,
    );
    meta.arms = Some(Arms::Both);
    meta.sensors = Arms::Both
        .segments()
        .into_iter()
        .zip(0u8..)
        .map(|(s, i)| (i, s))
        .collect();
    meta.segment_lengths_m = RIGHT_M;
    meta.segment_lengths_left_m = Some(LEFT_M);
    meta
}

/// Record `seconds` of the subject into `dir` (10 ms port reads, one frame per sensor each,
/// received at its device time: the output grid holds each instant's own samples), with
/// [`MARKERS`]; the session is on disk when this returns.
pub fn record(dir: &std::path::Path, seconds: f64) {
    use armcap::acquisition::ChunkDecoder;
    use armcap::protocol::frame::{RawSampleFrame, encode_sample};
    use armcap::recording::session::SessionEvent;
    use armcap::recording::writer::{DEFAULT_QUEUE_RECORDS, Recorder};
    let t0 = 20.0;
    let rec = Recorder::start_decoding(dir, meta(t0), DEFAULT_QUEUE_RECORDS, ChunkDecoder::frame())
        .expect("start");
    let tx = rec.sender();
    tx.raw(t0, &[]);
    let mut markers = MARKERS.to_vec();
    let mut buf = Vec::new();
    for k in 0..(seconds * RATE_HZ) as u32 {
        let t = f64::from(k) / RATE_HZ;
        buf.clear();
        for (id, q) in (0u8..).zip(sensors_at(t)) {
            let frame = RawSampleFrame {
                sensor_id: id,
                flags: 0,
                sample_seq: k as u16,
                t_us: k * 10_000,
                quat: Some(q14(q)),
                accel: None,
                gyro: None,
                mag: None,
            };
            encode_sample((k * 5 + u32::from(id)) as u16, &frame, &mut buf);
        }
        assert!(tx.raw(t0 + t, &buf));
        markers.retain(|(tm, label)| {
            let due = *tm <= t;
            if due {
                let ev = SessionEvent::Marker {
                    label: (*label).to_string(),
                };
                assert!(tx.event(t0 + tm, ev));
            }
            !due
        });
    }
    let st = rec.stop();
    assert_eq!((st.dropped, st.last_error), (0, None));
}
