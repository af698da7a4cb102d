//! The session directory: its metadata, the synchronous file writer and the reader.
//!
//! Owns the on-disk layout (`meta.json`, `raw.bin`, `samples.csv`, `events.jsonl`,
//! `summary.json`; see `docs/FORMATS.md`). Must not own threads or queues (that is
//! [`super::writer`]) nor decode wire bytes (that is [`crate::acquisition::ChunkDecoder`]).
//!
//! Times in every file are session times: host seconds minus [`SessionMeta::start_host_time_s`]
//! (the subtraction happens once, in [`super::writer`]).
//!
//! Crash safety comes from the formats, not from a repair step: every record is appended whole,
//! files are only ever appended to, and the reader ignores a trailing record that was cut short
//! (a `raw.bin` chunk shorter than its length field, a CSV or JSON line without its newline).
//! Damage in the middle of `raw.bin` is not a cut-short tail: [`RawChunks`] skips it, resyncs
//! on the next plausible chunk and reports where ([`RawReadReport`]). Rows of `samples.csv`
//! pass one validity rule ([`check_sample_row`], and [`RowTimes`] for their times);
//! [`Session::samples`] skips and counts those that fail it.

mod events;
mod meta;
mod raw;
mod samples_csv;

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

pub use events::{CalibrationOrigin, PoseTime, SessionEvent, SessionSummary, TimedEvent};
pub use meta::{SessionMeta, rfc3339_utc};
pub use raw::{
    CorruptRegion, MAX_CHUNK_TIME_STEP_S, RawChunk, RawChunks, RawReadReport, decode_chunks,
};
pub use samples_csv::{
    MAX_ROW_STEP_BACK_S, RowTimes, SampleRow, SkippedRows, check_sample_row, format_sample_row,
    parse_sample_row,
};

use super::RecordingError;
use crate::protocol::Sample;

/// Metadata file name.
pub const META_FILE: &str = "meta.json";
/// Where a new `meta.json` is written before it replaces the old one.
const META_TMP_FILE: &str = ".meta.json.tmp";
/// Raw wire bytes with host receive times.
pub const RAW_FILE: &str = "raw.bin";
/// Decoded samples.
pub const SAMPLES_FILE: &str = "samples.csv";
/// Events, one JSON object per line.
pub const EVENTS_FILE: &str = "events.jsonl";
/// Written only when a recording stops cleanly.
pub const SUMMARY_FILE: &str = "summary.json";
/// Every file name a session directory owns: an output must never replace one of these in a
/// session being read, even one not written yet (`summary.json` marks a clean stop).
pub const SESSION_FILES: &[&str] = &[
    META_FILE,
    META_TMP_FILE,
    RAW_FILE,
    SAMPLES_FILE,
    EVENTS_FILE,
    SUMMARY_FILE,
];
/// First 8 bytes of `raw.bin`.
pub const RAW_MAGIC: &[u8; 8] = b"ARMCRAW1";
/// Bytes before a chunk's payload: f64 host time + u32 length.
pub const RAW_CHUNK_HEADER: usize = 12;
/// Largest chunk the reader accepts; a larger length field means a damaged tail.
pub const MAX_CHUNK_BYTES: usize = 1 << 20;
/// Version of the session layout written into `meta.json`.
pub const FORMAT_VERSION: u32 = 1;
/// Header of `samples.csv`; the first six columns are what `armcap process` reads.
pub const SAMPLES_HEADER: &str =
    "t,sensor,qw,qx,qy,qz,gx,gy,gz,ax,ay,az,mx,my,mz,sensor_id,seq,seq_mod,device_us,flags";

fn create_new(dir: &Path, name: &str) -> Result<BufWriter<File>, RecordingError> {
    let path = dir.join(name);
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&path)
        .map(BufWriter::new)
        .map_err(|e| RecordingError::io(path, e))
}

