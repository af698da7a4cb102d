//! Several boards on one link: the frames an ESP-NOW dongle forwards (FORWARD, layout 1) and
//! the frames armcap wraps itself (UDP datagrams and extra serial ports, layout 2), routed per
//! board.
//!
//! Owns what a board is (what received it + its tag, with its HELLO), each board's link
//! accounting (`link_seq` gaps are loss; duplicates are dropped and reorders delivered, neither
//! is loss: [`SeqTracker`]), its device clock fitted onto the session clock ([`ClockFit`]), its
//! reboots and address changes, which board owns which sensor id (a second board sending an id
//! another live board owns is a conflict: named, its samples ignored, never merged), the one
//! HELLO the rest of armcap sees (every owned sensor's entry), and the PINGs due. Pure and
//! time-injected (chunk receive times), inside [`super::ChunkDecoder`], so live, replay and
//! export decode a recording identically. Must not do I/O nor know sockets or ports.

use std::collections::{BTreeMap, VecDeque};

use super::allow::AllowList;
use super::clock_fit::{ClockFit, session_s_of_stamp, stamp_of_session_s};
use super::decoded::Decoded;
use crate::protocol::frame::{
    BoardStatus, BoardTag, Command, ForwardVia, Forwarded, encode_command, encode_send_to,
};
use crate::protocol::{DeviceInfo, DeviceStatus, Message, Sample, Seq, SeqStep, SeqTracker};

/// Boards kept at most; a new one replaces the longest-gone (a damaged or hostile stream
/// cannot grow the table).
pub const MAX_BOARDS: usize = 32;
/// A board that sent nothing for this long is stale, s.
pub const STALE_AFTER_S: f64 = 0.5;
/// A board that sent nothing for this long is gone, s.
pub const GONE_AFTER_S: f64 = 3.0;
/// Each live board is sent a PING this often, s.
pub const PING_INTERVAL_S: f64 = 1.0;
/// Window of the per-board sample rate, s.
const RATE_WINDOW_S: f64 = 2.0;
/// Arrival times kept for the rate at most (a flood cannot grow it).
const RATE_WINDOW_MAX: usize = 8192;
/// Delays (arrival − sample time) kept for the latency median.
const LATENCY_KEPT: usize = 64;
/// The link sequence is a u16.
const LINK_SEQ_MODULUS: u32 = 1 << 16;
/// Seconds per millisecond.
const S_PER_MS: f64 = 1e-3;

/// What identifies a board: what received it and its tag (MAC, or IPv4 address and port).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BoardKey {
    /// What received its frames.
    pub via: ForwardVia,
    /// Its tag.
    pub tag: BoardTag,
}

impl std::fmt::Display for BoardKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.via {
            ForwardVia::HostUdp => write!(f, "{}", self.tag.to_ipv4()),
            ForwardVia::HostSerial => write!(f, "serial port {}", self.tag.0[5]),
            ForwardVia::Radio | ForwardVia::Other(_) => write!(f, "{}", self.tag),
        }
    }
}

/// Where a board is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BoardState {
    /// Frames arriving.
    #[default]
    Live,
    /// Nothing for [`STALE_AFTER_S`].
    Stale,
    /// Nothing for [`GONE_AFTER_S`].
    Gone,
    /// It came back from another address (see the board it moved to).
    Moved,
}

impl BoardState {
    /// Lowercase name for JSON and the screen.
    pub fn name(self) -> &'static str {
        match self {
            BoardState::Live => "live",
            BoardState::Stale => "stale",
            BoardState::Gone => "gone",
            BoardState::Moved => "moved",
        }
    }
}

