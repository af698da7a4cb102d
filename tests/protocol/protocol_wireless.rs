//! Wireless additions to the frame protocol on byte literals: BOARD_STATUS, the dongle's
//! FORWARD envelope and the host's SEND_TO, against the vectors of `docs/PROTOCOLS.md`; every
//! split, garbage before/inside, bad outer and inner CRC, link-sequence wrap, per-board
//! scales, layout rules, and what a v1 reader does with message types it does not know.

use armcap::protocol::frame::{
    BoardLink, BoardStatus, BoardTag, Command, FORWARD_HEADER_LEN, Forwarded, FrameDecoder,
    MAX_FORWARDED_FRAME, MAX_FRAME, MAX_PAYLOAD, RawSampleFrame, crc16_ccitt_false,
    encode_board_status, encode_forward, encode_frame, encode_hello, encode_log, encode_pong,
    encode_sample, encode_send_to, frame_bytes, msg,
};
use armcap::protocol::{Decoder, DeviceInfo, LinkStats, Message, Problem, SensorInfo};

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|h| u8::from_str_radix(h, 16).expect("hex"))
        .collect()
}

/// The spec's SAMPLE (sensor 1, quat only, seq 7, t 1 000 000 µs, link_seq 0x0102), decoded.
const SPEC_SAMPLE_DECODED: &str =
    "01 10 02 01 01 01 00 00 07 00 40 42 0f 00 00 40 00 00 00 00 00 00 76 eb";
/// BOARD_STATUS vector: link_seq 5, Wi-Fi UDP, 3700 mV, -58 dBm, channel 6, 2 reconnects,
/// uptime 123 456 ms, 17 dropped frames.
const BS_DECODED: &str = "01 21 05 00 01 01 74 0e c6 06 02 00 40 e2 01 00 11 00 00 00 31 87";
const BS_WIRE: &str = "04 01 21 05 08 01 01 74 0e c6 06 02 04 40 e2 01 02 11 01 01 03 31 87 00";
/// FORWARD vector: link_seq 7, board 24:6f:28:aa:bb:cc, -61 dBm, dongle time 5 000 000 µs,
/// carrying the spec's SAMPLE.
const FWD_WIRE: &str = "04 01 40 07 0d 01 0d 24 6f 28 aa bb cc c3 40 4b 4c 07 01 10 02 01 01 \
                        01 01 02 07 04 40 42 0f 01 02 40 01 01 01 01 01 05 76 eb d8 31 00";
/// SEND_TO vector: link_seq 0, for board 24:6f:28:aa:bb:cc, PING nonce 0x11223344 numbered 3.
const PING_INNER: &str = "01 84 03 00 44 33 22 11 3e 88";
const SEND_TO_WIRE: &str =
    "03 01 86 01 0c 01 08 24 6f 28 aa bb cc 01 84 03 09 44 33 22 11 3e 88 71 6f 00";

const BOARD_A: BoardTag = BoardTag([0x24, 0x6f, 0x28, 0xaa, 0xbb, 0xcc]);
const BOARD_B: BoardTag = BoardTag([0x24, 0x6f, 0x28, 0x00, 0x00, 0x02]);

fn vector_status() -> BoardStatus {
    BoardStatus {
        link: BoardLink::WifiUdp,
        battery_mv: Some(3700),
        rssi_dbm: Some(-58),
        channel: Some(6),
        reconnects: 2,
        uptime_ms: 123_456,
        dropped_frames: 17,
    }
}

fn decode(bytes: &[u8]) -> (Vec<Message>, LinkStats) {
    let mut d = FrameDecoder::new();
    let mut out = Vec::new();
    d.feed(bytes, &mut out);
    (out, d.stats())
}

/// A board's frame as the board made it (wire), turned back into decoded bytes.
fn decoded(wire: &[u8]) -> Vec<u8> {
    let f = armcap::protocol::frame::decode_frame(&wire[..wire.len() - 1]).expect("frame");
    frame_bytes(f.msg_type, f.link_seq, &f.payload)
}

