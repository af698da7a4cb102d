//! Shared by the tests that run the real binary against a fake board: a device streaming frame
//! protocol at its own pace on a pseudo-terminal (HELLO first, some or all sensors), and the
//! binary as a child with its stdout (JSON lines), stderr (messages) and stdin (commands).

use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use armcap::protocol::frame::{RawSampleFrame, encode_hello, encode_sample};
use armcap::protocol::{DeviceInfo, SensorInfo};
use serde_json::Value;

use super::pty::{self, pty};

/// How long any one wait may take (debug build, shared machine).
pub const WAIT: Duration = Duration::from_secs(60);
/// The fake board's firmware string (what its HELLO says).
pub const FIRMWARE: &str = "armcap-fake 2.1";
/// Rounds per second the board streams (one sample per streaming sensor each).
const ROUNDS_PER_S: f64 = 100.0;

/// The HELLO of a board with sensors 0, 1, 2 at 100 Hz.
pub fn device_info() -> DeviceInfo {
    DeviceInfo {
        firmware: FIRMWARE.into(),
        sensors: (0..3)
            .map(|id| SensorInfo {
                id,
                imu: 1,
                mag: 0,
                rate_hz: ROUNDS_PER_S as u16,
                accel_lsb_per_g: 16384.0,
                gyro_lsb_per_dps: 16.4,
                mag_lsb_per_gauss: 0.0,
                lpf_cutoff_hz: 0.0,
                slot: None,
            })
            .collect(),
    }
}

/// A board streaming on the device side of a pty until dropped.
pub struct Board {
    /// Path the host opens.
    pub path: String,
    stop: Arc<AtomicBool>,
    /// The board has started streaming (a HELLO went out).
    go: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    _host: serialport::TTYPort,
}

impl Board {
    /// A board that, once [`Board::start`] is called, sends a HELLO and then rounds of samples of
    /// `sensors` at 100 Hz of device time, paced by the wall clock.
    pub fn new(sensors: &'static [u8]) -> Board {
        let (mut master, path, host) = pty();
        let stop = Arc::new(AtomicBool::new(false));
        let go = Arc::new(AtomicBool::new(false));
        let (s, g) = (Arc::clone(&stop), Arc::clone(&go));
        let thread = std::thread::spawn(move || {
            while !g.load(Ordering::Relaxed) {
                if s.load(Ordering::Relaxed) {
                    return;
                }
                std::thread::park_timeout(Duration::from_millis(20));
            }
            stream(&mut master, sensors, &s);
        });
        Board {
            path,
            stop,
            go,
            thread: Some(thread),
            _host: host,
        }
    }

    /// Start streaming (HELLO first).
    pub fn start(&self) {
        self.go.store(true, Ordering::Relaxed);
        if let Some(t) = &self.thread {
            t.thread().unpark();
        }
    }
}

