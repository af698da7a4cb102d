//! What a recording says about itself, from the real binary against a fake board on a pty:
//! `meta.json` names the device (its HELLO) and the protocol `auto` locked onto — whether the
//! HELLO came before the recording started or after — the log's marker time is the
//! `events.jsonl` time (session time), and recordings started and stopped in quick succession
//! each get their own directory.

use serde_json::Value;

use crate::support::board::{Armcap, Board, FIRMWARE, samples};

fn meta(dir: &std::path::Path) -> Value {
    let text = std::fs::read_to_string(dir.join("meta.json")).expect("meta.json");
    serde_json::from_str(&text).expect("meta json")
}

fn events(dir: &std::path::Path) -> Vec<Value> {
    std::fs::read_to_string(dir.join("events.jsonl"))
        .expect("events")
        .lines()
        .map(|l| serde_json::from_str(l).expect("event json"))
        .collect()
}

#[test]
fn a_recording_started_after_the_hello_names_the_device_the_locked_protocol_and_session_time() {
    let tmp = tempfile::tempdir().expect("tmp");
    let board = Board::new(&[0, 1, 2]);
    let mut m = Armcap::spawn(
        &[
            "monitor",
            "--headless",
            "--port",
            &board.path,
            "--protocol",
            "auto",
        ],
        tmp.path(),
    );
    m.wait_stderr(1, |l| l.contains("connected to"));
    board.start();
    m.wait_report(|v| v["link"]["state"] == "connected" && samples(v) > 300);
    let dir = tmp.path().join("rec");
    m.say(&format!("record start {}", dir.display()));
    m.wait_stderr(1, |l| l.contains("recording to"));
    m.wait_report(|v| v["recording"]["written"].as_u64().is_some_and(|w| w > 100));
    m.say("marker lift");
    let said = m.wait_stderr(1, |l| l.contains("lift at"));
    let logged: f64 = said
        .split("lift at ")
        .nth(1)
        .and_then(|r| r.trim_end_matches(" s").parse().ok())
        .unwrap_or_else(|| panic!("no time in {said:?}"));
    // The marker is stamped when the command arrives. Before stopping, let a second of samples
    // after it reach the file (counted from a report made after the marker), so the recording
    // spans it however a loaded machine schedules the threads.
    let written = |v: &Value| v["recording"]["written"].as_u64().unwrap_or(0);
    let after = m.wait_report(|v| v["t"].as_f64().is_some_and(|t| t > logged));
    let base = written(&after);
    m.wait_report(|v| written(v) > base + 300);
    m.say("record stop");
    m.wait_stderr(1, |l| l.contains("recording stopped"));
    m.say("quit");
    let (status, _, log) = m.finish();
    assert!(status.success(), "{log:#?}");

    let meta = meta(&dir);
    assert_eq!(meta["device"]["firmware"], FIRMWARE, "{meta}");
    assert_eq!(meta["protocol"], "frame", "the locked protocol, not auto");
    let marker = events(&dir)
        .into_iter()
        .find(|e| e["kind"] == "marker")
        .expect("a marker event");
    let recorded = marker["t"].as_f64().expect("t");
    assert!(
        (recorded - logged).abs() <= 0.005,
        "log says {logged} s, events.jsonl {recorded} s"
    );
    // Session time: the samples around the marker have the same clock.
    let rows = armcap::recording::session::Session::open(&dir)
        .expect("open")
        .samples()
        .expect("rows");
    let (first, last) = (rows[0].t_s, rows[rows.len() - 1].t_s);
    assert!(
        first <= recorded && recorded <= last,
        "{first} ≤ {recorded} ≤ {last}"
    );
}

#[test]
fn a_recording_started_before_the_hello_learns_the_device_and_protocol_from_it() {
    let tmp = tempfile::tempdir().expect("tmp");
    let board = Board::new(&[0, 1, 2]);
    let dir = tmp.path().join("rec");
    let d = dir.to_str().expect("utf-8");
    let mut m = Armcap::spawn(&["record", "--port", &board.path, "-o", d], tmp.path());
    m.wait_stderr(1, |l| l.contains("connected to"));
    let before = meta(&dir);
    assert_eq!(before["device"], Value::Null, "no HELLO yet: {before}");
    assert_eq!(before["protocol"], "auto");
    board.start();
    m.wait_report(|v| v["recording"]["written"].as_u64().is_some_and(|w| w > 300));
    m.say("quit");
    let (status, _, log) = m.finish();
    assert!(status.success(), "{log:#?}");
    let after = meta(&dir);

    assert_eq!(after["device"]["firmware"], FIRMWARE, "{after}");
    assert_eq!(after["protocol"], "frame");
    // Everything else in it is as it was written at the start.
    let mut rest = after.clone();
    rest["device"] = Value::Null;
    rest["protocol"] = "auto".into();
    assert_eq!(rest, before);
    assert!(!dir.join(".meta.json.tmp").exists());
    // The replay decodes with the locked protocol and finds the samples.
    let s = armcap::recording::session::Session::open(&dir).expect("open");
    let decoded = armcap::engine::offline::session_samples(&s).expect("decode");
    assert_eq!(decoded.len(), s.samples().expect("rows").len());
}

#[test]
fn record_start_and_stop_in_quick_succession_give_one_session_each() {
    let tmp = tempfile::tempdir().expect("tmp");
    let mut m = Armcap::spawn(&["monitor", "--headless", "--port", "sim"], tmp.path());
    m.wait_stderr(1, |l| l.contains("connected to"));
    // All at once: the stops are not confirmed yet when the next start comes.
    m.say("record start\nrecord stop\nrecord start\nrecord stop\nrecord start\nrecord stop");
    m.wait_stderr(3, |l| l.contains("recording stopped"));
    m.say("record start\nrecord start\nrecord start");
    m.wait_stderr(1, |l| l.contains("recording to"));
    m.wait_stderr(2, |l| l.contains("already recording"));
    m.say("quit");
    let (status, _, log) = m.finish();
    assert!(status.success(), "{log:#?}");
    let bad: Vec<_> = log
        .iter()
        .filter(|l| l.contains("already contains") || l.contains("cannot record"))
        .collect();
    assert!(bad.is_empty(), "{bad:#?}");
    let mut dirs: Vec<_> = std::fs::read_dir(tmp.path().join("recordings"))
        .expect("recordings")
        .map(|e| e.expect("entry").path())
        .collect();
    dirs.sort();
    assert_eq!(dirs.len(), 4, "{dirs:#?}");
    for d in &dirs {
        let s = armcap::recording::session::Session::open(d).expect("a session");
        assert!(s.summary.is_some(), "{} closed cleanly", d.display());
        assert_eq!(events(d)[0]["kind"], "start", "{}", d.display());
    }
}