/// A session is a directory: `dir`, or a directory it would be made in, being a file is said in
/// those words (the OS says "File exists" or "Not a directory").
fn refuse_file_in_the_way(dir: &Path) -> Result<(), RecordingError> {
    let Some(file) = dir
        .ancestors()
        .find(|p| !p.as_os_str().is_empty() && p.exists() && !p.is_dir())
    else {
        return Ok(());
    };
    let what = if file.is_file() {
        "a file"
    } else {
        "not a directory"
    };
    let why = if file == dir {
        format!(
            "{} is {what}: a session is a directory of its own (name a new or an empty \
             directory)",
            dir.display()
        )
    } else {
        format!(
            "{}: {} is {what}, so no session directory can be made in it",
            dir.display(),
            file.display()
        )
    };
    Err(RecordingError::Unsupported(why))
}

/// Synchronous appender for one session directory; [`super::writer`] drives it from a thread.
#[derive(Debug)]
pub struct SessionWriter {
    dir: PathBuf,
    raw: BufWriter<File>,
    samples: BufWriter<File>,
    events: BufWriter<File>,
    line: String,
    bytes: u64,
}

impl SessionWriter {
    /// Create `dir` (and parents), write `meta.json` and the file headers, flushed to disk.
    ///
    /// Fails at once on an unwritable directory, and refuses a directory that already holds a
    /// session.
    pub fn create(dir: &Path, meta: &SessionMeta) -> Result<SessionWriter, RecordingError> {
        refuse_file_in_the_way(dir)?;
        std::fs::create_dir_all(dir).map_err(|e| RecordingError::io(dir, e))?;
        if dir.join(META_FILE).exists() {
            return Err(RecordingError::AlreadyExists { path: dir.into() });
        }
        let json = serde_json::to_string_pretty(meta)
            .map_err(|e| RecordingError::Unsupported(format!("metadata: {e}")))?;
        let mut meta_file = create_new(dir, META_FILE)?;
        let meta_path = dir.join(META_FILE);
        (|| {
            meta_file.write_all(json.as_bytes())?;
            meta_file.write_all(b"\n")?;
            meta_file
                .into_inner()
                .map_err(|e| e.into_error())?
                .sync_all()
        })()
        .map_err(|e| RecordingError::io(meta_path, e))?;
        let mut w = SessionWriter {
            dir: dir.into(),
            raw: create_new(dir, RAW_FILE)?,
            samples: create_new(dir, SAMPLES_FILE)?,
            events: create_new(dir, EVENTS_FILE)?,
            line: String::with_capacity(256),
            bytes: 0,
        };
        w.raw
            .write_all(RAW_MAGIC)
            .map_err(|e| RecordingError::io(dir.join(RAW_FILE), e))?;
        w.line = format!("{SAMPLES_HEADER}\n");
        w.write_line_to_samples()?;
        w.bytes += (RAW_MAGIC.len() + json.len() + 1) as u64;
        w.flush(true)?;
        Ok(w)
    }

    /// The session directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Replace `meta.json` by `meta` (what was learnt after the start: the device's HELLO, the
    /// protocol `auto` locked onto). Written beside it and renamed over it, so a crash leaves
    /// the old or the new file, never half of one.
    pub fn rewrite_meta(&mut self, meta: &SessionMeta) -> Result<(), RecordingError> {
        let json = serde_json::to_string_pretty(meta)
            .map_err(|e| RecordingError::Unsupported(format!("metadata: {e}")))?;
        let tmp = self.dir.join(META_TMP_FILE);
        (|| {
            let mut f = File::create(&tmp)?;
            f.write_all(json.as_bytes())?;
            f.write_all(b"\n")?;
            f.sync_all()
        })()
        .map_err(|e| RecordingError::io(&tmp, e))?;
        let path = self.dir.join(META_FILE);
        std::fs::rename(&tmp, &path).map_err(|e| RecordingError::io(path, e))
    }

