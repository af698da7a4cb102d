//! The built-in simulated subject: a virtual right (or left) arm, or both arms, performing the
//! paper's movement sequence, seen by three (five) GY-87-like sensors on one board, emitted as
//! armcap frame-protocol wire bytes.
//!
//! Owns the sensor model (arbitrary mountings, per-sensor heading offsets and DMP-like heading
//! drift, noise, Q14 quantisation, raw gyro/accel/mag), the elbow's joint axes, and optional
//! fault injection. The body has a geometry ([`body`]): each accelerometer reads the specific
//! force of its own sensor's position (linear acceleration minus gravity, in the sensor frame),
//! the trunk turning about a centre low in the spine; optionally the skin moves each arm sensor
//! against its bone and the shoulder centre moves with the scapula ([`tissue`]; both off by
//! default). With both arms ([`arms`]) the left arm follows the script late and smaller, so the
//! two never move alike; the cues ([`cues`]) move each arm as asked. Produces bytes only: the
//! bytes go through the same decoder as a real board's. Must not touch I/O or the UI; time is
//! injected by the caller. Ground truth is available through [`Simulator::truth_at`] and
//! [`Simulator::truth_of`].

pub mod arms;
pub mod boards;
pub mod body;
pub mod cues;
pub mod drift;
pub mod motion;
pub mod rng;
mod sensor;
pub mod source;
pub mod tissue;
pub mod varied;

use glam::{DMat3, DQuat, DVec3};

pub use crate::calibration::Cue;
use crate::kinematics::Side;
use crate::protocol::frame::{self, RawSampleFrame};
use crate::protocol::{DeviceInfo, DeviceStatus, SampleFlags, SensorInfo, SensorStatus};
use arms::SimArm;
use body::Subject;
pub use body::{BodyPose, SimBody};
pub use cues::CUE_BLEND_S;
use cues::{CueLog, tumble};
use drift::HeadingDrift;
pub use motion::{ArmAngles, ElbowAxes};
use rng::Rng;
use sensor::{Placement, SimSensor, default_slot, new_sensor};
pub use source::{SimConnector, SimProbe};
use tissue::Wobble;
pub use tissue::{Scapula, SoftTissue};
use varied::VariedScript;

/// Earth magnetic field used for the raw magnetometer, µT, ENU (|B| ≈ 49 µT, dip ≈ 66°).
pub const EARTH_FIELD_UT: DVec3 = DVec3::new(0.0, 20.0, -45.0);
use crate::kinematics::GRAVITY_MPS2;
/// Interval between HELLO frames, s (as the firmware).
const HELLO_PERIOD_S: f64 = 5.0;
/// Interval between STATUS frames, s.
const STATUS_PERIOD_S: f64 = 1.0;
/// Half-step of the central differences that give the raw gyro (orientation) and accelerometer
/// (position, second difference) from the pose, s.
const DIFFERENCE_STEP_S: f64 = 1e-3;

/// Faults the simulator can inject, as probabilities per emitted frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Faults {
    /// A burst of 1–40 garbage bytes (no 0x00) before the frame.
    pub garbage: f64,
    /// The frame is not sent (a lost frame).
    pub drop: f64,
    /// One byte of the frame is flipped (a CRC error).
    pub corrupt: f64,
    /// The quaternion is sent as all zeros (an invalid sample).
    pub zero_quat: f64,
    /// Crash the simulator (a panic in whatever thread runs it) once simulated time passes this,
    /// s; 0 = never. For testing that a dying worker leaves the terminal restored.
    pub crash_after_s: f64,
}

/// Which movement the simulated subject performs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SimMotion {
    /// The paper's 33 s sequence (calibration poses included), looping.
    #[default]
    Script,
    /// The calibration poses, then seeded random reaches, rests, pure elbow flexion and pure
    /// forearm rotation for an hour, with the torso swaying and turning (long-session tests).
    Varied,
}

