//! Fault injection through a real pseudo-terminal against the real binary:
//! `armcap monitor --headless --port <pty> --protocol frame|text`, its JSON lines parsed.
//!
//! Each test plays one fault a device or cable can produce — garbage bursts, truncated frames,
//! bit flips, duplicated and reordered frames, a sensor that stops, NaN and zero quaternions, a
//! board reboot, unplug mid-frame and replug — then clean traffic, and asserts the exact
//! counters, that the process is still up (it answers SIGTERM with a clean exit and a final
//! line) and that it recovered (the clean traffic after the fault is all counted).
//! `pty_headless.rs` and `pty_acquisition.rs` already cover a random mix of faults
//! and a replug behind a symlink; this file isolates each fault so a wrong count names its cause.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use armcap::protocol::frame::{self, RawSampleFrame};
use armcap::protocol::{DeviceInfo, SensorInfo};
use serde_json::Value;

use crate::support::pty::{self, Rng, pty, write_chunked};

/// Segment names of sensors 0, 1, 2 in the JSON report (default sensor map).
const NAMES: [&str; 3] = ["torso", "upper_arm", "forearm"];
/// Device clock step per round, µs (100 Hz).
const STEP_US: u32 = 10_000;
/// How long a report line may take to show the bytes written (debug build, loaded machine).
const WAIT: Duration = Duration::from_secs(30);

/// A running monitor: its process, its JSON lines and its stderr lines.
struct Monitor {
    child: Child,
    lines: Receiver<Value>,
    stderr: Receiver<String>,
}

impl Monitor {
    fn start(port: &str, protocol: &str) -> Monitor {
        let mut child = pty::spawn(
            Command::new(env!("CARGO_BIN_EXE_armcap"))
                .args([
                    "monitor",
                    "--headless",
                    "--port",
                    port,
                    "--protocol",
                    protocol,
                ])
                .stdout(Stdio::piped())
                .stderr(Stdio::piped()),
        )
        .expect("start armcap");
        let (lines, stderr) = (channel(), channel());
        let out = child.stdout.take().expect("stdout");
        let err = child.stderr.take().expect("stderr");
        std::thread::spawn(move || {
            for l in BufReader::new(out).lines().map_while(Result::ok) {
                let v = serde_json::from_str(&l).unwrap_or_else(|e| panic!("bad JSON {l:?}: {e}"));
                if lines.0.send(v).is_err() {
                    return;
                }
            }
        });
        std::thread::spawn(move || {
            for l in BufReader::new(err).lines().map_while(Result::ok) {
                let _ = stderr.0.send(l);
            }
        });
        let m = Monitor {
            child,
            lines: lines.1,
            stderr: stderr.1,
        };
        m.wait_connected();
        m
    }

    fn wait_connected(&self) {
        let deadline = Instant::now() + WAIT;
        loop {
            let l = self
                .stderr
                .recv_timeout(deadline.saturating_duration_since(Instant::now()))
                .expect("monitor did not report a connection");
            if l.contains("connected to") && !l.contains("disconnected") {
                return;
            }
        }
    }

    /// The first report line that has counted `bytes` bytes.
    fn wait_bytes(&self, bytes: u64) -> Value {
        self.wait_line(&format!("{bytes} bytes"), |l| l["link"]["bytes"] == bytes)
    }

    /// The first report line for which `done` holds; `what` names it in the timeout message.
    fn wait_line(&self, what: &str, done: impl Fn(&Value) -> bool) -> Value {
        let deadline = Instant::now() + WAIT;
        let mut last = Value::Null;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let Ok(l) = self.lines.recv_timeout(left) else {
                panic!("no report line with {what}; last: {last}");
            };
            if done(&l) {
                return l;
            }
            last = l;
        }
    }

    /// SIGTERM; the process must still be up, exit cleanly and print a final line.
    fn stop(mut self) -> Value {
        assert!(
            self.child.try_wait().expect("try_wait").is_none(),
            "the monitor died during the fault"
        );
        let pid = self.child.id().to_string();
        let ok = pty::status(Command::new("kill").args(["-TERM", &pid]));
        assert!(ok.expect("kill").success());
        assert!(self.child.wait().expect("wait").success(), "clean exit");
        self.lines.iter().last().expect("a final line at exit")
    }
}

