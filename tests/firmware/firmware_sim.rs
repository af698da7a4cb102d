//! Simulated run of the whole Due sketch on the host, decoded by armcap's frame decoder.
//!
//! Owns the end-to-end checks of `firmware/host/sim_main.cpp`: the sketch (setup + loop, all
//! firmware sources, the Arduino/Wire/i2cdevlib stand-ins) is compiled with g++ -Werror, run
//! against fake GY-87 boards with faults, and its native-USB and programming-port bytes are
//! decoded here. Must not touch the library; skipped loudly without g++.

use crate::support::firmware;
use armcap::protocol::frame::{FrameDecoder, encode_frame, field, msg};
use armcap::protocol::{Decoder, DeviceStatus, LinkStats, Message, Sample, SampleFlags};
use std::collections::HashMap;
use std::sync::OnceLock;

const SOURCES: &[&str] = &[
    "common/frame_encoder.cpp",
    "common/out_queue.cpp",
    "common/i2c_bus.cpp",
    "common/mag.cpp",
    "common/imu.cpp",
    "common/firmware.cpp",
    "host/host_core.cpp",
    "host/fake_i2c.cpp",
    "host/MPU6050_6Axis_MotionApps20.cpp",
    "host/sim_main.cpp",
];
/// Yaw rate of each fake board about z, °/s (fake_i2c construction in sim_main.cpp).
const YAW_RATE_DPS: [f64; 3] = [10.0, 20.0, 30.0];
/// DMP period at the default 100 Hz, µs.
const PERIOD_US: f64 = 10_000.0;
const PING_NONCE: u32 = 0x00C0_FFEE;
/// Tolerance for "happened around" a scripted event, µs.
const SLACK_US: u64 = 300_000;
const US_PER_MS: u64 = 1000;
/// The host turns streaming off and on again at these times, ms.
const STREAM_OFF_MS: u32 = 7000;
const STREAM_ON_MS: u32 = 7500;

/// What the firmware sent on both ports, and the simulator's ground truth.
struct SimRun {
    usb: Vec<u8>,
    uart: Vec<u8>,
    truth: HashMap<String, Vec<u64>>,
}

impl SimRun {
    fn t(&self, key: &str, i: usize) -> u64 {
        self.truth
            .get(key)
            .and_then(|v| v.get(i))
            .copied()
            .expect(key)
    }
    /// A scripted time, µs.
    fn t_us(&self, key: &str, i: usize) -> u64 {
        self.t(key, i) * US_PER_MS
    }
}

/// Host commands on the native port: (time ms, frame bytes made by armcap's encoder).
fn commands() -> Vec<(u32, Vec<u8>)> {
    let frame = |ty: u8, seq: u16, p: &[u8]| {
        let mut w = Vec::new();
        encode_frame(ty, seq, p, &mut w);
        w
    };
    vec![
        (
            1000,
            frame(msg::SET_FIELDS, 0, &[1, field::QUAT | field::GYRO]),
        ),
        (1500, frame(msg::PING, 1, &PING_NONCE.to_le_bytes())),
        (2000, frame(msg::HELLO_REQ, 2, &[])),
        (2500, b"garbage\r\n\0".to_vec()),
        (STREAM_OFF_MS, frame(msg::STREAM, 3, &[0])),
        (STREAM_ON_MS, frame(msg::STREAM, 4, &[1])),
        (8000, frame(msg::SET_FIELDS, 5, &[0xFF, 0x0F])),
    ]
}

/// Build the sketch (with `defines`, e.g. the five-sensor table) as `name` and run it with the
/// host `commands`.
fn run_sim(name: &str, defines: &[&str], commands: &[(u32, Vec<u8>)]) -> Option<SimRun> {
    if !firmware::have_gxx() {
        return None;
    }
    let mut flags = defines.to_vec();
    flags.extend_from_slice(&[
        "-Ihost",
        "-Icommon",
        "-Iarmcap_due",
        "-include",
        "Arduino.h",
        "-x",
        "c++",
        "armcap_due/armcap_due.ino",
        "-x",
        "none",
    ]);
    let exe = firmware::build(name, SOURCES, &flags);
    let dir = tempfile::tempdir().expect("tempdir");
    let cmd_file = dir.path().join("commands.txt");
    let lines: Vec<String> = commands
        .iter()
        .map(|(t, b)| {
            let hex: Vec<String> = b.iter().map(|x| format!("{x:02x}")).collect();
            format!("{t} {}", hex.join(" "))
        })
        .collect();
    std::fs::write(&cmd_file, lines.join("\n") + "\n").expect("commands");
    firmware::run(&exe, &[dir.path(), cmd_file.as_path()]);
    let read = |n: &str| std::fs::read(dir.path().join(n)).expect(n);
    let truth = String::from_utf8(read("truth.txt"))
        .expect("utf8")
        .lines()
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            let k = it.next()?.to_string();
            Some((k, it.map(|v| v.parse().expect("number")).collect()))
        })
        .collect();
    Some(SimRun {
        usb: read("usb.bin"),
        uart: read("uart.bin"),
        truth,
    })
}

