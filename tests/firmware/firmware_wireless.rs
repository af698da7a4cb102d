//! Wireless firmware on the host, decoded by armcap's frame decoder: the ESP32 board core in
//! Wi-Fi UDP mode (`firmware/host/board_sim.cpp`: an access point that vanishes for 9 s, host
//! commands by UDP) and three boards in ESP-NOW mode with the dongle
//! (`firmware/host/espnow_sim.cpp`: one board out of range for 3 s, host commands on the
//! dongle's serial port, SEND_TO made by armcap's Rust encoder).
//!
//! Owns the end-to-end checks of what goes on the air and out of the dongle: UDP datagrams and
//! ESP-NOW packets hold complete frames only, the dongle's serial bytes decode into per-board
//! frames, HELLO at boot and after every reconnect, sequence and timestamp on every sample,
//! the reconnect back-off, power save off, prompt PONGs. Must not touch the library (g++ is
//! driven by `support::firmware`); skipped loudly without g++.

use crate::support::firmware;
use armcap::protocol::frame::{
    BoardLink, BoardStatus, BoardTag, Command, Forwarded, FrameDecoder, decode_frame,
    encode_command, encode_send_to, field, msg,
};
use armcap::protocol::{Decoder, DeviceInfo, Message, Sample, SampleFlags};
use std::collections::HashMap;
use std::path::Path;
use std::sync::OnceLock;

/// Sources every wireless host build needs (the shared library and the host stand-ins).
const COMMON: &[&str] = &[
    "common/firmware.cpp",
    "common/frame_encoder.cpp",
    "common/frame_reader.cpp",
    "common/i2c_bus.cpp",
    "common/imu.cpp",
    "common/mag.cpp",
    "common/out_queue.cpp",
    "common/packet_port.cpp",
    "common/wireless.cpp",
    "armcap_esp32/sender.cpp",
    "armcap_esp32/link_supervisor.cpp",
    "host/fake_radio.cpp",
    "host/host_core.cpp",
    "host/fake_i2c.cpp",
    "host/MPU6050_6Axis_MotionApps20.cpp",
];
const INCLUDES: &[&str] = &["-Ihost", "-Icommon", "-Iarmcap_esp32", "-Iarmcap_dongle"];
const US_PER_MS: u64 = 1000;
/// DMP period at the boards' 100 Hz, µs.
const PERIOD_US: u64 = 10_000;
/// Slack for "around" a scripted time, µs.
const SLACK_US: u64 = 300_000;
/// A PONG must leave within this of the PING's arrival (one loop pass with a FIFO read).
const PONG_WITHIN_US: u64 = 3_000;
/// Sensor id of the UDP board (firmware/armcap_esp32/config.h SENSOR_ID).
const UDP_SENSOR_ID: u8 = 2;
/// Frames that may be caught between numbering and sending when the access point vanishes
/// (one loop pass: a sample, perhaps a STATUS and a BOARD_STATUS).
const MAX_LOST_AT_LOSS: u64 = 3;
/// The boards of the ESP-NOW sim start one after another on one clock: the first samples wait
/// for the other boards' DMP initialisation. Latency is checked after this.
const AFTER_START_US: u64 = 1_000_000;

/// Host commands of the UDP run, ms and nonces.
const PING_1_MS: u32 = 3000;
const PING_1: u32 = 0x0000_1111;
const NARROW_MS: u32 = 4000;
const WIDEN_MS: u32 = 4500;
const HELLO_REQ_MS: u32 = 5000;
const PING_2_MS: u32 = 21_000;
const PING_2: u32 = 0x0000_2222;

/// One line of truth.txt per key.
type Truth = HashMap<String, Vec<i64>>;

fn truth_of(text: &str) -> Truth {
    text.lines()
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            let k = it.next()?.to_string();
            Some((k, it.map(|v| v.parse().expect("number")).collect()))
        })
        .collect()
}

fn t(truth: &Truth, key: &str, i: usize) -> i64 {
    truth.get(key).and_then(|v| v.get(i)).copied().expect(key)
}

fn t_us(truth: &Truth, key: &str, i: usize) -> u64 {
    u64::try_from(t(truth, key, i)).expect("non-negative") * US_PER_MS
}

