//! End to end: the real binary in a real pseudo-terminal, on the simulator. Press `c`, wait for
//! the guided calibration to finish, freeze the display, compare the joint angles on screen with
//! the simulator's truth shown beside them, quit with `q`, and check the terminal was restored.

use std::time::Duration;

use crate::support::tui_pty::TuiPty;

const COLS: u16 = 120;
const ROWS: u16 = 40;

/// (measured, truth) of each valid angle row in the joint-angle pane.
fn angle_rows(screen: &str) -> Vec<(String, f64, f64)> {
    let names = [
        "shoulder plane",
        "shoulder elevation",
        "shoulder rotation",
        "elbow flexion",
        "forearm rotation",
    ];
    let mut out = Vec::new();
    for line in screen.lines() {
        for name in names {
            let Some(rest) = line.split(name).nth(1) else {
                continue;
            };
            let fields: Vec<&str> = rest.split_whitespace().collect();
            // "<value>°  <min> … <max>  <truth>": an invalid value ends in '?' instead of '°'.
            let Some(value) = fields.first().and_then(|v| v.strip_suffix('°')) else {
                continue;
            };
            let truth = fields
                .get(4)
                .and_then(|t| t.trim_end_matches('│').parse::<f64>().ok());
            if let (Ok(v), Some(t)) = (value.parse::<f64>(), truth) {
                out.push((name.to_string(), v, t));
            }
        }
    }
    out
}

/// How long any one step may take (debug build, loaded machine).
const WAIT: Duration = Duration::from_secs(40);
/// The subject has moved on when some joint's truth differs by this much from the last frame
/// compared, degrees: each comparison is then of a different pose.
const MOVED_DEG: f64 = 5.0;

/// The simulator's truth column: (angle, truth) of each valid angle row.
fn truths(screen: &str) -> Vec<(String, f64)> {
    angle_rows(screen)
        .into_iter()
        .map(|(name, _, t)| (name, t))
        .collect()
}

/// Some angle on both screens moved by more than [`MOVED_DEG`].
fn moved(before: &[(String, f64)], after: &[(String, f64)]) -> bool {
    before.iter().any(|(name, b)| {
        after
            .iter()
            .any(|(n, a)| n == name && (a - b).abs() > MOVED_DEG)
    })
}

/// The header line (the one naming the calibration; it also carries `FROZEN`).
fn header(screen: &str) -> Option<&str> {
    screen.lines().find(|l| l.contains("cal T+N"))
}

#[test]
fn guided_calibration_on_the_simulator_reads_the_truth_then_quits_cleanly() {
    let config = concat!("--config=", env!("CARGO_MANIFEST_DIR"), "/config.toml");
    let mut tui = TuiPty::spawn(COLS, ROWS, &[config], None);
    tui.wait_for("uncalibrated: press c", WAIT);
    tui.wait_for("connected", WAIT);
    tui.press(b"c");
    tui.wait_for("Get into the T-pose", WAIT);
    let calibrated = tui.wait_until("the calibration and its angles", WAIT, |t| {
        t.contains("cal T+N") && !truths(t).is_empty()
    });
    let mut last = truths(&calibrated);
    // The subject resumes its script; compare several frozen frames, each of a new pose, with
    // the truth.
    let mut compared = 0;
    for _ in 0..4 {
        tui.wait_until("the subject to move on", WAIT, |t| {
            !t.contains("FROZEN") && moved(&last, &truths(t))
        });
        tui.press(b" ");
        let frozen = tui.wait_for("FROZEN", WAIT);
        // The frame that showed FROZEN may still be arriving (the header is drawn first). The
        // header's "… s ago" changes while frozen: once a later frame has redrawn it, the
        // frozen frame is on screen whole.
        let first = header(&frozen);
        let text = tui.wait_until("a frame after the frozen one", WAIT, |t| {
            t.contains("FROZEN") && header(t) != first
        });
        for (name, measured, truth) in angle_rows(&text) {
            let err = (measured - truth).abs();
            assert!(
                err < 2.0,
                "{name}: screen {measured}°, simulator truth {truth}°\n{text}"
            );
            compared += 1;
        }
        last = truths(&text);
        tui.press(b" ");
    }
    assert!(compared >= 12, "compared only {compared} angles");
    tui.press(b"q");
    let end = tui.finish(WAIT);
    assert!(end.status.success(), "exit status {:?}", end.status);
    assert!(!end.alternate_screen, "alternate screen left on");
    assert!(!end.cursor_hidden, "cursor left hidden");
}
