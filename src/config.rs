//! Configuration: the `config.toml` schema, loading with precise errors, and layering.
//!
//! Owns where configuration comes from (built-in defaults < user file on the XDG path <
//! `./config.toml` or `--config FILE` < command-line flags) and its validation. Every field in a
//! file is optional; unknown keys and bad values are rejected with the file, key path and line,
//! and so is a `[source] port` that no layer gives a `kind` (it would run the simulator).
//! Must not open ports or touch the terminal.

pub mod magstore;
pub mod subjects;

use std::path::{Path, PathBuf};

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
}

impl Default for SourceConfig {
    fn default() -> Self {
        SourceConfig {
            kind: SourceKind::Sim,
            port: "/dev/ttyACM0".into(),
            baud: 115_200,
            protocol: Protocol::Auto,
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

/// A configuration error: which file, which key, which line, and why.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read: {cause}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// The file is not valid TOML or does not fit the schema.
    #[error("{path}:{line}: {key}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// 1-based line (0 if unknown).
        line: usize,
        /// Dotted key path, e.g. `ui.fps`.
        key: String,
        /// What is wrong.
        message: String,
    },
}

fn line_at(raw: &str, offset: usize) -> usize {
    raw[..offset.min(raw.len())].matches('\n').count() + 1
}

/// Best-effort 1-based line of a dotted key (`ui.thresholds.age_bad_ms`, `sensor[1].segment`).
fn line_of_key(raw: &str, key: &str) -> usize {
    let (table, leaf) = key.rsplit_once('.').unwrap_or(("", key));
    let table = table.split('[').next().unwrap_or("");
    let leaf = leaf.split('[').next().unwrap_or(leaf);
    let index: Option<usize> = key
        .split_once('[')
        .and_then(|(_, r)| r.split(']').next())
        .and_then(|n| n.parse().ok());
    let mut current = String::new();
    let mut seen = 0usize;
    for (i, line) in raw.lines().enumerate() {
        let t = line.trim();
        if let Some(h) = t.strip_prefix("[[").and_then(|h| h.split("]]").next()) {
            current = h.trim().to_string();
            if current == table {
                seen += 1;
            }
        } else if let Some(h) = t.strip_prefix('[').and_then(|h| h.split(']').next()) {
            current = h.trim().to_string();
        }
        let in_table = current == table && index.is_none_or(|n| seen == n + 1);
        let starts = t
            .strip_prefix(leaf)
            .is_some_and(|r| r.trim_start().starts_with('='));
        if in_table && starts {
            return i + 1;
        }
    }
    0
}

fn invalid(path: &Path, raw: &str, key: &str, message: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        path: path.to_path_buf(),
        line: line_of_key(raw, key),
        key: key.to_string(),
        message: message.into(),
    }
}

/// Parse one file's text into a validated [`Config`] (defaults for what it omits).
pub fn parse(path: &Path, raw: &str) -> Result<Config, ConfigError> {
    let de = toml::de::Deserializer::parse(raw).map_err(|e| toml_error(path, raw, "", &e))?;
    let cfg: Config = serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        toml_error(path, raw, &key, e.inner())
    })?;
    validate(&cfg).map_err(|(key, msg)| invalid(path, raw, &key, msg))?;
    Ok(cfg)
}

fn toml_error(path: &Path, raw: &str, key: &str, e: &toml::de::Error) -> ConfigError {
    let line = e
        .span()
        .map_or_else(|| line_of_key(raw, key), |s| line_at(raw, s.start));
    ConfigError::Invalid {
        path: path.to_path_buf(),
        line,
        key: if key.is_empty() || key == "." {
            "(file)".into()
        } else {
            key.into()
        },
        message: e.message().trim().to_string(),
    }
}

fn check(ok: bool, key: &str, msg: &str) -> Result<(), (String, String)> {
    if ok {
        Ok(())
    } else {
        Err((key.to_string(), msg.to_string()))
    }
}

