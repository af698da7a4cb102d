//! Teapot decoder on byte literals: the spec's vector, binary bytes that look like sync or line
//! ends, every split, resync after garbage, counter wrap, the sensor-id extension and chatter.

use armcap::protocol::teapot::{TeapotDecoder, encode_packet};
use armcap::protocol::{Decoder, LinkStats, Message, Problem};

const IDENTITY_5: [u8; 14] = [
    0x24, 0x02, 0x40, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x05, 0x0D, 0x0A,
];

fn decode_with(d: &mut TeapotDecoder, bytes: &[u8]) -> Vec<Message> {
    let mut out = Vec::new();
    d.feed(bytes, &mut out);
    out
}

fn decode(bytes: &[u8]) -> (Vec<Message>, LinkStats) {
    let mut d = TeapotDecoder::new(false);
    let out = decode_with(&mut d, bytes);
    (out, d.stats())
}

fn counters(out: &[Message]) -> Vec<u32> {
    out.iter()
        .filter_map(|m| match m {
            Message::Sample(s) => s.seq.map(|q| q.value),
            _ => None,
        })
        .collect()
}

/// Packets whose payload is full of `$`, CR, LF and zeros.
fn nasty_stream(n: u8) -> Vec<u8> {
    let mut w = Vec::new();
    for c in 0..n {
        let v = i16::from_be_bytes([b'$', 0x02]);
        let q = [
            v,
            i16::from_be_bytes([0x0D, 0x0A]),
            0,
            i16::from_be_bytes([0x0A, b'$']),
        ];
        encode_packet(q, 0, c, &mut w);
    }
    // `$ 0x02` inside a payload needs look-ahead: a plain packet ends the stream.
    encode_packet([16384, 0, 0, 0], 0, n, &mut w);
    w
}

#[test]
fn spec_vector() {
    let (out, st) = decode(&IDENTITY_5);
    let [Message::Sample(s)] = out.as_slice() else {
        panic!("{out:?}")
    };
    assert_eq!(s.quat_wxyz, Some([1.0, 0.0, 0.0, 0.0]));
    assert_eq!(s.seq.map(|q| (q.value, q.modulus)), Some((5, 256)));
    assert_eq!(s.sensor_id, 0);
    assert_eq!(
        st,
        LinkStats {
            bytes: 14,
            frames: 1,
            ..Default::default()
        }
    );
}

#[test]
fn binary_payload_with_sync_and_line_ends_splits_anywhere() {
    let w = nasty_stream(6);
    let (whole, st) = decode(&w);
    assert_eq!(counters(&whole), (0..=6).collect::<Vec<_>>());
    assert_eq!((st.frames, st.framing_errors, st.lost_frames), (7, 0, 0));
    for k in 0..=w.len() {
        let mut d = TeapotDecoder::new(false);
        let mut out = decode_with(&mut d, &w[..k]);
        out.extend(decode_with(&mut d, &w[k..]));
        assert_eq!(out, whole, "split at {k}");
    }
}

#[test]
fn garbage_before_and_between_packets_resyncs_by_one_byte() {
    let mut w = vec![0x24, 0x02, 0x11, 0x00, 0xFF];
    w.extend(&IDENTITY_5);
    w.extend([0x24, 0x24, 0x02, 0x0D, 0x0A, 0x90]);
    let mut next = IDENTITY_5;
    next[11] = 6;
    w.extend(next);
    let (out, st) = decode(&w);
    assert_eq!(counters(&out), vec![5, 6]);
    assert_eq!((st.framing_errors, st.frames, st.lost_frames), (2, 2, 0));
    assert_eq!(out[0], Message::Problem(Problem::Framing));
}

#[test]
fn broken_sync_loses_one_packet_counts_one_framing_error() {
    let mut w = Vec::new();
    for c in 0..4u8 {
        let mut p = IDENTITY_5;
        p[11] = c;
        if c == 2 {
            p[12] = 0x0B;
        }
        w.extend(p);
    }
    let (out, st) = decode(&w);
    assert_eq!(counters(&out), vec![0, 1, 3]);
    assert_eq!((st.framing_errors, st.lost_frames, st.frames), (1, 1, 3));
}