/// Write a "<t_ms> <hex>" script, build `name` from `main` + COMMON (+ `extra`), run it.
fn run(
    name: &str,
    main: &str,
    extra: &[&str],
    script: &[(u32, Vec<u8>)],
) -> Option<(tempfile::TempDir, Truth)> {
    if !firmware::have_gxx() {
        return None;
    }
    let mut sources = vec![main];
    sources.extend_from_slice(COMMON);
    sources.extend_from_slice(extra);
    let exe = firmware::build(name, &sources, INCLUDES);
    let dir = tempfile::tempdir().expect("tempdir");
    let cmd = dir.path().join("commands.txt");
    let lines: Vec<String> = script
        .iter()
        .map(|(t, b)| {
            let hex: Vec<String> = b.iter().map(|x| format!("{x:02x}")).collect();
            format!("{t} {}", hex.join(" "))
        })
        .collect();
    std::fs::write(&cmd, lines.join("\n") + "\n").expect("commands");
    firmware::run(&exe, &[dir.path(), Path::new(&cmd)]);
    let truth = truth_of(&std::fs::read_to_string(dir.path().join("truth.txt")).expect("truth"));
    Some((dir, truth))
}

/// Little-endian reader over the sims' record files.
struct Records<'a> {
    b: &'a [u8],
    i: usize,
}

impl<'a> Records<'a> {
    fn take(&mut self, n: usize) -> &'a [u8] {
        let s = &self.b[self.i..self.i + n];
        self.i += n;
        s
    }
    fn le(&mut self, n: usize) -> u64 {
        self.take(n)
            .iter()
            .rev()
            .fold(0, |v, &x| (v << 8) | u64::from(x))
    }
    fn more(&self) -> bool {
        self.i < self.b.len()
    }
}

/// Every 0x00-terminated piece of a packet must be a CRC-valid frame; nothing else may be in
/// it (no lone delimiter, no trailing bytes). Returns the frames' message types.
fn complete_frames(packet: &[u8]) -> Result<Vec<u8>, String> {
    if packet.last() != Some(&0) {
        return Err("does not end with a delimiter".into());
    }
    packet[..packet.len() - 1]
        .split(|&b| b == 0)
        .map(|piece| {
            if piece.is_empty() {
                return Err("empty frame".to_string());
            }
            decode_frame(piece)
                .map(|f| f.msg_type)
                .map_err(|e| e.to_string())
        })
        .collect()
}

fn sample_of(m: &Message) -> Option<&Sample> {
    match m {
        Message::Sample(s) => Some(s),
        _ => None,
    }
}

fn device_t(s: &Sample) -> u64 {
    u64::from(s.device_time_us.expect("every frame sample has t_us"))
}

fn fields_of(s: &Sample) -> u8 {
    u8::from(s.quat_wxyz.is_some())
        | u8::from(s.accel_mps2.is_some()) << 1
        | u8::from(s.gyro_radps.is_some()) << 2
        | u8::from(s.mag_ut.is_some() || s.flags.has(SampleFlags::MAG_STALE)) << 3
}

// ---- Wi-Fi UDP ----

/// One UDP datagram as the fake socket saw it.
struct Datagram {
    t_us: u64,
    power_save_off: bool,
    bytes: Vec<u8>,
}

/// The UDP run: datagrams, their messages (each with its datagram's send time), truth.
struct UdpRun {
    datagrams: Vec<Datagram>,
    msgs: Vec<(u64, Message)>,
    truth: Truth,
    problems: u64,
    lost_frames: u64,
}

fn udp_script() -> Vec<(u32, Vec<u8>)> {
    let cmd = |seq: u16, c: Command| {
        let mut w = Vec::new();
        encode_command(seq, &c, &mut w);
        w
    };
    vec![
        (PING_1_MS, cmd(0, Command::Ping { nonce: PING_1 })),
        (
            NARROW_MS,
            cmd(
                1,
                Command::SetFields {
                    id: 0xFF,
                    fields: field::QUAT,
                },
            ),
        ),
        (
            WIDEN_MS,
            cmd(
                2,
                Command::SetFields {
                    id: 0xFF,
                    fields: 0x0F,
                },
            ),
        ),
        (HELLO_REQ_MS, cmd(3, Command::HelloReq)),
        (PING_2_MS, cmd(4, Command::Ping { nonce: PING_2 })),
    ]
}

fn udp() -> Option<&'static UdpRun> {
    static RUN: OnceLock<Option<UdpRun>> = OnceLock::new();
    RUN.get_or_init(|| {
        let (dir, truth) = run("board_sim", "host/board_sim.cpp", &[], &udp_script())?;
        let raw = std::fs::read(dir.path().join("datagrams.bin")).expect("datagrams");
        let mut r = Records { b: &raw, i: 0 };
        let mut datagrams = Vec::new();
        while r.more() {
            let t_us = r.le(8);
            let power_save_off = r.le(1) == 1;
            let n = usize::try_from(r.le(2)).expect("len");
            datagrams.push(Datagram {
                t_us,
                power_save_off,
                bytes: r.take(n).to_vec(),
            });
        }
        // One decoder for the board (a board = its source address): datagrams in order.
        let mut dec = FrameDecoder::new();
        let mut msgs = Vec::new();
        let mut out = Vec::new();
        for d in &datagrams {
            dec.feed(&d.bytes, &mut out);
            msgs.extend(out.drain(..).map(|m| (d.t_us, m)));
        }
        let st = dec.stats();
        Some(UdpRun {
            datagrams,
            msgs,
            truth,
            problems: st.crc_errors + st.framing_errors + st.parse_errors,
            lost_frames: st.lost_frames,
        })
    })
    .as_ref()
}

