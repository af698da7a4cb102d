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
use crate::kinematics::{Axis, Segment, Side};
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
    /// `torso`, `upper_arm` or `forearm`.
    pub segment: Segment,
    /// Orientation source: `board`, `host-6d` or `host-9d`.
    #[serde(default)]
    pub fusion: FusionMode,
}

/// `[body]`: the subject.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyConfig {
    /// `right` or `left`.
    pub side: Side,
    /// Segment lengths L1..L4, metres: sternum→neck, neck→shoulder, upper arm, forearm.
    pub segments_m: [f64; 4],
}

impl Default for BodyConfig {
    fn default() -> Self {
        BodyConfig {
            side: Side::default(),
            segments_m: crate::kinematics::SegmentLengths::DEFAULT.as_array(),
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
    /// `elbow` (correct the forearm's heading from the elbow's 2-DOF constraint) or `off`.
    /// Omitted: `elbow` with `independent` headings, `off` with `shared` ones (see
    /// [`CalibrationConfig::heading_correction_mode`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub heading_correction: Option<HeadingCorrection>,
}

impl CalibrationConfig {
    /// The heading correction in force: the configured one, else `elbow` for `independent`
    /// headings (6-axis sensors drift apart) and `off` for `shared` ones (a magnetometer keeps
    /// them together).
    pub fn heading_correction_mode(&self) -> HeadingCorrection {
        self.heading_correction.unwrap_or(match self.heading {
            HeadingMode::Independent => HeadingCorrection::Elbow,
            HeadingMode::Shared => HeadingCorrection::Off,
        })
    }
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
        let sensors = Segment::ALL
            .iter()
            .enumerate()
            .map(|(id, seg)| SensorConfig {
                id: id as u8,
                segment: *seg,
                fusion: FusionMode::Board,
            })
            .collect();
        Config {
            source: SourceConfig::default(),
            sensors,
            body: BodyConfig::default(),
            calibration: CalibrationConfig::default(),
            ui: UiConfig::default(),
            simulator: SimSettings::default(),
            lsl: crate::lsl::mocap::LslConfig::default(),
        }
    }
}

impl Config {
    /// The body model of the `[body]` table.
    pub fn body_model(&self) -> crate::kinematics::BodyModel {
        crate::kinematics::BodyModel {
            side: self.body.side,
            lengths: crate::kinematics::SegmentLengths::from_array(self.body.segments_m),
        }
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
