//! `meta.json`: what a session says about itself (source, protocol, device, body, the
//! configuration it was recorded with), and the UTC time format it uses.
//!
//! Owns the metadata schema (serde names are the file's). Must not read or write files.

use std::collections::BTreeMap;

use super::FORMAT_VERSION;
use crate::calibration::HeadingMode;
use crate::kinematics::{Arms, BodySegment, Side};
use crate::protocol::{DeviceInfo, Protocol};

/// What `meta.json` holds: enough to interpret and replay the session on its own.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SessionMeta {
    /// Session layout version ([`FORMAT_VERSION`]).
    pub format_version: u32,
    /// armcap version that recorded it.
    pub armcap_version: String,
    /// Start of the recording, UTC, RFC 3339 (`2026-12-13T01:02:03.456Z`).
    pub start_utc: String,
    /// Start of the recording, seconds since the Unix epoch.
    pub start_unix_s: f64,
    /// Host time at the start, seconds; every `t` in the files is host time minus this.
    pub start_host_time_s: f64,
    /// Where the bytes came from (`sim`, a port path, a replayed session).
    pub source: String,
    /// Wire protocol (`frame`, `teapot`, `text`): the one the decoder locked onto, or `auto`
    /// if it never locked or locked onto different ones in the recording.
    pub protocol: Protocol,
    /// The device's HELLO: the one received before the recording started, else the first one
    /// in it (the writer updates this file when it arrives).
    pub device: Option<DeviceInfo>,
    /// Sensor id → segment (`upper_arm`, or with both arms `upper_arm_left`, …).
    pub sensors: BTreeMap<u8, BodySegment>,
    /// Segment lengths L1..L4 (sternum→neck, neck→shoulder, upper arm, forearm), metres: the
    /// one arm's, or with both arms the right arm's.
    pub segment_lengths_m: [f64; 4],
    /// With both arms, the left arm's lengths L1..L4, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segment_lengths_left_m: Option<[f64; 4]>,
    /// Arm side, `right` or `left` (with both arms: `right`, and `arms` says both).
    pub side: Side,
    /// `both` when both arms were tracked; absent for one arm (`side` is that arm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arms: Option<Arms>,
    /// Heading mode, `shared` or `independent`.
    pub heading: HeadingMode,
    /// The full configuration in effect, as TOML text.
    pub config_toml: String,
    /// The subject profile the session was recorded for (`--subject NAME`), if any.
    #[serde(default)]
    pub subject: Option<String>,
}

impl SessionMeta {
    /// Metadata for a recording starting now, with the default configuration's sensor map and
    /// body (and no snapshot of it: the recorder fills in the one in force).
    pub fn new(source: &str, protocol: Protocol, start_host_time_s: f64) -> SessionMeta {
        let defaults = crate::config::Config::default();
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs_f64())
            .unwrap_or(0.0);
        let sensors = defaults
            .sensor_map()
            .into_iter()
            .map(|(id, s, _)| (id, s))
            .collect();
        SessionMeta {
            format_version: FORMAT_VERSION,
            armcap_version: env!("CARGO_PKG_VERSION").to_string(),
            start_utc: rfc3339_utc(now),
            start_unix_s: now,
            start_host_time_s,
            source: source.to_string(),
            protocol,
            device: None,
            sensors,
            segment_lengths_m: defaults.body.segments_m,
            segment_lengths_left_m: None,
            side: defaults.body.side,
            arms: None,
            heading: defaults.calibration.heading,
            config_toml: String::new(),
            subject: None,
        }
    }

    /// The segment name of a sensor id, or the id as text when the map lacks it.
    pub fn sensor_name(&self, id: u8) -> String {
        self.sensors
            .get(&id)
            .map_or_else(|| id.to_string(), ToString::to_string)
    }

    /// Which arms the session tracked.
    pub fn arms(&self) -> Arms {
        match self.arms {
            Some(Arms::Both) => Arms::Both,
            _ => Arms::one(self.side),
        }
    }
}

/// Seconds per day, for the UTC formatter.
const SECS_PER_DAY: i64 = 86_400;

/// Format Unix seconds as RFC 3339 UTC with milliseconds (no time-zone database needed).
pub fn rfc3339_utc(unix_s: f64) -> String {
    let ms_total = (unix_s * 1000.0).floor() as i64;
    let secs = ms_total.div_euclid(1000);
    let ms = ms_total.rem_euclid(1000);
    let days = secs.div_euclid(SECS_PER_DAY);
    let sod = secs.rem_euclid(SECS_PER_DAY);
    // Civil-from-days (H. Hinnant), proleptic Gregorian.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{ms:03}Z",
        sod / 3600,
        sod % 3600 / 60,
        sod % 60
    )
}
