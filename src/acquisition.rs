//! Acquisition: byte sources (serial port, UDP socket, simulator, replay) behind one trait, the
//! named thread that owns the source and runs a [`Decoder`] over it, the per-board routing and
//! clock fit of wireless boards, and the per-sensor/per-link health accounting shared by the
//! TUI and the headless monitor.
//!
//! Owns: opening/reopening ports, reconnect policy, host receive time and the device→host clock
//! mapping. Must not touch the terminal or the UI, and must not parse bytes itself (that is
//! [`crate::protocol`]). Everything leaves this module as [`Event`]s on one channel; commands
//! come back on a second one. See `docs/ACQUISITION.md`.

pub mod allow;
pub mod boards;
pub mod chunks;
pub mod clock_fit;
pub mod decoded;
pub mod health;
pub mod intake;
pub mod multi;
pub mod source;
mod thread;
pub mod timebase;
pub mod udp;

use std::path::PathBuf;
use std::sync::mpsc::{SendError, Sender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::protocol::{Decoder, LinkStats, Message, Sample};

pub use chunks::ChunkDecoder;
pub use decoded::Decoded;
pub use source::{Connector, LinkError, OpenError, SerialConnector, Source};

/// Baud rate that erases an Arduino Due's flash when a port is opened at it ("1200 bps touch").
pub const ERASING_BAUD: u32 = 1200;
/// Default baud rate (the Due programming port; the native port ignores it).
pub const DEFAULT_BAUD: u32 = 115_200;
/// Default read timeout: short enough to react to commands, long enough not to spin.
pub const DEFAULT_READ_TIMEOUT: Duration = Duration::from_millis(50);
/// Default pause between attempts to reopen a lost port.
pub const DEFAULT_RECONNECT_INTERVAL: Duration = Duration::from_millis(250);
/// Default period of [`Event::Stats`].
pub const DEFAULT_STATS_INTERVAL: Duration = Duration::from_millis(100);
/// Name of the acquisition thread (shows in `top -H`, debuggers and panic messages).
pub const THREAD_NAME: &str = "armcap-acq";

/// A decoded sample with the host time it is attributed to.
#[derive(Clone, Debug, PartialEq)]
pub struct TimedSample {
    /// Seconds since [`AcquisitionSettings::epoch`] (monotonic). For protocols with a device
    /// clock this is the device time mapped to host time (see [`timebase`]), else receive time.
    pub host_time_s: f64,
    /// The sample exactly as decoded.
    pub sample: Sample,
}

/// State of the link to the device.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LinkState {
    /// Trying to open the source for the first time.
    Connecting,
    /// The source is open; `path` is what was actually opened (symlinks resolved).
    Connected {
        /// Resolved path or description of the source.
        path: String,
    },
    /// The source was lost or cannot be opened; the thread keeps retrying.
    Disconnected {
        /// Human-readable cause, suitable for the status bar.
        reason: String,
    },
    /// The source ended for good (a finite replay) or the thread was shut down.
    Stopped,
}

impl LinkState {
    /// Short lowercase name for JSON and the status bar.
    pub fn name(&self) -> &'static str {
        match self {
            LinkState::Connecting => "connecting",
            LinkState::Connected { .. } => "connected",
            LinkState::Disconnected { .. } => "disconnected",
            LinkState::Stopped => "stopped",
        }
    }
}

/// Periodic link report: cumulative decoder counters across reconnects, plus link state.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LinkSnapshot {
    /// Current state.
    pub state: LinkState,
    /// Decoder counters, cumulative since the thread started (not reset by reconnects).
    pub stats: LinkStats,
    /// Successful reopenings after a loss (the first connection is not a reconnect).
    pub reconnects: u64,
    /// True while paused (bytes are still drained and counted, samples are not forwarded).
    pub paused: bool,
    /// Protocol of the current decoder (`auto` while sniffing).
    pub protocol: crate::protocol::Protocol,
}

/// What the acquisition thread tells the app, all on one channel.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A decoded sample (every one is sent: the recorder needs them all).
    Sample(TimedSample),
    /// The link changed state.
    Link(LinkState),
    /// A non-sample message: HELLO, STATUS, LOG, PONG, chatter or a decode problem.
    Device(Message),
    /// Periodic counters (every [`AcquisitionSettings::stats_interval`] and on state changes).
    Stats(LinkSnapshot),
    /// From here on every chunk read is copied to the capture sink ([`Command::StartCapture`]),
    /// the first copied chunk being an empty one at `t_s`.
    CaptureStarted {
        /// Host time of the capture's start, s.
        t_s: f64,
    },
    /// The capture ended ([`Command::StopCapture`]); nothing more is copied.
    CaptureStopped,
    /// Every board of a link that carries several (UDP, an ESP-NOW dongle), with what the UDP
    /// socket dropped; sent with [`Event::Stats`] once the link has carried a board's frame.
    Boards(Box<boards::BoardsReport>),
}

/// Where the acquisition thread copies every chunk it reads while a capture runs (the recorder's
/// raw stream). Must never block: a slow sink drops and counts, it does not stall the port.
pub trait RawSink: Send + Sync {
    /// One chunk read at host time `t_s`; an empty chunk marks a (re)connection.
    fn raw(&self, t_s: f64, bytes: &[u8]);
}

/// A shared [`RawSink`] to hand to the acquisition thread.
#[derive(Clone)]
pub struct CaptureSink(pub std::sync::Arc<dyn RawSink>);

impl CaptureSink {
    /// Copy one chunk.
    pub fn raw(&self, t_s: f64, bytes: &[u8]) {
        self.0.raw(t_s, bytes);
    }
}

