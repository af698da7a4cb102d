//! Test support for the heading studies (`tests/heading_study.rs`, `tests/shoulder_study.rs`):
//! simulated 6-axis sessions drawn from a seed (per-sensor heading drift plus a random walk,
//! elbow axes tilted from the segment axes, random mountings, 0.2° orientation noise, Q14 wire
//! quantisation, varied arm motion with rests, optionally the skin's artefact and the scapula's
//! motion), decoded from the simulator's wire bytes and calibrated with T+N poses
//! (`capture_pose`, `solve_tpose_npose`, independent headings).
#![allow(dead_code)]

use armcap::calibration::{
    ArmCalibration, HeadingMode, Pose, Settings as CalSettings, capture_pose, solve_tpose_npose,
};
use armcap::heading::{
    Correction, ElbowHeadingTrack, ElbowInput, OfflineMode, Settings, ShoulderHeadingTrack,
    ShoulderInput, ShoulderSettings, apply_heading_corrections, segment_rate,
};
use armcap::kinematics::{BodyModel, SegmentOrientations, Side, joint_angles, quat_from_wxyz};
use armcap::protocol::{Decoder, Message, frame::FrameDecoder};
use armcap::sim::{Scapula, SimMotion, SimSettings, Simulator, SoftTissue, rng::Rng};
use glam::{DQuat, DVec3};

/// Sample rate of the simulated sensors, Hz.
pub const RATE_HZ: f64 = 100.0;
/// T-pose and N-pose capture centres (the varied script holds them 0–2 s and 3–5 s), s.
pub const T_POSE_S: f64 = 1.0;
pub const N_POSE_S: f64 = 4.0;
/// End of the calibration poses: the first frame any heading filter sees, s.
pub const FREE_FROM_S: f64 = 5.0;

/// One session's unknowns, drawn from a seed.
#[derive(Clone, Copy, Debug)]
pub struct Spec {
    pub seed: u64,
    pub minutes: f64,
    pub left: bool,
    pub drift_deg_per_min: [f64; 3],
    pub walk_deg_per_sqrt_min: f64,
    pub flexion_tilt_deg: [f64; 2],
    pub pronation_tilt_deg: [f64; 2],
    pub tissue: SoftTissue,
    pub scapula: Scapula,
    /// Scale of the varied script's trunk sway and turning (1 = as designed, 0 = still).
    pub trunk_scale: f64,
}

impl Spec {
    /// Drift 1–10 °/min per sensor (random sign), 1 °/√min walk, both elbow axes tilted
    /// 3–8° in a random direction; a rigid skin and a fixed shoulder centre.
    pub fn random(seed: u64, minutes: f64, left: bool) -> Spec {
        let mut rng = Rng::new(seed.wrapping_mul(7919) ^ 0xA5A5);
        let mut drift = || {
            let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            sign * (1.0 + 9.0 * rng.uniform())
        };
        let drift_deg_per_min = [drift(), drift(), drift()];
        let mut tilt = || {
            let (m, phi) = (
                3.0 + 5.0 * rng.uniform(),
                std::f64::consts::TAU * rng.uniform(),
            );
            [m * phi.cos(), m * phi.sin()]
        };
        Spec {
            seed,
            minutes,
            left,
            drift_deg_per_min,
            walk_deg_per_sqrt_min: 1.0,
            flexion_tilt_deg: tilt(),
            pronation_tilt_deg: tilt(),
            tissue: SoftTissue::NONE,
            scapula: Scapula::default(),
            trunk_scale: 1.0,
        }
    }

    /// The same session with a skin artefact drawn from the seed around
    /// [`SoftTissue::TYPICAL`] (upper-arm axial lag 10–22 %, forearm 3–8 %, bulge 3–7°,
    /// wobble 0.3–0.5°) and the scapula's [`Scapula::TYPICAL`] rhythm.
    pub fn with_soft_tissue(self) -> Spec {
        let mut rng = Rng::new(self.seed.wrapping_mul(104_729) ^ 0x57A);
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
        Spec {
            tissue: SoftTissue {
                upper_arm_axial_lag: u(0.10, 0.22),
                forearm_axial_lag: u(0.03, 0.08),
                bulge_tilt_deg: u(3.0, 7.0),
                wobble_deg: u(0.3, 0.5),
                ..SoftTissue::TYPICAL
            },
            scapula: Scapula::TYPICAL,
            ..self
        }
    }

    /// The same session with the scapula's rhythm but a rigid skin.
    pub fn with_scapula_only(self) -> Spec {
        Spec {
            tissue: SoftTissue::NONE,
            scapula: Scapula::TYPICAL,
            ..self
        }
    }