/// A frame-protocol device: link and sample sequences and a clock, with helpers per fault.
struct Device {
    link_seq: u16,
    sample_seq: [u16; 3],
    t_us: u32,
    bytes: Vec<u8>,
}

impl Device {
    fn new(link_seq: u16, sample_seq: u16, t_us: u32) -> Device {
        Device {
            link_seq,
            sample_seq: [sample_seq; 3],
            t_us,
            bytes: vec![0],
        }
    }

    fn next_link(&mut self) -> u16 {
        let s = self.link_seq;
        self.link_seq = s.wrapping_add(1);
        s
    }

    fn hello(&mut self) {
        let info = DeviceInfo {
            firmware: "armcap-faults 1.0".into(),
            sensors: (0..3)
                .map(|id| SensorInfo {
                    id,
                    imu: 1,
                    mag: 1,
                    rate_hz: 100,
                    accel_lsb_per_g: 16384.0,
                    gyro_lsb_per_dps: 16.4,
                    mag_lsb_per_gauss: 1090.0,
                    lpf_cutoff_hz: 0.0,
                    slot: None,
                })
                .collect(),
        };
        let seq = self.next_link();
        frame::encode_hello(seq, &info, &mut self.bytes);
    }

    /// The next sample of sensor `id` (advancing its sequence), with quaternion `quat`.
    fn next_sample(&mut self, id: u8, quat: [i16; 4]) -> (u16, RawSampleFrame) {
        let i = usize::from(id);
        let seq = self.sample_seq[i];
        self.sample_seq[i] = seq.wrapping_add(1);
        let f = RawSampleFrame {
            sensor_id: id,
            sample_seq: seq,
            t_us: self.t_us.wrapping_add(u32::from(id) * 1000),
            quat: Some(quat),
            ..RawSampleFrame::default()
        };
        (self.next_link(), f)
    }

    /// A valid, slowly turning quaternion for sample `seq`.
    fn quat(seq: u16) -> [i16; 4] {
        let a = f64::from(seq) * 0.01;
        [a.cos(), a.sin(), 0.0, 0.0].map(|x| (x * frame::Q14_ONE).round() as i16)
    }

    /// One sample of each sensor, all intact.
    fn round(&mut self) {
        for id in 0..3 {
            let q = Device::quat(self.sample_seq[usize::from(id)]);
            let (ls, f) = self.next_sample(id, q);
            frame::encode_sample(ls, &f, &mut self.bytes);
        }
        self.t_us = self.t_us.wrapping_add(STEP_US);
    }

    fn rounds(&mut self, n: usize) {
        for _ in 0..n {
            self.round();
        }
    }

    /// Write everything generated so far; returns the running byte total.
    fn flush_to(&mut self, port: &mut serialport::TTYPort, total: &mut u64) -> u64 {
        write_chunked(port, &self.bytes, &mut Rng::new(u64::from(self.link_seq)));
        *total += self.bytes.len() as u64;
        self.bytes.clear();
        *total
    }
}

/// Assert link counters `[frames, crc, framing, parse, lost_frames]` and per-sensor
/// `[samples, lost, invalid]` in a report line.
fn assert_counts(line: &Value, link: [u64; 5], sensors: [[u64; 3]; 3]) {
    let l = &line["link"];
    let got = [
        "frames",
        "crc_errors",
        "framing_errors",
        "parse_errors",
        "lost_frames",
    ]
    .map(|k| l[k].as_u64().unwrap_or(u64::MAX));
    assert_eq!(got, link, "link counters in {line}");
    assert_eq!(l["state"], "connected", "{line}");
    for (name, want) in NAMES.iter().zip(sensors) {
        let s = &line["sensors"][*name];
        let got = ["samples", "lost", "invalid"].map(|k| s[k].as_u64().unwrap_or(u64::MAX));
        assert_eq!(got, want, "{name} in {line}");
    }
}

