//! A corrupted session on disk: every byte of a small `raw.bin` flipped in turn, huge and
//! impossible chunk lengths, NaN rows in `samples.csv`. The reader never panics, says where the
//! damage is, and still reads every intact chunk after it.

use armcap::recording::session::{
    RAW_FILE, RawChunk, SAMPLES_FILE, Session, SessionMeta, SessionWriter,
};

use crate::support::synthetic;

/// A session with `n` chunks of real frame bytes (10–70 bytes each, 10 ms apart).
fn session(dir: &std::path::Path, n: usize) -> Vec<RawChunk> {
    let mut w = SessionWriter::create(
        dir,
        &SessionMeta::new("test", armcap::protocol::Protocol::Frame, 0.0),
    )
    .expect("create");
    let wire = synthetic::stream(0, 40);
    let mut chunks = Vec::new();
    let mut at = 0;
    for k in 0..n {
        let len = 10 + (k * 37) % 60;
        let bytes = wire[at..at + len].to_vec();
        at += len;
        let t_s = 0.5 + k as f64 * 0.01;
        w.write_raw(t_s, &bytes).expect("raw");
        chunks.push(RawChunk { t_s, bytes });
    }
    w.finish(&Default::default()).expect("finish");
    chunks
}

/// File offsets `[start, end)` of each chunk (header + payload).
fn spans(chunks: &[RawChunk]) -> Vec<(usize, usize)> {
    let mut at = 8;
    chunks
        .iter()
        .map(|c| {
            let s = (at, at + 12 + c.bytes.len());
            at = s.1;
            s
        })
        .collect()
}

#[test]
fn every_flipped_byte_is_found_skipped_and_the_chunks_after_it_are_read() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    let chunks = session(&dir, 12);
    let raw = std::fs::read(dir.join(RAW_FILE)).expect("raw");
    let spans = spans(&chunks);
    for off in 0..raw.len() {
        for mask in [0xFFu8, 0x01, 0x80, 0x10] {
            let mut bad = raw.clone();
            bad[off] ^= mask;
            std::fs::write(dir.join(RAW_FILE), &bad).expect("write");
            let session = Session::open(&dir).expect("open");
            let Ok((got, report)) = session.read_raw_with_report() else {
                assert!(
                    off < 8,
                    "only a damaged magic refuses the file (byte {off})"
                );
                continue;
            };
            let hit = spans.iter().position(|&(s, e)| (s..e).contains(&off));
            let Some(hit) = hit else { continue };
            let what = format!("byte {off} ^ {mask:#x} (chunk {hit})");
            assert_eq!(report.chunks as usize, got.len(), "{what}");
            // Every chunk after the damaged one is read exactly, and every one before it but
            // the one just before: a time damaged to lie between its neighbours' cannot be told
            // from a too-late previous time, and the reader then drops the earlier chunk (so
            // that nothing after the damage is lost).
            let spared = |k: usize| k == hit || k + 1 == hit;
            for (k, c) in chunks.iter().enumerate().filter(|&(k, _)| !spared(k)) {
                assert!(got.contains(c), "{what}: chunk {k} lost; {report:?}");
            }
            let lost = got.len() < chunks.len();
            if lost && hit + 1 < chunks.len() {
                let r = report
                    .corrupt_regions
                    .first()
                    .expect("a region is reported");
                let first = if hit > 0 && !got.contains(&chunks[hit - 1]) {
                    hit - 1
                } else {
                    hit
                };
                assert_eq!(r.offset as usize, spans[first].0, "{what}: where");
                assert_eq!(r.chunk_index as usize, first, "{what}: which chunk");
                assert!(report.skipped_bytes > 0, "{what}");
            }
            if lost && hit + 1 == chunks.len() {
                assert!(
                    report.truncated_tail.is_some() || !report.corrupt_regions.is_empty(),
                    "{what}: a lost last chunk is reported: {report:?}"
                );
            }
            assert!(got.len() >= chunks.len() - 2, "{what}: {} read", got.len());
        }
    }
}

#[test]
fn huge_and_impossible_lengths_are_corrupt_regions_not_the_end() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    let chunks = session(&dir, 12);
    let raw = std::fs::read(dir.join(RAW_FILE)).expect("raw");
    let spans = spans(&chunks);
    for len in [u32::MAX, 1 << 21, 5_000, 1] {
        let mut bad = raw.clone();
        let at = spans[4].0 + 8;
        bad[at..at + 4].copy_from_slice(&len.to_le_bytes());
        std::fs::write(dir.join(RAW_FILE), &bad).expect("write");
        let (got, report) = Session::open(&dir)
            .expect("open")
            .read_raw_with_report()
            .expect("read");
        assert_eq!(got.len(), 11, "length {len}: {report:?}");
        assert_eq!(report.corrupt_regions.len(), 1, "length {len}");
        assert_eq!(report.corrupt_regions[0].chunk_index, 4);
        assert_eq!(
            report.corrupt_regions[0].skipped_bytes as usize,
            spans[4].1 - spans[4].0
        );
        assert_eq!(report.truncated_tail, None);
        assert_eq!(
            got[4], chunks[5],
            "length {len}: resynced on the next chunk"
        );
    }
    // A cut-short last chunk is a tail, not corruption.
    std::fs::write(dir.join(RAW_FILE), &raw[..raw.len() - 5]).expect("write");
    let (got, report) = Session::open(&dir)
        .expect("open")
        .read_raw_with_report()
        .expect("read");
    assert_eq!(got.len(), 11);
    assert!(
        report.is_clean() && report.truncated_tail.is_some(),
        "{report:?}"
    );
    // Decreasing and non-finite times.
    for t in [f64::NAN, f64::INFINITY, -1.0, 1e12] {
        let mut bad = raw.clone();
        let at = spans[7].0;
        bad[at..at + 8].copy_from_slice(&t.to_le_bytes());
        std::fs::write(dir.join(RAW_FILE), &bad).expect("write");
        let (got, report) = Session::open(&dir)
            .expect("open")
            .read_raw_with_report()
            .expect("read");
        assert_eq!(got.len(), 11, "t {t}: {report:?}");
        assert_eq!(report.corrupt_regions[0].chunk_index, 7, "t {t}");
    }
}

#[test]
fn nan_rows_in_samples_csv_are_skipped_and_counted() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    session(&dir, 2);
    let path = dir.join(SAMPLES_FILE);
    let mut text = std::fs::read_to_string(&path).expect("read");
    text.push_str("0.1,torso,1,0,0,0,,,,,,,,,,0,,,,0\n");
    text.push_str("0.2,torso,NaN,0,0,0,,,,,,,,,,0,,,,0\n");
    text.push_str("0.3,forearm,1,0,0,0,1e300,0,0,0,0,9.8,,,,2,,,,0\n");
    text.push_str("0.4,upper_arm,1,0,0,0,0,0,0,0,0,9.8,,,,1,,,,0\n");
    std::fs::write(&path, text).expect("write");
    let (rows, skipped) = Session::open(&dir)
        .expect("open")
        .samples_with_report()
        .expect("rows");
    assert_eq!(rows.len(), 2);
    assert_eq!(skipped.count, 2);
    let (line, why) = skipped.first.expect("first");
    assert_eq!(line, 3);
    assert!(why.contains("not finite"), "{why}");
}
