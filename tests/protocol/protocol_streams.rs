//! Whole-stream properties of every decoder (and `auto`): arbitrary bytes never panic and keep
//! the counters consistent; valid streams with garbage between units decode every intact unit
//! exactly once at any chunking; streams with N injected faults of each kind count exactly N.
//!
//! Garbage constraints (a format without a sync/delimiter cannot do better):
//! - frame: any bytes; for exact counts, a non-empty burst without 0x00.
//! - teapot: no `$` (0x24) in the garbage; for exact counts, at least one non-text byte.
//! - text: no CR/LF in the garbage and it ends with an ASCII control byte (so it glues onto the
//!   next line and is recognisably not text).

use armcap::protocol::frame::{self, RawSampleFrame, Scales, cobs_encode, crc16_ccitt_false};
use armcap::protocol::teapot::encode_packet;
use armcap::protocol::{Decoder, LinkStats, Message, Problem, Protocol, Sample, Seq, decoder_for};
use proptest::prelude::*;

const ALL: [Protocol; 4] = [
    Protocol::Frame,
    Protocol::Teapot,
    Protocol::Text,
    Protocol::Auto,
];

fn feed_chunked(d: &mut dyn Decoder, bytes: &[u8], sizes: &[usize]) -> Vec<Message> {
    let mut out = Vec::new();
    let mut rest = bytes;
    let mut k = 0;
    while !rest.is_empty() {
        let n = sizes
            .get(k % sizes.len().max(1))
            .copied()
            .unwrap_or(rest.len());
        let n = n.clamp(1, rest.len());
        d.feed(&rest[..n], &mut out);
        rest = &rest[n..];
        k += 1;
    }
    out
}

fn samples(out: &[Message]) -> Vec<Sample> {
    out.iter()
        .filter_map(|m| match m {
            Message::Sample(s) => Some(s.clone()),
            _ => None,
        })
        .collect()
}

fn check_invariants(out: &[Message], st: LinkStats, len: usize) {
    assert_eq!(st.bytes, len as u64);
    let good = out.iter().filter(|m| m.is_good()).count() as u64;
    assert_eq!(
        st.frames, good,
        "frames counts exactly the decoded messages"
    );
    let problems = out
        .iter()
        .filter(|m| matches!(m, Message::Problem(_)))
        .count() as u64;
    assert_eq!(
        st.crc_errors + st.framing_errors + st.parse_errors,
        problems
    );
}

// ---------------------------------------------------------------------------------------------
// Stream builders

fn raw_frame() -> impl Strategy<Value = RawSampleFrame> {
    (
        0u8..3,
        1u8..16,
        any::<u8>(),
        any::<u16>(),
        any::<u32>(),
        any::<[i16; 13]>(),
    )
        .prop_map(
            |(sensor_id, fields, flags, sample_seq, t_us, v)| RawSampleFrame {
                sensor_id,
                flags: flags & 0x0F,
                sample_seq,
                t_us,
                quat: (fields & 1 != 0).then_some([v[0], v[1], v[2], v[3]]),
                accel: (fields & 2 != 0).then_some([v[4], v[5], v[6]]),
                gyro: (fields & 4 != 0).then_some([v[7], v[8], v[9]]),
                mag: (fields & 8 != 0).then_some([v[10], v[11], v[12]]),
            },
        )
}

/// Frame stream: `(unit bytes, expected sample)` with consecutive link sequence from `seq0`.
fn frame_units(frames: &[RawSampleFrame], seq0: u16) -> Vec<(Vec<u8>, Sample)> {
    frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let mut w = Vec::new();
            frame::encode_sample(seq0.wrapping_add(i as u16), f, &mut w);
            (w, frame::to_sample(f, Scales::DEFAULT))
        })
        .collect()
}

/// Teapot packets; a plain identity packet ends the list (a `$ 0x02` inside the last random
/// payload would otherwise wait for look-ahead that never comes).
fn teapot_units(quats: &[[i16; 4]], c0: u8) -> Vec<(Vec<u8>, Sample)> {
    quats
        .iter()
        .chain(std::iter::once(&[16384, 0, 0, 0]))
        .enumerate()
        .map(|(i, q)| {
            let c = c0.wrapping_add(i as u8);
            let mut w = Vec::new();
            encode_packet(*q, 0, c, &mut w);
            let s = Sample {
                seq: Some(Seq {
                    value: u32::from(c),
                    modulus: 256,
                }),
                quat_wxyz: Some(q.map(|x| f64::from(x) / 16384.0)),
                ..Sample::default()
            };
            (w, s)
        })
        .collect()
}