fn sim() -> Option<&'static SimRun> {
    static RUN: OnceLock<Option<SimRun>> = OnceLock::new();
    RUN.get_or_init(|| run_sim("sim", &[], &commands()))
        .as_ref()
}

/// Messages of one port, each with the link losses counted just before it.
struct Decoded {
    msgs: Vec<(Message, u64)>,
    stats: LinkStats,
    mag_scale_1: f64,
}

fn decode(bytes: &[u8]) -> Decoded {
    let mut dec = FrameDecoder::new();
    let mut msgs = Vec::new();
    let mut out = Vec::new();
    for chunk in bytes.split_inclusive(|&b| b == 0) {
        let before = dec.stats().lost_frames;
        dec.feed(chunk, &mut out);
        let gap = dec.stats().lost_frames - before;
        msgs.extend(out.drain(..).map(|m| (m, gap)));
    }
    Decoded {
        stats: dec.stats(),
        mag_scale_1: dec.scales(1).mag_lsb_per_gauss,
        msgs,
    }
}

fn usb() -> Option<(&'static SimRun, &'static Decoded)> {
    static D: OnceLock<Option<Decoded>> = OnceLock::new();
    let run = sim()?;
    D.get_or_init(|| Some(decode(&run.usb)))
        .as_ref()
        .map(|d| (run, d))
}

fn samples(d: &Decoded, id: u8) -> Vec<&Sample> {
    d.msgs
        .iter()
        .filter_map(|(m, _)| match m {
            Message::Sample(s) if s.sensor_id == id => Some(s),
            _ => None,
        })
        .collect()
}

fn statuses(d: &Decoded) -> Vec<&DeviceStatus> {
    d.msgs
        .iter()
        .filter_map(|(m, _)| match m {
            Message::Status(s) => Some(s),
            _ => None,
        })
        .collect()
}

fn t_of(s: &Sample) -> u64 {
    u64::from(s.device_time_us.expect("t_us"))
}

fn in_window(t: u64, from: u64, to: u64) -> bool {
    t + SLACK_US >= from && t <= to + SLACK_US
}

#[test]
fn sim_native_port_decodes_without_errors_or_blocking() {
    let Some((run, d)) = usb() else { return };
    let st = d.stats;
    assert_eq!(
        (st.crc_errors, st.framing_errors, st.parse_errors),
        (0, 0, 0),
        "{st:?}"
    );
    assert!(
        matches!(d.msgs.first(), Some((Message::Hello(_), _))),
        "HELLO first"
    );
    assert_eq!((run.t("would_block", 0), run.t("would_block", 1)), (0, 0));
    assert_eq!(
        (run.t("bus_conflicts", 0), run.t("bus_conflicts", 1)),
        (0, 0)
    );
    assert_eq!(
        (run.t("mags_configured", 0), run.t("mags_configured", 1)),
        (1, 1)
    );
    eprintln!(
        "sim: {} frames, {} lost, {} loops, longest loop {} µs",
        st.frames,
        st.lost_frames,
        run.t("loops", 0),
        run.t("max_loop_us", 0)
    );
}

#[test]
fn sim_link_losses_happen_only_while_the_host_stops_reading() {
    let Some((run, d)) = usb() else { return };
    let (from, to) = (run.t_us("stall_ms", 0), run.t_us("stall_ms", 1));
    assert!(d.stats.lost_frames > 0, "the stall must overflow the queue");
    let told: u64 = d
        .msgs
        .iter()
        .filter_map(|(m, _)| match m {
            Message::Log { text, .. } => text
                .strip_prefix("dropped ")?
                .split(' ')
                .next()?
                .parse::<u64>()
                .ok(),
            _ => None,
        })
        .sum();
    assert_eq!(
        told, d.stats.lost_frames,
        "the firmware's LOG counts the same losses"
    );
    let mut last_t = 0;
    for (m, gap) in &d.msgs {
        if *gap > 0 {
            assert!(
                in_window(last_t, from, to),
                "loss of {gap} at t={last_t} µs"
            );
        }
        if let Message::Sample(s) = m {
            last_t = t_of(s);
        }
    }
}

