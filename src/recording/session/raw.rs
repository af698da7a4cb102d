//! `raw.bin`: chunks of wire bytes with their receive times, and the streaming reader that
//! finds, skips and reports corrupt stretches and a cut-short tail.
//!
//! Owns the chunk layout and the resync rule. Must not decode wire bytes beyond handing them to
//! a [`crate::acquisition::ChunkDecoder`].

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::PathBuf;

use super::{MAX_CHUNK_BYTES, RAW_CHUNK_HEADER, RAW_MAGIC};
use crate::protocol::Sample;
use crate::recording::RecordingError;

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

impl RawChunks {
    /// Open `path` (a `raw.bin`: its magic first) for reading.
    pub fn open(path: PathBuf) -> Result<RawChunks, RecordingError> {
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
        // Each region is in the report; the reader's caller says one summary of them
        // (`engine::feed::raw_notes`), as export does: a damaged file must not flood the log.
        log::debug!(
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
