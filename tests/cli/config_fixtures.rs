//! Every invalid config in `tests/fixtures/config/` gets a specific error naming the file, the
//! dotted key path and the line — from the library (`armcap::config::load_file`) and from the
//! binary (`armcap monitor --config FILE --headless --port sim --duration 0.1`: exit code 1,
//! the same `file:line: key: message` on stderr, no panic).
//!
//! The table below is the contract: adding a fixture without a row fails
//! `every_fixture_has_a_row`. Fixtures that the parser wrongly accepts (or wrongly rejects)
//! have their own tests at the end (they were bugs once).

use std::path::{Path, PathBuf};
use std::process::Command;

use armcap::config::{ConfigError, load_file};

/// (fixture, key path, 1-based line, fragment of the message).
const INVALID: [(&str, &str, usize, &str); 28] = [
    (
        "bad_forward_axis",
        "calibration.torso_forward_axis",
        2,
        "+x -x",
    ),
    ("baud_1200_erases_due", "source.baud", 4, "erases"),
    ("baud_too_low", "source.baud", 2, "at least 300"),
    ("duplicate_table", "(file)", 3, "duplicate key"),
    (
        "fault_probability_above_one",
        "simulator.faults.drop",
        2,
        "probability",
    ),
    ("fps_zero", "ui.fps", 2, "1..120"),
    ("nan_countdown", "calibration.countdown_s", 2, "0..30"),
    ("negative_segment_length", "body.segments_m", 3, "L3"),
    ("segment_twice", "sensor[1].segment", 7, "mapped twice"),
    ("sensor_id_out_of_range", "sensor[0].id", 2, "300"),
    ("sensor_id_twice", "sensor[1].id", 6, "mapped twice"),
    ("sim_rate_too_high", "simulator.rate_hz", 2, "1..2000"),
    ("table_is_a_number", "ui", 1, "invalid type"),
    ("three_segment_lengths", "body.segments_m", 2, "length 3"),
    ("unknown_fusion_mode", "sensor[0].fusion", 4, "host-12d"),
    ("unknown_key", "ui.fpz", 3, "unknown field `fpz`"),
    ("unknown_protocol", "source.protocol", 2, "`xml`"),
    (
        "unknown_segment",
        "sensor[1].segment",
        7,
        "expected one of: torso, upper_arm, forearm, upper_arm_right",
    ),
    ("unknown_side", "body.side", 2, "`middle`"),
    ("unknown_source_kind", "source.kind", 2, "`tcp`"),
    ("unterminated_string", "(file)", 2, "string"),
    ("window_too_long", "calibration.window_s", 2, "0.05..5"),
    ("wrong_type", "ui.fps", 5, "\"fast\""),
    (
        "threshold_warn_above_bad",
        "ui.thresholds.age_warn_ms",
        2,
        "age_bad_ms",
    ),
    ("threshold_nan", "ui.thresholds.norm_bad", 2, "norm_bad"),
    (
        "threshold_warn_above_bad",
        "ui.thresholds.age_warn_ms",
        2,
        "age_bad_ms",
    ),
    ("sim_facing_inf", "simulator.facing_deg", 2, "facing"),
    ("port_without_kind", "source.port", 2, "kind = \"serial\""),
];

/// Fixtures that are valid (checked by their own test below), not in the invalid table.
const KNOWN_BUGS: [&str; 1] = ["documented_fusion_spelling"];

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/fixtures/config/{name}.toml"))
}

fn check_library(name: &str, key: &str, line: usize, fragment: &str) {
    let path = fixture(name);
    match load_file(&path) {
        Err(ConfigError::Invalid {
            path: p,
            line: l,
            key: k,
            message,
        }) => {
            assert_eq!(p, path, "{name}: path");
            assert_eq!(
                (k.as_str(), l),
                (key, line),
                "{name}: key and line ({message})"
            );
            assert!(
                message.contains(fragment),
                "{name}: {message:?} lacks {fragment:?}"
            );
        }
        other => panic!("{name}: expected an Invalid error, got {other:?}"),
    }
}

/// Run the binary on fixture `name`; `global`: `armcap --config F monitor …`, else
/// `armcap monitor --config F …`.
fn check_binary(name: &str, key: &str, line: usize, global: bool) {
    let path = fixture(name);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_armcap"));
    if global {
        cmd.arg("--config").arg(&path).arg("monitor");
    } else {
        cmd.arg("monitor").arg("--config").arg(&path);
    }
    let out = cmd
        .args(["--headless", "--port", "sim", "--duration", "0.1"])
        .output()
        .expect("run armcap");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{name}: must fail: {stderr}");
    assert_eq!(
        out.status.code(),
        Some(1),
        "{name}: an error exit, not a crash"
    );
    let want = format!("{}:{line}: {key}: ", path.display());
    assert!(
        stderr.contains(&want),
        "{name}: stderr {stderr:?} lacks {want:?}"
    );
    assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    assert!(out.stdout.is_empty(), "{name}: no report lines");
}

#[test]
fn every_invalid_fixture_names_key_and_line() {
    for (name, key, line, fragment) in INVALID {
        if !KNOWN_BUGS.contains(&name) {
            check_library(name, key, line, fragment);
        }
    }
}

#[test]
fn the_binary_reports_the_same_error_and_exits_1() {
    for (name, key, line, _) in INVALID {
        if !KNOWN_BUGS.contains(&name) {
            check_binary(name, key, line, false);
        }
    }
}

#[test]
fn the_global_config_flag_before_the_subcommand_is_honoured() {
    let (name, key, line, _) = INVALID[0];
    check_binary(name, key, line, true);
}

#[test]
fn every_fixture_has_a_row() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/config");
    let mut n = 0;
    for e in std::fs::read_dir(dir).expect("fixtures dir") {
        let p = e.expect("entry").path();
        let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
        let listed = INVALID.iter().any(|r| r.0 == stem) || KNOWN_BUGS.contains(&stem);
        assert!(listed, "{} has no row in the table", p.display());
        n += 1;
    }
    assert!(n >= INVALID.len());
}

#[test]
fn the_repository_config_still_loads() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("config.toml");
    load_file(&p).expect("config.toml is valid");
}

#[test]
fn threshold_warn_above_bad_is_refused() {
    check_library(
        "threshold_warn_above_bad",
        "ui.thresholds.age_warn_ms",
        2,
        "age_bad_ms",
    );
}

#[test]
fn threshold_nan_is_refused() {
    check_library("threshold_nan", "ui.thresholds.norm_bad", 2, "norm_bad");
}

#[test]
fn infinite_facing_is_refused() {
    check_library("sim_facing_inf", "simulator.facing_deg", 2, "facing");
}

#[test]
fn documented_fusion_spelling_loads() {
    load_file(&fixture("documented_fusion_spelling")).expect("the spelling config.toml documents");
}
