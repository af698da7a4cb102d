//! `armcap record` against sources that are not what the operator thinks: a port that never
//! connects (non-zero exit, "never connected", no empty session left that looks like a
//! recording) and a board on a pty that streams only two of the three mapped sensors (a
//! warning on stderr and in the JSON lines, per-sensor counts that show it).

use std::process::Command;

use crate::support::board::{Armcap, Board, samples};
use crate::support::pty;

fn record(args: &[&str], cwd: &std::path::Path) -> std::process::Output {
    pty::output(
        Command::new(env!("CARGO_BIN_EXE_armcap"))
            .arg("record")
            .args(args)
            .current_dir(cwd)
            .env("XDG_CONFIG_HOME", cwd),
    )
    .expect("run armcap")
}

#[test]
fn a_port_that_never_connects_fails_and_leaves_no_empty_session() {
    let tmp = tempfile::tempdir().expect("tmp");
    let fresh = tmp.path().join("fresh");
    let existing = tmp.path().join("existing");
    std::fs::create_dir(&existing).expect("mkdir");
    let busy = tmp.path().join("busy");
    std::fs::create_dir(&busy).expect("mkdir");
    std::fs::write(busy.join("notes.txt"), "the operator's own file").expect("notes");
    for dir in [&fresh, &existing, &busy] {
        let d = dir.to_str().expect("utf-8");
        let o = record(
            &["--port", "/dev/ttyNOPE", "--duration", "1.5", "-o", d],
            tmp.path(),
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{d}: {err}");
        assert!(err.contains("never connected"), "{d}: {err}");
        assert!(err.contains("nothing was recorded"), "{d}: {err}");
        assert!(err.contains("was removed"), "{d}: {err}");
        let last = String::from_utf8_lossy(&o.stdout)
            .lines()
            .last()
            .map(str::to_owned)
            .expect("a final line");
        let v: serde_json::Value = serde_json::from_str(&last).expect("json");
        assert_eq!(v["removed"], true, "{last}");
        assert!(
            armcap::recording::session::Session::open(dir).is_err(),
            "{d}: no session left"
        );
    }
    assert!(!fresh.exists(), "the directory record made is gone");
    assert!(existing.is_dir(), "a directory that was there stays");
    assert_eq!(
        std::fs::read_to_string(busy.join("notes.txt")).expect("notes"),
        "the operator's own file"
    );
}

#[test]
fn a_mapped_sensor_that_never_streams_is_warned_about() {
    let tmp = tempfile::tempdir().expect("tmp");
    let board = Board::new(&[0, 1]);
    let dir = tmp.path().join("rec");
    let d = dir.to_str().expect("utf-8");
    let mut m = Armcap::spawn(&["record", "--port", &board.path, "-o", d], tmp.path());
    m.wait_stderr(1, |l| l.contains("connected to"));
    board.start();
    let warned = m.wait_stderr(1, |l| l.contains("warning:"));
    assert!(
        warned.contains("forearm (sensor 2) has sent nothing"),
        "{warned}"
    );
    let v = m.wait_report(|v| v["warnings"].as_array().is_some_and(|w| !w.is_empty()));
    let warnings = v["warnings"].as_array().expect("warnings");
    assert_eq!(warnings.len(), 1, "{v}");
    assert!(
        warnings[0].as_str().is_some_and(|w| w.contains("forearm")),
        "{v}"
    );
    let s = &v["sensors"];
    assert!(s["torso"]["samples"].as_u64() > Some(100), "{v}");
    assert!(s["upper_arm"]["samples"].as_u64() > Some(100), "{v}");
    assert_eq!(s["forearm"]["samples"], 0, "{v}");
    m.say("quit");
    let (status, _, log) = m.finish();
    assert!(
        status.success(),
        "a connected source is not a failure: {log:#?}"
    );
    assert_eq!(
        log.iter().filter(|l| l.contains("warning:")).count(),
        1,
        "warned once: {log:#?}"
    );
    let rows = armcap::recording::session::Session::open(&dir)
        .expect("open")
        .samples()
        .expect("rows");
    assert!(rows.len() > 200);
    assert!(rows.iter().all(|r| r.sample.sensor_id < 2));
}

#[test]
fn every_mapped_sensor_streaming_gives_no_warning() {
    let tmp = tempfile::tempdir().expect("tmp");
    let board = Board::new(&[0, 1, 2]);
    let mut m = Armcap::spawn(
        &["monitor", "--headless", "--port", &board.path],
        tmp.path(),
    );
    m.wait_stderr(1, |l| l.contains("connected to"));
    board.start();
    // Past the grace period, every line is clean.
    let v = m.wait_report(|v| {
        v["t"].as_f64() > Some(armcap::engine::ABSENT_AFTER_S + 1.0) && samples(v) > 0
    });
    assert_eq!(v["warnings"], serde_json::json!([]), "{v}");
    m.say("quit");
    let (status, lines, log) = m.finish();
    assert!(status.success());
    assert!(lines.iter().all(|l| l["warnings"] == serde_json::json!([])));
    assert!(!log.iter().any(|l| l.contains("warning:")), "{log:#?}");
}
