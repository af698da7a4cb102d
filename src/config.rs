//! Configuration: the `config.toml` schema, loading with precise errors, and layering.
//!
//! Owns where configuration comes from (built-in defaults < user file on the XDG path <
//! `./config.toml` or `--config FILE` < command-line flags) and its validation. Every field in a
//! file is optional; unknown keys and bad values are rejected with the file, key path and line,
//! and so is a `[source] port` that no layer gives a `kind` (it would run the simulator).
//! Must not open ports or touch the terminal.

mod load;
pub mod magstore;
mod overrides;
pub mod subjects;
mod validate;

pub use load::{
    ConfigError, config_files, data_dir, load_file, load_layered, load_layered_explicit, parse,
    user_config_path,
};
pub use overrides::{Overrides, resolve_lengths};
pub use validate::validate;

use crate::calibration::HeadingMode;
use crate::fusion::Mode as FusionMode;
use crate::heading::HeadingCorrection;
use crate::kinematics::{Arms, Axis, Body, BodySegment, SegmentLengths, Side};
use crate::protocol::Protocol;
use crate::sim::SimSettings;

/// Where the monitor's bytes come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SourceKind {
    /// The built-in simulated subject.
    #[default]
    Sim,
    /// A serial port (`source.port`).
    Serial,
    /// Wireless boards on a UDP port (`source.port = "udp://0.0.0.0:47800"`).
    Udp,
}

/// `[source]`: the data source.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SourceConfig {
    /// `sim` or `serial`.
    pub kind: SourceKind,
    /// Serial port path (a `/dev/serial/by-id/…` link survives re-plugging best).
    pub port: String,
    /// Baud rate (ignored by the Due's native USB port; 1200 is refused: it erases a Due).
    pub baud: u32,
    /// Wire protocol: `auto`, `frame`, `teapot` or `text`.
    pub protocol: Protocol,
    /// Wireless boards allowed to send (empty: every board): IPv4 addresses or networks, with
    /// an optional port (`192.168.1.0/24`, `10.0.0.7:47800`), and the radio MACs of boards
    /// behind an ESP-NOW dongle (`24:6f:28:aa:bb:cc`).
    pub allow: Vec<String>,
    /// More ports read beside `port` as one link (serial paths and at most one `udp://`): a
    /// wired board for the torso and wireless arm boards. Frame protocol only.
    pub also: Vec<String>,
}

impl Default for SourceConfig {
    fn default() -> Self {
        SourceConfig {
            kind: SourceKind::Sim,
            port: "/dev/ttyACM0".into(),
            baud: 115_200,
            protocol: Protocol::Auto,
            allow: Vec::new(),
            also: Vec::new(),
        }
    }
}

/// One `[[sensor]]` entry: a device sensor id mapped to a body segment.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Sensor id as the device sends it.
    pub id: u8,
    /// `torso`, `upper_arm`, `forearm` (the one arm's), or with both arms
    /// `upper_arm_right`, `forearm_right`, `upper_arm_left`, `forearm_left`.
    pub segment: BodySegment,
    /// Orientation source: `board`, `host-6d` or `host-9d`.
    #[serde(default)]
    pub fusion: FusionMode,
}

/// `[body]`: the subject.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyConfig {
    /// The arm of a one-arm body: `right` or `left` (the same as `arms = "right"`/`"left"`).
    pub side: Side,
    /// `right`, `left` or `both`; omitted: the one arm of `side`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arms: Option<Arms>,
    /// Segment lengths L1..L4, metres: sternum→neck, neck→shoulder, upper arm, forearm (the
    /// one arm's; with both arms the right arm's, and the left's unless `segments_left_m`).
    pub segments_m: [f64; 4],
    /// With both arms: the left arm's L1..L4 (L1, sternum → neck, is the torso's: as in
    /// `segments_m`); omitted: `segments_m`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub segments_left_m: Option<[f64; 4]>,
}

impl BodyConfig {
    /// Which arms are tracked.
    pub fn arms(&self) -> Arms {
        match self.arms {
            Some(Arms::Both) => Arms::Both,
            _ => Arms::one(self.side),
        }
    }

