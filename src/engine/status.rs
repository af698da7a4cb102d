//! The engine's one status: everything an operator can know about the session at one instant,
//! as facts (numbers and enums), made by [`super::Engine::status`].
//!
//! Every reader reads this value and nothing else of the engine: the TUI's view model
//! (`App::refresh`, which turns facts into words), the headless monitor's JSON line (exactly
//! this value serialised, keys in the documented order of `docs/ACQUISITION.md`), and the
//! sinks' slow data (OSC health). Values are kept at full precision; the JSON rounds them when
//! it is written (`serialize_with`), so the screen never shows what the JSON rounded away.
//!
//! Owns the shape of that status and its JSON names. Must not do I/O nor know any front-end.

mod boards;
mod build;

pub use boards::{BoardStatusView, BoardView, DongleView, UdpDropped, UdpView};

use serde::Serialize;
use serde::ser::{SerializeMap, Serializer};

use crate::acquisition::health::SensorState;
use crate::calibration::{CalibrationMethod, HeadingMode, Pose};
use crate::fusion::Mode;
use crate::heading::{HeadingCorrection, ShoulderMeasurement, ShoulderUpdateCounts};
use crate::kinematics::{Arms, BodySegment, Side};
use crate::protocol::Protocol;

/// The session at one instant; see the module docs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Status {
    /// Session time, s.
    #[serde(serialize_with = "round3")]
    pub t: f64,
    /// The source and the decoder's counters.
    pub link: LinkStatus,
    /// Every sensor the engine knows (mapped ones, and unmapped ones that streamed), keyed by
    /// segment name (`sensorN` when unmapped), in id order.
    pub sensors: Keyed<SensorStatus>,
    /// The calibration in force and any running capture.
    pub calibration: CalibrationStatus,
    /// The joint angles, once calibrated and every sensor has reported.
    pub angles: Option<AnglesStatus>,
    /// Per mapped sensor, its orientation source and filter state.
    pub filter: Keyed<FilterStatus>,
    /// The magnetometer-free heading correction.
    pub heading_correction: HeadingStatus,
    /// The built-in simulator's truth; `None` for other sources.
    pub sim_angles: Option<AnglesStatus>,
    /// With both arms tracked, each arm's angles, truth, heading correction and calibration
    /// report, keyed `right`, `left` (the top-level `angles` and `sim_angles` are then `null`
    /// and `heading_correction` holds only the mode); absent for one arm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arms: Option<Keyed<ArmStatus>>,
    /// The running recording.
    pub recording: Option<RecordingStatus>,
    /// Sensor set-up: subject, identify, guided assignment, what is missing.
    pub setup: SetupStatus,
    /// What the operator should look at, as sentences (mapped sensors that never streamed).
    pub warnings: Vec<String>,
}

/// Entries serialised as a JSON object in their order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Keyed<T>(pub Vec<(String, T)>);

impl<T: Serialize> Serialize for Keyed<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

impl<T> Keyed<T> {
    /// The values, in order.
    pub fn values(&self) -> impl Iterator<Item = &T> {
        self.0.iter().map(|(_, v)| v)
    }
}

/// Where the link is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LinkPhase {
    /// Opening the source the first time.
    #[default]
    Connecting,
    /// The source is open.
    Connected,
    /// The source was lost or cannot be opened (retrying).
    Disconnected,
    /// The source ended for good.
    Stopped,
}

impl LinkPhase {
    /// Lowercase name (as in the JSON).
    pub fn name(self) -> &'static str {
        match self {
            LinkPhase::Connecting => "connecting",
            LinkPhase::Connected => "connected",
            LinkPhase::Disconnected => "disconnected",
            LinkPhase::Stopped => "stopped",
        }
    }
}

