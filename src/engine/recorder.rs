//! The engine's side of a recording: starting the writer, what the session's metadata says,
//! what goes in first (the calibration in force, the host filters' states, the output rate),
//! the markers, a fresh directory for every `r`, and several recordings in flight (a stop not
//! yet confirmed by the acquisition thread while the next one starts).
//!
//! Owns the recording's life cycle as the engine sees it: the bytes reach the writer straight
//! from the acquisition thread (a capture, [`crate::acquisition::Command::StartCapture`]), and
//! [`crate::acquisition::Event::CaptureStarted`] marks where in the event stream they begin, so
//! the states written at that point are exactly those a replay starts from. Must not know file
//! layouts ([`crate::recording::session`]) or threads ([`crate::recording::writer`]).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::{Effects, Engine};
use crate::acquisition::{CaptureSink, ChunkDecoder, Command, RawSink};
use crate::config::Config;
use crate::protocol::{Protocol, decoder_for};
use crate::recording::session::{CalibrationOrigin, SessionEvent, SessionMeta, rfc3339_utc};
use crate::recording::writer::{DEFAULT_QUEUE_RECORDS, Recorder, RecorderStatus, RecorderTx};

/// Directory, relative to the working directory, where `r` puts sessions.
pub const RECORDINGS_DIR: &str = "recordings";
/// Most `-N` suffixes tried for a fresh session name before giving up.
const MAX_NAME_SUFFIX: u32 = 1000;

impl RawSink for RecorderTx {
    fn raw(&self, t_s: f64, bytes: &[u8]) {
        RecorderTx::raw(self, t_s, bytes);
    }
}

/// A recording the engine started.
pub(super) struct ActiveRecording {
    recorder: Recorder,
    tx: RecorderTx,
    dir: PathBuf,
    markers: u32,
    /// The capture has begun: events before it belong to no byte of the recording.
    started: bool,
    /// Its stop was asked for; it closes when the acquisition thread confirms.
    stopping: bool,
}

/// The engine's recordings in the order they were started: at most one active (the newest,
/// unless it is stopping), and those whose stop the acquisition thread has not confirmed yet.
/// `r r r` in quick succession therefore starts, stops and starts again: the second recording
/// begins while the first is still being closed, and the captures' start and stop events are
/// matched to them in order.
#[derive(Default)]
pub(super) struct Recordings {
    open: Vec<ActiveRecording>,
    /// Recordings closed so far, oldest first, with their final writer status.
    closed: Vec<(PathBuf, RecorderStatus)>,
}

impl Recordings {
    /// The recording operator commands and events go to (not stopping).
    pub(super) fn active(&self) -> Option<&ActiveRecording> {
        self.open.last().filter(|r| !r.stopping)
    }

    fn active_mut(&mut self) -> Option<&mut ActiveRecording> {
        self.open.last_mut().filter(|r| !r.stopping)
    }

    /// The newest recording, active or still closing (what the screen shows).
    pub(super) fn newest(&self) -> Option<&ActiveRecording> {
        self.open.last()
    }

    /// The oldest recording whose capture has not begun yet.
    fn first_unstarted_mut(&mut self) -> Option<&mut ActiveRecording> {
        self.open.iter_mut().find(|r| !r.started)
    }
}

impl ActiveRecording {
    /// The session directory.
    pub(super) fn dir(&self) -> &Path {
        &self.dir
    }

    /// The writer's counters.
    pub(super) fn status(&self) -> RecorderStatus {
        self.recorder.status()
    }

    /// Queue one event at session time `t_s` (once the capture has begun).
    pub(super) fn event(&self, t_s: f64, event: SessionEvent) {
        if self.started {
            self.tx.event(t_s, event);
        }
    }

    /// `label`, or `marker N` numbering the unlabelled ones.
    pub(super) fn next_marker_label(&mut self, label: Option<String>) -> String {
        self.markers += 1;
        label
            .filter(|l| !l.trim().is_empty())
            .unwrap_or_else(|| format!("marker {}", self.markers))
    }
}

