//! Latency tool (harness = false): simulator wire bytes written into a real pseudo-terminal,
//! read by the acquisition thread, through the session engine (the monitor's own
//! [`LiveSession`]); how long until each write is visible.
//!
//! Four consumers of the same kind of stream (3 sensors × 200 Hz, raw channels, host-9d
//! fusion, calibrated so the arm and its angles are computed):
//! - `raw-pty`: baseline of the same run: a thread doing blocking reads on the pty and only
//!   decoding, so the operating system's and the shared machine's share is visible;
//! - `event`: the engine is pumped as soon as an event arrives (acquisition + channel + fusion +
//!   calibration apply + kinematics + output frames): the floor of what the monitor can achieve;
//! - `frame`: the TUI loop's schedule: the engine is pumped once per 30 fps frame, then the view
//!   model is refreshed, so the wait for the next frame is included;
//! - `headless`: the release binary `armcap monitor --headless` on the pty; a write counts as
//!   visible at the first JSON line whose sample counts include it (lines come once a second).
//!
//! Latency of a write = time from just before `write` on the pty master until its last sample
//! is visible. Prints median, p90, p99 and max per consumer. Run: `cargo bench --bench latency`
//! (`-- --secs N` to change the measured time per consumer; `-- --skip-headless`).
//! Owns nothing in the library.

#[path = "support/live.rs"]
mod live;

use std::io::{BufRead, BufReader, Write};

use serialport::SerialPort as _;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use armcap::acquisition::{self, AcquisitionSettings, PortSpec};
use armcap::app::App;
use armcap::config::Config;
use armcap::engine::live::LiveSession;
use armcap::engine::{Engine, EngineCommand, EngineOptions};
use armcap::fusion::Mode;
use armcap::pipeline::CalibrationRequest;
use armcap::protocol::frame::{FrameDecoder, decode_cues};
use armcap::protocol::{Decoder, Message};
use armcap::sim::Simulator;

/// Sensors and rate of the measured stream.
const SENSORS: u8 = 3;
/// Per-sensor rate, Hz.
const RATE_HZ: f64 = 200.0;
/// Period of the writer (one write per period, like a USB host polling a device), s.
const WRITE_PERIOD_S: f64 = 0.005;
/// UI frame period at 30 fps, s.
const FRAME_S: f64 = 1.0 / 30.0;
/// Default measured time per consumer, s.
const DEFAULT_SECS: f64 = 8.0;
/// Stream before the calibration is requested, s.
const SETTLE_S: f64 = 1.0;
/// Give up waiting for the calibration after this long, s.
const CALIBRATION_TIMEOUT_S: f64 = 30.0;
/// Percentiles reported.
const PERCENTILES: [(f64, &str); 3] = [(0.5, "median"), (0.9, "p90"), (0.99, "p99")];
/// The release binary, for the headless consumer.
const RELEASE_BIN: &str = "target/release/armcap";
/// Milliseconds per second.
const MS_PER_S: f64 = 1e3;

/// One write to the pty: when, and the total samples written so far including it.
#[derive(Clone, Copy)]
struct Write_ {
    at: Instant,
    total: u64,
}

/// The device side: writes the simulator's stream into the pty master in real time until
/// `stop`, following the calibration cues the monitor writes back to the port. Returns the
/// writes it made.
fn spawn_writer(
    cfg: &Config,
    mut master: serialport::TTYPort,
    stop: Arc<AtomicBool>,
) -> JoinHandle<Vec<Write_>> {
    let mut sim = Simulator::new(cfg.simulator.clone());
    std::thread::spawn(move || {
        let mut counter = FrameDecoder::new();
        let (mut bytes, mut msgs, mut writes) = (Vec::new(), Vec::new(), Vec::new());
        let (period, start) = (Duration::from_secs_f64(WRITE_PERIOD_S), Instant::now());
        let mut total = 0u64;
        for tick in 1u32.. {
            let due = start + period * tick;
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
            if stop.load(Ordering::Relaxed) {
                break;
            }
            let mut back = [0u8; 256];
            if let Ok(n) = std::io::Read::read(&mut master, &mut back) {
                for cue in decode_cues(&back[..n]) {
                    sim.cue(sim.time_s(), cue);
                }
            }
            bytes.clear();
            sim.advance(WRITE_PERIOD_S, &mut bytes);
            counter.feed(&bytes, &mut msgs);
            total += msgs
                .drain(..)
                .filter(|m| matches!(m, Message::Sample(_)))
                .count() as u64;
            let at = Instant::now();
            if master.write_all(&bytes).is_err() {
                break;
            }
            writes.push(Write_ { at, total });
        }
        writes
    })
}

/// When the consumer had seen how many samples (monotonic in both).
type Visible = Vec<(u64, Instant)>;