impl std::fmt::Debug for CaptureSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("CaptureSink")
    }
}

impl PartialEq for CaptureSink {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl Eq for CaptureSink {}

/// What the app asks of the acquisition thread.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Command {
    /// Stop forwarding samples (the port is still drained: a Due blocks if the host stops reading).
    Pause,
    /// Forward samples again.
    Resume,
    /// Close the source and open it again now.
    Reconnect,
    /// Close the source and end the thread.
    Shutdown,
    /// Write these bytes to the device (e.g. an encoded host→device frame).
    Send(Vec<u8>),
    /// Copy every chunk read from now on to this sink (answered by [`Event::CaptureStarted`]).
    StartCapture(CaptureSink),
    /// Stop copying (answered by [`Event::CaptureStopped`] if a capture ran).
    StopCapture,
}

/// Where bytes come from.
pub enum PortSpec {
    /// A serial device path (symlinks such as `/dev/serial/by-id/…` are re-resolved on each open).
    Serial(PathBuf),
    /// Any other byte source (simulator, replay, test double).
    Custom(Box<dyn Connector>),
}

impl std::fmt::Debug for PortSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PortSpec::Serial(p) => f.debug_tuple("Serial").field(p).finish(),
            PortSpec::Custom(c) => f.debug_tuple("Custom").field(&c.describe()).finish(),
        }
    }
}

/// Makes a fresh decoder for each connection (partial frames never survive a reconnect).
pub type DecoderFactory = Box<dyn Fn() -> Box<dyn Decoder> + Send>;

/// Everything the acquisition thread needs.
pub struct AcquisitionSettings {
    /// The byte source.
    pub port: PortSpec,
    /// Serial baud rate (ignored by custom sources). 1200 is refused.
    pub baud: u32,
    /// Decoder for the wire format.
    pub decoder: DecoderFactory,
    /// Serial read timeout (never zero: serialport's default 0 is a busy loop).
    pub read_timeout: Duration,
    /// Pause between reopen attempts while disconnected.
    pub reconnect_interval: Duration,
    /// Period of [`Event::Stats`].
    pub stats_interval: Duration,
    /// Zero of host time: `host_time_s` and health `now_s` are seconds since this instant.
    pub epoch: Instant,
    /// Which boards a multi-board link takes frames from.
    pub boards: boards::BoardSettings,
}

impl AcquisitionSettings {
    /// Defaults for `port`: frame protocol, 115200 baud, 50 ms reads, 250 ms reconnects.
    pub fn new(port: PortSpec) -> Self {
        AcquisitionSettings {
            port,
            baud: DEFAULT_BAUD,
            decoder: Box::new(|| Box::new(crate::protocol::frame::FrameDecoder::new())),
            read_timeout: DEFAULT_READ_TIMEOUT,
            reconnect_interval: DEFAULT_RECONNECT_INTERVAL,
            stats_interval: DEFAULT_STATS_INTERVAL,
            epoch: Instant::now(),
            boards: boards::BoardSettings::default(),
        }
    }
}

/// Why the acquisition thread could not be started.
#[derive(Debug, thiserror::Error)]
pub enum AcquisitionError {
    /// 1200 baud is the Arduino "erase" touch.
    #[error(
        "refusing to open a port at 1200 baud: on an Arduino Due this erases the flash \
         (use 115200 for the programming port; the native port ignores the baud rate)"
    )]
    ErasingBaud,
    /// A zero read timeout would make the reader spin.
    #[error("the serial read timeout must be greater than zero")]
    ZeroTimeout,
    /// The OS refused to start the thread.
    #[error("cannot start the acquisition thread: {0}")]
    Spawn(std::io::Error),
}

/// Not `#[from]`: the message already includes the cause, and `#[from]` would also return it
/// as `source()`, which chain printers (anyhow's `{:#}`) print a second time.
impl From<std::io::Error> for AcquisitionError {
    fn from(e: std::io::Error) -> Self {
        AcquisitionError::Spawn(e)
    }
}

/// Check a baud rate before any port is opened with it.
pub fn check_baud(baud: u32) -> Result<(), AcquisitionError> {
    if baud == ERASING_BAUD {
        Err(AcquisitionError::ErasingBaud)
    } else {
        Ok(())
    }
}

/// The running acquisition thread.
#[derive(Debug)]
pub struct AcquisitionHandle {
    /// Send [`Command`]s here.
    pub commands: Sender<Command>,
    /// The thread; it ends after [`Command::Shutdown`] or when the event receiver is dropped.
    pub join: JoinHandle<()>,
}

impl AcquisitionHandle {
    /// Send one command (fails only if the thread has already ended).
    pub fn send(&self, cmd: Command) -> Result<(), SendError<Command>> {
        self.commands.send(cmd)
    }

    /// Ask the thread to stop and wait for it. A panicked thread is reported as `false`.
    pub fn shutdown(self) -> bool {
        let _ = self.commands.send(Command::Shutdown);
        self.join.join().is_ok()
    }
}

/// Start the named acquisition thread owning the source described by `settings`.
pub fn spawn(
    settings: AcquisitionSettings,
    events: Sender<Event>,
) -> Result<AcquisitionHandle, AcquisitionError> {
    check_baud(settings.baud)?;
    if settings.read_timeout.is_zero() {
        return Err(AcquisitionError::ZeroTimeout);
    }
    let (tx, rx) = std::sync::mpsc::channel();
    let join = std::thread::Builder::new()
        .name(THREAD_NAME.into())
        .spawn(move || thread::run(settings, events, rx))?;
    Ok(AcquisitionHandle { commands: tx, join })
}
