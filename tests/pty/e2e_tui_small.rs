//! End to end on small terminals and with operator mistakes: the real binary in a real
//! pseudo-terminal. `l` swaps the log in at 80×24, every sensor keeps a row at 40×12, `t` with
//! independent headings asks before it captures, a stock teapot sketch on a real pty says that
//! the other segments need the armcap firmware, and a replay's footer offers the replay keys.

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
