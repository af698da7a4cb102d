//! The recorder: a named writer thread behind a bounded queue, with loss accounting.
//!
//! Owns the thread, the queue and [`RecorderStatus`]. Must not block its callers: every
//! submission is a `try_send`; a full queue (disk stalled) or a failed write counts one dropped
//! record, never an error the acquisition thread has to handle. The file format is
//! [`super::session`]'s.
//!
//! Two ways to fill `samples.csv`: [`Recorder::start_decoding`] decodes the raw chunks itself
//! with a [`ChunkDecoder`] (so `samples.csv` is exactly what replaying `raw.bin` gives), or
//! [`Recorder::start`] takes decoded samples through [`RecorderTx::sample`] (sessions without
//! raw bytes, e.g. synthetic ones). Host times become session times here, once. What is learnt
//! after the start goes into `meta.json` as it arrives: the device's first HELLO (decoded, or
//! carried in as an event, if none was known at the start) and the protocol `auto` locked onto.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::RecordingError;
use super::session::{SessionEvent, SessionMeta, SessionSummary, SessionWriter, TimedEvent};
use crate::acquisition::{ChunkDecoder, Decoded};
use crate::protocol::{Message, Sample};

/// Records the queue holds before new ones are dropped (~9 s of three full-rate sensors).
pub const DEFAULT_QUEUE_RECORDS: usize = 8192;
/// Buffered data is handed to the OS at least this often (what survives `kill -9`).
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(200);
/// Files are synced to the disk at least this often (what survives a power cut).
pub const SYNC_INTERVAL: Duration = Duration::from_secs(1);

/// One item for the writer thread.
#[derive(Debug)]
enum Record {
    Raw(f64, Vec<u8>),
    Sample(f64, Sample),
    Event(Box<TimedEvent>),
    Stop,
}

/// What the UI shows about a recording.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecorderStatus {
    /// Records written (raw chunks + samples + events).
    pub written: u64,
    /// Records lost: queue full (disk too slow) or the write failed.
    pub dropped: u64,
    /// Bytes written across all files.
    pub bytes: u64,
    /// The most recent write error (disk full, directory gone), shown until the recording ends.
    pub last_error: Option<String>,
    /// Time since the recording started.
    pub elapsed: Duration,
    /// False once the writer thread has ended.
    pub running: bool,
}

#[derive(Debug)]
struct Shared {
    written: AtomicU64,
    dropped: AtomicU64,
    bytes: AtomicU64,
    running: AtomicBool,
    last_error: Mutex<Option<String>>,
    started: Instant,
}

impl Shared {
    fn fail(&self, e: &RecordingError) {
        self.dropped.fetch_add(1, Ordering::Relaxed);
        if let Ok(mut g) = self.last_error.lock() {
            *g = Some(e.to_string());
        }
    }

    fn status(&self) -> RecorderStatus {
        RecorderStatus {
            written: self.written.load(Ordering::Relaxed),
            dropped: self.dropped.load(Ordering::Relaxed),
            bytes: self.bytes.load(Ordering::Relaxed),
            last_error: self.last_error.lock().ok().and_then(|g| g.clone()),
            elapsed: self.started.elapsed(),
            running: self.running.load(Ordering::Relaxed),
        }
    }
}

/// The cloneable, never-blocking submission side; give one to the acquisition thread.
#[derive(Clone, Debug)]
pub struct RecorderTx {
    tx: SyncSender<Record>,
    shared: Arc<Shared>,
}