/// Sample-sequence gaps are allowed only at scripted events: host stall, streaming off, and
/// the forced overflow on sensor 2.
fn check_sequence(run: &SimRun, id: u8, ss: &[&Sample]) {
    let stall = (run.t_us("stall_ms", 0), run.t_us("stall_ms", 1));
    let overflow = run.t_us("overflow_ms", 0);
    let off = (
        u64::from(STREAM_OFF_MS) * US_PER_MS,
        u64::from(STREAM_ON_MS) * US_PER_MS,
    );
    for w in ss.windows(2) {
        let gap = w[1].seq.expect("seq").gap_since(w[0].seq.expect("seq"));
        let t = t_of(w[1]);
        let excused = in_window(t, stall.0, stall.1)
            || in_window(t, off.0, off.1)
            || (id == 2 && in_window(t, overflow, overflow));
        assert!(gap == 0 || excused, "sensor {id}: {gap} lost at t={t} µs");
    }
}

#[test]
fn sim_every_sensor_streams_at_the_dmp_rate_with_true_orientation() {
    let Some((run, d)) = usb() else { return };
    for id in 0..3u8 {
        let ss = samples(d, id);
        let made = run.t("packets", usize::from(id));
        assert!(
            ss.len() as u64 * 10 > made * 8,
            "sensor {id}: {} of {made}",
            ss.len()
        );
        check_sequence(run, id, &ss);
        let mut steps: Vec<u64> = ss.windows(2).map(|w| t_of(w[1]) - t_of(w[0])).collect();
        steps.sort_unstable();
        let median = steps[steps.len() / 2] as f64;
        assert!(
            (median - PERIOD_US).abs() < PERIOD_US * 0.1,
            "sensor {id}: {median} µs"
        );
        let rate = YAW_RATE_DPS[usize::from(id)];
        for s in &ss {
            let q = s.quat_wxyz.expect("quat in every sample");
            let yaw = 2.0 * q[3].atan2(q[0]).to_degrees();
            let truth = rate * t_of(s) as f64 * 1e-6;
            let err = (yaw - truth + 540.0).rem_euclid(360.0) - 180.0;
            assert!(
                err.abs() < rate * 0.025 + 0.05,
                "sensor {id} yaw off by {err}°"
            );
            let n2: f64 = q.iter().map(|x| x * x).sum();
            assert!((n2 - 1.0).abs() < 1e-3);
        }
    }
}

#[test]
fn sim_raw_channels_arrive_in_the_right_order_and_scale() {
    let Some((_, d)) = usb() else { return };
    let s0: Vec<&Sample> = samples(d, 0)
        .into_iter()
        .filter(|s| s.mag_ut.is_some())
        .collect();
    let last = s0.last().expect("sensor 0 has magnetometer samples");
    let mag = last.mag_ut.expect("mag");
    let want = [220.0, -110.0, -430.0].map(|v: f64| v * 100.0 / 1090.0);
    assert!(
        mag.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-9),
        "{mag:?}"
    );
    let accel = last.accel_mps2.expect("accel");
    assert!(
        (accel[2] - 16300.0 * 9.80665 / 16384.0).abs() < 1e-9,
        "{accel:?}"
    );
    let gyro_z = last.gyro_radps.expect("gyro")[2];
    let want_gz = 164.0 / 16.4 * std::f64::consts::PI / 180.0;
    assert!((gyro_z / want_gz - 1.0).abs() < 1e-6, "{gyro_z}"); // HELLO scale is an f32
    let stale = s0
        .iter()
        .filter(|s| s.flags.has(SampleFlags::MAG_STALE))
        .count();
    assert!(
        stale > 0 && stale < s0.len(),
        "HMC5883L at 75 Hz: some repeats ({stale})"
    );
    let s1 = samples(d, 1);
    let qmc = s1
        .iter()
        .rev()
        .find_map(|s| s.mag_ut)
        .expect("sensor 1 QMC5883L");
    assert!((qmc[0] - (-600.0 * 100.0 / 3000.0)).abs() < 1e-9, "{qmc:?}");
    assert_eq!(d.mag_scale_1, 3000.0);
    assert!(
        samples(d, 2).iter().all(|s| s.mag_ut.is_none()),
        "board 2 has no magnetometer"
    );
}

