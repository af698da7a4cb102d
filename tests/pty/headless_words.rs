//! What the headless monitor and `record` say on stderr, through the real binary with stdin
//! commands as an operator types them: every reply once, in stdin commands rather than TUI
//! keys; a heading reset says how far the headings moved; a stock teapot stream gets the
//! firmware warning; `record -o DIR` keeps DIR for the later sessions of the run and its
//! summary names every one; `record -o FILE` says a session is a directory; `mag` is refused
//! in a replay.

use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::support::board::Armcap;
use crate::support::pty;

/// TUI key hints that must never reach stderr, where commands are typed, not keys.
const KEY_HINTS: [&str; 7] = [
    "(r)",
    "(c)",
    "(Esc)",
    "press c",
    "press h",
    "Enter keeps",
    "with c (",
];

/// Stderr lines that are `line` (after `armcap: `).
fn count(log: &[String], line: &str) -> usize {
    log.iter()
        .filter(|l| l.strip_prefix("armcap: ") == Some(line))
        .count()
}

fn no_key_hints(log: &[String]) {
    for l in log {
        for k in KEY_HINTS {
            assert!(!l.contains(k), "`{k}` in `{l}`; stderr: {log:#?}");
        }
    }
}

#[test]
fn replies_are_printed_once_and_name_stdin_commands() {
    let tmp = tempfile::tempdir().expect("tmp");
    let mut a = Armcap::spawn(&["monitor", "--headless", "--port", "sim"], tmp.path());
    a.wait_stderr(1, |l| l.contains("output frames at"));
    a.say("marker");
    a.wait_stderr(1, |l| l.contains("a marker goes into a recording"));
    a.say("undo");
    a.wait_stderr(1, |l| l.contains("nothing to undo"));
    a.say("record start rec");
    a.wait_stderr(1, |l| l.contains("recording to rec"));
    a.say("marker");
    a.wait_stderr(1, |l| l.contains("marker 1 at"));
    a.say("record stop");
    a.wait_stderr(1, |l| l.contains("recording stopped: rec"));
    a.say("assign");
    a.wait_stderr(1, |l| l.contains("sensor assignment started"));
    a.say("calibrate");
    a.wait_stderr(1, |l| l.contains("the sensor assignment is running"));
    // The simulated subject follows the assignment's cues.
    let learnt = a.wait_stderr(1, |l| l.contains("sensor assignment learnt"));
    assert!(
        learnt.contains("(`assign confirm` keeps it, `assign cancel` discards it)"),
        "{learnt}"
    );
    a.say("quit");
    let (status, _, log) = a.finish();
    assert!(status.success(), "{log:#?}");
    let once = [
        "error: a marker goes into a recording: start one first (`record start`)",
        "error: nothing to undo",
        "recording to rec",
        "stopping the recording rec",
        "error: the sensor assignment is running: let it finish or cancel it (`cancel`)",
    ];
    for line in once {
        assert_eq!(count(&log, line), 1, "`{line}` once; stderr: {log:#?}");
    }
    for said in [
        "marker 1 at",
        "recording stopped: rec",
        "connected to simulator",
    ] {
        let n = log.iter().filter(|l| l.contains(said)).count();
        assert_eq!(n, 1, "`{said}` once; stderr: {log:#?}");
    }
    // Before: the log's line and the reply both (`calibration: nothing to undo`, then
    // `error: nothing to undo`), and `(r)`, `(Esc)`, `Enter keeps it`.
    assert!(
        !log.iter()
            .any(|l| l.contains("calibration: nothing to undo"))
    );
    no_key_hints(&log);
}

#[test]
fn a_heading_reset_says_how_far_each_heading_moved() {
    let tmp = tempfile::tempdir().expect("tmp");
    // The built-in defaults: board DMP quaternions, independent headings.
    let mut a = Armcap::spawn(&["monitor", "--headless", "--port", "sim"], tmp.path());
    a.wait_stderr(1, |l| l.contains("output frames at"));
    a.say("calibrate");
    a.wait_stderr(1, |l| l.contains("calibration: T+N"));
    a.say("heading-reset");
    let done = a.wait_stderr(1, |l| l.contains("calibration: heading reset"));
    // Before: `heading reset, sensors' headings differ by 155.6°` (the boards' own headings).
    assert!(
        done.contains("headings moved") && done.contains("(torso/upper arm/forearm)"),
        "{done}"
    );
    assert!(!done.contains("differ by"), "{done}");
    a.say("quit");
    let (status, _, log) = a.finish();
    assert!(status.success(), "{log:#?}");
    assert!(
        !log.iter().any(|l| l.contains("disagree on heading")),
        "{log:#?}"
    );
}

