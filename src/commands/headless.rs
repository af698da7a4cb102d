//! `armcap monitor --headless` and `armcap record`: the session engine without a screen. One
//! JSON object per line on stdout, once a second and once more at exit
//! ([`crate::engine::status`]); operator commands one per line on stdin
//! ([`crate::engine::command`]); replies, link changes and the log on stderr.
//!
//! Owns the loop: pump the engine, read stdin, print reports, stop on `quit`, `--duration`,
//! SIGINT/SIGTERM/SIGHUP, the end of a replay, or an acquisition thread that died. Must not
//! touch the terminal UI.

use std::cell::RefCell;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::{Duration, Instant};

use anyhow::Context;

use super::args::MonitorArgs;
use crate::acquisition::LinkState;
use crate::config::Config;
use crate::engine::command::{Line, parse_line, with_stdin_commands};
use crate::engine::driver::Driver;
use crate::engine::{Effects, EngineCommand};
use crate::recording::writer::RecorderStatus;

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

/// A logger printing `armcap: message` to stderr (the headless monitor's log pane), key hints
/// said as stdin commands. What the loop's own thread logs during an engine step is held
/// back ([`holding_log`]) so that a reply saying the same is printed once.
struct StderrLog;

thread_local! {
    /// Lines this thread logged while [`holding_log`] runs.
    static HELD: RefCell<Option<Vec<String>>> = const { RefCell::new(None) };
}

impl log::Log for StderrLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Info
    }
    fn log(&self, r: &log::Record) {
        if !self.enabled(r.metadata()) {
            return;
        }
        let line = r.args().to_string();
        let unheld = HELD.with(|h| match h.borrow_mut().as_mut() {
            Some(held) => {
                held.push(line);
                None
            }
            None => Some(line),
        });
        if let Some(line) = unheld {
            say(&line);
        }
    }
    fn flush(&self) {}
}

/// One stderr line, its key hints said as stdin commands.
fn say(line: &str) {
    eprintln!("armcap: {}", with_stdin_commands(line));
}

/// Run `f` with what this thread logs held back; returns its result and those lines.
fn holding_log<T>(f: impl FnOnce() -> T) -> (T, Vec<String>) {
    HELD.with(|h| *h.borrow_mut() = Some(Vec::new()));
    let out = f();
    let held = HELD.with(|h| h.borrow_mut().take()).unwrap_or_default();
    (out, held)
}

/// True if the log line `line` says what the reply `reply` says (the engine logs most of its
/// replies, some behind a topic: `calibration: nothing to undo`).
fn says_the_reply(line: &str, reply: &str) -> bool {
    line == reply || line.strip_suffix(reply).is_some_and(|l| l.ends_with(": "))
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
        let (fx, held) = holding_log(|| {
            h.driver.command(EngineCommand::RecordStart {
                dir: Some(dir.clone()),
            })
        });
        if let Some(Err(e)) = fx.reply {
            anyhow::bail!("{e}");
        }
        h.effects(fx, held);
    }
    let looped = h.run(stdin.as_ref(), &mut out, &stop);
    let (clean, closed) = h.driver.shutdown(DRAIN_TIMEOUT);
    h.observe_link();
    let last = h.write_line(&mut out);
    if let Some((dir, _)) = &closed
        && !h.connected_once
    {
        h.discard_empty(dir, opts.record_dir_existed);
    }
    if let Some(line) = h.recorded_line(closed) {
        let _ = writeln!(out, "{line}");
    }
    looped?;
    last?;
    if !clean {
        anyhow::bail!("the acquisition thread failed");
    }
    h.verdict()
}

