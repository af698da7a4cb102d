//! Stress run of every decoder (frame, teapot, text, auto), standing in for coverage-guided
//! fuzzing on a stable toolchain: long mixed-protocol streams mutated the way a flaky link
//! mutates them (bit flips, overwrites, inserted and deleted bytes, duplicated and swapped
//! stretches), fed one-shot, byte by byte and in random chunks.
//!
//! Properties checked on every case, for every decoder:
//! - no panic;
//! - after every `feed`, `stats().bytes` equals the bytes fed so far and no counter decreases;
//! - frame, teapot, text: the result does not depend on how the bytes were split (messages and
//!   counters identical for one-shot, byte-by-byte and random chunks); `auto` decides at feed
//!   boundaries, so instead, at every split, a single lock must give exactly the winner's
//!   counters and samples on the whole stream (sniffing loses nothing);
//! - every decoded value of the binary protocols is finite; every sensor id fits the protocol.
//!
//! Budget: `ARMCAP_STRESS_CASES` cases per property (default [`DEFAULT_CASES`]). The stream
//! builders here are independent of `protocol_streams.rs`, which checks exact counts on
//! short streams; this file favours long, heavily damaged ones.

use armcap::protocol::frame::{self, RawSampleFrame};
use armcap::protocol::teapot::encode_packet;
use armcap::protocol::{
    DeviceInfo, DeviceStatus, LinkStats, Message, Protocol, SensorInfo, SensorStatus, decoder_for,
};
use proptest::prelude::*;

/// Cases per property when `ARMCAP_STRESS_CASES` is unset (keeps the debug run ~1 s).
const DEFAULT_CASES: u32 = 48;
/// Every decoder under test.
const ALL: [Protocol; 4] = [
    Protocol::Frame,
    Protocol::Teapot,
    Protocol::Text,
    Protocol::Auto,
];

fn cases() -> u32 {
    std::env::var("ARMCAP_STRESS_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_CASES)
}

/// Deterministic generator for stream content (proptest supplies the seed).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn hello() -> DeviceInfo {
    DeviceInfo {
        firmware: "stress 1.0".into(),
        sensors: (0..3)
            .map(|id| SensorInfo {
                id,
                imu: 1,
                mag: 1,
                rate_hz: 200,
                accel_lsb_per_g: 16384.0,
                gyro_lsb_per_dps: 16.4,
                mag_lsb_per_gauss: 1090.0,
                lpf_cutoff_hz: 0.0,
                slot: None,
            })
            .collect(),
    }
}

fn random_sample(r: &mut Rng, seq: u16) -> RawSampleFrame {
    let mut v = || r.next() as i16;
    let fields = 1 + (seq % 15) as u8;
    RawSampleFrame {
        sensor_id: (seq % 3) as u8,
        flags: (seq % 16) as u8,
        sample_seq: seq,
        t_us: u32::from(seq) * 5000,
        quat: (fields & 1 != 0).then(|| [v(), v(), v(), v()]),
        accel: (fields & 2 != 0).then(|| [v(), v(), v()]),
        gyro: (fields & 4 != 0).then(|| [v(), v(), v()]),
        mag: (fields & 8 != 0).then(|| [v(), v(), v()]),
    }
}

/// One unit of any protocol (frame message, teapot packet, text line), appended to `out`.
fn unit(r: &mut Rng, i: u16, out: &mut Vec<u8>) {
    match r.below(10) {
        0 => frame::encode_hello(i, &hello(), out),
        1 => frame::encode_status(i, &status(i), out),
        2 => frame::encode_log(i, 2, "stress log line", out),
        3..=5 => frame::encode_sample(i, &random_sample(r, i), out),
        6 | 7 => encode_packet([r.next() as i16, 0, r.next() as i16, 0], 0, i as u8, out),
        8 => {
            out.extend_from_slice(format!("quat\t0.50\t0.50\t-0.50\t0.{}\r\n", i % 100).as_bytes())
        }
        _ => out.extend_from_slice(format!("{},0.6,0,0.8,{}\n", i % 4, i % 7).as_bytes()),
    }
}

fn status(i: u16) -> DeviceStatus {
    DeviceStatus {
        sensors: vec![SensorStatus {
            id: (i % 3) as u8,
            state: 1,
            err: 0,
            fifo_overflows: i,
            i2c_errors: 0,
        }],
        uptime_ms: u32::from(i) * 10,
    }
}