/// The metadata of a recording by `engine`: its configuration and source, with what it knows
/// now (the device's HELLO, the protocol the decoder locked onto). Times in the files are session times
/// (the clock every `t` that leaves armcap uses), so `start_host_time_s` is 0.
pub fn session_meta(engine: &Engine) -> SessionMeta {
    let (cfg, source) = (&engine.cfg, engine.opts.source_label.as_str());
    let protocol = locked_protocol(cfg, engine.link());
    let mut meta = SessionMeta::new(source, protocol, 0.0);
    meta.sensors = cfg
        .sensor_map()
        .into_iter()
        .map(|(id, s, _)| (id, s))
        .collect();
    meta.segment_lengths_m = cfg.body.segments_m;
    meta.side = cfg.body.side;
    if cfg.body.arms() == crate::kinematics::Arms::Both {
        meta.arms = Some(crate::kinematics::Arms::Both);
        meta.side = crate::kinematics::Side::Right;
        meta.segment_lengths_left_m = Some(cfg.body.left_lengths_m());
    }
    meta.heading = cfg.calibration.heading;
    meta.device = engine.device().cloned();
    meta.config_toml = toml::to_string(cfg).unwrap_or_default();
    meta
}

/// The protocol the live decoder speaks: the configured one, or what `auto` locked onto.
fn locked_protocol(cfg: &Config, link: Option<&crate::acquisition::LinkSnapshot>) -> Protocol {
    if cfg.source.protocol != Protocol::Auto {
        return cfg.source.protocol;
    }
    link.map_or(Protocol::Auto, |l| l.protocol)
}

/// A new, empty directory `DIR/session-<UTC time to the millisecond>` (with `-2`, `-3`, …
/// if that is taken), created here so that two recordings started in the same millisecond —
/// by this process or another — never get the same one.
pub fn fresh_session_dir(parent: &Path) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(parent)?;
    let unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    let stamp: String = rfc3339_utc(unix)
        .chars()
        .filter(char::is_ascii_alphanumeric)
        .take(18)
        .collect();
    for n in 1..MAX_NAME_SUFFIX {
        let name = match n {
            1 => format!("session-{stamp}"),
            n => format!("session-{stamp}-{n}"),
        };
        let dir = parent.join(name);
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::new(
        std::io::ErrorKind::AlreadyExists,
        format!("{MAX_NAME_SUFFIX} sessions named session-{stamp}* exist already"),
    ))
}

impl Engine {
    pub(super) fn start_recording(&mut self, dir: Option<PathBuf>) -> Effects {
        if !self.opts.can_record {
            return Effects::reply(Err(
                "recording needs a live source (a replay is already recorded)".into(),
            ));
        }
        if let Some(r) = self.recordings.active() {
            return Effects::reply(Err(format!("already recording to {}", r.dir.display())));
        }
        let (dir, claimed) = match dir {
            Some(d) => (d, false),
            None => match fresh_session_dir(&self.opts.recordings_dir) {
                Ok(d) => (d, true),
                Err(e) => {
                    let parent = self.opts.recordings_dir.display();
                    return Effects::reply(Err(format!("cannot record in {parent}: {e}")));
                }
            },
        };
        let mut meta = session_meta(self);
        meta.subject = self.subject().map(|p| p.name.clone());
        let protocol = locked_protocol(&self.cfg, self.link.as_ref());
        let decoder = ChunkDecoder::new(Box::new(move || decoder_for(protocol)));
        match Recorder::start_decoding(&dir, meta, DEFAULT_QUEUE_RECORDS, decoder) {
            Ok(recorder) => {
                let tx = recorder.sender();
                let sink = CaptureSink(Arc::new(tx.clone()));
                log::info!("recording to {}", dir.display());
                self.recordings.open.push(ActiveRecording {
                    recorder,
                    tx,
                    dir: dir.clone(),
                    markers: 0,
                    started: false,
                    stopping: false,
                });
                Effects {
                    commands: vec![Command::StartCapture(sink)],
                    reply: Some(Ok(format!("recording to {}", dir.display()))),
                    ..Effects::default()
                }
            }
            Err(e) => {
                if claimed {
                    // The fresh directory is still empty: leave nothing behind.
                    let _ = std::fs::remove_dir(&dir);
                }
                Effects::reply(Err(format!("cannot record: {e}")))
            }
        }
    }

