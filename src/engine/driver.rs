//! What a front-end runs: the engine fed either live (the acquisition thread, [`LiveSession`])
//! or from a recording ([`Replayer`] on the wall clock). The TUI and the headless monitor loop
//! over a [`Driver`] and never care which.
//!
//! Owns the clock a front-end reads (`now_s`: session time — the acquisition epoch live, the
//! playhead in replay) and the replay controls. Must not touch a terminal or stdin.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::live::{AcquisitionGone, LiveSession};
use super::replay::Replayer;
use super::{Effects, Engine, EngineCommand};
use crate::pipeline::CalibrationRequest;
use crate::recording::writer::RecorderStatus;

/// Why the magnetometer calibration is refused in a replay: it turns the sensors live and
/// saves what it finds for the sensors on the desk, and a recording ends before it can finish.
const MAG_IN_REPLAY: &str = "the magnetometer calibration needs the live sensors (turn each \
     one in all directions while it runs): start it on a live source, not in a replay";

/// A replay and the wall clock its playhead runs on.
pub struct ReplayDrive {
    /// The engine.
    pub engine: Engine,
    /// The recording's cursor and playhead.
    pub replayer: Replayer,
    wall: Instant,
}

impl ReplayDrive {
    /// Start replaying into `engine` now.
    pub fn new(mut engine: Engine, mut replayer: Replayer) -> ReplayDrive {
        replayer.begin(&mut engine, 0.0);
        ReplayDrive {
            engine,
            replayer,
            wall: Instant::now(),
        }
    }

    /// Seconds on the replay's wall clock.
    pub fn wall_s(&self) -> f64 {
        self.wall.elapsed().as_secs_f64()
    }
}

/// A live or replayed session.
pub enum Driver {
    /// The acquisition thread.
    Live(Box<LiveSession>),
    /// A recording.
    Replay(Box<ReplayDrive>),
}

impl Driver {
    /// The engine.
    pub fn engine(&self) -> &Engine {
        match self {
            Driver::Live(l) => &l.engine,
            Driver::Replay(r) => &r.engine,
        }
    }

    /// Session time now, s.
    pub fn now_s(&self) -> f64 {
        match self {
            Driver::Live(l) => l.now_s(),
            Driver::Replay(r) => r.replayer.clock().position(r.wall_s()),
        }
    }

    /// Take what arrived (waiting until `until` at most for the first event live; a replay
    /// sleeps until then), then run the engine's frame.
    pub fn pump(&mut self, until: Instant) -> Result<Effects, AcquisitionGone> {
        match self {
            Driver::Live(l) => l.pump(until),
            Driver::Replay(r) => {
                std::thread::sleep(until.saturating_duration_since(Instant::now()));
                let wall = r.wall_s();
                let pos = r.replayer.pump(&mut r.engine, wall);
                Ok(r.engine.on_frame(pos))
            }
        }
    }

    /// Run an operator command now.
    pub fn command(&mut self, cmd: EngineCommand) -> Effects {
        match self {
            Driver::Live(l) => l.command(cmd),
            Driver::Replay(_)
                if cmd == EngineCommand::Calibrate(CalibrationRequest::Magnetometer) =>
            {
                Effects::reply(Err(MAG_IN_REPLAY.into()))
            }
            Driver::Replay(r) => {
                let now = r.replayer.clock().position(r.wall_s());
                r.engine.on_command(cmd, now)
            }
        }
    }

    /// The replay, if this is one.
    pub fn replay(&mut self) -> Option<&mut ReplayDrive> {
        match self {
            Driver::Live(_) => None,
            Driver::Replay(r) => Some(r),
        }
    }

    /// True once a replay has played to its end (a live source never ends by itself).
    pub fn ended(&self) -> bool {
        match self {
            Driver::Live(_) => false,
            // Not the clock at this instant: a loaded machine can pass the end between the
            // last pump and this check, and the end's frames and summary would be skipped.
            Driver::Replay(r) => r.replayer.ended(),
        }
    }

    /// Stop: the acquisition thread ends (its last events taken for up to `drain`) and a
    /// recording still open is closed (its final status returned). `false` if the acquisition
    /// thread had panicked.
    pub fn shutdown(&mut self, drain: Duration) -> (bool, Option<(PathBuf, RecorderStatus)>) {
        match self {
            Driver::Live(l) => l.shutdown(drain),
            Driver::Replay(r) => (true, r.engine.close()),
        }
    }
}