    pub fn sim_settings(&self) -> SimSettings {
        SimSettings {
            rate_hz: RATE_HZ,
            noise_deg: 0.2,
            raw: true,
            seed: self.seed,
            left: self.left,
            motion: SimMotion::Varied,
            heading_drift_deg_per_min: self.drift_deg_per_min,
            heading_walk_deg_per_sqrt_min: self.walk_deg_per_sqrt_min,
            elbow_flexion_axis_tilt_deg: self.flexion_tilt_deg,
            elbow_pronation_axis_tilt_deg: self.pronation_tilt_deg,
            soft_tissue: self.tissue,
            scapula: self.scapula,
            varied_trunk_scale: self.trunk_scale,
            ..SimSettings::default()
        }
    }
}

/// One decoded session: per frame (one sample of each sensor) the wire quaternions, gyros and
/// accelerometers, the true (bone) segment orientations at each sensor's sample time, and the
/// true sensor drifts.
pub struct Session {
    pub spec: Spec,
    pub t_s: Vec<f64>,
    pub raw: Vec<[DQuat; 3]>,
    pub gyro: Vec<[[f64; 3]; 3]>,
    pub accel: Vec<[[f64; 3]; 3]>,
    pub truth: Vec<[DQuat; 3]>,
    pub drift_rad: Vec<[f64; 3]>,
    /// Each sensor's drift at the T-pose capture, which the calibration's headings hold, rad.
    pub drift_at_calibration_rad: [f64; 3],
    pub axes: [DVec3; 2],
    pub calibration: ArmCalibration,
}

/// The latest decoded sample of one sensor: quaternion, gyro, accelerometer.
type Latest = Option<([f64; 4], [f64; 3], [f64; 3])>;

pub fn simulate(spec: Spec) -> Session {
    let mut sim = Simulator::new(spec.sim_settings());
    let mut dec = FrameDecoder::new();
    let (mut bytes, mut msgs) = (Vec::new(), Vec::new());
    let mut latest: [Latest; 3] = [None; 3];
    let frames = (spec.minutes * 60.0 * RATE_HZ) as usize;
    let (mut t_s, mut raw, mut gyro, mut accel) = (
        Vec::with_capacity(frames),
        Vec::with_capacity(frames),
        Vec::with_capacity(frames),
        Vec::with_capacity(frames),
    );
    let (mut truth, mut drift_rad) = (Vec::with_capacity(frames), Vec::with_capacity(frames));
    for k in 0..frames {
        bytes.clear();
        sim.advance(1.0 / RATE_HZ, &mut bytes);
        dec.feed(&bytes, &mut msgs);
        for m in msgs.drain(..) {
            if let Message::Sample(x) = m {
                let channels = x.quat_wxyz.zip(x.gyro_radps).zip(x.accel_mps2);
                latest[usize::from(x.sensor_id)] = channels.map(|((q, w), a)| (q, w, a));
            }
        }
        let Some(frame) = latest.iter().copied().collect::<Option<Vec<_>>>() else {
            continue;
        };
        // Sensor i samples at k/rate + i/(3·rate): the truth is taken at each one's own time.
        let t_i = |i: usize| k as f64 / RATE_HZ + i as f64 / (3.0 * RATE_HZ);
        t_s.push(t_i(2));
        raw.push(std::array::from_fn(|i| {
            quat_from_wxyz(frame[i].0).normalize()
        }));
        gyro.push(std::array::from_fn(|i| frame[i].1));
        accel.push(std::array::from_fn(|i| frame[i].2));
        truth.push(std::array::from_fn(|i| sim.truth_at(t_i(i)).segments[i]));
        drift_rad.push(std::array::from_fn(|i| sim.heading_drift_rad(i, t_i(i))));
    }
    let axes = sim.elbow_axes();
    let mirror = |v: DVec3| {
        if spec.left {
            DVec3::new(v.x, v.y, -v.z)
        } else {
            v
        }
    };
    let calibration = calibrate(spec.left, &t_s, &raw);
    Session {
        spec,
        drift_at_calibration_rad: std::array::from_fn(|i| sim.heading_drift_rad(i, T_POSE_S)),
        t_s,
        raw,
        gyro,
        accel,
        truth,
        drift_rad,
        axes: [mirror(axes.flexion), mirror(axes.pronation)],
        calibration,
    }
}

/// T-pose and N-pose captured over ±0.25 s, independent headings (6-axis sensors).
fn calibrate(left: bool, t_s: &[f64], raw: &[[DQuat; 3]]) -> ArmCalibration {
    let window = |centre: f64| -> [Vec<DQuat>; 3] {
        std::array::from_fn(|i| {
            t_s.iter()
                .zip(raw)
                .filter(|(t, _)| (**t - centre).abs() <= 0.25)
                .map(|(_, q)| q[i])
                .collect()
        })
    };
    let (t, n) = (window(T_POSE_S), window(N_POSE_S));
    let t = capture_pose(Pose::TPose, [&t[0], &t[1], &t[2]], 5.0).expect("T capture");
    let n = capture_pose(Pose::NPose, [&n[0], &n[1], &n[2]], 5.0).expect("N capture");
    let settings = CalSettings {
        heading_mode: HeadingMode::Independent,
        ..CalSettings::DEFAULT
    };
    let side = if left { Side::Left } else { Side::Right };
    solve_tpose_npose(&t, &n, side, &settings).expect("solve")
}