/// One board at one instant.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoardReport {
    /// The board: `192.168.1.23:47800`, `24:6f:28:aa:bb:cc`, `serial port 0`.
    pub name: String,
    /// What received it.
    pub via: Option<ForwardVia>,
    /// Where it is.
    pub state: BoardState,
    /// Its HELLO's firmware.
    pub firmware: Option<String>,
    /// The sensor ids its HELLO lists (and any it sent samples for), ascending.
    pub sensors: Vec<u8>,
    /// Frames received (duplicates excluded).
    pub frames: u64,
    /// Frames missing from its `link_seq` (a lost datagram's frames count).
    pub lost_frames: u64,
    /// Frames received twice (dropped, not loss).
    pub duplicates: u64,
    /// Frames that arrived after a later one (delivered, not loss).
    pub reordered: u64,
    /// Samples per second over the last 2 s (session clock).
    pub rate_hz: f64,
    /// Median delay from a sample's (fitted) instant to its arrival, ms.
    pub latency_ms: Option<f64>,
    /// Shortest recent PING/PONG round trip, ms.
    pub rtt_ms: Option<f64>,
    /// Session time minus board time, s (the fitted offset now).
    pub offset_s: Option<f64>,
    /// How much faster the board's clock runs than the session clock, ppm (fitted).
    pub drift_ppm: Option<f64>,
    /// Signal strength: the dongle's for its packets, else the board's BOARD_STATUS, dBm.
    pub rssi_dbm: Option<i8>,
    /// Battery from BOARD_STATUS, mV.
    pub battery_mv: Option<u16>,
    /// The board's latest BOARD_STATUS.
    pub board_status: Option<BoardStatus>,
    /// Restarts seen (HELLO numbered 0, device clock or uptime back).
    pub reboots: u64,
    /// Seconds since the last restart, if any.
    pub since_reboot_s: Option<f64>,
    /// The address it came from before, when it came back from another one.
    pub moved_from: Option<String>,
    /// Seconds since its last frame.
    pub age_s: f64,
    /// Sensor ids it sends that another live board owns (its samples of them are ignored).
    pub conflicts: Vec<u8>,
    /// Samples ignored because of a conflict.
    pub ignored_samples: u64,
}

/// Two boards send the same sensor id: one is used, the other ignored.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SensorConflict {
    /// The sensor id.
    pub sensor: u8,
    /// The board whose samples are used (it had the id first).
    pub used: String,
    /// The board whose samples of this id are ignored.
    pub ignored: String,
}

impl std::fmt::Display for SensorConflict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "sensor {} is sent by two boards: {} (used) and {} (ignored): give each board its \
             own sensor id",
            self.sensor, self.used, self.ignored
        )
    }
}

/// The receiver's own state, when it is a dongle (its HELLO, BOARD_STATUS, clock).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReceiverReport {
    /// The dongle's HELLO firmware.
    pub firmware: Option<String>,
    /// The dongle's BOARD_STATUS.
    pub board_status: Option<BoardStatus>,
    /// Dongle clock drift against the session clock, ppm.
    pub drift_ppm: Option<f64>,
    /// Shortest recent PING/PONG round trip to the dongle, ms.
    pub rtt_ms: Option<f64>,
}

/// Every board at one instant (what `Event::Boards` carries).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoardsReport {
    /// Boards, in the order they were first heard.
    pub boards: Vec<BoardReport>,
    /// Sensor ids sent by two live boards.
    pub conflicts: Vec<SensorConflict>,
    /// The dongle, when the boards come through one.
    pub receiver: Option<ReceiverReport>,
    /// Frames from boards the allow-list does not name (dropped).
    pub not_allowed: u64,
    /// Boards beyond [`MAX_BOARDS`] (their frames dropped).
    pub overflow: u64,
    /// What a UDP socket (or another host intake) took in and dropped, when there is one.
    pub intake: Option<super::intake::IntakeStats>,
}

