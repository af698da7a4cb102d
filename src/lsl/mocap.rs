//! armcap's LSL stream: one `MoCap` stream of 31 `float32` channels, and its `[lsl]` settings.
//!
//! Owns the channel layout (what inlets and XDF files see): the five joint angles (degrees,
//! the CSV's columns) first, then the joint positions (metres, body frame: X anterior, Y up, Z
//! to the subject's right; neck, shoulder, elbow, wrist × x, y, z), then the calibrated segment
//! orientations (torso, upper arm, forearm × w, x, y, z), then the drift-free inclinations of
//! the upper arm and the forearm (degrees from the vertical; added last, so the first 29 stay
//! where they were). Every channel is NaN until a calibration exists. With both arms tracked
//! the stream has the 31 channels once per arm, right first, each label prefixed with its side
//! (`right_elbow_flexion`, `left_wrist_x`, 62 channels). Must not touch sockets (that is [`super::LslOutlet`]).

use super::{ChannelInfo, Scope, StreamInfo};
use crate::kinematics::{ArmState, JointAngles, Side, quat_to_wxyz};

/// Stream type (XDF/LSL content type for motion capture).
pub const STREAM_TYPE: &str = "MoCap";
/// Default stream name.
pub const DEFAULT_NAME: &str = "armcap";
/// Joints whose positions are streamed, in order.
pub const JOINTS: [&str; 4] = ["neck", "shoulder", "elbow", "wrist"];
/// Segments whose orientations are streamed, in order.
pub const SEGMENTS: [&str; 3] = ["torso", "upper_arm", "forearm"];
/// Channels per sample: 5 angles, 4 × 3 positions, 3 × 4 quaternion components, 2
/// inclinations.
pub const CHANNEL_COUNT: usize = 5 + 12 + 12 + 2;
/// The inclination channels (label, segment), last in an arm's block.
const INCLINATIONS: [(&str, &str); 2] = [
    ("humeral_inclination", "upper_arm"),
    ("forearm_inclination", "forearm"),
];

/// The joint each angle column belongs to (XDF `marker`).
const ANGLE_JOINTS: [&str; 5] = ["shoulder", "shoulder", "shoulder", "elbow", "forearm"];

fn channel(label: String, marker: &str, type_: &str, unit: &str) -> ChannelInfo {
    ChannelInfo {
        label,
        marker: marker.into(),
        type_: type_.into(),
        unit: unit.into(),
    }
}

/// The channel descriptions of a body with arms `sides`, in sample order: one arm's 31, or
/// each arm's with its side before every label.
pub fn channels(sides: &[Side]) -> Vec<ChannelInfo> {
    if sides.len() < 2 {
        return arm_channels();
    }
    sides
        .iter()
        .flat_map(|side| {
            arm_channels().into_iter().map(move |mut c| {
                c.label = format!("{side}_{}", c.label);
                c
            })
        })
        .collect()
}

/// One arm's 31 channel descriptions, in sample order.
fn arm_channels() -> Vec<ChannelInfo> {
    let mut out: Vec<ChannelInfo> = JointAngles::NAMES
        .iter()
        .zip(ANGLE_JOINTS)
        .map(|(name, joint)| channel((*name).into(), joint, "JointAngle", "degrees"))
        .collect();
    for joint in JOINTS {
        for (axis, type_) in
            ["x", "y", "z"]
                .into_iter()
                .zip(["PositionX", "PositionY", "PositionZ"])
        {
            out.push(channel(format!("{joint}_{axis}"), joint, type_, "meters"));
        }
    }
    for segment in SEGMENTS {
        let parts = ["w", "x", "y", "z"].into_iter().zip([
            "OrientationA",
            "OrientationB",
            "OrientationC",
            "OrientationD",
        ]);
        for (part, type_) in parts {
            out.push(channel(
                format!("{segment}_q{part}"),
                segment,
                type_,
                "normalized",
            ));
        }
    }
    for (label, segment) in INCLINATIONS {
        out.push(channel(label.into(), segment, "Inclination", "degrees"));
    }
    out
}

/// The stream description: `name`, type `MoCap`, `nominal_srate_hz` (the sensors' rate), a
/// `source_id` stable per device (see [`source_id`]) and the channels.
pub fn stream_info(
    name: &str,
    source_id: &str,
    nominal_srate_hz: f64,
    sides: &[Side],
) -> StreamInfo {
    StreamInfo {
        name: name.into(),
        type_: STREAM_TYPE.into(),
        nominal_srate: nominal_srate_hz,
        source_id: source_id.into(),
        channels: channels(sides),
        manufacturer: "armcap".into(),
    }
}

/// A source id that stays the same for the same device: `armcap:` and where the samples come
/// from (the port path; prefer `/dev/serial/by-id/…`, which carries the USB serial number, or
/// `sim`).
pub fn source_id(source: &str) -> String {
    format!("armcap:{source}")
}

/// One sample of a body: each arm's [`CHANNEL_COUNT`] values in order (`None`: that arm is not
/// calibrated, all NaN).
pub fn body_sample(arms: &[Option<&ArmState>]) -> Vec<f32> {
    arms.iter().flat_map(|a| sample(*a)).collect()
}

