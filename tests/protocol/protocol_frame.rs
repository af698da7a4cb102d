//! Frame protocol v1 decoder on byte literals: the spec's vectors, every split, garbage,
//! bad CRC, truncation, length rules, version byte, link-sequence wrap and HELLO scales.

use armcap::protocol::frame::{
    self, Command, FrameDecoder, MAX_FRAME, RawSampleFrame, cobs_decode, cobs_encode,
    crc16_ccitt_false, encode_command, encode_frame, encode_hello, encode_log, encode_pong,
    encode_sample, encode_status, msg,
};
use armcap::protocol::{
    Decoder, DeviceInfo, DeviceStatus, LinkStats, Message, Problem, SampleFlags, SensorInfo,
    SensorStatus,
};

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|h| u8::from_str_radix(h, 16).expect("hex"))
        .collect()
}

const SPEC_DECODED: &str =
    "01 10 02 01 01 01 00 00 07 00 40 42 0f 00 00 40 00 00 00 00 00 00 76 eb";
const SPEC_WIRE: &str =
    "07 01 10 02 01 01 01 01 02 07 04 40 42 0f 01 02 40 01 01 01 01 01 03 76 eb 00";

fn decode(bytes: &[u8]) -> (Vec<Message>, LinkStats) {
    let mut d = FrameDecoder::new();
    let mut out = Vec::new();
    d.feed(bytes, &mut out);
    (out, d.stats())
}

fn quat_frame(seq: u16, sample_seq: u16) -> Vec<u8> {
    let f = RawSampleFrame {
        sensor_id: 1,
        sample_seq,
        t_us: 1_000 * u32::from(sample_seq),
        quat: Some([16384, 0, 0, 0]),
        ..Default::default()
    };
    let mut w = Vec::new();
    encode_sample(seq, &f, &mut w);
    w
}

fn samples(out: &[Message]) -> Vec<u16> {
    out.iter()
        .filter_map(|m| match m {
            Message::Sample(s) => s.seq.map(|q| q.value as u16),
            _ => None,
        })
        .collect()
}

fn info() -> DeviceInfo {
    DeviceInfo {
        firmware: "armcap-fw 1.2.3".into(),
        sensors: vec![SensorInfo {
            id: 1,
            imu: 1,
            mag: 1,
            rate_hz: 100,
            accel_lsb_per_g: 8192.0,
            gyro_lsb_per_dps: 32.8,
            mag_lsb_per_gauss: 820.0,
            lpf_cutoff_hz: 42.0,
            slot: None,
        }],
    }
}

/// One of every device → host message.
fn mixed_stream() -> Vec<u8> {
    let mut w = vec![0];
    encode_hello(0, &info(), &mut w);
    w.extend(quat_frame(1, 7));
    let st = DeviceStatus {
        sensors: vec![SensorStatus {
            id: 1,
            state: 3,
            err: 0,
            fifo_overflows: 2,
            i2c_errors: 1,
        }],
        uptime_ms: 1234,
    };
    encode_status(2, &st, &mut w);
    encode_log(3, 2, "hello µT", &mut w);
    encode_pong(4, 99, 5, &mut w);
    w
}

proptest::proptest! {
    #[test]
    fn cobs_round_trips_and_never_emits_zero(data in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..700)) {
        let mut enc = Vec::new();
        cobs_encode(&data, &mut enc);
        proptest::prop_assert!(!enc.contains(&0));
        proptest::prop_assert!(enc.len() <= data.len() + data.len() / 254 + 1);
        let mut dec = Vec::new();
        proptest::prop_assert!(cobs_decode(&enc, &mut dec).is_some());
        proptest::prop_assert_eq!(dec, data);
    }
}

#[test]
fn crc_check_value() {
    assert_eq!(crc16_ccitt_false(b"123456789"), 0x29B1);
}

#[test]
fn spec_vector_decoded_and_wire_bytes() {
    let mut enc = Vec::new();
    cobs_encode(&hex(SPEC_DECODED), &mut enc);
    enc.push(0);
    assert_eq!(enc, hex(SPEC_WIRE));
    let mut dec = Vec::new();
    let wire = hex(SPEC_WIRE);
    cobs_decode(&wire[..wire.len() - 1], &mut dec).expect("cobs");
    assert_eq!(dec, hex(SPEC_DECODED));
    assert_eq!(quat_frame(0x0102, 7).len(), 26);
}