/// Simulator settings (the `[simulator]` config table).
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSettings {
    /// Per-sensor output rate, Hz.
    pub rate_hz: f64,
    /// Orientation noise per sample, degrees (standard deviation per axis).
    pub noise_deg: f64,
    /// Also emit raw ACCEL/GYRO/MAG fields (for host fusion).
    pub raw: bool,
    /// Seed for mountings, headings and noise.
    pub seed: u64,
    /// Facing direction of the subject in the earth frame, degrees from magnetic north.
    pub facing_deg: f64,
    /// Mirror the motion onto the left arm (one arm).
    pub left: bool,
    /// Both arms: five boards (torso, right upper arm and forearm, left upper arm and
    /// forearm). Not a `[simulator]` key: set from `[body] arms` / `--arms` (see
    /// `Config::simulator_settings`).
    #[serde(skip)]
    pub both_arms: bool,
    /// Magnetometer distortion, 0 (none) to 1 (strong: ~20 µT hard iron, ~15 % soft iron),
    /// fixed per sensor from the seed: what the `M` magnetometer calibration removes.
    pub mag_distortion: f64,
    /// Movement: `script` (the paper's sequence) or `varied` (long random sessions).
    pub motion: SimMotion,
    /// With `varied` motion: scale of the trunk's sway (±5° lean, ±3° side bend) and turning
    /// (±25°), 1; 0 = a still trunk (the arm's angles against it are unchanged).
    pub varied_trunk_scale: f64,
    /// Heading drift of each sensor's (DMP) earth frame, torso, upper arm, forearm, degrees per
    /// minute, counter-clockwise seen from above; what a 6-axis filter's gyro bias does.
    pub heading_drift_deg_per_min: [f64; 3],
    /// With both arms: the heading drift of the left upper arm's and forearm's sensors,
    /// degrees per minute (the torso's and the right arm's are `heading_drift_deg_per_min`).
    pub heading_drift_left_deg_per_min: [f64; 2],
    /// Random walk added to every sensor's heading: standard deviation of its change over one
    /// minute, degrees per √minute.
    pub heading_walk_deg_per_sqrt_min: f64,
    /// Tilt of the elbow's flexion axis from the upper-arm +Y axis, degrees: [about X (toward the
    /// humerus's long axis: the carrying angle), then about Z]. See [`ElbowAxes::tilted`].
    pub elbow_flexion_axis_tilt_deg: [f64; 2],
    /// Tilt of the pronation axis from the forearm +Z axis, degrees: [about X, about Y].
    pub elbow_pronation_axis_tilt_deg: [f64; 2],
    /// The wire id of the board on the torso, the upper arm and the forearm, in that order
    /// (default 0, 1, 2): a permutation puts the boards on other segments than the
    /// configuration maps them to, as a subject wired up in a hurry would be.
    pub sensor_ids: [u8; 3],
    /// With both arms: the wire id of the board on the left upper arm and forearm (default 3,
    /// 4: the built-in five-sensor map's).
    pub left_sensor_ids: [u8; 2],
    /// Injected faults.
    pub faults: Faults,
    /// Body geometry: segment lengths, where the sensors sit, the trunk's centre of rotation.
    pub body: SimBody,
    /// Soft-tissue artefact of the arm sensors (off by default: a rigid skin).
    pub soft_tissue: SoftTissue,
    /// Scapulohumeral rhythm of the shoulder centre (off by default: fixed in the torso).
    pub scapula: Scapula,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            rate_hz: 100.0,
            noise_deg: 0.2,
            raw: true,
            seed: 7,
            facing_deg: 30.0,
            left: false,
            both_arms: false,
            mag_distortion: 0.0,
            motion: SimMotion::Script,
            varied_trunk_scale: 1.0,
            heading_drift_deg_per_min: [0.0; 3],
            heading_drift_left_deg_per_min: [0.0; 2],
            heading_walk_deg_per_sqrt_min: 0.0,
            elbow_flexion_axis_tilt_deg: [0.0; 2],
            elbow_pronation_axis_tilt_deg: [0.0; 2],
            sensor_ids: [0, 1, 2],
            left_sensor_ids: arms::default_left_ids(),
            faults: Faults::default(),
            body: SimBody::DEFAULT,
            soft_tissue: SoftTissue::NONE,
            scapula: Scapula::default(),
        }
    }
}