    pub(super) fn stop_recording(&mut self) -> Effects {
        match self.recordings.active_mut() {
            None => Effects::reply(Err("not recording".into())),
            Some(r) => {
                r.stopping = true;
                Effects {
                    commands: vec![Command::StopCapture],
                    reply: Some(Ok(format!("stopping the recording {}", r.dir.display()))),
                    ..Effects::default()
                }
            }
        }
    }

    /// Marker and calibration events go to the active recording.
    pub(super) fn active_recording_mut(&mut self) -> Option<&mut ActiveRecording> {
        self.recordings.active_mut()
    }

    /// The capture began at `t_s`: write what the engine carries into the recording.
    pub(super) fn capture_started(&mut self, t_s: f64) {
        let seeds = self.pipeline.fusion_seeds();
        let heading = self.pipeline.heading_seed();
        let device = self.device.clone();
        let calibration = self.current_calibration().map(Box::new);
        let made_at_s = self.calibrations.current().map(|c| c.at_s);
        let Some(r) = self.recordings.first_unstarted_mut() else {
            return;
        };
        r.started = true;
        let output_rate_hz = match self.sampler.as_ref().map(super::Sampler::sampling) {
            Some(super::Sampling::Grid { rate_hz }) => Some(rate_hz),
            _ => None,
        };
        r.event(
            t_s,
            SessionEvent::Start {
                output_rate_hz,
                fusion: seeds,
                heading,
            },
        );
        r.event(
            t_s,
            SessionEvent::Calibrated {
                origin: CalibrationOrigin::InForce,
                poses: Vec::new(),
                calibration,
                made_at_s,
            },
        );
        // The device may have introduced itself after the metadata was written.
        if let Some(device) = device {
            r.event(t_s, SessionEvent::Hello { device });
        }
    }

    /// The oldest capture ended: flush and close its session.
    pub(super) fn finish_recording(&mut self) -> Option<Result<String, super::EngineError>> {
        if self.recordings.open.is_empty() {
            return None;
        }
        let r = self.recordings.open.remove(0);
        let st = r.recorder.stop();
        self.recordings.closed.push((r.dir.clone(), st.clone()));
        let line = format!(
            "recording stopped: {} ({} records, {} dropped, {:.1} MB)",
            r.dir.display(),
            st.written,
            st.dropped,
            st.bytes as f64 / 1e6
        );
        log::info!("{line}");
        Some(match st.last_error {
            Some(cause) => Err(super::EngineError::RecordingIncomplete {
                dir: r.dir.clone(),
                cause,
            }),
            None => Ok(line),
        })
    }

    /// End everything the engine runs (after the acquisition thread has stopped): recordings
    /// still open are closed. Returns the newest one's final status (older ones, still closing,
    /// say theirs in the log).
    pub fn close(&mut self) -> Option<(PathBuf, RecorderStatus)> {
        let newest = self.recordings.open.pop()?;
        for r in std::mem::take(&mut self.recordings.open) {
            let st = r.recorder.stop();
            log::info!(
                "recording stopped: {} ({} records, {} dropped)",
                r.dir.display(),
                st.written,
                st.dropped
            );
            self.recordings.closed.push((r.dir, st));
        }
        let dir = newest.dir.clone();
        Some((dir, newest.recorder.stop()))
    }

