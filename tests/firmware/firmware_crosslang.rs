//! Cross-language tests: the firmware's C++ encoder against armcap's Rust frame codec.
//!
//! Owns the comparison of `firmware/host/emit_frames.cpp` output with `FrameDecoder` and the
//! Rust encoders, and of Rust-made commands with the firmware's `CommandParser`. Must not touch
//! the library: g++ is driven from here (see `support::firmware`); skipped loudly without g++.

use crate::support::firmware;
use armcap::protocol::frame::{
    FrameDecoder, RawSampleFrame, Scales, encode_frame, encode_hello, encode_log, encode_sample,
    encode_status, msg, to_sample,
};
use armcap::protocol::{
    BusSlot, Decoder, DeviceInfo, DeviceStatus, Message, SensorInfo, SensorStatus, Seq,
};
use std::collections::HashMap;
use std::path::Path;

const ENCODER: &[&str] = &["common/frame_encoder.cpp"];
/// Frames the script skips on purpose (its `G` line); the decoder must count exactly these.
const SCRIPTED_GAP: u64 = 3;

/// One frame the C++ script says it encoded, with its link sequence.
#[derive(Debug)]
enum Expected {
    Sample(u16, RawSampleFrame),
    Hello(u16, DeviceInfo),
    Status(u16, DeviceStatus),
    Log(u16, u8, String),
    Pong(u16, u32, u32),
    Gap(u16),
}

