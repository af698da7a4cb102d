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

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use super::RecordingError;
use crate::calibration::HeadingMode;
use crate::kinematics::{Segment, Side};
use crate::protocol::{DeviceInfo, Protocol, Sample, SampleFlags, Seq};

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

/// What `meta.json` holds: enough to interpret and replay the session on its own.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SessionMeta {
    /// Session layout version ([`FORMAT_VERSION`]).
    pub format_version: u32,
    /// armcap version that recorded it.
    pub armcap_version: String,
    /// Start of the recording, UTC, RFC 3339 (`2026-12-13T01:02:03.456Z`).
    pub start_utc: String,
    /// Start of the recording, seconds since the Unix epoch.
    pub start_unix_s: f64,
    /// Host time at the start, seconds; every `t` in the files is host time minus this.
    pub start_host_time_s: f64,
    /// Where the bytes came from (`sim`, a port path, a replayed session).
    pub source: String,
    /// Wire protocol (`frame`, `teapot`, `text`): the one the decoder locked onto, or `auto`
    /// if it never locked or locked onto different ones in the recording.
    pub protocol: Protocol,
    /// The device's HELLO: the one received before the recording started, else the first one
    /// in it (the writer updates this file when it arrives).
    pub device: Option<DeviceInfo>,
    /// Sensor id → segment.
    pub sensors: BTreeMap<u8, Segment>,
    /// Segment lengths L1..L4 (sternum→neck, neck→shoulder, upper arm, forearm), metres.
    pub segment_lengths_m: [f64; 4],
    /// Arm side, `right` or `left`.
    pub side: Side,
    /// Heading mode, `shared` or `independent`.
    pub heading: HeadingMode,
    /// The full configuration in effect, as TOML text.
    pub config_toml: String,
    /// The subject profile the session was recorded for (`--subject NAME`), if any.
    #[serde(default)]
    pub subject: Option<String>,
}

impl SessionMeta {
    /// Metadata for a recording starting now, with the default configuration's sensor map and
    /// body (and no snapshot of it: the recorder fills in the one in force).
    pub fn new(source: &str, protocol: Protocol, start_host_time_s: f64) -> SessionMeta {
        let defaults = crate::config::Config::default();
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs_f64())
            .unwrap_or(0.0);
        let sensors = defaults.sensors.iter().map(|s| (s.id, s.segment)).collect();
        SessionMeta {
            format_version: FORMAT_VERSION,
            armcap_version: env!("CARGO_PKG_VERSION").to_string(),
            start_utc: rfc3339_utc(now),
            start_unix_s: now,
            start_host_time_s,
            source: source.to_string(),
            protocol,
            device: None,
            sensors,
            segment_lengths_m: defaults.body.segments_m,
            side: defaults.body.side,
            heading: defaults.calibration.heading,
            config_toml: String::new(),
            subject: None,
        }
    }

    /// The segment name of a sensor id, or the id as text when the map lacks it.
    pub fn sensor_name(&self, id: u8) -> String {
        self.sensors
            .get(&id)
            .map_or_else(|| id.to_string(), |s| s.name().to_string())
    }
}

/// Seconds per day, for the UTC formatter.
const SECS_PER_DAY: i64 = 86_400;

/// Format Unix seconds as RFC 3339 UTC with milliseconds (no time-zone database needed).
pub fn rfc3339_utc(unix_s: f64) -> String {
    let ms_total = (unix_s * 1000.0).floor() as i64;
    let secs = ms_total.div_euclid(1000);
    let ms = ms_total.rem_euclid(1000);
    let days = secs.div_euclid(SECS_PER_DAY);
    let sod = secs.rem_euclid(SECS_PER_DAY);
    // Civil-from-days (H. Hinnant), proleptic Gregorian.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{ms:03}Z",
        sod / 3600,
        sod % 3600 / 60,
        sod % 60
    )
}

/// A calibration pose captured around a session time.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PoseTime {
    /// The pose.
    pub pose: crate::calibration::Pose,
    /// Centre of its capture window, session seconds.
    pub t: f64,
}

/// How a calibration came to be in force.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationOrigin {
    /// Already in force when the recording started.
    InForce,
    /// Solved from poses captured live (guided T+N, T-pose only, heading reset).
    Solved,
    /// Restored by undo (or none left: uncalibrated).
    Undo,
    /// Taken from elsewhere (a replayed session's recording, a subject profile).
    Adopted,
}

