//! The `auto` sniffer and the protocol-level types: locking, live chatter, re-sniffing,
//! cumulative counters, `decoder_for`, `Protocol` names, wrap-aware sequence tracking.

use armcap::protocol::auto::{AutoDecoder, RESNIFF_BYTES};
use armcap::protocol::frame::{self, RawSampleFrame};
use armcap::protocol::teapot::encode_packet;
use armcap::protocol::{
    Decoder, DecoderOptions, Message, Protocol, Seq, SeqStep, SeqTracker, decoder_for, decoder_with,
};

fn frames(n: u16) -> Vec<u8> {
    let mut w = vec![0];
    for i in 0..n {
        let f = RawSampleFrame {
            sensor_id: (i % 3) as u8,
            sample_seq: i,
            quat: Some([16384, 0, 0, 0]),
            ..Default::default()
        };
        frame::encode_sample(i, &f, &mut w);
    }
    w
}

fn sample_count(out: &[Message]) -> usize {
    out.iter()
        .filter(|m| matches!(m, Message::Sample(_)))
        .count()
}

#[test]
fn locks_on_frames_and_reports_it() {
    let mut d = AutoDecoder::new(DecoderOptions::default());
    assert_eq!(d.protocol(), Protocol::Auto);
    let mut out = Vec::new();
    d.feed(&frames(5), &mut out);
    assert_eq!(out[0], Message::Locked(Protocol::Frame));
    assert_eq!(sample_count(&out), 5);
    assert_eq!(
        (d.protocol(), d.locked()),
        (Protocol::Frame, Some(Protocol::Frame))
    );
}

#[test]
fn stock_teapot_sketch_prompt_is_shown_before_any_packet() {
    let mut d = decoder_for(Protocol::Auto);
    let mut out = Vec::new();
    d.feed(
        b"Initializing I2C devices...\r\nSend any character to begin DMP programming and demo: \r\n",
        &mut out,
    );
    assert_eq!(d.protocol(), Protocol::Auto);
    assert_eq!(out.len(), 2, "{out:?}");
    assert!(matches!(&out[1], Message::Chatter(t) if t.starts_with("Send any character")));
    out.clear();
    let mut w = Vec::new();
    for c in 0..4 {
        encode_packet([16384, 0, 0, 0], 0, c, &mut w);
    }
    d.feed(&w, &mut out);
    assert_eq!(out[0], Message::Locked(Protocol::Teapot));
    assert_eq!(sample_count(&out), 4);
    assert!(
        !out.iter().any(|m| matches!(m, Message::Chatter(_))),
        "no repeats: {out:?}"
    );
    assert_eq!(d.protocol(), Protocol::Teapot);
}

#[test]
fn dmp_failure_is_surfaced_while_sniffing() {
    let mut d = decoder_for(Protocol::Auto);
    let mut out = Vec::new();
    d.feed(
        b"Initializing DMP...\r\nDMP Initialization failed (code 1)\r\n",
        &mut out,
    );
    assert!(
        out.iter()
            .any(|m| matches!(m, Message::DmpInitFailed { code: Some(1), .. }))
    );
}

#[test]
fn locks_on_text_lines() {
    let mut d = decoder_for(Protocol::Auto);
    let mut out = Vec::new();
    d.feed(b"0,1,0,0,0\r\n1,1,0,0,0\r\n2,1,0,0,0\r\n", &mut out);
    assert_eq!(out[0], Message::Locked(Protocol::Text));
    assert_eq!(sample_count(&out), 3);
}

#[test]
fn re_sniffs_when_the_stream_changes_protocol_and_keeps_counting() {
    let mut d = decoder_for(Protocol::Auto);
    let mut out = Vec::new();
    d.feed(&frames(10), &mut out);
    // Reflashed board: text lines from now on (no zero byte, so the frame decoder sees garbage).
    let line = b"1,0.5,0.5,0.5,0.5\r\n";
    let n = RESNIFF_BYTES / line.len() + 10;
    for _ in 0..n {
        d.feed(line, &mut out);
    }
    assert!(
        out.iter()
            .any(|m| matches!(m, Message::Notice(t) if t.contains("sniffing again")))
    );
    assert_eq!(
        out.last().map(|m| matches!(m, Message::Sample(_))),
        Some(true)
    );
    assert!(out.contains(&Message::Locked(Protocol::Text)));
    assert_eq!(d.protocol(), Protocol::Text);
    let st = d.stats();
    assert_eq!(st.bytes, (frames(10).len() + n * line.len()) as u64);
    assert!(st.frames > 10, "frames from both decoders: {st:?}");
    // The text swallowed by the frame decoder never met a delimiter: no error was reported.
    assert_eq!(
        (st.framing_errors, st.crc_errors, st.parse_errors),
        (0, 0, 0)
    );
}