#[test]
fn a_stock_teapot_stream_gets_the_firmware_warning_not_check_its_wiring() {
    let (mut device, path, _keep) = pty::pty();
    let stop = Arc::new(AtomicBool::new(false));
    let writer = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            let mut counter = 0u8;
            while !stop.load(Ordering::Relaxed) {
                let mut bytes = Vec::new();
                armcap::protocol::teapot::encode_packet([16384, 0, 0, 0], 0, counter, &mut bytes);
                counter = counter.wrapping_add(1);
                // A full buffer (nobody reading yet) times out; the next packet tries again.
                let _ = device.write_all(&bytes);
                std::thread::sleep(Duration::from_millis(10));
            }
        })
    };
    let tmp = tempfile::tempdir().expect("tmp");
    let args = [
        "monitor",
        "--headless",
        "--port",
        &path,
        "--protocol",
        "teapot",
    ];
    let mut a = Armcap::spawn(&args, tmp.path());
    let warning = a.wait_stderr(1, |l| l.contains("has sent nothing"));
    // As the TUI's sensors pane says it; before: `check its wiring and the [[sensor]] id map`.
    assert!(
        warning.contains("one sensor on this teapot stream: the others need the armcap firmware"),
        "{warning}"
    );
    assert!(!warning.contains("check its wiring"), "{warning}");
    let report = a.wait_report(|r| r["warnings"].as_array().is_some_and(|w| !w.is_empty()));
    let first = report["warnings"][0].as_str().unwrap_or_default();
    assert!(
        first.contains("the others need the armcap firmware"),
        "{report}"
    );
    a.say("quit");
    let (status, _, log) = a.finish();
    stop.store(true, Ordering::Relaxed);
    writer.join().expect("writer");
    assert!(status.success(), "{log:#?}");
}

#[test]
fn record_keeps_its_directory_for_later_sessions_and_names_every_one() {
    let tmp = tempfile::tempdir().expect("tmp");
    let mut a = Armcap::spawn(&["record", "--port", "sim", "-o", "take"], tmp.path());
    a.wait_stderr(1, |l| l.contains("output frames at"));
    a.say("record stop");
    a.wait_stderr(1, |l| l.contains("recording stopped: take"));
    a.say("record start");
    // Before: `recording to recordings/session-…`.
    a.wait_stderr(1, |l| l.contains("recording to take-2"));
    a.wait_report(|r| r["recording"]["written"].as_u64() > Some(100));
    a.say("quit");
    let (status, lines, log) = a.finish();
    assert!(status.success(), "{log:#?}");
    let last = lines.last().expect("the summary line");
    assert_eq!(last["recorded"], "take-2", "{last}");
    let dirs: Vec<&str> = last["sessions"]
        .as_array()
        .expect("every session")
        .iter()
        .filter_map(|s| s["dir"].as_str())
        .collect();
    assert_eq!(dirs, ["take", "take-2"], "{last}");
    for d in dirs {
        let s = armcap::recording::session::Session::open(&tmp.path().join(d)).expect(d);
        assert!(s.summary.is_some(), "{d} closed cleanly");
    }
    assert!(!tmp.path().join("recordings").exists());
}

#[test]
fn record_into_a_file_says_a_session_is_a_directory() {
    let tmp = tempfile::tempdir().expect("tmp");
    let file = tmp.path().join("afile");
    std::fs::write(&file, "mine").expect("file");
    let f = file.to_str().expect("utf-8");
    let under = format!("{f}/sub");
    for (out, says) in [
        (
            f,
            format!("{f} is a file: a session is a directory of its own"),
        ),
        (
            under.as_str(),
            format!("{under}: {f} is a file, so no session directory can be made in it"),
        ),
        (
            "/dev/null",
            "/dev/null is not a directory: a session is a directory of its own".to_string(),
        ),
    ] {
        let o = pty::output(
            std::process::Command::new(env!("CARGO_BIN_EXE_armcap"))
                .args(["record", "--port", "sim", "--duration", "1", "-o", out])
                .current_dir(tmp.path())
                .env("XDG_CONFIG_HOME", tmp.path()),
        )
        .expect("run");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{out}: {err}");
        // Before: `cannot record: afile: File exists (os error 17)`.
        assert!(err.contains(&says), "{out}: {err}");
        assert!(!err.contains("os error"), "{out}: {err}");
    }
    assert_eq!(std::fs::read_to_string(&file).expect("kept"), "mine");
}

#[test]
fn the_magnetometer_calibration_is_refused_in_a_headless_replay() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    crate::support::synthetic::record_sim(&dir, 3.0, &[]);
    let d = dir.to_str().expect("utf-8");
    let args = ["monitor", "--headless", "--replay", d, "--speed", "0.125"];
    let mut a = Armcap::spawn(&args, tmp.path());
    a.wait_stderr(1, |l| l.contains("connected to replay"));
    a.say("mag");
    let refused = a.wait_stderr(1, |l| l.contains("magnetometer"));
    // Before: `magnetometer calibration started`, and it never finished after the end.
    assert!(
        refused.contains("error: the magnetometer calibration needs the live sensors"),
        "{refused}"
    );
    a.say("quit");
    let (status, _, log) = a.finish();
    assert!(status.success(), "{log:#?}");
}