/// What happened during a session, besides samples.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SessionEvent {
    /// Written first: what the engine carried into the recording.
    Start {
        /// Output frame rate of the live engine, Hz (export defaults to it).
        #[serde(default)]
        output_rate_hz: Option<f64>,
        /// Host filter states, so a replay continues them exactly.
        #[serde(default)]
        fusion: Vec<crate::fusion::FilterSeed>,
        /// The elbow heading correction's state (opaque to the recording).
        #[serde(default)]
        heading: Option<serde_json::Value>,
    },
    /// The calibration in force from `t` on: exactly what the live monitor applied.
    Calibrated {
        /// How it came about.
        origin: CalibrationOrigin,
        /// The poses it was solved from, with their times (empty unless `solved`).
        #[serde(default)]
        poses: Vec<PoseTime>,
        /// The solve; `null` = uncalibrated from here on.
        calibration: Option<Box<crate::calibration::Calibration>>,
    },
    /// Written by armcap before 0.2 (and still read): a calibration pose was captured
    /// (`tpose`, `npose`) around `t`; the solve itself was not stored, so readers re-solve it.
    Calibration {
        /// Pose name as `--calibrate` spells it.
        pose: String,
        /// Solve result and quality figures, if the solve ran.
        #[serde(default)]
        result: Option<serde_json::Value>,
    },
    /// The headings were re-solved from a pose captured around `t`, keeping the mountings.
    HeadingReset {
        /// Pose name.
        pose: String,
    },
    /// A user marker (`m` in the monitor).
    Marker {
        /// Free text, may be empty.
        label: String,
    },
    /// The link went down.
    Disconnected {
        /// Why, as the acquisition thread saw it.
        reason: String,
    },
    /// The link came back.
    Reconnected,
    /// A device HELLO arrived during the recording.
    Hello {
        /// The device description.
        device: DeviceInfo,
    },
}

/// An event with its host time, as one line of `events.jsonl`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TimedEvent {
    /// Host time, seconds (same clock as the samples).
    pub t: f64,
    /// The event.
    #[serde(flatten)]
    pub event: SessionEvent,
}

/// One chunk of wire bytes as it was read from the port.
#[derive(Clone, Debug, PartialEq)]
pub struct RawChunk {
    /// Host receive time, seconds.
    pub t_s: f64,
    /// The bytes, exactly as read.
    pub bytes: Vec<u8>,
}

/// Every sample a recorded byte stream decodes into, with its session time (the chunks through
/// `dec`, exactly as a replay decodes them).
pub fn decode_chunks(
    chunks: &[RawChunk],
    mut dec: crate::acquisition::ChunkDecoder,
) -> Vec<(f64, Sample)> {
    use crate::acquisition::Decoded;
    let mut out = Vec::new();
    for c in chunks {
        dec.feed(c.t_s, &c.bytes, &mut out);
    }
    out.into_iter()
        .filter_map(|d| match d {
            Decoded::Sample(t, s) => Some((t, s)),
            Decoded::Other(_) => None,
        })
        .collect()
}

/// One decoded sample with its host time and segment name, as one row of `samples.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleRow {
    /// Host time, seconds.
    pub t_s: f64,
    /// Segment name (from the sensor map).
    pub sensor: String,
    /// The decoded sample.
    pub sample: Sample,
}

/// Last summary of a cleanly stopped recording (`summary.json`).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SessionSummary {
    /// Records written (chunks + samples + events).
    pub written: u64,
    /// Records lost (queue full or write failure).
    pub dropped: u64,
    /// Bytes written across all files.
    pub bytes: u64,
    /// Wall-clock duration of the recording, seconds.
    pub duration_s: f64,
    /// The last write error, if any.
    pub last_error: Option<String>,
}

fn create_new(dir: &Path, name: &str) -> Result<BufWriter<File>, RecordingError> {
    let path = dir.join(name);
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&path)
        .map(BufWriter::new)
        .map_err(|e| RecordingError::io(path, e))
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

fn push_opt3(line: &mut String, v: Option<[f64; 3]>) {
    use std::fmt::Write as _;
    match v {
        // Display prints the shortest text that parses back to the same f64.
        Some([a, b, c]) => {
            let _ = write!(line, ",{a},{b},{c}");
        }
        None => line.push_str(",,,"),
    }
}

