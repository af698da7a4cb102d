//! The simulated subject as wireless boards wired to the engine in-process, on injected time:
//! [`SimBoards`]' datagrams cross a simulated network (loss, duplication, reordering, jitter),
//! are wrapped exactly as the UDP socket wraps them ([`wrap_datagram`]) and go through the real
//! decoder chain (board layer, clock fit) into an [`Engine`]; the engine's PINGs and cues reach
//! the boards as the UDP source sends them. What [`super::harness::SimHarness`] is for the
//! serial stream, deterministic and thread-free: tests and benches drive wireless sessions
//! through it.
//!
//! Owns only the stand-in for the socket and the acquisition thread. Must not touch a socket, a
//! terminal or the wall clock.

use std::net::{Ipv4Addr, SocketAddrV4};

use super::{Effects, Engine, EngineCommand, EngineOptions};
use crate::acquisition::boards::BoardSettings;
use crate::acquisition::clock_fit::stamp_of_session_s;
use crate::acquisition::udp::wrap_datagram;
use crate::acquisition::{
    CaptureSink, ChunkDecoder, Command, Decoded, Event, LinkSnapshot, LinkState, TimedSample,
};
use crate::config::Config;
use crate::pipeline::CalibrationRequest;
use crate::protocol::frame::{BoardTag, FrameDecoder, cobs_encode, decode_frame_into, msg};
use crate::sim::boards::{BoardsSettings, Datagram, SimBoards};

/// First UDP port of the simulated boards (board `i` sends from 127.0.0.1:`BASE_PORT + i`).
pub const BASE_PORT: u16 = 50_000;
/// Give up a guided calibration after this much simulated time, s.
const CALIBRATION_TIMEOUT_S: f64 = 60.0;

/// Simulated boards → network → UDP wrapping → decoder → engine, on injected time.
pub struct UdpHarness {
    /// The boards (the subject's truth is `boards.sim().truth_at(t)`).
    pub boards: SimBoards,
    /// The engine under test.
    pub engine: Engine,
    /// Simulated (= session) time reached, s.
    pub now_s: f64,
    chunks: ChunkDecoder,
    decoded: Vec<Decoded>,
    in_flight: Vec<Datagram>,
    capture: Option<CaptureSink>,
    seq: u16,
    scratch: Vec<u8>,
    samples: u64,
    /// Every sample delivered: (board index, sensor id, mapped time, device µs).
    log: Option<Vec<(usize, u8, f64, u32)>>,
}

/// The simulated source address of board `i`.
pub fn board_addr(i: usize) -> SocketAddrV4 {
    SocketAddrV4::new(Ipv4Addr::LOCALHOST, BASE_PORT + i as u16)
}

impl UdpHarness {
    /// A harness for `cfg` (its `[simulator]` table and sensors), boards as `boards` says.
    pub fn new(cfg: &Config, opts: EngineOptions, boards: &BoardsSettings) -> UdpHarness {
        let mut engine = Engine::new(cfg, opts);
        let connected = Event::Link(LinkState::Connected {
            path: "udp://127.0.0.1:47800".into(),
        });
        engine.on_acquisition_event(&connected, 0.0);
        UdpHarness {
            boards: SimBoards::new(cfg.simulator_settings(), boards),
            engine,
            now_s: 0.0,
            chunks: ChunkDecoder::with_boards(
                Box::new(|| Box::new(FrameDecoder::new())),
                BoardSettings::default(),
            ),
            decoded: Vec::new(),
            in_flight: Vec::new(),
            capture: None,
            seq: 0,
            scratch: Vec::new(),
            samples: 0,
            log: None,
        }
    }

    /// Keep every delivered sample's board, id, mapped time and device time (clock tests).
    pub fn keep_log(mut self) -> UdpHarness {
        self.log = Some(Vec::new());
        self
    }

