//! A live source driving the engine: the acquisition thread's event channel, drained without
//! starving, and the engine's commands sent back. What the TUI, the headless monitor, `record`
//! and the pty tests all run.
//!
//! Owns the drain rule: block once (up to a deadline) for the first event, take everything
//! already queued, then do the frame's work — never `while let Ok(..) = recv_timeout(..)`,
//! which never returns while a smooth stream keeps arriving. Must not touch a terminal or stdin.

use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use std::path::PathBuf;

use super::{Effects, Engine, EngineCommand};
use crate::acquisition::{AcquisitionHandle, Command, Event, LinkState};
use crate::recording::writer::RecorderStatus;

/// Most events taken in one pump before the frame's work is done anyway (bounded latency).
const MAX_EVENTS_PER_PUMP: usize = 20_000;

/// The acquisition thread has gone away.
#[derive(Debug, thiserror::Error)]
#[error("the acquisition thread stopped unexpectedly")]
pub struct AcquisitionGone;

/// An engine fed by a running acquisition thread; `now_s` is seconds since its epoch.
pub struct LiveSession {
    /// The engine.
    pub engine: Engine,
    acq: Option<AcquisitionHandle>,
    rx: Receiver<Event>,
    epoch: Instant,
}

impl LiveSession {
    /// Drive `engine` from the thread `acq`, whose events arrive on `rx`, clock from `epoch`.
    pub fn new(
        engine: Engine,
        acq: AcquisitionHandle,
        rx: Receiver<Event>,
        epoch: Instant,
    ) -> LiveSession {
        LiveSession {
            engine,
            acq: Some(acq),
            rx,
            epoch,
        }
    }

    /// Session time now, s.
    pub fn now_s(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    /// Wait until `until` for an event, take every queued one, then run the engine's frame.
    /// Returns the frame's effects (already sent to the acquisition thread) and what the
    /// command replies said.
    pub fn pump(&mut self, until: Instant) -> Result<Effects, AcquisitionGone> {
        let first = self
            .rx
            .recv_timeout(until.saturating_duration_since(Instant::now()));
        let mut fx = Effects::default();
        match first {
            Ok(ev) => {
                self.take(&ev, &mut fx);
                let queued: Vec<Event> = self.rx.try_iter().take(MAX_EVENTS_PER_PUMP).collect();
                for ev in &queued {
                    self.take(ev, &mut fx);
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return Err(AcquisitionGone),
        }
        let frame = self.engine.on_frame(self.now_s());
        self.apply(frame, &mut fx);
        Ok(fx)
    }

    fn take(&mut self, ev: &Event, fx: &mut Effects) {
        let now = self.now_s();
        let out = self.engine.on_acquisition_event(ev, now);
        self.apply(out, fx);
    }

    /// Run one operator command now.
    pub fn command(&mut self, cmd: EngineCommand) -> Effects {
        let out = self.engine.on_command(cmd, self.now_s());
        let mut fx = Effects::default();
        self.apply(out, &mut fx);
        fx
    }

    /// Send `out`'s commands to the acquisition thread and fold the rest into `fx`.
    fn apply(&mut self, out: Effects, fx: &mut Effects) {
        if let Some(acq) = &self.acq {
            for c in out.commands {
                // A thread that has ended shows up on the next pump.
                let _ = acq.send(c);
            }
        }
        if out.reply.is_some() {
            fx.reply = out.reply;
        }
        if out.mag_calibrations.is_some() {
            fx.mag_calibrations = out.mag_calibrations;
        }
        if out.profile.is_some() {
            fx.profile = out.profile;
        }
    }

    /// Send a command to the acquisition thread (pause, resume, reconnect).
    pub fn send(&self, c: Command) {
        if let Some(acq) = &self.acq {
            let _ = acq.send(c);
        }
    }

    /// Stop the acquisition thread, take its last events (up to `drain`), and close any
    /// recording (its final status is returned). `false` if the thread had panicked.
    pub fn shutdown(&mut self, drain: Duration) -> (bool, Option<(PathBuf, RecorderStatus)>) {
        let Some(acq) = self.acq.take() else {
            return (true, self.engine.close());
        };
        let _ = acq.commands.send(Command::Shutdown);
        let until = Instant::now() + drain;
        let mut fx = Effects::default();
        // Bounded by the deadline even if the thread kept sending. The thread reports
        // `stopped` because we asked it to: the link state shown stays the one before.
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            match self.rx.recv_timeout(left) {
                Ok(Event::Link(LinkState::Stopped)) => {}
                Ok(Event::Stats(mut snap)) => {
                    if snap.state == LinkState::Stopped
                        && let Some(prev) = self.engine.link()
                    {
                        snap.state = prev.state.clone();
                    }
                    self.take(&Event::Stats(snap), &mut fx);
                }
                Ok(ev) => self.take(&ev, &mut fx),
                Err(_) => break,
            }
        }
        let ok = acq.join.join().is_ok();
        (ok, self.engine.close())
    }
}

impl Drop for LiveSession {
    fn drop(&mut self) {
        if let Some(acq) = self.acq.take() {
            let _ = acq.shutdown();
        }
    }
}