    /// Bytes written so far across all files.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Append one raw chunk received at session time `t_s`; returns the bytes written.
    pub fn write_raw(&mut self, t_s: f64, bytes: &[u8]) -> Result<usize, RecordingError> {
        let len = u32::try_from(bytes.len())
            .ok()
            .filter(|&n| n as usize <= MAX_CHUNK_BYTES)
            .ok_or_else(|| RecordingError::Unsupported("raw chunk over 1 MiB".into()))?;
        let mut head = [0u8; RAW_CHUNK_HEADER];
        head[..8].copy_from_slice(&t_s.to_le_bytes());
        head[8..].copy_from_slice(&len.to_le_bytes());
        (|| {
            self.raw.write_all(&head)?;
            self.raw.write_all(bytes)
        })()
        .map_err(|e| RecordingError::io(self.dir.join(RAW_FILE), e))?;
        let n = RAW_CHUNK_HEADER + bytes.len();
        self.bytes += n as u64;
        Ok(n)
    }

    /// Append one sample row for session time `t_s`; returns the bytes written.
    pub fn write_sample(
        &mut self,
        t_s: f64,
        sensor: &str,
        s: &Sample,
    ) -> Result<usize, RecordingError> {
        self.line.clear();
        format_sample_row(&mut self.line, t_s, sensor, s);
        self.write_line_to_samples()
    }

    fn write_line_to_samples(&mut self) -> Result<usize, RecordingError> {
        self.samples
            .write_all(self.line.as_bytes())
            .map_err(|e| RecordingError::io(self.dir.join(SAMPLES_FILE), e))?;
        self.bytes += self.line.len() as u64;
        Ok(self.line.len())
    }

    /// Append one event line (its `t` in session time); returns the bytes written.
    pub fn write_event(&mut self, ev: &TimedEvent) -> Result<usize, RecordingError> {
        let mut json = serde_json::to_string(ev)
            .map_err(|e| RecordingError::Unsupported(format!("event: {e}")))?;
        json.push('\n');
        self.events
            .write_all(json.as_bytes())
            .map_err(|e| RecordingError::io(self.dir.join(EVENTS_FILE), e))?;
        self.bytes += json.len() as u64;
        Ok(json.len())
    }

    /// Hand buffered data to the OS (survives `kill -9`); with `sync`, also to the disk
    /// (survives a power cut).
    pub fn flush(&mut self, sync: bool) -> Result<(), RecordingError> {
        let files = [
            (&mut self.raw, RAW_FILE),
            (&mut self.samples, SAMPLES_FILE),
            (&mut self.events, EVENTS_FILE),
        ];
        for (f, name) in files {
            let r = f.flush().and_then(|()| {
                if sync {
                    f.get_ref().sync_data()
                } else {
                    Ok(())
                }
            });
            r.map_err(|e| RecordingError::io(self.dir.join(name), e))?;
        }
        Ok(())
    }

    /// Flush, sync and write `summary.json` (marks a clean stop).
    pub fn finish(mut self, summary: &SessionSummary) -> Result<(), RecordingError> {
        self.flush(true)?;
        let path = self.dir.join(SUMMARY_FILE);
        let json = serde_json::to_string_pretty(summary)
            .map_err(|e| RecordingError::Unsupported(format!("summary: {e}")))?;
        std::fs::write(&path, json + "\n").map_err(|e| RecordingError::io(path, e))
    }
}

/// A recorded session, opened for reading.
#[derive(Clone, Debug)]
pub struct Session {
    /// The session directory.
    pub dir: PathBuf,
    /// Its metadata.
    pub meta: SessionMeta,
    /// Present only if the recording stopped cleanly.
    pub summary: Option<SessionSummary>,
}