#[test]
fn spec_vector_decodes_to_the_sample() {
    let (out, st) = decode(&hex(SPEC_WIRE));
    let [Message::Sample(s)] = out.as_slice() else {
        panic!("{out:?}")
    };
    assert_eq!(s.sensor_id, 1);
    assert_eq!(s.seq.map(|q| (q.value, q.modulus)), Some((7, 65536)));
    assert_eq!(s.device_time_us, Some(1_000_000));
    assert_eq!(s.quat_wxyz, Some([1.0, 0.0, 0.0, 0.0]));
    assert_eq!((s.accel_mps2, s.gyro_radps, s.mag_ut), (None, None, None));
    assert_eq!(st.frames, 1);
    assert_eq!(st.bytes, 26);
}

#[test]
fn full_sample_is_44_bytes_and_scaled() {
    let f = RawSampleFrame {
        sensor_id: 2,
        flags: SampleFlags::MAG_STALE,
        sample_seq: 1,
        t_us: 5,
        quat: Some([0, 16384, 0, 0]),
        accel: Some([16384, 0, -16384]),
        gyro: Some([164, 0, 0]),
        mag: Some([1090, 0, -545]),
    };
    let mut w = Vec::new();
    encode_sample(9, &f, &mut w);
    assert_eq!(w.len(), 44);
    let (out, _) = decode(&w);
    let [Message::Sample(s)] = out.as_slice() else {
        panic!("{out:?}")
    };
    let a = s.accel_mps2.expect("accel");
    assert!((a[0] - 9.80665).abs() < 1e-12 && (a[2] + 9.80665).abs() < 1e-12);
    let g = s.gyro_radps.expect("gyro");
    assert!((g[0] - 10f64.to_radians()).abs() < 1e-12);
    let m = s.mag_ut.expect("mag");
    assert!((m[0] - 100.0).abs() < 1e-12 && (m[2] + 50.0).abs() < 1e-12);
    assert!(s.flags.has(SampleFlags::MAG_STALE));
}

#[test]
fn hello_scales_apply_to_later_samples() {
    let mut w = Vec::new();
    encode_hello(0, &info(), &mut w);
    let f = RawSampleFrame {
        sensor_id: 1,
        accel: Some([8192, 0, 0]),
        gyro: Some([328, 0, 0]),
        mag: Some([820, 0, 0]),
        ..Default::default()
    };
    encode_sample(1, &f, &mut w);
    let (out, st) = decode(&w);
    assert!(matches!(&out[0], Message::Hello(i) if *i == info()));
    let Message::Sample(s) = &out[1] else {
        panic!("{out:?}")
    };
    assert!((s.accel_mps2.expect("a")[0] - 9.80665).abs() < 1e-9);
    assert!(
        (s.gyro_radps.expect("g")[0] - 10f64.to_radians()).abs() < 1e-6,
        "f32 scale"
    );
    assert!((s.mag_ut.expect("m")[0] - 100.0).abs() < 1e-9);
    assert_eq!(st.frames, 2);
}

#[test]
fn mag_overflow_drops_mag_and_flags_it() {
    let f = RawSampleFrame {
        quat: Some([16384, 0, 0, 0]),
        mag: Some([10, -4096, 10]),
        ..Default::default()
    };
    let mut w = Vec::new();
    encode_sample(0, &f, &mut w);
    let (out, st) = decode(&w);
    let [Message::Sample(s)] = out.as_slice() else {
        panic!("{out:?}")
    };
    assert_eq!(s.mag_ut, None);
    assert!(s.quat_wxyz.is_some());
    assert!(s.flags.has(SampleFlags::MAG_OVERFLOW));
    assert_eq!((st.frames, st.parse_errors), (1, 0));
}

#[test]
fn every_message_type_and_every_split_gives_the_same_result() {
    let w = mixed_stream();
    let (whole, st) = decode(&w);
    assert_eq!(whole.len(), 5, "{whole:?}");
    assert!(matches!(&whole[3], Message::Log { level: 2, text } if text == "hello µT"));
    assert!(matches!(whole[4], Message::Pong { nonce: 99, t_us: 5 }));
    assert!(matches!(&whole[2], Message::Status(s) if s.uptime_ms == 1234));
    assert_eq!(
        st,
        LinkStats {
            bytes: w.len() as u64,
            frames: 5,
            ..LinkStats::default()
        }
    );
    for k in 0..=w.len() {
        let mut d = FrameDecoder::new();
        let mut out = Vec::new();
        d.feed(&w[..k], &mut out);
        d.feed(&w[k..], &mut out);
        assert_eq!(out, whole, "split at {k}");
        assert_eq!(d.stats(), st);
    }
    let mut d = FrameDecoder::new();
    let mut out = Vec::new();
    for b in &w {
        d.feed(std::slice::from_ref(b), &mut out);
    }
    assert_eq!(out, whole);
}