    /// The delivered samples kept since [`UdpHarness::keep_log`].
    pub fn take_log(&mut self) -> Vec<(usize, u8, f64, u32)> {
        self.log.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Samples that reached the engine so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The decoder chain (its board table).
    pub fn chunks(&self) -> &ChunkDecoder {
        &self.chunks
    }

    /// One step of `dt_s`: the boards send, what has arrived by then is taken in (in arrival
    /// order), PINGs go out, the frame runs.
    pub fn step(&mut self, dt_s: f64) -> Effects {
        self.boards.advance(dt_s, &mut self.in_flight);
        self.now_s = self.boards.time_s();
        self.arrive();
        let mut due = Vec::new();
        self.chunks.outgoing(self.now_s, &mut due);
        self.send_to_boards(&due);
        self.end_frame()
    }

    /// Take in every datagram that has arrived by now, in arrival order.
    fn arrive(&mut self) {
        self.in_flight.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        let n = self.in_flight.partition_point(|d| d.at_s <= self.now_s);
        let arrived: Vec<Datagram> = self.in_flight.drain(..n).collect();
        for d in arrived {
            self.datagram(d.board, d.at_s, &d.bytes);
        }
    }

    /// One datagram from board `board` arriving at `at_s`: wrapped as the socket wraps it.
    pub fn datagram(&mut self, board: usize, at_s: f64, bytes: &[u8]) {
        let mut wrapped = Vec::new();
        let w = wrap_datagram(
            board_addr(board),
            stamp_of_session_s(at_s),
            bytes,
            self.seq,
            &mut self.scratch,
            &mut wrapped,
        );
        self.seq = self.seq.wrapping_add(w.frames as u16);
        if !wrapped.is_empty() {
            self.ingest(at_s, &wrapped);
        }
    }

    fn ingest(&mut self, t_s: f64, bytes: &[u8]) {
        if let Some(c) = &self.capture {
            c.raw(t_s, bytes);
        }
        let mut decoded = std::mem::take(&mut self.decoded);
        self.chunks.feed(t_s, bytes, &mut decoded);
        for d in decoded.drain(..) {
            let ev = match d {
                Decoded::Sample(host_time_s, sample) => {
                    self.samples += 1;
                    if let Some(log) = &mut self.log {
                        let board = (0..self.boards.len())
                            .find(|i| self.boards.ids(*i).contains(&sample.sensor_id))
                            .unwrap_or(usize::MAX);
                        let us = sample.device_time_us.unwrap_or(0);
                        log.push((board, sample.sensor_id, host_time_s, us));
                    }
                    Event::Sample(TimedSample {
                        host_time_s,
                        sample,
                    })
                }
                Decoded::Other(m) => Event::Device(m),
            };
            let fx = self.engine.on_acquisition_event(&ev, t_s);
            self.apply(fx);
        }
        self.decoded = decoded;
    }

    /// Host → board bytes as the UDP source sends them: a SEND_TO to its board, anything
    /// else to every board.
    fn send_to_boards(&mut self, bytes: &[u8]) {
        let mut dec = Vec::new();
        for enc in bytes.split(|b| *b == 0).filter(|c| !c.is_empty()) {
            if decode_frame_into(enc, &mut dec).is_err() || dec.len() < 6 {
                continue;
            }
            let (targets, inner): (Vec<usize>, Vec<u8>) = if dec[1] == msg::SEND_TO {
                let p = &dec[4..dec.len() - 2];
                let (Some(tag), Some(inner)) = (p.get(2..8), p.get(8..)) else {
                    continue;
                };
                let mut mac = [0u8; 6];
                mac.copy_from_slice(tag);
                let to = BoardTag(mac).to_ipv4();
                let i = (0..self.boards.len()).filter(|i| board_addr(*i) == to);
                (i.collect(), inner.to_vec())
            } else {
                ((0..self.boards.len()).collect(), dec.clone())
            };
            let mut wire = Vec::new();
            cobs_encode(&inner, &mut wire);
            wire.push(0);
            for i in targets {
                self.boards.receive(i, &wire, &mut self.in_flight);
            }
        }
    }

    /// The end of a front-end frame: link counters and boards, then the engine's frame.
    pub fn end_frame(&mut self) -> Effects {
        let stats = Event::Stats(LinkSnapshot {
            state: LinkState::Connected {
                path: "udp://127.0.0.1:47800".into(),
            },
            stats: self.chunks.stats(),
            reconnects: 0,
            paused: false,
            protocol: crate::protocol::Protocol::Frame,
        });
        let fx = self.engine.on_acquisition_event(&stats, self.now_s);
        self.apply(fx);
        if let Some(b) = self.chunks.boards(self.now_s) {
            let fx = self
                .engine
                .on_acquisition_event(&Event::Boards(Box::new(b)), self.now_s);
            self.apply(fx);
        }
        let fx = self.engine.on_frame(self.now_s);
        self.apply(fx)
    }

    /// Advance to `t_s` in steps of `step_s`.
    pub fn run_until(&mut self, t_s: f64, step_s: f64) {
        while self.now_s + 1e-9 < t_s {
            self.step(step_s);
        }
    }

    /// Run an operator command now; its effects are applied.
    pub fn command(&mut self, cmd: EngineCommand) -> Effects {
        let fx = self.engine.on_command(cmd, self.now_s);
        self.apply(fx)
    }

    /// Run a full guided calibration from now in steps of `step_s`; the time it finished.
    pub fn calibrate(&mut self, step_s: f64) -> Option<f64> {
        let before = self.engine.calibration_changes();
        self.command(EngineCommand::Calibrate(CalibrationRequest::Guided));
        let start = self.now_s;
        while self.engine.calibration_changes() == before
            && self.now_s < start + CALIBRATION_TIMEOUT_S
        {
            self.step(step_s);
        }
        (self.engine.calibration_changes() != before).then_some(self.now_s)
    }

    fn apply(&mut self, mut fx: Effects) -> Effects {
        for c in std::mem::take(&mut fx.commands) {
            match c {
                Command::Send(bytes) => {
                    let addressed = self.chunks.address(&bytes);
                    self.send_to_boards(&addressed);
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
}