#[test]
fn sim_unplugged_sensor_recovers_without_disturbing_the_others() {
    let Some((run, d)) = usb() else { return };
    let (from, to) = (run.t_us("unplug_ms", 0), run.t_us("unplug_ms", 1));
    assert_eq!(run.t("power_cycles", 0), 1);
    let st = statuses(d);
    let errored = st.iter().any(|s| {
        let up = u64::from(s.uptime_ms) * US_PER_MS;
        s.sensors[1].state == 4 && s.sensors[1].err == 0x10 && in_window(up, from, to)
    });
    assert!(
        errored,
        "STATUS must report sensor 1 in I2C error during the unplug"
    );
    let last = st.last().expect("status");
    assert!(last.sensors[1].i2c_errors >= 1);
    assert_eq!(last.sensors[1].state, 2, "re-initialised, settling again");
    let s1 = samples(d, 1);
    let resumed = s1
        .iter()
        .find(|s| t_of(s) > to)
        .expect("samples after re-plug");
    assert!(
        t_of(resumed) < to + 2 * SLACK_US,
        "resumed at {} µs",
        t_of(resumed)
    );
    let silent = s1
        .iter()
        .filter(|s| (from + 50_000..to).contains(&t_of(s)))
        .count();
    assert_eq!(silent, 0, "no samples while unplugged");
    for id in [0u8, 2] {
        check_sequence(run, id, &samples(d, id));
    }
    let logs = d.msgs.iter().filter(
        |(m, _)| matches!(m, Message::Log { level: 0, text } if text.starts_with("sensor 1:")),
    );
    assert!(logs.count() >= 1, "the error is logged");
}

#[test]
fn sim_failed_dmp_init_is_reported_and_retried() {
    let Some((run, d)) = usb() else { return };
    let good_from = run.t_us("dmp_bad_until_ms", 0);
    let st = statuses(d);
    let failed = st
        .iter()
        .any(|s| s.sensors[2].state == 4 && s.sensors[2].err == 1);
    assert!(failed, "STATUS carries DMP init code 1 for sensor 2");
    let logged = d.msgs.iter().any(|(m, _)| {
        matches!(m, Message::Log { level: 0, text } if text.starts_with("sensor 2: DMP init failed"))
    });
    assert!(logged);
    let first = samples(d, 2)
        .first()
        .map(|s| t_of(s))
        .expect("sensor 2 streams later");
    assert!(
        first >= good_from && first < good_from + 8_000_000,
        "first at {first} µs"
    );
    assert!(
        samples(d, 0).iter().any(|s| t_of(s) < good_from),
        "others unaffected"
    );
}

#[test]
fn sim_fifo_overflow_is_flagged_counted_and_recovered() {
    let Some((run, d)) = usb() else { return };
    let at = run.t_us("overflow_ms", 0);
    let s2 = samples(d, 2);
    let flagged = s2
        .iter()
        .find(|s| s.flags.has(SampleFlags::FIFO_OVERFLOW))
        .expect("a sample flags the overflow");
    assert!(
        in_window(t_of(flagged), at, at),
        "flag at {} µs",
        t_of(flagged)
    );
    assert!(
        s2.iter().filter(|s| t_of(s) > at + SLACK_US).count() > 100,
        "streams on"
    );
    let st = statuses(d);
    assert!(
        st.iter().any(|s| s.sensors[2].err == 0x13),
        "STATUS shows err 0x13"
    );
    let last = st.last().expect("status");
    assert!(last.sensors[2].fifo_overflows >= 1);
    assert_eq!(
        last.sensors[2].err, 0x12,
        "back to 'magnetometer missing' only"
    );
    assert_eq!(last.sensors[0].fifo_overflows, 0);
}