/// HELLO and `n` clean rounds, written and counted; returns (device, monitor, master, total).
fn run_clean_start(
    n: usize,
    link_seq: u16,
    sample_seq: u16,
) -> (
    Device,
    Monitor,
    serialport::TTYPort,
    serialport::TTYPort,
    u64,
) {
    let (mut master, path, keep) = pty();
    let mon = Monitor::start(&path, "frame");
    let mut d = Device::new(link_seq, sample_seq, 1_000_000);
    d.hello();
    d.rounds(n);
    let mut total = 0;
    d.flush_to(&mut master, &mut total);
    mon.wait_bytes(total);
    (d, mon, master, keep, total)
}

#[test]
fn garbage_bursts_are_one_framing_error_each_and_lose_nothing() {
    let (mut d, mon, mut master, _keep, mut total) = run_clean_start(20, 100, 0);
    let mut rng = Rng::new(4);
    for k in 0..5 {
        // Non-text, non-zero bytes (so never chatter), then the resync delimiter.
        let n = 10 + 50 * k;
        d.bytes.extend((0..n).map(|_| 0x80 | rng.below(128) as u8));
        d.bytes.push(0);
        d.rounds(3);
    }
    d.rounds(10);
    mon.wait_bytes(d.flush_to(&mut master, &mut total));
    let last = mon.stop();
    // 1 HELLO + 3 × (20 + 15 + 10) samples, 5 bursts, nothing lost.
    assert_counts(&last, [136, 0, 5, 0, 0], [[45, 0, 0]; 3]);
}

#[test]
fn truncated_frames_are_framing_errors_and_lost_frames() {
    let (mut d, mon, mut master, _keep, mut total) = run_clean_start(10, 200, 0);
    for _ in 0..4 {
        // Torso's sample cut inside its first COBS block, then the next two sensors intact.
        let (ls, f) = d.next_sample(0, Device::quat(0));
        let mut wire = Vec::new();
        frame::encode_sample(ls, &f, &mut wire);
        d.bytes.extend_from_slice(&wire[..usize::from(wire[0]) / 2]);
        d.bytes.push(0);
        for id in [1, 2] {
            let (ls, f) = d.next_sample(id, Device::quat(0));
            frame::encode_sample(ls, &f, &mut d.bytes);
        }
        d.t_us += STEP_US;
    }
    d.rounds(10);
    mon.wait_bytes(d.flush_to(&mut master, &mut total));
    let last = mon.stop();
    assert_counts(
        &last,
        [1 + 60 + 8, 0, 4, 0, 4],
        [[20, 4, 0], [24, 0, 0], [24, 0, 0]],
    );
}

#[test]
fn bit_flips_are_crc_errors_and_lost_frames() {
    let (mut d, mon, mut master, _keep, mut total) = run_clean_start(10, 300, 0);
    for k in 0..6u8 {
        // Flip one bit of the raw frame (header, payload or CRC), then COBS-frame it properly:
        // CRC-16 catches every single-bit error, so each is exactly one CRC error.
        let (ls, f) = d.next_sample(1, Device::quat(7));
        let mut raw = vec![frame::PROTO_V1, frame::msg::SAMPLE];
        raw.extend_from_slice(&ls.to_le_bytes());
        raw.extend_from_slice(&f.payload());
        raw.extend_from_slice(&frame::crc16_ccitt_false(&raw).to_le_bytes());
        let at = (usize::from(k) * 5 + 1) % raw.len();
        raw[at] ^= 1 << (k % 8);
        frame::cobs_encode(&raw, &mut d.bytes);
        d.bytes.push(0);
        d.round();
    }
    d.rounds(10);
    mon.wait_bytes(d.flush_to(&mut master, &mut total));
    let last = mon.stop();
    assert_counts(
        &last,
        [1 + 78, 6, 0, 0, 6],
        [[26, 0, 0], [26, 6, 0], [26, 0, 0]],
    );
}