#[test]
fn garbage_only_never_locks_a_wrong_protocol_early() {
    let mut d = decoder_for(Protocol::Auto);
    let mut out = Vec::new();
    let mut x: u32 = 12345;
    for _ in 0..3000 {
        x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
        d.feed(&[(x >> 16) as u8], &mut out);
    }
    assert_eq!(sample_count(&out), 0);
    assert_eq!(d.stats().bytes, 3000);
}

#[test]
fn decoder_for_names() {
    for (p, name) in [
        (Protocol::Auto, "auto"),
        (Protocol::Frame, "frame"),
        (Protocol::Teapot, "teapot"),
        (Protocol::Text, "text"),
    ] {
        assert_eq!(decoder_for(p).protocol().as_str(), name);
        assert_eq!(p.to_string(), name);
        let json = serde_json::to_string(&p).expect("serialise");
        assert_eq!(json, format!("\"{name}\""));
        let back: Protocol = serde_json::from_str(&json).expect("deserialise");
        assert_eq!(back, p);
        let v = <Protocol as clap::ValueEnum>::from_str(name, false).expect("clap value");
        assert_eq!(v, p);
    }
    assert_eq!(Protocol::default(), Protocol::Auto);
}

#[test]
fn teapot_sensor_id_option_reaches_the_decoder() {
    let mut w = Vec::new();
    for c in 0..3 {
        encode_packet([16384, 0, 0, 0], 2, c, &mut w);
    }
    let opts = DecoderOptions {
        teapot_sensor_id_byte: true,
    };
    for p in [Protocol::Teapot, Protocol::Auto] {
        let mut d = decoder_with(p, opts);
        let mut out = Vec::new();
        d.feed(&w, &mut out);
        assert!(
            out.iter()
                .any(|m| matches!(m, Message::Sample(s) if s.sensor_id == 2))
        );
    }
}

fn seq16(v: u32) -> Seq {
    Seq {
        value: v,
        modulus: 1 << 16,
    }
}

#[test]
fn seq_tracker_wraps_and_ignores_duplicates_and_reorders() {
    let mut t = SeqTracker::new();
    let steps: Vec<SeqStep> = [65534, 65535, 0, 3, 3, 2, 4, 30000, 30001]
        .into_iter()
        .map(|v| t.observe(seq16(v)))
        .collect();
    assert_eq!(
        steps,
        vec![
            SeqStep::First,
            SeqStep::Next,
            SeqStep::Next,
            SeqStep::Gap(2),
            SeqStep::Duplicate,
            SeqStep::Filled,
            SeqStep::Next,
            SeqStep::Gap(29995),
            SeqStep::Next,
        ]
    );
    // Far behind: a restart; counting resumes from there.
    assert_eq!(t.observe(seq16(100)), SeqStep::Jump);
    assert_eq!(t.observe(seq16(101)), SeqStep::Next);
    let mut t8 = SeqTracker::new();
    let s8 = |v| Seq {
        value: v,
        modulus: 256,
    };
    t8.observe(s8(250));
    assert_eq!(t8.observe(s8(2)), SeqStep::Gap(7));
}

#[test]
fn gap_since_is_wrap_aware_and_total() {
    assert_eq!(seq16(0).gap_since(seq16(65535)), 0);
    assert_eq!(seq16(2).gap_since(seq16(65535)), 2);
    assert_eq!(seq16(5).gap_since(seq16(5)), 0);
    assert_eq!(seq16(4).gap_since(seq16(5)), 0);
    let odd = Seq {
        value: 7,
        modulus: 0,
    };
    assert_eq!(
        odd.gap_since(Seq {
            value: 5,
            modulus: 0
        }),
        1
    );
}