fn nums<T: std::str::FromStr>(it: &mut std::str::SplitWhitespace<'_>) -> T
where
    T::Err: std::fmt::Debug,
{
    it.next().expect("field").parse().expect("number")
}

fn f32_bits(it: &mut std::str::SplitWhitespace<'_>) -> f32 {
    f32::from_bits(u32::from_str_radix(it.next().expect("float"), 16).expect("hex"))
}

fn parse_sample(it: &mut std::str::SplitWhitespace<'_>) -> Expected {
    let seq = nums(it);
    let (sensor_id, fields, flags): (u8, u8, u8) = (nums(it), nums(it), nums(it));
    let (sample_seq, t_us) = (nums(it), nums(it));
    let v: Vec<i16> = (0..13).map(|_| nums(it)).collect();
    let pick = |bit: u8, r: std::ops::Range<usize>| (fields & bit != 0).then(|| v[r].to_vec());
    let f = RawSampleFrame {
        sensor_id,
        flags,
        sample_seq,
        t_us,
        quat: pick(1, 0..4).map(|q| [q[0], q[1], q[2], q[3]]),
        accel: pick(2, 4..7).map(|a| [a[0], a[1], a[2]]),
        gyro: pick(4, 7..10).map(|g| [g[0], g[1], g[2]]),
        mag: pick(8, 10..13).map(|m| [m[0], m[1], m[2]]),
    };
    assert_eq!(f.fields(), fields);
    Expected::Sample(seq, f)
}

/// A HELLO slot pair as the firmware prints it (0xFF = none).
fn slot(bus: u8, mux: u8) -> Option<BusSlot> {
    (bus != 0xFF).then_some(BusSlot {
        bus,
        mux_channel: (mux != 0xFF).then_some(mux),
    })
}

fn parse_hello(it: &mut std::str::SplitWhitespace<'_>) -> Expected {
    let seq = nums(it);
    let firmware = it.next().expect("fw").to_string();
    let n: usize = nums(it);
    let sensors = (0..n)
        .map(|_| SensorInfo {
            id: nums(it),
            imu: nums(it),
            mag: nums(it),
            rate_hz: nums(it),
            accel_lsb_per_g: f32_bits(it),
            gyro_lsb_per_dps: f32_bits(it),
            mag_lsb_per_gauss: f32_bits(it),
            lpf_cutoff_hz: f32_bits(it),
            slot: slot(nums(it), nums(it)),
        })
        .collect();
    Expected::Hello(seq, DeviceInfo { firmware, sensors })
}

fn parse_status(it: &mut std::str::SplitWhitespace<'_>) -> Expected {
    let seq = nums(it);
    let uptime_ms = nums(it);
    let n: usize = nums(it);
    let sensors = (0..n)
        .map(|_| SensorStatus {
            id: nums(it),
            state: nums(it),
            err: nums(it),
            fifo_overflows: nums(it),
            i2c_errors: nums(it),
        })
        .collect();
    Expected::Status(seq, DeviceStatus { sensors, uptime_ms })
}

fn parse_expectations(text: &str) -> Vec<Expected> {
    text.lines()
        .map(|line| {
            let (tag, rest) = line.split_once(' ').expect("tagged line");
            let mut it = rest.split_whitespace();
            match tag {
                "S" => parse_sample(&mut it),
                "H" => parse_hello(&mut it),
                "T" => parse_status(&mut it),
                "L" => {
                    let mut parts = rest.splitn(3, ' ');
                    let seq = parts.next().expect("seq").parse().expect("seq");
                    let level = parts.next().expect("level").parse().expect("level");
                    Expected::Log(seq, level, parts.next().unwrap_or("").to_string())
                }
                "P" => Expected::Pong(nums(&mut it), nums(&mut it), nums(&mut it)),
                "G" => Expected::Gap(nums(&mut it)),
                other => panic!("unknown expectation tag {other}"),
            }
        })
        .collect()
}

/// The wire bytes armcap's own encoder makes for an expected frame (None for a gap).
fn rust_encoding(e: &Expected) -> Option<Vec<u8>> {
    let mut out = Vec::new();
    match e {
        Expected::Sample(seq, f) => encode_sample(*seq, f, &mut out),
        Expected::Hello(seq, h) => encode_hello(*seq, h, &mut out),
        Expected::Status(seq, s) => encode_status(*seq, s, &mut out),
        Expected::Log(seq, level, text) => encode_log(*seq, *level, text, &mut out),
        Expected::Pong(seq, nonce, t_us) => {
            let mut p = nonce.to_le_bytes().to_vec();
            p.extend_from_slice(&t_us.to_le_bytes());
            encode_frame(msg::PONG, *seq, &p, &mut out);
        }
        Expected::Gap(_) => return None,
    }
    Some(out)
}

fn scales_of(s: &SensorInfo) -> Scales {
    Scales {
        accel_lsb_per_g: f64::from(s.accel_lsb_per_g),
        gyro_lsb_per_dps: f64::from(s.gyro_lsb_per_dps),
        mag_lsb_per_gauss: f64::from(s.mag_lsb_per_gauss),
    }
}

/// Build the emitter, run its script, return (wire bytes, expectations).
fn emitted() -> Option<(Vec<u8>, Vec<Expected>)> {
    if !firmware::have_gxx() {
        return None;
    }
    let mut sources = vec!["host/emit_frames.cpp"];
    sources.extend_from_slice(ENCODER);
    let exe = firmware::build("emit_frames", &sources, &[]);
    let dir = tempfile::tempdir().expect("tempdir");
    let (wire, expect) = (dir.path().join("wire.bin"), dir.path().join("expect.txt"));
    firmware::run(&exe, &[wire.as_path(), expect.as_path()]);
    let bytes = std::fs::read(&wire).expect("wire");
    let text = std::fs::read_to_string(&expect).expect("expectations");
    Some((bytes, parse_expectations(&text)))
}

#[test]
fn cpp_frames_are_byte_identical_to_rust_encoder() {
    let Some((wire, expected)) = emitted() else {
        return;
    };
    let mut pieces = wire.split(|&b| b == 0);
    assert_eq!(
        pieces.next(),
        Some(&[][..]),
        "stream must start with a lone 0x00"
    );
    let frames: Vec<&Expected> = expected
        .iter()
        .filter(|e| !matches!(e, Expected::Gap(_)))
        .collect();
    for (i, e) in frames.iter().enumerate() {
        let cpp = pieces.next().expect("a frame per expectation");
        let mut rust = rust_encoding(e).expect("frame");
        assert_eq!(rust.pop(), Some(0));
        assert_eq!(cpp, &rust[..], "frame {i} differs: {e:?}");
    }
    assert_eq!(
        pieces.next(),
        Some(&[][..]),
        "stream ends with the last delimiter"
    );
    assert_eq!(pieces.next(), None);
}

/// Feed in ever-changing chunk sizes so every frame boundary is split somewhere.
fn decode_chunked(wire: &[u8]) -> (Vec<Message>, FrameDecoder) {
    let mut dec = FrameDecoder::new();
    let mut out = Vec::new();
    let (mut i, mut step) = (0, 1);
    while i < wire.len() {
        let end = (i + step).min(wire.len());
        dec.feed(&wire[i..end], &mut out);
        i = end;
        step = step % 37 + 1;
    }
    (out, dec)
}

fn check_message(m: &Message, e: &Expected, scales: &HashMap<u8, Scales>) {
    match (m, e) {
        (Message::Sample(s), Expected::Sample(_, f)) => {
            let sc = scales
                .get(&f.sensor_id)
                .copied()
                .expect("HELLO before samples");
            assert_eq!(s, &to_sample(f, sc));
            let q = f.quat.map(|q| q.map(|x| f64::from(x) / 16384.0));
            assert_eq!(s.quat_wxyz, q, "quaternion is exact Q14");
            let overflow = f.mag.is_some_and(|m| m.contains(&-4096));
            assert_eq!(s.mag_ut.is_some(), f.mag.is_some() && !overflow);
        }
        (Message::Hello(h), Expected::Hello(_, x)) => assert_eq!(h, x),
        (Message::Status(s), Expected::Status(_, x)) => assert_eq!(s, x),
        (Message::Log { level, text }, Expected::Log(_, l, t)) => {
            assert_eq!((level, text), (l, t));
        }
        (Message::Pong { nonce, t_us }, Expected::Pong(_, n, t)) => {
            assert_eq!((nonce, t_us), (n, t));
        }
        _ => panic!("decoded {m:?}, expected {e:?}"),
    }
}

#[test]
fn rust_decoder_reads_every_cpp_value_with_wraps_and_no_errors() {
    let Some((wire, expected)) = emitted() else {
        return;
    };
    let (out, dec) = decode_chunked(&wire);
    let frames: Vec<&Expected> = expected
        .iter()
        .filter(|e| !matches!(e, Expected::Gap(_)))
        .collect();
    assert_eq!(out.len(), frames.len(), "one message per frame");
    let mut scales = HashMap::new();
    let mut last_seq: HashMap<u8, Seq> = HashMap::new();
    let mut wrapped = 0;
    for (m, e) in out.iter().zip(&frames) {
        if let Expected::Hello(_, h) = e {
            scales.extend(h.sensors.iter().map(|s| (s.id, scales_of(s))));
        }
        check_message(m, e, &scales);
        if let Message::Sample(s) = m {
            let seq = s.seq.expect("frame samples carry a sequence");
            if let Some(prev) = last_seq.insert(s.sensor_id, seq) {
                assert_eq!(seq.gap_since(prev), 0, "consecutive sample_seq");
                wrapped += usize::from(seq.value < prev.value);
            }
        }
    }
    assert!(
        wrapped >= 2,
        "sample_seq wrapped on two sensors ({wrapped})"
    );
    let link: Vec<u16> = frames.iter().filter_map(|e| link_seq(e)).collect();
    assert!(link.windows(2).any(|w| w[1] < w[0]), "link_seq wrapped");
    let st = dec.stats();
    assert_eq!(st.frames, frames.len() as u64);
    assert_eq!(
        (st.crc_errors, st.framing_errors, st.parse_errors),
        (0, 0, 0)
    );
    assert_eq!(st.lost_frames, SCRIPTED_GAP);
    assert_eq!(st.bytes, wire.len() as u64);
    let gaps: u64 = expected
        .iter()
        .map(|e| {
            if let Expected::Gap(n) = e {
                u64::from(*n)
            } else {
                0
            }
        })
        .sum();
    assert_eq!(gaps, SCRIPTED_GAP);
    assert_eq!(
        dec.scales(2).mag_lsb_per_gauss,
        3000.0,
        "QMC5883L scale from HELLO"
    );
}

fn link_seq(e: &Expected) -> Option<u16> {
    match e {
        Expected::Sample(s, _)
        | Expected::Hello(s, _)
        | Expected::Status(s, _)
        | Expected::Log(s, _, _)
        | Expected::Pong(s, _, _) => Some(*s),
        Expected::Gap(_) => None,
    }
}

#[test]
fn every_field_combination_is_covered() {
    let Some((_, expected)) = emitted() else {
        return;
    };
    let mut seen = [false; 16];
    for e in &expected {
        if let Expected::Sample(_, f) = e {
            seen[usize::from(f.fields())] = true;
        }
    }
    assert!(seen.iter().all(|&s| s), "fields seen: {seen:?}");
}

/// Host commands made by armcap's `encode_frame`, with noise the firmware must shrug off.
fn command_stream() -> Vec<u8> {
    let mut w = vec![0u8];
    encode_frame(msg::HELLO_REQ, 0, &[], &mut w);
    encode_frame(msg::STREAM, 1, &[0], &mut w);
    encode_frame(msg::STREAM, 2, &[1], &mut w);
    w.extend_from_slice(b"r\n"); // a stray teapot-viewer keystroke
    w.push(0);
    encode_frame(msg::SET_FIELDS, 3, &[0xFF, 0x0F], &mut w);
    encode_frame(msg::SET_FIELDS, 4, &[1, 0x01], &mut w);
    let mut bad = Vec::new();
    encode_frame(msg::PING, 5, &1u32.to_le_bytes(), &mut bad);
    bad[3] ^= 0x40; // flipped bit: CRC error
    w.extend_from_slice(&bad);
    encode_frame(msg::PING, 0xFFFF, &0xCAFE_F00Du32.to_le_bytes(), &mut w);
    encode_frame(msg::SET_FIELDS, 6, &[0, 0x30], &mut w); // reserved bits: parse error
    encode_frame(0x99, 7, &[], &mut w); // unknown command: parse error
    w
}

#[test]
fn firmware_parses_commands_made_by_rust() {
    if !firmware::have_gxx() {
        return;
    }
    let mut sources = vec!["host/parse_commands.cpp"];
    sources.extend_from_slice(ENCODER);
    let exe = firmware::build("parse_commands", &sources, &[]);
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("commands.bin");
    std::fs::write(&input, command_stream()).expect("write");
    let out = String::from_utf8(firmware::run(&exe, &[Path::new(&input)])).expect("utf8");
    let lines: Vec<&str> = out.lines().collect();
    let want = [
        "HELLO_REQ",
        "STREAM 0",
        "STREAM 1",
        "SET_FIELDS 255 15",
        "SET_FIELDS 1 1",
        &format!("PING {}", 0xCAFE_F00Du32),
        // frames, framing ("r\n"), crc, parse (reserved bits, unknown type)
        "STATS 6 1 1 2",
    ];
    assert_eq!(lines, want);
}

#[test]
fn cpp_encoder_unit_tests_pass() {
    if !firmware::have_gxx() {
        return;
    }
    let exe = firmware::build(
        "test_encoder",
        &[
            "test/test_encoder.cpp",
            "common/frame_encoder.cpp",
            "common/out_queue.cpp",
        ],
        &[],
    );
    let out = String::from_utf8(firmware::run(&exe, &[])).expect("utf8");
    assert!(out.contains(", 0 failures"), "{out}");
}
