//! `armcap monitor --headless` and `armcap record`: the session engine without a screen. One
//! JSON object per line on stdout, once a second and once more at exit
//! ([`crate::engine::status`]); operator commands one per line on stdin
//! ([`crate::engine::command`]); replies, link changes and the log on stderr.
//!
//! Owns the loop: pump the engine, read stdin, print reports, stop on `quit`, `--duration`,
//! SIGINT/SIGTERM/SIGHUP, the end of a replay, or an acquisition thread that died. Must not
//! touch the terminal UI.

use std::io::{BufRead, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::{Duration, Instant};

use anyhow::Context;

use super::args::MonitorArgs;
use crate::acquisition::LinkState;
use crate::config::Config;
use crate::engine::command::{Line, parse_line};
use crate::engine::driver::Driver;
use crate::engine::{Effects, EngineCommand};

/// Period of the report lines.
pub const REPORT_INTERVAL: Duration = Duration::from_secs(1);
/// Period of the engine's frame (calibration countdowns, cues, OSC health), as the TUI's.
const FRAME_INTERVAL: Duration = Duration::from_millis(20);
/// Grace period to collect the acquisition thread's last events at exit.
const DRAIN_TIMEOUT: Duration = Duration::from_millis(500);
/// Name of the thread that reads stdin.
const STDIN_THREAD: &str = "armcap-stdin";

/// What the headless loop runs and how it ends.
pub struct HeadlessOptions {
    /// Stop after this many seconds; `None` runs until a signal, `quit`, or a replay's end.
    pub duration_s: Option<f64>,
    /// Read commands from stdin.
    pub stdin_commands: bool,
    /// Start recording into this directory at once (`armcap record`).
    pub record_to: Option<std::path::PathBuf>,
    /// That directory existed before (a session that never connected removes only its files).
    pub record_dir_existed: bool,
}

/// A logger printing `armcap: message` to stderr (the headless monitor's log pane).
struct StderrLog;

impl log::Log for StderrLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Info
    }
    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) {
            eprintln!("armcap: {}", r.args());
        }
    }
    fn flush(&self) {}
}

static STDERR_LOG: StderrLog = StderrLog;

/// Send the log to stderr (once per process; a second call does nothing).
pub fn init_stderr_log() {
    if log::set_logger(&STDERR_LOG).is_ok() {
        log::set_max_level(log::LevelFilter::Info);
    }
}

/// `armcap monitor --headless`.
pub fn run_monitor(args: &MonitorArgs, cfg: &Config) -> anyhow::Result<()> {
    let opts = HeadlessOptions {
        duration_s: args.source.duration,
        stdin_commands: true,
        record_to: None,
        record_dir_existed: false,
    };
    run(args, cfg, &opts)
}

/// Run the engine headless for `args`/`cfg`, printing to stdout.
pub fn run(args: &MonitorArgs, cfg: &Config, opts: &HeadlessOptions) -> anyhow::Result<()> {
    init_stderr_log();
    let stop = signal_flag()?;
    let driver = super::source::start(cfg, args)?;
    let stdin = opts.stdin_commands.then(spawn_stdin).transpose()?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut h = Headless::new(driver, opts);
    if let Some(dir) = &opts.record_to {
        let fx = h.driver.command(EngineCommand::RecordStart {
            dir: Some(dir.clone()),
        });
        if let Some(Err(e)) = fx.reply {
            anyhow::bail!("{e}");
        }
    }
    let looped = h.run(stdin.as_ref(), &mut out, &stop);
    let (clean, closed) = h.driver.shutdown(DRAIN_TIMEOUT);
    h.observe_link();
    let last = h.write_line(&mut out);
    if let Some((dir, st)) = &closed {
        if !h.connected_once {
            h.discard_empty(dir, opts.record_dir_existed);
        }
        let line = serde_json::json!({
            "recorded": dir.display().to_string(),
            "written": st.written,
            "dropped": st.dropped,
            "bytes": st.bytes,
            "error": st.last_error,
            "removed": h.discarded.is_some(),
        });
        let _ = writeln!(out, "{line}");
        if let Some(e) = &st.last_error {
            h.failure = Some(format!("{}: recording incomplete: {e}", dir.display()));
        }
    }
    looped?;
    last?;
    if !clean {
        anyhow::bail!("the acquisition thread failed");
    }
    h.verdict()
}

fn signal_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [
        signal_hook::consts::SIGINT,
        signal_hook::consts::SIGTERM,
        signal_hook::consts::SIGHUP,
    ] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).context("installing signal handler")?;
    }
    Ok(stop)
}

/// Read stdin lines on their own thread (a blocking read never stalls the engine).
fn spawn_stdin() -> anyhow::Result<Receiver<String>> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name(STDIN_THREAD.into())
        .spawn(move || {
            for line in std::io::stdin().lock().lines() {
                let Ok(line) = line else { return };
                if tx.send(line).is_err() {
                    return;
                }
            }
        })
        .context("cannot start the stdin thread")?;
    Ok(rx)
}

/// The headless loop's state.
struct Headless {
    driver: Driver,
    started: Instant,
    deadline: Option<Instant>,
    connected_once: bool,
    last_disconnect: Option<String>,
    last_state: Option<&'static str>,
    quit: bool,
    /// Recording to this directory was asked for on the command line.
    recording_asked: bool,
    failure: Option<String>,
    /// Sensors already warned about as absent.
    warned_absent: std::collections::BTreeSet<u8>,
    /// The empty session removed because the source never connected.
    discarded: Option<String>,
}

