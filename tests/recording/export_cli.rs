//! `armcap export` end to end: the same session gives byte-identical files across runs (and the
//! library's output), and a joint-angle export without calibration fails cleanly, leaving no
//! file behind.

use std::path::Path;
use std::process::Command;

use armcap::engine::export::{ExportOptions, Format, export_session};
use armcap::recording::session::Session;

use crate::support::synthetic;

fn export(dir: &Path, format: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_armcap"))
        .arg("export")
        .arg(dir)
        .args(["--format", format, "-o"])
        .arg(out)
        .args(extra)
        .output()
        .expect("run armcap export")
}

#[test]
fn same_session_same_bytes_and_clean_failure() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    synthetic::record_sim(&dir, 6.0, &[]);
    let cal = ["--calibrate", "tpose@1", "--calibrate", "npose@4"];
    let (a, b) = (tmp.path().join("a.bvh"), tmp.path().join("b.bvh"));
    for out in [&a, &b] {
        let r = export(&dir, "bvh", out, &cal);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    let bytes = std::fs::read(&a).expect("a");
    assert_eq!(bytes, std::fs::read(&b).expect("b"), "two runs differ");
    let opts = ExportOptions {
        calibrate: vec![
            (armcap::calibration::Pose::TPose, 1.0),
            (armcap::calibration::Pose::NPose, 4.0),
        ],
        ..ExportOptions::default()
    };
    let lib = export_session(&Session::open(&dir).expect("open"), Format::Bvh, &opts)
        .expect("library export");
    assert_eq!(bytes, lib.0.into_bytes());

    let mot = tmp.path().join("x.mot");
    let r = export(&dir, "mot", &mot, &[]);
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("no calibration recorded") && err.contains("--calibrate"),
        "{err}"
    );
    assert!(!mot.exists(), "no output file after a failed export");
    let r = export(&dir, "csv", &mot, &["--calibrate", "tpose@x"]);
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("T must be seconds"));
}

#[test]
fn a_session_from_before_solved_calibrations_were_recorded_is_re_solved_and_says_so() {
    use armcap::recording::session::SessionEvent;
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("old");
    let cal = |pose: &str| SessionEvent::Calibration {
        pose: pose.into(),
        result: None,
    };
    synthetic::record_sim(&dir, 6.0, &[(1.0, cal("tpose")), (4.0, cal("npose"))]);
    let out = tmp.path().join("old.csv");
    let r = export(&dir, "csv", &out, &[]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{stderr}");
    assert!(
        stderr.contains("recorded before calibrations were stored")
            && stderr.contains("re-solving"),
        "says it re-solved: {stderr}"
    );
    let rows = std::fs::read_to_string(&out).expect("csv").lines().count();
    assert!(rows > 500, "{rows} rows");
}