#[test]
fn chatter_only_past_the_sniff_cap_locks_text_without_repeating_lines() {
    let mut d = decoder_for(Protocol::Auto);
    let mut out = Vec::new();
    let line = b"Waiting for the sensors to settle...\r\n";
    let n = 2 * armcap::protocol::auto::SNIFF_CAP / line.len();
    for _ in 0..n {
        d.feed(line, &mut out);
    }
    assert!(out.contains(&Message::Locked(Protocol::Text)));
    let chatter = out
        .iter()
        .filter(|m| matches!(m, Message::Chatter(_)))
        .count();
    assert_eq!(chatter, n);
    d.feed(b"0,1,0,0,0\n", &mut out);
    assert_eq!(sample_count(&out), 1);
}

#[test]
fn endless_garbage_keeps_the_buffer_bounded_and_is_counted() {
    let mut d = decoder_for(Protocol::Auto);
    let mut out = Vec::new();
    let mut x: u32 = 99;
    let mut chunk = [0u8; 512];
    for _ in 0..100 {
        for b in &mut chunk {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
            *b = (x >> 16) as u8;
        }
        d.feed(&chunk, &mut out);
        out.clear();
    }
    let st = d.stats();
    assert_eq!(st.bytes, 51_200);
    assert_eq!(st.frames, 0);
    assert!(st.framing_errors > 0, "{st:?}");
}

/// `n` units of protocol `p`, numbered from `from` (samples only).
fn units(p: Protocol, from: u16, n: u16) -> Vec<u8> {
    let mut w = Vec::new();
    for i in from..from + n {
        match p {
            Protocol::Frame => {
                let f = RawSampleFrame {
                    sensor_id: (i % 3) as u8,
                    sample_seq: i,
                    quat: Some([16384, 0, 0, 0]),
                    ..Default::default()
                };
                w.push(0);
                frame::encode_sample(i, &f, &mut w);
            }
            Protocol::Teapot => encode_packet([16384, 0, 0, 0], 0, i as u8, &mut w),
            _ => w.extend_from_slice(format!("{},0.5,0.5,0.5,0.5\r\n", i % 3).as_bytes()),
        }
    }
    w
}

/// Feed `w` in `chunk`-byte reads; the messages.
fn feed_in(d: &mut AutoDecoder, w: &[u8], chunk: usize) -> Vec<Message> {
    let mut out = Vec::new();
    for c in w.chunks(chunk) {
        d.feed(c, &mut out);
    }
    out
}

fn notices(out: &[Message]) -> Vec<&str> {
    out.iter()
        .filter_map(|m| match m {
            Message::Notice(t) => Some(t.as_str()),
            _ => None,
        })
        .filter(|t| t.contains("sniffing again"))
        .collect()
}

#[test]
fn a_long_line_before_text_data_does_not_lock_teapot_for_good() {
    for prefix_len in [10_000usize, 20_000, 100_000] {
        for chunk in [1usize, 64, 4096] {
            let mut d = AutoDecoder::new(DecoderOptions::default());
            let mut w = vec![b'x'; prefix_len];
            w.extend_from_slice(b"\r\n");
            w.extend(units(Protocol::Text, 0, 200));
            let out = feed_in(&mut d, &w, chunk);
            let what = format!("prefix {prefix_len}, reads of {chunk}");
            assert_eq!(d.locked(), Some(Protocol::Text), "{what}");
            let notes = notices(&out);
            assert!(
                notes.len() <= 1 && d.resniffs() == notes.len() as u64,
                "{what}: {notes:?}"
            );
            // At most the lines before the take-over are lost, never the stream.
            assert!(sample_count(&out) >= 190, "{what}: {}", sample_count(&out));
            assert!(
                out.iter()
                    .rev()
                    .take(100)
                    .all(|m| matches!(m, Message::Sample(_))),
                "{what}: the last lines are samples, not chatter"
            );
        }
    }
}

#[test]
fn every_wrong_lock_gives_way_to_the_protocol_the_stream_speaks() {
    let all = [Protocol::Frame, Protocol::Teapot, Protocol::Text];
    for first in all {
        for then in all.into_iter().filter(|&p| p != first) {
            for chunk in [1usize, 17, 512] {
                let mut d = AutoDecoder::new(DecoderOptions::default());
                let mut out = feed_in(&mut d, &units(first, 0, 20), chunk);
                assert_eq!(d.locked(), Some(first));
                let before = sample_count(&out);
                out = feed_in(&mut d, &units(then, 0, 400), chunk);
                let what = format!("{first} then {then}, reads of {chunk}");
                assert_eq!(d.locked(), Some(then), "{what}");
                assert!(out.contains(&Message::Locked(then)), "{what}");
                let notes = notices(&out);
                assert_eq!(d.resniffs(), notes.len() as u64, "{what}: {notes:?}");
                assert!(notes.iter().all(|n| n.contains("re-sniff")), "{what}");
                assert!(d.resniffs() >= 1, "{what}");
                // The switch costs a few hundred bytes at most, not the stream.
                assert!(
                    sample_count(&out) >= 400 - 60,
                    "{what}: {} of 400 (before: {before})",
                    sample_count(&out)
                );
            }
        }
    }
}

