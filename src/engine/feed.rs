//! A recorded session as the engine's input, read one way for every reader (the replay, export,
//! `process`, `fuse`): `raw.bin`'s chunks through the shared [`ChunkDecoder`] — samples and
//! device messages (HELLO, STATUS, LOG), each taken at its chunk's time, exactly as the live
//! acquisition thread delivered them — or, for a session without raw bytes, `samples.csv`'s
//! rows; with what reading met (corrupt stretches skipped, a cut-short tail, rows skipped).
//!
//! Owns that reading and the decoder's state across a replay's seeks. Must not own the engine,
//! a clock or a calibration.

use crate::acquisition::{ChunkDecoder, Decoded, Event, TimedSample};
use crate::protocol::{LinkStats, Protocol, decoder_for};
use crate::recording::RecordingError;
use crate::recording::session::{RawChunk, RawReadReport, Session};

/// One event of a session with the time it was taken at (its chunk's receive time; a
/// `samples.csv` row's own time).
#[derive(Clone, Debug)]
pub struct Fed {
    /// Session time the event arrived at, s.
    pub at_s: f64,
    /// A sample or a device message.
    pub event: Event,
}

/// What a session holds to feed.
#[derive(Debug)]
enum Source {
    /// `raw.bin`'s chunks, decoded as they are fed.
    Raw(Vec<RawChunk>),
    /// `samples.csv`'s rows (a session recorded without raw bytes).
    Rows(Vec<TimedSample>),
}

/// A session's events, fed in order up to a time; see the module docs.
pub struct SessionFeed {
    source: Source,
    next: usize,
    decoder: ChunkDecoder,
    decoded: Vec<Decoded>,
    /// Decoder counters of earlier passes (a restart starts a new decoder).
    base: LinkStats,
}

impl std::fmt::Debug for SessionFeed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SessionFeed")
            .field("next", &self.next)
            .finish_non_exhaustive()
    }
}

impl SessionFeed {
    /// Open `session`'s events, and the notes for the operator.
    pub fn open(session: &Session) -> Result<(SessionFeed, Vec<String>), RecordingError> {
        let protocol = session.meta.protocol;
        let raw_path = session.dir.join(crate::recording::session::RAW_FILE);
        let (chunks, mut notes) = if raw_path.exists() {
            let (chunks, report) = session.read_raw_with_report()?;
            let mut notes = raw_notes(&report);
            if !chunks.iter().any(|c| !c.bytes.is_empty()) {
                notes.push("raw.bin holds no bytes: the samples are read from samples.csv".into());
            }
            (chunks, notes)
        } else {
            (
                Vec::new(),
                vec!["no raw.bin: the samples are read from samples.csv".into()],
            )
        };
        let source = if chunks.iter().any(|c| !c.bytes.is_empty()) {
            Source::Raw(chunks)
        } else {
            Source::Rows(csv_rows(session, &mut notes)?)
        };
        let decoder = ChunkDecoder::new(Box::new(move || decoder_for(protocol)));
        let feed = SessionFeed {
            source,
            next: 0,
            decoder,
            decoded: Vec::new(),
            base: LinkStats::default(),
        };
        Ok((feed, notes))
    }

    /// First and last event time, s.
    pub fn span(&self) -> (f64, f64) {
        let times: Vec<f64> = match &self.source {
            Source::Raw(c) => c.iter().map(|c| c.t_s).collect(),
            Source::Rows(r) => r.iter().map(|r| r.host_time_s).collect(),
        };
        let first = times.first().copied().unwrap_or(0.0);
        (first, times.last().copied().unwrap_or(first))
    }

    fn len(&self) -> usize {
        match &self.source {
            Source::Raw(c) => c.len(),
            Source::Rows(r) => r.len(),
        }
    }

    /// Everything was fed.
    pub fn is_done(&self) -> bool {
        self.next >= self.len()
    }

    /// Arrival time of the last unit fed (`-∞` before any).
    pub fn fed_until_s(&self) -> f64 {
        let Some(i) = self.next.checked_sub(1) else {
            return f64::NEG_INFINITY;
        };
        match &self.source {
            Source::Raw(c) => c[i].t_s,
            Source::Rows(r) => r[i].host_time_s,
        }
    }