/// One board's state.
#[derive(Clone, Debug)]
struct Board {
    key: BoardKey,
    first_s: f64,
    last_s: f64,
    hello: Option<DeviceInfo>,
    seen_sensors: Vec<u8>,
    link: SeqTracker,
    frames: u64,
    lost: u64,
    duplicates: u64,
    reordered: u64,
    fit: ClockFit,
    arrivals: VecDeque<f64>,
    delays: VecDeque<f64>,
    rssi_dbm: Option<i8>,
    status: Option<BoardStatus>,
    last_uptime_ms: Option<u32>,
    reboots: u64,
    last_reboot_s: Option<f64>,
    moved_from: Option<String>,
    moved: bool,
    ignored: u64,
    next_ping_s: f64,
    cmd_seq: u16,
}

impl Board {
    fn new(key: BoardKey, t_s: f64) -> Board {
        Board {
            key,
            first_s: t_s,
            last_s: t_s,
            hello: None,
            seen_sensors: Vec::new(),
            link: SeqTracker::new(),
            frames: 0,
            lost: 0,
            duplicates: 0,
            reordered: 0,
            fit: ClockFit::new(),
            arrivals: VecDeque::new(),
            delays: VecDeque::new(),
            rssi_dbm: None,
            status: None,
            last_uptime_ms: None,
            reboots: 0,
            last_reboot_s: None,
            moved_from: None,
            moved: false,
            ignored: 0,
            next_ping_s: t_s,
            cmd_seq: 0,
        }
    }

    fn state(&self, now_s: f64) -> BoardState {
        let age = now_s - self.last_s;
        if self.moved {
            BoardState::Moved
        } else if age > GONE_AFTER_S {
            BoardState::Gone
        } else if age > STALE_AFTER_S {
            BoardState::Stale
        } else {
            BoardState::Live
        }
    }

    fn live(&self, now_s: f64) -> bool {
        self.state(now_s) == BoardState::Live
    }

    /// The board restarted at `t_s`: its link sequence and clock start afresh.
    fn rebooted(&mut self, t_s: f64, clock_already_reset: bool) {
        self.reboots += 1;
        self.last_reboot_s = Some(t_s);
        self.link.reset();
        self.last_uptime_ms = None;
        if !clock_already_reset {
            self.fit.reset();
        }
    }

    /// Account `link_seq`; `false` if the frame is a duplicate (drop it).
    fn count_link(&mut self, link_seq: u16, hello: bool, t_s: f64) -> bool {
        let restart = hello
            && link_seq == 0
            && self
                .link
                .last()
                .is_some_and(|l| l.value != u32::from(u16::MAX));
        if restart {
            self.rebooted(t_s, false);
        }
        match self.link.observe(Seq {
            value: u32::from(link_seq),
            modulus: LINK_SEQ_MODULUS,
        }) {
            SeqStep::Gap(n) => self.lost += u64::from(n),
            SeqStep::Filled => {
                self.lost = self.lost.saturating_sub(1);
                self.reordered += 1;
            }
            SeqStep::Late => self.reordered += 1,
            SeqStep::Duplicate => {
                self.duplicates += 1;
                return false;
            }
            SeqStep::First | SeqStep::Next | SeqStep::Jump => {}
        }
        true
    }

    fn sensors(&self) -> Vec<u8> {
        let mut ids: Vec<u8> = self
            .hello
            .iter()
            .flat_map(|h| h.sensors.iter().map(|s| s.id))
            .chain(self.seen_sensors.iter().copied())
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    fn rate_hz(&self, now_s: f64) -> f64 {
        let n = self
            .arrivals
            .iter()
            .filter(|t| **t > now_s - RATE_WINDOW_S)
            .count();
        let span = (now_s - self.first_s).clamp(f64::MIN_POSITIVE, RATE_WINDOW_S);
        if n < 2 { 0.0 } else { n as f64 / span }
    }

    fn latency_ms(&self) -> Option<f64> {
        let mut d: Vec<f64> = self.delays.iter().copied().collect();
        if d.is_empty() {
            return None;
        }
        d.sort_by(f64::total_cmp);
        Some(d[d.len() / 2] / S_PER_MS)
    }
}

/// Settings of the board layer.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct BoardSettings {
    /// Boards allowed to send (empty: all).
    pub allow: AllowList,
}

