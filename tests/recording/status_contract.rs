//! The engine's one status is what every reader reads: the headless monitor's JSON line is
//! exactly that value serialised (the same keys, nested the same way, in the documented order),
//! and the TUI's view model is made from it (the committed snapshots pin that the screen did
//! not change). In-process the engine runs on the simulated subject with injected time; the
//! real binary runs the same subject in real time.

use std::process::Command;

use armcap::config::Config;
use serde_json::Value;

/// The documented top-level keys, in order (`docs/ACQUISITION.md`).
const KEYS: [&str; 11] = [
    "t",
    "link",
    "sensors",
    "calibration",
    "angles",
    "filter",
    "heading_correction",
    "sim_angles",
    "recording",
    "setup",
    "warnings",
];

/// Every key path of `v`, objects recursed into (arrays and scalars are leaves).
fn paths(v: &Value, prefix: &str, out: &mut Vec<String>) {
    if let Value::Object(m) = v {
        for (k, v) in m {
            let p = format!("{prefix}.{k}");
            out.push(p.clone());
            paths(v, &p, out);
        }
    }
}

/// The top-level keys of a JSON object line in the order they are written.
fn top_level_order(line: &str) -> Vec<String> {
    let (mut depth, mut in_string, mut escaped) = (0usize, false, false);
    let (mut keys, mut current, mut key_next) = (Vec::new(), String::new(), true);
    for c in line.chars() {
        if in_string {
            match c {
                _ if escaped => escaped = false,
                '\\' => escaped = true,
                '"' => {
                    in_string = false;
                    if depth == 1 && key_next {
                        keys.push(std::mem::take(&mut current));
                        key_next = false;
                    }
                }
                _ if depth == 1 && key_next => current.push(c),
                _ => {}
            }
            continue;
        }
        match c {
            '"' => in_string = true,
            '{' | '[' => depth += 1,
            '}' | ']' => depth -= 1,
            ',' if depth == 1 => key_next = true,
            _ => {}
        }
    }
    keys
}

/// The status of a calibrated, moving simulated subject, as JSON.
fn in_process_status() -> (String, Value) {
    let mut h = crate::support::harness::Harness::new(&Config::default());
    let done = h.calibrate();
    h.run_until(done + 2.0);
    let status = h.sim.engine.status(h.now_s);
    let line = serde_json::to_string(&status).expect("serialise");
    let value: Value = serde_json::from_str(&line).expect("parse");
    (line, value)
}

#[test]
fn the_status_serialises_with_the_documented_keys_in_order() {
    let (line, v) = in_process_status();
    assert_eq!(top_level_order(&line), KEYS);
    assert_eq!(v["calibration"]["state"], "calibrated");
    assert!(v["angles"]["shoulder_elevation"].is_number(), "{line}");
    assert_eq!(v["sensors"]["torso"]["state"], "ok", "{line}");
    assert_eq!(v["link"]["protocol"], "frame");
    // The view model comes from the same value: what the screen shows is what the JSON says.
    let mut h = crate::support::harness::Harness::new(&Config::default());
    let done = h.calibrate();
    h.run_until(done + 2.0);
    let status = h.sim.engine.status(h.now_s);
    let mut app = armcap::app::App::new(&Config::default(), "simulator".into());
    app.refresh(&status);
    let angles = app.arm().angles.clone().expect("angles on screen");
    let json = status.angles.expect("angles in the status");
    assert_eq!(angles.readings[3].value_deg, json.elbow_flexion);
    assert_eq!(app.sensors.len(), 3);
    for (row, s) in app.sensors.iter().zip(status.sensors.values()) {
        assert_eq!(
            (row.id, row.rate_hz),
            (s.id, s.rate_hz),
            "one rate for both readers"
        );
    }
}

#[test]
fn the_headless_line_is_the_serialised_status() {
    let tmp = tempfile::tempdir().expect("tmp");
    let o = Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args([
            "monitor",
            "--headless",
            "--port",
            "sim",
            "--calibrate",
            "guided",
            "--duration",
            "14",
        ])
        .env("ARMCAP_NO_USER_CONFIG", "1")
        .current_dir(tmp.path())
        .output()
        .expect("run the headless monitor");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let last = stdout.lines().last().expect("a report line");
    assert_eq!(top_level_order(last), KEYS, "{last}");
    let binary: Value = serde_json::from_str(last).expect("JSON");
    assert_eq!(binary["calibration"]["state"], "calibrated", "{last}");
    let (_, ours) = in_process_status();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    paths(&binary, "", &mut a);
    paths(&ours, "", &mut b);
    // The simulator's probe exists only in the binary (the in-process harness has none).
    a.retain(|p| !p.starts_with(".sim_angles."));
    b.retain(|p| !p.starts_with(".sim_angles."));
    assert_eq!(a, b, "the binary prints the status and nothing else");
}