/// Ground truth at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Truth {
    /// Clinical angles (right-arm convention; the left arm mirrors them exactly). With tilted
    /// elbow axes, `elbow_deg`/`forearm_deg` are the rotations about those axes, which differ
    /// from the product's `elbow_flexion`/`forearm_rotation` of the same pose; compare
    /// `kinematics::joint_angles` of [`Truth::segments`] instead.
    pub angles: ArmAngles,
    /// Segment orientations torso, upper arm, forearm in the body frame at the T-pose.
    pub segments: [DQuat; 3],
}

/// The simulator: call [`Simulator::advance`] with the elapsed time to get the bytes a board
/// would have sent meanwhile.
#[derive(Clone, Debug)]
pub struct Simulator {
    settings: SimSettings,
    rng: Rng,
    sensors: Vec<SimSensor>,
    t_s: f64,
    link_seq: u16,
    next_hello_s: f64,
    next_status_s: f64,
    boot_us: u32,
    cues: CueLog,
    /// Heading drift of the torso and first arm's sensors, then (two arms) of the left's.
    drift: Vec<HeadingDrift>,
    varied: Option<VariedScript>,
    elbow: ElbowAxes,
    /// The simulated arms, the one or the right first.
    arms: Vec<SimArm>,
}

/// Body frame (X anterior, Y up, Z right) → ENU earth frame of a subject facing north.
fn body_to_enu() -> DQuat {
    DQuat::from_mat3(&DMat3::from_cols(DVec3::Y, DVec3::Z, DVec3::X))
}

/// The elbow axes the settings ask for; exactly [`ElbowAxes::NOMINAL`] when untilted, so the
/// untilted subject is bit-for-bit the original one.
fn elbow_axes(settings: &SimSettings) -> ElbowAxes {
    let (f, p) = (
        settings.elbow_flexion_axis_tilt_deg,
        settings.elbow_pronation_axis_tilt_deg,
    );
    if f == [0.0; 2] && p == [0.0; 2] {
        ElbowAxes::NOMINAL
    } else {
        ElbowAxes::tilted(f, p)
    }
}

/// The sensors of `settings`: torso, upper arm, forearm drawn from `rng` (the one-arm
/// subject's), then with both arms the left upper arm and forearm from a salted stream.
fn new_sensors(settings: &SimSettings, rng: &mut Rng, rate: f64) -> Vec<SimSensor> {
    let count = if settings.both_arms { 5 } else { 3 };
    let ids = settings.sensor_ids;
    let mut sensors: Vec<SimSensor> = (0..3)
        .map(|index| {
            let at = Placement {
                id: ids[index],
                arm: 0,
                segment: index,
                index,
                count,
            };
            new_sensor(settings, rng, at, rate)
        })
        .collect();
    if settings.both_arms {
        let mut left_rng = Rng::new(settings.seed ^ arms::LEFT_SALT);
        for (k, id) in settings.left_sensor_ids.into_iter().enumerate() {
            let at = Placement {
                id,
                arm: 1,
                segment: k + 1,
                index: 3 + k,
                count,
            };
            sensors.push(new_sensor(settings, &mut left_rng, at, rate));
        }
    }
    sensors
}

/// The heading drift of every sensor: the torso's and first arm's as a one-arm subject's,
/// the left arm's (two arms) from a salted stream.
fn new_drift(settings: &SimSettings) -> Vec<HeadingDrift> {
    let walk = settings.heading_walk_deg_per_sqrt_min;
    let mut drift = vec![HeadingDrift::new(
        settings.seed,
        &settings.heading_drift_deg_per_min,
        walk,
    )];
    if settings.both_arms {
        drift.push(HeadingDrift::new(
            settings.seed ^ arms::LEFT_SALT,
            &settings.heading_drift_left_deg_per_min,
            walk,
        ));
    }
    drift
}