/// The app side of one run: the session engine on the acquisition thread reading `path`, and
/// the view model, exactly as the monitor runs them.
struct Consumer {
    session: LiveSession,
    app: App,
}

impl Consumer {
    /// Samples the engine has taken so far.
    fn seen(&self) -> u64 {
        let now = self.session.now_s();
        self.session
            .engine
            .health()
            .snapshot(now)
            .sensors
            .iter()
            .map(|s| s.samples)
            .sum()
    }

    /// Event-driven: pump as soon as anything arrives; visible after each pump.
    fn run_events(&mut self, until: Instant, measure: bool) -> Visible {
        let mut vis = Vec::new();
        while Instant::now() < until {
            let _ = self.session.pump(until);
            if measure {
                vis.push((self.seen(), Instant::now()));
            }
        }
        vis
    }

    /// Frame-scheduled, as the TUI loop: sleep to the next frame, pump, refresh.
    fn run_frames(&mut self, until: Instant) -> Visible {
        let (mut vis, frame) = (Vec::new(), Duration::from_secs_f64(FRAME_S));
        let mut next = Instant::now();
        while next < until {
            std::thread::sleep(next.saturating_duration_since(Instant::now()));
            let _ = self.session.pump(Instant::now());
            let now_s = self.session.now_s();
            self.app.refresh(&self.session.engine.status(now_s));
            vis.push((self.seen(), Instant::now()));
            next = (next + frame).max(Instant::now());
        }
        vis
    }

    /// Run the stream until the guided calibration has completed.
    fn calibrate(&mut self) -> bool {
        self.run_events(Instant::now() + Duration::from_secs_f64(SETTLE_S), false);
        let req = EngineCommand::Calibrate(CalibrationRequest::Guided);
        self.session.command(req);
        let give_up = Instant::now() + Duration::from_secs_f64(CALIBRATION_TIMEOUT_S);
        while self.session.engine.calibration().is_none() && Instant::now() < give_up {
            self.run_events(Instant::now() + Duration::from_millis(50), false);
        }
        self.session.engine.calibration().is_some()
    }
}

/// Latency of each write (ms), measured against what the consumer saw.
fn latencies(writes: &[Write_], vis: &Visible) -> Vec<f64> {
    let mut out = Vec::new();
    let mut j = 0;
    for w in writes {
        while j < vis.len() && vis[j].0 < w.total {
            j += 1;
        }
        match vis.get(j) {
            Some(&(_, at)) if at >= w.at && vis[0].0 < w.total => {
                out.push(at.duration_since(w.at).as_secs_f64() * MS_PER_S);
            }
            _ => {}
        }
    }
    out
}

/// Print one consumer's statistics.
fn report(name: &str, mut ms: Vec<f64>) {
    if ms.is_empty() {
        println!("{name:<10} no measurements");
        return;
    }
    ms.sort_by(f64::total_cmp);
    let pick = |p: f64| ms[((ms.len() - 1) as f64 * p).round() as usize];
    let cols: Vec<String> = PERCENTILES
        .iter()
        .map(|&(p, label)| format!("{label} {:8.3} ms", pick(p)))
        .collect();
    let max = ms.last().copied().unwrap_or(f64::NAN);
    println!(
        "{name:<10} n {:5}  {}  max {max:8.3} ms",
        ms.len(),
        cols.join("  ")
    );
}

/// Which consumer to run.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Events,
    Frames,
}

/// Baseline: read the pty directly and only decode; returns its latencies in ms.
fn run_raw(cfg: &Config, secs: f64) -> Result<Vec<f64>, String> {
    let (master, path, slave) = pty()?;
    let mut port = serialport::new(path.as_str(), acquisition::DEFAULT_BAUD)
        .timeout(acquisition::DEFAULT_READ_TIMEOUT)
        .open_native()
        .map_err(|e| format!("{path}: {e}"))?;
    let stop = Arc::new(AtomicBool::new(false));
    let writer = spawn_writer(cfg, master, Arc::clone(&stop));
    let (mut decoder, mut msgs, mut buf) = (FrameDecoder::new(), Vec::new(), [0u8; 4096]);
    let (mut vis, mut seen) = (Vec::new(), 0u64);
    let until = Instant::now() + Duration::from_secs_f64(secs);
    while Instant::now() < until {
        let Ok(n) = std::io::Read::read(&mut port, &mut buf) else {
            continue;
        };
        decoder.feed(&buf[..n], &mut msgs);
        seen += msgs
            .drain(..)
            .filter(|m| matches!(m, Message::Sample(_)))
            .count() as u64;
        vis.push((seen, Instant::now()));
    }
    stop.store(true, Ordering::Relaxed);
    let writes = writer.join().map_err(|_| "writer thread failed")?;
    drop(slave);
    Ok(latencies(&writes, &vis))
}