fn board_statuses(msgs: &[(u64, Message)]) -> Vec<(u64, BoardStatus)> {
    msgs.iter()
        .filter_map(|(t, m)| match m {
            Message::BoardStatus(s) => Some((*t, *s)),
            _ => None,
        })
        .collect()
}

/// (start, end) of each stretch of datagrams without a gap longer than the AP outage's start.
fn connected_spans(run: &UdpRun) -> Vec<(u64, u64)> {
    let mut spans: Vec<(u64, u64)> = Vec::new();
    for d in &run.datagrams {
        match spans.last_mut() {
            Some(s) if d.t_us - s.1 < SLACK_US => s.1 = d.t_us,
            _ => spans.push((d.t_us, d.t_us)),
        }
    }
    spans
}

#[test]
fn udp_datagrams_hold_complete_frames_only() {
    let Some(run) = udp() else { return };
    let max = usize::try_from(t(&run.truth, "max_datagram", 0)).expect("max");
    assert!(
        run.datagrams.len() > 1000,
        "{} datagrams",
        run.datagrams.len()
    );
    for (i, d) in run.datagrams.iter().enumerate() {
        assert!(
            d.bytes.len() <= max,
            "datagram {i}: {} bytes",
            d.bytes.len()
        );
        let types = complete_frames(&d.bytes).unwrap_or_else(|e| panic!("datagram {i}: {e}"));
        assert!(!types.is_empty());
        // Each datagram decodes on its own, with nothing left over.
        let mut dec = FrameDecoder::new();
        let mut out = Vec::new();
        dec.feed(&d.bytes, &mut out);
        assert_eq!(out.len(), types.len(), "datagram {i}");
        assert!(out.iter().all(Message::is_good), "datagram {i}: {out:?}");
    }
    assert_eq!(run.problems, 0);
    // Frames numbered but not yet sent when the AP vanished are lost; nothing is numbered
    // while the link is down. The board counts the same loss the host sees.
    let dropped = board_statuses(&run.msgs)
        .last()
        .expect("status")
        .1
        .dropped_frames;
    assert_eq!(run.lost_frames, u64::from(dropped), "host and board agree");
    assert!(
        run.lost_frames <= MAX_LOST_AT_LOSS,
        "{} lost",
        run.lost_frames
    );
}

#[test]
fn udp_hello_at_boot_after_the_reconnect_and_every_5_s() {
    let Some(run) = udp() else { return };
    let period = t_us(&run.truth, "hello_period_ms", 0);
    let first = complete_frames(&run.datagrams[0].bytes).expect("frames");
    assert_eq!(
        first[0],
        msg::HELLO,
        "the first frame the host ever gets is HELLO"
    );
    let spans = connected_spans(run);
    assert_eq!(spans.len(), 2, "up, AP gone, up again: {spans:?}");
    let after = run
        .datagrams
        .iter()
        .find(|d| d.t_us >= spans[1].0)
        .expect("datagrams after the reconnect");
    assert_eq!(
        complete_frames(&after.bytes).expect("frames")[0],
        msg::HELLO
    );
    let hellos: Vec<(u64, &DeviceInfo)> = run
        .msgs
        .iter()
        .filter_map(|(t, m)| match m {
            Message::Hello(h) => Some((*t, h)),
            _ => None,
        })
        .collect();
    for w in hellos.windows(2) {
        let in_one_span = spans.iter().any(|s| w[0].0 >= s.0 && w[1].0 <= s.1);
        if in_one_span {
            assert!(
                w[1].0 - w[0].0 <= period + SLACK_US,
                "HELLO gap {} µs",
                w[1].0 - w[0].0
            );
        }
    }
    let h = hellos.last().expect("HELLO").1;
    assert_eq!(h.firmware, "armcap-esp32-0.1.0");
    assert_eq!(h.sensors.len(), 1);
    assert_eq!(
        (h.sensors[0].id, h.sensors[0].rate_hz),
        (UDP_SENSOR_ID, 100)
    );
}