/// One arm's values from the pipeline's output (`None` before a calibration: all NaN).
pub fn sample(output: Option<&ArmState>) -> [f32; CHANNEL_COUNT] {
    let mut v = [f32::NAN; CHANNEL_COUNT];
    let Some(o) = output else {
        return v;
    };
    let p = &o.positions;
    let positions = [p.neck, p.shoulder, p.elbow, p.wrist].map(|j| j.to_array());
    let quats = o.segments.as_array().map(quat_to_wxyz);
    let values = o
        .angles
        .values()
        .into_iter()
        .chain(positions.into_iter().flatten())
        .chain(quats.into_iter().flatten())
        .chain([
            o.angles.humeral_inclination_deg,
            o.angles.forearm_inclination_deg,
        ]);
    for (slot, x) in v.iter_mut().zip(values) {
        *slot = x as f32;
    }
    v
}

/// The `[lsl]` config table: whether and how the stream is served.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LslConfig {
    /// Serve the stream whenever a live or replayed session runs (as `--lsl` does).
    pub enabled: bool,
    /// Stream name inlets resolve by.
    pub name: String,
    /// Source id; empty = [`source_id`] of the port (stable per device).
    pub source_id: String,
    /// `site` (the lab network, LSL's default) or `machine` (this computer only).
    pub scope: Scope,
}

impl Default for LslConfig {
    fn default() -> Self {
        LslConfig {
            enabled: false,
            name: DEFAULT_NAME.into(),
            source_id: String::new(),
            scope: Scope::Site,
        }
    }
}

#[cfg(test)]
mod tests {
    use glam::{DQuat, DVec3};

    use super::*;
    use crate::kinematics::{BodyModel, SegmentOrientations, forward, joint_angles};

    #[test]
    fn layout_is_angles_positions_quaternions() {
        let ch = channels(&[Side::Left]);
        assert_eq!(ch.len(), CHANNEL_COUNT);
        let labels: Vec<&str> = ch.iter().map(|c| c.label.as_str()).collect();
        assert_eq!(&labels[..5], &JointAngles::NAMES);
        assert_eq!(&labels[5..8], &["neck_x", "neck_y", "neck_z"]);
        assert_eq!(labels[16], "wrist_z");
        assert_eq!(
            &labels[17..21],
            &["torso_qw", "torso_qx", "torso_qy", "torso_qz"]
        );
        assert_eq!(labels[28], "forearm_qz");
        assert_eq!(
            &labels[29..],
            &["humeral_inclination", "forearm_inclination"]
        );
        assert_eq!(
            (ch[29].unit.as_str(), ch[29].marker.as_str()),
            ("degrees", "upper_arm")
        );
        assert_eq!(
            (ch[3].unit.as_str(), ch[3].marker.as_str()),
            ("degrees", "elbow")
        );
        assert_eq!(
            (ch[9].type_.as_str(), ch[9].unit.as_str()),
            ("PositionY", "meters")
        );
        assert_eq!(ch[20].type_, "OrientationD");
        let both = channels(&[Side::Right, Side::Left]);
        assert_eq!(both.len(), 2 * CHANNEL_COUNT);
        assert_eq!(both[3].label, "right_elbow_flexion");
        assert_eq!(both[CHANNEL_COUNT + 3].label, "left_elbow_flexion");
        assert_eq!(
            both[2 * CHANNEL_COUNT - 1].label,
            "left_forearm_inclination"
        );
        assert_eq!(both[CHANNEL_COUNT + 3].marker, "elbow");
    }

    #[test]
    fn values_follow_the_layout_and_are_nan_before_calibration() {
        assert!(sample(None).iter().all(|v| v.is_nan()));
        let model = BodyModel::default();
        let ua = DQuat::from_rotation_y(0.5);
        let g = SegmentOrientations {
            torso: DQuat::IDENTITY,
            upper_arm: ua,
            forearm: ua * DQuat::from_rotation_y(1.0),
        };
        let out = ArmState {
            side: Side::Right,
            segments: g,
            positions: forward(&model, &g),
            angles: joint_angles(&model, &g),
        };
        let v = sample(Some(&out));
        assert!(
            (f64::from(v[3]) - 1.0_f64.to_degrees()).abs() < 1e-4,
            "elbow"
        );
        let wrist = DVec3::new(f64::from(v[14]), f64::from(v[15]), f64::from(v[16]));
        assert!((wrist - out.positions.wrist).length() < 1e-6);
        assert_eq!(v[21], ua.w as f32);
        assert_eq!(v[23], ua.y as f32);
        let inclination = [
            out.angles.humeral_inclination_deg,
            out.angles.forearm_inclination_deg,
        ];
        assert_eq!(v[29..], inclination.map(|d| d as f32));
        let both = body_sample(&[None, Some(&out)]);
        assert_eq!(both.len(), 2 * CHANNEL_COUNT);
        assert!(both[..CHANNEL_COUNT].iter().all(|v| v.is_nan()));
        assert_eq!(both[CHANNEL_COUNT..], v);
    }
}