/// The simulated arms of `settings` with their subject.
fn new_arms(settings: &SimSettings) -> Vec<SimArm> {
    let tissue = settings.soft_tissue.sanitised();
    let subject = Subject {
        body: settings.body.sanitised(),
        tissue,
        scapula: settings.scapula.sanitised(),
        wobble: Wobble::new(settings.seed, tissue.wobble_hz),
    };
    if settings.both_arms {
        SimArm::both(subject, settings.seed).into()
    } else if settings.left {
        vec![SimArm::only(Side::Left, subject)]
    } else {
        vec![SimArm::only(Side::Right, subject)]
    }
}

impl Simulator {
    /// A simulator at t = 0 with mountings and headings drawn from `settings.seed`.
    pub fn new(settings: SimSettings) -> Self {
        let mut rng = Rng::new(settings.seed);
        let rate = settings.rate_hz.clamp(1.0, 2000.0);
        let sensors = new_sensors(&settings, &mut rng, rate);
        let boot_us = (rng.next_u64() & 0xFFFF_FFFF) as u32;
        let varied = (settings.motion == SimMotion::Varied).then(|| {
            VariedScript::new(settings.seed).with_trunk_scale(settings.varied_trunk_scale)
        });
        Simulator {
            drift: new_drift(&settings),
            elbow: elbow_axes(&settings),
            arms: new_arms(&settings),
            settings: SimSettings {
                rate_hz: rate,
                ..settings
            },
            rng,
            sensors,
            t_s: 0.0,
            link_seq: 0,
            next_hello_s: 0.0,
            next_status_s: 0.0,
            boot_us,
            cues: CueLog::default(),
            varied,
        }
    }

    /// The elbow's joint axes (right-arm sense; the left arm mirrors them).
    pub fn elbow_axes(&self) -> ElbowAxes {
        self.elbow
    }

    /// The sides of the simulated arms, the one or the right first.
    pub fn sides(&self) -> Vec<Side> {
        self.arms.iter().map(|a| a.side).collect()
    }

    /// How many boards the subject wears (3, or 5 with both arms).
    pub fn sensor_count(&self) -> usize {
        self.sensors.len()
    }

    /// The true mounting of sensor `index` (sensor → its segment frame), which calibration
    /// estimates; identity for an index out of range. Indices follow the built-in sensor
    /// map: torso, upper arm, forearm (the right's with both arms), then the left's.
    pub fn true_mounting(&self, index: usize) -> DQuat {
        self.sensors
            .get(index)
            .map_or(DQuat::IDENTITY, |s| s.mounting)
    }

    /// Heading of sensor `index`'s earth frame at `t_s` relative to t = 0, rad (the drift,
    /// counter-clockwise seen from above). Known up to the time simulated so far.
    pub fn heading_drift_rad(&self, index: usize, t_s: f64) -> f64 {
        match index {
            0..3 => self.drift[0].at(index, t_s),
            3..5 if self.drift.len() > 1 => self.drift[1].at(index - 3, t_s),
            _ => 0.0,
        }
    }

    /// Scripted torso orientation and arm angles at script time `tau_s`.
    fn script_pose(&self, tau_s: f64) -> (DQuat, ArmAngles) {
        match &self.varied {
            Some(v) => (v.torso_at(tau_s), v.angles_at(tau_s)),
            None => (motion::torso_at(tau_s), motion::angles_at(tau_s)),
        }
    }