#[test]
fn udp_every_sample_carries_sequence_and_timestamp() {
    let Some(run) = udp() else { return };
    let samples: Vec<&Sample> = run.msgs.iter().filter_map(|(_, m)| sample_of(m)).collect();
    assert!(samples.iter().all(|s| s.sensor_id == UDP_SENSOR_ID));
    assert!(
        samples
            .iter()
            .all(|s| s.seq.is_some() && s.device_time_us.is_some())
    );
    let spans = connected_spans(run);
    let mut gaps = Vec::new();
    for w in samples.windows(2) {
        let gap = w[1].seq.expect("seq").gap_since(w[0].seq.expect("seq"));
        let dt = device_t(w[1]) - device_t(w[0]);
        if gap == 0 {
            assert!(
                dt < 3 * PERIOD_US,
                "t_us step {dt} µs without a sequence gap"
            );
        } else {
            gaps.push((gap, dt));
        }
    }
    // The one gap is the outage: the DMP kept counting, and t_us says how long it was.
    assert_eq!(gaps.len(), 1, "{gaps:?}");
    let (lost, dt) = gaps[0];
    let want = (spans[1].0 - spans[0].1) / PERIOD_US;
    assert!(
        u64::from(lost).abs_diff(want) < 5,
        "lost {lost}, outage {want} periods"
    );
    assert!(
        (dt / PERIOD_US).abs_diff(u64::from(lost) + 1) <= 1,
        "{dt} µs vs {lost}"
    );
    let made = u64::try_from(t(&run.truth, "packets", 0)).expect("packets");
    assert!(
        samples.len() as u64 + u64::from(lost) + 200 > made,
        "{} of {made}",
        samples.len()
    );
    // Orientation follows the fake's turn about z.
    let rate = t(&run.truth, "yaw_rate_mdps", 0) as f64 / 1000.0;
    for s in samples.iter().step_by(50) {
        let q = s.quat_wxyz.expect("quat");
        let yaw = 2.0 * q[3].atan2(q[0]).to_degrees();
        let truth = rate * device_t(s) as f64 * 1e-6;
        let err = (yaw - truth + 540.0).rem_euclid(360.0) - 180.0;
        assert!(err.abs() < rate * 0.025 + 0.05, "yaw off by {err}°");
    }
}

#[test]
fn udp_reconnects_after_the_access_point_loss_with_back_off() {
    let Some(run) = udp() else { return };
    let (down, up) = (
        t_us(&run.truth, "ap_down_ms", 0),
        t_us(&run.truth, "ap_down_ms", 1),
    );
    let timeout = t(&run.truth, "connect_timeout_ms", 0);
    let (min, max) = (
        t(&run.truth, "reconnect_ms", 0),
        t(&run.truth, "reconnect_ms", 1),
    );
    let starts = run.truth.get("station_starts_ms").expect("starts");
    // First attempt at boot; after the loss: wait min, then each timed-out attempt doubles it.
    let mut want = vec![starts[0]];
    let mut next = i64::try_from(down / US_PER_MS).expect("ms") + min;
    let mut wait = min;
    while want.len() < starts.len() {
        want.push(next);
        wait = (wait * 2).min(max);
        next += timeout + wait;
    }
    assert!(
        starts.len() >= 3,
        "retries while the AP is gone: {starts:?}"
    );
    for (got, w) in starts.iter().zip(&want) {
        assert!(
            (got - w).abs() <= 2,
            "attempts {starts:?}, expected {want:?}"
        );
    }
    let spans = connected_spans(run);
    assert!(spans[0].1 < down + SLACK_US && spans[1].0 > up, "{spans:?}");
    let last_start = u64::try_from(*starts.last().expect("start")).expect("ms") * US_PER_MS;
    let assoc = t_us(&run.truth, "associate_ms", 0);
    assert!(spans[1].0 >= last_start + assoc && spans[1].0 < last_start + assoc + SLACK_US);
    let st = board_statuses(&run.msgs);
    assert!(
        st.iter().all(|(t, s)| (s.reconnects == 0) == (*t < down)),
        "{st:?}"
    );
    let back = run.msgs.iter().any(|(_, m)| {
        matches!(m, Message::Log { level: 2, text } if text.starts_with("wifi: link back after") && text.contains("reconnect 1"))
    });
    assert!(back, "the board says it is back");
}

#[test]
fn udp_power_save_is_off_whenever_the_board_sends() {
    let Some(run) = udp() else { return };
    assert!(run.datagrams.iter().all(|d| d.power_save_off));
    assert_eq!(t(&run.truth, "datagrams_with_power_save_on", 0), 0);
    // The fake puts the radio back in modem sleep on every start: one disable per connection.
    let connections = connected_spans(run).len() as i64;
    assert!(t(&run.truth, "power_save_disable_calls", 0) >= connections);
    assert_eq!(
        t(&run.truth, "socket_opens", 0),
        connections,
        "socket reopened per connection"
    );
    let errors = run
        .msgs
        .iter()
        .filter(|(_, m)| matches!(m, Message::Log { level: 0, .. }));
    assert_eq!(errors.count(), 0, "no 'power save still on' error");
}