impl RecorderTx {
    fn submit(&self, r: Record) -> bool {
        match self.tx.try_send(r) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Queue raw wire bytes received at host time `t_s`; false if dropped.
    pub fn raw(&self, t_s: f64, bytes: &[u8]) -> bool {
        self.submit(Record::Raw(t_s, bytes.to_vec()))
    }

    /// Queue one decoded sample received at host time `t_s`; false if dropped.
    pub fn sample(&self, t_s: f64, sample: &Sample) -> bool {
        self.submit(Record::Sample(t_s, sample.clone()))
    }

    /// Queue one event at host time `t_s`; false if dropped.
    pub fn event(&self, t_s: f64, event: SessionEvent) -> bool {
        self.submit(Record::Event(Box::new(TimedEvent { t: t_s, event })))
    }

    /// Current counters.
    pub fn status(&self) -> RecorderStatus {
        self.shared.status()
    }
}

/// A running recording: owns the writer thread.
#[derive(Debug)]
pub struct Recorder {
    tx: RecorderTx,
    handle: Option<JoinHandle<()>>,
}

impl Recorder {
    /// Create the session in `dir` (errors at once if it cannot) and start the writer thread;
    /// samples come through [`RecorderTx::sample`].
    pub fn start(
        dir: &Path,
        meta: SessionMeta,
        queue_records: usize,
    ) -> Result<Recorder, RecordingError> {
        Self::spawn(dir, meta, queue_records, None)
    }

    /// Like [`Recorder::start`], but `samples.csv` (and HELLO events) come from decoding the
    /// raw chunks with `decoder`.
    pub fn start_decoding(
        dir: &Path,
        meta: SessionMeta,
        queue_records: usize,
        decoder: ChunkDecoder,
    ) -> Result<Recorder, RecordingError> {
        Self::spawn(dir, meta, queue_records, Some(decoder))
    }

