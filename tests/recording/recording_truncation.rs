//! A session cut short anywhere (a crash mid-write) still opens without repair, and yields
//! exactly the records that were complete.

use std::fs::OpenOptions;
use std::path::Path;

use armcap::protocol::Sample;
use armcap::recording::session::{
    EVENTS_FILE, RAW_FILE, SAMPLES_FILE, Session, SessionEvent, SessionMeta, SessionWriter,
    TimedEvent,
};

use crate::support::synthetic;

fn truncate(path: &Path, len: u64) {
    let f = OpenOptions::new().write(true).open(path).expect("open");
    f.set_len(len).expect("truncate");
}

fn write_small_session(dir: &Path) -> (Vec<u64>, Vec<u64>, Vec<u64>) {
    let mut w = SessionWriter::create(
        dir,
        &SessionMeta::new("x", armcap::protocol::Protocol::Frame, 0.0),
    )
    .expect("create");
    let base = std::fs::metadata(dir.join(SAMPLES_FILE))
        .expect("meta")
        .len();
    let (mut raw_ends, mut sample_ends, mut event_ends) = (vec![8u64], vec![base], vec![0u64]);
    let bytes = synthetic::stream(0, 5);
    for (i, c) in synthetic::chunk(&bytes, 40, 3).iter().enumerate() {
        let n = w.write_raw(i as f64 * 0.01, c).expect("raw") as u64;
        raw_ends.push(raw_ends[i] + n);
        let s = Sample {
            sensor_id: (i % 3) as u8,
            quat_wxyz: Some([1.0, 0.0, 0.0, i as f64 * 1e-3]),
            ..Sample::default()
        };
        let n = w
            .write_sample(i as f64 * 0.01, "torso", &s)
            .expect("sample") as u64;
        sample_ends.push(sample_ends[i] + n);
        let ev = TimedEvent {
            t: i as f64,
            event: SessionEvent::Marker {
                label: "x".repeat(i),
            },
        };
        let n = w.write_event(&ev).expect("event") as u64;
        event_ends.push(event_ends[i] + n);
    }
    w.flush(true).expect("flush");
    (raw_ends, sample_ends, event_ends)
}

/// Number of complete records in a file of `len` bytes whose records end at `ends`.
fn complete(ends: &[u64], len: u64) -> usize {
    ends.iter().filter(|&&e| e <= len).count() - 1
}

#[test]
fn every_cut_point_yields_the_complete_prefix() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path();
    let (raw_ends, sample_ends, event_ends) = write_small_session(dir);
    let full = Session::open(dir).expect("open");
    let (raw, samples, events) = (
        full.read_raw().expect("raw"),
        full.samples().expect("samples"),
        full.events().expect("events"),
    );
    assert!(full.summary.is_none(), "no summary before a clean stop");
    for len in (8..=*raw_ends.last().expect("ends")).rev() {
        truncate(&dir.join(RAW_FILE), len);
        let got = Session::open(dir).expect("open").read_raw().expect("raw");
        assert_eq!(got, raw[..complete(&raw_ends, len)], "raw.bin cut at {len}");
    }
    for len in (sample_ends[0]..=*sample_ends.last().expect("ends")).rev() {
        truncate(&dir.join(SAMPLES_FILE), len);
        let got = Session::open(dir)
            .expect("open")
            .samples()
            .expect("samples");
        assert_eq!(
            got,
            samples[..complete(&sample_ends, len)],
            "samples cut at {len}"
        );
    }
    for len in (0..=*event_ends.last().expect("ends")).rev() {
        truncate(&dir.join(EVENTS_FILE), len);
        let got = Session::open(dir).expect("open").events().expect("events");
        assert_eq!(
            got,
            events[..complete(&event_ends, len)],
            "events cut at {len}"
        );
    }
}
