//! Wireless additions to the frame protocol: BOARD_STATUS (0x21), the dongle's FORWARD
//! envelope (0x40) and the host's SEND_TO envelope (0x86). Layouts: `docs/PROTOCOLS.md`,
//! "Wireless boards"; the firmware side is `firmware/common/wireless.h`.
//!
//! Owns their byte layouts (decode, and encode for tests and simulators) and the one piece of
//! per-board state a FORWARD stream needs: each board's HELLO scales. Every payload starts
//! with a layout byte; a later layout only appends (FORWARD and SEND_TO say where their inner
//! frame starts), so this decoder reads layout ≥ 1. Must not do I/O or count link statistics
//! (the parent decoder does; a forwarded board's own `link_seq` is handed out, not counted).

use super::{
    MAX_FRAME, MAX_PAYLOAD, OVERHEAD, PROTO_V1, Scales, cobs_encode, crc16_ccitt_false, msg,
    parse_body,
};
use crate::protocol::Message;
use std::collections::HashMap;

/// Layout version of the three wireless payloads.
pub const WIRELESS_LAYOUT_V1: u8 = 1;
/// FORWARD layout 2 (made by armcap itself, never by a dongle): layout 1 plus one byte, `via`,
/// saying what received the inner frame and so which clock `rx_us` is on.
pub const WIRELESS_LAYOUT_V2: u8 = 2;
/// FORWARD header length in layout 2.
pub const FORWARD_HEADER_LEN_V2: usize = FORWARD_HEADER_LEN + 1;
/// Largest board frame (decoded) a layout-2 FORWARD carries.
pub const MAX_HOST_FORWARDED_FRAME: usize = MAX_PAYLOAD - FORWARD_HEADER_LEN_V2;
/// BOARD_STATUS payload length in layout 1.
pub const BOARD_STATUS_LEN: usize = 16;
/// FORWARD header length in layout 1 (where the inner frame starts).
pub const FORWARD_HEADER_LEN: usize = 13;
/// SEND_TO header length in layout 1 (where the inner frame starts).
pub const SEND_TO_HEADER_LEN: usize = 8;
/// Largest board frame (decoded) a FORWARD carries.
pub const MAX_FORWARDED_FRAME: usize = MAX_PAYLOAD - FORWARD_HEADER_LEN;
/// RSSI byte meaning "not known".
pub const RSSI_UNKNOWN: i8 = 127;
/// Battery field meaning "no measurement".
pub const BATTERY_UNKNOWN: u16 = 0xFFFF;
/// Wi-Fi channel byte meaning "not known".
const CHANNEL_UNKNOWN: u8 = 0;
/// Frame header (proto, type, link_seq) and CRC lengths.
const FRAME_HEADER: usize = 4;
const FRAME_CRC: usize = 2;
/// Bytes of a board tag (an ESP-NOW MAC address).
const MAC_LEN: usize = 6;
/// Boards whose HELLO scales are kept (ESP-NOW allows ~20 peers); more use the defaults, so a
/// damaged stream cannot grow the table without bound.
const MAX_BOARDS: usize = 64;
/// Offsets shared by both envelopes: layout (0), header length, MAC.
const AT_HEADER_LEN: usize = 1;
const AT_MAC: usize = 2;
/// BOARD_STATUS field offsets (layout 1).
const BS_LINK: usize = 1;
const BS_BATTERY: usize = 2;
const BS_RSSI: usize = 4;
const BS_CHANNEL: usize = 5;
const BS_RECONNECTS: usize = 6;
const BS_UPTIME: usize = 8;
const BS_DROPPED: usize = 12;
/// FORWARD only: RSSI and the dongle's receive time after the MAC.
const AT_RSSI: usize = AT_MAC + MAC_LEN;
const AT_RX_US: usize = AT_RSSI + 1;
/// FORWARD layout 2: the `via` byte after the receive time.
const AT_VIA: usize = AT_RX_US + 4;

/// A board behind a dongle: its ESP-NOW MAC address, in transmission order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BoardTag(pub [u8; 6]);

impl BoardTag {
    /// SEND_TO to this tag goes to every board the dongle has heard.
    pub const BROADCAST: BoardTag = BoardTag([0xFF; 6]);

    /// The tag of a board heard on a UDP socket: its IPv4 address, then its port big-endian.
    pub fn from_ipv4(addr: std::net::SocketAddrV4) -> BoardTag {
        let [a, b, c, d] = addr.ip().octets();
        let [p, q] = addr.port().to_be_bytes();
        BoardTag([a, b, c, d, p, q])
    }

    /// The UDP address a tag made by [`BoardTag::from_ipv4`] stands for.
    pub fn to_ipv4(self) -> std::net::SocketAddrV4 {
        let [a, b, c, d, p, q] = self.0;
        std::net::SocketAddrV4::new(
            std::net::Ipv4Addr::new(a, b, c, d),
            u16::from_be_bytes([p, q]),
        )
    }
}