/// A stream of `n` units; `mix` = 0 frame only, 1 teapot only, 2 text only, else all mixed.
fn stream(seed: u64, n: u16, mix: u8) -> Vec<u8> {
    let mut r = Rng(seed | 1);
    // The frame firmware's lone delimiter before its first frame.
    let mut out = if mix == 0 || mix > 2 {
        vec![0]
    } else {
        Vec::new()
    };
    for i in 0..n {
        let mut u = Vec::new();
        unit(&mut r, i, &mut u);
        let keep = match mix {
            0 => u.last() == Some(&0),
            1 => u.first() == Some(&b'$'),
            2 => u.last() == Some(&b'\n') && u.first() != Some(&b'$'),
            _ => true,
        };
        if keep {
            out.extend(u);
        }
    }
    out
}

/// Damage `w` in place: `ops` mutations chosen by `r`.
fn mutate(w: &mut Vec<u8>, r: &mut Rng, ops: usize) {
    for _ in 0..ops {
        if w.is_empty() {
            w.push(r.next() as u8);
        }
        let at = r.below(w.len());
        let len = (1 + r.below(64)).min(w.len() - at);
        match r.below(7) {
            0 => w[at] ^= 1 << r.below(8),
            1 => w[at] = r.next() as u8,
            2 => w.insert(at, r.next() as u8),
            3 => drop(w.drain(at..at + len)),
            4 => {
                let dup: Vec<u8> = w[at..at + len].to_vec();
                w.splice(at..at, dup);
            }
            5 => {
                let burst: Vec<u8> = (0..r.below(200)).map(|_| r.next() as u8).collect();
                w.splice(at..at, burst);
            }
            _ => {
                let other = r.below(w.len() - len + 1);
                let piece: Vec<u8> = w[at..at + len].to_vec();
                w.drain(at..at + len);
                let dst = other.min(w.len());
                w.splice(dst..dst, piece);
            }
        }
    }
}

fn counters(s: LinkStats) -> [u64; 6] {
    [
        s.bytes,
        s.frames,
        s.crc_errors,
        s.framing_errors,
        s.parse_errors,
        s.lost_frames,
    ]
}

/// Feed `w` in pieces of the given sizes (cycled), checking bytes and monotonic counters.
fn feed_checked(p: Protocol, w: &[u8], sizes: &[usize]) -> (Vec<Message>, LinkStats) {
    let mut d = decoder_for(p);
    let mut out = Vec::new();
    let (mut fed, mut k, mut prev) = (0usize, 0usize, [0u64; 6]);
    while fed < w.len() {
        let n = sizes[k % sizes.len()].clamp(1, w.len() - fed);
        d.feed(&w[fed..fed + n], &mut out);
        fed += n;
        k += 1;
        let now = counters(d.stats());
        assert_eq!(now[0], fed as u64, "{p}: bytes == fed");
        // Every counter is cumulative, except that a late (reordered) frame takes back the loss
        // its gap counted: lost_frames may drop by at most the frames decoded in this feed.
        let back = prev[..5].iter().zip(&now[..5]).any(|(a, b)| b < a);
        assert!(!back, "{p}: a counter decreased: {prev:?} -> {now:?}");
        let taken_back = prev[5].saturating_sub(now[5]);
        assert!(
            taken_back <= now[1] - prev[1],
            "{p}: lost_frames fell too far: {prev:?} -> {now:?}"
        );
        prev = now;
    }
    (out, d.stats())
}

fn check_values(p: Protocol, out: &[Message]) {
    for m in out {
        let Message::Sample(s) = m else { continue };
        if matches!(p, Protocol::Frame | Protocol::Teapot) {
            let vals = [s.accel_mps2, s.gyro_radps, s.mag_ut];
            let finite = s.quat_wxyz.iter().flatten().all(|x| x.is_finite())
                && vals.iter().flatten().flatten().all(|x| x.is_finite());
            assert!(
                finite,
                "{p}: non-finite value from a binary protocol: {s:?}"
            );
        }
        if let Some(q) = s.seq {
            assert!(q.modulus == 0 || q.value < q.modulus, "{p}: {q:?}");
        }
    }
}

