//! Record the simulator, then replay: offline the decoded samples are identical bit for bit
//! (times included); a paced replay through the engine gives exactly the export's frames, and a
//! seek lands where playing through would have.

use armcap::acquisition::ChunkDecoder;
use armcap::config::Config;
use armcap::engine::offline::{OfflineOptions, recorded_timeline, run_session};
use armcap::engine::replay::Replayer;
use armcap::engine::{Engine, EngineOptions};
use armcap::recording::session::{Session, decode_chunks};

use crate::support::synthetic;

/// Simulated seconds recorded.
const SECONDS: usize = 3;

fn record_sim(dir: &std::path::Path) {
    synthetic::record_sim(dir, SECONDS as f64, &[]);
}

#[test]
fn replaying_raw_bytes_reproduces_samples_csv_bit_for_bit() {
    let tmp = tempfile::tempdir().expect("tmp");
    record_sim(tmp.path());
    let s = Session::open(tmp.path()).expect("open");
    let rows = s.samples().expect("samples");
    assert!(rows.len() >= SECONDS * 300 - 3, "{} samples", rows.len());
    let recorded: Vec<_> = rows.into_iter().map(|r| (r.t_s, r.sample)).collect();
    let replayed = decode_chunks(&s.read_raw().expect("raw"), ChunkDecoder::frame());
    assert_eq!(replayed, recorded);
    let hello = s.events().expect("events");
    assert!(
        !hello.is_empty(),
        "the simulator's HELLO is recorded as an event"
    );
}

/// Replay `s` into a collecting engine, the wall clock stepping `step_s` per pump, seeking to
/// `seek` (if any) once the playhead passes `seek_at`.
fn replay_frames(
    s: &Session,
    step_s: f64,
    seek: Option<(f64, f64)>,
) -> Vec<armcap::engine::OutputFrame> {
    let cfg = Config::default();
    let (timeline, _) = recorded_timeline(s, &cfg).expect("timeline");
    let mut r = Replayer::open(s, timeline).expect("replay");
    let opts = EngineOptions {
        collect_frames: true,
        ..EngineOptions::default()
    };
    let mut e = Engine::new(&cfg, opts);
    r.begin(&mut e, 0.0);
    r.set_speed(8.0, 0.0);
    let mut seek = seek;
    let mut frames = Vec::new();
    let mut wall = 0.0;
    while !r.clock().at_end(wall) || wall < 1.0 {
        wall += step_s;
        let pos = r.pump(&mut e, wall);
        e.on_frame(pos);
        if let Some((_, to)) = seek.filter(|(at, _)| pos >= *at) {
            frames.retain(|f: &armcap::engine::OutputFrame| f.t_s < to - 1e-9);
            frames.extend(e.take_frames());
            frames.retain(|f| f.t_s < to - 1e-9);
            r.seek(&mut e, to, wall);
            seek = None;
        }
        frames.extend(e.take_frames());
    }
    r.pump(&mut e, wall + 1.0);
    frames.extend(e.take_frames());
    frames
}

#[test]
fn a_paced_replay_gives_exactly_the_exports_frames_and_a_seek_changes_nothing() {
    let tmp = tempfile::tempdir().expect("tmp");
    record_sim(tmp.path());
    let s = Session::open(tmp.path()).expect("open");
    let export = run_session(&s, &Config::default(), &OfflineOptions::default())
        .expect("offline")
        .frames;
    assert!(export.len() > 250, "{} frames", export.len());
    let played = replay_frames(&s, 0.013, None);
    assert_same(&played, &export, "replay vs export");
    let sought = replay_frames(&s, 0.013, Some((2.0, 0.5)));
    assert_same(&sought, &export, "after a backward seek");
}

/// Frame lists equal, with the first difference named.
fn assert_same(a: &[armcap::engine::OutputFrame], b: &[armcap::engine::OutputFrame], what: &str) {
    if let Some(i) = (0..a.len().min(b.len())).find(|&i| a[i] != b[i]) {
        panic!("{what}: frame {i} differs: {:?} vs {:?}", a[i], b[i]);
    }
    assert_eq!(
        a.len(),
        b.len(),
        "{what}: {} vs {} frames (last {:?} vs {:?})",
        a.len(),
        b.len(),
        a.last().map(|f| f.t_s),
        b.last().map(|f| f.t_s)
    );
}

#[test]
fn re_recording_a_replay_gives_the_same_files() {
    use armcap::recording::session::SessionMeta;
    use armcap::recording::writer::{DEFAULT_QUEUE_RECORDS, Recorder};
    let tmp = tempfile::tempdir().expect("tmp");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    record_sim(&a);
    let first = Session::open(&a).expect("open");
    let meta = SessionMeta::new("replay", armcap::protocol::Protocol::Frame, 0.0);
    let rec = Recorder::start_decoding(&b, meta, DEFAULT_QUEUE_RECORDS, ChunkDecoder::frame())
        .expect("start");
    let tx = rec.sender();
    for c in first.read_raw().expect("raw") {
        assert!(tx.raw(c.t_s, &c.bytes));
    }
    assert_eq!(rec.stop().dropped, 0);
    for f in ["raw.bin", "samples.csv", "events.jsonl"] {
        let x = std::fs::read(a.join(f)).expect("first");
        assert_eq!(x, std::fs::read(b.join(f)).expect("second"), "{f} differs");
    }
}
