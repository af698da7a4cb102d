//! The built-in simulated subject wired to the engine in-process, on injected time: the
//! simulator's wire bytes go through the real decoder chain into an [`Engine`], and the engine's
//! commands are answered as the acquisition thread answers them (cues reach the subject, a
//! capture copies the bytes to the recorder). Deterministic and thread-free: the tests, the
//! snapshot tests and the benches all drive the engine through this one driver.
//!
//! Owns only the stand-in for the acquisition thread; everything after the bytes is the engine.
//! Must not touch a terminal, a port or the wall clock.

use super::{Effects, Engine, EngineCommand, EngineOptions};
use crate::acquisition::{
    CaptureSink, ChunkDecoder, Command, Decoded, Event, LinkSnapshot, LinkState, TimedSample,
};
use crate::config::Config;
use crate::pipeline::CalibrationRequest;
use crate::protocol::frame::{self, decode_cues, decode_frame, encode_frame, encode_sample};
use crate::protocol::{LinkStats, Message};
use crate::sim::Simulator;

/// Default step of simulated time per iteration, s (one engine frame).
pub const STEP_S: f64 = 0.01;
/// Sensors the simulator models with one arm (five with both).
pub const SIM_SENSORS: u8 = 3;
/// Give up a guided calibration after this much simulated time, s.
const CALIBRATION_TIMEOUT_S: f64 = 60.0;

/// Simulator → decoder → engine, on injected time.
pub struct SimHarness {
    /// The simulated subject (its truth is `sim.truth_at(t)`).
    pub sim: Simulator,
    /// The engine under test.
    pub engine: Engine,
    /// Simulated (= session) time reached, s.
    pub now_s: f64,
    chunks: ChunkDecoder,
    decoded: Vec<Decoded>,
    capture: Option<CaptureSink>,
    /// Sensors on the wire: more than the simulator's (three, or five with both arms)
    /// re-encodes its samples under further ids (sensor k repeats simulated sensor k mod
    /// their number) with real frames and CRCs.
    fanout: u8,
    link_seq: u16,
    samples: u64,
    /// The truth published to the engine, as the live simulator source does ([`SimHarness::with_probe`]).
    probe: Option<crate::sim::SimProbe>,
}

impl SimHarness {
    /// A harness for `cfg` (its `[simulator]` table and sensors) with engine options `opts`.
    pub fn new(cfg: &Config, opts: EngineOptions) -> SimHarness {
        let mut engine = Engine::new(cfg, opts);
        let connected = Event::Link(LinkState::Connected {
            path: "simulator".into(),
        });
        engine.on_acquisition_event(&connected, 0.0);
        let sim = Simulator::new(cfg.simulator_settings());
        SimHarness {
            fanout: sim.sensor_count() as u8,
            sim,
            engine,
            now_s: 0.0,
            chunks: ChunkDecoder::frame(),
            decoded: Vec::new(),
            capture: None,
            link_seq: 0,
            samples: 0,
            probe: None,
        }
    }

    /// Put `sensors` sensor ids on the wire (at least the simulator's; see the field docs).
    pub fn with_fanout(mut self, sensors: u8) -> SimHarness {
        self.fanout = sensors.max(self.simulated());
        self
    }

    /// Show the simulator's truth in the engine's status (`sim_angles`), as the live
    /// simulator source does.
    pub fn with_probe(mut self) -> SimHarness {
        let probe = crate::sim::SimProbe::default();
        self.engine.set_probe(probe.clone());
        self.probe = Some(probe);
        self
    }

    /// Samples that reached the engine so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Generate `dt_s` more of the stream (not part of what a bench times).
    pub fn generate(&mut self, dt_s: f64) -> Vec<u8> {
        let mut raw = Vec::new();
        self.sim.advance(dt_s, &mut raw);
        self.now_s += dt_s;
        if let Some(p) = &self.probe {
            let t = self.sim.time_s();
            p.set(t, self.sim.truths_at(t));
        }
        let simulated = self.simulated();
        if self.fanout == simulated {
            return raw;
        }
        let mut out = Vec::new();
        for enc in raw.split(|&b| b == 0).filter(|c| !c.is_empty()) {
            let Ok(f) = decode_frame(enc) else { continue };
            let sample = (f.msg_type == frame::msg::SAMPLE)
                .then(|| frame::parse_sample_payload(&f.payload).ok())
                .flatten();
            match sample {
                Some(s) => {
                    for id in (s.sensor_id..self.fanout).step_by(usize::from(simulated)) {
                        let seq = self.next_seq();
                        let fanned = frame::RawSampleFrame { sensor_id: id, ..s };
                        encode_sample(seq, &fanned, &mut out);
                    }
                }
                None => {
                    let seq = self.next_seq();
                    encode_frame(f.msg_type, seq, &f.payload, &mut out);
                }
            }
        }
        out
    }