impl Headless {
    fn new(driver: Driver, opts: &HeadlessOptions) -> Headless {
        let started = Instant::now();
        Headless {
            driver,
            started,
            deadline: opts
                .duration_s
                .map(|d| crate::cli::values::deadline(started, d)),
            connected_once: false,
            last_disconnect: None,
            last_state: None,
            quit: false,
            recording_asked: opts.record_to.is_some(),
            failure: None,
            warned_absent: std::collections::BTreeSet::new(),
            discarded: None,
        }
    }

    fn run(
        &mut self,
        stdin: Option<&Receiver<String>>,
        out: &mut dyn Write,
        stop: &AtomicBool,
    ) -> anyhow::Result<()> {
        let mut next_report = self.started + REPORT_INTERVAL;
        let mut stdin_open = stdin.is_some();
        loop {
            let mut until = (Instant::now() + FRAME_INTERVAL).min(next_report);
            if let Some(d) = self.deadline {
                until = until.min(d);
            }
            let fx = self.driver.pump(until).context("see the messages above")?;
            self.effects(fx);
            self.observe_link();
            self.warn_absent();
            if let (Some(rx), true) = (stdin, stdin_open) {
                stdin_open = self.read_commands(rx);
            }
            let now = Instant::now();
            let timed_out = self.deadline.is_some_and(|d| now >= d);
            if self.quit || timed_out || stop.load(Ordering::Relaxed) || self.driver.ended() {
                return Ok(());
            }
            if now >= next_report {
                next_report += REPORT_INTERVAL;
                self.write_line(out)?;
            }
        }
    }

    /// Take every line stdin has delivered; `false` once stdin is closed.
    fn read_commands(&mut self, rx: &Receiver<String>) -> bool {
        loop {
            match rx.try_recv() {
                Ok(line) => match parse_line(&line) {
                    Ok(Line::Command(c)) => {
                        let fx = self.driver.command(c);
                        self.effects(fx);
                    }
                    Ok(Line::Quit) => self.quit = true,
                    Ok(Line::Nothing) => {}
                    Err(e) => eprintln!("armcap: {e}"),
                },
                Err(TryRecvError::Empty) => return true,
                Err(TryRecvError::Disconnected) => return false,
            }
        }
    }

    fn effects(&mut self, fx: Effects) {
        if let Some(cals) = &fx.mag_calibrations {
            super::source::save_mag_calibrations(cals);
        }
        if let Some(p) = &fx.profile {
            super::source::save_subject_profile(p);
        }
        match fx.reply {
            Some(Ok(msg)) => eprintln!("armcap: {msg}"),
            Some(Err(e)) => {
                eprintln!("armcap: error: {e}");
                if matches!(e, crate::engine::EngineError::RecordingIncomplete { .. }) {
                    self.failure = Some(e.to_string());
                }
            }
            None => {}
        }
    }

    /// Note link changes (for stderr and the exit verdict).
    fn observe_link(&mut self) {
        let Some(link) = self.driver.engine().link() else {
            return;
        };
        let name = link.state.name();
        if self.last_state == Some(name) {
            return;
        }
        self.last_state = Some(name);
        match &link.state {
            LinkState::Connected { path } => {
                self.connected_once = true;
                eprintln!("armcap: connected to {path}");
            }
            LinkState::Disconnected { reason } => {
                self.last_disconnect = Some(reason.clone());
                eprintln!("armcap: disconnected: {reason}");
            }
            _ => {}
        }
    }

    /// Say once per sensor that a mapped sensor never streamed (and once that it came).
    fn warn_absent(&mut self) {
        let now = self.driver.now_s();
        let absent = self.driver.engine().absent_sensors(now);
        for a in &absent {
            if self.warned_absent.insert(a.id) {
                eprintln!("armcap: warning: {a}");
            }
        }
        let came: Vec<u8> = self
            .warned_absent
            .iter()
            .copied()
            .filter(|id| !absent.iter().any(|a| a.id == *id))
            .collect();
        for id in came {
            self.warned_absent.remove(&id);
            eprintln!("armcap: sensor {id} is streaming now");
        }
    }

    fn write_line(&mut self, out: &mut dyn Write) -> anyhow::Result<()> {
        let now = self.driver.now_s();
        let line = serde_json::to_string(&self.driver.engine().status(now))
            .context("encoding the report")?;
        writeln!(out, "{line}")
            .and_then(|()| out.flush())
            .context("writing to stdout")
    }

    /// A recording of a source that never connected holds nothing: remove it rather than leave
    /// a session that looks like a recording (it is kept if anything is in it).
    fn discard_empty(&mut self, dir: &std::path::Path, dir_existed: bool) {
        match crate::recording::session::remove_empty_session(dir, !dir_existed) {
            Ok(true) => self.discarded = Some(dir.display().to_string()),
            Ok(false) => {}
            Err(e) => eprintln!("armcap: {e}"),
        }
    }

    /// The exit status: a source that never connected, or a recording that failed, is an error.
    fn verdict(&self) -> anyhow::Result<()> {
        if let Some(f) = &self.failure {
            anyhow::bail!("{f}");
        }
        if !self.connected_once {
            let reason = self
                .last_disconnect
                .clone()
                .unwrap_or_else(|| "no connection was made".into());
            let what = if self.recording_asked {
                "nothing was recorded: "
            } else {
                ""
            };
            let removed = self
                .discarded
                .as_ref()
                .map(|d| format!(" (the empty session {d} was removed)"))
                .unwrap_or_default();
            anyhow::bail!("never connected: {what}{reason}{removed}");
        }
        Ok(())
    }
}