/// Every board of one link; see the module docs.
#[derive(Clone, Debug, Default)]
pub struct BoardTable {
    settings: BoardSettings,
    boards: Vec<Board>,
    owners: BTreeMap<u8, BoardKey>,
    /// (sensor, ignored board) → last time the ignored board sent it.
    conflicts: BTreeMap<(u8, BoardKey), f64>,
    /// A FORWARD has been seen: the link carries boards.
    active: bool,
    /// The frames came through a dongle (layout 1): its own frames are the receiver's.
    radio: bool,
    receiver_fit: ClockFit,
    receiver_hello: Option<DeviceInfo>,
    receiver_status: Option<BoardStatus>,
    receiver_next_ping_s: f64,
    merged: Option<DeviceInfo>,
    not_allowed: u64,
    overflow: u64,
    cmd_seq: u16,
    newest_s: f64,
}

impl BoardTable {
    /// An empty table with `settings`.
    pub fn new(settings: BoardSettings) -> BoardTable {
        BoardTable {
            settings,
            ..BoardTable::default()
        }
    }

    /// Forget every board (a new connection); the settings stay.
    pub fn reset(&mut self) {
        *self = BoardTable::new(std::mem::take(&mut self.settings));
    }

    /// True once the link has carried a board's frame.
    pub fn active(&self) -> bool {
        self.active
    }

    fn index(&mut self, key: BoardKey, t_s: f64) -> Option<usize> {
        if let Some(i) = self.boards.iter().position(|b| b.key == key) {
            return Some(i);
        }
        if self.boards.len() >= MAX_BOARDS {
            let gone = self
                .boards
                .iter()
                .enumerate()
                .filter(|(_, b)| !b.live(t_s) && !self.owners.values().any(|k| *k == b.key))
                .min_by(|a, b| a.1.last_s.total_cmp(&b.1.last_s))
                .map(|(i, _)| i)?;
            self.boards.remove(gone);
        }
        self.boards.push(Board::new(key, t_s));
        Some(self.boards.len() - 1)
    }

    /// A board's frame received at chunk time `t_s`.
    pub fn on_forwarded(&mut self, t_s: f64, f: Forwarded, out: &mut Vec<Decoded>) {
        self.active = true;
        self.newest_s = self.newest_s.max(t_s);
        self.radio |= f.via == ForwardVia::Radio;
        let key = BoardKey {
            via: f.via,
            tag: f.board,
        };
        if !self.settings.allow.allows(key.via, key.tag) {
            self.not_allowed += 1;
            return;
        }
        let arrival = if f.via.is_host() {
            session_s_of_stamp(f.dongle_time_us, t_s).unwrap_or(t_s)
        } else {
            self.receiver_fit.sample(f.dongle_time_us, t_s).t_s
        };
        let Some(i) = self.index(key, t_s) else {
            self.overflow += 1;
            return;
        };
        let hello = matches!(*f.message, Message::Hello(_));
        let b = &mut self.boards[i];
        if !b.count_link(f.link_seq, hello, t_s) {
            return;
        }
        b.last_s = b.last_s.max(t_s);
        b.frames += 1;
        b.moved = false;
        if f.rssi_dbm.is_some() {
            b.rssi_dbm = f.rssi_dbm;
        }
        match *f.message {
            Message::Sample(s) => self.sample(i, s, arrival, out),
            Message::Hello(info) => self.hello(i, info, t_s, out),
            Message::Status(st) => self.status(i, st, t_s, out),
            Message::Pong { nonce, t_us } => {
                if let Some(tx) = session_s_of_stamp(nonce, arrival) {
                    self.boards[i].fit.pong(t_us, tx, arrival);
                }
            }
            Message::BoardStatus(bs) => {
                let b = &mut self.boards[i];
                if b.last_uptime_ms.is_some_and(|u| bs.uptime_ms < u) {
                    b.rebooted(t_s, false);
                }
                b.last_uptime_ms = Some(bs.uptime_ms);
                b.status = Some(bs);
            }
            Message::Log { level, text } => out.push(Decoded::Other(Message::Log {
                level,
                text: format!("{}: {text}", self.boards[i].key),
            })),
            _ => {}
        }
    }