#[test]
fn sim_commands_take_effect() {
    let Some((_, d)) = usb() else { return };
    let pong = d
        .msgs
        .iter()
        .any(|(m, _)| matches!(m, Message::Pong { nonce, .. } if *nonce == PING_NONCE));
    assert!(pong, "PING answered");
    let ms = |t: u64| t * US_PER_MS;
    let s1 = samples(d, 1);
    let narrowed: Vec<u8> = s1
        .iter()
        .filter(|s| (ms(1100)..ms(7000)).contains(&t_of(s)))
        .map(|s| fields_of(s))
        .collect();
    assert!(
        narrowed.iter().all(|f| f & !0x05 == 0 && f & 1 == 1),
        "{narrowed:?}"
    );
    assert!(narrowed.contains(&0x05));
    let quiet = d.msgs.iter().filter(
        |(m, _)| matches!(m, Message::Sample(s) if (ms(7100)..ms(7450)).contains(&t_of(s))),
    );
    assert_eq!(quiet.count(), 0, "STREAM off silences samples");
    let s0_late = samples(d, 0);
    assert!(
        s0_late
            .iter()
            .any(|s| t_of(s) > ms(8100) && fields_of(s) == 0x0F)
    );
    let hellos = d
        .msgs
        .iter()
        .filter(|(m, _)| matches!(m, Message::Hello(_)))
        .count();
    assert!(
        hellos >= 5,
        "boot, sensors known, request, every 5 s: {hellos}"
    );
    let Some((Message::Hello(h), _)) = d
        .msgs
        .iter()
        .rev()
        .find(|(m, _)| matches!(m, Message::Hello(_)))
    else {
        panic!("no HELLO")
    };
    assert_eq!(h.firmware, "armcap-due-0.1.0");
    let mags: Vec<u8> = h.sensors.iter().map(|s| s.mag).collect();
    assert_eq!(mags, [1, 2, 0]);
    assert!(h.sensors.iter().all(|s| s.rate_hz == 100));
}

fn fields_of(s: &Sample) -> u8 {
    u8::from(s.quat_wxyz.is_some())
        | u8::from(s.accel_mps2.is_some()) << 1
        | u8::from(s.gyro_radps.is_some()) << 2
        | u8::from(s.mag_ut.is_some() || s.flags.has(SampleFlags::MAG_STALE)) << 3
}

#[test]
fn sim_settling_flag_clears_after_the_settling_time() {
    let Some((_, d)) = usb() else { return };
    let s0 = samples(d, 0);
    assert!(
        s0.first()
            .expect("samples")
            .flags
            .has(SampleFlags::SETTLING)
    );
    assert!(!s0.last().expect("samples").flags.has(SampleFlags::SETTLING));
    let last = *statuses(d).last().expect("status");
    assert_eq!(last.sensors[0].state, 3, "torso settled: ok");
}

#[test]
fn sim_programming_port_carries_quaternions_only_without_loss() {
    let Some(run) = sim() else { return };
    let d = decode(&run.uart);
    let st = d.stats;
    assert_eq!(
        (st.crc_errors, st.framing_errors, st.parse_errors),
        (0, 0, 0),
        "{st:?}"
    );
    assert_eq!(st.lost_frames, 0, "115200 baud fits 3 x 100 Hz quaternions");
    for id in 0..3u8 {
        let ss = samples(&d, id);
        assert!(ss.len() > 1000, "sensor {id}: {}", ss.len());
        assert!(ss.iter().all(|s| fields_of(s) == field::QUAT));
    }
    let during_usb_stream_off = samples(&d, 0)
        .iter()
        .filter(|s| (7_100_000..7_450_000).contains(&t_of(s)))
        .count();
    assert!(during_usb_stream_off > 20, "STREAM is per port");
}

// ---- Five sensors (both arms) through the TCA9548A: `-DARMCAP_SENSORS=5` ----

/// Sensor ids of the five-sensor table (config.h): torso, right upper arm, right forearm,
/// left upper arm, left forearm.
const FIVE_IDS: [u8; 5] = [0, 1, 2, 3, 4];
/// Mux channel of each id in the five-sensor table.
const FIVE_CHANNELS: [u8; 5] = [0, 1, 2, 3, 4];
/// Nonce of the one command the five-sensor host sends.
const FIVE_PING_NONCE: u32 = 0x0005_0005;
/// STATUS `state` values (wire spec).
const STATE_ABSENT: u8 = 0;
const STATE_ERROR: u8 = 4;
/// STATUS `err` for an I2C NACK.
const ERR_I2C_NACK: u8 = 0x10;
/// The firmware's retry back-off: first delay and cap, ms (config.h RETRY_MIN_MS/RETRY_MAX_MS).
const RETRY_MIN_MS: u64 = 500;
const RETRY_MAX_MS: u64 = 8000;