impl Session {
    pub fn model(&self) -> BodyModel {
        BodyModel {
            side: if self.spec.left {
                Side::Left
            } else {
                Side::Right
            },
            ..BodyModel::default()
        }
    }

    /// Calibrated segment orientations of frame `k`.
    pub fn segments(&self, k: usize) -> SegmentOrientations {
        self.calibration.apply(&self.raw[k])
    }

    /// Calibrated segment orientations of frame `k` with every sensor's true heading drift since
    /// the calibration removed: what drift-free sensors with the same noise and skin would give.
    pub fn true_heading_segments(&self, k: usize) -> SegmentOrientations {
        let g = self.segments(k).as_array();
        SegmentOrientations::from_array(std::array::from_fn(|i| {
            let drift = self.drift_rad[k][i] - self.drift_at_calibration_rad[i];
            DQuat::from_rotation_y(-drift) * g[i]
        }))
    }

    /// The true (bone) segments of frame `k`.
    pub fn true_segments(&self, k: usize) -> SegmentOrientations {
        SegmentOrientations::from_array(self.truth[k])
    }

    /// The elbow filter's input for frame `k`, with or without the gyros.
    pub fn elbow_input(&self, k: usize, gyro: bool) -> ElbowInput {
        let g = self.segments(k);
        let m = self.calibration.mounting;
        ElbowInput {
            upper_arm: g.upper_arm,
            forearm: g.forearm,
            rates_segment_radps: gyro.then(|| {
                [
                    segment_rate(m[1], self.gyro[k][1]),
                    segment_rate(m[2], self.gyro[k][2]),
                ]
            }),
        }
    }

    /// The shoulder filter's input for frame `k`, with or without gyros and accelerometers.
    pub fn shoulder_input(&self, k: usize, raw: bool) -> ShoulderInput {
        let g = self.segments(k);
        let m = self.calibration.mounting;
        let seg = |i: usize, v: [f64; 3]| segment_rate(m[i], v);
        ShoulderInput {
            torso: g.torso,
            upper_arm: g.upper_arm,
            rates_segment_radps: raw.then(|| [seg(0, self.gyro[k][0]), seg(1, self.gyro[k][1])]),
            accel_segment_mps2: raw.then(|| [seg(0, self.accel[k][0]), seg(1, self.accel[k][1])]),
        }
    }

    /// First frame after the calibration poses.
    pub fn first_free_frame(&self) -> usize {
        self.t_s.partition_point(|t| *t < FREE_FROM_S)
    }
}

/// An angle difference wrapped into [−180, 180), degrees.
pub fn wrap_deg(a: f64) -> f64 {
    (a + 540.0).rem_euclid(360.0) - 180.0
}

/// The shoulder filter over the session from the first free frame, with or without the raw
/// channels.
pub fn shoulder_corrections(s: &Session, raw: bool, mode: OfflineMode) -> Vec<Correction> {
    let mut track = ShoulderHeadingTrack::new(ShoulderSettings::DEFAULT, s.model());
    for k in s.first_free_frame()..s.t_s.len() {
        track.push(s.t_s[k], s.shoulder_input(k, raw));
    }
    track.corrections(mode)
}

/// The humerus's axial rotation of every frame from the first free one, read with the
/// shoulder's corrections `shoulder`: what the elbow filter is told, rad.
pub fn humeral_rotations(s: &Session, shoulder: &[Correction]) -> Vec<f64> {
    let (model, from) = (s.model(), s.first_free_frame());
    (from..s.t_s.len())
        .map(|k| {
            let g =
                apply_heading_corrections(&s.segments(k), &shoulder[k - from], &Correction::NONE);
            joint_angles(&model, &g).shoulder_rotation_deg.to_radians()
        })
        .collect()
}

/// The elbow filter over the session from the first free frame, with or without the gyros,
/// told the humerus's axial rotation of each frame when `rotations` are given.
pub fn elbow_corrections(
    s: &Session,
    gyro: bool,
    mode: OfflineMode,
    rotations: Option<&[f64]>,
) -> Vec<Correction> {
    let mut track = ElbowHeadingTrack::new(Settings::DEFAULT);
    let from = s.first_free_frame();
    for k in from..s.t_s.len() {
        let rotation = rotations.map(|r| r[k - from]);
        track.push_with_humeral_rotation(s.t_s[k], s.elbow_input(k, gyro), rotation);
    }
    track.corrections(mode)
}