/// Append one `samples.csv` row (with its newline) to `line`.
pub fn format_sample_row(line: &mut String, t_s: f64, sensor: &str, s: &Sample) {
    use std::fmt::Write as _;
    let _ = write!(line, "{t_s},{sensor}");
    match s.quat_wxyz {
        Some([w, x, y, z]) => {
            let _ = write!(line, ",{w},{x},{y},{z}");
        }
        None => line.push_str(",,,,"),
    }
    push_opt3(line, s.gyro_radps);
    push_opt3(line, s.accel_mps2);
    push_opt3(line, s.mag_ut);
    let _ = write!(line, ",{}", s.sensor_id);
    match s.seq {
        Some(q) => {
            let _ = write!(line, ",{},{}", q.value, q.modulus);
        }
        None => line.push_str(",,"),
    }
    match s.device_time_us {
        Some(us) => {
            let _ = write!(line, ",{us}");
        }
        None => line.push(','),
    }
    let _ = writeln!(line, ",{}", s.flags.0);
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
        let path = self.dir.join(RAW_FILE);
        let file = File::open(&path).map_err(|e| RecordingError::io(&path, e))?;
        let mut reader = BufReader::new(file);
        let mut magic = [0u8; 8];
        let ok = reader.read_exact(&mut magic).is_ok() && &magic == RAW_MAGIC;
        if !ok {
            return Err(RecordingError::Parse {
                path,
                line: 0,
                reason: "not an armcap raw file (bad magic)".into(),
            });
        }
        Ok(RawChunks {
            path,
            window: Window {
                reader,
                buf: Vec::new(),
                start: RAW_MAGIC.len() as u64,
                eof: false,
            },
            pos: RAW_MAGIC.len() as u64,
            prev_t: f64::NEG_INFINITY,
            report: RawReadReport::default(),
            done: false,
        })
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

fn cell<T: std::str::FromStr>(cells: &[&str], i: usize, name: &str) -> Result<Option<T>, String> {
    match cells.get(i).copied() {
        None | Some("") => Ok(None),
        Some(s) => s.parse().map(Some).map_err(|_| format!("bad {name} `{s}`")),
    }
}

fn cells_n<const N: usize>(cells: &[&str], first: usize) -> Result<Option<[f64; N]>, String> {
    let mut v = [0.0; N];
    let mut present = 0;
    for (k, x) in v.iter_mut().enumerate() {
        if let Some(f) = cell::<f64>(cells, first + k, "number")? {
            *x = f;
            present += 1;
        }
    }
    match present {
        0 => Ok(None),
        p if p == N => Ok(Some(v)),
        _ => Err(format!("columns {}..{} partly empty", first + 1, first + N)),
    }
}

/// Column indices of `samples.csv`.
mod col {
    pub const QUAT: usize = 2;
    pub const GYRO: usize = 6;
    pub const ACCEL: usize = 9;
    pub const MAG: usize = 12;
    pub const SENSOR_ID: usize = 15;
    pub const SEQ: usize = 16;
    pub const SEQ_MOD: usize = 17;
    pub const DEVICE_US: usize = 18;
    pub const FLAGS: usize = 19;
    pub const COUNT: usize = 20;
}

/// Parse one `samples.csv` row (without its newline).
pub fn parse_sample_row(line: &str) -> Result<SampleRow, String> {
    let c: Vec<&str> = line.split(',').collect();
    if c.len() != col::COUNT {
        return Err(format!("{} columns, expected {}", c.len(), col::COUNT));
    }
    let t_s = cell::<f64>(&c, 0, "t")?.ok_or("empty t")?;
    let seq = match (
        cell::<u32>(&c, col::SEQ, "seq")?,
        cell::<u32>(&c, col::SEQ_MOD, "seq_mod")?,
    ) {
        (Some(value), Some(modulus)) => Some(Seq { value, modulus }),
        _ => None,
    };
    let sample = Sample {
        sensor_id: cell(&c, col::SENSOR_ID, "sensor_id")?.ok_or("empty sensor_id")?,
        seq,
        device_time_us: cell(&c, col::DEVICE_US, "device_us")?,
        quat_wxyz: cells_n::<4>(&c, col::QUAT)?,
        accel_mps2: cells_n::<3>(&c, col::ACCEL)?,
        gyro_radps: cells_n::<3>(&c, col::GYRO)?,
        mag_ut: cells_n::<3>(&c, col::MAG)?,
        flags: SampleFlags(cell(&c, col::FLAGS, "flags")?.unwrap_or(0)),
    };
    Ok(SampleRow {
        t_s,
        sensor: c[1].to_string(),
        sample,
    })
}

/// Largest forward step of chunk times a resync accepts, s: a day (a link may stay down for
/// hours, but a chunk header whose time jumps further is noise).
pub const MAX_CHUNK_TIME_STEP_S: f64 = 86_400.0;

/// One stretch of `raw.bin` that was not a chain of plausible chunks and was skipped.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CorruptRegion {
    /// Byte offset in the file where the bad chunk header starts.
    pub offset: u64,
    /// Index of the chunk that would have started there (chunks read before it).
    pub chunk_index: u64,
    /// Bytes skipped until the next plausible chunk header (or the end of the file).
    pub skipped_bytes: u64,
}