    fn sample(&mut self, i: usize, s: Sample, arrival: f64, out: &mut Vec<Decoded>) {
        let id = s.sensor_id;
        let t = {
            let b = &mut self.boards[i];
            let t = match s.device_time_us {
                Some(us) => {
                    let m = b.fit.sample(us, arrival);
                    if m.rebooted {
                        b.rebooted(arrival, true);
                    }
                    m.t_s
                }
                None => arrival,
            };
            if !b.seen_sensors.contains(&id) {
                b.seen_sensors.push(id);
            }
            if b.arrivals.len() >= RATE_WINDOW_MAX {
                b.arrivals.pop_front();
            }
            b.arrivals.push_back(arrival);
            while b
                .arrivals
                .front()
                .is_some_and(|f| *f < arrival - RATE_WINDOW_S)
            {
                b.arrivals.pop_front();
            }
            if b.delays.len() >= LATENCY_KEPT {
                b.delays.pop_front();
            }
            b.delays.push_back(arrival - t);
            t
        };
        if self.claim(i, id, arrival) {
            out.push(Decoded::Sample(t, s));
        } else {
            self.boards[i].ignored += 1;
        }
    }

    /// May board `i` deliver sensor `id` at `t_s`? The first board to send an id owns it; a
    /// second one is ignored while the owner is live, and takes it over once it is not.
    fn claim(&mut self, i: usize, id: u8, t_s: f64) -> bool {
        let key = self.boards[i].key;
        match self.owners.get(&id).copied() {
            Some(owner) if owner == key => true,
            Some(owner) => {
                let owner_live = self
                    .boards
                    .iter()
                    .find(|b| b.key == owner)
                    .is_some_and(|b| b.live(t_s) && !b.moved);
                if owner_live {
                    self.conflicts.insert((id, key), t_s);
                    false
                } else {
                    self.owners.insert(id, key);
                    self.conflicts.retain(|(s, _), _| *s != id);
                    true
                }
            }
            None => {
                self.owners.insert(id, key);
                true
            }
        }
    }

    fn hello(&mut self, i: usize, info: DeviceInfo, t_s: f64, out: &mut Vec<Decoded>) {
        let ids: Vec<u8> = info.sensors.iter().map(|s| s.id).collect();
        self.detect_move(i, &info, t_s);
        self.boards[i].hello = Some(info);
        for id in ids {
            self.claim(i, id, t_s);
        }
        self.emit_merged(out);
    }

    /// A board with exactly the sensors of a silent one came back from another address: it
    /// moved (the old entry says so and gives its sensors up).
    fn detect_move(&mut self, i: usize, info: &DeviceInfo, t_s: f64) {
        let mut ids: Vec<u8> = info.sensors.iter().map(|s| s.id).collect();
        ids.sort_unstable();
        if ids.is_empty() {
            return;
        }
        let key = self.boards[i].key;
        let from = self.boards.iter().position(|b| {
            b.key != key
                && b.key.via == key.via
                && !b.live(t_s)
                && !b.moved
                && b.sensors() == ids
                && b.hello.as_ref().map(|h| &h.firmware) == Some(&info.firmware)
        });
        let Some(j) = from else { return };
        let old = self.boards[j].key;
        self.boards[j].moved = true;
        self.boards[i].moved_from = Some(old.to_string());
        for owner in self.owners.values_mut().filter(|k| **k == old) {
            *owner = key;
        }
    }

