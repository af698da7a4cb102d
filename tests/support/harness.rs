//! Test support: the library's in-process driver ([`SimHarness`]: the simulator's wire bytes
//! through the real decoder into the session engine, on injected time) plus the TUI's view
//! model refreshed from it, as the monitor does once per frame. `benches/render.rs` builds its
//! frames with it too.

use armcap::app::App;
use armcap::config::Config;
use armcap::engine::harness::{STEP_S, SimHarness};
use armcap::engine::{Engine, EngineOptions};
use armcap::pipeline::{CalibrationRequest, Pipeline};

/// The engine driven by the simulated subject, and the view model over it.
pub struct Harness {
    /// The driver (simulator, decoder, engine).
    pub sim: SimHarness,
    /// The view model, refreshed after every [`Harness::run_until`].
    pub app: App,
    /// Session time the view was last refreshed at (may be moved on by a test), s.
    pub now_s: f64,
}

impl Harness {
    /// A harness for `cfg` (recording allowed, frames not kept).
    pub fn new(cfg: &Config) -> Self {
        let opts = EngineOptions {
            can_record: true,
            source_label: "simulator".into(),
            ..EngineOptions::default()
        };
        let mut app = App::new(cfg, "simulator".into());
        app.show_log = false;
        app.color = false;
        Harness {
            sim: SimHarness::new(cfg, opts),
            app,
            now_s: 0.0,
        }
    }

    /// The processing chain.
    pub fn pipeline(&self) -> &Pipeline {
        self.sim.engine.pipeline()
    }

    /// The processing chain, for changes (e.g. switching the heading correction).
    pub fn pipeline_mut(&mut self) -> &mut Pipeline {
        self.sim.engine.pipeline_mut()
    }

    /// The engine.
    pub fn engine(&mut self) -> &mut Engine {
        &mut self.sim.engine
    }

    /// Advance to `t_s`, then refresh the view as at the end of a UI frame.
    pub fn run_until(&mut self, t_s: f64) {
        self.sim.run_until(t_s);
        self.now_s = self.sim.now_s;
        self.refresh();
    }

    /// Refresh the view at [`Harness::now_s`].
    pub fn refresh(&mut self) {
        self.app.refresh(&self.sim.engine.status(self.now_s));
        for (side, truth) in self.sim.truths() {
            if let Some(arm) = self.app.arms.iter_mut().find(|a| a.side == side) {
                arm.truth = Some(truth);
            }
        }
    }

    /// An operator request now.
    pub fn request(&mut self, r: CalibrationRequest) {
        self.sim
            .command(armcap::engine::EngineCommand::Calibrate(r));
    }

    /// Run a full guided calibration from now; returns the time it finished.
    pub fn calibrate(&mut self) -> f64 {
        let done = self
            .sim
            .calibrate()
            .expect("guided calibration did not finish");
        self.run_until(done + STEP_S / 2.0);
        done
    }
}
