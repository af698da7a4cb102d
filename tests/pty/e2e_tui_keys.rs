//! Keys and the terminal as an operator meets them, the real binary in a real pseudo-terminal:
//! `b` while a replay plays just after a marker goes to the one before; `M` is refused in a
//! replay; the 80-column footer keeps `m` while recording; a terminal that hangs up ends the
//! TUI with one line, not two I/O errors.

use std::io::Read;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use armcap::recording::session::SessionEvent;
use portable_pty::{CommandBuilder, PtySize, native_pty_system};

use crate::support::tui_pty::TuiPty;
use crate::support::{pty, synthetic};

/// How long any one step may take (debug build, loaded machine).
const WAIT: Duration = Duration::from_secs(60);
/// Markers of the recorded session, session seconds.
const MARKERS: [f64; 2] = [1.0, 2.5];

/// A 6 s recording of the simulated subject with [`MARKERS`].
fn session_with_markers(dir: &std::path::Path) {
    let events: Vec<_> = MARKERS
        .iter()
        .map(|&t| {
            let label = format!("m{t}");
            (t, SessionEvent::Marker { label })
        })
        .collect();
    synthetic::record_sim(dir, 6.0, &events);
}

/// The playhead in a replay's header (`… 2.7/6.0 s ×0.125`).
fn playhead(screen: &str) -> Option<f64> {
    let line = screen.lines().find(|l| l.contains(" s ×"))?;
    let at = line.split(" s ×").next()?.rsplit(' ').next()?;
    at.split('/').next()?.parse().ok()
}

/// Wait until the replay's playhead satisfies `done`; returns it.
fn wait_playhead(tui: &TuiPty, what: &str, done: impl Fn(f64) -> bool) -> f64 {
    let text = tui.wait_until(what, WAIT, |t| playhead(t).is_some_and(&done));
    playhead(&text).expect("a playhead")
}

fn quit(mut tui: TuiPty) {
    tui.press(b"q");
    let end = tui.finish(WAIT);
    assert!(end.status.success(), "exit status {:?}", end.status);
    assert!(!end.alternate_screen, "alternate screen left on");
}

#[test]
fn b_just_after_a_marker_goes_to_the_one_before() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    session_with_markers(&dir);
    let d = dir.to_str().expect("utf-8");
    // At ×0.125 a session second is 8 s of wall time: room for a loaded machine.
    let mut tui = TuiPty::spawn(200, 50, &["--replay", d, "--speed", "0.125"], None);
    wait_playhead(&tui, "the replay playing", |_| true);
    tui.press(b"n");
    wait_playhead(&tui, "the first marker", |t| t >= MARKERS[0]);
    tui.press(b"n");
    wait_playhead(&tui, "the second marker", |t| t >= MARKERS[1]);
    // 0.7 s after the marker: before, `b` went back to this same marker (2.5).
    let at = wait_playhead(&tui, "0.7 s after it", |t| t >= MARKERS[1] + 0.7);
    assert!(at < MARKERS[1] + 1.4, "pressed too late: {at}");
    tui.press(b"b");
    let back = wait_playhead(&tui, "a jump back", |t| t < MARKERS[1]);
    assert!(
        back < MARKERS[0] + 0.5,
        "the first marker, not the second: {back}"
    );
    quit(tui);
}

#[test]
fn the_magnetometer_calibration_is_refused_in_a_replay() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    session_with_markers(&dir);
    let d = dir.to_str().expect("utf-8");
    let mut tui = TuiPty::spawn(200, 50, &["--replay", d, "--speed", "0.125"], None);
    wait_playhead(&tui, "the replay playing", |_| true);
    tui.press(b"M");
    // Before: it started, and never finished once the replay had ended.
    let text = tui.wait_for("the magnetometer calibration needs the live sensors", WAIT);
    assert!(!text.contains("turn each sensor slowly"), "{text}");
    quit(tui);
}

#[test]
fn the_80_column_footer_keeps_the_marker_key_while_recording() {
    let mut tui = TuiPty::spawn(80, 24, &["--port", "sim"], None);
    let before = tui.wait_for("connected", WAIT);
    let footer = before.lines().last().unwrap_or_default().to_string();
    assert!(!footer.contains("m marker"), "{footer}");
    tui.press(b"r");
    // Before: `m` dropped for lack of room, though it is the key that matters now.
    let text = tui.wait_until("REC and the marker key", WAIT, |t| {
        t.contains("● REC") && t.lines().last().is_some_and(|l| l.contains("m marker"))
    });
    let footer = text.lines().last().unwrap_or_default();
    for k in ["r rec", "? help", "q quit"] {
        assert!(footer.contains(k), "{k}: {footer}");
    }
    tui.press(b"r");
    tui.wait_until("the recording to stop", WAIT, |t| !t.contains("● REC"));
    quit(tui);
}

#[test]
fn a_terminal_that_hangs_up_ends_the_tui_with_one_line() {
    let home = tempfile::tempdir().expect("tmp");
    let errors = home.path().join("stderr.txt");
    let size = PtySize {
        rows: 24,
        cols: 80,
        pixel_width: 0,
        pixel_height: 0,
    };
    let pair = {
        let _fds = pty::lock_fds();
        native_pty_system().openpty(size).expect("openpty")
    };
    // Stderr to a file: the terminal it would go to is about to vanish.
    let script = format!(
        "exec '{}' monitor --port sim 2>'{}'",
        env!("CARGO_BIN_EXE_armcap"),
        errors.display()
    );
    let mut cmd = CommandBuilder::new("sh");
    cmd.args(["-c", &script]);
    cmd.env("TERM", "xterm-256color");
    cmd.env("XDG_CONFIG_HOME", home.path());
    cmd.cwd(home.path());
    let mut child = pair.slave.spawn_command(cmd).expect("spawn");
    drop(pair.slave);
    let mut reader = pair.master.try_clone_reader().expect("reader");
    let parser = Arc::new(Mutex::new(vt100::Parser::new(24, 80, 0)));
    let stop = Arc::new(AtomicBool::new(false));
    let pump = {
        let (parser, stop) = (Arc::clone(&parser), Arc::clone(&stop));
        // Reads until told to stop, then drops its end of the terminal with the rest.
        std::thread::spawn(move || {
            let mut buf = [0u8; 8192];
            while !stop.load(Ordering::Relaxed) {
                match reader.read(&mut buf) {
                    Ok(0) | Err(_) => return,
                    Ok(n) => parser.lock().expect("parser").process(&buf[..n]),
                }
            }
        })
    };
    let started = Instant::now();
    while !parser
        .lock()
        .expect("parser")
        .screen()
        .contents()
        .contains("connected")
    {
        assert!(started.elapsed() < WAIT, "the TUI never drew");
        std::thread::sleep(Duration::from_millis(20));
    }
    // The terminal window closes: every handle on its master side goes.
    stop.store(true, Ordering::Relaxed);
    pump.join().expect("pump");
    drop(pair.master);
    let started = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        assert!(
            started.elapsed() < WAIT,
            "armcap did not exit on the hang-up"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let err = std::fs::read_to_string(&errors).expect("stderr");
    assert!(!status.success(), "{err}");
    // Before: `Failed to show the cursor: Input/output error` and `armcap: drawing:
    // Input/output error`.
    assert!(err.lines().count() <= 1, "{err}");
    assert!(!err.contains("Input/output error"), "{err}");
    assert!(!err.contains("os error"), "{err}");
}