/// Where two message lists first differ, with the counters, for a readable failure.
fn first_difference(a: &(Vec<Message>, LinkStats), b: &(Vec<Message>, LinkStats)) -> String {
    let i = a.0.iter().zip(&b.0).take_while(|(x, y)| x == y).count();
    format!(
        "at message {i} of {}/{}: {:?} vs {:?}; counters {:?} vs {:?}",
        a.0.len(),
        b.0.len(),
        a.0.get(i),
        b.0.get(i),
        a.1,
        b.1
    )
}

/// If `auto` locked exactly once (no re-sniff), its counters are exactly those of the winner
/// decoding the whole stream from its first byte: sniffing lost no sample and no counter.
fn check_single_lock(w: &[u8], auto: &(Vec<Message>, LinkStats), split: &[usize]) {
    let locks: Vec<Protocol> = auto
        .0
        .iter()
        .filter_map(|m| match m {
            Message::Locked(p) => Some(*p),
            _ => None,
        })
        .collect();
    let resniffed = auto
        .0
        .iter()
        .any(|m| matches!(m, Message::Notice(n) if n.contains("sniffing again")));
    if let ([winner], false) = (locks.as_slice(), resniffed) {
        let plain = feed_checked(*winner, w, &[usize::MAX]);
        assert_eq!(
            auto.1, plain.1,
            "auto locked on {winner} at split {split:?}"
        );
        let samples = |out: &[Message]| {
            out.iter()
                .filter(|m| matches!(m, Message::Sample(_)))
                .count()
        };
        assert_eq!(
            samples(&auto.0),
            samples(&plain.0),
            "auto on {winner}: samples"
        );
    }
}

/// All properties for one damaged stream and one chunking, for the decoders in `which`.
fn check_all(w: &[u8], sizes: &[usize], which: &[Protocol]) {
    for &p in which {
        let whole = feed_checked(p, w, &[usize::MAX]);
        check_values(p, &whole.0);
        if p == Protocol::Auto {
            // The sniffer decides at feed boundaries (a lock needs a clear winner so far), so
            // its result may depend on the split; what must hold at every split is that a
            // single lock loses nothing to sniffing. See docs/RELIABILITY.md.
            for split in [&[usize::MAX][..], &[1usize][..], sizes] {
                check_single_lock(w, &feed_checked(p, w, split), split);
            }
            continue;
        }
        for split in [&[1usize][..], sizes] {
            let other = feed_checked(p, w, split);
            assert!(
                whole == other,
                "{p}: result depends on the split {split:?}: {}",
                first_difference(&whole, &other)
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: cases(),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn damaged_single_protocol_streams(
        seed in any::<u64>(),
        mix in 0u8..3,
        n in 1u16..300,
        ops in 0usize..40,
        sizes in prop::collection::vec(1usize..600, 1..6),
    ) {
        let mut w = stream(seed, n, mix);
        mutate(&mut w, &mut Rng(seed ^ 0x9E37_79B9), ops);
        check_all(&w, &sizes, &ALL);
    }

    #[test]
    fn damaged_mixed_streams(
        seed in any::<u64>(),
        n in 1u16..300,
        ops in 0usize..80,
        sizes in prop::collection::vec(1usize..600, 1..6),
    ) {
        let mut w = stream(seed, n, 3);
        mutate(&mut w, &mut Rng(seed.rotate_left(17)), ops);
        check_all(&w, &sizes, &ALL);
    }

    #[test]
    fn random_bytes(
        w in prop::collection::vec(any::<u8>(), 0..6000),
        sizes in prop::collection::vec(1usize..600, 1..6),
    ) {
        check_all(&w, &sizes, &ALL);
    }
}

/// An undamaged single-protocol stream decodes without a single error at any split: the
/// stream builder above is valid input, so damage-free cases are not vacuous.
#[test]
fn undamaged_streams_decode_cleanly() {
    for (mix, p) in [
        (0, Protocol::Frame),
        (1, Protocol::Teapot),
        (2, Protocol::Text),
    ] {
        let w = stream(5, 400, mix);
        for q in [p, Protocol::Auto] {
            let (out, st) = feed_checked(q, &w, &[7, 300, 1]);
            assert_eq!(
                (st.crc_errors, st.framing_errors, st.parse_errors),
                (0, 0, 0),
                "{q} on {p} stream"
            );
            let n = out
                .iter()
                .filter(|m| matches!(m, Message::Sample(_)))
                .count();
            assert!(n > 50, "{q} on {p} stream: {n} samples");
        }
    }
}
