//! A session written from a synthetic live stream reads back identical, and its raw bytes replay
//! through the real decoder into exactly the recorded samples.

use armcap::protocol::frame::FrameDecoder;
use armcap::protocol::{Decoder, Message};
use armcap::recording::session::{RawChunk, Session, SessionEvent, SessionMeta, TimedEvent};
use armcap::recording::writer::{DEFAULT_QUEUE_RECORDS, Recorder};

use crate::support::synthetic;

/// Host time of the first chunk; the session starts here, so file times start near 0.
const T0: f64 = 1234.5;

struct Live {
    chunks: Vec<RawChunk>,
    samples: Vec<(f64, armcap::protocol::Sample)>,
    events: Vec<TimedEvent>,
}

/// Feed a chunked stream through the decoder as acquisition would, recording everything.
fn record(dir: &std::path::Path) -> Live {
    let meta = SessionMeta::new("synthetic", armcap::protocol::Protocol::Frame, T0);
    let rec = Recorder::start(dir, meta, DEFAULT_QUEUE_RECORDS).expect("start");
    let tx = rec.sender();
    let mut dec = FrameDecoder::new();
    let mut msgs = Vec::new();
    let mut live = Live {
        chunks: Vec::new(),
        samples: Vec::new(),
        events: Vec::new(),
    };
    let bytes = synthetic::stream(0, 200);
    for (i, c) in synthetic::chunk(&bytes, 64, 7).into_iter().enumerate() {
        let t = T0 + i as f64 * 0.003_7;
        assert!(tx.raw(t, &c));
        dec.feed(&c, &mut msgs);
        for m in msgs.drain(..) {
            if let Message::Sample(s) = m {
                assert!(tx.sample(t, &s));
                live.samples.push((t - T0, s));
            }
        }
        if i % 97 == 0 {
            let event = SessionEvent::Marker {
                label: format!("m{i}"),
            };
            assert!(tx.event(t, event.clone()));
            live.events.push(TimedEvent { t: t - T0, event });
        }
        live.chunks.push(RawChunk {
            t_s: t - T0,
            bytes: c,
        });
    }
    let st = rec.stop();
    assert_eq!(st.dropped, 0);
    assert_eq!(st.last_error, None);
    let n = live.chunks.len() + live.samples.len() + live.events.len();
    assert_eq!(st.written, n as u64);
    live
}

#[test]
fn session_reads_back_identical_and_replays_bit_exact() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s1");
    let live = record(&dir);
    assert_eq!(live.samples.len(), 600);

    let s = Session::open(&dir).expect("open");
    assert_eq!(s.meta.source, "synthetic");
    let summary = s.summary.clone().expect("clean stop writes a summary");
    assert_eq!(summary.dropped, 0);
    assert_eq!(s.read_raw().expect("raw"), live.chunks);
    assert_eq!(s.events().expect("events"), live.events);
    let rows = s.samples().expect("samples");
    let got: Vec<_> = rows.iter().map(|r| (r.t_s, r.sample.clone())).collect();
    assert_eq!(got, live.samples);
    assert_eq!(rows[1].sensor, "upper_arm");
    assert!(rows[1].sample.gyro_radps.is_some() && rows[0].sample.gyro_radps.is_none());

    // The recorded bytes through a fresh decoder: the same samples, bit for bit.
    let mut dec = FrameDecoder::new();
    let mut msgs = Vec::new();
    let mut replayed = Vec::new();
    for c in s.read_raw().expect("raw") {
        let (t, bytes) = (c.t_s, c.bytes);
        dec.feed(&bytes, &mut msgs);
        for m in msgs.drain(..) {
            if let Message::Sample(x) = m {
                replayed.push((t, x));
            }
        }
    }
    assert_eq!(replayed, live.samples);
}

#[test]
fn an_existing_session_is_never_overwritten() {
    let tmp = tempfile::tempdir().expect("tmp");
    let meta = SessionMeta::new("synthetic", armcap::protocol::Protocol::Frame, 0.0);
    drop(Recorder::start(tmp.path(), meta.clone(), 8).expect("first"));
    let err = Recorder::start(tmp.path(), meta, 8).expect_err("second must fail");
    assert!(
        err.to_string().contains("already contains a session"),
        "{err}"
    );
}

#[test]
fn an_unwritable_directory_fails_at_once_with_its_path() {
    let meta = SessionMeta::new("synthetic", armcap::protocol::Protocol::Frame, 0.0);
    let err = Recorder::start(std::path::Path::new("/etc/passwd/session"), meta, 8)
        .expect_err("a path below a file cannot be created");
    assert!(err.to_string().contains("/etc/passwd/session"), "{err}");
}

#[test]
fn a_full_queue_counts_every_lost_record() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    let rec = Recorder::start(
        &dir,
        SessionMeta::new("x", armcap::protocol::Protocol::Frame, 0.0),
        1,
    )
    .expect("start");
    let tx = rec.sender();
    let chunk = vec![0x55u8; 512];
    let submitted = 20_000_u64;
    let accepted = (0..submitted)
        .filter(|&i| tx.raw(i as f64 * 1e-4, &chunk))
        .count() as u64;
    let st = rec.stop();
    assert_eq!(st.written, accepted);
    assert_eq!(st.written + st.dropped, submitted, "no silent loss");
    let on_disk = Session::open(&dir).expect("open").read_raw().expect("raw");
    assert_eq!(on_disk.len() as u64, st.written);
}
