//! The simulated subject as wireless boards: its sensors split across boards (a torso board and
//! arm boards, say), each with its own link sequence, its own crystal (offset and skew in ppm),
//! HELLO, STATUS and BOARD_STATUS, sending datagrams of whole frames over a network that loses,
//! duplicates, reorders and delays them, and answering PING with PONG on its own clock. A board
//! can reboot at a given time (silent for a moment, then HELLO first, clock and sequences from
//! zero).
//!
//! Owns the per-board re-framing of the [`Simulator`]'s frames and the network model. Pure:
//! time is injected and the randomness seeded; sockets are the caller's (`armcap simulate
//! --udp`, tests, benches). Must not do I/O.

use super::rng::Rng;
use super::{Cue, SimSettings, Simulator};
use crate::protocol::frame::{
    self, BoardLink, BoardStatus, Command, RawSampleFrame, decode_cues, decode_frame,
};
use crate::protocol::{DeviceInfo, DeviceStatus, SensorStatus};

/// Interval between a board's HELLOs, s (as the firmware).
const HELLO_PERIOD_S: f64 = 5.0;
/// Interval between a board's STATUS and BOARD_STATUS, s.
const STATUS_PERIOD_S: f64 = 1.0;
/// A rebooting board is silent this long, s.
pub const REBOOT_DOWN_S: f64 = 0.5;
/// Extra delay of a datagram picked to be reordered, s (the next one overtakes it).
const REORDER_DELAY_S: f64 = 0.012;
/// Largest datagram a board sends, bytes (firmware `UDP_MAX_DATAGRAM`).
const MAX_DATAGRAM: usize = 1460;
/// Microseconds per second.
const US_PER_S: f64 = 1e6;
/// Battery the simulated boards start at, mV, and how fast it falls, mV/s.
const BATTERY_MV: f64 = 4100.0;
const BATTERY_MV_PER_S: f64 = 0.05;

/// What the network does to the boards' datagrams (each independently, seeded).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NetFaults {
    /// Probability a datagram is lost.
    pub loss: f64,
    /// Probability a datagram arrives twice.
    pub duplicate: f64,
    /// Probability a datagram is held back so the next one overtakes it.
    pub reorder: f64,
    /// Every datagram arrives after a delay uniform in 0..this, s.
    pub jitter_s: f64,
}

/// How the subject is split into boards.
#[derive(Clone, Debug, PartialEq)]
pub struct BoardsSettings {
    /// Sensor wire ids each board carries (an id on two boards makes both send it: a conflict).
    pub groups: Vec<Vec<u8>>,
    /// Each board's clock skew, ppm (positive: fast); missing entries are 0.
    pub skew_ppm: Vec<f64>,
    /// Board index that reboots, and when (simulated time, s).
    pub reboot: Option<(usize, f64)>,
    /// The network.
    pub net: NetFaults,
    /// Seed of the network model and the boards' clocks.
    pub seed: u64,
}

impl Default for BoardsSettings {
    fn default() -> Self {
        BoardsSettings {
            groups: vec![vec![0], vec![1], vec![2]],
            skew_ppm: Vec::new(),
            reboot: None,
            net: NetFaults::default(),
            seed: 7,
        }
    }
}

/// Parse `0/1,2`: boards separated by `/`, each a comma-separated list of sensor ids.
pub fn parse_groups(s: &str) -> Result<Vec<Vec<u8>>, String> {
    let groups: Vec<Vec<u8>> = s
        .split('/')
        .map(|g| {
            g.split(',')
                .map(|id| {
                    id.trim()
                        .parse::<u8>()
                        .map_err(|_| format!("`{s}`: `{id}` is not a sensor id 0..255"))
                })
                .collect::<Result<Vec<u8>, String>>()
        })
        .collect::<Result<_, _>>()?;
    if groups.is_empty() || groups.len() > 16 {
        return Err(format!(
            "`{s}`: 1 to 16 boards (ids per board, boards separated by /)"
        ));
    }
    Ok(groups)
}

/// One datagram on its way: which board sent it, when it arrives (simulated time), its bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct Datagram {
    /// Index of the sending board.
    pub board: usize,
    /// When it arrives, simulated time, s.
    pub at_s: f64,
    /// Whole frames.
    pub bytes: Vec<u8>,
}

/// One simulated board.
#[derive(Clone, Debug)]
struct SimBoard {
    ids: Vec<u8>,
    skew: f64,
    /// Its clock at `zero_s`, µs.
    boot_us: u32,
    zero_s: f64,
    link_seq: u16,
    /// Subtracted from the simulator's `sample_seq` (a reboot restarts them at 0).
    seq_base: Vec<(u8, u16)>,
    next_hello_s: f64,
    next_status_s: f64,
    down_until_s: f64,
    reboot_at_s: Option<f64>,
    boots: u16,
    pending: Vec<u8>,
    /// Time of the newest sample in `pending`: a board sends in the loop pass that read it.
    pending_t_s: Option<f64>,
}

