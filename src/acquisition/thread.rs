//! The acquisition thread's loop: connect, drain, decode, forward, and reconnect after a loss.
//!
//! Owns the source while it is open, the decoder of the current connection and the counters
//! carried across connections. Never panics on I/O or input: every failure becomes an
//! [`Event`]. Must not block on anything but the source's read timeout and the command channel.

use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::time::{Duration, Instant};

use super::chunks::ChunkDecoder;
use super::decoded::Decoded;
use super::source::{Connection, Connector, LinkError, OpenError, SerialConnector, Source};
use super::{AcquisitionSettings, CaptureSink, Command, Event, LinkSnapshot, LinkState};
use super::{PortSpec, TimedSample};
use crate::protocol::{LinkStats, Message};

/// Read buffer size, bytes (a Due native port can deliver ~850 kB/s).
const READ_BUF: usize = 4096;
/// Sent on connect and then every [`WAKE_INTERVAL`] until the first sample: the stock
/// i2cdevlib sketches wait for any byte before they start, and our firmware ignores an empty
/// frame (a lone delimiter).
const WAKE_BYTE: u8 = 0x00;
/// How often to repeat [`WAKE_BYTE`] while no sample has arrived (a board that resets on open
/// misses the first one while it boots).
const WAKE_INTERVAL: Duration = Duration::from_secs(1);

/// How a connection ended.
enum Ending {
    /// The app asked to stop (or dropped its receiver).
    Shutdown,
    /// Reopen now (user request).
    Reconnect,
    /// The link failed; reopen after the interval.
    Lost(String),
    /// A finite source ran out.
    Ended,
}

/// Entry point of the named thread.
pub(super) fn run(
    settings: AcquisitionSettings,
    events: Sender<Event>,
    commands: Receiver<Command>,
) {
    let mut w = Worker::new(settings, events, commands);
    w.main_loop();
}

struct Worker {
    connector: Box<dyn Connector>,
    chunks: ChunkDecoder,
    /// Counters of decoders of earlier connections.
    base: LinkStats,
    reconnects: u64,
    ever_connected: bool,
    state: LinkState,
    paused: bool,
    /// False once the app's receiver is gone.
    app_alive: bool,
    events: Sender<Event>,
    commands: Receiver<Command>,
    epoch: Instant,
    reconnect_interval: Duration,
    stats_interval: Duration,
    last_stats: Instant,
    decoded: Vec<Decoded>,
    /// Where every chunk read is copied while a capture (recording) runs.
    capture: Option<CaptureSink>,
    /// A sample arrived on the current connection (stop sending wake bytes).
    sample_seen: bool,
    /// What the current source took in and dropped (a UDP socket), as of its last read.
    intake: Option<crate::acquisition::intake::IntakeStats>,
    /// Host → device bytes due (reused buffer).
    due: Vec<u8>,
}

impl Worker {
    fn new(s: AcquisitionSettings, events: Sender<Event>, commands: Receiver<Command>) -> Self {
        let connector: Box<dyn Connector> = match s.port {
            PortSpec::Serial(path) => Box::new(SerialConnector {
                path,
                baud: s.baud,
                read_timeout: s.read_timeout,
            }),
            PortSpec::Custom(c) => c,
        };
        Worker {
            connector,
            chunks: ChunkDecoder::with_boards(s.decoder, s.boards),
            base: LinkStats::default(),
            reconnects: 0,
            ever_connected: false,
            state: LinkState::Connecting,
            paused: false,
            app_alive: true,
            events,
            commands,
            epoch: s.epoch,
            reconnect_interval: s.reconnect_interval,
            stats_interval: s.stats_interval,
            last_stats: Instant::now(),
            decoded: Vec::new(),
            capture: None,
            sample_seen: false,
            intake: None,
            due: Vec::new(),
        }
    }

    fn main_loop(&mut self) {
        self.emit(Event::Link(LinkState::Connecting));
        while let Some(conn) = self.connect() {
            let ending = self.serve(conn);
            match ending {
                Ending::Shutdown => break,
                Ending::Reconnect => self.set_state(LinkState::Disconnected {
                    reason: "reconnect requested".into(),
                }),
                Ending::Lost(reason) => {
                    self.set_state(LinkState::Disconnected { reason });
                    if self.wait(self.reconnect_interval) {
                        break;
                    }
                }
                Ending::Ended => {
                    self.set_state(LinkState::Stopped);
                    if self.wait_while_stopped() {
                        break;
                    }
                }
            }
        }
        self.set_state(LinkState::Stopped);
    }