/// Text lines of three shapes with values `v / 100`.
fn text_unit(kind: u8, id: u8, v: &[i16; 9]) -> (Vec<u8>, Sample) {
    let f: Vec<f64> = v.iter().map(|&x| f64::from(x) / 100.0).collect();
    let mut s = Sample {
        sensor_id: id,
        ..Sample::default()
    };
    let line = match kind % 3 {
        0 => {
            s.quat_wxyz = Some([f[0], f[1], f[2], f[3]]);
            format!("{id},{},{},{},{}\r\n", f[0], f[1], f[2], f[3])
        }
        1 => {
            s.quat_wxyz = Some([f[0], f[1], f[2], f[3]]);
            format!(
                "quat{id}\t{:.2}\t{:.2}\t{:.2}\t{:.2}\n",
                f[0], f[1], f[2], f[3]
            )
        }
        _ => {
            s.gyro_radps = Some([f[0], f[1], f[2]]);
            s.accel_mps2 = Some([f[3], f[4], f[5]]);
            s.mag_ut = Some([f[6], f[7], f[8]]);
            let body: Vec<String> = f.iter().map(f64::to_string).collect();
            format!("{id},{}\n", body.join(","))
        }
    };
    (line.into_bytes(), s)
}

fn text_units(spec: &[(u8, u8, [i16; 9])]) -> Vec<(Vec<u8>, Sample)> {
    spec.iter()
        .map(|(k, id, v)| text_unit(*k, *id, v))
        .collect()
}

/// Interleave `garbage[i]` before unit `i`; returns the stream and the expected samples.
fn interleave(units: &[(Vec<u8>, Sample)], garbage: &[Vec<u8>]) -> (Vec<u8>, Vec<Sample>) {
    let mut w = Vec::new();
    for (i, (bytes, _)) in units.iter().enumerate() {
        if let Some(g) = garbage.get(i) {
            w.extend(g);
        }
        w.extend(bytes);
    }
    (w, units.iter().map(|(_, s)| s.clone()).collect())
}

fn decode(p: Protocol, w: &[u8], sizes: &[usize]) -> (Vec<Message>, LinkStats) {
    let mut d = decoder_for(p);
    let out = feed_chunked(d.as_mut(), w, sizes);
    (out, d.stats())
}

/// Garbage bursts that [`interleave`] actually inserts (one per unit at most) and are non-empty.
fn non_empty_bursts(garbage: &[Vec<u8>], units: usize) -> u64 {
    garbage.iter().take(units).filter(|g| !g.is_empty()).count() as u64
}

/// Bytes that can never be part of a text line.
const BINARY: [u8; 6] = [0x00, 0x01, 0x1B, 0x7F, 0x80, 0xFF];
/// ASCII control bytes (not tab, CR, LF).
const CONTROL: [u8; 4] = [0x00, 0x01, 0x1B, 0x7F];

fn teapot_garbage(exact: bool) -> impl Strategy<Value = Vec<u8>> {
    let body = prop::collection::vec(any::<u8>().prop_filter("no $", |b| *b != b'$'), 0..30);
    (body, 0usize..BINARY.len(), any::<bool>()).prop_map(move |(mut g, k, empty)| {
        if exact {
            g.push(BINARY[k]);
        } else if empty {
            g.clear();
        }
        g
    })
}

fn text_garbage() -> impl Strategy<Value = Vec<u8>> {
    let no_eol = any::<u8>().prop_filter("no EOL", |b| *b != b'\r' && *b != b'\n');
    (
        prop::collection::vec(no_eol, 0..30),
        0usize..CONTROL.len(),
        any::<bool>(),
    )
        .prop_map(|(mut g, k, empty)| {
            if empty {
                g.clear();
            } else {
                g.push(CONTROL[k]);
            }
            g
        })
}

fn text_spec() -> impl Strategy<Value = Vec<(u8, u8, [i16; 9])>> {
    prop::collection::vec((0u8..3, 0u8..3, any::<[i16; 9]>()), 1..25)
}

