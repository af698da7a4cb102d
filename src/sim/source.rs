//! The simulator as an acquisition source: wire bytes paced in real time.
//!
//! Owns only pacing (how much simulated time has passed on the wall clock) and buffering; the
//! bytes come from [`Simulator::advance`] and go through the real decoder like a board's.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::{ArmAngles, SimSettings, Simulator};
use crate::acquisition::source::Connection;
use crate::acquisition::{Connector, LinkError, OpenError, Source};
use crate::kinematics::Side;
use crate::protocol::frame::decode_cues;

/// Granularity of the simulated stream: bytes are produced in chunks of this much time.
const TICK: Duration = Duration::from_millis(5);

/// The truth of every simulated arm at one instant.
type Truths = (f64, Vec<(Side, ArmAngles)>);

/// The simulator's ground truth as of its latest sample, shared with the monitor (which shows
/// it beside the measured angles).
#[derive(Clone, Debug, Default)]
pub struct SimProbe(Arc<Mutex<Option<Truths>>>);

impl SimProbe {
    /// Simulated time and true angles of the first simulated arm's latest sample, if any.
    pub fn get(&self) -> Option<(f64, ArmAngles)> {
        let g = self
            .0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let (t, arms) = g.as_ref()?;
        Some((*t, arms.first()?.1))
    }

    /// Simulated time and true angles of the arm on `side`, if it is simulated.
    pub fn get_arm(&self, side: Side) -> Option<(f64, ArmAngles)> {
        let g = self
            .0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let (t, arms) = g.as_ref()?;
        arms.iter().find(|(s, _)| *s == side).map(|(_, a)| (*t, *a))
    }

    /// Publish the truth of every simulated arm at `t_s`.
    pub(crate) fn set(&self, t_s: f64, arms: Vec<(Side, ArmAngles)>) {
        *self
            .0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner) = Some((t_s, arms));
    }
}

/// Opens a fresh, real-time [`Simulator`] stream (the subject "boots" at each connect).
#[derive(Clone, Debug)]
pub struct SimConnector {
    settings: SimSettings,
    speed: f64,
    probe: SimProbe,
}

impl SimConnector {
    /// A connector for `settings`, running at `speed` × real time.
    pub fn new(settings: SimSettings, speed: f64) -> Self {
        let speed = if speed.is_finite() && speed > 0.0 {
            speed
        } else {
            1.0
        };
        SimConnector {
            settings,
            speed,
            probe: SimProbe::default(),
        }
    }

    /// The handle through which the truth of the running stream can be read.
    pub fn probe(&self) -> SimProbe {
        self.probe.clone()
    }
}

impl Connector for SimConnector {
    fn connect(&mut self) -> Result<Connection, OpenError> {
        Ok(Connection {
            source: Box::new(SimStream {
                sim: Simulator::new(self.settings.clone()),
                started: Instant::now(),
                speed: self.speed,
                pending: Vec::new(),
                probe: self.probe.clone(),
            }),
            path: "simulator".into(),
        })
    }

    fn describe(&self) -> String {
        "simulator".into()
    }
}

/// An open simulated stream.
struct SimStream {
    sim: Simulator,
    started: Instant,
    speed: f64,
    pending: Vec<u8>,
    probe: SimProbe,
}

impl Source for SimStream {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        if self.pending.is_empty() {
            std::thread::sleep(TICK);
            let due = self.started.elapsed().as_secs_f64() * self.speed;
            let dt = due - self.sim.time_s();
            self.sim.advance(dt, &mut self.pending);
            let t = self.sim.time_s();
            self.probe.set(t, self.sim.truths_at(t));
        }
        let n = self.pending.len().min(buf.len());
        buf[..n].copy_from_slice(&self.pending[..n]);
        self.pending.drain(..n);
        Ok(n)
    }

    fn write(&mut self, bytes: &[u8]) -> Result<(), LinkError> {
        let now = self.sim.time_s();
        for cue in decode_cues(bytes) {
            self.sim.cue(now, cue);
        }
        Ok(()) // other host commands are accepted and ignored
    }
}