#[test]
fn udp_board_answers_ping_within_one_loop_pass() {
    let Some(run) = udp() else { return };
    for (sent_ms, nonce) in [(PING_1_MS, PING_1), (PING_2_MS, PING_2)] {
        let sent = u64::from(sent_ms) * US_PER_MS;
        let (at, t_us) = run
            .msgs
            .iter()
            .find_map(|(at, m)| match m {
                Message::Pong { nonce: n, t_us } if *n == nonce => Some((*at, *t_us)),
                _ => None,
            })
            .expect("PONG");
        assert!(
            at >= sent && at - sent < PONG_WITHIN_US,
            "PONG {} µs after",
            at - sent
        );
        let t_us = u64::from(t_us);
        assert!(
            t_us >= sent && t_us <= at,
            "PONG t_us {t_us} between {sent} and {at}"
        );
    }
}

#[test]
fn udp_board_status_reports_battery_rssi_channel_and_uptime() {
    let Some(run) = udp() else { return };
    let st = board_statuses(&run.msgs);
    let period = t_us(&run.truth, "board_status_period_ms", 0);
    assert!(
        st.len() as u64 * period > 10_000_000,
        "{} BOARD_STATUS",
        st.len()
    );
    let down = t_us(&run.truth, "ap_down_ms", 0);
    for (at, s) in &st {
        assert_eq!(s.link, BoardLink::WifiUdp);
        assert_eq!(s.battery_mv, Some(3812));
        assert_eq!(
            s.rssi_dbm,
            Some(i8::try_from(t(&run.truth, "ap_rssi_dbm", 0)).expect("rssi"))
        );
        assert_eq!(s.channel, Some(6));
        if *at < down {
            assert_eq!(
                s.dropped_frames, 0,
                "nothing dropped before the AP vanished"
            );
        }
        let up = u64::from(s.uptime_ms) * US_PER_MS;
        assert!(
            up <= *at && *at - up < PONG_WITHIN_US,
            "uptime {up} at {at}"
        );
    }
}

#[test]
fn udp_set_fields_by_udp_narrows_the_samples() {
    let Some(run) = udp() else { return };
    let ms = |x: u32| u64::from(x) * US_PER_MS;
    let fields: Vec<u8> = run
        .msgs
        .iter()
        .filter(|(at, _)| (ms(NARROW_MS) + 100_000..ms(WIDEN_MS)).contains(at))
        .filter_map(|(_, m)| sample_of(m))
        .map(fields_of)
        .collect();
    assert!(
        !fields.is_empty() && fields.iter().all(|&f| f == field::QUAT),
        "{fields:?}"
    );
    let wide = run
        .msgs
        .iter()
        .filter(|(at, _)| *at > ms(WIDEN_MS) + 100_000)
        .filter_map(|(_, m)| sample_of(m))
        .any(|s| fields_of(s) == 0x0F);
    assert!(wide, "SET_FIELDS 0x0F restores the raw channels");
}

// ---- ESP-NOW boards and the dongle ----

const DONGLE_PING_MS: u32 = 1000;
const DONGLE_PING: u32 = 0x00D0_D0D0;
const BOARD_PING_MS: u32 = 2000;
const BOARD_PING: u32 = 0x00B0_B0B2;
/// Board 2 gets the PING; board 0 gets SET_FIELDS (quaternions only); every board HELLO_REQ.
const PINGED_BOARD: usize = 2;
const NARROWED_BOARD: usize = 0;
const NARROW_BOARD_MS: u32 = 3000;
const HELLO_ALL_MS: u32 = 9500;

/// One ESP-NOW packet as the fake air saw it.
struct AirPacket {
    sent_us: u64,
    to_dongle: bool,
    bytes: Vec<u8>,
}

struct EspNowRun {
    air: Vec<AirPacket>,
    /// Messages the host decoded from the dongle's serial port, in order.
    msgs: Vec<Message>,
    truth: Truth,
    problems: u64,
    lost_frames: u64,
}

impl EspNowRun {
    fn mac(&self, board: usize) -> BoardTag {
        let v = self.truth.get(&format!("board{board}_mac")).expect("mac");
        let mut m = [0u8; 6];
        for (d, s) in m.iter_mut().zip(v) {
            *d = u8::try_from(*s).expect("byte");
        }
        BoardTag(m)
    }
    /// The FORWARDs of one board.
    fn of(&self, board: usize) -> Vec<&Forwarded> {
        let tag = self.mac(board);
        self.msgs
            .iter()
            .filter_map(|m| match m {
                Message::Forwarded(f) if f.board == tag => Some(f),
                _ => None,
            })
            .collect()
    }
}