/// Value checks that the types alone cannot express. Returns the key path and the reason.
pub fn validate(c: &Config) -> Result<(), (String, String)> {
    check(
        c.source.baud != 1200,
        "source.baud",
        "1200 baud erases an Arduino Due's flash; refused",
    )?;
    check(c.source.baud >= 300, "source.baud", "must be at least 300")?;
    for (i, s) in c.sensors.iter().enumerate() {
        let key = format!("sensor[{i}].segment");
        if c.sensors[..i].iter().any(|o| o.id == s.id) {
            return Err((
                format!("sensor[{i}].id"),
                format!("sensor id {} is mapped twice", s.id),
            ));
        }
        if c.sensors[..i].iter().any(|o| o.segment == s.segment) {
            return Err((key, format!("segment {} is mapped twice", s.segment)));
        }
    }
    for (i, l) in c.body.segments_m.iter().enumerate() {
        check(
            l.is_finite() && *l > 0.0 && *l < 2.0,
            "body.segments_m",
            &format!("L{} must be in (0, 2) m", i + 1),
        )?;
    }
    check(
        (0.0..=30.0).contains(&c.calibration.countdown_s),
        "calibration.countdown_s",
        "must be within 0..30 s",
    )?;
    check(
        (0.05..=5.0).contains(&c.calibration.window_s),
        "calibration.window_s",
        "must be within 0.05..5 s",
    )?;
    check(
        (0.1..=30.0).contains(&c.calibration.stillness_deg),
        "calibration.stillness_deg",
        "must be within 0.1..30°",
    )?;
    check(
        (1..=120).contains(&c.ui.fps),
        "ui.fps",
        "must be within 1..120",
    )?;
    check(
        c.simulator.rate_hz >= 1.0 && c.simulator.rate_hz <= 2000.0,
        "simulator.rate_hz",
        "must be within 1..2000 Hz",
    )?;
    check(
        c.simulator.noise_deg >= 0.0 && c.simulator.noise_deg <= 20.0,
        "simulator.noise_deg",
        "must be within 0..20°",
    )?;
    check(
        (0.0..=1.0).contains(&c.simulator.mag_distortion),
        "simulator.mag_distortion",
        "must be within 0..1",
    )?;
    validate_sim_drift(&c.simulator)?;
    let ids = c.simulator.sensor_ids;
    check(
        ids[0] != ids[1] && ids[1] != ids[2] && ids[0] != ids[2],
        "simulator.sensor_ids",
        "three different wire ids (torso, upper arm, forearm)",
    )?;
    check(
        c.simulator.facing_deg.is_finite(),
        "simulator.facing_deg",
        "facing_deg must be a finite angle",
    )?;
    validate_thresholds(&c.ui.thresholds)?;
    check(
        c.simulator.faults.crash_after_s.is_finite() && c.simulator.faults.crash_after_s >= 0.0,
        "simulator.faults.crash_after_s",
        "crash_after_s must be ≥ 0 (0 = never)",
    )?;
    let f = &c.simulator.faults;
    for (name, p) in [
        ("garbage", f.garbage),
        ("drop", f.drop),
        ("corrupt", f.corrupt),
        ("zero_quat", f.zero_quat),
    ] {
        check(
            (0.0..=1.0).contains(&p),
            &format!("simulator.faults.{name}"),
            "a probability in 0..1",
        )?;
    }
    Ok(())
}

/// Largest simulated heading drift rate accepted, °/min.
const MAX_SIM_DRIFT_DEG_PER_MIN: f64 = 100.0;
/// Largest simulated heading random walk accepted, °/√min.
const MAX_SIM_WALK_DEG_PER_SQRT_MIN: f64 = 30.0;
/// Largest simulated elbow axis tilt accepted, degrees.
const MAX_SIM_AXIS_TILT_DEG: f64 = 30.0;