/// What received a forwarded frame, and so which clock its `rx_us` is on (FORWARD layout 2;
/// layout 1 is always [`ForwardVia::Radio`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ForwardVia {
    /// 0: a dongle's radio (ESP-NOW); `rx_us` is the dongle's clock, the tag the board's MAC.
    Radio,
    /// 1: armcap's own UDP socket; `rx_us` is session time in µs, the tag the sender's IPv4
    /// address and port ([`BoardTag::from_ipv4`]).
    HostUdp,
    /// 2: one of armcap's serial ports; `rx_us` is session time in µs, the tag the port's index
    /// in its last byte.
    HostSerial,
    /// A code this reader does not know.
    Other(u8),
}

impl ForwardVia {
    /// The `via` byte.
    pub fn byte(self) -> u8 {
        match self {
            ForwardVia::Radio => 0,
            ForwardVia::HostUdp => 1,
            ForwardVia::HostSerial => 2,
            ForwardVia::Other(n) => n,
        }
    }

    fn from_byte(b: u8) -> ForwardVia {
        match b {
            0 => ForwardVia::Radio,
            1 => ForwardVia::HostUdp,
            2 => ForwardVia::HostSerial,
            n => ForwardVia::Other(n),
        }
    }

    /// True if `rx_us` is on the session clock (armcap received the frame itself).
    pub fn is_host(self) -> bool {
        matches!(self, ForwardVia::HostUdp | ForwardVia::HostSerial)
    }
}

impl std::fmt::Display for BoardTag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [a, b, c, d, e, g] = self.0;
        write!(f, "{a:02x}:{b:02x}:{c:02x}:{d:02x}:{e:02x}:{g:02x}")
    }
}

/// How the device that sent a BOARD_STATUS reaches the host (`link` byte).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoardLink {
    /// 0: wired serial port.
    Serial,
    /// 1: Wi-Fi, frames in UDP datagrams.
    WifiUdp,
    /// 2: ESP-NOW to a dongle.
    EspNow,
    /// 3: the ESP-NOW dongle itself.
    Dongle,
    /// A code this reader does not know.
    Other(u8),
}

impl BoardLink {
    fn from_byte(b: u8) -> Self {
        match b {
            0 => BoardLink::Serial,
            1 => BoardLink::WifiUdp,
            2 => BoardLink::EspNow,
            3 => BoardLink::Dongle,
            n => BoardLink::Other(n),
        }
    }

    fn byte(self) -> u8 {
        match self {
            BoardLink::Serial => 0,
            BoardLink::WifiUdp => 1,
            BoardLink::EspNow => 2,
            BoardLink::Dongle => 3,
            BoardLink::Other(n) => n,
        }
    }
}

/// A BOARD_STATUS: the link health of a wireless board (or of the dongle itself).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoardStatus {
    /// How the device reaches the host.
    pub link: BoardLink,
    /// Battery voltage, mV; `None` = no measurement.
    pub battery_mv: Option<u16>,
    /// Access-point RSSI (UDP) or of the last packet from the dongle (ESP-NOW), dBm.
    pub rssi_dbm: Option<i8>,
    /// Wi-Fi channel.
    pub channel: Option<u8>,
    /// Times the link came back after a loss, since boot (saturates at 65535).
    pub reconnects: u16,
    /// Device uptime, ms.
    pub uptime_ms: u32,
    /// Frames the device could not send (radio refused, no ACK, queue full), since boot.
    pub dropped_frames: u32,
}

/// A FORWARD: one board's frame as the dongle received it, decoded with that board's scales.
#[derive(Clone, Debug, PartialEq)]
pub struct Forwarded {
    /// Which board (its MAC).
    pub board: BoardTag,
    /// Signal strength of the packet that carried it, dBm.
    pub rssi_dbm: Option<i8>,
    /// The dongle's µs clock when the packet arrived (wraps like every device clock).
    pub dongle_time_us: u32,
    /// The board's own link sequence (count its gaps per board).
    pub link_seq: u16,
    /// The board's message (never a `Problem`: a bad inner frame fails the whole FORWARD).
    pub message: Box<Message>,
    /// What received it (layout 2; a dongle's layout 1 is [`ForwardVia::Radio`]).
    pub via: ForwardVia,
}

/// HELLO scales per board behind a dongle.
#[derive(Debug, Default)]
pub(super) struct BoardScales {
    boards: HashMap<BoardTag, HashMap<u8, Scales>>,
}

impl BoardScales {
    /// Scales of one sensor of one board (defaults until its HELLO arrived).
    pub(super) fn get(&self, board: BoardTag, sensor_id: u8) -> Scales {
        self.boards
            .get(&board)
            .and_then(|m| m.get(&sensor_id))
            .copied()
            .unwrap_or(Scales::DEFAULT)
    }