/// The first of `DIR-2`, `DIR-3`, … that does not exist yet (`None` when `dir` has no name).
fn next_beside(dir: &Path) -> Option<PathBuf> {
    let name = dir.file_name()?.to_string_lossy().into_owned();
    (2..u32::MAX)
        .map(|n| dir.with_file_name(format!("{name}-{n}")))
        .find(|d| !d.exists())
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
    /// That directory (`armcap record -o DIR`).
    record_to: Option<PathBuf>,
    /// Sessions whose write error was already said.
    write_error_warned: std::collections::BTreeSet<PathBuf>,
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
            record_to: opts.record_to.clone(),
            write_error_warned: std::collections::BTreeSet::new(),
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
            let (fx, held) = holding_log(|| self.driver.pump(until));
            self.effects(fx.context("see the messages above")?, held);
            self.observe_link();
            self.warn_absent();
            self.warn_write_error();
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
                        let c = self.in_the_asked_place(c);
                        let (fx, held) = holding_log(|| self.driver.command(c));
                        self.effects(fx, held);
                    }
                    Ok(Line::Quit) => self.quit = true,
                    Ok(Line::Nothing) => {}
                    Err(e) => say(&e),
                },
                Err(TryRecvError::Empty) => return true,
                Err(TryRecvError::Disconnected) => return false,
            }
        }
    }

    /// `record start` without a directory in `armcap record -o DIR` records beside DIR
    /// (`DIR-2`, `DIR-3`, …), not in `recordings/`: the sessions of one run stay together.
    fn in_the_asked_place(&self, c: EngineCommand) -> EngineCommand {
        match (&c, self.record_to.as_deref().and_then(next_beside)) {
            (EngineCommand::RecordStart { dir: None }, Some(dir)) => {
                EngineCommand::RecordStart { dir: Some(dir) }
            }
            _ => c,
        }
    }

    /// Print what an engine step logged (`held`) and its reply, a reply the log already said
    /// once; act on the other effects.
    fn effects(&mut self, fx: Effects, held: Vec<String>) {
        if let Some(cals) = &fx.mag_calibrations {
            super::source::save_mag_calibrations(cals);
        }
        if let Some(p) = &fx.profile {
            super::source::save_subject_profile(p);
        }
        let reply = match &fx.reply {
            Some(Ok(msg)) => Some(msg.clone()),
            Some(Err(e)) => Some(e.to_string()),
            None => None,
        };
        for line in held {
            if !reply.as_deref().is_some_and(|r| says_the_reply(&line, r)) {
                say(&line);
            }
        }
        match fx.reply {
            Some(Ok(msg)) => say(&msg),
            Some(Err(e)) => {
                say(&format!("error: {e}"));
                if matches!(e, crate::engine::EngineError::RecordingIncomplete { .. }) {
                    self.failure = Some(e.to_string());
                }
            }
            None => {}
        }
    }

    /// Say at once, and once per session, that a recording's writes fail (a full disk, its
    /// directory removed): what cannot be written is counted as dropped and the monitor goes on.
    fn warn_write_error(&mut self) {
        let Some((dir, st)) = self.driver.engine().recording() else {
            return;
        };
        let Some(e) = st.last_error else {
            return;
        };
        if self.write_error_warned.insert(dir.to_path_buf()) {
            say(&format!(
                "error: recording {}: {e}: what cannot be written from now on is counted as \
                 dropped; acquisition goes on (`record stop` or `quit` to end)",
                dir.display()
            ));
        }
    }

    /// The last stdout line of a run that recorded: the newest session (`closed`, still open
    /// at the end, or the last one stopped) with its counts, and every session of the run.
    fn recorded_line(&mut self, closed: Option<(PathBuf, RecorderStatus)>) -> Option<String> {
        let mut all = self.driver.engine().closed_recordings().to_vec();
        all.extend(closed);
        let (dir, st) = all.last()?;
        if let Some(e) = &st.last_error {
            self.failure = Some(format!("{}: recording incomplete: {e}", dir.display()));
        }
        let sessions: Vec<_> = all
            .iter()
            .map(|(d, s)| {
                serde_json::json!({
                    "dir": d.display().to_string(),
                    "written": s.written,
                    "dropped": s.dropped,
                    "bytes": s.bytes,
                    "error": s.last_error,
                })
            })
            .collect();
        let line = serde_json::json!({
            "recorded": dir.display().to_string(),
            "written": st.written,
            "dropped": st.dropped,
            "bytes": st.bytes,
            "error": st.last_error,
            "removed": self.discarded.is_some(),
            "sessions": sessions,
        });
        Some(line.to_string())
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
        // The engine's event log has said it (`link: …`) already.
        match &link.state {
            LinkState::Connected { .. } => self.connected_once = true,
            LinkState::Disconnected { reason } => self.last_disconnect = Some(reason.clone()),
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
        // A replay is connected to its recording from the start (an empty one is refused
        // before it begins), even when its link is already stopped at the first look.
        let replay = matches!(self.driver, Driver::Replay(_));
        if !self.connected_once && !replay {
            let reason = self
                .last_disconnect
                .clone()
                .or_else(|| {
                    self.driver
                        .engine()
                        .last_disconnect_reason()
                        .map(str::to_string)
                })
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
