//! `armcap simulate --pty` serves the simulator on a real pseudo-terminal that the acquisition
//! thread reads like a board: clean frames, three sensors at the requested rate. A monitor
//! that connects after the simulator has been streaming for a while (the pty full, frames
//! dropped) counts what was buffered as a backlog: no loss, the rate at nominal.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use serde_json::Value;

use armcap::acquisition::health::HealthTracker;
use armcap::acquisition::{self, AcquisitionSettings, Event, PortSpec};

use crate::support::pty;

/// Samples each sensor must deliver (1.5 s at the requested 50 Hz).
const SAMPLES: u64 = 75;
/// How long they may take (debug build, loaded machine); the simulator runs longer.
const WAIT: Duration = Duration::from_secs(60);

#[test]
fn simulate_pty_streams_clean_frames_at_the_requested_rate() {
    let mut child = pty::spawn(
        Command::new(env!("CARGO_BIN_EXE_armcap"))
            .args(["simulate", "--pty", "--rate", "50", "--duration", "120"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null()),
    )
    .expect("start armcap simulate");
    let mut first = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut first)
        .expect("path line");
    let path = first.trim().to_string();
    assert!(path.starts_with("/dev/"), "{path:?}");

    let (tx, rx) = channel();
    let settings = AcquisitionSettings::new(PortSpec::Serial(path.into()));
    let epoch = settings.epoch;
    let handle = acquisition::spawn(settings, tx).expect("spawn");
    let mut health = HealthTracker::default();
    // Until every sensor has delivered its share, however long a loaded machine takes.
    let enough = |h: &HealthTracker| {
        (0..3).all(|id| {
            h.sensor(id, epoch.elapsed().as_secs_f64())
                .is_some_and(|s| s.samples >= SAMPLES)
        })
    };
    let deadline = Instant::now() + WAIT;
    while !enough(&health) {
        let ev = rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .expect("samples from every sensor before the deadline");
        health.on_event(&ev, epoch.elapsed().as_secs_f64());
        if matches!(ev, Event::Link(acquisition::LinkState::Disconnected { .. })) {
            panic!("lost the simulator's pty: {ev:?}");
        }
    }
    assert!(handle.shutdown());
    let pid = child.id().to_string();
    let _ = pty::status(Command::new("kill").args(["-TERM", &pid]));
    assert!(
        child.wait().expect("wait").success(),
        "SIGTERM is a clean exit"
    );

    let link = health.link().expect("stats").stats;
    assert_eq!(
        (link.crc_errors, link.framing_errors, link.parse_errors),
        (0, 0, 0)
    );
    assert_eq!(link.lost_frames, 0);
    for id in 0..3 {
        let s = health
            .sensor(id, epoch.elapsed().as_secs_f64())
            .expect("sensor");
        let r = s.device_rate_hz.expect("device rate");
        assert!((45.0..=55.0).contains(&r), "sensor {id}: {r} Hz");
        assert_eq!((s.lost, s.invalid), (0, 0));
    }
}

/// The lines of a child's stream, as they come.
fn lines(stream: impl std::io::Read + Send + 'static) -> Receiver<String> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                return;
            }
        }
    });
    rx
}

/// Wait (at most [`WAIT`]) for a line satisfying `done`; returns it.
fn wait_line(rx: &Receiver<String>, what: &str, done: impl Fn(&str) -> bool) -> String {
    let deadline = Instant::now() + WAIT;
    let mut seen = Vec::new();
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(l) if done(&l) => return l,
            Ok(l) => seen.push(l),
            Err(e) => panic!("no {what} ({e}); lines: {seen:?}"),
        }
    }
}

/// SIGTERM `child` and check it exits cleanly.
fn stop(mut child: Child) {
    let pid = child.id().to_string();
    let _ = pty::status(Command::new("kill").args(["-TERM", &pid]));
    assert!(child.wait().expect("wait").success(), "SIGTERM: clean exit");
}

/// The simulator's rate in the backlog test, Hz.
const NOMINAL_HZ: f64 = 100.0;

/// Each sensor of a report line: (name, samples, lost, backlog, rate_hz).
fn sensors(line: &Value) -> Vec<(String, u64, u64, u64, f64)> {
    let map = line["sensors"].as_object().expect("sensors");
    map.iter()
        .map(|(k, s)| {
            let n = |key: &str| s[key].as_u64().unwrap_or_else(|| panic!("{key}: {s}"));
            let f = |key: &str| s[key].as_f64().unwrap_or_else(|| panic!("{key}: {s}"));
            (
                k.clone(),
                n("samples"),
                n("lost"),
                n("backlog"),
                f("rate_hz"),
            )
        })
        .collect()
}

#[test]
fn a_monitor_connecting_to_a_running_simulator_counts_the_backlog_apart_not_as_loss() {
    let mut sim = pty::spawn(
        Command::new(env!("CARGO_BIN_EXE_armcap"))
            .args(["simulate", "--pty", "--rate", "100", "--duration", "300"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    )
    .expect("start armcap simulate");
    let path = wait_line(
        &lines(sim.stdout.take().expect("stdout")),
        "pty path",
        |_| true,
    );
    // Nobody reads: the pty fills, the simulator keeps 16 KiB more, then drops whole frames.
    let sim_err = lines(sim.stderr.take().expect("stderr"));
    wait_line(&sim_err, "the simulator dropping frames", |l| {
        l.contains("nobody is reading")
    });
    let scratch = tempfile::tempdir().expect("scratch dir");
    let mut monitor = pty::spawn(
        Command::new(env!("CARGO_BIN_EXE_armcap"))
            .args(["monitor", "--headless", "--port", path.trim()])
            .current_dir(scratch.path())
            .stdout(Stdio::piped())
            .stderr(Stdio::null()),
    )
    .expect("start armcap monitor");
    let reports = lines(monitor.stdout.take().expect("stdout"));
    // Three seconds of live stream after the backlog, however long a loaded machine takes.
    let mut seen = Vec::new();
    while seen
        .last()
        .is_none_or(|l: &Value| sensors(l).iter().any(|(_, n, _, b, _)| n - b < 300))
    {
        let l = wait_line(&reports, "a report line", |_| true);
        seen.push(serde_json::from_str::<Value>(&l).expect("JSON"));
    }
    stop(monitor);
    stop(sim);
    let last = seen.last().expect("a line");
    assert_eq!(last["link"]["lost_frames"], 0, "{}", last["link"]);
    assert!(
        last["link"]["backlog_lost_frames"].as_u64() > Some(0),
        "{}",
        last["link"]
    );
    for (name, samples, lost, backlog, _) in sensors(last) {
        assert_eq!(lost, 0, "{name}: {last}");
        assert!(backlog > 0 && backlog < samples, "{name}: {last}");
    }
    // Every line: a rate within 2 % of nominal (no spike, no dip); no loss once the backlog
    // is known (the connection's first 0.3 s of real time decide it).
    for line in &seen {
        for (name, samples, lost, backlog, rate) in sensors(line) {
            if samples > 0 {
                assert!(
                    (rate - NOMINAL_HZ).abs() <= 0.02 * NOMINAL_HZ,
                    "{name}: {line}"
                );
            }
            assert!(backlog == 0 || lost == 0, "{name}: {line}");
        }
    }
}