fn board_hello(accel_lsb_per_g: f32) -> Vec<u8> {
    let info = DeviceInfo {
        firmware: "armcap-esp32-0.1.0".into(),
        sensors: vec![SensorInfo {
            id: 2,
            imu: 1,
            mag: 1,
            rate_hz: 100,
            accel_lsb_per_g,
            gyro_lsb_per_dps: 16.4,
            mag_lsb_per_gauss: 1090.0,
            lpf_cutoff_hz: 0.0,
            slot: None,
        }],
    };
    let mut w = Vec::new();
    encode_hello(0, &info, &mut w);
    decoded(&w)
}

fn board_sample(link_seq: u16, sample_seq: u16) -> Vec<u8> {
    let f = RawSampleFrame {
        sensor_id: 2,
        sample_seq,
        t_us: 10_000 * u32::from(sample_seq),
        quat: Some([16384, 0, 0, 0]),
        accel: Some([8192, 0, 0]),
        ..Default::default()
    };
    let mut w = Vec::new();
    encode_sample(link_seq, &f, &mut w);
    decoded(&w)
}

fn forward(seq: u16, board: BoardTag, rx_us: u32, inner: &[u8]) -> Vec<u8> {
    let mut w = Vec::new();
    encode_forward(seq, board, Some(-50), rx_us, inner, &mut w);
    w
}

fn forwarded(out: &[Message]) -> Vec<&Forwarded> {
    out.iter()
        .filter_map(|m| match m {
            Message::Forwarded(f) => Some(f),
            _ => None,
        })
        .collect()
}

/// A dongle's stream: its own HELLO and status, two boards' frames, its PONG.
fn dongle_stream() -> Vec<u8> {
    let mut w = vec![0];
    encode_hello(
        0,
        &DeviceInfo {
            firmware: "armcap-dongle-0.1.0".into(),
            sensors: vec![],
        },
        &mut w,
    );
    encode_board_status(1, &vector_status(), &mut w);
    w.extend(forward(2, BOARD_A, 100, &board_hello(8192.0)));
    w.extend(forward(3, BOARD_A, 200, &board_sample(1, 10)));
    w.extend(forward(4, BOARD_B, 300, &board_sample(7, 10)));
    let mut log = Vec::new();
    encode_log(2, 2, "espnow: dongle answering again", &mut log);
    w.extend(forward(5, BOARD_A, 400, &decoded(&log)));
    encode_pong(6, 99, 1234, &mut w);
    w
}

#[test]
fn board_status_vector_decoded_and_wire_bytes() {
    let mut w = Vec::new();
    encode_board_status(5, &vector_status(), &mut w);
    assert_eq!(w, hex(BS_WIRE));
    assert_eq!(decoded(&w), hex(BS_DECODED));
    let (out, st) = decode(&w);
    assert_eq!(out, vec![Message::BoardStatus(vector_status())]);
    assert_eq!((st.frames, st.parse_errors), (1, 0));
}

#[test]
fn unknown_battery_rssi_and_channel_decode_as_none() {
    let s = BoardStatus {
        link: BoardLink::Dongle,
        battery_mv: None,
        rssi_dbm: None,
        channel: None,
        ..vector_status()
    };
    let mut w = Vec::new();
    encode_board_status(0, &s, &mut w);
    let raw = decoded(&w);
    assert_eq!(
        &raw[6..10],
        &[0xFF, 0xFF, 0x7F, 0x00],
        "battery, rssi, channel"
    );
    assert_eq!(decode(&w).0, vec![Message::BoardStatus(s)]);
}

#[test]
fn forward_vector_decodes_to_the_boards_sample() {
    let inner = hex(SPEC_SAMPLE_DECODED);
    let mut w = Vec::new();
    encode_forward(7, BOARD_A, Some(-61), 5_000_000, &inner, &mut w);
    assert_eq!(w, hex(FWD_WIRE));
    let (out, st) = decode(&w);
    let [Message::Forwarded(f)] = out.as_slice() else {
        panic!("{out:?}")
    };
    assert_eq!(f.board, BOARD_A);
    assert_eq!(f.board.to_string(), "24:6f:28:aa:bb:cc");
    assert_eq!(
        (f.rssi_dbm, f.dongle_time_us, f.link_seq),
        (Some(-61), 5_000_000, 0x0102)
    );
    let Message::Sample(s) = f.message.as_ref() else {
        panic!("{f:?}")
    };
    assert_eq!(s.sensor_id, 1);
    assert_eq!(s.seq.map(|q| q.value), Some(7));
    assert_eq!(s.device_time_us, Some(1_000_000));
    assert_eq!(s.quat_wxyz, Some([1.0, 0.0, 0.0, 0.0]));
    assert_eq!(
        (st.frames, st.bytes, st.lost_frames),
        (1, w.len() as u64, 0)
    );
}