fn sim5() -> Option<&'static SimRun> {
    static RUN: OnceLock<Option<SimRun>> = OnceLock::new();
    RUN.get_or_init(|| {
        let mut ping = Vec::new();
        encode_frame(msg::PING, 0, &FIVE_PING_NONCE.to_le_bytes(), &mut ping);
        run_sim("sim5", &["-DARMCAP_SENSORS=5"], &[(1500, ping)])
    })
    .as_ref()
}

fn usb5() -> Option<(&'static SimRun, &'static Decoded)> {
    static D: OnceLock<Option<Decoded>> = OnceLock::new();
    let run = sim5()?;
    D.get_or_init(|| Some(decode(&run.usb)))
        .as_ref()
        .map(|d| (run, d))
}

/// "retry in N ms" of every LOG line about sensor `id`, in order.
fn retry_delays_ms(d: &Decoded, id: u8) -> Vec<u64> {
    let prefix = format!("sensor {id}:");
    d.msgs
        .iter()
        .filter_map(|(m, _)| match m {
            Message::Log { text, .. } if text.starts_with(&prefix) => text
                .split("retry in ")
                .nth(1)?
                .split(' ')
                .next()?
                .parse()
                .ok(),
            _ => None,
        })
        .collect()
}

#[test]
fn sim5_hello_lists_five_sensors_each_on_its_own_mux_channel() {
    let Some((run, d)) = usb5() else { return };
    assert_eq!(run.t("sensors", 0), 5);
    let st = d.stats;
    assert_eq!(
        (
            st.crc_errors,
            st.framing_errors,
            st.parse_errors,
            st.lost_frames
        ),
        (0, 0, 0, 0),
        "{st:?}"
    );
    assert_eq!((run.t("bus_conflicts", 0), run.t("would_block", 0)), (0, 0));
    let Some((Message::Hello(h), _)) = d
        .msgs
        .iter()
        .rev()
        .find(|(m, _)| matches!(m, Message::Hello(_)))
    else {
        panic!("no HELLO")
    };
    let ids: Vec<u8> = h.sensors.iter().map(|s| s.id).collect();
    assert_eq!(ids, FIVE_IDS);
    for (s, ch) in h.sensors.iter().zip(FIVE_CHANNELS) {
        let slot = s.slot.expect("slot block");
        assert_eq!(
            (slot.bus, slot.mux_channel),
            (0, Some(ch)),
            "sensor {}",
            s.id
        );
    }
    let pong = d
        .msgs
        .iter()
        .any(|(m, _)| matches!(m, Message::Pong { nonce, .. } if *nonce == FIVE_PING_NONCE));
    assert!(pong, "PING answered with five sensors running");
}

#[test]
fn sim5_missing_sensor_is_absent_and_the_others_stream() {
    let Some((run, d)) = usb5() else { return };
    let missing = u8::try_from(run.t("missing_id", 0)).expect("id");
    assert!(
        samples(d, missing).is_empty(),
        "no samples from a missing board"
    );
    let st = statuses(d);
    assert!(!st.is_empty());
    for s in &st {
        let m = s.sensors.iter().find(|x| x.id == missing).expect("listed");
        assert_eq!((m.state, m.err), (STATE_ABSENT, ERR_I2C_NACK), "{m:?}");
    }
    for id in FIVE_IDS.into_iter().filter(|&i| i != missing) {
        let made = run.t("packets", usize::from(id));
        let got = samples(d, id).len() as u64;
        // The cut board loses its samples while cut (checked in the next test).
        let cut = id == u8::try_from(run.t("cut_channel", 0)).expect("ch");
        let share = if cut { 5 } else { 9 };
        assert!(got * 10 > made * share, "sensor {id}: {got} of {made}");
    }
}