fn espnow_script() -> Vec<(u32, Vec<u8>)> {
    // The boards' MACs in espnow_sim.cpp: 24:6f:28:00:00:0(i+1).
    let tag = |i: u8| BoardTag([0x24, 0x6f, 0x28, 0x00, 0x00, i + 1]);
    let send_to = |seq: u16, board: BoardTag, inner: u16, c: Command| {
        let mut w = Vec::new();
        encode_send_to(seq, board, inner, &c, &mut w);
        w
    };
    let mut ping = Vec::new();
    encode_command(0, &Command::Ping { nonce: DONGLE_PING }, &mut ping);
    let narrow = Command::SetFields {
        id: 0xFF,
        fields: field::QUAT,
    };
    vec![
        (DONGLE_PING_MS, ping),
        (
            BOARD_PING_MS,
            send_to(1, tag(2), 0, Command::Ping { nonce: BOARD_PING }),
        ),
        (NARROW_BOARD_MS, send_to(2, tag(0), 0, narrow)),
        (
            HELLO_ALL_MS,
            send_to(3, BoardTag::BROADCAST, 1, Command::HelloReq),
        ),
    ]
}

fn espnow() -> Option<&'static EspNowRun> {
    static RUN: OnceLock<Option<EspNowRun>> = OnceLock::new();
    RUN.get_or_init(|| {
        let (dir, truth) = run(
            "espnow_sim",
            "host/espnow_sim.cpp",
            &["armcap_dongle/dongle.cpp"],
            &espnow_script(),
        )?;
        let raw = std::fs::read(dir.path().join("air.bin")).expect("air");
        let mut r = Records { b: &raw, i: 0 };
        let mut air = Vec::new();
        while r.more() {
            let sent_us = r.le(8);
            let to_dongle = r.le(1) == 1;
            let _delivered = r.le(1);
            let _mac = r.take(6);
            let _rssi = r.le(1);
            let n = usize::try_from(r.le(2)).expect("len");
            air.push(AirPacket {
                sent_us,
                to_dongle,
                bytes: r.take(n).to_vec(),
            });
        }
        let serial = std::fs::read(dir.path().join("serial.bin")).expect("serial");
        let mut dec = FrameDecoder::new();
        let mut msgs = Vec::new();
        // The host reads in odd-sized chunks.
        for chunk in serial.chunks(61) {
            dec.feed(chunk, &mut msgs);
        }
        let st = dec.stats();
        Some(EspNowRun {
            air,
            msgs,
            truth,
            problems: st.crc_errors + st.framing_errors + st.parse_errors,
            lost_frames: st.lost_frames,
        })
    })
    .as_ref()
}

#[test]
fn espnow_packets_hold_complete_frames_within_250_bytes() {
    let Some(run) = espnow() else { return };
    let max = usize::try_from(t(&run.truth, "espnow_max_payload", 0)).expect("max");
    let mut from_boards = 0;
    for (i, p) in run.air.iter().enumerate() {
        assert!(p.bytes.len() <= max, "packet {i}: {} bytes", p.bytes.len());
        let types = complete_frames(&p.bytes).unwrap_or_else(|e| panic!("packet {i}: {e}"));
        if p.to_dongle {
            from_boards += 1;
        } else {
            assert_eq!(types.len(), 1, "the dongle sends one command per packet");
            assert!(types[0] >= 0x80, "host command types only: {types:?}");
        }
    }
    assert!(from_boards > 3000, "{from_boards} packets from the boards");
}

#[test]
fn dongle_serial_decodes_into_per_board_frames() {
    let Some(run) = espnow() else { return };
    assert_eq!(
        (run.problems, run.lost_frames),
        (0, 0),
        "the dongle's own link is clean"
    );
    let away = usize::try_from(t(&run.truth, "away_board", 0)).expect("board");
    let (from, to) = (
        t_us(&run.truth, "away_ms", 0),
        t_us(&run.truth, "away_ms", 1),
    );
    for b in 0..3 {
        let fwd = run.of(b);
        let Some(Message::Hello(h)) = fwd.first().map(|f| f.message.as_ref()) else {
            panic!("board {b}: first forwarded frame {:?}", fwd.first())
        };
        assert_eq!(
            h.sensors.iter().map(|s| s.id).collect::<Vec<_>>(),
            [b as u8]
        );
        // The board's own link_seq: gaps only while it was out of range.
        for w in fwd.windows(2) {
            let step = w[1].link_seq.wrapping_sub(w[0].link_seq);
            let t = u64::from(w[1].dongle_time_us);
            let excused = b == away && t > from && t < to + SLACK_US;
            assert!(
                step == 1 || excused,
                "board {b}: link_seq step {step} at {t} µs"
            );
        }
        let samples: Vec<&Sample> = fwd.iter().filter_map(|f| sample_of(&f.message)).collect();
        assert!(
            samples
                .iter()
                .all(|s| s.sensor_id == b as u8 && s.seq.is_some())
        );
        let made = u64::try_from(t(&run.truth, &format!("board{b}_packets"), 0)).expect("n");
        let share = if b == away { 6 } else { 9 };
        assert!(
            samples.len() as u64 * 10 > made * share,
            "board {b}: {} of {made}",
            samples.len()
        );
        for w in samples.windows(2) {
            let gap = w[1].seq.expect("seq").gap_since(w[0].seq.expect("seq"));
            let excused = b == away && device_t(w[1]) > from && device_t(w[0]) < to;
            assert!(
                gap == 0 || excused,
                "board {b}: {gap} samples lost at {}",
                device_t(w[1])
            );
        }
    }
}