impl Session {
    /// Open a session directory (read-only; works on a session cut short by a crash).
    pub fn open(dir: &Path) -> Result<Session, RecordingError> {
        let meta_path = dir.join(META_FILE);
        if !dir.exists() {
            return Err(RecordingError::Missing { path: dir.into() });
        }
        if !meta_path.exists() {
            return Err(RecordingError::NotASession { path: dir.into() });
        }
        let text =
            std::fs::read_to_string(&meta_path).map_err(|e| RecordingError::io(&meta_path, e))?;
        let de = &mut serde_json::Deserializer::from_str(&text);
        let meta = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            let inner = e.into_inner();
            RecordingError::Parse {
                path: meta_path.clone(),
                line: inner.line(),
                reason: if key == "." {
                    inner.to_string()
                } else {
                    format!("{key}: {inner}")
                },
            }
        })?;
        let summary_path = dir.join(SUMMARY_FILE);
        let summary = std::fs::read_to_string(&summary_path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        Ok(Session {
            dir: dir.into(),
            meta,
            summary,
        })
    }

    /// Iterate over the raw chunks in recording order: corrupt stretches are skipped and counted,
    /// a cut-short tail ends it ([`RawChunks::report`] says which).
    pub fn raw_chunks(&self) -> Result<RawChunks, RecordingError> {
        RawChunks::open(self.dir.join(RAW_FILE))
    }

    /// All raw chunks, read into memory.
    pub fn read_raw(&self) -> Result<Vec<RawChunk>, RecordingError> {
        self.raw_chunks()?.collect()
    }

    /// All raw chunks and what the read met (corrupt regions skipped, a cut-short tail).
    pub fn read_raw_with_report(&self) -> Result<(Vec<RawChunk>, RawReadReport), RecordingError> {
        let mut it = self.raw_chunks()?;
        let chunks = it.by_ref().collect::<Result<Vec<_>, _>>()?;
        Ok((chunks, it.report().clone()))
    }

    /// All valid sample rows (a row cut short by a crash is ignored; rows failing
    /// [`check_sample_row`] are skipped: [`Session::samples_with_report`] counts them).
    pub fn samples(&self) -> Result<Vec<SampleRow>, RecordingError> {
        Ok(self.samples_with_report()?.0)
    }

    /// All valid sample rows, and the rows skipped by [`check_sample_row`] and [`RowTimes`].
    pub fn samples_with_report(&self) -> Result<(Vec<SampleRow>, SkippedRows), RecordingError> {
        let rows = self.all_sample_rows()?;
        let mut skipped = SkippedRows::default();
        let mut times = RowTimes::default();
        let mut valid = Vec::with_capacity(rows.len());
        for (i, row) in rows.into_iter().enumerate() {
            match check_sample_row(&row).and_then(|()| times.check(row.t_s)) {
                Ok(()) => valid.push(row),
                Err(why) => skipped.note(i + 2, why),
            }
        }
        Ok((valid, skipped))
    }

    /// Every parsable row, valid or not.
    fn all_sample_rows(&self) -> Result<Vec<SampleRow>, RecordingError> {
        let path = self.dir.join(SAMPLES_FILE);
        let lines = complete_lines(&path)?;
        let mut it = lines.into_iter();
        match it.next() {
            Some(h) if h == SAMPLES_HEADER => {}
            Some(_) => {
                return Err(RecordingError::Parse {
                    path,
                    line: 1,
                    reason: format!("header is not `{SAMPLES_HEADER}`"),
                });
            }
            None => return Ok(Vec::new()),
        }
        it.enumerate()
            .map(|(i, l)| {
                parse_sample_row(&l).map_err(|reason| RecordingError::Parse {
                    path: path.clone(),
                    line: i + 2,
                    reason,
                })
            })
            .collect()
    }

    /// All events (a line cut short by a crash is ignored).
    pub fn events(&self) -> Result<Vec<TimedEvent>, RecordingError> {
        let path = self.dir.join(EVENTS_FILE);
        complete_lines(&path)?
            .iter()
            .enumerate()
            .map(|(i, l)| {
                serde_json::from_str(l).map_err(|e| RecordingError::Parse {
                    path: path.clone(),
                    line: i + 1,
                    reason: e.to_string(),
                })
            })
            .collect()
    }
}