impl SimBoard {
    fn t_us(&self, t_s: f64) -> u32 {
        let us = (t_s - self.zero_s) * (1.0 + self.skew) * US_PER_S;
        self.boot_us.wrapping_add(us.max(0.0) as u64 as u32)
    }

    fn next_seq(&mut self) -> u16 {
        let s = self.link_seq;
        self.link_seq = self.link_seq.wrapping_add(1);
        s
    }
}

/// The simulated subject as boards; see the module docs.
#[derive(Clone, Debug)]
pub struct SimBoards {
    sim: Simulator,
    boards: Vec<SimBoard>,
    net: NetFaults,
    rng: Rng,
    rate_hz: f64,
}

impl SimBoards {
    /// The subject of `sim` split as `boards` says.
    pub fn new(sim: SimSettings, boards: &BoardsSettings) -> SimBoards {
        let mut rng = Rng::new(boards.seed ^ 0x00B0_A2D5);
        let sim = Simulator::new(sim);
        let rate_hz = sim.settings().rate_hz;
        let list = boards
            .groups
            .iter()
            .enumerate()
            .map(|(i, ids)| SimBoard {
                ids: ids.clone(),
                skew: boards.skew_ppm.get(i).copied().unwrap_or(0.0) / US_PER_S,
                boot_us: (rng.next_u64() & 0xFFFF_FFFF) as u32,
                zero_s: 0.0,
                link_seq: 0,
                seq_base: Vec::new(),
                next_hello_s: 0.0,
                next_status_s: 0.0,
                down_until_s: 0.0,
                reboot_at_s: boards.reboot.filter(|(b, _)| *b == i).map(|(_, t)| t),
                boots: 0,
                pending: Vec::new(),
                pending_t_s: None,
            })
            .collect();
        SimBoards {
            sim,
            boards: list,
            net: boards.net,
            rng,
            rate_hz,
        }
    }

    /// The subject (its truth is `sim().truth_at(t)`).
    pub fn sim(&self) -> &Simulator {
        &self.sim
    }

    /// Simulated time reached, s.
    pub fn time_s(&self) -> f64 {
        self.sim.time_s()
    }

    /// Boards simulated.
    pub fn len(&self) -> usize {
        self.boards.len()
    }

    /// True if there is no board.
    pub fn is_empty(&self) -> bool {
        self.boards.is_empty()
    }

    /// Sensor ids of board `i`.
    pub fn ids(&self, i: usize) -> &[u8] {
        self.boards.get(i).map_or(&[], |b| &b.ids)
    }

    /// Board `i`'s clock at simulated time 0 (before any reboot), µs, and its skew, ppm.
    pub fn clock(&self, i: usize) -> Option<(u32, f64)> {
        let b = self.boards.get(i)?;
        Some((b.boot_us, b.skew * US_PER_S))
    }

    /// The simulated time at which board `i`'s clock read `t_us` (since its last boot).
    pub fn true_time_s(&self, i: usize, t_us: u32) -> Option<f64> {
        let b = self.boards.get(i)?;
        let since = f64::from(t_us.wrapping_sub(b.boot_us)) / US_PER_S;
        Some(b.zero_s + since / (1.0 + b.skew))
    }

    /// Advance by `dt_s`: every board's frames of that time, one datagram per board (more if
    /// they do not fit 1460 bytes), through the network, appended to `out`.
    pub fn advance(&mut self, dt_s: f64, out: &mut Vec<Datagram>) {
        let mut raw = Vec::new();
        self.sim.advance(dt_s, &mut raw);
        let now = self.sim.time_s();
        self.reboots(now);
        for enc in raw.split(|b| *b == 0).filter(|c| !c.is_empty()) {
            let Ok(f) = decode_frame(enc) else { continue };
            if f.msg_type != frame::msg::SAMPLE {
                continue; // each board makes its own HELLO and STATUS
            }
            let Ok(s) = frame::parse_sample_payload(&f.payload) else {
                continue;
            };
            let t_s = f64::from(s.t_us.wrapping_sub(self.sim.boot_us())) / US_PER_S;
            for i in 0..self.boards.len() {
                if self.boards[i].ids.contains(&s.sensor_id) {
                    self.board_sample(i, &s, t_s);
                }
            }
        }
        for i in 0..self.boards.len() {
            let at = self.boards[i].pending_t_s.take().unwrap_or(now);
            let bytes = std::mem::take(&mut self.boards[i].pending);
            self.send(i, at, bytes, out);
            self.housekeeping(i, now);
            let bytes = std::mem::take(&mut self.boards[i].pending);
            self.send(i, now, bytes, out);
        }
    }