    /// The settings in force.
    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }

    /// Simulated time reached so far, s.
    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// The device clock at t = 0, µs: a sample's `t_us` is this plus its time (wrapping).
    pub fn boot_us(&self) -> u32 {
        self.boot_us
    }

    /// From `now_s` on, follow `cue` (or, with `None`, go back to the script where it was left).
    pub fn cue(&mut self, now_s: f64, cue: Option<Cue>) {
        self.cues.cue(now_s, cue);
    }

    /// Ground truth of every simulated arm at `t_s`, with its side.
    pub fn truths_at(&self, t_s: f64) -> Vec<(Side, ArmAngles)> {
        self.arms
            .iter()
            .map(|arm| (arm.side, self.truth_of_arm(arm, t_s).angles))
            .collect()
    }

    /// Ground truth of the first simulated arm at `t_s` (following any cues given so far).
    pub fn truth_at(&self, t_s: f64) -> Truth {
        self.truth_of_arm(&self.arms[0], t_s)
    }

    /// Ground truth of the arm on `side` at `t_s`, if that arm is simulated.
    pub fn truth_of(&self, side: Side, t_s: f64) -> Option<Truth> {
        let arm = self.arms.iter().find(|a| a.side == side)?;
        Some(self.truth_of_arm(arm, t_s))
    }

    fn truth_of_arm(&self, arm: &SimArm, t_s: f64) -> Truth {
        let script = |tau: f64| self.script_pose(tau);
        let (torso, angles) = arm.angles_at(&self.cues, &script, t_s);
        let segments = arm.segments(torso, &angles, &self.elbow);
        Truth { angles, segments }
    }

    /// The body of the first arm at `t_s` (following any cues given so far): bones, the skin
    /// under each sensor, sensor positions and joint centres, in the simulation's world frame
    /// (the body frame at the T-pose, m). The bones are [`Simulator::truth_at`]'s segments.
    pub fn body_pose_at(&self, t_s: f64) -> BodyPose {
        self.arm_pose(0, t_s)
    }

    /// The body of the arm on `side` at `t_s` (as [`Simulator::body_pose_at`]), if simulated.
    pub fn body_pose_of(&self, side: Side, t_s: f64) -> Option<BodyPose> {
        let i = self.arms.iter().position(|a| a.side == side)?;
        Some(self.arm_pose(i, t_s))
    }

    fn arm_pose(&self, arm: usize, t_s: f64) -> BodyPose {
        let script = |tau: f64| self.script_pose(tau);
        self.arms[arm].pose_at(&self.cues, &script, &self.elbow, t_s)
    }

    /// The simulation's world frame (body frame at the T-pose) → the shared ENU frame.
    fn enu_from_world(&self) -> DQuat {
        DQuat::from_rotation_z(-self.settings.facing_deg.to_radians()) * body_to_enu()
    }

    /// Sensor `index`'s true orientation (sensor → its own earth frame, z up) at `t_s` in
    /// `pose` (its arm's), and the same in the shared ENU frame (what a 9-axis filter would
    /// report).
    fn sensor_orientation(&self, index: usize, t_s: f64, pose: &BodyPose) -> (DQuat, DQuat) {
        let s = &self.sensors[index];
        let g = pose.skins[s.segment];
        let mut enu = self.enu_from_world() * g * s.mounting;
        if let Some(held_s) = self.cues.rotating_for(t_s) {
            // Held in the hand and turned about its own centre.
            enu = (enu * tumble(held_s * (1.0 + 0.2 * index as f64))).normalize();
        }
        let heading = if self.drift.iter().all(HeadingDrift::is_off) {
            s.heading_offset_rad
        } else {
            s.heading_offset_rad + self.heading_drift_rad(index, t_s)
        };
        (DQuat::from_rotation_z(heading) * enu, enu)
    }

    /// Advance simulated time by `dt_s`, appending the wire bytes of everything sent meanwhile.
    pub fn advance(&mut self, dt_s: f64, out: &mut Vec<u8>) {
        let end = self.t_s + dt_s.max(0.0);
        for d in &mut self.drift {
            d.extend_to(end + 1.0);
        }
        let crash = self.settings.faults.crash_after_s;
        if crash > 0.0 && end >= crash {
            panic!("simulated crash at t = {crash} s (simulator.faults.crash_after_s)");
        }
        if self.link_seq == 0 && self.t_s == 0.0 {
            out.push(0); // the firmware's lone delimiter before its first frame
        }
        loop {
            let (idx, t_next) = self
                .sensors
                .iter()
                .enumerate()
                .map(|(i, s)| (i, s.next_t_s))
                .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
            if t_next > end {
                break;
            }
            if self.next_hello_s <= t_next {
                self.emit_hello(out);
                self.next_hello_s += HELLO_PERIOD_S;
            }
            if self.next_status_s <= t_next {
                self.emit_status(t_next, out);
                self.next_status_s += STATUS_PERIOD_S;
            }
            self.emit_sample(idx, t_next, out);
            self.sensors[idx].next_t_s += 1.0 / self.settings.rate_hz;
        }
        self.t_s = end;
    }

    fn next_link_seq(&mut self) -> u16 {
        let s = self.link_seq;
        self.link_seq = self.link_seq.wrapping_add(1);
        s
    }

    fn emit_hello(&mut self, out: &mut Vec<u8>) {
        let five = self.sensors.len() == 5;
        let sensors = self
            .sensors
            .iter()
            .map(|s| SensorInfo {
                id: s.id,
                imu: 1,
                mag: 1,
                rate_hz: self.settings.rate_hz.round() as u16,
                accel_lsb_per_g: frame::Scales::DEFAULT.accel_lsb_per_g as f32,
                gyro_lsb_per_dps: frame::Scales::DEFAULT.gyro_lsb_per_dps as f32,
                mag_lsb_per_gauss: frame::Scales::DEFAULT.mag_lsb_per_gauss as f32,
                lpf_cutoff_hz: 0.0,
                slot: Some(default_slot(s.id, five)),
            })
            .collect();
        let info = DeviceInfo {
            firmware: format!("armcap-sim {}", env!("CARGO_PKG_VERSION")),
            sensors,
        };
        let seq = self.next_link_seq();
        frame::encode_hello(seq, &info, out);
    }

    fn emit_status(&mut self, t_s: f64, out: &mut Vec<u8>) {
        let sensors = self
            .sensors
            .iter()
            .map(|s| SensorStatus {
                id: s.id,
                state: 3,
                err: 0,
                fifo_overflows: 0,
                i2c_errors: 0,
            })
            .collect();
        let st = DeviceStatus {
            sensors,
            uptime_ms: (t_s * 1000.0) as u32,
        };
        let seq = self.next_link_seq();
        frame::encode_status(seq, &st, out);
    }

    fn noisy(&mut self, q: DQuat) -> DQuat {
        let sigma = self.settings.noise_deg.to_radians();
        let n = DVec3::new(self.rng.normal(), self.rng.normal(), self.rng.normal()) * sigma;
        (q * DQuat::from_scaled_axis(n)).normalize()
    }

    /// Raw gyro, accelerometer and magnetometer of sensor `idx` at `t_s` (`pose` is the body
    /// then): the gyro from the orientation's change, the accelerometer the specific force of
    /// the sensor's position (its acceleration minus gravity), both in the sensor frame.
    fn raw_fields(&mut self, idx: usize, t_s: f64, pose: &BodyPose, f: &mut RawSampleFrame) {
        const H: f64 = DIFFERENCE_STEP_S;
        let arm = self.sensors[idx].arm;
        let (before, after) = (self.arm_pose(arm, t_s - H), self.arm_pose(arm, t_s + H));
        let (_, q0) = self.sensor_orientation(idx, t_s - H, &before);
        let (_, q1) = self.sensor_orientation(idx, t_s + H, &after);
        let (_, q) = self.sensor_orientation(idx, t_s, pose);
        let omega = (q0.inverse() * q1).to_scaled_axis() / (2.0 * H);
        let segment = self.sensors[idx].segment;
        let p = [before, *pose, after].map(|b| b.sensors_m[segment]);
        let linear_world = (p[0] - 2.0 * p[1] + p[2]) / (H * H);
        let specific_enu =
            self.enu_from_world() * linear_world + DVec3::new(0.0, 0.0, GRAVITY_MPS2);
        let accel = q.inverse() * specific_enu;
        let s = &self.sensors[idx];
        let mag = s.mag_soft * (q.inverse() * EARTH_FIELD_UT) + s.mag_hard_ut;
        let sc = frame::Scales::DEFAULT;
        let k_a = sc.accel_lsb_per_g / GRAVITY_MPS2;
        let k_g = sc.gyro_lsb_per_dps * 180.0 / std::f64::consts::PI;
        let k_m = sc.mag_lsb_per_gauss / 100.0;
        let mut q3 = |v: DVec3, k: f64, noise: f64| {
            [v.x, v.y, v.z].map(|x| to_i16((x + noise * self.rng.normal()) * k))
        };
        f.gyro = Some(q3(omega, k_g, 0.002));
        f.accel = Some(q3(accel, k_a, 0.02));
        f.mag = Some(q3(mag, k_m, 0.3));
    }

    fn emit_sample(&mut self, idx: usize, t_s: f64, out: &mut Vec<u8>) {
        let pose = self.arm_pose(self.sensors[idx].arm, t_s);
        let (q_true, _) = self.sensor_orientation(idx, t_s, &pose);
        let q = self.noisy(q_true);
        let faults = self.settings.faults;
        let zero = self.rng.chance(faults.zero_quat);
        let s = &mut self.sensors[idx];
        let mut f = RawSampleFrame {
            sensor_id: s.id,
            flags: if t_s < 1.0 { SampleFlags::SETTLING } else { 0 },
            sample_seq: s.seq,
            t_us: self.boot_us.wrapping_add((t_s * 1e6) as u32),
            quat: Some(if zero {
                [0; 4]
            } else {
                [q.w, q.x, q.y, q.z].map(|x| to_i16(x * frame::Q14_ONE))
            }),
            ..RawSampleFrame::default()
        };
        s.seq = s.seq.wrapping_add(1);
        if self.settings.raw {
            self.raw_fields(idx, t_s, &pose, &mut f);
        }
        let seq = self.next_link_seq();
        let mut bytes = Vec::with_capacity(48);
        frame::encode_sample(seq, &f, &mut bytes);
        self.inject(bytes, out);
    }

    fn inject(&mut self, mut bytes: Vec<u8>, out: &mut Vec<u8>) {
        let faults = self.settings.faults;
        if self.rng.chance(faults.drop) {
            return;
        }
        if self.rng.chance(faults.garbage) {
            let n = 1 + (self.rng.next_u64() % 40) as usize;
            out.extend((0..n).map(|_| 1 + (self.rng.next_u64() % 255) as u8));
            out.push(0);
        }
        if self.rng.chance(faults.corrupt) && bytes.len() > 2 {
            let i = (self.rng.next_u64() as usize) % (bytes.len() - 1);
            let flipped = bytes[i] ^ (1 << (self.rng.next_u64() % 8));
            bytes[i] = if flipped == 0 {
                bytes[i] ^ 0x80
            } else {
                flipped
            };
        }
        out.extend_from_slice(&bytes);
    }
}