    /// Open the source, retrying every interval; `None` on shutdown.
    fn connect(&mut self) -> Option<Connection> {
        loop {
            if !self.app_alive {
                return None;
            }
            match self.connector.connect() {
                Ok(conn) => {
                    self.start_connection(&conn.path);
                    return Some(conn);
                }
                Err(OpenError::Ended) => {
                    self.set_state(LinkState::Stopped);
                    if self.wait_while_stopped() {
                        return None;
                    }
                }
                Err(e) if e.is_permanent() => {
                    // Retrying cannot help: say why once and wait for a reconnect command. The
                    // reason and `Stopped` go out back to back (no report between), which is
                    // how the event log tells this from a failure that is retried.
                    self.state = LinkState::Disconnected {
                        reason: e.to_string(),
                    };
                    self.emit(Event::Link(self.state.clone()));
                    self.set_state(LinkState::Stopped);
                    if self.wait_while_stopped() {
                        return None;
                    }
                }
                Err(e) => {
                    self.set_state(LinkState::Disconnected {
                        reason: e.to_string(),
                    });
                    if self.wait(self.reconnect_interval) {
                        return None;
                    }
                }
            }
        }
    }

    /// Fresh decoder and timebase per connection; counters carried over.
    fn start_connection(&mut self, path: &str) {
        let old = self.chunks.restart();
        if self.ever_connected {
            self.base = self.base.plus(old);
            self.reconnects += 1;
        }
        self.ever_connected = true;
        if let Some(c) = &self.capture {
            c.raw(self.now_s(), &[]); // the replay decoder starts fresh here too
        }
        self.sample_seen = false;
        self.set_state(LinkState::Connected { path: path.into() });
    }

    /// Drain the open source until it fails or a command ends it.
    fn serve(&mut self, mut conn: Connection) -> Ending {
        let mut buf = vec![0u8; READ_BUF];
        let mut last_wake: Option<Instant> = None;
        loop {
            if let Some(end) = self.poll_commands(conn.source.as_mut()) {
                return end;
            }
            if !self.sample_seen && last_wake.is_none_or(|t| t.elapsed() >= WAKE_INTERVAL) {
                // Best effort: a failing link shows up on the next read.
                let _ = conn.source.write(&[WAKE_BYTE]);
                last_wake = Some(Instant::now());
            }
            match conn.source.read(&mut buf) {
                Ok(n) => self.ingest(&buf[..n.min(buf.len())]),
                Err(LinkError::Ended) => return Ending::Ended,
                Err(e) => return Ending::Lost(e.to_string()),
            }
            if let Some(end) = self.send_due(conn.source.as_mut()) {
                return end;
            }
            if self.last_stats.elapsed() >= self.stats_interval {
                self.intake = conn.source.intake();
            }
            self.maybe_stats();
            if !self.app_alive {
                return Ending::Shutdown;
            }
        }
    }

    /// Write what the board layer wants sent by now (PINGs to every board of the link).
    fn send_due(&mut self, source: &mut dyn Source) -> Option<Ending> {
        let mut due = std::mem::take(&mut self.due);
        due.clear();
        self.chunks.outgoing(self.now_s(), &mut due);
        let end = match (due.is_empty(), source.write(&due)) {
            (true, _) | (false, Ok(()) | Err(LinkError::WriteTimedOut)) => None,
            (false, Err(e)) => Some(Ending::Lost(e.to_string())),
        };
        self.due = due;
        end
    }

    /// Handle queued commands; `Some` if one ends the connection.
    fn poll_commands(&mut self, source: &mut dyn Source) -> Option<Ending> {
        loop {
            match self.commands.try_recv() {
                Ok(Command::Send(bytes)) => match source.write(&self.chunks.address(&bytes)) {
                    Ok(()) => {}
                    Err(LinkError::WriteTimedOut) => self.emit(Event::Device(Message::Chatter(
                        "host→device write timed out (is the device reading?)".into(),
                    ))),
                    Err(e) => return Some(Ending::Lost(e.to_string())),
                },
                Ok(Command::Reconnect) => return Some(Ending::Reconnect),
                Ok(Command::Shutdown) | Err(TryRecvError::Disconnected) => {
                    return Some(Ending::Shutdown);
                }
                Ok(other) => self.apply_flag(other),
                Err(TryRecvError::Empty) => return None,
            }
        }
    }