fn chunk_sizes() -> impl Strategy<Value = Vec<usize>> {
    prop::collection::vec(1usize..80, 1..8)
}

// ---------------------------------------------------------------------------------------------
// Properties

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn arbitrary_bytes_never_panic_and_counters_add_up(
        bytes in prop::collection::vec(any::<u8>(), 0..3000),
        sizes in chunk_sizes(),
    ) {
        for p in ALL {
            let (out, st) = decode(p, &bytes, &sizes);
            check_invariants(&out, st, bytes.len());
        }
    }

    #[test]
    fn output_does_not_depend_on_read_sizes(
        bytes in prop::collection::vec(any::<u8>(), 0..2000),
        sizes in chunk_sizes(),
    ) {
        let mut tp = Vec::new();
        encode_packet([16384, 0x2402, 0x0D0A, 0], 0, 7, &mut tp);
        let mut fr = Vec::new();
        frame::encode_sample(3, &RawSampleFrame { quat: Some([1, 2, 3, 4]), ..Default::default() }, &mut fr);
        // Random bytes with valid units sprinkled in, so every state is visited.
        let mut w = Vec::new();
        for (i, piece) in bytes.chunks(97).enumerate() {
            w.extend(piece);
            w.extend(match i % 3 {
                0 => &tp[..],
                1 => &fr[..],
                _ => b"0,1,0,0,0\r\n",
            });
        }
        for p in [Protocol::Frame, Protocol::Teapot, Protocol::Text] {
            let (whole, st) = decode(p, &w, &[w.len().max(1)]);
            let (split, st2) = decode(p, &w, &sizes);
            prop_assert_eq!(split, whole);
            prop_assert_eq!(st2, st);
        }
    }

    #[test]
    fn near_valid_bytes_never_panic(
        frames in prop::collection::vec(raw_frame(), 1..20),
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..20),
        sizes in chunk_sizes(),
    ) {
        let (mut w, _) = interleave(&frame_units(&frames, 0), &[]);
        let mut tp = Vec::new();
        encode_packet([1, 2, 3, 4], 0, 0, &mut tp);
        w.extend(tp.repeat(3));
        w.extend(b"quat\t1\t0\t0\t0\n0,1,0,0,0\n");
        for (i, b) in flips {
            let k = i.index(w.len());
            w[k] = b;
        }
        for p in ALL {
            let (out, st) = decode(p, &w, &sizes);
            check_invariants(&out, st, w.len());
        }
    }

    #[test]
    fn frame_garbage_between_frames_every_frame_exactly_once(
        frames in prop::collection::vec(raw_frame(), 1..25),
        seq0 in any::<u16>(),
        garbage in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..40), 0..25),
        sizes in chunk_sizes(),
    ) {
        let (w, want) = interleave(&frame_units(&frames, seq0), &garbage);
        for p in [Protocol::Frame, Protocol::Auto] {
            let (out, st) = decode(p, &w, &sizes);
            prop_assert_eq!(samples(&out), want.clone());
            // (A garbage piece between two zeros may COBS-decode and fail its CRC: crc_errors
            // is not asserted here.)
            prop_assert_eq!((st.frames, st.lost_frames), (want.len() as u64, 0));
        }
    }

    #[test]
    fn frame_exact_framing_errors_for_zero_free_bursts(
        frames in prop::collection::vec(raw_frame(), 1..25),
        garbage in prop::collection::vec(prop::collection::vec(1u8..=255, 0..40), 0..25),
        sizes in chunk_sizes(),
    ) {
        let (w, want) = interleave(&frame_units(&frames, 0xFFF0), &garbage);
        let (out, st) = decode(Protocol::Frame, &w, &sizes);
        prop_assert_eq!(samples(&out).len(), want.len());
        prop_assert_eq!(st.framing_errors, non_empty_bursts(&garbage, want.len()));
    }

    #[test]
    fn teapot_garbage_between_packets_every_packet_exactly_once(
        quats in prop::collection::vec(any::<[i16; 4]>(), 1..40),
        c0 in any::<u8>(),
        garbage in prop::collection::vec(teapot_garbage(false), 0..40),
        exact in prop::collection::vec(teapot_garbage(true), 0..40),
        sizes in chunk_sizes(),
    ) {
        let units = teapot_units(&quats, c0);
        for (g, exact_count) in [(&garbage, false), (&exact, true)] {
            let (w, want) = interleave(&units, g);
            let (out, st) = decode(Protocol::Teapot, &w, &sizes);
            prop_assert_eq!(samples(&out), want.clone());
            prop_assert_eq!((st.frames, st.lost_frames), (want.len() as u64, 0));
            if exact_count {
                prop_assert_eq!(st.framing_errors, non_empty_bursts(g, want.len()));
            }
        }
        let (w, want) = interleave(&units, &exact);
        let (out, _) = decode(Protocol::Auto, &w, &sizes);
        if want.len() >= 3 {
            prop_assert_eq!(samples(&out), want); // auto needs 3 packets to lock on teapot
        }
    }

    #[test]
    fn text_garbage_glued_before_lines_every_line_exactly_once(
        spec in text_spec(),
        garbage in prop::collection::vec(text_garbage(), 0..25),
        sizes in chunk_sizes(),
    ) {
        let (w, want) = interleave(&text_units(&spec), &garbage);
        let (out, st) = decode(Protocol::Text, &w, &sizes);
        prop_assert_eq!(samples(&out), want.clone());
        prop_assert_eq!(st.frames, want.len() as u64);
        prop_assert_eq!(st.framing_errors, non_empty_bursts(&garbage, want.len()));
        prop_assert_eq!(st.parse_errors, 0);
    }

    #[test]
    fn auto_matches_the_forced_decoder(
        frames in prop::collection::vec(raw_frame(), 4..20),
        quats in prop::collection::vec(any::<[i16; 4]>(), 4..30),
        spec in prop::collection::vec((0u8..3, 0u8..3, any::<[i16; 9]>()), 4..20),
        sizes in chunk_sizes(),
    ) {
        let streams = [
            (Protocol::Frame, interleave(&frame_units(&frames, 9), &[]).0),
            (Protocol::Teapot, interleave(&teapot_units(&quats, 0), &[]).0),
            (Protocol::Text, interleave(&text_units(&spec), &[]).0),
        ];
        for (p, w) in streams {
            let (direct, dst) = decode(p, &w, &sizes);
            let (auto, ast) = decode(Protocol::Auto, &w, &sizes);
            prop_assert!(auto.contains(&Message::Locked(p)), "{:?} not locked", p);
            prop_assert_eq!(samples(&auto), samples(&direct));
            prop_assert_eq!(ast, dst);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Exact counters with N faults of each kind (deterministic streams)

/// xorshift64*: a tiny deterministic generator for fault placement.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn bytes(&mut self, n: usize, ok: impl Fn(u8) -> bool) -> Vec<u8> {
        let mut v = Vec::with_capacity(n);
        while v.len() < n {
            let b = self.next() as u8;
            if ok(b) {
                v.push(b);
            }
        }
        v
    }
}

