//! Where the engine's output goes: the [`Sink`] trait, the [`OutputFrame`] every sink receives,
//! and the OSC sink.
//!
//! Owns the contract between the engine and its outputs: one frame per output instant of the
//! [`super::sampler::Sampler`] (session time, the recording's clock), and the engine's status
//! once per engine frame to the sinks that want it (slow-rate data such as health). Must not block: a sink that
//! cannot keep up drops and counts. File formats are [`crate::recording`]'s.

use glam::DQuat;

use crate::kinematics::{ArmState, Side};
use crate::recording::osc::{OscFrame, OscHealth, OscSender};

/// OSC health messages are sent at this period, s.
pub const OSC_HEALTH_PERIOD_S: f64 = 1.0;

/// The engine's output at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputFrame {
    /// Session time of the instant, s (the recording's clock).
    pub t_s: f64,
    /// Every tracked arm, in body order (right first); never empty.
    pub arms: Vec<ArmFrame>,
    /// Some sensor's latest sample was flagged SETTLING by the device (its filter not settled).
    pub settling: bool,
}

/// One arm's part of an [`OutputFrame`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmFrame {
    /// Which arm.
    pub side: Side,
    /// Uncalibrated orientation of each of its segments' sensors (sensor → its earth frame),
    /// [`crate::kinematics::Segment::ALL`] order (the torso's is the body's one torso sensor).
    pub raw: [DQuat; 3],
    /// Each of those sensors' latest gyro reading, rad/s, sensor frame (when it sends one).
    pub gyro_radps: [Option<[f64; 3]>; 3],
    /// Each of those sensors' latest accelerometer reading, m/s², sensor frame (when it sends
    /// one).
    pub accel_mps2: [Option<[f64; 3]>; 3],
    /// The calibrated arm; `None` before a calibration.
    pub output: Option<ArmState>,
}

impl OutputFrame {
    /// The first arm (the only one of a one-arm body).
    pub fn primary(&self) -> &ArmFrame {
        &self.arms[0]
    }

    /// The arm on `side`.
    pub fn arm(&self, side: Side) -> Option<&ArmFrame> {
        self.arms.iter().find(|a| a.side == side)
    }

    /// True when every arm is calibrated.
    pub fn calibrated(&self) -> bool {
        self.arms.iter().all(|a| a.output.is_some())
    }
}

/// An output of the engine (OSC, LSL, a collector for export).
pub trait Sink: Send {
    /// The output rate became known (the device's nominal rate or the estimate), Hz.
    fn rate_known(&mut self, _rate_hz: f64) {}
    /// One output frame, in time order, made while the engine's clock read `now_s`.
    fn frame(&mut self, frame: &OutputFrame, now_s: f64);
    /// Once per engine frame (the monitor's redraw rate): whether this sink wants the engine's
    /// status now (for slow data such as health); the engine makes it once for every sink
    /// that does.
    fn wants_status(&mut self, _now_s: f64) -> bool {
        false
    }
    /// The engine's status, when [`Sink::wants_status`] said so.
    fn status(&mut self, _status: &super::status::Status) {}
    /// A short description for the log (`OSC → 127.0.0.1:9000`).
    fn describe(&self) -> String;
}

/// Streams every calibrated output frame, and each sensor's health once a second, as OSC.
#[derive(Debug)]
pub struct OscSink {
    sender: OscSender,
    last_health_s: f64,
}

impl OscSink {
    /// A sink sending through `sender`.
    pub fn new(sender: OscSender) -> OscSink {
        OscSink {
            sender,
            last_health_s: f64::NEG_INFINITY,
        }
    }

    /// Datagrams sent and failed so far.
    pub fn counts(&self) -> (u64, u64) {
        (self.sender.sent, self.sender.failed)
    }
}

impl Sink for OscSink {
    fn frame(&mut self, f: &OutputFrame, _now_s: f64) {
        let both = f.arms.len() > 1;
        for out in f.arms.iter().filter_map(|a| a.output.as_ref()) {
            let mut frame = OscFrame::new(f.t_s, &out.segments, &out.positions, &out.angles);
            frame.side = both.then_some(out.side);
            self.sender.send_frame(&frame);
        }
    }

