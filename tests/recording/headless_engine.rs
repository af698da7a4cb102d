//! The headless monitor and `record` are the session engine without a screen: driven only by
//! stdin, `armcap monitor --headless` calibrates the built-in simulated subject and reports the
//! angles (keys in their documented order, `sim_angles` beside them; with `--arms both`, each
//! arm's under `arms.right` / `arms.left`); `--osc` streams every output frame from the headless
//! monitor and from `record`.

use std::io::{BufRead, BufReader, Write};
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use serde_json::Value;

/// Deadline for a guided calibration of the simulated subject on a loaded machine.
const CALIBRATION_DEADLINE: Duration = Duration::from_secs(90);
/// Deadline for a process to exit after `quit` or its duration.
const EXIT_DEADLINE: Duration = Duration::from_secs(30);
/// The repository's configuration (the documented defaults), so no user file interferes.
const CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config.toml");

fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start armcap")
}

/// A channel of a pipe's lines, read on their own thread.
fn lines(r: impl std::io::Read + Send + 'static) -> Receiver<String> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for l in BufReader::new(r).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                return;
            }
        }
    });
    rx
}

/// Wait for the child to exit by itself; kill it and fail if it does not.
fn wait_exit(child: &mut Child) -> std::process::ExitStatus {
    let until = Instant::now() + EXIT_DEADLINE;
    loop {
        if let Some(st) = child.try_wait().expect("wait") {
            return st;
        }
        if Instant::now() > until {
            let _ = child.kill();
            panic!("armcap did not exit");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The top-level keys of a report line, in the order they appear in its text.
fn key_order(line: &str) -> Vec<&'static str> {
    const KEYS: [&str; 11] = [
        "\"t\":",
        "\"link\":",
        "\"sensors\":",
        "\"calibration\":",
        "\"angles\":",
        "\"filter\":",
        "\"heading_correction\":",
        "\"sim_angles\":",
        "\"recording\":",
        "\"setup\":",
        "\"warnings\":",
    ];
    let mut at: Vec<(usize, &str)> = KEYS
        .iter()
        .filter_map(|k| Some((line.find(k)?, *k)))
        .collect();
    at.sort_unstable();
    at.into_iter().map(|(_, k)| k).collect()
}

#[test]
fn stdin_alone_calibrates_the_simulated_subject_and_angles_follow_the_truth() {
    let mut child = spawn(&["monitor", "--headless", "--config", CONFIG, "--port", "sim"]);
    let out = lines(child.stdout.take().expect("stdout"));
    let err = lines(child.stderr.take().expect("stderr"));
    let mut stdin = child.stdin.take().expect("stdin");
    let first = out.recv_timeout(Duration::from_secs(30)).expect("a report");
    let v: Value = serde_json::from_str(&first).expect("JSON");
    assert_eq!(v["calibration"]["state"], "none");
    assert!(v["angles"].is_null(), "no angles before a calibration");
    assert_eq!(
        key_order(&first),
        [
            "\"t\":",
            "\"link\":",
            "\"sensors\":",
            "\"calibration\":",
            "\"angles\":",
            "\"filter\":",
            "\"heading_correction\":",
            "\"sim_angles\":",
            "\"recording\":",
            "\"setup\":",
            "\"warnings\":"
        ],
        "documented key order: {first}"
    );
    writeln!(stdin, "calibrat").expect("stdin");
    let mut seen = Vec::new();
    while !seen
        .last()
        .is_some_and(|e: &String| e.contains("unknown command `calibrat`"))
    {
        let e = err
            .recv_timeout(Duration::from_secs(30))
            .unwrap_or_else(|_| panic!("no error for the unknown line: {seen:?}"));
        seen.push(e);
    }
    writeln!(stdin, "calibrate").expect("stdin");
    let until = Instant::now() + CALIBRATION_DEADLINE;
    let (mut running, mut calibrated) = (false, None);
    while calibrated.is_none() {
        assert!(Instant::now() < until, "no calibration in time");
        let Ok(l) = out.recv_timeout(Duration::from_secs(5)) else {
            continue;
        };
        let v: Value = serde_json::from_str(&l).expect("JSON");
        let c = &v["calibration"];
        if c["state"] == "running" {
            running = true;
            assert!(
                c["prompt"].as_str().is_some(),
                "the prompt while running: {l}"
            );
        }
        if c["state"] == "calibrated" && !v["angles"].is_null() {
            calibrated = Some(v);
        }
    }
    assert!(running, "the calibration was seen running");
    let v = calibrated.expect("calibrated");
    assert_eq!(v["calibration"]["kind"], "T+N");
    // Two more reports, each compared with the simulator's truth beside it.
    for _ in 0..2 {
        let l = out.recv_timeout(Duration::from_secs(10)).expect("report");
        let v: Value = serde_json::from_str(&l).expect("JSON");
        for k in ["shoulder_elevation", "elbow_flexion"] {
            let got = v["angles"][k].as_f64().expect("angle");
            let want = v["sim_angles"][k].as_f64().expect("truth");
            assert!(
                (got - want).abs() < 3.0,
                "{k}: {got} vs truth {want} in {l}"
            );
        }
    }
    writeln!(stdin, "quit").expect("stdin");
    assert!(wait_exit(&mut child).success());
}

/// `/armcap/angles` datagrams received within `secs`: their first argument, t.
fn angle_times(sock: &UdpSocket, secs: f64) -> Vec<f32> {
    let mut buf = [0u8; 1500];
    let mut ts = Vec::new();
    let until = Instant::now() + Duration::from_secs_f64(secs);
    while Instant::now() < until {
        let Ok((n, _)) = sock.recv_from(&mut buf) else {
            continue;
        };
        let addr = b"/armcap/angles\0\0";
        // Address (16 bytes padded), type tags ",ffffff\0" (8), then t as big-endian f32.
        if n >= 28 && buf[..16] == *addr {
            ts.push(f32::from_be_bytes([buf[24], buf[25], buf[26], buf[27]]));
        }
    }
    ts
}

fn check_osc(args: &[&str]) {
    let sock = UdpSocket::bind("127.0.0.1:0").expect("bind");
    sock.set_read_timeout(Some(Duration::from_millis(200)))
        .expect("timeout");
    let target = sock.local_addr().expect("addr").to_string();
    let mut all: Vec<&str> = args.to_vec();
    all.extend(["--config", CONFIG, "--port", "sim", "--calibrate", "guided"]);
    all.extend(["--osc", &target]);
    let mut child = spawn(&all);
    // Nothing is calibrated for the first seconds; then frames at the sensor rate.
    let until = Instant::now() + CALIBRATION_DEADLINE;
    let mut ts = Vec::new();
    while ts.is_empty() && Instant::now() < until {
        ts = angle_times(&sock, 0.5);
    }
    assert!(!ts.is_empty(), "{args:?}: no OSC angles");
    let ts = angle_times(&sock, 2.0);
    let _ = child.kill();
    let _ = child.wait();
    assert!(ts.len() >= 100, "{args:?}: {} frames in 2 s", ts.len());
    assert!(ts.windows(2).all(|w| w[1] > w[0]), "{args:?}: t increases");
    let span = ts[ts.len() - 1] - ts[0];
    let rate = (ts.len() - 1) as f32 / span;
    assert!(
        (rate - 100.0).abs() < 1.0,
        "{args:?}: {rate} frames/s of session time"
    );
}

#[test]
fn osc_streams_every_frame_from_the_headless_monitor() {
    check_osc(&["monitor", "--headless"]);
}

#[test]
fn osc_streams_every_frame_from_record() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    let dir = dir.to_str().expect("utf8 path");
    check_osc(&["record", "-o", dir]);
}

/// The first report of `out` with both arms calibrated and angled, within the deadline.
fn both_arms_calibrated(out: &Receiver<String>) -> Value {
    let until = Instant::now() + CALIBRATION_DEADLINE;
    loop {
        assert!(
            Instant::now() < until,
            "no calibration of both arms in time"
        );
        let Ok(l) = out.recv_timeout(Duration::from_secs(5)) else {
            continue;
        };
        let v: Value = serde_json::from_str(&l).expect("JSON");
        let angled = ["right", "left"]
            .iter()
            .all(|s| !v["arms"][s]["angles"].is_null());
        if v["calibration"]["state"] == "calibrated" && angled {
            return v;
        }
    }
}

#[test]
fn with_both_arms_the_headless_monitor_reports_each_arm_beside_its_truth() {
    let mut child = spawn(&[
        "monitor",
        "--headless",
        "--config",
        CONFIG,
        "--port",
        "sim",
        "--arms",
        "both",
        "--calibrate",
        "guided",
    ]);
    let out = lines(child.stdout.take().expect("stdout"));
    let mut stdin = child.stdin.take().expect("stdin");
    let v = both_arms_calibrated(&out);
    let sensors: Vec<&String> = v["sensors"].as_object().expect("sensors").keys().collect();
    assert_eq!(sensors.len(), 5, "five boards: {sensors:?}");
    assert!(
        v["angles"].is_null() && v["sim_angles"].is_null(),
        "per arm only"
    );
    for _ in 0..2 {
        let l = out.recv_timeout(Duration::from_secs(10)).expect("report");
        let v: Value = serde_json::from_str(&l).expect("JSON");
        for side in ["right", "left"] {
            let a = &v["arms"][side];
            for k in ["shoulder_elevation", "elbow_flexion"] {
                let got = a["angles"][k].as_f64().expect("angle");
                let want = a["sim_angles"][k].as_f64().expect("truth");
                assert!(
                    (got - want).abs() < 3.0,
                    "{side} {k}: {got} vs truth {want} in {l}"
                );
            }
        }
    }
    writeln!(stdin, "quit").expect("stdin");
    assert!(wait_exit(&mut child).success());
}
