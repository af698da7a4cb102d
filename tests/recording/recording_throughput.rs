//! Recording throughput: how fast the writer thread stores a full-rate 9-axis stream (raw
//! chunks decoded into samples.csv), and what one submission costs the acquisition thread.
//! Run: `cargo test --release --test recording recording_throughput -- --ignored --nocapture`

use std::time::Instant;

use armcap::acquisition::ChunkDecoder;
use armcap::recording::session::{Session, SessionMeta};
use armcap::recording::writer::Recorder;

use crate::support::synthetic;

/// Steps of three samples each (100 Hz × 3 sensors: this is 10 minutes of capture).
const STEPS: u32 = 60_000;
/// Samples per port read, as a 100 Hz stream read every ~10 ms gives.
const STEPS_PER_CHUNK: u32 = 1;

#[test]
#[ignore = "measurement; run in --release with --nocapture"]
fn recording_throughput() {
    let tmp = tempfile::tempdir().expect("tmp");
    let chunks: Vec<Vec<u8>> = (0..STEPS / STEPS_PER_CHUNK)
        .map(|k| synthetic::stream(k * STEPS_PER_CHUNK, STEPS_PER_CHUNK))
        .collect();
    let wire_bytes: usize = chunks.iter().map(Vec::len).sum();
    let meta = SessionMeta::new("bench", armcap::protocol::Protocol::Frame, 0.0);
    let n = chunks.len();
    let rec =
        Recorder::start_decoding(tmp.path(), meta, n + 8, ChunkDecoder::frame()).expect("start");
    let tx = rec.sender();
    let start = Instant::now();
    for (i, c) in chunks.iter().enumerate() {
        assert!(tx.raw(i as f64 * 0.01, c));
    }
    let submit_s = start.elapsed().as_secs_f64();
    let st = rec.stop();
    let total_s = start.elapsed().as_secs_f64();
    let samples = f64::from(STEPS * 3);
    assert_eq!(st.dropped, 0);
    let rows = Session::open(tmp.path())
        .expect("open")
        .samples()
        .expect("rows");
    assert_eq!(rows.len() as f64, samples);
    println!(
        "recorded {samples} samples ({:.1} MB on disk, {:.1} MB wire) in {total_s:.3} s: \
         {:.0} samples/s, {:.1} MB/s written; submission {:.2} µs per chunk",
        st.bytes as f64 / 1e6,
        wire_bytes as f64 / 1e6,
        samples / total_s,
        st.bytes as f64 / 1e6 / total_s,
        submit_s / n as f64 * 1e6
    );
}
