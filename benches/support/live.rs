//! Bench support: the live chain — the library's in-process driver ([`SimHarness`]: simulator
//! wire bytes → frame decoder → session engine) plus the view model — fanned out to any number
//! of sensors, on injected time. Generating the stream is not timed; decoding and everything
//! after it is. Owns nothing in the library; must not touch a terminal or a port.
#![allow(dead_code)]

use std::time::{Duration, Instant};

use armcap::app::App;
use armcap::config::{Config, SensorConfig};
use armcap::engine::EngineOptions;
use armcap::engine::harness::{SIM_SENSORS, SimHarness};
use armcap::fusion::Mode;
use armcap::kinematics::Segment;

/// Stream generated per refill, s.
const CHUNK_S: f64 = 0.01;
/// Countdown of the guided calibration in the benches (shorter than the default: setup time).
const COUNTDOWN_S: f64 = 1.0;
/// Seconds of stream before the calibration starts (filters settle).
const SETTLE_S: f64 = 1.0;

/// A configuration with `sensors` sensors at `rate_hz`, all using `mode`.
pub fn config(sensors: u8, rate_hz: f64, mode: Mode) -> Config {
    let mut cfg = Config::default();
    cfg.simulator.rate_hz = rate_hz;
    cfg.calibration.countdown_s = COUNTDOWN_S;
    cfg.sensors = (0..sensors)
        .map(|id| SensorConfig {
            id,
            segment: Segment::ALL[usize::from(id % SIM_SENSORS)].into(),
            fusion: mode,
        })
        .collect();
    cfg
}

/// The chain under test and the view model over it.
pub struct Live {
    /// The driver and engine.
    pub h: SimHarness,
    /// The view model under test.
    pub app: App,
}

impl Live {
    /// A chain for `cfg` (whose sensor count sets the fan-out).
    pub fn new(cfg: &Config) -> Self {
        let mut app = App::new(cfg, "simulator".into());
        app.show_log = false;
        let h = SimHarness::new(cfg, EngineOptions::default()).with_fanout(cfg.sensors.len() as u8);
        Live { h, app }
    }

    /// A chain for `cfg` that has settled and completed a guided calibration (so the output,
    /// the calibration apply and the kinematics run on every frame).
    pub fn calibrated(cfg: &Config) -> Self {
        let mut live = Live::new(cfg);
        live.h.run_until(SETTLE_S);
        let _ = live.h.calibrate();
        live
    }

    /// Time to take `samples` samples through decode → fusion → calibration apply →
    /// kinematics → output frames (the stream's generation is not timed).
    pub fn samples(&mut self, samples: u64) -> Duration {
        let (mut spent, start_count) = (Duration::ZERO, self.h.samples());
        while self.h.samples() - start_count < samples {
            let bytes = self.h.generate(CHUNK_S);
            let t = Instant::now();
            self.h.ingest(&bytes);
            self.h.end_frame();
            spent += t.elapsed();
        }
        let done = self.h.samples() - start_count;
        spent.mul_f64(samples as f64 / done.max(1) as f64)
    }

    /// One UI frame of `frame_s` of stream, as the TUI loop does it: decode and fuse every
    /// sample, run the engine's frame, refresh the view model. Returns the time spent.
    pub fn frame(&mut self, frame_s: f64) -> Duration {
        let bytes = self.h.generate(frame_s);
        let t = Instant::now();
        self.h.ingest(&bytes);
        self.h.end_frame();
        self.app.refresh(&self.h.engine.status(self.h.now_s));
        t.elapsed()
    }
}
