//! The TUI monitor: input and drawing over the session engine. One thread owns the terminal
//! and the [`App`]; the acquisition thread (or a replay) feeds the engine, the input thread
//! reads keys. Draws at most `ui.fps` times a second and only when the view changed.
//!
//! Owns the key → engine-command mapping's last step and the replay controls' keys. Everything
//! else — calibration, recording, streaming — is the engine's ([`crate::engine`]).

use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use ratatui::DefaultTerminal;
use ratatui::crossterm::event::{self, Event as TermEvent};

use super::args::{MonitorArgs, describe_source};
use crate::app::{App, PlaybackView, Request};
use crate::config::Config;
use crate::engine::EngineCommand;
use crate::engine::command::{AssignStep, Switch};
use crate::engine::driver::Driver;
use crate::keymap::{self, Action};
use crate::pipeline::CalibrationRequest;
use crate::{term, ui};

/// Name of the thread that reads the keyboard.
const INPUT_THREAD: &str = "armcap-input";
/// Redraw at least this often even if nothing changed (the log pane, clock-driven ages).
const MAX_IDLE_REDRAW: Duration = Duration::from_secs(1);
/// Time the acquisition thread gets to hand over its last events at exit.
const DRAIN_AT_EXIT: Duration = Duration::from_millis(300);

/// Initialise the global tui-logger once (the log pane's source).
fn init_logging() {
    if tui_logger::init_logger(log::LevelFilter::Debug).is_ok() {
        tui_logger::set_default_level(log::LevelFilter::Info);
    }
}

/// Run the TUI until `q`, Ctrl-C, a shutdown signal or `--duration`.
pub fn run(args: &MonitorArgs, cfg: &Config) -> anyhow::Result<()> {
    term::require_tui_terminal()?;
    let signals = term::SignalFlag::install().context("cannot install signal handlers")?;
    init_logging();
    let driver = super::source::start(cfg, args)?;
    let started = Instant::now();
    let mut app = App::new(cfg, describe_source(cfg, args.replay.as_deref()));
    app.replay = args.replay.is_some();
    let missing = driver.engine().status(0.0).setup.missing_segments;
    if !missing.is_empty() {
        let names: Vec<String> = missing.iter().map(ToString::to_string).collect();
        log::warn!(
            "config: no sensor is mapped to {}: no joint angles ([[sensor]] entries replace the \
             three defaults; map all three)",
            names.join(", ")
        );
    }
    let mut monitor = Monitor {
        app,
        driver,
        deadline: args
            .source
            .duration
            .map(|d| crate::cli::values::deadline(started, d)),
        frame: Duration::from_secs(1) / cfg.ui.fps.max(1),
    };
    let mut terminal = term::init()
        .context("cannot start the terminal UI (no terminal? use `armcap monitor --headless`)")?;
    let looped = monitor.run(&mut terminal, &signals);
    term::restore();
    // The cursor is shown here: on a hung-up terminal, the terminal's drop would try again
    // and print "Failed to show the cursor" to stderr.
    if terminal.show_cursor().is_err() {
        std::mem::forget(terminal);
    }
    let (clean, _) = monitor.driver.shutdown(DRAIN_AT_EXIT);
    if !clean {
        log::error!("the acquisition thread failed");
    }
    // A hang-up makes drawing fail too: the signal is what happened, said once.
    if let Some(sig) = signals.received() {
        anyhow::bail!("stopped by {}", term::signal_name(sig));
    }
    looped.map_err(|e| match terminal_gone(&e) {
        true => anyhow::anyhow!("the terminal went away"),
        false => e,
    })
}

/// True if `e` is the terminal having gone (a hang-up: its reads and writes fail with EIO).
fn terminal_gone(e: &anyhow::Error) -> bool {
    e.chain()
        .filter_map(|c| c.downcast_ref::<std::io::Error>())
        .any(|io| io.raw_os_error() == Some(libc::EIO))
}

/// Everything the UI thread owns.
struct Monitor {
    app: App,
    driver: Driver,
    deadline: Option<Instant>,
    frame: Duration,
}

impl Monitor {
    fn run(
        &mut self,
        terminal: &mut DefaultTerminal,
        signals: &term::SignalFlag,
    ) -> anyhow::Result<()> {
        let input = spawn_input()?;
        let mut next_draw = Instant::now();
        let mut last_drawn: Option<(App, Instant)> = None;
        loop {
            let timeout = next_draw.saturating_duration_since(Instant::now());
            match input.recv_timeout(timeout) {
                Ok(TermEvent::Key(k)) => self.on_key(k),
                Ok(TermEvent::Resize(..)) => last_drawn = None,
                Ok(_) | Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => anyhow::bail!("the terminal went away"),
            }
            let now = Instant::now();
            if now >= next_draw {
                self.on_frame()?;
                let stale = last_drawn.as_ref().is_none_or(|(prev, at)| {
                    !self.app.same_view(prev) || now.duration_since(*at) >= MAX_IDLE_REDRAW
                });
                if stale {
                    terminal
                        .draw(|f| ui::render(f, &self.app))
                        .context("drawing")?;
                    last_drawn = Some((self.app.clone(), now));
                }
                next_draw = (next_draw + self.frame).max(now);
            }
            let timed_out = self.deadline.is_some_and(|d| now >= d);
            if self.app.quit || timed_out || signals.received().is_some() {
                return Ok(());
            }
        }
    }