    fn wants_status(&mut self, now_s: f64) -> bool {
        if now_s - self.last_health_s < OSC_HEALTH_PERIOD_S {
            return false;
        }
        self.last_health_s = now_s;
        true
    }

    fn status(&mut self, status: &super::status::Status) {
        for h in status.sensors.values() {
            let Some(segment) = h.segment else {
                continue;
            };
            self.sender.send_health(&OscHealth {
                segment: segment.to_string(),
                rate_hz: h.rate_hz,
                age_ms: h.age_ms.unwrap_or(f64::INFINITY),
                lost: h.lost,
                invalid: h.invalid,
            });
        }
    }

    fn describe(&self) -> String {
        format!("OSC → {}", self.sender.target())
    }
}

/// How an LSL sink stamps its samples.
#[derive(Clone, Copy, Debug)]
pub enum LslStamp {
    /// Live: the frame's own session time mapped onto LSL's clock (the acquisition epoch).
    Session(crate::lsl::LslClock),
    /// Replay: LSL's clock when the frame is played, less how far it lags the playhead.
    Playback,
}

/// Serves every output frame as one sample of the `MoCap` stream (NaN before a calibration),
/// opening the outlet once the output rate is known (LSL's nominal rate).
pub struct LslSink {
    cfg: crate::lsl::mocap::LslConfig,
    sides: Vec<Side>,
    source_id: String,
    stamp: LslStamp,
    outlet: Option<crate::lsl::LslOutlet>,
    /// Why the outlet could not be opened, once.
    failed: Option<String>,
}

impl LslSink {
    /// A sink for `cfg`'s stream of `source` (a port path, `sim`, `replay DIR`), of a body with
    /// arms `sides`.
    pub fn new(
        cfg: &crate::lsl::mocap::LslConfig,
        source: &str,
        stamp: LslStamp,
        sides: &[Side],
    ) -> LslSink {
        let source_id = if cfg.source_id.is_empty() {
            crate::lsl::mocap::source_id(source)
        } else {
            cfg.source_id.clone()
        };
        LslSink {
            cfg: cfg.clone(),
            sides: sides.to_vec(),
            source_id,
            stamp,
            outlet: None,
            failed: None,
        }
    }

    /// Samples pushed and dropped, and inlets connected, once open.
    pub fn stats(&self) -> Option<crate::lsl::OutletStats> {
        self.outlet.as_ref().map(crate::lsl::LslOutlet::stats)
    }
}

impl Sink for LslSink {
    fn rate_known(&mut self, rate_hz: f64) {
        if self.outlet.is_some() || self.failed.is_some() {
            return;
        }
        let info =
            crate::lsl::mocap::stream_info(&self.cfg.name, &self.source_id, rate_hz, &self.sides);
        let settings = crate::lsl::OutletSettings {
            scope: self.cfg.scope,
            ..crate::lsl::OutletSettings::default()
        };
        match crate::lsl::LslOutlet::open_with(info, &settings) {
            Ok(o) => {
                log::info!(
                    "LSL: serving stream `{}` ({}, {rate_hz} Hz)",
                    self.cfg.name,
                    self.source_id
                );
                self.outlet = Some(o);
            }
            Err(e) => {
                log::error!("LSL: cannot serve the stream: {e}");
                self.failed = Some(e.to_string());
            }
        }
    }

    fn frame(&mut self, f: &OutputFrame, now_s: f64) {
        let Some(outlet) = &self.outlet else { return };
        let ts = match self.stamp {
            LslStamp::Session(clock) => clock.to_lsl(f.t_s),
            LslStamp::Playback => crate::lsl::local_clock() - (now_s - f.t_s).max(0.0),
        };
        let arms: Vec<Option<&crate::kinematics::ArmState>> =
            f.arms.iter().map(|a| a.output.as_ref()).collect();
        let _ = outlet.push(&crate::lsl::mocap::body_sample(&arms), ts);
    }

    fn describe(&self) -> String {
        format!("LSL stream `{}`", self.cfg.name)
    }
}