#[test]
fn send_to_vector_wraps_one_board_command() {
    let mut w = Vec::new();
    encode_send_to(0, BOARD_A, 3, &Command::Ping { nonce: 0x1122_3344 }, &mut w);
    assert_eq!(w, hex(SEND_TO_WIRE));
    assert_eq!(
        frame_bytes(msg::PING, 3, &0x1122_3344u32.to_le_bytes()),
        hex(PING_INNER)
    );
    assert_eq!(crc16_ccitt_false(b"123456789"), 0x29B1);
    // Host → device: the device → host decoder counts and drops it, as any command.
    let (out, st) = decode(&w);
    assert!(matches!(&out[..], [Message::Problem(Problem::Parse(_))]));
    assert_eq!((st.parse_errors, st.frames), (1, 0));
}

#[test]
fn every_split_gives_the_same_messages_and_counters() {
    let w = dongle_stream();
    let (whole, st) = decode(&w);
    assert_eq!(whole.len(), 7, "{whole:?}");
    assert_eq!(
        st,
        LinkStats {
            bytes: w.len() as u64,
            frames: 7,
            ..LinkStats::default()
        }
    );
    assert!(matches!(&whole[0], Message::Hello(h) if h.sensors.is_empty()));
    assert!(matches!(
        &whole[6],
        Message::Pong {
            nonce: 99,
            t_us: 1234
        }
    ));
    for k in 0..=w.len() {
        let mut d = FrameDecoder::new();
        let mut out = Vec::new();
        d.feed(&w[..k], &mut out);
        d.feed(&w[k..], &mut out);
        assert_eq!(out, whole, "split at {k}");
        assert_eq!(d.stats(), st, "split at {k}");
    }
    let mut d = FrameDecoder::new();
    let mut out = Vec::new();
    for b in &w {
        d.feed(std::slice::from_ref(b), &mut out);
    }
    assert_eq!(out, whole);
}

#[test]
fn each_board_keeps_its_own_hello_scales() {
    let mut d = FrameDecoder::new();
    let mut out = Vec::new();
    d.feed(&dongle_stream(), &mut out);
    let f = forwarded(&out);
    let accel_x = |f: &Forwarded| match f.message.as_ref() {
        Message::Sample(s) => s.accel_mps2.expect("accel")[0],
        m => panic!("{m:?}"),
    };
    // Board A said 8192 LSB/g: its 8192 is 1 g. Board B sent no HELLO: defaults (16384).
    assert!((accel_x(f[1]) - 9.80665).abs() < 1e-9);
    assert!((accel_x(f[2]) - 9.80665 / 2.0).abs() < 1e-9);
    assert_eq!(d.board_scales(BOARD_A, 2).accel_lsb_per_g, 8192.0);
    assert_eq!(d.board_scales(BOARD_B, 2).accel_lsb_per_g, 16384.0);
    assert_eq!(
        d.scales(2).accel_lsb_per_g,
        16384.0,
        "the dongle's own stream untouched"
    );
    assert_eq!(
        (f[1].link_seq, f[2].link_seq),
        (1, 7),
        "each board's own link_seq"
    );
    assert!(
        matches!(f[3].message.as_ref(), Message::Log { level: 2, text } if text.starts_with("espnow"))
    );
}