/// The link object.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LinkStatus {
    /// What the source is: `simulator`, a port path, `replay DIR`.
    pub source: String,
    /// Where the link is.
    pub state: LinkPhase,
    /// Why the link is down, while it is.
    pub reason: Option<String>,
    /// Bytes received.
    pub bytes: u64,
    /// Frames decoded.
    pub frames: u64,
    /// CRC errors.
    pub crc_errors: u64,
    /// Framing errors.
    pub framing_errors: u64,
    /// Parse errors.
    pub parse_errors: u64,
    /// Frames lost (link sequence gaps), not counting those inside a connect backlog.
    pub lost_frames: u64,
    /// Frames missing inside a connect backlog (the device dropped them while nobody read).
    pub backlog_lost_frames: u64,
    /// Bytes no protocol could decode (`--protocol auto` gave up a lock over them).
    pub undecodable_bytes: u64,
    /// Reconnections.
    pub reconnects: u64,
    /// The wire protocol the decoder speaks (`auto` while sniffing); `None` before the first
    /// link report.
    pub protocol: Option<Protocol>,
    /// A replay is paused.
    pub paused: bool,
    /// Every board of a multi-board link (UDP, an ESP-NOW dongle), in the order first heard;
    /// empty for a single device and in a replay.
    pub boards: Vec<BoardView>,
    /// What the UDP socket took in and dropped; `None` without one.
    pub udp: Option<UdpView>,
    /// The ESP-NOW dongle the boards come through; `None` without one.
    pub dongle: Option<DongleView>,
}

/// One sensor's health.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SensorStatus {
    /// Device sensor id.
    pub id: u8,
    /// The segment it is mapped to (the key says it too); `None` when unmapped.
    #[serde(skip)]
    pub segment: Option<BodySegment>,
    /// Samples received.
    pub samples: u64,
    /// Sample rate, Hz: the device clock's when the protocol has timestamps, else the host's
    /// receive rate (one estimate for every reader).
    #[serde(serialize_with = "round2")]
    pub rate_hz: f64,
    /// Samples lost (sequence gaps), counted from the first live sample of a connection.
    pub lost: u64,
    /// Samples that arrived in a connect backlog (buffered before the port was opened).
    pub backlog: u64,
    /// Invalid samples.
    pub invalid: u64,
    /// Age of the latest sample, ms.
    #[serde(serialize_with = "round1_opt")]
    pub age_ms: Option<f64>,
    /// Largest `| ‖q‖ − 1 |` seen.
    #[serde(serialize_with = "round6")]
    pub norm_error_max: f64,
    /// Where the board is wired (armcap firmware's HELLO), e.g. `Wire ch0`.
    pub slot: Option<String>,
    /// The health verdict.
    pub state: SensorState,
    /// Nominal rate from the device's HELLO, Hz (0 if unknown).
    pub nominal_rate_hz: f64,
    /// `| ‖q‖ − 1 |` of the latest quaternion.
    #[serde(serialize_with = "round6_opt")]
    pub norm_error: Option<f64>,
    /// Latest orientation used (sensor → its earth frame), `[w, x, y, z]`, for a mapped sensor.
    #[serde(serialize_with = "round4_quat")]
    pub quat: Option<[f64; 4]>,
}

/// Where the calibration is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CalibrationState {
    /// No calibration in force.
    #[default]
    None,
    /// A guided capture (or the magnetometer capture) is running.
    Running,
    /// A calibration is in force.
    Calibrated,
}

/// The calibration object.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CalibrationStatus {
    /// Where it is.
    pub state: CalibrationState,
    /// The arms calibrated for: `right`, `left` (one arm) or `both`.
    pub side: Arms,
    /// Heading mode in force.
    pub heading: HeadingMode,
    /// The kind of the calibration in force.
    #[serde(serialize_with = "method_label")]
    pub kind: Option<CalibrationMethod>,
    /// Seconds since the calibration in force was made.
    #[serde(serialize_with = "round1_opt")]
    pub age_s: Option<f64>,
    /// Its quality summary.
    pub quality: Option<String>,
    /// Its first warning (a suspected set-up mistake leads).
    pub warning: Option<String>,
    /// What the subject is asked to do, while running.
    pub prompt: Option<String>,
    /// Every warning of the calibration in force (`warning` is the first).
    pub solve_warnings: Vec<String>,
    /// When the calibration in force was made, session time, s.
    #[serde(serialize_with = "round3_opt")]
    pub made_at_s: Option<f64>,
    /// The calibration in force could not see the arm sensors' headings (a T-pose only with
    /// independent headings): a heading reset cannot help, `c` (T+N) can.
    pub headings_unobservable: bool,
    /// The guided capture: running, or its result while recent.
    pub guided: Option<GuidedStatus>,
    /// The magnetometer capture while it runs.
    pub magnetometer: Option<MagStatus>,
}