/// Fault kinds, one per unit index.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Fault {
    None,
    Garbage,
    Drop,
    Crc,
    Truncate,
    BadLength,
    Version,
}

const KINDS: [Fault; 6] = [
    Fault::Garbage,
    Fault::Drop,
    Fault::Crc,
    Fault::Truncate,
    Fault::BadLength,
    Fault::Version,
];

/// `n` faults of each of `kinds` on distinct units at least 2 apart, among `units` units.
fn plan(rng: &mut Rng, units: usize, n: usize, kinds: &[Fault]) -> Vec<Fault> {
    let mut plan = vec![Fault::None; units];
    for &k in kinds {
        let mut placed = 0;
        while placed < n {
            let i = 1 + rng.below(units as u64 - 2) as usize;
            if plan[i - 1..=i + 1].iter().all(|f| *f == Fault::None) {
                plan[i] = k;
                placed += 1;
            }
        }
    }
    plan
}

fn cobs_frame(raw: &[u8]) -> Vec<u8> {
    let mut w = Vec::new();
    cobs_encode(raw, &mut w);
    w.push(0);
    w
}

fn with_crc(mut raw: Vec<u8>) -> Vec<u8> {
    let crc = crc16_ccitt_false(&raw);
    raw.extend(crc.to_le_bytes());
    raw
}