    /// Start the scheduled reboots due by `now_s`.
    fn reboots(&mut self, now_s: f64) {
        for b in &mut self.boards {
            if b.reboot_at_s.is_some_and(|t| now_s >= t) {
                b.reboot_at_s = None;
                b.down_until_s = now_s + REBOOT_DOWN_S;
                b.pending.clear();
                b.pending_t_s = None;
            }
        }
    }

    /// False while board `i` is rebooting; when it comes back: clock and sequences from zero,
    /// HELLO first.
    fn up(&mut self, i: usize, t_s: f64) -> bool {
        let b = &mut self.boards[i];
        if t_s < b.down_until_s {
            return false;
        }
        if b.down_until_s > 0.0 && b.boots == 0 {
            b.boots = 1;
            b.zero_s = b.down_until_s;
            b.boot_us = 0;
            b.link_seq = 0;
            b.next_hello_s = 0.0;
            b.next_status_s = 0.0;
        }
        true
    }

    fn board_sample(&mut self, i: usize, s: &RawSampleFrame, t_s: f64) {
        if !self.up(i, t_s) {
            return;
        }
        let b = &mut self.boards[i];
        if b.boots > 0 && !b.seq_base.iter().any(|(id, _)| *id == s.sensor_id) {
            b.seq_base.push((s.sensor_id, s.sample_seq));
        }
        let base = b
            .seq_base
            .iter()
            .find(|(id, _)| *id == s.sensor_id)
            .map_or(0, |(_, v)| *v);
        if b.next_hello_s <= t_s {
            self.hello(i, t_s);
        }
        let b = &mut self.boards[i];
        let f = RawSampleFrame {
            sample_seq: s.sample_seq.wrapping_sub(base),
            t_us: b.t_us(t_s),
            ..*s
        };
        let seq = b.next_seq();
        frame::encode_sample(seq, &f, &mut b.pending);
        b.pending_t_s = Some(b.pending_t_s.map_or(t_s, |p| p.max(t_s)));
    }

    fn hello(&mut self, i: usize, t_s: f64) {
        let rate = self.rate_hz.round() as u16;
        let b = &mut self.boards[i];
        b.next_hello_s = t_s.max(b.next_hello_s) + HELLO_PERIOD_S;
        let sc = frame::Scales::DEFAULT;
        let info = DeviceInfo {
            firmware: format!("armcap-sim-board {}", env!("CARGO_PKG_VERSION")),
            sensors: b
                .ids
                .iter()
                .map(|&id| crate::protocol::SensorInfo {
                    id,
                    imu: 1,
                    mag: 1,
                    rate_hz: rate,
                    accel_lsb_per_g: sc.accel_lsb_per_g as f32,
                    gyro_lsb_per_dps: sc.gyro_lsb_per_dps as f32,
                    mag_lsb_per_gauss: sc.mag_lsb_per_gauss as f32,
                    lpf_cutoff_hz: 0.0,
                    slot: None,
                })
                .collect(),
        };
        let seq = b.next_seq();
        frame::encode_hello(seq, &info, &mut b.pending);
    }

    /// HELLO, STATUS and BOARD_STATUS when due.
    fn housekeeping(&mut self, i: usize, now_s: f64) {
        if !self.up(i, now_s) {
            return;
        }
        if self.boards[i].next_hello_s <= now_s {
            self.hello(i, now_s);
        }
        let b = &mut self.boards[i];
        if b.next_status_s > now_s {
            return;
        }
        b.next_status_s = now_s + STATUS_PERIOD_S;
        let uptime_ms = ((now_s - b.zero_s).max(0.0) * 1e3) as u32;
        let st = DeviceStatus {
            sensors: b
                .ids
                .iter()
                .map(|&id| SensorStatus {
                    id,
                    state: 3,
                    err: 0,
                    fifo_overflows: 0,
                    i2c_errors: 0,
                })
                .collect(),
            uptime_ms,
        };
        let seq = b.next_seq();
        frame::encode_status(seq, &st, &mut b.pending);
        let bs = BoardStatus {
            link: BoardLink::WifiUdp,
            battery_mv: Some((BATTERY_MV - BATTERY_MV_PER_S * now_s).max(0.0) as u16),
            rssi_dbm: Some(-48 - i as i8),
            channel: Some(6),
            reconnects: 0,
            uptime_ms,
            dropped_frames: 0,
        };
        let seq = b.next_seq();
        frame::encode_board_status(seq, &bs, &mut b.pending);
    }