    /// Every recording closed so far (not the one [`Engine::close`] returns), oldest first,
    /// with its final writer status: what a summary of the run names.
    pub fn closed_recordings(&self) -> &[(PathBuf, RecorderStatus)] {
        &self.recordings.closed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquisition::Event;
    use crate::engine::{EngineCommand, EngineOptions};
    use crate::recording::session::Session;

    #[test]
    fn fresh_session_dirs_are_distinct_even_within_one_millisecond() {
        let tmp = tempfile::tempdir().expect("tmp");
        let parent = tmp.path().join("recordings");
        let threads: Vec<_> = (0..4)
            .map(|_| {
                let parent = parent.clone();
                std::thread::spawn(move || {
                    (0..50)
                        .map(|_| fresh_session_dir(&parent).expect("fresh"))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        let mut all: Vec<PathBuf> = threads
            .into_iter()
            .flat_map(|t| t.join().expect("thread"))
            .collect();
        assert!(all.iter().all(|d| d.is_dir()));
        let n = all.len();
        all.sort();
        all.dedup();
        assert_eq!(all.len(), n, "every call got its own directory");
    }

    /// What the acquisition thread does with the engine's commands, answered only later.
    fn captures(fx: Effects, pending: &mut Vec<Event>, t_s: f64) {
        for c in fx.commands {
            match c {
                Command::StartCapture(sink) => {
                    sink.raw(t_s, &[]);
                    pending.push(Event::CaptureStarted { t_s });
                }
                Command::StopCapture => pending.push(Event::CaptureStopped),
                _ => {}
            }
        }
    }

    #[test]
    fn r_r_r_before_the_acquisition_thread_answers_starts_stops_and_starts_again() {
        let tmp = tempfile::tempdir().expect("tmp");
        let opts = EngineOptions {
            can_record: true,
            recordings_dir: tmp.path().join("recordings"),
            ..EngineOptions::default()
        };
        let mut e = Engine::new(&Config::default(), opts);
        let mut pending = Vec::new();
        let mut replies = Vec::new();
        for k in 0..3 {
            let fx = e.on_command(EngineCommand::RecordToggle, f64::from(k) * 1e-3);
            replies.push(fx.reply.clone());
            captures(fx, &mut pending, 0.0);
        }
        assert!(
            replies.iter().all(|r| matches!(r, Some(Ok(_)))),
            "{replies:?}"
        );
        let (first, _) = e
            .recording()
            .map(|(d, s)| (d.to_path_buf(), s))
            .expect("rec");
        for ev in std::mem::take(&mut pending) {
            let fx = e.on_acquisition_event(&ev, 0.01);
            assert!(!matches!(fx.reply, Some(Err(_))), "{:?}", fx.reply);
        }
        assert_eq!(
            e.recording().map(|(d, _)| d.to_path_buf()),
            Some(first.clone())
        );
        let fx = e.on_command(EngineCommand::RecordToggle, 0.02);
        captures(fx, &mut pending, 0.02);
        for ev in std::mem::take(&mut pending) {
            e.on_acquisition_event(&ev, 0.03);
        }
        assert!(e.recording().is_none());
        let mut dirs: Vec<_> = std::fs::read_dir(tmp.path().join("recordings"))
            .expect("ls")
            .map(|d| d.expect("entry").path())
            .collect();
        dirs.sort();
        assert_eq!(dirs.len(), 2, "{dirs:?}");
        for d in &dirs {
            let s = Session::open(d).expect("a session");
            assert!(s.summary.is_some(), "{}: closed cleanly", d.display());
            let kinds: Vec<_> = s
                .events()
                .expect("events")
                .iter()
                .map(|t| serde_json::to_value(&t.event).expect("json")["kind"].clone())
                .collect();
            assert_eq!(kinds[0], "start", "{}: {kinds:?}", d.display());
        }
    }
}