/// What a read of `raw.bin` met besides good chunks: corruption mid-file and a cut-short tail.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RawReadReport {
    /// Good chunks delivered.
    pub chunks: u64,
    /// Every corrupt stretch skipped, in file order.
    pub corrupt_regions: Vec<CorruptRegion>,
    /// Bytes skipped in all corrupt regions.
    pub skipped_bytes: u64,
    /// Bytes of a last chunk cut short by a crash (a torn final write), if any.
    pub truncated_tail: Option<u64>,
}

impl RawReadReport {
    /// True if nothing but good chunks (and at most a cut-short tail) was found.
    pub fn is_clean(&self) -> bool {
        self.corrupt_regions.is_empty()
    }
}

/// Rows skipped by [`check_sample_row`]: how many, and the first with its line and reason.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SkippedRows {
    /// Rows skipped.
    pub count: usize,
    /// 1-based line of the first one, and why.
    pub first: Option<(usize, String)>,
}

impl SkippedRows {
    /// Count one skipped row at `line`.
    pub fn note(&mut self, line: usize, why: String) {
        self.count += 1;
        if self.first.is_none() {
            self.first = Some((line, why));
        }
    }
}

/// The one rule for a usable `samples.csv` row, wherever one is read (session reader,
/// `process`, `export`): a finite time, a finite quaternion if there is one, and raw channels
/// that are physically possible ([`crate::fusion::validity::check_raw`]). armcap writes rows
/// with NaN itself (a damaged frame's values, as received); they are skipped and counted, never
/// an error and never fed on.
pub fn check_sample_row(row: &SampleRow) -> Result<(), String> {
    crate::input::check_sample_time(row.t_s)?;
    let s = &row.sample;
    if let Some(q) = s.quat_wxyz
        && !q.iter().all(|x| x.is_finite())
    {
        return Err(format!("quaternion {q:?} is not finite"));
    }
    crate::fusion::validity::check_raw(s.gyro_radps, s.accel_mps2, s.mag_ut)
        .map_err(|e| e.to_string())
}

/// Longest step back in time between consecutive `samples.csv` rows, s: samples of different
/// sensors interleave within the device clock's reordering tolerance; a row further back than
/// this is damaged.
pub const MAX_ROW_STEP_BACK_S: f64 = 1.0;

/// The time part of the one rule for `samples.csv` rows: a row's time may go back from the
/// previous usable row's by at most [`MAX_ROW_STEP_BACK_S`] and forward by at most
/// [`MAX_CHUNK_TIME_STEP_S`] (as `raw.bin`'s chunk times); otherwise the row is damaged (a
/// `t` of `1e12` in the middle of a recording) and is skipped, so one bad time cannot move
/// every later frame off the clock.
#[derive(Clone, Debug, Default)]
pub struct RowTimes {
    prev: Option<f64>,
}

impl RowTimes {
    /// Check the next row's time; a usable one becomes the reference.
    pub fn check(&mut self, t_s: f64) -> Result<(), String> {
        crate::input::check_sample_time(t_s)?;
        if let Some(p) = self.prev {
            if t_s < p - MAX_ROW_STEP_BACK_S || t_s > p + MAX_CHUNK_TIME_STEP_S {
                let show = crate::input::shown;
                return Err(format!(
                    "t {} jumps from {} (a damaged time)",
                    show(t_s),
                    show(p)
                ));
            }
        }
        if t_s.is_finite() {
            self.prev = Some(self.prev.map_or(t_s, |p| p.max(t_s)));
        }
        Ok(())
    }
}