/// A guided calibration step.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "phase", rename_all = "snake_case")]
pub enum GuidedStatus {
    /// Counting down to a capture.
    Countdown {
        /// The pose asked for.
        pose: Pose,
        /// Seconds left.
        #[serde(serialize_with = "round1")]
        remaining_s: f64,
        /// The countdown's length, s.
        countdown_s: f64,
    },
    /// Capturing a pose.
    Capturing {
        /// The pose held.
        pose: Pose,
        /// 0..1.
        #[serde(serialize_with = "round2")]
        progress: f64,
        /// Why the last window was rejected (a sensor moved), if it was.
        rejection: Option<String>,
    },
    /// The last sequence solved.
    Done {
        /// Its quality summary.
        summary: String,
        /// Its warnings.
        warnings: Vec<String>,
        /// Seconds since it finished.
        #[serde(serialize_with = "round1")]
        since_s: f64,
    },
    /// The last sequence failed.
    Failed {
        /// Why.
        why: String,
        /// Seconds since it failed.
        #[serde(serialize_with = "round1")]
        since_s: f64,
    },
}

/// One arm of a body with both arms.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ArmStatus {
    /// Which arm (the key says it too).
    #[serde(skip)]
    pub side: Side,
    /// Its joint angles, once calibrated and its sensors have reported.
    pub angles: Option<AnglesStatus>,
    /// The built-in simulator's truth of this arm; `None` for other sources.
    pub sim_angles: Option<AnglesStatus>,
    /// Its elbow heading correction and shoulder drift bound.
    pub heading_correction: HeadingStatus,
    /// Its part of the calibration in force.
    pub calibration: Option<ArmCalibrationStatus>,
}

/// One arm's part of the calibration in force.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ArmCalibrationStatus {
    /// Its quality summary.
    pub quality: String,
    /// Its warnings (a suspected set-up mistake first).
    pub warnings: Vec<String>,
    /// Its sensors' headings were never seen (a T-pose only with independent headings).
    pub headings_unobservable: bool,
}

/// The magnetometer capture.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MagStatus {
    /// Seconds since it started.
    #[serde(serialize_with = "round1")]
    pub elapsed_s: f64,
    /// Direction coverage 0..1 per sensor id.
    pub coverage: Vec<(u8, f64)>,
    /// The coverage each sensor needs.
    pub target_coverage: f64,
}

/// The five contract angles at an instant (degrees), and for a measured arm what goes with
/// them.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AnglesStatus {
    /// Time of the values, s.
    #[serde(serialize_with = "round3")]
    pub t: f64,
    /// Shoulder plane of elevation, °.
    #[serde(serialize_with = "round2")]
    pub shoulder_plane: f64,
    /// Shoulder elevation, °.
    #[serde(serialize_with = "round2")]
    pub shoulder_elevation: f64,
    /// Shoulder rotation, °.
    #[serde(serialize_with = "round2")]
    pub shoulder_rotation: f64,
    /// Elbow flexion, °.
    #[serde(serialize_with = "round2")]
    pub elbow_flexion: f64,
    /// Forearm rotation, °.
    #[serde(serialize_with = "round2")]
    pub forearm_rotation: f64,
    /// The plane of elevation is defined (not with the arm near vertical); measured only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plane_valid: Option<bool>,
    /// ISB Y-X'-Y'' shoulder angles; measured only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub isb: Option<IsbStatus>,
    /// Joint positions, m, body frame; measured only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub positions: Option<PositionsStatus>,
    /// Upper arm's long axis to the vertical, ° (no heading needed: drift-free); measured only.
    #[serde(skip_serializing_if = "Option::is_none", serialize_with = "round2_opt")]
    pub humeral_inclination: Option<f64>,
    /// Forearm's long axis to the vertical, ° (drift-free); measured only.
    #[serde(skip_serializing_if = "Option::is_none", serialize_with = "round2_opt")]
    pub forearm_inclination: Option<f64>,
}

impl AnglesStatus {
    /// The five angles in [`crate::kinematics::JointAngles::NAMES`] order.
    pub fn values(&self) -> [f64; 5] {
        [
            self.shoulder_plane,
            self.shoulder_elevation,
            self.shoulder_rotation,
            self.elbow_flexion,
            self.forearm_rotation,
        ]
    }