    /// The left arm's lengths in force.
    pub fn left_lengths_m(&self) -> [f64; 4] {
        match (self.arms(), self.segments_left_m) {
            (Arms::Both, Some(l)) => l,
            _ => self.segments_m,
        }
    }
}

impl Default for BodyConfig {
    fn default() -> Self {
        BodyConfig {
            side: Side::default(),
            arms: None,
            segments_m: crate::kinematics::SegmentLengths::DEFAULT.as_array(),
            segments_left_m: None,
        }
    }
}

/// `[calibration]`: how poses are captured and solved.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct CalibrationConfig {
    /// `independent` (board DMP: every sensor its own heading) or `shared` (magnetometer).
    pub heading: HeadingMode,
    /// The torso sensor's axis that points anterior: `+x`, `-x`, `+y`, `-y`, `+z`, `-z`.
    pub torso_forward_axis: Axis,
    /// Countdown before each guided capture, s.
    pub countdown_s: f64,
    /// Capture window length, s.
    pub window_s: f64,
    /// Largest orientation spread within a window still counted as "still", degrees.
    pub stillness_deg: f64,
    /// `both`, `elbow` (correct the forearm's heading from the elbow's 2-DOF constraint),
    /// `shoulder` (the upper arm's against the torso) or `off`. Omitted: see
    /// [`Config::heading_correction_mode`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub heading_correction: Option<HeadingCorrection>,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        CalibrationConfig {
            heading: HeadingMode::DEFAULT,
            torso_forward_axis: Axis::default(),
            countdown_s: 3.0,
            window_s: 0.5,
            stillness_deg: 5.0,
            heading_correction: None,
        }
    }
}

/// `[ui.thresholds]`: colour thresholds of the health pane (green below warn, yellow, red at bad).
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Thresholds {
    /// Rate below this fraction of the nominal rate is yellow.
    pub rate_warn_fraction: f64,
    /// Rate below this fraction of the nominal rate is red.
    pub rate_bad_fraction: f64,
    /// Last-sample age above this is yellow, ms.
    pub age_warn_ms: f64,
    /// Last-sample age above this is red (stale), ms.
    pub age_bad_ms: f64,
    /// |‖q‖ − 1| above this is yellow.
    pub norm_warn: f64,
    /// |‖q‖ − 1| above this is red.
    pub norm_bad: f64,
    /// Lost samples above this percentage of received ones is yellow.
    pub lost_warn_percent: f64,
    /// Lost samples above this percentage is red.
    pub lost_bad_percent: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            rate_warn_fraction: 0.9,
            rate_bad_fraction: 0.5,
            age_warn_ms: 100.0,
            age_bad_ms: 500.0,
            norm_warn: 0.01,
            norm_bad: 0.1,
            lost_warn_percent: 0.5,
            lost_bad_percent: 5.0,
        }
    }
}

/// `[ui]`: the terminal interface.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct UiConfig {
    /// Redraw rate, frames per second (redraws only when something changed).
    pub fps: u32,
    /// Colour thresholds.
    pub thresholds: Thresholds,
}

impl Default for UiConfig {
    fn default() -> Self {
        UiConfig {
            fps: 30,
            thresholds: Thresholds::default(),
        }
    }
}

/// The whole configuration.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Data source.
    pub source: SourceConfig,
    /// Sensor id → segment map.
    #[serde(rename = "sensor")]
    pub sensors: Vec<SensorConfig>,
    /// The subject.
    pub body: BodyConfig,
    /// Calibration.
    pub calibration: CalibrationConfig,
    /// User interface.
    pub ui: UiConfig,
    /// The built-in simulator.
    pub simulator: SimSettings,
    /// The Lab Streaming Layer outlet.
    pub lsl: crate::lsl::mocap::LslConfig,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            source: SourceConfig::default(),
            sensors: Config::default_sensors(Arms::Right),
            body: BodyConfig::default(),
            calibration: CalibrationConfig::default(),
            ui: UiConfig::default(),
            simulator: SimSettings::default(),
            lsl: crate::lsl::mocap::LslConfig::default(),
        }
    }
}