/// Run one in-process consumer over a fresh pty; returns its latencies in ms.
fn run_in_process(cfg: &Config, kind: Kind, secs: f64) -> Result<Vec<f64>, String> {
    let (master, path, slave) = pty()?;
    let epoch = Instant::now();
    let mut settings = AcquisitionSettings::new(PortSpec::Serial(path.into()));
    settings.epoch = epoch;
    let (tx, rx) = mpsc::channel();
    let acq = acquisition::spawn(settings, tx).map_err(|e| e.to_string())?;
    let stop = Arc::new(AtomicBool::new(false));
    let writer = spawn_writer(cfg, master, Arc::clone(&stop));
    let engine = Engine::new(cfg, EngineOptions::default());
    let mut c = Consumer {
        session: LiveSession::new(engine, acq, rx, epoch),
        app: App::new(cfg, "pty".into()),
    };
    let calibrated = c.calibrate();
    let until = Instant::now() + Duration::from_secs_f64(secs);
    let vis = match kind {
        Kind::Events => c.run_events(until, true),
        Kind::Frames => c.run_frames(until),
    };
    stop.store(true, Ordering::Relaxed);
    let _ = c.session.shutdown(Duration::from_millis(200));
    let writes = writer.join().map_err(|_| "writer thread failed")?;
    drop(slave);
    if !calibrated {
        return Err("the guided calibration did not finish".into());
    }
    Ok(latencies(&writes, &vis))
}

/// A fresh pty: (master, slave path, slave handle to keep open), both close-on-exec copies.
fn pty() -> Result<(serialport::TTYPort, String, serialport::TTYPort), String> {
    let (master, slave) = serialport::TTYPort::pair().map_err(|e| format!("pty: {e}"))?;
    let path = slave.name().ok_or("pty without a name")?;
    let master = master.try_clone_native().map_err(|e| e.to_string())?;
    let slave = slave.try_clone_native().map_err(|e| e.to_string())?;
    Ok((master, path, slave))
}

/// Total samples in one headless JSON line, if it is one.
fn samples_in(line: &str) -> Option<u64> {
    let v: serde_json::Value = serde_json::from_str(line).ok()?;
    let sensors = v.get("sensors")?.as_object()?;
    Some(
        sensors
            .values()
            .filter_map(|s| s.get("samples")?.as_u64())
            .sum(),
    )
}

/// The release binary headless on a fresh pty; returns its latencies in ms.
fn run_headless(cfg: &Config, secs: f64) -> Result<Vec<f64>, String> {
    let (master, path, slave) = pty()?;
    let duration = format!("{:.1}", secs + 1.0);
    let mut child = Command::new(RELEASE_BIN)
        .args([
            "monitor",
            "--headless",
            "--protocol",
            "frame",
            "--port",
            &path,
        ])
        .args(["--duration", &duration])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| format!("{RELEASE_BIN}: {e} (run `cargo build --release` first)"))?;
    let stdout = child.stdout.take().ok_or("no stdout")?;
    let stop = Arc::new(AtomicBool::new(false));
    let writer = spawn_writer(cfg, master, Arc::clone(&stop));
    let mut vis = Vec::new();
    for line in BufReader::new(stdout).lines().map_while(Result::ok) {
        if let Some(n) = samples_in(&line) {
            vis.push((n, Instant::now()));
        }
    }
    stop.store(true, Ordering::Relaxed);
    let _ = child.wait();
    let writes = writer.join().map_err(|_| "writer thread failed")?;
    drop(slave);
    Ok(latencies(&writes, &vis))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let secs = args
        .iter()
        .position(|a| a == "--secs")
        .and_then(|i| args.get(i + 1)?.parse().ok())
        .unwrap_or(DEFAULT_SECS);
    let cfg = live::config(SENSORS, RATE_HZ, Mode::Host9d);
    println!(
        "latency: {SENSORS} sensors x {RATE_HZ} Hz, host-9d, write every {} ms, {secs} s each",
        WRITE_PERIOD_S * MS_PER_S
    );
    match run_raw(&cfg, secs) {
        Ok(ms) => report("raw-pty", ms),
        Err(e) => println!("raw-pty    failed: {e}"),
    }
    for (kind, name) in [(Kind::Events, "event"), (Kind::Frames, "frame")] {
        match run_in_process(&cfg, kind, secs) {
            Ok(ms) => report(name, ms),
            Err(e) => println!("{name:<10} failed: {e}"),
        }
    }
    if !args.iter().any(|a| a == "--skip-headless") {
        match run_headless(&cfg, secs) {
            Ok(ms) => report("headless", ms),
            Err(e) => println!("headless   failed: {e}"),
        }
    }
}