/// The simulator's drift and elbow-axis options must be finite and within their ranges.
fn validate_sim_drift(s: &SimSettings) -> Result<(), (String, String)> {
    check(
        s.heading_drift_deg_per_min
            .iter()
            .all(|r| r.is_finite() && r.abs() <= MAX_SIM_DRIFT_DEG_PER_MIN),
        "simulator.heading_drift_deg_per_min",
        "each rate must be within ±100 °/min",
    )?;
    check(
        (0.0..=MAX_SIM_WALK_DEG_PER_SQRT_MIN).contains(&s.heading_walk_deg_per_sqrt_min),
        "simulator.heading_walk_deg_per_sqrt_min",
        "must be within 0..30 °/√min",
    )?;
    let tilt_ok = |t: &[f64; 2]| {
        t.iter()
            .all(|d| d.is_finite() && d.abs() <= MAX_SIM_AXIS_TILT_DEG)
    };
    check(
        tilt_ok(&s.elbow_flexion_axis_tilt_deg),
        "simulator.elbow_flexion_axis_tilt_deg",
        "each tilt must be within ±30°",
    )?;
    check(
        tilt_ok(&s.elbow_pronation_axis_tilt_deg),
        "simulator.elbow_pronation_axis_tilt_deg",
        "each tilt must be within ±30°",
    )
}

/// Each threshold pair must be finite and ordered (warn before bad).
fn validate_thresholds(t: &Thresholds) -> Result<(), (String, String)> {
    let key = |k: &str| format!("ui.thresholds.{k}");
    let fraction = [
        ("rate_warn_fraction", t.rate_warn_fraction),
        ("rate_bad_fraction", t.rate_bad_fraction),
    ];
    for (k, v) in fraction {
        check((0.0..=1.0).contains(&v), &key(k), "a fraction in 0..1")?;
    }
    check(
        t.rate_bad_fraction <= t.rate_warn_fraction,
        &key("rate_bad_fraction"),
        "rate_bad_fraction must not exceed rate_warn_fraction",
    )?;
    let pairs = [
        ("age_warn_ms", t.age_warn_ms, "age_bad_ms", t.age_bad_ms),
        ("norm_warn", t.norm_warn, "norm_bad", t.norm_bad),
        (
            "lost_warn_percent",
            t.lost_warn_percent,
            "lost_bad_percent",
            t.lost_bad_percent,
        ),
    ];
    for (wk, w, bk, b) in pairs {
        let finite = |v: f64, k: &str| {
            check(
                v.is_finite() && v >= 0.0,
                &key(k),
                &format!("{k} must be a finite number ≥ 0"),
            )
        };
        finite(w, wk)?;
        finite(b, bk)?;
        check(
            w <= b,
            &key(wk),
            &format!("{wk} must not exceed {bk} (warn before bad)"),
        )?;
    }
    Ok(())
}

/// Load and validate one file (as the whole configuration: see [`load_layered`]).
pub fn load_file(path: &Path) -> Result<Config, ConfigError> {
    load_layered(&[path.to_path_buf()])
}

/// Whether `table` sets `[source] key`.
fn sets_source(table: &toml::Table, key: &str) -> bool {
    table
        .get("source")
        .and_then(toml::Value::as_table)
        .is_some_and(|s| s.contains_key(key))
}

/// A port that no layer says to use: `[source] port` without a `kind` in any file would
/// silently run the simulator. Refused at the file and line that set the port (the last one).
fn check_port_has_kind(layers: &[(&Path, &str, &toml::Table)]) -> Result<(), ConfigError> {
    if layers.iter().any(|(_, _, t)| sets_source(t, "kind")) {
        return Ok(());
    }
    match layers.iter().rev().find(|(_, _, t)| sets_source(t, "port")) {
        Some((path, raw, _)) => Err(invalid(
            path,
            raw,
            "source.port",
            "a port is set but source.kind is not, so the built-in simulator would run: add              kind = \"serial\" to [source] (or remove port)",
        )),
        None => Ok(()),
    }
}

/// The user configuration file on the XDG path (`$XDG_CONFIG_HOME/armcap/config.toml`, else
/// `~/.config/armcap/config.toml`), if the environment names one.
pub fn user_config_path() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
    Some(base.join("armcap").join("config.toml"))
}

/// armcap's data directory on the XDG path (`$XDG_DATA_HOME/armcap`, else
/// `~/.local/share/armcap`): saved magnetometer calibrations, subject profiles.
pub fn data_dir() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_DATA_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/share")))?;
    Some(base.join("armcap"))
}