    fn with<R>(&mut self, board: BoardTag, f: impl FnOnce(&mut HashMap<u8, Scales>) -> R) -> R {
        if self.boards.len() >= MAX_BOARDS && !self.boards.contains_key(&board) {
            return f(&mut HashMap::new());
        }
        f(self.boards.entry(board).or_default())
    }
}

fn unknown_if<T: PartialEq>(v: T, unknown: T) -> Option<T> {
    (v != unknown).then_some(v)
}

/// Parse a BOARD_STATUS payload: layout 1 exactly [`BOARD_STATUS_LEN`] bytes; a later layout
/// at least that (the fields it appends are skipped).
pub(super) fn parse_board_status(p: &[u8]) -> Result<BoardStatus, String> {
    let bad = || format!("malformed BOARD_STATUS ({} payload bytes)", p.len());
    let layout = *p.first().ok_or_else(bad)?;
    let fits = match layout {
        0 => false,
        WIRELESS_LAYOUT_V1 => p.len() == BOARD_STATUS_LEN,
        _ => p.len() >= BOARD_STATUS_LEN,
    };
    if !fits {
        return Err(bad());
    }
    let u16_at = |i: usize| u16::from_le_bytes([p[i], p[i + 1]]);
    let u32_at = |i: usize| u32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]]);
    Ok(BoardStatus {
        link: BoardLink::from_byte(p[BS_LINK]),
        battery_mv: unknown_if(u16_at(BS_BATTERY), BATTERY_UNKNOWN),
        rssi_dbm: unknown_if(p[BS_RSSI] as i8, RSSI_UNKNOWN),
        channel: unknown_if(p[BS_CHANNEL], CHANNEL_UNKNOWN),
        reconnects: u16_at(BS_RECONNECTS),
        uptime_ms: u32_at(BS_UPTIME),
        dropped_frames: u32_at(BS_DROPPED),
    })
}

/// Parse a FORWARD payload: check the inner frame (length, CRC, version) and decode it with
/// the board's own scales (its forwarded HELLO updates them).
pub(super) fn parse_forward(p: &[u8], boards: &mut BoardScales) -> Result<Message, String> {
    if p.len() < FORWARD_HEADER_LEN || p[0] < WIRELESS_LAYOUT_V1 {
        return Err(format!("malformed FORWARD ({} payload bytes)", p.len()));
    }
    let header = usize::from(p[AT_HEADER_LEN]);
    if header < FORWARD_HEADER_LEN || header > p.len() {
        return Err(format!(
            "FORWARD header length {header} of {} bytes",
            p.len()
        ));
    }
    let mut mac = [0u8; MAC_LEN];
    mac.copy_from_slice(&p[AT_MAC..AT_MAC + MAC_LEN]);
    let board = BoardTag(mac);
    let inner = &p[header..];
    let why = |w: &str| format!("FORWARD from {board}: {w}");
    let n = inner.len();
    if !(OVERHEAD..=MAX_FRAME).contains(&n) {
        return Err(why(&format!("inner frame of {n} bytes")));
    }
    let (body_crc, crc) = inner.split_at(n - FRAME_CRC);
    if crc16_ccitt_false(body_crc) != u16::from_le_bytes([crc[0], crc[1]]) {
        return Err(why("inner CRC mismatch"));
    }
    if inner[0] != PROTO_V1 {
        return Err(why(&format!("inner protocol version {}", inner[0])));
    }
    if inner[1] == msg::FORWARD {
        return Err(why("nested FORWARD"));
    }
    let body = &inner[FRAME_HEADER..n - FRAME_CRC];
    let message = boards
        .with(board, |scales| parse_body(inner[1], body, scales))
        .map_err(|e| why(&e))?;
    let rx = &p[AT_RX_US..AT_RX_US + 4];
    let via = if p[0] >= WIRELESS_LAYOUT_V2 && header >= FORWARD_HEADER_LEN_V2 {
        ForwardVia::from_byte(p[AT_VIA])
    } else {
        ForwardVia::Radio
    };
    Ok(Message::Forwarded(Forwarded {
        board,
        rssi_dbm: unknown_if(p[AT_RSSI] as i8, RSSI_UNKNOWN),
        dongle_time_us: u32::from_le_bytes([rx[0], rx[1], rx[2], rx[3]]),
        link_seq: u16::from_le_bytes([inner[2], inner[3]]),
        message: Box::new(message),
        via,
    }))
}