#[test]
fn duplicated_frames_are_delivered_and_lose_nothing() {
    let (mut d, mon, mut master, _keep, mut total) = run_clean_start(10, 400, 0);
    for _ in 0..5 {
        let start = d.bytes.len();
        d.round();
        let again = d.bytes[start..].to_vec();
        d.bytes.extend(again); // the whole round sent twice (a USB retry, a replayed buffer)
    }
    d.rounds(10);
    mon.wait_bytes(d.flush_to(&mut master, &mut total));
    let last = mon.stop();
    // Duplicates decode (each is a valid frame) but are neither a gap nor an error.
    assert_counts(&last, [1 + 90, 0, 0, 0, 0], [[30, 0, 0]; 3]);
}

/// Swap two adjacent rounds' frames of one sensor: `… 10, 12, 11, 13 …`.
fn reordered_stream(d: &mut Device, swaps: usize) {
    for _ in 0..swaps {
        let mut a = Vec::new();
        let mut b = Vec::new();
        for (k, out) in [&mut a, &mut b].into_iter().enumerate() {
            for id in 0..3 {
                let (ls, f) = d.next_sample(id, Device::quat(k as u16));
                frame::encode_sample(ls, &f, out);
            }
            d.t_us += STEP_US;
        }
        d.bytes.extend(b);
        d.bytes.extend(a);
        d.round();
    }
}

#[test]
fn reordered_frames_are_all_delivered_without_errors() {
    let (mut d, mon, mut master, _keep, mut total) = run_clean_start(10, 500, 0);
    reordered_stream(&mut d, 4);
    d.rounds(10);
    mon.wait_bytes(d.flush_to(&mut master, &mut total));
    let last = mon.stop();
    let l = &last["link"];
    assert_eq!(l["frames"], 1 + 3 * (10 + 12 + 10), "{last}");
    for k in ["crc_errors", "framing_errors", "parse_errors"] {
        assert_eq!(l[k], 0, "{k}: {last}");
    }
    for name in NAMES {
        assert_eq!(last["sensors"][name]["samples"], 32, "{name}: {last}");
    }
}

#[test]
fn reordered_frames_are_not_lost() {
    let (mut d, mon, mut master, _keep, mut total) = run_clean_start(10, 500, 0);
    reordered_stream(&mut d, 4);
    d.rounds(10);
    mon.wait_bytes(d.flush_to(&mut master, &mut total));
    let last = mon.stop();
    assert_counts(&last, [1 + 96, 0, 0, 0, 0], [[32, 0, 0]; 3]);
}

#[test]
fn a_sensor_that_stops_goes_stale_and_recovers() {
    let (mut d, mon, mut master, _keep, mut total) = run_clean_start(10, 600, 0);
    // The forearm stops (its sequence does not advance: the firmware sends nothing for it).
    for _ in 0..30 {
        for id in [0, 1] {
            let (ls, f) = d.next_sample(id, Device::quat(d.sample_seq[usize::from(id)]));
            frame::encode_sample(ls, &f, &mut d.bytes);
        }
        d.t_us += STEP_US;
    }
    d.flush_to(&mut master, &mut total);
    // Report lines go on while the forearm sends nothing: its age grows past 1 s, while the
    // torso (which kept sending) stays younger.
    let age = |l: &Value, name: &str| l["sensors"][name]["age_ms"].as_f64().unwrap_or(f64::NAN);
    let stale = mon.wait_line("a stale forearm", |l| {
        l["link"]["bytes"] == total && age(l, "forearm") > 1000.0
    });
    assert!(age(&stale, "forearm") > age(&stale, "torso"), "{stale}");
    d.rounds(10);
    // The first line that counts the new rounds: the forearm's last sample came after the
    // torso's, so it is at least as fresh as the torso again.
    let fresh = mon.wait_bytes(d.flush_to(&mut master, &mut total));
    assert!(
        age(&fresh, "forearm") <= age(&fresh, "torso"),
        "forearm fresh again: {fresh}"
    );
    let last = mon.stop();
    assert_counts(
        &last,
        [1 + 60 + 60, 0, 0, 0, 0],
        [[50, 0, 0], [50, 0, 0], [20, 0, 0]],
    );
}