    fn status(&mut self, i: usize, mut st: DeviceStatus, t_s: f64, out: &mut Vec<Decoded>) {
        let key = self.boards[i].key;
        {
            let b = &mut self.boards[i];
            if b.last_uptime_ms.is_some_and(|u| st.uptime_ms < u) {
                b.rebooted(t_s, false);
            }
            b.last_uptime_ms = Some(st.uptime_ms);
        }
        // Only the sensors this board owns; the uptime on the session clock (boards' uptimes
        // interleaved would look like restarts).
        st.sensors.retain(|s| self.owners.get(&s.id) == Some(&key));
        st.uptime_ms = (t_s / S_PER_MS).clamp(0.0, f64::from(u32::MAX)) as u32;
        out.push(Decoded::Other(Message::Status(st)));
    }

    /// The HELLO the rest of armcap sees: every owned sensor's entry from its board's HELLO,
    /// emitted when it changes.
    fn emit_merged(&mut self, out: &mut Vec<Decoded>) {
        let mut sensors = Vec::new();
        let mut firmware: Vec<String> = Vec::new();
        for (id, key) in &self.owners {
            let Some(h) = self
                .boards
                .iter()
                .find(|b| b.key == *key)
                .and_then(|b| b.hello.as_ref())
            else {
                continue;
            };
            if let Some(s) = h.sensors.iter().find(|s| s.id == *id) {
                sensors.push(s.clone());
            }
            if !firmware.contains(&h.firmware) {
                firmware.push(h.firmware.clone());
            }
        }
        let boards = self.boards.iter().filter(|b| b.hello.is_some()).count();
        let plural = if boards == 1 { "" } else { "s" };
        let merged = DeviceInfo {
            firmware: format!("{} ({boards} board{plural})", firmware.join(", ")),
            sensors,
        };
        if self.merged.as_ref() != Some(&merged) {
            self.merged = Some(merged.clone());
            out.push(Decoded::Other(Message::Hello(merged)));
        }
    }

    /// A frame of the receiver itself (a dongle's HELLO, BOARD_STATUS, PONG) once the link
    /// carries boards; what is not the receiver's own business is passed on.
    pub fn on_receiver(&mut self, t_s: f64, m: Message, out: &mut Vec<Decoded>) {
        self.newest_s = self.newest_s.max(t_s);
        match m {
            Message::Hello(info) => self.receiver_hello = Some(info),
            Message::BoardStatus(bs) => self.receiver_status = Some(bs),
            Message::Pong { nonce, t_us } => {
                if let Some(tx) = session_s_of_stamp(nonce, t_s) {
                    self.receiver_fit.pong(t_us, tx, t_s);
                }
            }
            Message::Status(_) => {}
            other => out.push(Decoded::Other(other)),
        }
    }

    /// Host → device bytes the link should send by `now_s`: a PING (nonce = the session µs it
    /// leaves at) to every live board once per [`PING_INTERVAL_S`] (in a SEND_TO for its tag),
    /// and to a dongle itself.
    pub fn outgoing(&mut self, now_s: f64, out: &mut Vec<u8>) {
        if !self.active {
            return;
        }
        let nonce = stamp_of_session_s(now_s);
        for b in self
            .boards
            .iter_mut()
            .filter(|b| !b.moved && now_s - b.last_s <= STALE_AFTER_S)
        {
            if now_s < b.next_ping_s {
                continue;
            }
            b.next_ping_s = now_s + PING_INTERVAL_S;
            let seq = self.cmd_seq;
            self.cmd_seq = self.cmd_seq.wrapping_add(1);
            encode_send_to(seq, b.key.tag, b.cmd_seq, &Command::Ping { nonce }, out);
            b.cmd_seq = b.cmd_seq.wrapping_add(1);
        }
        if self.radio && now_s >= self.receiver_next_ping_s {
            self.receiver_next_ping_s = now_s + PING_INTERVAL_S;
            let seq = self.cmd_seq;
            self.cmd_seq = self.cmd_seq.wrapping_add(1);
            encode_command(seq, &Command::Ping { nonce }, out);
        }
    }