    /// Sensors the simulator itself streams.
    fn simulated(&self) -> u8 {
        self.sim.sensor_count() as u8
    }

    fn next_seq(&mut self) -> u16 {
        let s = self.link_seq;
        self.link_seq = self.link_seq.wrapping_add(1);
        s
    }

    /// Bytes "read" at the current time: copied to a running capture, decoded, handed to the
    /// engine event by event.
    pub fn ingest(&mut self, bytes: &[u8]) {
        if let Some(c) = &self.capture {
            c.raw(self.now_s, bytes);
        }
        let mut decoded = std::mem::take(&mut self.decoded);
        self.chunks.feed(self.now_s, bytes, &mut decoded);
        for d in decoded.drain(..) {
            let ev = match d {
                Decoded::Sample(host_time_s, sample) => {
                    self.samples += 1;
                    Event::Sample(TimedSample {
                        host_time_s,
                        sample,
                    })
                }
                Decoded::Other(m) => Event::Device(m),
            };
            let fx = self.engine.on_acquisition_event(&ev, self.now_s);
            self.apply(fx);
        }
        self.decoded = decoded;
    }

    /// The end of a front-end frame: link counters, then the engine's frame.
    pub fn end_frame(&mut self) -> Effects {
        let stats = Event::Stats(LinkSnapshot {
            state: LinkState::Connected {
                path: "simulator".into(),
            },
            stats: self.link_stats(),
            reconnects: 0,
            paused: false,
            protocol: crate::protocol::Protocol::Frame,
        });
        let fx = self.engine.on_acquisition_event(&stats, self.now_s);
        self.apply(fx);
        let fx = self.engine.on_frame(self.now_s);
        self.apply(fx)
    }

    fn link_stats(&self) -> LinkStats {
        self.chunks.stats()
    }

    /// One step of `dt_s`: generate, ingest, end the frame.
    pub fn step(&mut self, dt_s: f64) -> Effects {
        let bytes = self.generate(dt_s);
        self.ingest(&bytes);
        self.end_frame()
    }

    /// Advance to `t_s` in steps of [`STEP_S`].
    pub fn run_until(&mut self, t_s: f64) {
        while self.now_s + 1e-9 < t_s {
            self.step(STEP_S);
        }
    }

    /// Run an operator command now; its effects are applied. Returns them (the reply).
    pub fn command(&mut self, cmd: EngineCommand) -> Effects {
        let fx = self.engine.on_command(cmd, self.now_s);
        self.apply(fx)
    }

    /// Run a full guided calibration from now; returns the time it finished.
    pub fn calibrate(&mut self) -> Option<f64> {
        let before = self.engine.calibration_changes();
        self.command(EngineCommand::Calibrate(CalibrationRequest::Guided));
        let start = self.now_s;
        while self.engine.calibration_changes() == before
            && self.now_s < start + CALIBRATION_TIMEOUT_S
        {
            self.step(STEP_S);
        }
        (self.engine.calibration_changes() != before).then_some(self.now_s)
    }

    /// Answer the engine's commands as the acquisition thread does; returns what is left for
    /// the caller (the reply, magnetometer results).
    fn apply(&mut self, mut fx: Effects) -> Effects {
        for c in std::mem::take(&mut fx.commands) {
            match c {
                Command::Send(bytes) => {
                    for cue in decode_cues(&bytes) {
                        self.sim.cue(self.now_s, cue);
                    }
                }
                Command::StartCapture(sink) => {
                    sink.raw(self.now_s, &[]);
                    self.capture = Some(sink);
                    let ev = Event::CaptureStarted { t_s: self.now_s };
                    let more = self.engine.on_acquisition_event(&ev, self.now_s);
                    fx.reply = fx.reply.or(self.apply(more).reply);
                }
                Command::StopCapture => {
                    if self.capture.take().is_some() {
                        let more = self
                            .engine
                            .on_acquisition_event(&Event::CaptureStopped, self.now_s);
                        fx.reply = self.apply(more).reply.or(fx.reply);
                    }
                }
                Command::Pause | Command::Resume | Command::Reconnect | Command::Shutdown => {}
            }
        }
        fx
    }

    /// The simulator's true angles now, in [`crate::kinematics::JointAngles::NAMES`] order.
    pub fn truth(&self) -> [f64; 5] {
        self.sim.truth_at(self.now_s).angles.values()
    }

    /// The simulator's true angles of every simulated arm now, with its side.
    pub fn truths(&self) -> Vec<(crate::kinematics::Side, [f64; 5])> {
        self.sim
            .truths_at(self.now_s)
            .into_iter()
            .map(|(side, a)| (side, a.values()))
            .collect()
    }

    /// A message the device sent, as if it arrived now (tests of device chatter).
    pub fn device_message(&mut self, m: Message) {
        let fx = self
            .engine
            .on_acquisition_event(&Event::Device(m), self.now_s);
        self.apply(fx);
    }
}
