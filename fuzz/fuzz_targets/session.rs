//! Shared by the session fuzz targets: a valid recording of the simulated subject to start from
//! (meta.json, events.jsonl with `start`, `calibrated` and `marker` events, raw.bin,
//! samples.csv), written into a scratch directory with one of its files replaced or damaged by
//! the fuzz input, then read the ways armcap reads a session — the raw.bin reader with its
//! report, the events and the plan made of them, the engine's offline run (export), and a
//! replay with seeks past both ends — checking what must hold whatever the files say.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use armcap::config::Config;
use armcap::engine::offline::{OfflineOptions, recorded_timeline, run_session};
use armcap::engine::replay::Replayer;
use armcap::engine::{Engine, EngineOptions};
use armcap::recording::session::{
    CalibrationOrigin, EVENTS_FILE, META_FILE, RAW_CHUNK_HEADER, RAW_FILE, RAW_MAGIC, SAMPLES_FILE,
    SAMPLES_HEADER, Session, SessionEvent, SessionMeta, TimedEvent, format_sample_row,
};
use armcap::recording::session::{RawChunk, decode_chunks};

/// Seconds of the simulated subject in the base recording.
const BASE_S: f64 = 0.6;
/// Port reads per second in the base recording.
const READS_PER_S: f64 = 50.0;

/// The files of a valid recording.
pub struct Base {
    /// meta.json.
    pub meta: Vec<u8>,
    /// events.jsonl.
    pub events: Vec<u8>,
    /// raw.bin without its magic.
    pub raw_body: Vec<u8>,
    /// samples.csv.
    pub samples: Vec<u8>,
}

/// The base recording, built once per process.
pub fn base() -> &'static Base {
    static BASE: OnceLock<Base> = OnceLock::new();
    BASE.get_or_init(build_base)
}

fn build_base() -> Base {
    let mut sim = armcap::sim::Simulator::new(armcap::sim::SimSettings::default());
    let mut chunks = vec![RawChunk {
        t_s: 0.0,
        bytes: Vec::new(),
    }];
    for i in 0..(BASE_S * READS_PER_S) as usize {
        let mut bytes = Vec::new();
        sim.advance(1.0 / READS_PER_S, &mut bytes);
        chunks.push(RawChunk {
            t_s: (i + 1) as f64 / READS_PER_S,
            bytes,
        });
    }
    let mut raw_body = Vec::new();
    for c in &chunks {
        raw_body.extend_from_slice(&c.t_s.to_le_bytes());
        raw_body.extend_from_slice(&(c.bytes.len() as u32).to_le_bytes());
        raw_body.extend_from_slice(&c.bytes);
    }
    let meta = SessionMeta::new("simulator", armcap::protocol::Protocol::Frame, 0.0);
    let mut samples = format!("{SAMPLES_HEADER}\n");
    for (t, s) in decode_chunks(&chunks, armcap::acquisition::ChunkDecoder::frame()) {
        format_sample_row(&mut samples, t, &meta.sensor_name(s.sensor_id), &s);
    }
    let events = [
        (
            0.0,
            SessionEvent::Start {
                output_rate_hz: Some(100.0),
                fusion: Vec::new(),
                heading: None,
            },
        ),
        (
            0.0,
            SessionEvent::Calibrated {
                origin: CalibrationOrigin::InForce,
                poses: Vec::new(),
                calibration: None,
                made_at_s: Some(-4.0),
            },
        ),
        (0.3, SessionEvent::Marker { label: "m".into() }),
    ];
    let mut ev = String::new();
    for (t, event) in events {
        let line = serde_json::to_string(&TimedEvent { t, event }).unwrap_or_default();
        ev.push_str(&line);
        ev.push('\n');
    }
    Base {
        meta: serde_json::to_vec_pretty(&meta).unwrap_or_default(),
        events: ev.into_bytes(),
        raw_body,
        samples: samples.into_bytes(),
    }
}

/// The fuzz input applied to a base file: the first byte chooses how — replace the file by
/// the rest, or overwrite the base file's bytes from an offset with the rest (structure kept
/// where the input does not reach).
pub fn damaged(base: &[u8], input: &[u8]) -> Vec<u8> {
    let Some((&mode, rest)) = input.split_first() else {
        return base.to_vec();
    };
    match mode % 4 {
        0 => rest.to_vec(),
        1 | 2 => {
            let mut out = base.to_vec();
            let (at, bytes) = match rest.split_first_chunk::<2>() {
                Some((at, bytes)) => (usize::from(u16::from_le_bytes(*at)), bytes),
                None => (0, rest),
            };
            let at = at % out.len().max(1);
            for (k, b) in bytes.iter().enumerate() {
                match out.get_mut(at + k) {
                    Some(o) if mode % 4 == 1 => *o = *b,
                    Some(o) => *o ^= *b,
                    None => out.push(*b),
                }
            }
            out
        }
        _ => {
            // Cut the base file short and append the rest.
            let cut = rest
                .first()
                .map_or(0, |&c| usize::from(c) * base.len() / 256);
            let mut out = base[..cut.min(base.len())].to_vec();
            out.extend_from_slice(rest.get(1..).unwrap_or_default());
            out
        }
    }
}