    /// Feed every unit that arrived at or before `t_s` to `take`, in order.
    pub fn feed_until(&mut self, t_s: f64, mut take: impl FnMut(&Event, f64)) {
        match &self.source {
            Source::Raw(chunks) => {
                while let Some(c) = chunks.get(self.next).filter(|c| c.t_s <= t_s) {
                    self.decoder.feed(c.t_s, &c.bytes, &mut self.decoded);
                    self.next += 1;
                    for d in self.decoded.drain(..) {
                        take(&event_of(d), c.t_s);
                    }
                }
            }
            Source::Rows(rows) => {
                while let Some(r) = rows.get(self.next).filter(|r| r.host_time_s <= t_s) {
                    self.next += 1;
                    take(&Event::Sample(r.clone()), r.host_time_s);
                }
            }
        }
    }

    /// True when the session holds nothing to feed: no bytes in `raw.bin` and no usable row in
    /// `samples.csv` (a recording that ended before anything arrived).
    pub fn is_empty(&self) -> bool {
        matches!(&self.source, Source::Rows(r) if r.is_empty())
    }

    /// What an empty session is, for the operator ([`Self::is_empty`]).
    pub const EMPTY: &'static str =
        "an empty recording: raw.bin holds no bytes and samples.csv no sample";

    /// Every event, in order (an offline run takes them all).
    pub fn all(mut self) -> Vec<Fed> {
        let mut out = Vec::new();
        self.feed_until(f64::INFINITY, |event, at_s| {
            out.push(Fed {
                at_s,
                event: event.clone(),
            })
        });
        out
    }

    /// Start again from the first unit (a replay seeking backwards).
    pub fn restart(&mut self) {
        self.decoder.restart();
        self.base = LinkStats::default();
        self.next = 0;
    }

    /// The decoder's counters since the start.
    pub fn stats(&self) -> LinkStats {
        self.base.plus(self.decoder.stats())
    }

    /// The protocol the decoder speaks.
    pub fn protocol(&self) -> Protocol {
        self.decoder.protocol()
    }
}

fn event_of(d: Decoded) -> Event {
    match d {
        Decoded::Sample(host_time_s, sample) => Event::Sample(TimedSample {
            host_time_s,
            sample,
        }),
        Decoded::Other(m) => Event::Device(m),
    }
}

/// `samples.csv`'s usable rows as samples (the rows the session's sensor map names keep their
/// ids; another keeps its recorded id, and the run reports it as unmapped).
fn csv_rows(
    session: &Session,
    notes: &mut Vec<String>,
) -> Result<Vec<TimedSample>, RecordingError> {
    let ids: std::collections::BTreeMap<String, u8> = session
        .meta
        .sensors
        .iter()
        .map(|(id, seg)| (seg.to_string(), *id))
        .collect();
    let (rows, skipped) = session.samples_with_report()?;
    if let Some((line, why)) = &skipped.first {
        notes.push(format!(
            "samples.csv: {} unusable rows skipped (first at line {line}: {why})",
            skipped.count
        ));
    }
    Ok(rows
        .into_iter()
        .map(|r| {
            let mut sample = r.sample;
            if let Some(id) = ids.get(&r.sensor) {
                sample.sensor_id = *id;
            }
            TimedSample {
                host_time_s: r.t_s,
                sample,
            }
        })
        .collect())
}

/// What a read of `raw.bin` met, as sentences for the operator (nothing for a clean read).
pub fn raw_notes(r: &RawReadReport) -> Vec<String> {
    let mut notes = Vec::new();
    if let Some(first) = r.corrupt_regions.first() {
        notes.push(format!(
            "raw.bin: {} corrupt stretch(es) skipped, {} bytes (first at byte {}, after chunk \
             {}); the chunks after each were read",
            r.corrupt_regions.len(),
            r.skipped_bytes,
            first.offset,
            first.chunk_index
        ));
    }
    if let Some(n) = r.truncated_tail {
        notes.push(format!(
            "raw.bin: a last chunk cut short ({n} bytes, the recording did not stop cleanly) \
             was left out"
        ));
    }
    notes
}