fn frame_fault_stream(rng: &mut Rng, plan: &[Fault]) -> Vec<u8> {
    let mut w = vec![0];
    for (i, fault) in plan.iter().enumerate() {
        let seq = (0xFF00u16).wrapping_add(i as u16); // wraps mid-stream
        let f = RawSampleFrame {
            sensor_id: (i % 3) as u8,
            sample_seq: (i / 3) as u16,
            t_us: 10_000 * i as u32,
            quat: Some([16384, i as i16, -(i as i16), 7]),
            gyro: (i % 2 == 0).then_some([1, 2, 3]),
            ..Default::default()
        };
        let mut raw = vec![1, frame::msg::SAMPLE];
        raw.extend(seq.to_le_bytes());
        raw.extend(f.payload());
        let good = cobs_frame(&with_crc(raw.clone()));
        match fault {
            Fault::None => w.extend(&good),
            Fault::Garbage => {
                let n = 1 + rng.below(60) as usize;
                w.extend(rng.bytes(n, |b| b != 0));
                w.extend(&good);
            }
            Fault::Drop => {}
            Fault::Crc => {
                // One bit flipped after the fields byte (flags, seq, time, values or CRC).
                let mut bad = with_crc(raw);
                let k = 6 + rng.below(bad.len() as u64 - 6) as usize;
                bad[k] ^= 1 << rng.below(8);
                w.extend(cobs_frame(&bad));
            }
            Fault::Truncate => {
                let cut = 1 + rng.below(good.len() as u64 - 2) as usize;
                w.extend(&good[..cut]);
                if rng.below(2) == 0 {
                    w.push(0);
                }
            }
            Fault::BadLength => {
                raw.push(0xAA);
                w.extend(cobs_frame(&with_crc(raw)));
            }
            Fault::Version => {
                raw[0] = 2;
                w.extend(cobs_frame(&with_crc(raw)));
            }
        }
    }
    w
}

fn count(plan: &[Fault], k: Fault) -> u64 {
    plan.iter().filter(|f| **f == k).count() as u64
}

#[test]
fn frame_counters_equal_injected_faults() {
    const N: usize = 7;
    for seed in 1..=6u64 {
        let mut rng = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let plan = plan(&mut rng, 600, N, &KINDS);
        let w = frame_fault_stream(&mut rng, &plan);
        for p in [Protocol::Frame, Protocol::Auto] {
            let (out, st) = decode(p, &w, &[17, 300, 1, 64]);
            let n = N as u64;
            let lost = count(&plan, Fault::Drop)
                + count(&plan, Fault::Crc)
                + count(&plan, Fault::Truncate)
                + count(&plan, Fault::Version);
            let want = LinkStats {
                bytes: w.len() as u64,
                frames: 600 - 5 * n, // garbage costs no frame
                crc_errors: n,
                framing_errors: 2 * n,
                parse_errors: 2 * n,
                lost_frames: lost,
                undecodable_bytes: 0,
            };
            assert_eq!(st, want, "seed {seed} via {p}");
            assert_eq!(samples(&out).len() as u64, want.frames);
        }
    }
}

fn teapot_fault_stream(rng: &mut Rng, plan: &[Fault]) -> Vec<u8> {
    let mut w =
        b"Initializing I2C devices...\r\nDMP ready! Waiting for first interrupt...\r\n".to_vec();
    for (i, fault) in plan.iter().enumerate() {
        let q = [16384 - i as i16, 0x240D, 0x0A00, i as i16];
        let mut p = Vec::new();
        encode_packet(q, 0, i as u8, &mut p);
        match fault {
            Fault::Garbage => {
                let n = rng.below(40) as usize;
                w.extend(rng.bytes(n, |b| b != b'$'));
                w.push(0xFF);
                w.extend(&p);
            }
            Fault::Drop => {}
            Fault::Truncate => {
                let cut = 1 + rng.below(12) as usize;
                w.extend(&p[..cut]);
            }
            Fault::Crc => {
                // A broken sync byte: the packet is skipped as garbage.
                let k = [1usize, 12, 13][rng.below(3) as usize];
                p[k] ^= 0x20;
                w.extend(&p);
            }
            _ => w.extend(&p),
        }
    }
    w
}