/// Streaming reader of `raw.bin` chunks, with detection of and resync after corrupt chunks.
///
/// A chunk is accepted only if its header is plausible (finite time, not before the previous
/// chunk, at most [`MAX_CHUNK_TIME_STEP_S`] after it, length ≤ [`MAX_CHUNK_BYTES`]) and it ends
/// exactly at the end of the file or where another header with a plausible time starts. Anything else is a
/// corrupt region: the reader scans forward byte by byte for the next offset that passes the
/// same test, counts what it skipped ([`RawChunks::report`]) and logs where. A last chunk that
/// runs past the end with no plausible chunk after its header is a cut-short tail, not
/// corruption.
#[derive(Debug)]
pub struct RawChunks {
    path: PathBuf,
    window: Window,
    /// File offset of the next chunk header.
    pos: u64,
    prev_t: f64,
    report: RawReadReport,
    done: bool,
}

/// A forward-only window over a file, for look-ahead of up to two headers and one chunk.
#[derive(Debug)]
struct Window {
    reader: BufReader<File>,
    buf: Vec<u8>,
    /// File offset of `buf[0]`.
    start: u64,
    eof: bool,
}

impl Window {
    /// The bytes `[off, off + n)`, or `None` if the file ends first.
    fn get(&mut self, off: u64, n: usize) -> std::io::Result<Option<&[u8]>> {
        let end = off + n as u64;
        while self.start + (self.buf.len() as u64) < end && !self.eof {
            let mut chunk = [0u8; 64 * 1024];
            match self.reader.read(&mut chunk) {
                Ok(0) => self.eof = true,
                Ok(k) => self.buf.extend_from_slice(&chunk[..k]),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        if off < self.start || self.start + (self.buf.len() as u64) < end {
            return Ok(None);
        }
        let i = (off - self.start) as usize;
        Ok(Some(&self.buf[i..i + n]))
    }

    /// True if the file ends exactly at `off` (reading ahead as needed).
    fn ends_at(&mut self, off: u64) -> std::io::Result<bool> {
        Ok(self.get(off, 0)?.is_some() && self.get(off, 1)?.is_none())
    }

    /// Forget everything before `off` (offsets only move forward).
    fn discard_before(&mut self, off: u64) {
        let k = off.saturating_sub(self.start).min(self.buf.len() as u64) as usize;
        if k > MAX_CHUNK_BYTES {
            self.buf.drain(..k);
            self.start += k as u64;
        }
    }
}

/// A header's time and length.
fn header_at(w: &mut Window, off: u64) -> std::io::Result<Option<(f64, usize)>> {
    Ok(w.get(off, RAW_CHUNK_HEADER)?.map(|h| {
        let mut t = [0u8; 8];
        t.copy_from_slice(&h[..8]);
        let mut n = [0u8; 4];
        n.copy_from_slice(&h[8..]);
        (f64::from_le_bytes(t), u32::from_le_bytes(n) as usize)
    }))
}

/// A header that could follow a chunk at time `prev_t` (`-∞` before the first chunk: any
/// sample time, [`crate::input::check_sample_time`]).
fn plausible(t: f64, len: usize, prev_t: f64) -> bool {
    let step_ok =
        prev_t == f64::NEG_INFINITY || (t >= prev_t && t - prev_t <= MAX_CHUNK_TIME_STEP_S);
    crate::input::check_sample_time(t).is_ok() && step_ok && len <= MAX_CHUNK_BYTES
}

/// How the chunk starting at an offset fits.
enum Fit {
    /// A good chunk of this time and length.
    Chunk(f64, usize),
    /// Its header is plausible but it runs past the end of the file.
    PastEnd,
    /// Not a chunk.
    Bad,
    /// Fewer than a header's bytes are left.
    End,
}

impl RawChunks {
    /// What this read met so far (complete once the iterator has ended).
    pub fn report(&self) -> &RawReadReport {
        &self.report
    }

    fn fit(&mut self, off: u64, prev_t: f64) -> std::io::Result<Fit> {
        let Some((t, len)) = header_at(&mut self.window, off)? else {
            return Ok(Fit::End);
        };
        if !plausible(t, len, prev_t) {
            return Ok(Fit::Bad);
        }
        let end = off + (RAW_CHUNK_HEADER + len) as u64;
        if self.window.get(end, 0)?.is_none() {
            return Ok(Fit::PastEnd);
        }
        if self.window.ends_at(end)? {
            return Ok(Fit::Chunk(t, len));
        }
        Ok(match header_at(&mut self.window, end)? {
            // A partial header after it: a torn tail follows this good chunk.
            None => Fit::Chunk(t, len),
            // Only the next time is checked: a damaged length there is that chunk's problem.
            Some((t2, _)) if plausible(t2, 0, t) => Fit::Chunk(t, len),
            Some((t2, len2)) if len2 <= MAX_CHUNK_BYTES => {
                // The next time does not follow this one. If the next chunk still leads to a
                // header that follows this one, and its own time does not fit between the one
                // before this chunk and that header, the next time is the damaged one.
                match self.lands(end, len2, t)? {
                    Some(t3) => {
                        let fits_around = plausible(t2, 0, prev_t) && t3.is_none_or(|t3| t2 <= t3);
                        if fits_around {
                            Fit::Bad
                        } else {
                            Fit::Chunk(t, len)
                        }
                    }
                    None => Fit::Bad,
                }
            }
            Some(_) => Fit::Bad,
        })
    }

    /// Where a chunk of `len` at `off` ends: `Some(None)` at the end of the file, `Some(t3)` on
    /// a header whose time `t3` could follow `t`, `None` elsewhere.
    fn lands(&mut self, off: u64, len: usize, t: f64) -> std::io::Result<Option<Option<f64>>> {
        let end = off + (RAW_CHUNK_HEADER + len) as u64;
        if self.window.ends_at(end)? {
            return Ok(Some(None));
        }
        Ok(header_at(&mut self.window, end)?
            .filter(|&(t3, _)| plausible(t3, 0, t))
            .map(|(t3, _)| Some(t3)))
    }

    /// The next offset after `from` where a good chunk starts, if any.
    fn resync(&mut self, from: u64) -> std::io::Result<Option<u64>> {
        let mut off = from + 1;
        loop {
            match self.fit(off, self.prev_t)? {
                Fit::Chunk(_, len) if len > 0 => return Ok(Some(off)),
                Fit::End => return Ok(None),
                _ => {
                    off += 1;
                    self.window.discard_before(off);
                }
            }
        }
    }

    fn read_one(&mut self) -> std::io::Result<Option<RawChunk>> {
        loop {
            let at = self.pos;
            match self.fit(at, self.prev_t)? {
                Fit::Chunk(t_s, len) => return self.take(at, t_s, len).map(Some),
                Fit::End => {
                    let left = self.window.get(at, 0)?.map_or(0, |_| 1);
                    if left > 0 && !self.window.ends_at(at)? {
                        self.report.truncated_tail = Some(self.tail_len(at)?);
                    }
                    return Ok(None);
                }
                Fit::PastEnd | Fit::Bad => match self.resync(at)? {
                    Some(next) => self.corrupt(at, next - at),
                    None => {
                        self.skip_to_end(at)?;
                        return Ok(None);
                    }
                },
            }
        }
    }

    fn take(&mut self, at: u64, t_s: f64, len: usize) -> std::io::Result<RawChunk> {
        let start = at + RAW_CHUNK_HEADER as u64;
        let bytes = self
            .window
            .get(start, len)?
            .map(<[u8]>::to_vec)
            .unwrap_or_default();
        self.pos = start + len as u64;
        self.prev_t = t_s;
        self.report.chunks += 1;
        self.window.discard_before(self.pos);
        Ok(RawChunk { t_s, bytes })
    }

    fn tail_len(&mut self, at: u64) -> std::io::Result<u64> {
        let mut n = 0;
        while self.window.get(at + n, 1)?.is_some() {
            n += 1;
        }
        Ok(n)
    }

    /// No good chunk follows `at`: a plausible header running past the end is a torn tail;
    /// anything else is corruption up to the end.
    fn skip_to_end(&mut self, at: u64) -> std::io::Result<()> {
        let n = self.tail_len(at)?;
        let torn = matches!(self.fit(at, self.prev_t)?, Fit::PastEnd | Fit::End);
        if torn {
            self.report.truncated_tail = Some(n);
        } else {
            self.corrupt(at, n);
        }
        Ok(())
    }

    fn corrupt(&mut self, at: u64, skipped: u64) {
        let region = CorruptRegion {
            offset: at,
            chunk_index: self.report.chunks,
            skipped_bytes: skipped,
        };
        log::warn!(
            "{}: corrupt data at byte {at} (chunk {}): skipped {skipped} bytes",
            self.path.display(),
            region.chunk_index
        );
        self.report.skipped_bytes += skipped;
        self.report.corrupt_regions.push(region);
        self.pos = at + skipped;
        self.window.discard_before(self.pos);
    }
}

impl Iterator for RawChunks {
    type Item = Result<RawChunk, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let r = self
            .read_one()
            .map_err(|e| RecordingError::io(&self.path, e))
            .transpose();
        if !matches!(r, Some(Ok(_))) {
            self.done = true;
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