    fn spawn(
        dir: &Path,
        meta: SessionMeta,
        queue_records: usize,
        decoder: Option<ChunkDecoder>,
    ) -> Result<Recorder, RecordingError> {
        let writer = SessionWriter::create(dir, &meta)?;
        let (tx, rx) = std::sync::mpsc::sync_channel(queue_records.max(1));
        let shared = Arc::new(Shared {
            written: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            bytes: AtomicU64::new(writer.bytes()),
            running: AtomicBool::new(true),
            last_error: Mutex::new(None),
            started: Instant::now(),
        });
        let thread_shared = Arc::clone(&shared);
        let handle = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                let mut state = WriterState {
                    sniffing: meta.protocol == crate::protocol::Protocol::Auto,
                    locked: None,
                    w: writer,
                    meta,
                    decoder,
                    decoded: Vec::new(),
                    chunk_t: 0.0,
                };
                writer_loop(&mut state, &rx, &thread_shared);
                finish(state.w, &thread_shared);
            })
            .map_err(|e| RecordingError::io(dir, e))?;
        Ok(Recorder {
            tx: RecorderTx { tx, shared },
            handle: Some(handle),
        })
    }

    /// A submission handle for another thread.
    pub fn sender(&self) -> RecorderTx {
        self.tx.clone()
    }

    /// Current counters.
    pub fn status(&self) -> RecorderStatus {
        self.tx.status()
    }

    /// Write what is queued, flush, write `summary.json` and end the thread.
    pub fn stop(mut self) -> RecorderStatus {
        self.shutdown();
        self.tx.status()
    }

    fn shutdown(&mut self) {
        if let Some(h) = self.handle.take() {
            // A blocking send is fine here: stopping may wait for the queue to drain.
            let _ = self.tx.tx.send(Record::Stop);
            let _ = h.join();
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// The writer thread's state.
struct WriterState {
    w: SessionWriter,
    meta: SessionMeta,
    decoder: Option<ChunkDecoder>,
    decoded: Vec<Decoded>,
    /// Session time of the latest raw chunk (when its HELLO arrived).
    chunk_t: f64,
    /// The decoder was started on `auto`: what it locks onto goes into `meta.json`.
    sniffing: bool,
    /// The protocol `auto` locked onto so far (`Some("auto")` once it locked onto two).
    locked: Option<crate::protocol::Protocol>,
}

impl WriterState {
    /// Write one record (and what it decodes into); each file record counts once.
    fn write(&mut self, r: Record, sh: &Shared) {
        let t0 = self.meta.start_host_time_s;
        let mut learnt = false;
        let one = match r {
            Record::Raw(t, bytes) => {
                let t = t - t0;
                self.chunk_t = t;
                let r = self.w.write_raw(t, &bytes);
                if let Some(d) = self.decoder.as_mut() {
                    d.feed(t, &bytes, &mut self.decoded);
                }
                r
            }
            Record::Sample(t, s) => {
                self.w
                    .write_sample(t - t0, &self.meta.sensor_name(s.sensor_id), &s)
            }
            Record::Event(ev) => {
                if let SessionEvent::Hello { device } = &ev.event {
                    learnt |= self.learn_device(device);
                }
                self.w.write_event(&TimedEvent {
                    t: ev.t - t0,
                    event: ev.event,
                })
            }
            Record::Stop => return,
        };
        count(sh, one);
        learnt |= self.write_decoded(sh);
        learnt |= self.note_protocol();
        if learnt && let Err(e) = self.w.rewrite_meta(&self.meta) {
            sh.fail(&e);
        }
        sh.bytes.store(self.w.bytes(), Ordering::Relaxed);
    }

    /// The device's first HELLO goes into the metadata; true if it was not known before.
    fn learn_device(&mut self, device: &crate::protocol::DeviceInfo) -> bool {
        let new = self.meta.device.is_none();
        if new {
            self.meta.device = Some(device.clone());
        }
        new
    }

    /// Follow what an `auto` decoder locked onto into the metadata; true if it changed.
    fn note_protocol(&mut self) -> bool {
        let auto = crate::protocol::Protocol::Auto;
        let Some(name) = self.decoder.as_ref().map(ChunkDecoder::protocol) else {
            return false;
        };
        if !self.sniffing || name == auto {
            return false;
        }
        let next = match self.locked {
            None => name,
            Some(l) if l == name || l == auto => return false,
            // A second, different lock (another board after a reconnection): mixed.
            Some(_) => auto,
        };
        self.locked = Some(next);
        self.meta.protocol = next;
        true
    }

    /// Write the samples (and HELLOs) the last raw chunk decoded into; true if the metadata
    /// learnt the device from a first HELLO.
    fn write_decoded(&mut self, sh: &Shared) -> bool {
        let mut learnt = false;
        for d in std::mem::take(&mut self.decoded) {
            let r = match d {
                Decoded::Sample(t, s) => {
                    let name = self.meta.sensor_name(s.sensor_id);
                    self.w.write_sample(t, &name, &s)
                }
                Decoded::Other(Message::Hello(device)) => {
                    learnt |= self.learn_device(&device);
                    self.w.write_event(&TimedEvent {
                        t: self.chunk_t,
                        event: SessionEvent::Hello { device },
                    })
                }
                Decoded::Other(_) => continue,
            };
            count(sh, r);
        }
        learnt
    }
}

fn count(sh: &Shared, r: Result<usize, RecordingError>) {
    match r {
        Ok(_) => drop(sh.written.fetch_add(1, Ordering::Relaxed)),
        Err(e) => sh.fail(&e),
    }
}

fn writer_loop(st: &mut WriterState, rx: &Receiver<Record>, sh: &Shared) {
    let mut last_flush = Instant::now();
    let mut last_sync = Instant::now();
    loop {
        match rx.recv_timeout(FLUSH_INTERVAL) {
            Ok(Record::Stop) | Err(RecvTimeoutError::Disconnected) => return,
            Err(RecvTimeoutError::Timeout) => {}
            Ok(r) => st.write(r, sh),
        }
        if last_flush.elapsed() >= FLUSH_INTERVAL {
            let sync = last_sync.elapsed() >= SYNC_INTERVAL;
            if let Err(e) = st.w.flush(sync) {
                sh.fail(&e);
            }
            last_flush = Instant::now();
            if sync {
                last_sync = last_flush;
            }
        }
    }
}

fn finish(w: SessionWriter, sh: &Shared) {
    let st = sh.status();
    let summary = SessionSummary {
        written: st.written,
        dropped: st.dropped,
        bytes: st.bytes,
        duration_s: st.elapsed.as_secs_f64(),
        last_error: st.last_error,
    };
    if let Err(e) = w.finish(&summary) {
        sh.fail(&e);
    }
    sh.running.store(false, Ordering::Relaxed);
}