impl Drop for Board {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

/// HELLO, then rounds paced at [`ROUNDS_PER_S`] until `stop`.
fn stream(port: &mut serialport::TTYPort, sensors: &[u8], stop: &AtomicBool) {
    let mut out = vec![0];
    let mut link_seq: u16 = 0;
    encode_hello(link_seq, &device_info(), &mut out);
    let started = Instant::now();
    let mut k: u32 = 0;
    while !stop.load(Ordering::Relaxed) {
        let due = (started.elapsed().as_secs_f64() * ROUNDS_PER_S) as u32;
        while k <= due {
            for &id in sensors {
                link_seq = link_seq.wrapping_add(1);
                let a = f64::from(k) * 0.01 + f64::from(id);
                let q = [a.cos(), a.sin() * 0.6, a.sin() * 0.8, 0.0];
                let f = RawSampleFrame {
                    sensor_id: id,
                    sample_seq: k as u16,
                    t_us: k.wrapping_mul(10_000) + u32::from(id) * 100,
                    quat: Some(q.map(|x| (x * 16384.0).round() as i16)),
                    ..RawSampleFrame::default()
                };
                encode_sample(link_seq, &f, &mut out);
            }
            k += 1;
        }
        match port.write_all(&out) {
            Ok(()) => out.clear(),
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(_) => return,
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The binary as a child, its output lines as they come.
pub struct Armcap {
    /// The process.
    pub child: Child,
    /// Its stdin (commands), until closed.
    pub stdin: Option<ChildStdin>,
    /// Report lines.
    pub reports: Receiver<Value>,
    /// Other stdout lines (the final `recorded` line).
    pub stderr: Receiver<String>,
    /// Stderr lines seen so far.
    pub log: Vec<String>,
    /// Every stdout line seen so far.
    pub stdout_seen: Vec<Value>,
}

impl Armcap {
    /// Start `armcap ARGS` in `cwd`.
    pub fn spawn(args: &[&str], cwd: &std::path::Path) -> Armcap {
        let mut child = pty::spawn(
            Command::new(env!("CARGO_BIN_EXE_armcap"))
                .args(args)
                .current_dir(cwd)
                .env("XDG_CONFIG_HOME", cwd)
                .env("XDG_DATA_HOME", cwd)
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped()),
        )
        .expect("start armcap");
        let stdin = child.stdin.take();
        let (otx, orx) = channel();
        let stdout = child.stdout.take().expect("stdout");
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let v: Value = serde_json::from_str(&line)
                    .unwrap_or_else(|e| panic!("not JSON: {line:?}: {e}"));
                if otx.send(v).is_err() {
                    return;
                }
            }
        });
        let (etx, erx) = channel();
        let stderr = child.stderr.take().expect("stderr");
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if etx.send(line).is_err() {
                    return;
                }
            }
        });
        Armcap {
            child,
            stdin,
            reports: orx,
            stderr: erx,
            log: Vec::new(),
            stdout_seen: Vec::new(),
        }
    }

    /// Send one stdin line.
    pub fn say(&mut self, line: &str) {
        let stdin = self.stdin.as_mut().expect("stdin open");
        writeln!(stdin, "{line}").expect("write stdin");
        stdin.flush().expect("flush stdin");
    }

    /// Wait for `n` stderr lines (counting from now) that satisfy `pred`; returns the last.
    pub fn wait_stderr(&mut self, n: usize, pred: impl Fn(&str) -> bool) -> String {
        let deadline = Instant::now() + WAIT;
        let mut seen = 0;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = self
                .stderr
                .recv_timeout(left)
                .unwrap_or_else(|e| panic!("waited in vain ({e}); stderr: {:#?}", self.log));
            self.log.push(line.clone());
            if pred(&line) {
                seen += 1;
                if seen == n {
                    return line;
                }
            }
        }
    }

    /// Wait for a report line that satisfies `pred`.
    pub fn wait_report(&mut self, pred: impl Fn(&Value) -> bool) -> Value {
        let deadline = Instant::now() + WAIT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let v = self.reports.recv_timeout(left).unwrap_or_else(|e| {
                panic!(
                    "no such report ({e}); last: {:?}; stderr: {:#?}",
                    self.stdout_seen.last(),
                    self.log
                )
            });
            self.stdout_seen.push(v.clone());
            if pred(&v) {
                return v;
            }
        }
    }

    /// Close stdin, wait for the exit; returns the status, every remaining stdout line and all
    /// of stderr.
    pub fn finish(mut self) -> (std::process::ExitStatus, Vec<Value>, Vec<String>) {
        drop(self.stdin.take());
        let deadline = Instant::now() + WAIT;
        let status = loop {
            if let Some(s) = self.child.try_wait().expect("wait") {
                break s;
            }
            assert!(Instant::now() < deadline, "armcap did not exit");
            std::thread::park_timeout(Duration::from_millis(20));
        };
        self.stdout_seen.extend(self.reports.try_iter());
        // The reader threads end with the pipes; take what they had.
        while let Ok(l) = self.stderr.recv_timeout(Duration::from_secs(5)) {
            self.log.push(l);
        }
        (status, self.stdout_seen, self.log)
    }
}

/// Total samples of a report line over every sensor.
pub fn samples(v: &Value) -> u64 {
    v["sensors"].as_object().map_or(0, |m| {
        m.values().filter_map(|s| s["samples"].as_u64()).sum()
    })
}