#[test]
fn zero_quaternions_are_invalid_samples_not_errors() {
    let (mut d, mon, mut master, _keep, mut total) = run_clean_start(10, 700, 0);
    for _ in 0..7 {
        let (ls, f) = d.next_sample(2, [0; 4]);
        frame::encode_sample(ls, &f, &mut d.bytes);
        for id in [0, 1] {
            let (ls, f) = d.next_sample(id, Device::quat(3));
            frame::encode_sample(ls, &f, &mut d.bytes);
        }
        d.t_us += STEP_US;
    }
    d.rounds(10);
    mon.wait_bytes(d.flush_to(&mut master, &mut total));
    let last = mon.stop();
    assert_counts(
        &last,
        [1 + 81, 0, 0, 0, 0],
        [[27, 0, 0], [27, 0, 0], [27, 0, 7]],
    );
}

#[test]
fn nan_and_zero_quaternions_over_text_are_invalid_samples() {
    let (mut master, path, _keep) = pty();
    let mon = Monitor::start(&path, "text");
    let mut w = Vec::new();
    for i in 0..40 {
        let id = i % 3;
        let q = match i {
            9 | 19 => "nan,0,0,0",
            12 => "0,nan,inf,0",
            15 | 27 => "0,0,0,0",
            _ => "0.6,0,0.8,0",
        };
        w.extend_from_slice(format!("{id},{q}\r\n").as_bytes());
    }
    write_chunked(&mut master, &w, &mut Rng::new(3));
    mon.wait_bytes(w.len() as u64);
    let last = mon.stop();
    // Lines 0..40 by sensor: 14, 13, 13; invalid: 9,12,15,27 → torso, 19 → upper_arm.
    assert_counts(
        &last,
        [40, 0, 0, 0, 0],
        [[14, 0, 4], [13, 0, 1], [13, 0, 0]],
    );
}

/// Sequences and clock far along, then a reboot: HELLO with link_seq 0, everything from zero.
fn reboot(d: &mut Device) {
    d.link_seq = 0;
    d.sample_seq = [0; 3];
    d.t_us = 5_000;
    d.bytes.push(0);
    d.hello();
}

#[test]
fn a_board_reboot_loses_nothing_and_counts_on() {
    let (mut d, mon, mut master, _keep, mut total) = run_clean_start(10, 40_000, 40_000);
    reboot(&mut d);
    d.rounds(10);
    mon.wait_bytes(d.flush_to(&mut master, &mut total));
    let last = mon.stop();
    assert_counts(&last, [2 + 60, 0, 0, 0, 0], [[20, 0, 0]; 3]);
}

#[test]
fn unplug_mid_frame_and_replug_count_the_missed_samples_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let link = dir.path().join("ttyArmcap");
    let (mut master_a, path_a, keep_a) = pty();
    pty::repoint(&link, &path_a);
    let mon = Monitor::start(link.to_str().expect("utf8 path"), "frame");
    let mut d = Device::new(900, 0, 1_000_000);
    d.hello();
    d.rounds(10);
    // Half of the torso's next frame, then the cable goes.
    let (ls, f) = d.next_sample(0, Device::quat(1));
    let mut wire = Vec::new();
    frame::encode_sample(ls, &f, &mut wire);
    d.bytes.extend_from_slice(&wire[..wire.len() / 2]);
    let mut total = 0;
    mon.wait_bytes(d.flush_to(&mut master_a, &mut total));
    drop((master_a, keep_a));
    // While unplugged the board runs on: the rest of that round and 5 more are never seen.
    for id in [1, 2] {
        d.next_sample(id, Device::quat(1));
    }
    for _ in 0..5 {
        for id in 0..3 {
            d.next_sample(id, Device::quat(1));
        }
    }
    let (mut master_b, path_b, _keep_b) = pty();
    pty::repoint(&link, &path_b);
    mon.wait_connected();
    d.bytes.push(0);
    d.rounds(10);
    mon.wait_bytes(d.flush_to(&mut master_b, &mut total));
    let last = mon.stop();
    assert_eq!(last["link"]["reconnects"], 1, "{last}");
    // The half frame dies with the old connection (no error); the new connection's decoder
    // starts its link sequence afresh, so the gap shows once, as lost samples per sensor.
    assert_counts(&last, [1 + 60, 0, 0, 0, 0], [[20, 6, 0]; 3]);
}