#[test]
fn garbage_before_a_frame_costs_one_framing_error_not_the_frame() {
    let mut w = vec![0x55, 0xAA, 0x13, 0x37];
    w.extend(hex(SPEC_WIRE));
    let (out, st) = decode(&w);
    assert_eq!(out[0], Message::Problem(Problem::Framing));
    assert_eq!(samples(&out), vec![7]);
    assert_eq!((st.framing_errors, st.frames, st.lost_frames), (1, 1, 0));
}

#[test]
fn garbage_with_zeros_between_two_frames_is_one_run() {
    let mut w = quat_frame(1, 1);
    w.extend([0x31, 0x00, 0xFE, 0x00, 0x00, 0x99, 0x42]);
    w.extend(quat_frame(2, 2));
    let (out, st) = decode(&w);
    assert_eq!(samples(&out), vec![1, 2]);
    assert_eq!((st.framing_errors, st.frames, st.lost_frames), (1, 2, 0));
}

#[test]
fn garbage_inside_a_frame_loses_that_frame_only() {
    let f = quat_frame(1, 1);
    let mut w = f[..9].to_vec();
    w.extend([0xDE, 0xAD]);
    w.extend(&f[9..]);
    w.extend(quat_frame(2, 2));
    let (out, st) = decode(&w);
    assert_eq!(samples(&out), vec![2]);
    assert_eq!(st.frames, 1);
    assert_eq!(st.framing_errors + st.crc_errors, 1);
}

#[test]
fn bad_crc_is_counted_and_the_link_gap_is_not_a_second_fault() {
    let mut w = quat_frame(1, 1);
    let mut bad = quat_frame(2, 2);
    let n = bad.len();
    bad[n - 2] ^= 0x01; // last CRC byte (non-zero stays non-zero: 0xeb-like)
    w.extend(&bad);
    w.extend(quat_frame(3, 3));
    let (out, st) = decode(&w);
    assert!(out.contains(&Message::Problem(Problem::Crc)));
    assert_eq!(samples(&out), vec![1, 3]);
    assert_eq!((st.crc_errors, st.framing_errors, st.frames), (1, 0, 2));
    assert_eq!(
        st.lost_frames, 1,
        "the corrupted frame is missing from the link"
    );
}

#[test]
fn corrupted_payload_byte_with_valid_cobs_is_a_crc_error() {
    let mut raw = hex(SPEC_DECODED);
    raw[12] = 0x41; // quaternion byte changed after the CRC was computed
    let mut w = Vec::new();
    cobs_encode(&raw, &mut w);
    w.push(0);
    let (out, st) = decode(&w);
    assert_eq!(out, vec![Message::Problem(Problem::Crc)]);
    assert_eq!((st.crc_errors, st.framing_errors), (1, 0));
}

#[test]
fn truncated_frames_are_framing_errors() {
    let f = quat_frame(1, 1);
    for cut in 1..f.len() - 1 {
        // Tail lost but delimiter kept…
        let mut w = f[..cut].to_vec();
        w.push(0);
        w.extend(quat_frame(2, 2));
        let (out, st) = decode(&w);
        assert_eq!(samples(&out), vec![2], "cut {cut}");
        assert_eq!((st.framing_errors, st.crc_errors), (1, 0), "cut {cut}");
        // …or lost with the tail: the next frame is still found.
        let mut w = f[..cut].to_vec();
        w.extend(quat_frame(2, 2));
        let (out, st) = decode(&w);
        assert_eq!(samples(&out), vec![2], "glued cut {cut}");
        assert_eq!(
            (st.framing_errors, st.crc_errors),
            (1, 0),
            "glued cut {cut}"
        );
    }
}

#[test]
fn max_decoded_length_is_255() {
    let mut w = Vec::new();
    encode_frame(msg::LOG, 0, &[b'x'; MAX_FRAME - 6], &mut w);
    let (out, st) = decode(&w);
    assert!(matches!(&out[0], Message::Log { text, .. } if text.len() == MAX_FRAME - 7));
    assert_eq!(st.frames, 1);
    // 256 decoded bytes: valid COBS and CRC, but too long.
    let mut raw = vec![1, msg::LOG, 0, 0];
    raw.extend([b'y'; 250]);
    let crc = crc16_ccitt_false(&raw);
    raw.extend(crc.to_le_bytes());
    assert_eq!(raw.len(), 256);
    let mut w = Vec::new();
    cobs_encode(&raw, &mut w);
    w.push(0);
    let (out, st) = decode(&w);
    assert_eq!(out, vec![Message::Problem(Problem::Framing)]);
    assert_eq!((st.framing_errors, st.frames), (1, 0));
}

#[test]
fn endless_chunk_is_one_framing_error_then_resync() {
    let mut w = vec![0x41; 10_000];
    w.push(0x01);
    w.extend(quat_frame(5, 5));
    let (out, st) = decode(&w);
    assert_eq!(samples(&out), vec![5]);
    assert_eq!((st.framing_errors, st.frames), (1, 1));
}