#[test]
fn garbage_before_and_inside_a_forward_costs_that_frame_only() {
    let mut w = vec![0x55, 0xAA, 0x13];
    w.extend(forward(1, BOARD_A, 1, &board_sample(1, 1)));
    let cut = forward(2, BOARD_A, 2, &board_sample(2, 2));
    w.extend(&cut[..12]);
    w.extend([0xDE, 0xAD]);
    w.extend(&cut[12..]);
    w.extend(forward(3, BOARD_A, 3, &board_sample(3, 3)));
    let (out, st) = decode(&w);
    let seqs: Vec<u16> = forwarded(&out).iter().map(|f| f.link_seq).collect();
    assert_eq!(seqs, vec![1, 3]);
    assert_eq!(st.frames, 2);
    assert_eq!(st.framing_errors + st.crc_errors, 2, "{st:?}");
    assert_eq!(
        st.lost_frames, 1,
        "the damaged FORWARD is missing from the dongle's link"
    );
}

#[test]
fn bad_outer_crc_is_a_crc_error_and_bad_inner_crc_a_parse_error() {
    let mut w = forward(1, BOARD_A, 1, &board_sample(1, 1));
    let mut bad = forward(2, BOARD_A, 2, &board_sample(2, 2));
    let n = bad.len();
    bad[n - 2] ^= 0x01;
    w.extend(&bad);
    // Inner CRC broken, outer CRC made valid again: the dongle would never send this.
    let mut inner = board_sample(3, 3);
    let last = inner.len() - 1;
    inner[last] ^= 0x01;
    w.extend(forward(3, BOARD_A, 3, &inner));
    w.extend(forward(4, BOARD_A, 4, &board_sample(4, 4)));
    let (out, st) = decode(&w);
    assert_eq!(forwarded(&out).len(), 2);
    assert_eq!(
        (st.crc_errors, st.parse_errors, st.frames),
        (1, 1, 2),
        "{st:?}"
    );
    assert_eq!(
        st.lost_frames, 1,
        "only the outer-CRC frame is missing from the link"
    );
    let why = out.iter().find_map(|m| match m {
        Message::Problem(Problem::Parse(w)) => Some(w.clone()),
        _ => None,
    });
    assert_eq!(
        why.as_deref(),
        Some("FORWARD from 24:6f:28:aa:bb:cc: inner CRC mismatch")
    );
}

#[test]
fn outer_and_inner_link_sequences_wrap() {
    let mut w = Vec::new();
    for (outer, inner) in [(65534u16, 65534u16), (65535, 65535), (0, 0), (2, 1)] {
        w.extend(forward(outer, BOARD_A, 0, &board_sample(inner, inner)));
    }
    let (out, st) = decode(&w);
    let inner: Vec<u16> = forwarded(&out).iter().map(|f| f.link_seq).collect();
    assert_eq!(
        inner,
        vec![65534, 65535, 0, 1],
        "the board's wrap is handed out as is"
    );
    assert_eq!(
        (st.frames, st.lost_frames),
        (4, 1),
        "outer 0 → 2 misses one FORWARD"
    );
}

/// A FORWARD payload with its layout and header length set by hand, extra header bytes and
/// an inner frame.
fn forward_raw(layout: u8, header_len: u8, extra: &[u8], inner: &[u8]) -> Vec<u8> {
    let mut p = vec![layout, header_len];
    p.extend_from_slice(&BOARD_A.0);
    p.push(0xC3);
    p.extend_from_slice(&7u32.to_le_bytes());
    p.extend_from_slice(extra);
    p.extend_from_slice(inner);
    let mut w = Vec::new();
    encode_frame(msg::FORWARD, 0, &p, &mut w);
    w
}