/// The files that make up the configuration, lowest precedence first.
///
/// With `explicit` (`--config FILE`), only that file. Otherwise the XDG user file and then
/// `./config.toml`, each if it exists.
pub fn config_files(explicit: Option<&Path>) -> Vec<PathBuf> {
    if let Some(p) = explicit {
        return vec![p.to_path_buf()];
    }
    [user_config_path(), Some(PathBuf::from("config.toml"))]
        .into_iter()
        .flatten()
        .filter(|p| p.is_file())
        .collect()
}

/// Merge TOML table `over` into `base`, key by key (tables recursively, other values replace).
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Load the layered configuration from `files` (each validated on its own first, so errors name
/// the right file and line). Returns the config and the files used.
pub fn load_layered(files: &[PathBuf]) -> Result<Config, ConfigError> {
    let mut layers = Vec::new();
    for path in files {
        let raw = std::fs::read_to_string(path).map_err(|cause| ConfigError::Read {
            path: path.clone(),
            cause,
        })?;
        parse(path, &raw)?;
        let table: toml::Table =
            toml::from_str(&raw).map_err(|e| toml_error(path, &raw, "", &e))?;
        layers.push((path.as_path(), raw, table));
    }
    let refs: Vec<_> = layers.iter().map(|(p, r, t)| (*p, r.as_str(), t)).collect();
    check_port_has_kind(&refs)?;
    let mut merged = toml::Table::new();
    for (_, _, table) in layers {
        merge(&mut merged, table);
    }
    let raw = toml::to_string(&merged).unwrap_or_default();
    parse(Path::new("(merged configuration)"), &raw)
}

/// The layered configuration (as [`load_layered`]) and the dotted keys the files set
/// (`body.side`, `calibration.heading`, `sensor`), for a command whose own defaults differ from
/// the built-in ones where no file says otherwise (`process` of a CSV).
pub fn load_layered_explicit(
    files: &[PathBuf],
) -> Result<(Config, std::collections::BTreeSet<String>), ConfigError> {
    let cfg = load_layered(files)?;
    let mut keys = std::collections::BTreeSet::new();
    for path in files {
        let raw = std::fs::read_to_string(path).map_err(|cause| ConfigError::Read {
            path: path.clone(),
            cause,
        })?;
        let table: toml::Table =
            toml::from_str(&raw).map_err(|e| toml_error(path, &raw, "", &e))?;
        for (k, v) in &table {
            keys.insert(k.clone());
            if let toml::Value::Table(t) = v {
                keys.extend(t.keys().map(|leaf| format!("{k}.{leaf}")));
            }
        }
    }
    Ok((cfg, keys))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(raw: &str) -> String {
        match parse(Path::new("t.toml"), raw) {
            Ok(_) => panic!("accepted: {raw}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn empty_file_gives_defaults() {
        assert_eq!(
            parse(Path::new("t.toml"), "").expect("parse"),
            Config::default()
        );
    }

    #[test]
    fn unknown_key_names_path_and_line() {
        let e = err("[ui]\nfps = 30\nfsp = 3\n");
        assert!(e.starts_with("t.toml:3: ui"), "{e}");
        assert!(e.contains("fsp"), "{e}");
    }

    #[test]
    fn bad_value_names_path_and_line() {
        let e = err("[source]\nkind = \"serial\"\nbaud = 1200\n");
        assert_eq!(
            e,
            "t.toml:3: source.baud: 1200 baud erases an Arduino Due's flash; refused"
        );
        let e = err("[body]\nside = \"middle\"\n");
        assert!(e.starts_with("t.toml:2: body.side"), "{e}");
        let e = err(
            "[[sensor]]\nid = 0\nsegment = \"torso\"\n[[sensor]]\nid = 1\nsegment = \"head\"\n",
        );
        assert!(e.starts_with("t.toml:6: sensor[1].segment"), "{e}");
    }

    #[test]
    fn heading_correction_defaults_follow_the_heading_mode_and_is_validated() {
        let c = parse(Path::new("t.toml"), "").expect("parse");
        assert_eq!(
            c.calibration.heading_correction_mode(),
            HeadingCorrection::Elbow
        );
        let c = parse(Path::new("t.toml"), "[calibration]\nheading = \"shared\"\n").expect("ok");
        assert_eq!(
            c.calibration.heading_correction_mode(),
            HeadingCorrection::Off
        );
        let raw = "[calibration]\nheading = \"shared\"\nheading_correction = \"elbow\"\n";
        let c = parse(Path::new("t.toml"), raw).expect("parse");
        assert_eq!(
            c.calibration.heading_correction_mode(),
            HeadingCorrection::Elbow
        );
        let e = err("[calibration]\nheading_correction = \"shoulder\"\n");
        assert!(
            e.starts_with("t.toml:2: calibration.heading_correction"),
            "{e}"
        );
        assert!(e.contains("elbow") && e.contains("off"), "{e}");
    }

    #[test]
    fn simulated_drift_and_axis_tilts_are_validated() {
        let e = err("[simulator]\nheading_drift_deg_per_min = [0.0, 500.0, 0.0]\n");
        assert!(
            e.starts_with("t.toml:2: simulator.heading_drift_deg_per_min"),
            "{e}"
        );
        let e = err("[simulator]\nheading_walk_deg_per_sqrt_min = -1.0\n");
        assert!(e.contains("simulator.heading_walk_deg_per_sqrt_min"), "{e}");
        let e = err("[simulator]\nelbow_pronation_axis_tilt_deg = [45.0, 0.0]\n");
        assert!(
            e.starts_with("t.toml:2: simulator.elbow_pronation_axis_tilt_deg"),
            "{e}"
        );
        let ok = "[simulator]\nmotion = \"varied\"\nheading_drift_deg_per_min = [3.0, -6.0, 9.0]\n\
                  elbow_flexion_axis_tilt_deg = [8.0, -3.0]\n";
        parse(Path::new("t.toml"), ok).expect("valid drift settings");
    }

    #[test]
    fn a_port_without_a_kind_in_any_layer_is_refused_at_its_line() {
        let dir = tempfile::tempdir().expect("tempdir");
        let (a, b) = (dir.path().join("a.toml"), dir.path().join("b.toml"));
        std::fs::write(&a, "[ui]\nfps = 10\n").expect("write");
        std::fs::write(&b, "[source]\nbaud = 9600\nport = \"/dev/ttyUSB0\"\n").expect("write");
        let e = load_layered(&[a.clone(), b.clone()]).expect_err("refused");
        let want = format!("{}:3: source.port: a port is set", b.display());
        assert!(e.to_string().starts_with(&want), "{e}");
        // Another layer saying which kind makes it fine, in either order.
        std::fs::write(&a, "[source]\nkind = \"serial\"\n").expect("write");
        let c = load_layered(&[a.clone(), b.clone()]).expect("load");
        assert_eq!(
            (c.source.kind, c.source.port.as_str()),
            (SourceKind::Serial, "/dev/ttyUSB0")
        );
        let c = load_layered(&[b, a]).expect("load");
        assert_eq!(c.source.kind, SourceKind::Serial);
    }

    #[test]
    fn layers_override_key_by_key() {
        let dir = tempfile::tempdir().expect("tempdir");
        let a = dir.path().join("a.toml");
        let b = dir.path().join("b.toml");
        std::fs::write(&a, "[ui]\nfps = 10\n[body]\nside = \"left\"\n").expect("write");
        std::fs::write(&b, "[ui]\nfps = 20\n").expect("write");
        let c = load_layered(&[a, b]).expect("load");
        assert_eq!(c.ui.fps, 20);
        assert_eq!(c.body.side, Side::Left);
    }
}

#[cfg(test)]
mod repo_config {
    use super::*;

    #[test]
    fn the_repository_config_toml_is_the_documented_default() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config.toml");
        let cfg = load_file(&path).expect("config.toml parses and validates");
        assert_eq!(
            cfg,
            Config::default(),
            "config.toml must spell out the built-in defaults"
        );
    }
}
