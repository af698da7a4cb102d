//! Loading configuration files: TOML into [`Config`] with errors naming the file, the key and
//! the line; where the files are (XDG, `./config.toml`, `--config`); layering them.
//!
//! Owns reading and layering files. Must not know what the values mean (that is
//! [`super::validate`]).

use std::path::{Path, PathBuf};

use super::Config;
use super::validate::validate;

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

pub(super) fn invalid(
    path: &Path,
    raw: &str,
    key: &str,
    message: impl Into<String>,
) -> ConfigError {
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
    let mut cfg: Config = serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        toml_error(path, raw, &key, e.inner())
    })?;
    let table: toml::Table = toml::from_str(raw).map_err(|e| toml_error(path, raw, "", &e))?;
    settle_arms(&mut cfg, &table).map_err(|(key, msg)| invalid(path, raw, &key, msg))?;
    validate(&cfg).map_err(|(key, msg)| invalid(path, raw, &key, msg))?;
    Ok(cfg)
}

/// `[body] arms` against `[body] side` and the sensor map, as the file wrote them: a one-arm
/// `arms` is that side (a `side` that says otherwise is refused); both arms have no one side,
/// and without a `[[sensor]]` list take the five-sensor map.
fn settle_arms(cfg: &mut Config, table: &toml::Table) -> Result<(), (String, String)> {
    use crate::kinematics::Arms;
    let body = table.get("body").and_then(toml::Value::as_table);
    let side_given = body.is_some_and(|b| b.contains_key("side"));
    match cfg.body.arms {
        Some(Arms::Both) => {
            if side_given {
                return Err((
                    "body.side".into(),
                    "with arms = \"both\" there is no one side: drop body.side (each [[sensor]] \
                     names its arm, upper_arm_right, …)"
                        .into(),
                ));
            }
            if !table.contains_key("sensor") {
                cfg.sensors = Config::default_sensors(Arms::Both);
            }
        }
        Some(one) => {
            let side = one.single().unwrap_or_default();
            if side_given && cfg.body.side != side {
                return Err((
                    "body.arms".into(),
                    format!(
                        "arms = \"{one}\" but side = \"{}\": give one of them",
                        cfg.body.side
                    ),
                ));
            }
            cfg.body.side = side;
            cfg.body.arms = None;
        }
        None => {}
    }
    Ok(())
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
            "a port is set but source.kind is not, so the built-in simulator would run: add              kind = \"serial\" (or \"udp\" for udp://) to [source] (or remove port)",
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
    use crate::config::SourceKind;
    use crate::heading::HeadingCorrection;
    use crate::kinematics::Side;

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
        let mode = |raw: &str| {
            parse(Path::new("t.toml"), raw)
                .expect("parse")
                .heading_correction_mode()
        };
        // The shoulder's filter is asked for, not the default (docs/CONVENTIONS.md).
        assert_eq!(mode(""), HeadingCorrection::Elbow);
        assert_eq!(
            mode("[calibration]\nheading = \"shared\"\n"),
            HeadingCorrection::Off
        );
        let magnetic = "[[sensor]]\nid = 0\nsegment = \"torso\"\nfusion = \"host-9d\"\n\
                        [[sensor]]\nid = 1\nsegment = \"upper_arm\"\nfusion = \"host-9d\"\n\
                        [[sensor]]\nid = 2\nsegment = \"forearm\"\nfusion = \"host-9d\"\n";
        assert_eq!(mode(magnetic), HeadingCorrection::Elbow);
        let raw = "[calibration]\nheading = \"shared\"\nheading_correction = \"elbow\"\n";
        assert_eq!(mode(raw), HeadingCorrection::Elbow);
        for m in ["shoulder", "elbow", "both", "off"] {
            let raw = format!("[calibration]\nheading_correction = \"{m}\"\n");
            assert_eq!(mode(&raw).to_string(), m);
        }
        let e = err("[calibration]\nheading_correction = \"wrist\"\n");
        assert!(
            e.starts_with("t.toml:2: calibration.heading_correction"),
            "{e}"
        );
        assert!(e.contains("shoulder") && e.contains("both"), "{e}");
        let e = err("[calibration]\nheading = \"shared\"\nheading_correction = \"both\"\n");
        assert!(
            e.starts_with("t.toml:3: calibration.heading_correction: both corrects the shoulder"),
            "{e}"
        );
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
    fn the_simulators_left_ids_must_differ_with_both_arms_only() {
        let p = |raw: &str| parse(Path::new("t.toml"), raw);
        let clash = "[simulator]\nleft_sensor_ids = [3, 2]\n";
        assert!(p(clash).is_ok(), "one arm: the left ids are not used");
        let e = err(&format!("[body]\narms = \"both\"\n{clash}"));
        assert!(e.contains("simulator.left_sensor_ids"), "{e}");
        let c = p("[body]\narms = \"both\"\n").expect("both");
        assert!(c.simulator_settings().both_arms && !c.simulator.both_arms);
        let e = err("[simulator]\nheading_drift_left_deg_per_min = [0.0, 500.0]\n");
        assert!(e.contains("heading_drift_left_deg_per_min"), "{e}");
    }

    #[test]
    fn arms_settle_against_side_and_the_sensor_map() {
        use crate::kinematics::{Arms, BodySegment};
        let p = |raw: &str| parse(Path::new("t.toml"), raw);
        // Both arms without a map: the five-sensor one.
        let c = p("[body]\narms = \"both\"\n").expect("both");
        assert_eq!(c.body.arms(), Arms::Both);
        assert_eq!(c.sensors, Config::default_sensors(Arms::Both));
        assert_eq!(c.sensors[4].segment.to_string(), "forearm_left");
        // A one-arm `arms` is the side; a side that disagrees is refused at its line.
        let c = p("[body]\narms = \"left\"\n").expect("left");
        assert_eq!((c.body.side, c.body.arms()), (Side::Left, Arms::Left));
        let e = err("[body]\nside = \"right\"\narms = \"left\"\n");
        assert!(e.starts_with("t.toml:3: body.arms"), "{e}");
        let e = err("[body]\nside = \"left\"\narms = \"both\"\n");
        assert!(e.starts_with("t.toml:2: body.side"), "{e}");
        // Both arms need sided names; one arm takes its own side's names.
        let e = err(
            "[body]\narms = \"both\"\n[[sensor]]\nid = 0\nsegment = \"torso\"\n\
                     [[sensor]]\nid = 1\nsegment = \"upper_arm\"\n",
        );
        assert!(
            e.contains("sensor[1].segment") && e.contains("upper_arm_right or"),
            "{e}"
        );
        let e = err("[[sensor]]\nid = 1\nsegment = \"upper_arm_left\"\n");
        assert!(e.contains("arms = right"), "{e}");
        let c = p("[body]\nside = \"left\"\n[[sensor]]\nid = 4\nsegment = \"forearm_left\"\n")
            .expect("a sided name of the one arm");
        assert_eq!(
            c.sensor_map()[0].1,
            BodySegment::unsided(crate::kinematics::Segment::Forearm)
        );
        let e = err(
            "[body]\narms = \"both\"\n[[sensor]]\nid = 1\nsegment = \"forearm_left\"\n\
                     [[sensor]]\nid = 2\nsegment = \"forearm_left\"\n",
        );
        assert!(e.contains("mapped twice"), "{e}");
        // The left arm's lengths: both arms only, the torso's L1.
        let e = err("[body]\nsegments_left_m = [0.2, 0.18, 0.3, 0.25]\n");
        assert!(e.contains("need both arms"), "{e}");
        let e = err("[body]\narms = \"both\"\nsegments_left_m = [0.3, 0.18, 0.3, 0.25]\n");
        assert!(e.contains("L1 (sternum to neck)"), "{e}");
        let c = p("[body]\narms = \"both\"\nsegments_left_m = [0.2, 0.17, 0.28, 0.24]\n")
            .expect("left lengths");
        assert_eq!(c.body().arm(Side::Left).map(|a| a.lengths.l3_m), Some(0.28));
        assert_eq!(
            c.body().arm(Side::Right).map(|a| a.lengths.l3_m),
            Some(0.30)
        );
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
    use crate::config::Config;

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
