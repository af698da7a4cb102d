//! End to end on small terminals and with operator mistakes: the real binary in a real
//! pseudo-terminal. `l` swaps the log in at 80×24, every sensor keeps a row at 40×12, `t` with
//! independent headings asks before it captures, a stock teapot sketch on a real pty says that
//! the other segments need the armcap firmware, a replay's footer offers the replay keys, and a
//! replay of the TUI's own recording keeps position, speed, pause and end in the header.

use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::support::pty;
use crate::support::tui_pty::TuiPty;

/// How long any one step may take (debug build, loaded machine).
const WAIT: Duration = Duration::from_secs(40);

/// Quit with `q` and check the terminal came back.
fn quit(mut tui: TuiPty) {
    tui.press(b"q");
    let end = tui.finish(WAIT);
    assert!(end.status.success(), "exit status {:?}", end.status);
    assert!(!end.alternate_screen, "alternate screen left on");
}

#[test]
fn at_80x24_l_swaps_the_log_in_for_the_figure_and_back() {
    let mut tui = TuiPty::spawn(80, 24, &["--port", "sim"], None);
    tui.wait_for("T-pose reference", WAIT);
    tui.press(b"l");
    let swapped = tui.wait_for("log (l hides)", WAIT);
    assert!(!swapped.contains("T-pose reference"), "{swapped}");
    tui.press(b"l");
    let back = tui.wait_for("T-pose reference", WAIT);
    assert!(!back.contains("log (l hides)"), "{back}");
    quit(tui);
}

#[test]
fn at_40x12_every_sensor_keeps_a_row() {
    let tui = TuiPty::spawn(40, 12, &["--port", "sim"], None);
    tui.wait_until("a row per sensor", WAIT, |t| {
        ["torso", "upper_arm", "forearm"]
            .iter()
            .all(|s| t.lines().any(|l| l.contains(s) && l.contains(" Hz")))
    });
    quit(tui);
}

#[test]
fn t_with_independent_headings_asks_first() {
    let mut tui = TuiPty::spawn(80, 24, &["--port", "sim"], None);
    tui.wait_for("connected", WAIT);
    tui.press(b"t");
    tui.wait_for("t: T-pose only anyway", WAIT);
    tui.press(b"\x1b");
    tui.wait_until("the question to close", WAIT, |t| {
        !t.contains("T-pose only anyway")
    });
    tui.press(b"t");
    tui.wait_for("t: T-pose only anyway", WAIT);
    tui.press(b"t");
    tui.wait_for("Get into the T-pose", WAIT);
    quit(tui);
}

#[test]
fn a_stock_teapot_sketch_says_the_other_segments_need_the_armcap_firmware() {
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
    let tui = TuiPty::spawn(80, 24, &["--port", &path, "--protocol", "teapot"], None);
    let text = tui.wait_for("the others need the armcap firmware", WAIT);
    assert!(text.contains("connected teapot"), "{text}");
    quit(tui);
    stop.store(true, Ordering::Relaxed);
    writer.join().expect("writer");
}

#[test]
fn a_replay_footer_offers_the_replay_keys() {
    let dir = tempfile::tempdir().expect("tempdir");
    let session = dir.path().join("s");
    let recorded = pty::output(
        std::process::Command::new(env!("CARGO_BIN_EXE_armcap"))
            .args(["record", "--port", "sim", "--duration", "2", "-o"])
            .arg(&session),
    )
    .expect("armcap record");
    assert!(recorded.status.success(), "{recorded:?}");
    let replay = session.to_str().expect("utf-8 path");
    let tui = TuiPty::spawn(80, 24, &["--replay", replay], None);
    let text = tui.wait_for("p pause", WAIT);
    let footer = text.lines().last().unwrap_or_default();
    for k in ["+/- speed", "]/[ seek", "n/b markers", "? help", "q quit"] {
        assert!(footer.contains(k), "{k}: {footer}");
    }
    quit(tui);
}

#[test]
fn a_config_that_maps_only_the_torso_says_why_there_are_no_angles_and_c_is_refused() {
    let config = "[[sensor]]\nid = 0\nsegment = \"torso\"\n";
    let mut tui = TuiPty::spawn(80, 24, &["--port", "sim"], Some(config));
    // The other two streams are shown and counted, not dropped.
    tui.wait_until("the explanation and the unmapped count", WAIT, |t| {
        t.contains("nothing mapped to upper_arm, forearm") && t.contains("2 unmapped")
    });
    tui.press(b"c");
    tui.wait_for(
        "not calibrating: nothing mapped to upper_arm, forearm",
        WAIT,
    );
    quit(tui);
}

/// The playhead field of a header line: position and end, s (`12.3/75.4 s ×1, paused`).
fn playhead(header: &str) -> Option<(f64, f64)> {
    header.split(" │ ").find_map(|f| {
        let (shown, rest) = f.trim().split_once(' ')?;
        if !rest.starts_with("s ×") {
            return None;
        }
        let (at, end) = shown.split_once('/')?;
        Some((at.parse().ok()?, end.parse().ok()?))
    })
}

#[test]
fn at_80x24_a_replay_of_the_tuis_own_recording_shows_position_speed_pause_and_end() {
    let work = tempfile::tempdir().expect("tempdir");
    // Recorded as an operator does: `r`, a few seconds, `r`, into `recordings/session-<UTC>`.
    let mut live = TuiPty::spawn_in(work.path(), 80, 24, &["--port", "sim"]);
    live.wait_for("connected", WAIT);
    live.press(b"r");
    live.wait_for("● REC 00:04", WAIT);
    live.press(b"r");
    live.wait_until("the recording to stop", WAIT, |t| !t.contains("● REC"));
    quit(live);
    let names: Vec<String> = std::fs::read_dir(work.path().join("recordings"))
        .expect("recordings/")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        names.len() == 1 && names[0].starts_with("session-20"),
        "{names:?}"
    );
    let session = format!("recordings/{}", names[0]);
    let mut tui = TuiPty::spawn_in(work.path(), 80, 24, &["--replay", &session]);
    let header = |t: &str| t.lines().next().unwrap_or_default().to_string();
    let text = tui.wait_until("the playhead in the header", WAIT, |t| {
        playhead(&header(t)).is_some()
    });
    let top = header(&text);
    assert!(
        top.contains("…/session-20") && top.contains(" s ×1"),
        "the path shortened, the playhead and speed kept: {top}"
    );
    let (at, end) = playhead(&top).expect("playhead");
    assert!(at <= end && end > 3.5, "{top}");
    tui.press(b"p");
    tui.wait_until("paused in the header", WAIT, |t| {
        header(t).contains(", paused")
    });
    tui.press(b"+");
    tui.wait_until("×2 in the header", WAIT, |t| header(t).contains(" s ×2"));
    tui.press(b"p");
    let text = tui.wait_until("the end in the header", WAIT, |t| {
        header(t).contains(", end") && !header(t).contains("paused")
    });
    let (at, end) = playhead(&header(&text)).expect("playhead");
    assert!((at - end).abs() < 0.05, "{}", header(&text));
    quit(tui);
}