#[test]
fn short_frames_are_framing_errors() {
    let (out, st) = decode(&[0x03, 0x01, 0x10, 0x00]);
    assert_eq!(out, vec![Message::Problem(Problem::Framing)]);
    assert_eq!(st.framing_errors, 1);
}

#[test]
fn empty_frames_are_ignored() {
    let mut w = vec![0, 0, 0];
    w.extend(quat_frame(0, 0));
    w.extend([0, 0]);
    let (out, st) = decode(&w);
    assert_eq!(samples(&out), vec![0]);
    assert_eq!(
        st,
        LinkStats {
            bytes: 31,
            frames: 1,
            ..Default::default()
        }
    );
}

#[test]
fn other_protocol_versions_are_counted_and_dropped() {
    let mut raw = hex(SPEC_DECODED);
    raw[0] = 2;
    let n = raw.len();
    let crc = crc16_ccitt_false(&raw[..n - 2]);
    raw[n - 2..].copy_from_slice(&crc.to_le_bytes());
    let mut w = Vec::new();
    cobs_encode(&raw, &mut w);
    w.push(0);
    w.extend(quat_frame(0x0103, 8));
    let (out, st) = decode(&w);
    assert!(matches!(&out[0], Message::Problem(Problem::Parse(why)) if why.contains("version 2")));
    assert_eq!(samples(&out), vec![8]);
    assert_eq!((st.parse_errors, st.frames, st.lost_frames), (1, 1, 0));
}

#[test]
fn payload_length_must_match_the_fields() {
    let mut p = RawSampleFrame {
        quat: Some([16384, 0, 0, 0]),
        ..Default::default()
    }
    .payload();
    p.push(0); // one byte too many
    let mut w = Vec::new();
    encode_frame(msg::SAMPLE, 0, &p, &mut w);
    p.truncate(p.len() - 3); // too few, but CRC-valid
    encode_frame(msg::SAMPLE, 1, &p, &mut w);
    let mut reserved = RawSampleFrame::default().payload();
    reserved[1] = 0x10;
    encode_frame(msg::SAMPLE, 2, &reserved, &mut w);
    encode_frame(0x55, 3, &[], &mut w);
    encode_frame(msg::PONG, 4, &[1, 2, 3], &mut w);
    let (out, st) = decode(&w);
    assert_eq!(out.len(), 5);
    assert!(
        out.iter()
            .all(|m| matches!(m, Message::Problem(Problem::Parse(_))))
    );
    assert_eq!((st.parse_errors, st.frames, st.lost_frames), (5, 0, 0));
}

#[test]
fn link_seq_gaps_wrap_and_ignore_duplicates() {
    let mut w = Vec::new();
    for seq in [65533u16, 65534, 1, 2, 2, 1, 5] {
        w.extend(quat_frame(seq, seq));
    }
    let (_, st) = decode(&w);
    // 65534 → 1 misses 65535 and 0; 2 → 5 misses 3 and 4; the repeats cost nothing.
    assert_eq!(st.lost_frames, 4);
    assert_eq!(st.frames, 7);
}

#[test]
fn hello_with_link_seq_zero_is_a_restart_not_a_loss() {
    let mut w = quat_frame(500, 1);
    encode_hello(0, &info(), &mut w);
    w.extend(quat_frame(1, 0));
    let (_, st) = decode(&w);
    assert_eq!(st.lost_frames, 0);
    let mut w = quat_frame(65535, 1);
    encode_hello(0, &info(), &mut w);
    w.extend(quat_frame(2, 0));
    let (_, st) = decode(&w);
    assert_eq!(st.lost_frames, 1, "natural wrap keeps counting");
}

#[test]
fn text_between_lone_zeros_is_chatter() {
    let mut w = b"\0Booting armcap\r\n\0".to_vec();
    w.extend(quat_frame(0, 0));
    let (out, st) = decode(&w);
    assert_eq!(out[0], Message::Chatter("Booting armcap".into()));
    assert_eq!((st.framing_errors, st.frames), (0, 1));
}

#[test]
fn commands_are_frames_with_host_types() {
    let mut w = Vec::new();
    encode_command(7, &Command::Ping { nonce: 0x0102_0304 }, &mut w);
    let f = frame::decode_frame(&w[..w.len() - 1]).expect("frame");
    assert_eq!((f.msg_type, f.link_seq), (0x84, 7));
    assert_eq!(f.payload, vec![4, 3, 2, 1]);
    // The host's own commands echoed back are not device messages.
    let (out, st) = decode(&w);
    assert!(matches!(out[0], Message::Problem(Problem::Parse(_))));
    assert_eq!(st.parse_errors, 1);
}