#[test]
fn dongle_tags_every_frame_with_rssi_and_receive_time() {
    let Some(run) = espnow() else { return };
    for b in 0..3 {
        let rssi = i8::try_from(t(&run.truth, &format!("board{b}_rssi_dbm"), 0)).expect("rssi");
        let fwd = run.of(b);
        assert!(fwd.iter().all(|f| f.rssi_dbm == Some(rssi)), "board {b}");
        // Board and dongle share the simulated clock: receive time - sample time = latency.
        for f in fwd
            .iter()
            .filter(|f| u64::from(f.dongle_time_us) > AFTER_START_US)
        {
            if let Some(s) = sample_of(&f.message) {
                let lat = u64::from(f.dongle_time_us).checked_sub(device_t(s));
                assert!(
                    lat.is_some_and(|l| l < 30_000),
                    "board {b}: latency {lat:?}"
                );
            }
        }
        let rx: Vec<u32> = fwd.iter().map(|f| f.dongle_time_us).collect();
        assert!(
            rx.windows(2).all(|w| w[1] >= w[0]),
            "board {b}: receive times in order"
        );
    }
}

#[test]
fn dongle_answers_ping_itself_and_routes_commands_to_one_board() {
    let Some(run) = espnow() else { return };
    let pong = run.msgs.iter().find_map(|m| match m {
        Message::Pong { nonce, t_us } if *nonce == DONGLE_PING => Some(*t_us),
        _ => None,
    });
    let pong_us = u64::from(pong.expect("the dongle's own PONG"));
    let sent = u64::from(DONGLE_PING_MS) * US_PER_MS;
    assert!(
        pong_us >= sent && pong_us - sent < PONG_WITHIN_US,
        "dongle PONG at {pong_us}"
    );
    for b in 0..3 {
        let pongs: Vec<(u32, u32)> = run
            .of(b)
            .iter()
            .filter_map(|f| match f.message.as_ref() {
                Message::Pong { nonce, t_us } => Some((*nonce, *t_us)),
                _ => None,
            })
            .collect();
        if b == PINGED_BOARD {
            let [(nonce, t_us)] = pongs[..] else {
                panic!("board {b}: {pongs:?}")
            };
            let sent = u64::from(BOARD_PING_MS) * US_PER_MS;
            assert_eq!(nonce, BOARD_PING);
            assert!(
                u64::from(t_us) - sent < PONG_WITHIN_US * 2,
                "board PONG {t_us}"
            );
        } else {
            assert!(pongs.is_empty(), "board {b} was not pinged: {pongs:?}");
        }
    }
    let after = u64::from(NARROW_BOARD_MS) * US_PER_MS + SLACK_US;
    for b in 0..3 {
        let late: Vec<u8> = run
            .of(b)
            .iter()
            .filter_map(|f| sample_of(&f.message))
            .filter(|s| device_t(s) > after)
            .map(fields_of)
            .collect();
        let narrowed = late.iter().all(|&f| f == field::QUAT);
        assert_eq!(
            narrowed,
            b == NARROWED_BOARD,
            "board {b}: fields {:?}",
            &late[..5]
        );
    }
    let hello_all = u64::from(HELLO_ALL_MS) * US_PER_MS;
    for b in 0..3 {
        let hello = run.of(b).iter().any(|f| {
            matches!(f.message.as_ref(), Message::Hello(_))
                && u64::from(f.dongle_time_us).abs_diff(hello_all) < 50_000
        });
        assert!(
            hello,
            "board {b}: HELLO_REQ to every board answered at once"
        );
    }
    assert_eq!(
        t(&run.truth, "dongle_commands_routed", 0),
        5,
        "1 + 1 + 3 boards"
    );
    assert_eq!(t(&run.truth, "dongle_commands_refused", 0), 0);
}