    /// Put `bytes` (whole frames) of board `i` on the network at `now_s`, in datagrams of at
    /// most 1460 bytes.
    fn send(&mut self, i: usize, now_s: f64, bytes: Vec<u8>, out: &mut Vec<Datagram>) {
        let mut start = 0;
        let mut cut = 0;
        for (k, b) in bytes.iter().enumerate() {
            if *b != 0 {
                continue;
            }
            if k + 1 - start > MAX_DATAGRAM && cut > start {
                self.deliver(i, now_s, bytes[start..cut].to_vec(), out);
                start = cut;
            }
            cut = k + 1;
        }
        if cut > start {
            self.deliver(i, now_s, bytes[start..cut].to_vec(), out);
        }
    }

    /// The network: loss, duplication, reordering and jitter.
    fn deliver(&mut self, board: usize, now_s: f64, bytes: Vec<u8>, out: &mut Vec<Datagram>) {
        let n = self.net;
        if self.rng.chance(n.loss) {
            return;
        }
        let copies = if self.rng.chance(n.duplicate) { 2 } else { 1 };
        for _ in 0..copies {
            let mut at_s = now_s + n.jitter_s * self.rng.uniform();
            if self.rng.chance(n.reorder) {
                at_s += REORDER_DELAY_S;
            }
            out.push(Datagram {
                board,
                at_s,
                bytes: bytes.clone(),
            });
        }
    }

    /// Board `i` received `bytes` (host → board frames) at simulated time `now_s`: a PING is
    /// answered with a PONG on its clock, HELLO_REQ with a HELLO, a CUE moves the subject.
    pub fn receive(&mut self, i: usize, bytes: &[u8], out: &mut Vec<Datagram>) {
        let now = self.sim.time_s();
        if self.boards.get(i).is_none_or(|b| now < b.down_until_s) {
            return;
        }
        for cue in decode_cues(bytes) {
            self.cue(now, cue);
        }
        let mut reply = Vec::new();
        for enc in bytes.split(|b| *b == 0).filter(|c| !c.is_empty()) {
            let Ok(f) = decode_frame(enc) else { continue };
            match Command::parse(f.msg_type, &f.payload) {
                Ok(Command::Ping { nonce }) => {
                    let b = &mut self.boards[i];
                    let t_us = b.t_us(now);
                    let seq = b.next_seq();
                    frame::encode_pong(seq, nonce, t_us, &mut reply);
                }
                Ok(Command::HelloReq) => {
                    self.hello(i, now);
                    reply.append(&mut self.boards[i].pending);
                }
                _ => {}
            }
        }
        if !reply.is_empty() {
            self.send(i, now, reply, out);
        }
    }

    /// The subject follows `cue` from `now_s`.
    fn cue(&mut self, now_s: f64, cue: Option<Cue>) {
        self.sim.cue(now_s, cue);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{Decoder, Message};

    #[test]
    fn groups_parse() {
        assert_eq!(parse_groups("0/1,2"), Ok(vec![vec![0], vec![1, 2]]));
        assert!(parse_groups("0/x").is_err() && parse_groups("0/").is_err());
    }

    #[test]
    fn each_board_sends_its_own_sensors_sequences_and_clock() {
        let settings = BoardsSettings {
            groups: vec![vec![0], vec![1, 2]],
            skew_ppm: vec![100.0, -100.0],
            ..BoardsSettings::default()
        };
        let mut boards = SimBoards::new(SimSettings::default(), &settings);
        let mut out = Vec::new();
        for _ in 0..200 {
            boards.advance(0.005, &mut out);
        }
        for i in 0..2 {
            let mut d = frame::FrameDecoder::new();
            let mut msgs = Vec::new();
            for g in out.iter().filter(|g| g.board == i) {
                assert!(g.bytes.len() <= MAX_DATAGRAM && g.bytes.last() == Some(&0));
                d.feed(&g.bytes, &mut msgs);
            }
            assert_eq!(d.stats().lost_frames, 0);
            assert!(matches!(msgs.first(), Some(Message::Hello(h)) if h.sensors.len() == i + 1));
            let mut n = 0;
            for m in &msgs {
                if let Message::Sample(s) = m {
                    assert!(boards.ids(i).contains(&s.sensor_id));
                    let t = boards.true_time_s(i, s.device_time_us.expect("t_us"));
                    assert!(t.is_some_and(|t| (0.0..=1.0).contains(&t)), "{t:?}");
                    n += 1;
                }
            }
            assert!(
                (100 * (i + 1)..=101 * (i + 1)).contains(&n),
                "board {i}: {n}"
            );
        }
    }
}