#[test]
fn truncated_packet_that_lines_up_with_the_next_is_not_taken() {
    // Cut after 7 bytes, the next packet's `0D 0A` at offsets 5–6 complete a false packet.
    let q = [16384, 0x240D, 0x0A00, 3];
    let mut w = Vec::new();
    encode_packet(q, 0, 0, &mut w);
    let mut p = Vec::new();
    encode_packet(q, 0, 1, &mut p);
    w.extend(&p[..7]);
    for c in 2..5 {
        encode_packet(q, 0, c, &mut w);
    }
    let (out, st) = decode(&w);
    assert_eq!(counters(&out), vec![0, 2, 3, 4]);
    assert_eq!((st.framing_errors, st.lost_frames), (1, 1));
}

#[test]
fn truncated_packet_then_resync() {
    let mut w = IDENTITY_5[..9].to_vec();
    let mut p = IDENTITY_5;
    p[11] = 6;
    w.extend(p);
    let (out, st) = decode(&w);
    assert_eq!(counters(&out), vec![6]);
    assert_eq!((st.framing_errors, st.frames), (1, 1));
}

#[test]
fn counter_wraps_at_256() {
    let mut w = Vec::new();
    for c in [253u8, 254, 255, 0, 1, 3, 3, 4] {
        encode_packet([16384, 0, 0, 0], 0, c, &mut w);
    }
    let (out, st) = decode(&w);
    assert_eq!(counters(&out).len(), 8);
    assert_eq!(
        st.lost_frames, 1,
        "only 2 is missing; the repeated 3 is no loss"
    );
}

#[test]
fn sensor_id_extension_reads_byte_10_and_counts_per_sensor() {
    let mut w = Vec::new();
    for c in 0..3u8 {
        for id in [0u8, 1, 2] {
            if !(id == 1 && c == 1) {
                encode_packet([16384, 0, 0, 0], id, c, &mut w);
            }
        }
    }
    let mut d = TeapotDecoder::new(true);
    let out = decode_with(&mut d, &w);
    let ids: Vec<u8> = out
        .iter()
        .filter_map(|m| match m {
            Message::Sample(s) => Some(s.sensor_id),
            _ => None,
        })
        .collect();
    assert_eq!(ids, vec![0, 1, 2, 0, 2, 0, 1, 2]);
    assert_eq!(d.stats().lost_frames, 1);
    let (out, _) = decode(&w);
    assert!(
        out.iter()
            .all(|m| matches!(m, Message::Sample(s) if s.sensor_id == 0))
    );
}

#[test]
fn stock_sketch_start_up_text_is_chatter() {
    let mut w = b"Initializing I2C devices...\r\nTesting device connections...\r\n\
        MPU6050 connection successful\r\n\r\nSend any character to begin DMP programming and demo: "
        .to_vec();
    w.extend(b"\r\nInitializing DMP...\r\n>......>......\r\nDMP ready! Waiting for first interrupt...\r\n");
    w.extend(&IDENTITY_5);
    let (out, st) = decode(&w);
    let chatter: Vec<&str> = out
        .iter()
        .filter_map(|m| match m {
            Message::Chatter(t) => Some(t.as_str()),
            _ => None,
        })
        .collect();
    assert_eq!(chatter.len(), 7, "{chatter:?}");
    assert_eq!(
        chatter[3],
        "Send any character to begin DMP programming and demo:"
    );
    assert_eq!(counters(&out), vec![5]);
    assert_eq!((st.framing_errors, st.parse_errors), (0, 0));
}

#[test]
fn quaternion_is_not_normalised() {
    let mut w = Vec::new();
    encode_packet([8192, 8192, 0, 0], 0, 0, &mut w);
    let (out, _) = decode(&w);
    let [Message::Sample(s)] = out.as_slice() else {
        panic!("{out:?}")
    };
    assert_eq!(s.quat_wxyz, Some([0.5, 0.5, 0.0, 0.0]));
}