#[test]
fn espnow_board_counts_the_reconnect_and_says_hello_when_back_in_range() {
    let Some(run) = espnow() else { return };
    let away = usize::try_from(t(&run.truth, "away_board", 0)).expect("board");
    let to = t_us(&run.truth, "away_ms", 1);
    let fwd = run.of(away);
    let back = fwd
        .iter()
        .find(|f| u64::from(f.dongle_time_us) >= to)
        .expect("frames after the gap");
    assert!(u64::from(back.dongle_time_us) < to + SLACK_US);
    let hello = fwd.iter().any(|f| {
        matches!(f.message.as_ref(), Message::Hello(_))
            && (to..to + SLACK_US).contains(&u64::from(f.dongle_time_us))
    });
    assert!(hello, "HELLO right after the link came back");
    let statuses: Vec<BoardStatus> = fwd
        .iter()
        .filter_map(|f| match f.message.as_ref() {
            Message::BoardStatus(s) => Some(*s),
            _ => None,
        })
        .collect();
    let last = statuses.last().expect("BOARD_STATUS");
    assert_eq!((last.link, last.reconnects), (BoardLink::EspNow, 1));
    assert_eq!(t(&run.truth, &format!("board{away}_reconnects"), 0), 1);
    for b in (0..3).filter(|&b| b != away) {
        let s = run
            .of(b)
            .iter()
            .rev()
            .find_map(|f| match f.message.as_ref() {
                Message::BoardStatus(s) => Some(*s),
                _ => None,
            });
        assert_eq!(s.map(|s| s.reconnects), Some(0), "board {b}");
    }
    assert!(fwd.iter().any(|f| matches!(f.message.as_ref(),
        Message::Log { text, .. } if text.starts_with("espnow: dongle answering again"))));
}

#[test]
fn dongle_introduces_itself_and_keeps_power_save_off() {
    let Some(run) = espnow() else { return };
    let Some(Message::Hello(h)) = run.msgs.first() else {
        panic!("{:?}", run.msgs.first())
    };
    assert_eq!(
        (h.firmware.as_str(), h.sensors.len()),
        ("armcap-dongle-0.1.0", 0)
    );
    let own: Vec<&BoardStatus> = run
        .msgs
        .iter()
        .filter_map(|m| match m {
            Message::BoardStatus(s) => Some(s),
            _ => None,
        })
        .collect();
    assert!(own.len() >= 10, "{} dongle BOARD_STATUS", own.len());
    assert!(
        own.iter()
            .all(|s| s.link == BoardLink::Dongle && s.channel == Some(1))
    );
    assert!(
        own.iter()
            .all(|s| s.battery_mv.is_none() && s.dropped_frames == 0)
    );
    let mac_line = run.msgs.iter().any(|m| {
        matches!(m, Message::Log { text, .. } if text.contains("DONGLE_MAC") && text.ends_with("34:85:18:00:d0:01"))
    });
    assert!(mac_line, "the dongle names its MAC for the boards' config");
    assert_eq!(t(&run.truth, "dongle_power_save_off", 0), 1);
    for b in 0..3 {
        assert!(t(&run.truth, &format!("board{b}_power_save_disable_calls"), 0) >= 1);
    }
    // The air log is in send order (sanity for the other tests' timing).
    assert!(run.air.windows(2).all(|w| w[1].sent_us >= w[0].sent_us));
}

// ---- The C++ unit tests of `make -C firmware test`, run here too (CI runs cargo) ----

#[test]
fn cpp_wireless_unit_tests_pass() {
    if !firmware::have_gxx() {
        return;
    }
    let exe = firmware::build(
        "test_wireless",
        &[
            "test/test_wireless.cpp",
            "common/frame_encoder.cpp",
            "common/out_queue.cpp",
            "common/wireless.cpp",
            "common/frame_reader.cpp",
            "common/packet_port.cpp",
            "armcap_esp32/link_supervisor.cpp",
            "armcap_dongle/dongle.cpp",
        ],
        INCLUDES,
    );
    let out = String::from_utf8(firmware::run(&exe, &[])).expect("utf8");
    assert!(out.contains(", 0 failures"), "{out}");
}

#[test]
fn cpp_board_unit_tests_pass() {
    if !firmware::have_gxx() {
        return;
    }
    let mut sources = vec!["test/test_boards.cpp"];
    sources.extend_from_slice(COMMON);
    let exe = firmware::build("test_boards", &sources, INCLUDES);
    let out = String::from_utf8(firmware::run(&exe, &[])).expect("utf8");
    assert!(out.contains(", 0 failures"), "{out}");
}