#[test]
fn sim5_cut_mux_channel_goes_to_error_backs_off_and_recovers() {
    let Some((run, d)) = usb5() else { return };
    let id = u8::try_from(run.t("cut_channel", 0)).expect("ch");
    let (from, to) = (run.t_us("cut_ms", 0), run.t_us("cut_ms", 1));
    let st = statuses(d);
    let errored = st.iter().any(|s| {
        let up = u64::from(s.uptime_ms) * US_PER_MS;
        let x = s.sensors.iter().find(|x| x.id == id).expect("listed");
        x.state == STATE_ERROR && x.err == ERR_I2C_NACK && in_window(up, from, to)
    });
    assert!(errored, "STATUS reports the cut sensor in I2C error");
    // Retry delays double from the minimum up to the cap; the fake saw the same attempts.
    let delays = retry_delays_ms(d, id);
    assert!(delays.len() >= 4, "{delays:?}");
    for (i, w) in delays.windows(2).enumerate() {
        assert_eq!(w[1], (w[0] * 2).min(RETRY_MAX_MS), "step {i}: {delays:?}");
    }
    assert_eq!(delays[0], RETRY_MIN_MS);
    let attempts = run.truth.get("cut_attempts_ms").expect("attempts");
    for (w, want) in attempts.windows(2).zip(&delays) {
        let step = w[1] - w[0];
        assert!(
            step.abs_diff(*want) < 20,
            "attempt step {step} ms, LOG said {want}"
        );
    }
    let ss = samples(d, id);
    let silent = ss
        .iter()
        .filter(|s| (from + 50_000..to).contains(&t_of(s)))
        .count();
    assert_eq!(silent, 0, "no samples while the channel is cut");
    let last_attempt = attempts.last().copied().expect("attempts") * US_PER_MS;
    let resumed = ss
        .iter()
        .find(|s| t_of(s) > to)
        .expect("samples after the cut");
    let next_retry = last_attempt + delays.last().copied().expect("delay") * 2 * US_PER_MS;
    assert!(
        t_of(resumed) >= to
            && t_of(resumed) < next_retry.min(to + RETRY_MAX_MS * US_PER_MS) + SLACK_US,
        "resumed at {} µs (cut ended {to} µs)",
        t_of(resumed)
    );
    let last = st.last().expect("status");
    let x = last.sensors.iter().find(|x| x.id == id).expect("listed");
    assert!(x.state == 2 || x.state == 3, "re-initialised: {x:?}");
}

#[test]
fn sim5_other_sensors_keep_their_rate_while_one_channel_is_cut() {
    let Some((run, d)) = usb5() else { return };
    let cut = u8::try_from(run.t("cut_channel", 0)).expect("ch");
    let missing = u8::try_from(run.t("missing_id", 0)).expect("id");
    let (from, to) = (run.t_us("cut_ms", 0), run.t_us("cut_ms", 1));
    for id in FIVE_IDS.into_iter().filter(|&i| i != cut && i != missing) {
        let ss = samples(d, id);
        for w in ss.windows(2) {
            let gap = w[1].seq.expect("seq").gap_since(w[0].seq.expect("seq"));
            assert_eq!(gap, 0, "sensor {id}: {gap} lost at {} µs", t_of(w[1]));
        }
        let during: Vec<u64> = ss
            .iter()
            .map(|s| t_of(s))
            .filter(|t| (from..to).contains(t))
            .collect();
        let want = (to - from) as f64 / PERIOD_US;
        assert!(
            (during.len() as f64 - want).abs() < want * 0.02,
            "sensor {id}: {} samples in the cut window, expected {want}",
            during.len()
        );
        let mut steps: Vec<u64> = during.windows(2).map(|w| w[1] - w[0]).collect();
        steps.sort_unstable();
        let median = steps[steps.len() / 2] as f64;
        assert!(
            (median - PERIOD_US).abs() < PERIOD_US * 0.1,
            "sensor {id}: {median} µs"
        );
    }
}

#[test]
fn sim5_programming_port_carries_every_streaming_sensor_as_whole_quaternion_frames() {
    let Some((run, usb)) = usb5() else { return };
    let d = decode(&run.uart);
    let st = d.stats;
    assert_eq!(
        (st.crc_errors, st.framing_errors, st.parse_errors),
        (0, 0, 0),
        "{st:?}"
    );
    // Four boards stream here (one is missing): 4 x 100 Hz x 26 bytes fits 115200 baud; five
    // would not (README). Whatever arrives is intact and quaternion-only.
    for id in FIVE_IDS {
        let ss = samples(&d, id);
        assert_eq!(ss.is_empty(), samples(usb, id).is_empty(), "sensor {id}");
        assert!(ss.iter().all(|s| fields_of(s) == field::QUAT));
    }
}