#[test]
fn chatter_between_good_lines_keeps_the_lock_without_a_re_sniff() {
    let mut d = AutoDecoder::new(DecoderOptions::default());
    let mut w = units(Protocol::Text, 0, 10);
    for i in 0..50u16 {
        w.extend_from_slice(b"Waiting for the sensors to settle, please hold still...\r\n");
        w.extend(units(Protocol::Text, i, 1));
    }
    let out = feed_in(&mut d, &w, 7);
    assert_eq!((d.locked(), d.resniffs()), (Some(Protocol::Text), 0));
    assert_eq!(sample_count(&out), 60);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig {
        cases: 48,
        failure_persistence: None,
        ..proptest::prelude::ProptestConfig::default()
    })]

    /// Whatever comes first (a long line, binary noise, another protocol's units), a stream
    /// that then speaks one protocol ends locked onto it and delivers its units.
    #[test]
    fn any_prefix_ends_locked_onto_the_protocol_that_follows(
        prefix in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..3000),
        text_len in 0usize..12_000,
        lead in 0usize..4,
        then in 0usize..3,
        chunk in 1usize..700,
    ) {
        let all = [Protocol::Frame, Protocol::Teapot, Protocol::Text];
        let then = all[then];
        let mut w = match lead {
            0 => prefix,
            1 => vec![b'a'; text_len],
            2 => units(all[text_len % 3], 0, 30),
            _ => prefix.iter().map(|b| b' ' + b % 90).collect(),
        };
        w.extend(units(then, 0, 600));
        let mut d = AutoDecoder::new(DecoderOptions::default());
        let out = feed_in(&mut d, &w, chunk);
        proptest::prop_assert_eq!(d.locked(), Some(then));
        proptest::prop_assert_eq!(d.resniffs(), notices(&out).len() as u64);
        let tail_samples = out.iter().rev().take(200).filter(|m| matches!(m, Message::Sample(_))).count();
        proptest::prop_assert!(tail_samples >= 190, "{} of the last 200", tail_samples);
        proptest::prop_assert_eq!(d.stats().bytes, w.len() as u64);
    }
}

/// A stream nothing decodes (binary noise without a line end or a delimiter for a long while): the re-sniffs back off (a few, not one per
/// 4 kB: 600 kB once gave ~150), every given-up byte is counted as undecodable, and a stream
/// that starts speaking afterwards is still taken within a few hundred bytes.
#[test]
fn an_undecodable_stream_re_sniffs_ever_more_rarely_and_is_counted() {
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let noise: Vec<u8> = (0..600_000)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            // High bytes only: no line ends, no packet start, no frame delimiter.
            (x >> 24) as u8 | 0x80
        })
        .collect();
    for chunk in [64usize, 4096] {
        let mut d = AutoDecoder::new(DecoderOptions::default());
        let out = feed_in(&mut d, &noise, chunk);
        let notes = notices(&out);
        let every_4k = noise.len() / (2 * RESNIFF_BYTES);
        assert!(
            (3..=10).contains(&notes.len()),
            "reads of {chunk}: {} re-sniffs (without backoff about {every_4k}): {notes:?}",
            notes.len()
        );
        let st = d.stats();
        assert!(
            st.undecodable_bytes > noise.len() as u64 / 2 && st.undecodable_bytes <= st.bytes,
            "reads of {chunk}: {st:?}"
        );
        assert!(d.resniff_after_bytes() > RESNIFF_BYTES, "backed off");
        let out = feed_in(&mut d, &units(Protocol::Frame, 0, 300), chunk);
        assert_eq!(d.locked(), Some(Protocol::Frame), "reads of {chunk}");
        assert!(
            sample_count(&out) >= 240,
            "reads of {chunk}: {}",
            sample_count(&out)
        );
        assert_eq!(
            d.resniff_after_bytes(),
            RESNIFF_BYTES,
            "reset once it decodes"
        );
    }
}