/// Remove a session that holds nothing — no raw byte, no sample row, no event besides what
/// a recording writes at its start — as a recording that never connected leaves it: its files
/// and, with `remove_dir`, the directory if nothing else is in it. Returns whether it was
/// empty (and so removed); a session with any data is never touched.
pub fn remove_empty_session(dir: &Path, remove_dir: bool) -> Result<bool, RecordingError> {
    let s = Session::open(dir)?;
    let no_bytes = s.raw_chunks()?.all(|c| c.is_ok_and(|c| c.bytes.is_empty()));
    let no_rows = complete_lines(&dir.join(SAMPLES_FILE))?.len() <= 1;
    let no_events = s.events()?.iter().all(|e| {
        matches!(
            e.event,
            SessionEvent::Start { .. } | SessionEvent::Calibrated { .. }
        )
    });
    if !(no_bytes && no_rows && no_events) {
        return Ok(false);
    }
    for name in [
        META_FILE,
        RAW_FILE,
        SAMPLES_FILE,
        EVENTS_FILE,
        SUMMARY_FILE,
        META_TMP_FILE,
    ] {
        match std::fs::remove_file(dir.join(name)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(RecordingError::io(dir.join(name), e));
            }
            _ => {}
        }
    }
    if remove_dir {
        // Only an empty directory goes: anything else in it is not ours.
        let _ = std::fs::remove_dir(dir);
    }
    Ok(true)
}

/// Lines that end with a newline; a last line without one was cut short and is dropped.
fn complete_lines(path: &Path) -> Result<Vec<String>, RecordingError> {
    let file = File::open(path).map_err(|e| RecordingError::io(path, e))?;
    let mut reader = BufReader::new(file);
    let mut out = Vec::new();
    let mut buf = String::new();
    loop {
        buf.clear();
        let n = reader
            .read_line(&mut buf)
            .map_err(|e| RecordingError::io(path, e))?;
        if n == 0 || !buf.ends_with('\n') {
            return Ok(out);
        }
        buf.pop();
        if buf.ends_with('\r') {
            buf.pop();
        }
        out.push(buf.clone());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{SampleFlags, Seq};

    #[test]
    fn utc_formatting_matches_known_instants() {
        assert_eq!(rfc3339_utc(0.0), "1970-01-01T00:00:00.000Z");
        assert_eq!(rfc3339_utc(951_782_400.5), "2000-02-29T00:00:00.500Z");
        assert_eq!(rfc3339_utc(1_797_039_296.25), "2026-12-12T01:34:56.250Z");
    }

    #[test]
    fn sample_row_round_trips_with_missing_parts() {
        let s = Sample {
            sensor_id: 2,
            seq: Some(Seq {
                value: 65535,
                modulus: 65536,
            }),
            device_time_us: None,
            quat_wxyz: Some([0.1, -0.2, 0.30000000000000004, 1e-300]),
            accel_mps2: None,
            gyro_radps: Some([1.0, 2.5, -3.0]),
            mag_ut: None,
            flags: SampleFlags(5),
        };
        let mut line = String::new();
        format_sample_row(&mut line, 12.345_678_901_234_5, "forearm", &s);
        let row = parse_sample_row(line.trim_end()).expect("parse");
        assert_eq!(row.sample, s);
        assert_eq!(row.t_s, 12.345_678_901_234_5);
        assert_eq!(row.sensor, "forearm");
    }

    #[test]
    fn partly_empty_vector_is_an_error() {
        let line = "0,torso,1,0,0,,,,,,,,,,,0,,,,0";
        assert!(parse_sample_row(line).is_err());
    }
}