fn to_i16(x: f64) -> i16 {
    x.round().clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{Decoder, Message};

    #[test]
    fn emits_decodable_frames_at_the_configured_rate() {
        let mut sim = Simulator::new(SimSettings::default());
        let mut bytes = Vec::new();
        sim.advance(2.0, &mut bytes);
        let mut dec = frame::FrameDecoder::new();
        let mut out = Vec::new();
        dec.feed(&bytes, &mut out);
        let samples = out
            .iter()
            .filter(|m| matches!(m, Message::Sample(_)))
            .count();
        assert_eq!(samples, 600, "3 sensors × 100 Hz × 2 s");
        let st = dec.stats();
        assert_eq!(
            (
                st.crc_errors,
                st.framing_errors,
                st.parse_errors,
                st.lost_frames
            ),
            (0, 0, 0, 0)
        );
        assert!(out.iter().any(|m| matches!(m, Message::Hello(_))));
    }

    #[test]
    fn raw_fields_match_the_orientation() {
        let mut sim = Simulator::new(SimSettings {
            noise_deg: 0.0,
            ..SimSettings::default()
        });
        let mut bytes = Vec::new();
        sim.advance(0.5, &mut bytes);
        let mut dec = frame::FrameDecoder::new();
        let mut out = Vec::new();
        dec.feed(&bytes, &mut out);
        let Some(Message::Sample(s)) = out.iter().rev().find(|m| matches!(m, Message::Sample(_)))
        else {
            panic!("no sample")
        };
        let a = s.accel_mps2.expect("accel");
        let norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        assert!((norm - GRAVITY_MPS2).abs() < 0.1, "accel norm {norm}");
    }

    #[test]
    fn the_subject_follows_cues_and_resumes_its_script() {
        let mut sim = Simulator::new(SimSettings::default());
        let before = sim.truth_at(8.0).angles;
        sim.cue(8.0, Some(Cue::TPose));
        assert_eq!(sim.truth_at(8.0).angles, before, "continuous at the cue");
        let held = sim.truth_at(8.0 + CUE_BLEND_S + 0.5);
        assert_eq!(held.angles, ArmAngles::T_POSE);
        assert!(
            held.segments
                .iter()
                .all(|q| q.angle_between(DQuat::IDENTITY) < 1e-6)
        );
        sim.cue(12.0, Some(Cue::NPose));
        let n = sim.truth_at(12.0 + CUE_BLEND_S);
        assert_eq!(n.angles, ArmAngles::N_POSE);
        sim.cue(14.0, None);
        // 6 s were spent on cues: the script resumes where it was left (t = 8 s of script).
        let resumed = sim.truth_at(14.0 + CUE_BLEND_S + 1.0).angles;
        assert_eq!(resumed, motion::angles_at(8.0 + CUE_BLEND_S + 1.0));
        assert_eq!(sim.truth_at(7.0).angles, before_cue_script(7.0));
    }

    #[test]
    fn shuffled_ids_carry_their_segments_and_assignment_cues_move_one_segment() {
        let settings = SimSettings {
            sensor_ids: [2, 0, 1],
            noise_deg: 0.0,
            ..SimSettings::default()
        };
        let mut sim = Simulator::new(settings);
        let mut bytes = Vec::new();
        sim.advance(0.1, &mut bytes);
        let mut dec = frame::FrameDecoder::new();
        let mut out = Vec::new();
        dec.feed(&bytes, &mut out);
        let hello = out.iter().find_map(|m| match m {
            Message::Hello(h) => Some(h.clone()),
            _ => None,
        });
        let ids: Vec<u8> = hello.expect("hello").sensors.iter().map(|s| s.id).collect();
        assert_eq!(ids, [2, 0, 1]);
        // Each cue moves its own segment (relative to its parent) and keeps the others still.
        let moved = |cue: Cue| {
            let mut sim = Simulator::new(SimSettings::default());
            sim.cue(0.0, Some(cue));
            let (a, b) = (sim.truth_at(1.3).segments, sim.truth_at(1.6).segments);
            let rel = |g: &[DQuat; 3]| [g[0], g[0].inverse() * g[1], g[1].inverse() * g[2]];
            let (ra, rb) = (rel(&a), rel(&b));
            std::array::from_fn::<f64, 3, _>(|i| ra[i].angle_between(rb[i]).to_degrees())
        };
        let [t, u, f] = moved(Cue::MoveUpperArm);
        assert!(
            u > 10.0 && t < 1e-9 && f < 1e-9,
            "upper arm cue: {t} {u} {f}"
        );
        let [t, u, f] = moved(Cue::MoveForearm);
        assert!(f > 10.0 && t < 1e-9 && u < 1e-9, "forearm cue: {t} {u} {f}");
        let [t, u, f] = moved(Cue::LeanTorso);
        assert!(t > 5.0 && u < 1e-9 && f < 1e-9, "torso cue: {t} {u} {f}");
    }

    fn before_cue_script(t: f64) -> ArmAngles {
        motion::angles_at(t)
    }

    #[test]
    fn faults_are_injected_and_counted() {
        let faults = Faults {
            corrupt: 0.1,
            drop: 0.1,
            garbage: 0.1,
            ..Faults::default()
        };
        let mut sim = Simulator::new(SimSettings {
            faults,
            ..SimSettings::default()
        });
        let mut bytes = Vec::new();
        sim.advance(3.0, &mut bytes);
        let mut dec = frame::FrameDecoder::new();
        dec.feed(&bytes, &mut Vec::new());
        let st = dec.stats();
        assert!(st.crc_errors + st.framing_errors > 10, "{st:?}");
        assert!(st.lost_frames > 10, "{st:?}");
    }
}