    /// Host → device frames (e.g. a calibration cue) addressed for this link: through a dongle
    /// every board gets them in a SEND_TO to all; armcap's own intakes send plain frames to
    /// every board themselves.
    pub fn address(&mut self, bytes: &[u8]) -> Vec<u8> {
        if !self.radio {
            return bytes.to_vec();
        }
        let mut out = Vec::with_capacity(bytes.len() * 2);
        for enc in bytes.split(|b| *b == 0).filter(|c| !c.is_empty()) {
            let Ok(f) = crate::protocol::frame::decode_frame(enc) else {
                continue;
            };
            let inner = crate::protocol::frame::frame_bytes(f.msg_type, f.link_seq, &f.payload);
            let seq = self.cmd_seq;
            self.cmd_seq = self.cmd_seq.wrapping_add(1);
            send_to_raw(seq, BoardTag::BROADCAST, &inner, &mut out);
        }
        out
    }

    /// Every board at `now_s`.
    pub fn report(&self, now_s: f64) -> BoardsReport {
        let conflicts: Vec<SensorConflict> = self
            .conflicts
            .iter()
            .filter(|(_, last)| now_s - **last <= GONE_AFTER_S)
            .filter_map(|((id, ignored), _)| {
                Some(SensorConflict {
                    sensor: *id,
                    used: self.owners.get(id)?.to_string(),
                    ignored: ignored.to_string(),
                })
            })
            .collect();
        let boards = self
            .boards
            .iter()
            .map(|b| {
                let name = b.key.to_string();
                let mut mine: Vec<u8> = conflicts
                    .iter()
                    .filter(|c| c.ignored == name || c.used == name)
                    .map(|c| c.sensor)
                    .collect();
                mine.dedup();
                BoardReport {
                    name,
                    via: Some(b.key.via),
                    state: b.state(now_s),
                    firmware: b.hello.as_ref().map(|h| h.firmware.clone()),
                    sensors: b.sensors(),
                    frames: b.frames,
                    lost_frames: b.lost,
                    duplicates: b.duplicates,
                    reordered: b.reordered,
                    rate_hz: b.rate_hz(now_s),
                    latency_ms: b.latency_ms(),
                    rtt_ms: b.fit.rtt_s().map(|r| r / S_PER_MS),
                    offset_s: b.fit.offset_s(),
                    drift_ppm: b.fit.drift_ppm(),
                    rssi_dbm: b.rssi_dbm.or(b.status.and_then(|s| s.rssi_dbm)),
                    battery_mv: b.status.and_then(|s| s.battery_mv),
                    board_status: b.status,
                    reboots: b.reboots,
                    since_reboot_s: b.last_reboot_s.map(|t| now_s - t),
                    moved_from: b.moved_from.clone(),
                    age_s: now_s - b.last_s,
                    conflicts: mine,
                    ignored_samples: b.ignored,
                }
            })
            .collect();
        BoardsReport {
            boards,
            conflicts,
            receiver: self.radio.then(|| ReceiverReport {
                firmware: self.receiver_hello.as_ref().map(|h| h.firmware.clone()),
                board_status: self.receiver_status,
                drift_ppm: self.receiver_fit.drift_ppm(),
                rtt_ms: self.receiver_fit.rtt_s().map(|r| r / S_PER_MS),
            }),
            not_allowed: self.not_allowed,
            overflow: self.overflow,
            intake: None,
        }
    }
}

/// A SEND_TO frame around an already-encoded (decoded bytes) command frame.
fn send_to_raw(link_seq: u16, board: BoardTag, inner: &[u8], out: &mut Vec<u8>) {
    use crate::protocol::frame::{SEND_TO_HEADER_LEN, WIRELESS_LAYOUT_V1, encode_frame, msg};
    let mut p = Vec::with_capacity(SEND_TO_HEADER_LEN + inner.len());
    p.extend_from_slice(&[WIRELESS_LAYOUT_V1, SEND_TO_HEADER_LEN as u8]);
    p.extend_from_slice(&board.0);
    p.extend_from_slice(inner);
    encode_frame(msg::SEND_TO, link_seq, &p, out);
}