    /// Angles at `t` from values in [`crate::kinematics::JointAngles::NAMES`] order.
    pub fn from_values(t: f64, v: [f64; 5]) -> AnglesStatus {
        let [a, b, c, d, e] = v;
        AnglesStatus {
            t,
            shoulder_plane: a,
            shoulder_elevation: b,
            shoulder_rotation: c,
            elbow_flexion: d,
            forearm_rotation: e,
            plane_valid: None,
            isb: None,
            positions: None,
            humeral_inclination: None,
            forearm_inclination: None,
        }
    }
}

/// ISB shoulder angles.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct IsbStatus {
    /// Plane of elevation, °.
    #[serde(serialize_with = "round2")]
    pub plane: f64,
    /// Elevation, °.
    #[serde(serialize_with = "round2")]
    pub elevation: f64,
    /// Axial rotation, °.
    #[serde(serialize_with = "round2")]
    pub rotation: f64,
    /// Defined (away from the gimbal lock).
    pub valid: bool,
}

/// Joint positions, m, in the body frame (X anterior, Y up, Z right), sternum at the origin.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PositionsStatus {
    /// Neck base.
    #[serde(serialize_with = "round4_vec")]
    pub neck: [f64; 3],
    /// Shoulder.
    #[serde(serialize_with = "round4_vec")]
    pub shoulder: [f64; 3],
    /// Elbow.
    #[serde(serialize_with = "round4_vec")]
    pub elbow: [f64; 3],
    /// Wrist.
    #[serde(serialize_with = "round4_vec")]
    pub wrist: [f64; 3],
}

/// The state a filter (host) or a board's own DMP is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FilterPhase {
    /// Host filter starting up.
    Initialising,
    /// Host filter converged.
    Converged,
    /// Board: nothing received.
    Absent,
    /// Board: the DMP is settling.
    Settling,
    /// Board: streaming and fine.
    Ok,
    /// Board: the device reports this error code.
    Error(u8),
}

impl std::fmt::Display for FilterPhase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FilterPhase::Initialising => f.write_str("initialising"),
            FilterPhase::Converged => f.write_str("converged"),
            FilterPhase::Absent => f.write_str("absent"),
            FilterPhase::Settling => f.write_str("settling"),
            FilterPhase::Ok => f.write_str("ok"),
            FilterPhase::Error(code) => write!(f, "error 0x{code:02x}"),
        }
    }
}

impl Serialize for FilterPhase {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// What the filter pane shows for one sensor.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FilterStatus {
    /// The segment (the key says it too).
    #[serde(skip)]
    pub segment: BodySegment,
    /// Orientation source.
    pub source: Mode,
    /// Its state.
    pub state: FilterPhase,
    /// At rest (host filters).
    pub rest: Option<bool>,
    /// Gyro bias estimate, °/s (host filters).
    #[serde(serialize_with = "round3_vec_opt")]
    pub bias_dps: Option<[f64; 3]>,
    /// Magnetometer state (9-axis only).
    pub mag: Option<MagFieldStatus>,
    /// Heading drift since the last (heading) calibration, ° (host 9D only).
    #[serde(serialize_with = "round2_opt")]
    pub drift_deg: Option<f64>,
    /// The accelerometer is rejected (linear acceleration), with its error, °.
    #[serde(serialize_with = "round2_opt")]
    pub accel_rejected_deg: Option<f64>,
}

/// Magnetometer flags of a 9-axis filter.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MagFieldStatus {
    /// Field norm, µT.
    #[serde(serialize_with = "round2")]
    pub norm_ut: f64,
    /// Dip angle, °.
    #[serde(serialize_with = "round2")]
    pub dip_deg: f64,
    /// Disturbance detected.
    pub disturbed: bool,
    /// Still acquiring its reference field.
    pub acquiring: bool,
}

/// The heading correction object.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HeadingStatus {
    /// `both`, `elbow`, `shoulder` or `off`.
    pub mode: HeadingCorrection,
    /// The elbow filter, once calibrated (it runs even when off).
    pub elbow: Option<ElbowStatus>,
    /// The shoulder's heading: its filter when on, else the drift bound (independent headings
    /// only).
    pub shoulder: Option<ShoulderStatus>,
}