/// A scratch session directory of this process, overwritten by every run (under
/// `$ARMCAP_FUZZ_SCRATCH` if set, which `run.sh` removes afterwards).
pub fn scratch() -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        if let Some(d) = std::env::var_os("ARMCAP_FUZZ_SCRATCH") {
            return PathBuf::from(d).join(format!("s{}", std::process::id()));
        }
        let shm = Path::new("/dev/shm");
        let parent = if shm.is_dir() {
            shm.to_path_buf()
        } else {
            std::env::temp_dir()
        };
        parent.join(format!("armcap-fuzz-{}", std::process::id()))
    })
    .clone()
}

/// Write the four files into the scratch directory; `raw_body` gets the magic in front.
pub fn write(meta: &[u8], events: &[u8], raw_body: &[u8], samples: &[u8]) -> PathBuf {
    let dir = scratch();
    let _ = std::fs::create_dir_all(&dir);
    let mut raw = RAW_MAGIC.to_vec();
    raw.extend_from_slice(raw_body);
    for (name, bytes) in [
        (META_FILE, meta),
        (EVENTS_FILE, events),
        (RAW_FILE, &raw[..]),
        (SAMPLES_FILE, samples),
    ] {
        std::fs::write(dir.join(name), bytes).expect("scratch write");
    }
    dir
}

/// Read the session in `dir` every way armcap does, checking the invariants.
pub fn exercise(dir: &Path) {
    let Ok(session) = Session::open(dir) else {
        return;
    };
    check_raw_accounting(&session);
    let _ = session.events();
    let _ = session.samples_with_report();
    // A meta.json that cannot be trusted is refused (with the field named), never run.
    let Ok((cfg, _)) = armcap::engine::export::session_config(
        &session.meta,
        &armcap::engine::export::ExportOptions::default(),
    ) else {
        return;
    };
    if let Ok(run) = run_session(&session, &cfg, &OfflineOptions::default()) {
        assert!(
            run.frames.windows(2).all(|w| w[0].t_s <= w[1].t_s),
            "frames out of order"
        );
        for f in &run.frames {
            assert!(f.t_s.is_finite(), "frame time");
            let raw_ok = f.raw.iter().all(|q| q.is_finite());
            assert!(raw_ok, "a non-finite orientation at {}", f.t_s);
            if let Some(o) = &f.output {
                let angles = o.angles.values();
                assert!(angles.iter().all(|a| a.is_finite()), "angles {angles:?}");
            }
        }
    }
    replay(&session, &cfg);
}

/// Every byte of raw.bin is a good chunk, a skipped corrupt stretch, or the cut-short tail.
fn check_raw_accounting(session: &Session) {
    let Ok(len) = std::fs::metadata(session.dir.join(RAW_FILE)).map(|m| m.len()) else {
        return;
    };
    let Ok((chunks, report)) = session.read_raw_with_report() else {
        return;
    };
    let good: u64 = chunks
        .iter()
        .map(|c| (RAW_CHUNK_HEADER + c.bytes.len()) as u64)
        .sum();
    let accounted =
        RAW_MAGIC.len() as u64 + good + report.skipped_bytes + report.truncated_tail.unwrap_or(0);
    assert_eq!(accounted, len, "raw.bin bytes unaccounted: {report:?}");
    assert_eq!(report.chunks, chunks.len() as u64);
    assert!(
        chunks.windows(2).all(|w| w[0].t_s <= w[1].t_s),
        "chunk times go back"
    );
    assert!(chunks.iter().all(|c| c.t_s.is_finite()));
}

/// A replay: begin, play a little, seek past the end, back past the start, to a marker; the
/// playhead stays inside the recording.
fn replay(session: &Session, cfg: &Config) {
    let Ok((timeline, _)) = recorded_timeline(session, cfg) else {
        return;
    };
    let Ok(mut r) = Replayer::open(session, timeline) else {
        return;
    };
    let mut e = Engine::new(cfg, EngineOptions::default());
    r.begin(&mut e, 0.0);
    let (first, last) = r.clock().span();
    let inside = |p: f64| p >= first && p <= last.max(first);
    for (k, wall) in [0.0, 0.05, 0.2].into_iter().enumerate() {
        let pos = r.pump(&mut e, wall);
        assert!(
            inside(pos),
            "playhead {pos} outside {first}..{last} (pump {k})"
        );
        e.on_frame(pos);
    }
    r.seek(&mut e, f64::INFINITY, 1.0);
    r.seek(&mut e, f64::NEG_INFINITY, 1.0);
    if let Some(m) = r.markers().first().copied() {
        r.seek(&mut e, m, 1.0);
    }
    r.seek_by(&mut e, 0.25, 1.0);
    let pos = r.pump(&mut e, 1e9);
    assert!(inside(pos), "playhead {pos} outside {first}..{last}");
    let _ = r.status(1e9);
    let _ = e.status(pos);
}