#[test]
fn later_layouts_are_read_and_malformed_ones_counted() {
    let inner = board_sample(9, 9);
    // Layout 2 with three more header bytes: the inner frame is where the header says.
    let (out, st) = decode(&forward_raw(2, 16, &[1, 2, 3], &inner));
    assert_eq!(forwarded(&out).len(), 1, "{out:?}");
    assert_eq!(st.parse_errors, 0);
    let mut nested = vec![];
    encode_forward(0, BOARD_B, None, 0, &inner, &mut nested);
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("layout 0", forward_raw(0, 13, &[], &inner)),
        ("header too short", forward_raw(1, 12, &[], &inner)),
        ("header past the end", forward_raw(1, 200, &[], &inner)),
        ("inner too short", forward_raw(1, 13, &[], &inner[..5])),
        ("nested FORWARD", forward_raw(1, 13, &[], &decoded(&nested))),
        ("inner version 2", {
            let mut v2 = inner.clone();
            v2[0] = 2;
            let n = v2.len();
            let crc = crc16_ccitt_false(&v2[..n - 2]);
            v2[n - 2..].copy_from_slice(&crc.to_le_bytes());
            forward_raw(1, 13, &[], &v2)
        }),
    ];
    for (what, w) in cases {
        let (out, st) = decode(&w);
        assert!(
            matches!(&out[..], [Message::Problem(Problem::Parse(_))]),
            "{what}: {out:?}"
        );
        assert_eq!(
            (st.parse_errors, st.frames, st.lost_frames),
            (1, 0, 0),
            "{what}"
        );
    }
    // BOARD_STATUS: layout 0 or a wrong layout-1 length is an error; layout 2 may append.
    let mut bs = vec![
        1, 1, 0x74, 0x0e, 0xc6, 6, 2, 0, 0x40, 0xe2, 1, 0, 0x11, 0, 0, 0,
    ];
    let status_frame = |p: &[u8]| {
        let mut w = Vec::new();
        encode_frame(msg::BOARD_STATUS, 0, p, &mut w);
        decode(&w).0
    };
    assert_eq!(
        status_frame(&bs),
        vec![Message::BoardStatus(vector_status())]
    );
    bs.push(0xAB);
    assert!(
        matches!(&status_frame(&bs)[..], [Message::Problem(_)]),
        "layout 1 + 1 byte"
    );
    bs[0] = 2;
    assert_eq!(
        status_frame(&bs),
        vec![Message::BoardStatus(vector_status())]
    );
    bs[0] = 0;
    assert!(
        matches!(&status_frame(&bs)[..], [Message::Problem(_)]),
        "layout 0"
    );
    assert!(
        matches!(&status_frame(&bs[..15])[..], [Message::Problem(_)]),
        "short"
    );
}

#[test]
fn the_largest_forwarded_frame_fits_one_frame() {
    let mut log = Vec::new();
    encode_log(0, 1, &"x".repeat(300), &mut log);
    let full = decoded(&log);
    assert!(
        full.len() > MAX_FORWARDED_FRAME,
        "a full-size LOG cannot be forwarded"
    );
    let mut w = Vec::new();
    encode_log(0, 1, &"y".repeat(MAX_FORWARDED_FRAME - 7), &mut w);
    let biggest = decoded(&w);
    assert_eq!(biggest.len(), MAX_FORWARDED_FRAME);
    let fwd = forward(0, BOARD_A, 0, &biggest);
    assert_eq!(
        decoded(&fwd).len(),
        MAX_FRAME,
        "the FORWARD is a full-size frame"
    );
    let (out, st) = decode(&fwd);
    assert_eq!(forwarded(&out).len(), 1);
    assert_eq!(st.frames, 1);
    assert_eq!(FORWARD_HEADER_LEN + MAX_FORWARDED_FRAME, MAX_PAYLOAD);
}

/// The design rests on what a v1 reader does with a message type it does not know: it counts
/// a parse error and drops the frame, but still tracks its `link_seq` (no false loss). A v1
/// armcap reads 0x21 and 0x40 this way; this is the same path for a type nobody defined yet.
#[test]
fn unknown_message_types_are_counted_and_dropped_without_false_loss() {
    let f = RawSampleFrame {
        sensor_id: 1,
        sample_seq: 8,
        quat: Some([16384, 0, 0, 0]),
        ..Default::default()
    };
    let mut w = Vec::new();
    encode_sample(1, &f, &mut w);
    encode_frame(0x41, 2, &[1, 2, 3, 4], &mut w);
    encode_sample(3, &f, &mut w);
    let (out, st) = decode(&w);
    assert!(matches!(&out[1], Message::Problem(Problem::Parse(why)) if why.contains("0x41")));
    assert_eq!(
        (st.frames, st.parse_errors, st.lost_frames),
        (2, 1, 0),
        "{st:?}"
    );
}