/// The elbow heading filter.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ElbowStatus {
    /// Applied to the angles (mode `elbow` and the filter has data).
    pub applied: bool,
    /// The forearm's heading offset, °.
    #[serde(serialize_with = "round2")]
    pub offset_deg: f64,
    /// Its standard deviation, °.
    #[serde(serialize_with = "round2")]
    pub sigma_deg: f64,
    /// The two arm sensors' relative drift rate, °/min.
    #[serde(serialize_with = "round2")]
    pub drift_deg_per_min: f64,
    /// The estimate needs motion.
    pub needs_motion: bool,
    /// Seconds since an update could move the estimate.
    #[serde(serialize_with = "round1_opt")]
    pub last_update_age_s: Option<f64>,
    /// The filter has data (whether or not the mode applies it).
    pub active: bool,
}

/// The shoulder's heading: the shoulder filter's estimate when its correction is on, else the
/// drift bound that follows the elbow's measured drift.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ShoulderStatus {
    /// Expected (RMS) torso/upper-arm heading error by now, °: the filter's σ when it runs.
    #[serde(serialize_with = "round1")]
    pub expected_deg: f64,
    /// Time since the shoulder's headings were set, s.
    #[serde(serialize_with = "round1")]
    pub since_reset_s: f64,
    /// A heading reset would fix what the bound says (the filter cannot see the heading, or
    /// without it the bound matters); never for a calibration whose arm headings were never
    /// seen: that needs `c`.
    pub reset_due: bool,
    /// Always false: elevation is measured from vertical, which no heading error moves.
    pub elevation_affected: bool,
    /// How far the torso/upper-arm heading may be off by now, a two-sigma bound (the filter's
    /// 2σ when it runs, else one that follows the elbow's measured drift), °.
    #[serde(serialize_with = "round1")]
    pub bound_deg: f64,
    /// The shoulder filter's correction is applied to the angles.
    pub applied: bool,
    /// The shoulder filter's state (`null` when its correction is off).
    pub state: Option<ShoulderState>,
    /// The upper arm's heading offset δ against the torso, °.
    #[serde(serialize_with = "round2_opt")]
    pub offset_deg: Option<f64>,
    /// Its standard deviation, °.
    #[serde(serialize_with = "round2_opt")]
    pub sigma_deg: Option<f64>,
    /// The torso and upper-arm sensors' relative drift rate, °/min.
    #[serde(serialize_with = "round2_opt")]
    pub drift_deg_per_min: Option<f64>,
    /// Updates per measurement since the calibration.
    pub updates: Option<ShoulderUpdateCounts>,
    /// The measurement that last moved δ (`rigid`, `centre`, `range_of_motion`).
    pub last_measurement: Option<ShoulderMeasurement>,
    /// Seconds since a measurement last moved δ.
    #[serde(serialize_with = "round1_opt")]
    pub last_update_age_s: Option<f64>,
}

/// What the shoulder filter can say.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ShoulderState {
    /// σ within `needs_motion_sigma_deg`: the heading is seen.
    Tracking,
    /// σ above it: lean or turn the trunk with the arm still, or move the arm.
    NeedsMotion,
    /// σ above `cannot_see_sigma_deg`: press `h` (a heading reset).
    CannotSee,
}

impl ShoulderState {
    /// Its word on the filter pane.
    pub fn word(self) -> &'static str {
        match self {
            ShoulderState::Tracking => "tracking",
            ShoulderState::NeedsMotion => "needs motion",
            ShoulderState::CannotSee => "cannot see",
        }
    }
}

/// The recording object.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RecordingStatus {
    /// Session directory.
    pub dir: String,
    /// Records written.
    pub written: u64,
    /// Records dropped.
    pub dropped: u64,
    /// Last write error.
    pub error: Option<String>,
    /// Seconds since the recording started.
    #[serde(serialize_with = "round1")]
    pub elapsed_s: f64,
}

/// The set-up object.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SetupStatus {
    /// The subject profile in use.
    pub subject: Option<String>,
    /// The calibration in force is the one restored from the subject profile.
    pub calibration_restored: bool,
    /// Identify mode: `None` when off.
    pub identify: Option<IdentifyStatus>,
    /// The guided assignment.
    pub assignment: AssignmentStatus,
    /// A set-up mistake the motion check found in the calibration in force, and how long ago.
    pub fault: Option<FaultStatus>,
    /// Mapped sensors that have sent nothing since the source connected.
    pub absent: Vec<AbsentStatus>,
    /// Segments no `[[sensor]]` entry maps (no joint angles until all are).
    pub missing_segments: Vec<BodySegment>,
}

