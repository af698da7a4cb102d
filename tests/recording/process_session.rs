//! `armcap process` on a session directory: same offline path as `export csv`, calibration from
//! flags (or the session's recorded events); a session without either fails clearly.

use std::process::Command;

fn armcap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_armcap"))
}

#[test]
fn a_recorded_simulator_session_processes_with_flags_and_fails_clearly_without() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("session");
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/config.toml");
    let rec = armcap()
        .args([
            "record",
            "--config",
            cfg,
            "--port",
            "sim",
            "--duration",
            "6",
            "-o",
        ])
        .arg(&dir)
        .output()
        .expect("record");
    assert!(
        rec.status.success(),
        "{}",
        String::from_utf8_lossy(&rec.stderr)
    );

    let out = tmp.path().join("angles.csv");
    let bare = armcap()
        .arg("process")
        .arg(&dir)
        .arg("-o")
        .arg(&out)
        .output()
        .expect("process");
    assert!(!bare.status.success());
    assert!(String::from_utf8_lossy(&bare.stderr).contains("no calibration recorded"));
    assert!(!out.exists(), "no partial output left");

    let run = armcap()
        .arg("process")
        .arg(&dir)
        .arg("-o")
        .arg(&out)
        .args(["--calibrate", "tpose@1.0", "--calibrate", "npose@4.0"])
        .output()
        .expect("process");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = std::fs::read_to_string(&out).expect("output");
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    assert!(
        header.starts_with("t,shoulder_plane,shoulder_elevation,shoulder_rotation,elbow_flexion")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    // One row per output frame: 100 Hz over the 6 s recorded.
    assert!(rows.len() > 550, "{} rows", rows.len());
    // `record` starts the session clock with the simulator (t = 0 within a fraction of a
    // second): the T-pose (0–2 s) reads elevation 90, the N-pose (3–5 s) 0.
    let at = |t: f64| rows.iter().find(|r| r[0] >= t).expect("row");
    assert!(
        (at(1.0)[2] - 90.0).abs() < 2.0,
        "T-pose elevation {}",
        at(1.0)[2]
    );
    assert!(at(4.0)[2].abs() < 2.0, "N-pose elevation {}", at(4.0)[2]);
}