impl Config {
    /// The built-in sensor map of a body with `arms`: ids 0–2 on torso, upper arm, forearm
    /// (one arm, names without a side), or 0–4 on torso, right upper arm, right forearm, left
    /// upper arm, left forearm (the five-sensor firmware's channels).
    pub fn default_sensors(arms: Arms) -> Vec<SensorConfig> {
        arms.segments()
            .into_iter()
            .enumerate()
            .map(|(id, segment)| SensorConfig {
                id: id as u8,
                segment,
                fusion: FusionMode::Board,
            })
            .collect()
    }

    /// A default configuration of a body with `arms` (its default sensor map).
    pub fn with_arms(arms: Arms) -> Config {
        let mut c = Config::default();
        c.set_arms(arms);
        c
    }

    /// Track `arms`. The sensor map follows: from one arm to both, the built-in map becomes
    /// the five-sensor one (a map of one's own is kept, and must then name sides); from both
    /// arms to one, the torso and that arm's sensors stay (named without a side, with that
    /// arm's lengths) and the other arm's are dropped.
    pub fn set_arms(&mut self, arms: Arms) {
        let was = self.body.arms();
        let default_map = self.sensors == Config::default_sensors(was);
        if was == Arms::Both && arms != Arms::Both {
            // The one arm's lengths are `segments_m`.
            if arms == Arms::Left {
                self.body.segments_m = self.body.left_lengths_m();
            }
            self.body.segments_left_m = None;
        }
        if let Some(side) = arms.single() {
            self.body.side = side;
        }
        self.body.arms = (arms == Arms::Both).then_some(Arms::Both);
        match (was, arms.single()) {
            (Arms::Both, Some(side)) => {
                self.sensors.retain(|s| s.segment.belongs_to(side));
                for s in &mut self.sensors {
                    s.segment = BodySegment::unsided(s.segment.segment);
                }
            }
            (Arms::Right | Arms::Left, None) if default_map => {
                self.sensors = Config::default_sensors(Arms::Both);
            }
            _ => {}
        }
    }

    /// The built-in simulator's settings for this body: the `[simulator]` table, with both
    /// arms (five boards) when `[body] arms` is `both`.
    pub fn simulator_settings(&self) -> SimSettings {
        SimSettings {
            both_arms: self.body.arms() == Arms::Both,
            ..self.simulator.clone()
        }
    }

    /// The body: its arms and their lengths.
    pub fn body(&self) -> Body {
        Body::new(
            self.body.arms(),
            SegmentLengths::from_array(self.body.segments_m),
            SegmentLengths::from_array(self.body.left_lengths_m()),
        )
    }

    /// The model of the first arm (the only one of a one-arm body).
    pub fn body_model(&self) -> crate::kinematics::BodyModel {
        *self.body().primary()
    }

    /// The sensor map with every segment in its canonical form for the body (id, segment,
    /// fusion). A segment that does not resolve (the configuration was validated, so only a
    /// map changed in code) is left out.
    pub fn sensor_map(&self) -> Vec<(u8, BodySegment, FusionMode)> {
        let arms = self.body.arms();
        self.sensors
            .iter()
            .filter_map(|s| Some((s.id, s.segment.resolve(arms).ok()?, s.fusion)))
            .collect()
    }

    /// The heading correction in force: the configured one, else `elbow` for `independent`
    /// headings (6-axis sensors drift apart) and `off` for `shared` ones (a magnetometer keeps
    /// them together). The shoulder's filter (`shoulder`, `both`) is asked for, not the
    /// default: on a still trunk it cannot see and asks for `h` within seconds of a calibration
    /// (docs/VALIDATION.md §4).
    pub fn heading_correction_mode(&self) -> HeadingCorrection {
        self.calibration
            .heading_correction
            .unwrap_or(match self.calibration.heading {
                HeadingMode::Independent => HeadingCorrection::Elbow,
                HeadingMode::Shared => HeadingCorrection::Off,
            })
    }

    /// Calibration settings of the `[calibration]` table.
    pub fn calibration_settings(&self) -> crate::calibration::Settings {
        crate::calibration::Settings {
            torso_forward_axis: self.calibration.torso_forward_axis.vector(),
            heading_mode: self.calibration.heading,
            stillness_threshold_deg: self.calibration.stillness_deg,
            window_half_s: self.calibration.window_s / 2.0,
        }
    }
}