/// Identify mode's answer.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IdentifyStatus {
    /// The named sensor's id; `None` while no board is being moved.
    pub sensor: Option<u8>,
    /// The segment it is mapped to.
    pub segment: Option<BodySegment>,
    /// Its wiring slot.
    pub slot: Option<String>,
    /// Its rate when last moving, °/s.
    #[serde(serialize_with = "round1_opt")]
    pub rate_dps: Option<f64>,
    /// Still moving.
    pub moving: bool,
}

/// Where the guided assignment is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AssignmentState {
    /// Not running.
    #[default]
    Idle,
    /// Asking the subject to move one segment.
    Running,
    /// Learnt a map; waiting for confirmation.
    Proposed,
    /// Could not learn a map.
    Failed,
}

/// The guided assignment's state.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct AssignmentStatus {
    /// Where it is.
    pub state: AssignmentState,
    /// The segment the subject is asked to move, while running.
    pub step: Option<BodySegment>,
    /// The learnt sensor id per segment, once proposed.
    #[serde(serialize_with = "proposal_map")]
    pub proposal: Option<Vec<(BodySegment, u8)>>,
    /// Why it failed, or what the subject is asked to do.
    pub message: Option<String>,
    /// The step's number (0-based) while running.
    pub step_index: Option<usize>,
    /// Measuring (else getting ready), while running.
    pub measuring: bool,
    /// Progress of the step, 0..1, while running.
    #[serde(serialize_with = "round2")]
    pub progress: f64,
    /// Every streaming sensor's angular rate now, (id, °/s), while running.
    pub rates: Vec<(u8, f64)>,
}

/// A suspected set-up mistake.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FaultStatus {
    /// The operator's sentence.
    pub message: String,
    /// Seconds since it was found.
    #[serde(serialize_with = "round1")]
    pub age_s: f64,
}

/// A mapped sensor that never streamed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AbsentStatus {
    /// Its id.
    pub id: u8,
    /// Its segment.
    pub segment: BodySegment,
    /// The warning sentence.
    pub sentence: String,
}

/// Round to `decimals` places for readable JSON (non-finite values stay as they are).
pub fn round(x: f64, decimals: i32) -> f64 {
    let k = 10f64.powi(decimals);
    (x * k).round() / k
}

macro_rules! rounders {
    ($($name:ident, $opt:ident, $d:expr);*) => {$(
        fn $name<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
            s.serialize_f64(round(*x, $d))
        }
        #[allow(dead_code)]
        fn $opt<S: Serializer>(x: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
            match x {
                Some(v) => s.serialize_f64(round(*v, $d)),
                None => s.serialize_none(),
            }
        }
    )*};
}
rounders!(round1, round1_opt, 1; round2, round2_opt, 2; round3, round3_opt, 3; round6, round6_opt, 6);

fn round4_vec<S: Serializer>(v: &[f64; 3], s: S) -> Result<S::Ok, S::Error> {
    v.map(|x| round(x, 4)).serialize(s)
}

fn round3_vec_opt<S: Serializer>(v: &Option<[f64; 3]>, s: S) -> Result<S::Ok, S::Error> {
    v.map(|v| v.map(|x| round(x, 3))).serialize(s)
}

fn round4_quat<S: Serializer>(q: &Option<[f64; 4]>, s: S) -> Result<S::Ok, S::Error> {
    q.map(|q| q.map(|x| round(x, 4))).serialize(s)
}

fn method_label<S: Serializer>(m: &Option<CalibrationMethod>, s: S) -> Result<S::Ok, S::Error> {
    m.map(CalibrationMethod::label).serialize(s)
}

fn proposal_map<S: Serializer>(
    p: &Option<Vec<(BodySegment, u8)>>,
    s: S,
) -> Result<S::Ok, S::Error> {
    match p {
        None => s.serialize_none(),
        Some(p) => {
            let mut m = s.serialize_map(Some(p.len()))?;
            let mut sorted: Vec<(String, u8)> =
                p.iter().map(|(seg, id)| (seg.to_string(), *id)).collect();
            sorted.sort();
            for (seg, id) in &sorted {
                m.serialize_entry(seg, id)?;
            }
            m.end()
        }
    }
}
