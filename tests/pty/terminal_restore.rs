//! The TUI binary in a real pseudo-terminal (portable-pty + vt100, as in `e2e_tui.rs`):
//! once it is drawing (alternate screen on, cursor hidden), SIGTERM or SIGHUP must leave the
//! terminal restored — main screen, cursor visible — and exit with status 1 ("stopped by …"
//! on stderr, which the pty shows), quickly and without a panic message. `armcap record` stopped
//! by SIGTERM or SIGHUP closes its session cleanly (summary written, nothing dropped).
//!
//! A panic in a worker thread (the acquisition thread running a simulator configured to crash,
//! `simulator.faults.crash_after_s`) must also restore the terminal and exit non-zero.

use std::time::{Duration, Instant};

use crate::support::pty;
use crate::support::tui_pty::TuiPty;

const COLS: u16 = 100;
const ROWS: u16 = 30;
/// How long the TUI may take to draw its first frame (debug build, loaded machine).
const START_TIMEOUT: Duration = Duration::from_secs(20);
/// How long it may take to restore and exit after the signal (loaded machine).
const EXIT_TIMEOUT: Duration = Duration::from_secs(20);
/// Sample rows `armcap record` must have on disk before it is signalled (~0.3 s of data).
const ROWS_BEFORE_SIGNAL: usize = 100;
/// When the crashing simulator panics, simulated (= wall) time.
const CRASH_AFTER: Duration = Duration::from_secs(2);

/// Run the TUI on the simulator, send `signal` once it draws, return (exit code, screen text,
/// alternate screen still on, cursor still hidden).
fn run_and_signal(signal: &str) -> (u32, String, bool, bool) {
    run_tui(&["monitor", "--port", "sim"], None, Some(signal))
}

/// Run the TUI with `args` (and config text `config`, if any); send `signal` once it draws,
/// or else wait for it to end by itself.
fn run_tui(args: &[&str], config: Option<&str>, signal: Option<&str>) -> (u32, String, bool, bool) {
    let tui = TuiPty::spawn(COLS, ROWS, args, config);
    tui.wait_for("connected", START_TIMEOUT);
    if let Some(signal) = signal {
        tui.signal(signal);
    }
    let end = tui.finish(EXIT_TIMEOUT + CRASH_AFTER);
    (
        end.status.exit_code(),
        end.text,
        end.alternate_screen,
        end.cursor_hidden,
    )
}

#[test]
fn a_panic_in_the_acquisition_thread_restores_the_terminal_and_exits_non_zero() {
    let config = format!(
        "[simulator.faults]\ncrash_after_s = {}\n",
        CRASH_AFTER.as_secs_f64()
    );
    let (code, text, alt, hidden) = run_tui(&["monitor", "--port", "sim"], Some(&config), None);
    assert!(!alt, "alternate screen left on:\n{text}");
    assert!(!hidden, "cursor left hidden:\n{text}");
    assert_ne!(code, 0, "exit code; screen:\n{text}");
    assert!(
        text.contains("acquisition thread stopped"),
        "reason on stderr:\n{text}"
    );
}

fn check(signal: &str) {
    let (code, text, alt, hidden) = run_and_signal(signal);
    assert!(!alt, "SIG{signal}: alternate screen left on:\n{text}");
    assert!(!hidden, "SIG{signal}: cursor left hidden:\n{text}");
    assert_eq!(code, 1, "SIG{signal}: exit code; screen:\n{text}");
    assert!(
        text.contains(&format!("stopped by SIG{signal}")),
        "SIG{signal}: reason on stderr:\n{text}"
    );
    assert!(!text.contains("panicked"), "SIG{signal}:\n{text}");
}

#[test]
fn sigterm_restores_the_terminal_and_exits_1() {
    check("TERM");
}

#[test]
fn sighup_restores_the_terminal_and_exits_1() {
    check("HUP");
}

/// `armcap record --port sim` stopped by `signal` once it has written for a while: the session
/// is closed cleanly (summary written, every sample row on disk is a decoded raw frame).
fn record_and_signal(signal: &str) {
    use armcap::recording::session::Session;
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("session");
    let mut child = pty::spawn(
        std::process::Command::new(env!("CARGO_BIN_EXE_armcap"))
            .args(["record", "--port", "sim", "-o"])
            .arg(&dir)
            .current_dir(tmp.path())
            .env("XDG_CONFIG_HOME", tmp.path())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null()),
    )
    .expect("spawn armcap record");
    // Signal once it has written for a while: rows on disk, not a guess at how long that takes.
    let start = Instant::now();
    let rows_before = loop {
        let rows = Session::open(&dir)
            .and_then(|s| s.samples())
            .map_or(0, |r| r.len());
        if rows > ROWS_BEFORE_SIGNAL {
            break rows;
        }
        assert!(
            start.elapsed() < START_TIMEOUT,
            "only {rows} sample rows on disk"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let pid = child.id().to_string();
    let sent = pty::status(std::process::Command::new("kill").args([&format!("-{signal}"), &pid]))
        .expect("kill");
    assert!(sent.success());
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        assert!(start.elapsed() < EXIT_TIMEOUT, "record ignored SIG{signal}");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(
        status.code().is_some(),
        "SIG{signal} must not kill record: {status:?}"
    );
    let s = Session::open(&dir).expect("session opens");
    let summary = s
        .summary
        .as_ref()
        .expect("clean-stop summary after the signal");
    assert_eq!(summary.dropped, 0, "{summary:?}");
    let rows = s.samples().expect("samples").len();
    assert!(
        rows >= rows_before,
        "{rows} rows after the stop, {rows_before} before"
    );
}

#[test]
fn sigterm_closes_a_recording_cleanly() {
    record_and_signal("TERM");
}

#[test]
fn sighup_closes_a_recording_cleanly() {
    record_and_signal("HUP");
}