    /// Commands that change state without ending a connection: pause, resume, capture.
    fn apply_flag(&mut self, cmd: Command) {
        let paused = match cmd {
            Command::Pause => true,
            Command::Resume => false,
            Command::StartCapture(sink) => return self.start_capture(sink),
            Command::StopCapture => {
                if self.capture.take().is_some() {
                    self.emit(Event::CaptureStopped);
                }
                return;
            }
            _ => return,
        };
        if paused != self.paused {
            self.paused = paused;
            self.send_stats();
        }
    }

    /// Copy every chunk from now on to `sink`, starting with an empty one (decoding of the copy
    /// starts fresh there), and say so in the event stream: every event before
    /// [`Event::CaptureStarted`] came from bytes before the copy, every one after from bytes in it.
    fn start_capture(&mut self, sink: CaptureSink) {
        let t_s = self.now_s();
        sink.raw(t_s, &[]);
        self.capture = Some(sink);
        self.emit(Event::CaptureStarted { t_s });
    }

    fn now_s(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    /// Decode bytes and forward what they contain.
    fn ingest(&mut self, bytes: &[u8]) {
        if bytes.is_empty() {
            return;
        }
        let rx_s = self.now_s();
        if let Some(c) = &self.capture {
            c.raw(rx_s, bytes);
        }
        let mut decoded = std::mem::take(&mut self.decoded);
        self.chunks.feed(rx_s, bytes, &mut decoded);
        for d in decoded.drain(..) {
            match d {
                Decoded::Sample(host_time_s, sample) => {
                    self.sample_seen = true;
                    if !self.paused {
                        self.emit(Event::Sample(TimedSample {
                            host_time_s,
                            sample,
                        }));
                    }
                }
                Decoded::Other(other) => self.emit(Event::Device(other)),
            }
        }
        self.decoded = decoded;
    }

    /// Wait up to `d` while serving commands; `true` if the thread must stop.
    fn wait(&mut self, d: Duration) -> bool {
        let until = Instant::now() + d;
        loop {
            self.maybe_stats();
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() || !self.app_alive {
                return !self.app_alive;
            }
            match self.commands.recv_timeout(left.min(self.stats_interval)) {
                Ok(Command::Shutdown) | Err(RecvTimeoutError::Disconnected) => return true,
                Ok(Command::Reconnect) => return false,
                Ok(Command::Send(_)) => self.emit(Event::Device(Message::Chatter(
                    "not connected: host→device bytes dropped".into(),
                ))),
                Ok(other) => self.apply_flag(other),
                Err(RecvTimeoutError::Timeout) => {}
            }
        }
    }

    /// After a finite source ended: idle until Reconnect (replay again) or Shutdown.
    fn wait_while_stopped(&mut self) -> bool {
        loop {
            self.maybe_stats(); // also notices an app that went away
            if !self.app_alive {
                return true;
            }
            match self.commands.recv_timeout(self.stats_interval) {
                Ok(Command::Reconnect) => return false,
                Ok(Command::Shutdown) | Err(RecvTimeoutError::Disconnected) => return true,
                Ok(other) => self.apply_flag(other),
                Err(RecvTimeoutError::Timeout) => {}
            }
        }
    }

    fn set_state(&mut self, state: LinkState) {
        if state != self.state {
            self.state = state.clone();
            self.emit(Event::Link(state));
            self.send_stats();
        }
    }

    fn maybe_stats(&mut self) {
        if self.last_stats.elapsed() >= self.stats_interval {
            self.send_stats();
        }
    }

    fn send_stats(&mut self) {
        self.last_stats = Instant::now();
        let snap = LinkSnapshot {
            state: self.state.clone(),
            stats: self.base.plus(self.chunks.stats()),
            reconnects: self.reconnects,
            paused: self.paused,
            protocol: self.chunks.protocol(),
        };
        self.emit(Event::Stats(snap));
        let boards = self.chunks.boards(self.now_s());
        if boards.is_some() || self.intake.is_some() {
            let mut report = boards.unwrap_or_default();
            report.intake = self.intake.clone();
            self.emit(Event::Boards(Box::new(report)));
        }
    }

    fn emit(&mut self, ev: Event) {
        if self.app_alive && self.events.send(ev).is_err() {
            self.app_alive = false;
        }
    }
}