/// The decoded bytes of one frame (proto, type, link_seq, payload, CRC), no COBS: what a
/// FORWARD or SEND_TO carries. A payload longer than [`MAX_PAYLOAD`] is truncated.
pub fn frame_bytes(msg_type: u8, link_seq: u16, payload: &[u8]) -> Vec<u8> {
    let payload = &payload[..payload.len().min(MAX_PAYLOAD)];
    let mut raw = Vec::with_capacity(payload.len() + OVERHEAD);
    raw.extend_from_slice(&[PROTO_V1, msg_type]);
    raw.extend_from_slice(&link_seq.to_le_bytes());
    raw.extend_from_slice(payload);
    let crc = crc16_ccitt_false(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    raw
}

/// COBS + delimiter around decoded frame bytes.
fn wire(raw: &[u8], out: &mut Vec<u8>) {
    cobs_encode(raw, out);
    out.push(0);
}

/// Encode a BOARD_STATUS frame (layout 1; wire bytes, delimiter included).
pub fn encode_board_status(link_seq: u16, s: &BoardStatus, out: &mut Vec<u8>) {
    let mut p = Vec::with_capacity(BOARD_STATUS_LEN);
    p.extend_from_slice(&[WIRELESS_LAYOUT_V1, s.link.byte()]);
    p.extend_from_slice(&s.battery_mv.unwrap_or(BATTERY_UNKNOWN).to_le_bytes());
    p.push(s.rssi_dbm.unwrap_or(RSSI_UNKNOWN) as u8);
    p.push(s.channel.unwrap_or(CHANNEL_UNKNOWN));
    p.extend_from_slice(&s.reconnects.to_le_bytes());
    p.extend_from_slice(&s.uptime_ms.to_le_bytes());
    p.extend_from_slice(&s.dropped_frames.to_le_bytes());
    wire(&frame_bytes(msg::BOARD_STATUS, link_seq, &p), out);
}

/// Encode a FORWARD frame (what a dongle sends) around `inner`, a board's decoded frame
/// (at most [`MAX_FORWARDED_FRAME`] bytes; longer is truncated, so it will not decode).
pub fn encode_forward(
    link_seq: u16,
    board: BoardTag,
    rssi_dbm: Option<i8>,
    dongle_time_us: u32,
    inner: &[u8],
    out: &mut Vec<u8>,
) {
    let mut p = Vec::with_capacity(FORWARD_HEADER_LEN + inner.len());
    p.extend_from_slice(&[WIRELESS_LAYOUT_V1, FORWARD_HEADER_LEN as u8]);
    p.extend_from_slice(&board.0);
    p.push(rssi_dbm.unwrap_or(RSSI_UNKNOWN) as u8);
    p.extend_from_slice(&dongle_time_us.to_le_bytes());
    p.extend_from_slice(&inner[..inner.len().min(MAX_FORWARDED_FRAME)]);
    wire(&frame_bytes(msg::FORWARD, link_seq, &p), out);
}

/// Encode a layout-2 FORWARD frame, as armcap wraps a frame it received itself (a UDP
/// datagram's, a serial port's): `inner` (at most [`MAX_HOST_FORWARDED_FRAME`] bytes; longer is
/// truncated, so it will not decode) from `board`, received via `via` at `rx_us` (session
/// time, µs, wrapping). No RSSI.
pub fn encode_host_forward(
    link_seq: u16,
    board: BoardTag,
    via: ForwardVia,
    rx_us: u32,
    inner: &[u8],
    out: &mut Vec<u8>,
) {
    let mut p = Vec::with_capacity(FORWARD_HEADER_LEN_V2 + inner.len());
    p.extend_from_slice(&[WIRELESS_LAYOUT_V2, FORWARD_HEADER_LEN_V2 as u8]);
    p.extend_from_slice(&board.0);
    p.push(RSSI_UNKNOWN as u8);
    p.extend_from_slice(&rx_us.to_le_bytes());
    p.push(via.byte());
    p.extend_from_slice(&inner[..inner.len().min(MAX_HOST_FORWARDED_FRAME)]);
    wire(&frame_bytes(msg::FORWARD, link_seq, &p), out);
}

/// Encode a SEND_TO frame: host command `cmd`, numbered `inner_seq` in that board's own
/// command sequence, for `board` ([`BoardTag::BROADCAST`] = every board), sent to the dongle
/// as frame `link_seq`.
pub fn encode_send_to(
    link_seq: u16,
    board: BoardTag,
    inner_seq: u16,
    cmd: &super::Command,
    out: &mut Vec<u8>,
) {
    let inner = frame_bytes(cmd.msg_type(), inner_seq, &cmd.payload());
    let mut p = Vec::with_capacity(SEND_TO_HEADER_LEN + inner.len());
    p.extend_from_slice(&[WIRELESS_LAYOUT_V1, SEND_TO_HEADER_LEN as u8]);
    p.extend_from_slice(&board.0);
    p.extend_from_slice(&inner);
    wire(&frame_bytes(msg::SEND_TO, link_seq, &p), out);
}