    fn on_key(&mut self, key: event::KeyEvent) {
        let Some(action) = keymap::action_for(key) else {
            return;
        };
        if let Request::Pipeline(a) = self.app.apply(action) {
            self.app.message = None;
            self.forward_action(a);
        }
    }

    /// Work done once per frame: take what arrived, run the engine's frame, refresh the view.
    fn on_frame(&mut self) -> anyhow::Result<()> {
        let fx = self
            .driver
            .pump(Instant::now())
            .context("see the log above")?;
        if let Some(cals) = &fx.mag_calibrations {
            super::source::save_mag_calibrations(cals);
        }
        if let Some(p) = &fx.profile {
            super::source::save_subject_profile(p);
        }
        if let Some(Err(e)) = fx.reply {
            self.app.message = Some(e.to_string());
        }
        let now_s = self.driver.now_s();
        if let Some(r) = self.driver.replay() {
            let wall = r.wall_s();
            self.app.playback = Some(PlaybackView::of(r.replayer.clock(), wall));
        }
        self.app.refresh(&self.driver.engine().status(now_s));
        Ok(())
    }

    /// Hand an action the view state did not consume to the engine (or the replay).
    fn forward_action(&mut self, a: Action) {
        let cmd = match a {
            Action::StartGuidedCalibration => calibrate(CalibrationRequest::Guided),
            Action::StartTPoseCalibration => calibrate(CalibrationRequest::TPoseOnly),
            Action::StartHeadingReset => calibrate(CalibrationRequest::HeadingReset),
            Action::UndoCalibration => calibrate(CalibrationRequest::Undo),
            Action::Cancel => calibrate(CalibrationRequest::Cancel),
            Action::StartMagCalibration => calibrate(CalibrationRequest::Magnetometer),
            Action::ToggleRecording => EngineCommand::RecordToggle,
            Action::Marker => EngineCommand::Marker { label: None },
            Action::ToggleIdentify => EngineCommand::Identify(Switch::Toggle),
            Action::StartAssignment => EngineCommand::Assign(AssignStep::Start),
            Action::ConfirmAssignment => EngineCommand::Assign(AssignStep::Confirm),
            Action::SaveSubject => EngineCommand::SaveSubject,
            Action::ReplayPause
            | Action::ReplaySpeed { .. }
            | Action::ReplaySeek { .. }
            | Action::ReplayMarker { .. } => return self.replay_action(a),
            _ => return,
        };
        let setup_command = matches!(cmd, EngineCommand::Assign(_) | EngineCommand::SaveSubject);
        let fx = self.driver.command(cmd);
        if let Some(p) = &fx.profile {
            super::source::save_subject_profile(p);
        }
        match fx.reply {
            Some(Err(e)) => {
                log::warn!("{e}");
                self.app.message = Some(e.to_string());
            }
            // Set-up replies say what changed (the assignment learnt, the profile saved).
            Some(Ok(m)) if setup_command => self.app.message = Some(m),
            _ => {}
        }
    }

    fn replay_action(&mut self, a: Action) {
        let Some(r) = self.driver.replay() else {
            self.app.message = Some("replay keys work with --replay DIR".into());
            return;
        };
        let wall = r.wall_s();
        let clock = *r.replayer.clock();
        match a {
            Action::ReplayPause => r.replayer.set_paused(!clock.is_paused(), wall),
            Action::ReplaySpeed { faster } => {
                let s = if faster { 2.0 } else { 0.5 };
                r.replayer.set_speed(clock.speed() * s, wall);
            }
            Action::ReplaySeek { by_s } => {
                r.replayer.seek_by(&mut r.engine, f64::from(by_s), wall);
            }
            Action::ReplayMarker { next } => match r.replayer.marker_from(wall, next) {
                Some(t) => r.replayer.seek(&mut r.engine, t, wall),
                None => self.app.message = Some("no further marker".into()),
            },
            _ => {}
        }
    }
}

fn calibrate(r: CalibrationRequest) -> EngineCommand {
    EngineCommand::Calibrate(r)
}

/// Read terminal events on their own thread: a blocking read can never stall the UI loop (a
/// hung-up terminal makes some reads spin), and the loop still sees signals and data.
fn spawn_input() -> anyhow::Result<Receiver<TermEvent>> {
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .name(INPUT_THREAD.into())
        .spawn(move || {
            while let Ok(ev) = event::read() {
                if tx.send(ev).is_err() {
                    return;
                }
            }
            // A read error means the terminal is gone: dropping `tx` tells the loop.
        })
        .context("cannot start the input thread")?;
    Ok(rx)
}