#[test]
fn teapot_counters_equal_injected_faults() {
    const N: usize = 9;
    let kinds = [Fault::Garbage, Fault::Drop, Fault::Truncate, Fault::Crc];
    for seed in 1..=6u64 {
        let mut rng = Rng(seed.wrapping_mul(0xD1B5_4A32_D192_ED03));
        let plan = plan(&mut rng, 1000, N, &kinds);
        let w = teapot_fault_stream(&mut rng, &plan);
        for p in [Protocol::Teapot, Protocol::Auto] {
            let (out, st) = decode(p, &w, &[5, 100, 14, 13]);
            let n = N as u64;
            let want = LinkStats {
                bytes: w.len() as u64,
                frames: 1000 - 3 * n,
                crc_errors: 0,
                framing_errors: 3 * n, // garbage, truncated, broken sync
                parse_errors: 0,
                lost_frames: 3 * n, // dropped, truncated, broken sync
                undecodable_bytes: 0,
            };
            assert_eq!(st, want, "seed {seed} via {p}");
            // Garbage may hold text-looking pieces between LFs; the banner comes first.
            let chatter: Vec<&Message> = out
                .iter()
                .filter(|m| matches!(m, Message::Chatter(_)))
                .collect();
            assert_eq!(
                chatter.first(),
                Some(&&Message::Chatter("Initializing I2C devices...".into())),
                "via {p}"
            );
        }
    }
}

fn text_fault_stream(rng: &mut Rng, plan: &[Fault]) -> Vec<u8> {
    let mut w = b"Initializing I2C devices...\r\n>......>......\r\n".to_vec();
    for (i, fault) in plan.iter().enumerate() {
        let line = format!("{},{},0.5,-0.25,{}\r\n", i % 3, 1.0 - i as f64 / 1000.0, i);
        match fault {
            Fault::Garbage => {
                let n = rng.below(40) as usize;
                w.extend(rng.bytes(n, |b| b != b'\r' && b != b'\n'));
                w.push(0x1B);
                w.extend(line.as_bytes());
            }
            Fault::Truncate => {
                w.extend(vec![b'9'; 300]);
                w.extend(b"\r\n");
            }
            Fault::BadLength => w.extend(b"1,0.5,0.5\r\n"),
            Fault::Version => w.extend(b"2,nan,0,0,0\r\n"),
            Fault::Drop => w.extend(b"-1592.00,\t-1186.00,\t1304.00,\t44.00,\t-17.00,\t13.00\r\n"),
            _ => w.extend(line.as_bytes()),
        }
    }
    w
}

#[test]
fn text_counters_equal_injected_faults() {
    const N: usize = 8;
    // Garbage glued on a line, over-long line, short line, NaN line, offsets chatter line.
    let kinds = [
        Fault::Garbage,
        Fault::Truncate,
        Fault::BadLength,
        Fault::Version,
        Fault::Drop,
    ];
    for seed in 1..=6u64 {
        let mut rng = Rng(seed.wrapping_mul(0xA076_1D64_78BD_642F));
        let plan = plan(&mut rng, 500, N, &kinds);
        let w = text_fault_stream(&mut rng, &plan);
        for p in [Protocol::Text, Protocol::Auto] {
            let (out, st) = decode(p, &w, &[3, 256, 77]);
            let n = N as u64;
            let want = LinkStats {
                bytes: w.len() as u64,
                frames: 500 - 3 * n, // garbage-glued lines survive; NaN lines are delivered
                crc_errors: 0,
                framing_errors: 2 * n,
                parse_errors: n,
                lost_frames: 0,
                undecodable_bytes: 0,
            };
            assert_eq!(st, want, "seed {seed} via {p}");
            let nan = samples(&out)
                .iter()
                .filter(|s| {
                    s.quat_wxyz
                        .is_some_and(|q| q.iter().any(|x| !x.is_finite()))
                })
                .count();
            assert_eq!(nan as u64, n);
            let chatter = out
                .iter()
                .filter(|m| matches!(m, Message::Chatter(_)))
                .count() as u64;
            assert_eq!(chatter, n + 2, "via {p}");
        }
    }
}

#[test]
fn problem_messages_name_their_reason() {
    let (out, _) = decode(Protocol::Text, b"0,1,0\n", &[64]);
    assert!(matches!(&out[0], Message::Problem(Problem::Parse(why)) if why.contains("2 values")));
}
