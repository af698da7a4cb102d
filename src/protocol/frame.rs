//! armcap frame protocol v1: COBS frames delimited by 0x00, CRC-16/CCITT-FALSE, little-endian.
//!
//! Layout (decoded): `proto` u8 = 1, `msg_type` u8, `link_seq` u16, payload, CRC u16 over all
//! bytes before it. See `../shared/specs/wire-protocol.md` §1 and `docs/PROTOCOLS.md`.

mod cue;
mod encode;
mod wireless;

pub use cue::{decode_cues, encode_cue};

pub use encode::{
    ALL_SENSORS, Command, CommandEncoder, MAX_PAYLOAD, encode_command, encode_frame, encode_hello,
    encode_log, encode_pong, encode_sample, encode_status,
};

pub use wireless::{
    BATTERY_UNKNOWN, BOARD_STATUS_LEN, BoardLink, BoardStatus, BoardTag, FORWARD_HEADER_LEN,
    FORWARD_HEADER_LEN_V2, ForwardVia, Forwarded, MAX_FORWARDED_FRAME, MAX_HOST_FORWARDED_FRAME,
    RSSI_UNKNOWN, SEND_TO_HEADER_LEN, WIRELESS_LAYOUT_V1, WIRELESS_LAYOUT_V2, encode_board_status,
    encode_forward, encode_host_forward, encode_send_to, frame_bytes,
};

use super::{
    Decoder, DeviceInfo, DeviceStatus, GarbageRun, LinkStats, Message, Problem, Sample,
    SampleFlags, SensorInfo, SensorStatus, Seq, SeqStep, SeqTracker, is_text_byte,
};

/// Protocol version byte.
pub const PROTO_V1: u8 = 0x01;
/// Largest decoded frame, bytes.
pub const MAX_FRAME: usize = 255;
/// Header (4) + CRC (2): the smallest decoded frame.
pub const OVERHEAD: usize = 6;
/// Largest COBS encoding of a [`MAX_FRAME`]-byte frame (one code byte per 254 data bytes + 1).
pub const MAX_ENCODED: usize = MAX_FRAME + MAX_FRAME / 254 + 1;
/// Smallest COBS encoding of an [`OVERHEAD`]-byte frame.
const MIN_ENCODED: usize = OVERHEAD + 1;
/// The link sequence is a u16.
const LINK_SEQ_MODULUS: u32 = 1 << 16;
/// SAMPLE payload bytes before the optional parts.
const SAMPLE_HEADER_LEN: usize = 10;

/// Message type codes.
pub mod msg {
    /// Device description.
    pub const HELLO: u8 = 0x01;
    /// Answer to PING.
    pub const PONG: u8 = 0x04;
    /// One sensor sample.
    pub const SAMPLE: u8 = 0x10;
    /// Device status.
    pub const STATUS: u8 = 0x20;
    /// Log text.
    pub const LOG: u8 = 0x30;
    /// Host → device: ask for HELLO.
    pub const HELLO_REQ: u8 = 0x80;
    /// Host → device: streaming on/off.
    pub const STREAM: u8 = 0x81;
    /// Host → device: choose SAMPLE fields.
    pub const SET_FIELDS: u8 = 0x82;
    /// Host → device: ping with nonce.
    pub const PING: u8 = 0x84;
    /// Host → device: what the subject is asked to do (see [`super::encode_cue`]).
    pub const CUE: u8 = 0x85;
    /// Wireless board status: battery, RSSI, reconnects, uptime (see [`super::BoardStatus`]).
    pub const BOARD_STATUS: u8 = 0x21;
    /// Dongle → host: one board's complete frame with its tag (see [`super::Forwarded`]).
    pub const FORWARD: u8 = 0x40;
    /// Host → dongle: one command frame for one board (see [`super::encode_send_to`]).
    pub const SEND_TO: u8 = 0x86;
}

/// SAMPLE `fields` bits.
pub mod field {
    /// Quaternion, 4 × i16 Q14.
    pub const QUAT: u8 = 0x01;
    /// Accelerometer, 3 × i16 raw.
    pub const ACCEL: u8 = 0x02;
    /// Gyroscope, 3 × i16 raw.
    pub const GYRO: u8 = 0x04;
    /// Magnetometer, 3 × i16 raw.
    pub const MAG: u8 = 0x08;
}

/// Q14 fixed point: 1.0 = 16384.
pub const Q14_ONE: f64 = 16384.0;
/// 1 gauss = 100 µT.
const UT_PER_GAUSS: f64 = 100.0;
/// HMC5883L overflow marker in any magnetometer axis.
pub const MAG_OVERFLOW: i16 = -4096;

/// Raw-to-SI scales for one sensor, from HELLO or the spec's defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scales {
    /// LSB per g.
    pub accel_lsb_per_g: f64,
    /// LSB per °/s.
    pub gyro_lsb_per_dps: f64,
    /// LSB per gauss.
    pub mag_lsb_per_gauss: f64,
}

impl Scales {
    /// MPU6050 after DMP init (±2 g, ±2000 °/s) and HMC5883L default gain.
    pub const DEFAULT: Scales = Scales {
        accel_lsb_per_g: 16384.0,
        gyro_lsb_per_dps: 16.4,
        mag_lsb_per_gauss: 1090.0,
    };
}

/// CRC-16/CCITT-FALSE polynomial.
const CRC_POLY: u16 = 0x1021;

/// Byte-at-a-time table for [`crc16_ccitt_false`].
const CRC_TABLE: [u16; 256] = {
    let mut t = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ CRC_POLY
            } else {
                crc << 1
            };
            bit += 1;
        }
        t[i] = crc;
        i += 1;
    }
    t
};

/// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0.
pub fn crc16_ccitt_false(data: &[u8]) -> u16 {
    data.iter().fold(0xFFFF, |crc, &b| {
        (crc << 8) ^ CRC_TABLE[usize::from((crc >> 8) as u8 ^ b)]
    })
}

/// COBS-encode `data` into `out` (no trailing delimiter).
pub fn cobs_encode(data: &[u8], out: &mut Vec<u8>) {
    let mut code_idx = out.len();
    out.push(0);
    let mut code: u8 = 1;
    for &b in data {
        if b == 0 {
            out[code_idx] = code;
            code_idx = out.len();
            out.push(0);
            code = 1;
        } else {
            out.push(b);
            code += 1;
            if code == 0xFF {
                out[code_idx] = code;
                code_idx = out.len();
                out.push(0);
                code = 1;
            }
        }
    }
    out[code_idx] = code;
}

/// COBS-decode one frame (without its delimiter). `None` if the encoding is invalid.
pub fn cobs_decode(data: &[u8], out: &mut Vec<u8>) -> Option<()> {
    out.clear();
    let mut i = 0;
    while i < data.len() {
        let code = data[i] as usize;
        if code == 0 || i + code > data.len() {
            return None;
        }
        out.extend_from_slice(&data[i + 1..i + code]);
        i += code;
        if code < 0xFF && i < data.len() {
            out.push(0);
        }
    }
    Some(())
}

/// A SAMPLE as it travels: raw integers, exactly the wire fields.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RawSampleFrame {
    /// Sensor id.
    pub sensor_id: u8,
    /// Device flags byte.
    pub flags: u8,
    /// Per-sensor sequence.
    pub sample_seq: u16,
    /// Device µs clock.
    pub t_us: u32,
    /// Q14 quaternion w, x, y, z.
    pub quat: Option<[i16; 4]>,
    /// Raw accelerometer.
    pub accel: Option<[i16; 3]>,
    /// Raw gyroscope.
    pub gyro: Option<[i16; 3]>,
    /// Raw magnetometer (X, Y, Z).
    pub mag: Option<[i16; 3]>,
}

impl RawSampleFrame {
    /// The `fields` byte implied by which parts are present.
    pub fn fields(&self) -> u8 {
        let mut f = 0;
        if self.quat.is_some() {
            f |= field::QUAT;
        }
        if self.accel.is_some() {
            f |= field::ACCEL;
        }
        if self.gyro.is_some() {
            f |= field::GYRO;
        }
        if self.mag.is_some() {
            f |= field::MAG;
        }
        f
    }

    /// SAMPLE payload bytes.
    pub fn payload(&self) -> Vec<u8> {
        let mut p = Vec::with_capacity(38);
        p.extend_from_slice(&[self.sensor_id, self.fields(), self.flags, 0]);
        p.extend_from_slice(&self.sample_seq.to_le_bytes());
        p.extend_from_slice(&self.t_us.to_le_bytes());
        let parts: [Option<&[i16]>; 4] = [
            self.quat.as_ref().map(|v| &v[..]),
            self.accel.as_ref().map(|v| &v[..]),
            self.gyro.as_ref().map(|v| &v[..]),
            self.mag.as_ref().map(|v| &v[..]),
        ];
        for v in parts.into_iter().flatten() {
            for x in v {
                p.extend_from_slice(&x.to_le_bytes());
            }
        }
        p
    }
}

/// Little-endian cursor over a payload; every read is bounds-checked.
struct Cursor<'a> {
    b: &'a [u8],
    i: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let s = self.b.get(self.i..self.i + n)?;
        self.i += n;
        Some(s)
    }
    fn u8(&mut self) -> Option<u8> {
        self.take(1).map(|s| s[0])
    }
    fn u16(&mut self) -> Option<u16> {
        self.take(2).map(|s| u16::from_le_bytes([s[0], s[1]]))
    }
    fn i16(&mut self) -> Option<i16> {
        self.take(2).map(|s| i16::from_le_bytes([s[0], s[1]]))
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4)
            .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn f32(&mut self) -> Option<f32> {
        self.u32().map(f32::from_bits)
    }
    fn i16x<const N: usize>(&mut self) -> Option<[i16; N]> {
        let mut v = [0i16; N];
        for x in &mut v {
            *x = self.i16()?;
        }
        Some(v)
    }
    fn done(&self) -> bool {
        self.i == self.b.len()
    }
}

/// Parse a SAMPLE payload into its raw wire fields.
pub fn parse_sample_payload(p: &[u8]) -> Result<RawSampleFrame, String> {
    let mut c = Cursor { b: p, i: 0 };
    let short = || format!("SAMPLE payload too short ({} bytes)", p.len());
    let sensor_id = c.u8().ok_or_else(short)?;
    let fields = c.u8().ok_or_else(short)?;
    let flags = c.u8().ok_or_else(short)?;
    let _reserved = c.u8().ok_or_else(short)?;
    let sample_seq = c.u16().ok_or_else(short)?;
    let t_us = c.u32().ok_or_else(short)?;
    if fields & 0xF0 != 0 {
        return Err(format!("SAMPLE reserved field bits set (0x{fields:02x})"));
    }
    let expected = sample_payload_len(fields);
    if p.len() != expected {
        return Err(format!(
            "SAMPLE length {} does not match fields 0x{fields:02x} (expected {expected})",
            p.len()
        ));
    }
    let mut f = RawSampleFrame {
        sensor_id,
        flags,
        sample_seq,
        t_us,
        ..RawSampleFrame::default()
    };
    if fields & field::QUAT != 0 {
        f.quat = c.i16x::<4>();
    }
    if fields & field::ACCEL != 0 {
        f.accel = c.i16x::<3>();
    }
    if fields & field::GYRO != 0 {
        f.gyro = c.i16x::<3>();
    }
    if fields & field::MAG != 0 {
        f.mag = c.i16x::<3>();
    }
    Ok(f)
}

fn parse_hello(p: &[u8]) -> Option<DeviceInfo> {
    let mut c = Cursor { b: p, i: 0 };
    let n = usize::from(c.u8()?);
    let firmware = String::from_utf8_lossy(c.take(n)?).into_owned();
    let count = c.u8()?;
    let mut sensors = Vec::with_capacity(usize::from(count));
    for _ in 0..count {
        sensors.push(SensorInfo {
            id: c.u8()?,
            imu: c.u8()?,
            mag: c.u8()?,
            rate_hz: c.u16()?,
            accel_lsb_per_g: c.f32()?,
            gyro_lsb_per_dps: c.f32()?,
            mag_lsb_per_gauss: c.f32()?,
            lpf_cutoff_hz: c.f32()?,
            slot: None,
        });
    }
    // Optional slot block (armcap firmware): bus u8, mux channel u8 (0xFF = direct) per sensor.
    if !c.done() {
        for s in &mut sensors {
            let (bus, mux) = (c.u8()?, c.u8()?);
            s.slot = (bus != encode::NO_SLOT).then_some(crate::protocol::BusSlot {
                bus,
                mux_channel: (mux != encode::NO_SLOT).then_some(mux),
            });
        }
    }
    c.done().then_some(DeviceInfo { firmware, sensors })
}

fn parse_status(p: &[u8]) -> Option<DeviceStatus> {
    if p.len() < 4 || (p.len() - 4) % 7 != 0 {
        return None;
    }
    let mut c = Cursor { b: p, i: 0 };
    let mut sensors = Vec::new();
    for _ in 0..(p.len() - 4) / 7 {
        sensors.push(SensorStatus {
            id: c.u8()?,
            state: c.u8()?,
            err: c.u8()?,
            fifo_overflows: c.u16()?,
            i2c_errors: c.u16()?,
        });
    }
    Some(DeviceStatus {
        sensors,
        uptime_ms: c.u32()?,
    })
}

/// Why one chunk (the bytes between two delimiters) is not a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The COBS code bytes do not chain exactly to the end of the chunk.
    #[error("invalid COBS encoding")]
    Cobs,
    /// The decoded frame is shorter than a header + CRC or longer than [`MAX_FRAME`].
    #[error("decoded frame length {0} outside {OVERHEAD}..={MAX_FRAME}")]
    Length(usize),
    /// The CRC does not match.
    #[error("CRC mismatch")]
    Crc,
}

/// One CRC-checked frame, split into its fields (the `proto` byte is not checked here).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RawFrame {
    /// Protocol version byte.
    pub proto: u8,
    /// Message type.
    pub msg_type: u8,
    /// Link sequence number.
    pub link_seq: u16,
    /// Payload (between header and CRC).
    pub payload: Vec<u8>,
}

/// Decode one chunk (COBS bytes without the delimiter) into a CRC-checked frame.
pub fn decode_frame(enc: &[u8]) -> Result<RawFrame, FrameError> {
    let mut dec = Vec::with_capacity(enc.len());
    check_chunk(enc, &mut dec)?;
    let n = dec.len();
    Ok(RawFrame {
        proto: dec[0],
        msg_type: dec[1],
        link_seq: u16::from_le_bytes([dec[2], dec[3]]),
        payload: dec[4..n - 2].to_vec(),
    })
}

/// Decode one chunk (COBS bytes without the delimiter) into `dec`, the frame's decoded bytes
/// (`proto`, type, `link_seq`, payload, CRC), checking length and CRC; no allocation when
/// `dec` has room. The `proto` byte is not checked.
pub fn decode_frame_into(enc: &[u8], dec: &mut Vec<u8>) -> Result<(), FrameError> {
    check_chunk(enc, dec)
}

/// COBS-decode `enc` into `dec` and check length and CRC.
fn check_chunk(enc: &[u8], dec: &mut Vec<u8>) -> Result<(), FrameError> {
    if enc.len() > MAX_ENCODED {
        return Err(FrameError::Length(enc.len()));
    }
    cobs_decode(enc, dec).ok_or(FrameError::Cobs)?;
    let n = dec.len();
    if !(OVERHEAD..=MAX_FRAME).contains(&n) {
        return Err(FrameError::Length(n));
    }
    let crc = u16::from_le_bytes([dec[n - 2], dec[n - 1]]);
    if crc16_ccitt_false(&dec[..n - 2]) != crc {
        return Err(FrameError::Crc);
    }
    Ok(())
}

/// True if the COBS code bytes of `enc` chain exactly to its end (cheap pre-check).
fn cobs_chains(enc: &[u8]) -> bool {
    let mut i = 0;
    while i < enc.len() {
        let code = usize::from(enc[i]);
        if code == 0 {
            return false;
        }
        i += code;
    }
    i == enc.len()
}

/// True if a chunk is plain text ending in a line break (firmware prints between lone zeros).
fn is_text_chunk(chunk: &[u8]) -> bool {
    matches!(chunk.last(), Some(b'\r' | b'\n'))
        && chunk
            .iter()
            .all(|&b| is_text_byte(b) || b == b'\r' || b == b'\n')
}

/// Split a text chunk into non-blank lines.
fn chatter_lines(chunk: &[u8], out: &mut Vec<Message>) {
    for line in chunk.split(|&b| b == b'\r' || b == b'\n') {
        let t = String::from_utf8_lossy(line);
        let t = t.trim();
        if !t.is_empty() {
            out.push(Message::Chatter(t.to_owned()));
        }
    }
}

/// Incremental decoder for the frame protocol.
///
/// Splits on 0x00; a chunk that is not a frame is searched for a frame at its end (garbage
/// glued onto a frame costs one framing error, not the frame).
#[derive(Debug)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    overflowed: bool,
    decoded: Vec<u8>,
    link: SeqTracker,
    run: GarbageRun,
    scales: std::collections::HashMap<u8, Scales>,
    boards: wireless::BoardScales,
    stats: LinkStats,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDecoder {
    /// A decoder with no history.
    pub fn new() -> Self {
        FrameDecoder {
            buf: Vec::with_capacity(2 * MAX_ENCODED),
            overflowed: false,
            decoded: Vec::with_capacity(MAX_ENCODED),
            link: SeqTracker::new(),
            run: GarbageRun::default(),
            scales: std::collections::HashMap::new(),
            boards: wireless::BoardScales::default(),
            stats: LinkStats::default(),
        }
    }

    /// Raw-to-SI scales used for `sensor_id` (from its HELLO, else the defaults).
    pub fn scales(&self, sensor_id: u8) -> Scales {
        self.scales
            .get(&sensor_id)
            .copied()
            .unwrap_or(Scales::DEFAULT)
    }

    /// Raw-to-SI scales used for `sensor_id` of a board behind a dongle (from that board's
    /// forwarded HELLO, else the defaults).
    pub fn board_scales(&self, board: BoardTag, sensor_id: u8) -> Scales {
        self.boards.get(board, sensor_id)
    }

    /// Append chunk bytes, keeping only the last [`MAX_ENCODED`] once a chunk is too long.
    fn push_bytes(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
        if self.buf.len() > 2 * MAX_ENCODED {
            let cut = self.buf.len() - MAX_ENCODED;
            self.buf.drain(..cut);
            self.overflowed = true;
        }
    }

    fn end_of_chunk(&mut self, out: &mut Vec<Message>) {
        let chunk = std::mem::take(&mut self.buf);
        let overflowed = std::mem::take(&mut self.overflowed);
        if !chunk.is_empty() {
            self.classify_chunk(&chunk, overflowed, out);
        }
        self.buf = chunk;
        self.buf.clear();
    }

    fn classify_chunk(&mut self, chunk: &[u8], overflowed: bool, out: &mut Vec<Message>) {
        let mut dec = std::mem::take(&mut self.decoded);
        let whole = if overflowed {
            Err(FrameError::Length(chunk.len()))
        } else {
            check_chunk(chunk, &mut dec)
        };
        match whole {
            Ok(()) => self.accept(&dec, out),
            Err(e) => self.salvage(chunk, overflowed, e, &mut dec, out),
        }
        self.decoded = dec;
    }

    /// The whole chunk is not a frame: look for one at its end, else classify the failure.
    fn salvage(
        &mut self,
        chunk: &[u8],
        overflowed: bool,
        why: FrameError,
        dec: &mut Vec<u8>,
        out: &mut Vec<Message>,
    ) {
        if !overflowed && is_text_chunk(chunk) {
            chatter_lines(chunk, out);
        } else if find_suffix_frame(chunk, dec) {
            self.garbage(out);
            self.accept(dec, out);
        } else if why == FrameError::Crc && !looks_truncated(chunk, dec) {
            self.run.close();
            self.stats.crc_errors += 1;
            out.push(Message::Problem(Problem::Crc));
        } else {
            self.garbage(out);
        }
    }

    /// Count undecodable bytes once per run.
    fn garbage(&mut self, out: &mut Vec<Message>) {
        if self.run.hit() {
            self.stats.framing_errors += 1;
            out.push(Message::Problem(Problem::Framing));
        }
    }

    /// A CRC-valid frame: check version, account the link sequence, parse the message.
    fn accept(&mut self, dec: &[u8], out: &mut Vec<Message>) {
        self.run.close();
        let n = dec.len();
        if dec[0] != PROTO_V1 {
            let why = format!("unsupported protocol version {} (want 1)", dec[0]);
            out.push(self.parse_error(why));
            return;
        }
        self.track_link_seq(dec[1], u16::from_le_bytes([dec[2], dec[3]]));
        match self.parse_message(dec[1], &dec[4..n - 2]) {
            Ok(m) => {
                self.stats.frames += 1;
                out.push(m);
            }
            Err(why) => out.push(self.parse_error(why)),
        }
    }

    /// Count link-sequence gaps; a HELLO with `link_seq` 0 that does not follow 0xFFFF is a
    /// device restart and starts counting afresh.
    fn track_link_seq(&mut self, msg_type: u8, seq: u16) {
        let restart = msg_type == msg::HELLO
            && seq == 0
            && self
                .link
                .last()
                .is_some_and(|l| l.value != u32::from(u16::MAX));
        if restart {
            self.link.reset();
        }
        let step = self.link.observe(Seq {
            value: u32::from(seq),
            modulus: LINK_SEQ_MODULUS,
        });
        match step {
            SeqStep::Gap(n) => self.stats.lost_frames += u64::from(n),
            SeqStep::Filled => self.stats.lost_frames = self.stats.lost_frames.saturating_sub(1),
            _ => {}
        }
    }

    fn parse_error(&mut self, why: String) -> Message {
        self.stats.parse_errors += 1;
        Message::Problem(Problem::Parse(why))
    }

    fn parse_message(&mut self, ty: u8, p: &[u8]) -> Result<Message, String> {
        if ty == msg::FORWARD {
            return wireless::parse_forward(p, &mut self.boards);
        }
        parse_body(ty, p, &mut self.scales)
    }
}

/// Parse one device → host message body; a HELLO updates `scales` (per sensor id of that
/// device). Shared by the top-level stream and the frames a dongle forwards.
fn parse_body(
    ty: u8,
    p: &[u8],
    scales: &mut std::collections::HashMap<u8, Scales>,
) -> Result<Message, String> {
    match ty {
        msg::SAMPLE => {
            let f = parse_sample_payload(p)?;
            let sc = scales.get(&f.sensor_id).copied().unwrap_or(Scales::DEFAULT);
            Ok(Message::Sample(to_sample(&f, sc)))
        }
        msg::HELLO => {
            let info = parse_hello(p).ok_or_else(|| bad_len("HELLO", p))?;
            for s in &info.sensors {
                scales.insert(s.id, scales_from_hello(s));
            }
            Ok(Message::Hello(info))
        }
        msg::STATUS => parse_status(p)
            .map(Message::Status)
            .ok_or_else(|| bad_len("STATUS", p)),
        msg::LOG => match p.split_first() {
            Some((&level, text)) => Ok(Message::Log {
                level,
                text: String::from_utf8_lossy(text).into_owned(),
            }),
            None => Err(bad_len("LOG", p)),
        },
        msg::PONG => match p {
            [a, b, c, d, e, f, g, h] => Ok(Message::Pong {
                nonce: u32::from_le_bytes([*a, *b, *c, *d]),
                t_us: u32::from_le_bytes([*e, *f, *g, *h]),
            }),
            _ => Err(bad_len("PONG", p)),
        },
        msg::BOARD_STATUS => wireless::parse_board_status(p).map(Message::BoardStatus),
        other => Err(format!("unexpected message type 0x{other:02x}")),
    }
}

/// Find a CRC-valid v1 frame forming a suffix of `chunk` (after garbage); leaves it in `dec`.
fn find_suffix_frame(chunk: &[u8], dec: &mut Vec<u8>) -> bool {
    let first = chunk.len().saturating_sub(MAX_ENCODED).max(1);
    let last = chunk.len().saturating_sub(MIN_ENCODED);
    (first..=last).any(|s| {
        let tail = &chunk[s..];
        cobs_chains(tail) && check_chunk(tail, dec).is_ok() && dec[0] == PROTO_V1
    })
}

/// A CRC failure on a SAMPLE shorter than its `fields` byte implies: bytes were lost (a
/// framing fault), not corrupted. `dec` may have been overwritten by the suffix search.
fn looks_truncated(chunk: &[u8], dec: &mut Vec<u8>) -> bool {
    if cobs_decode(chunk, dec).is_none() || dec.len() < OVERHEAD || dec[1] != msg::SAMPLE {
        return false;
    }
    let payload_len = dec.len() - OVERHEAD;
    let fields = dec.get(5).copied().unwrap_or(0);
    payload_len < SAMPLE_HEADER_LEN || payload_len < sample_payload_len(fields)
}

/// SAMPLE payload length implied by a `fields` byte (reserved bits ignored).
pub fn sample_payload_len(fields: u8) -> usize {
    SAMPLE_HEADER_LEN
        + 8 * usize::from(fields & field::QUAT != 0)
        + 6 * (fields & (field::ACCEL | field::GYRO | field::MAG)).count_ones() as usize
}

fn bad_len(what: &str, p: &[u8]) -> String {
    format!("malformed {what} ({} payload bytes)", p.len())
}

fn scales_from_hello(s: &SensorInfo) -> Scales {
    let pick = |v: f32, d: f64| {
        if v.is_finite() && v > 0.0 {
            f64::from(v)
        } else {
            d
        }
    };
    Scales {
        accel_lsb_per_g: pick(s.accel_lsb_per_g, Scales::DEFAULT.accel_lsb_per_g),
        gyro_lsb_per_dps: pick(s.gyro_lsb_per_dps, Scales::DEFAULT.gyro_lsb_per_dps),
        mag_lsb_per_gauss: pick(s.mag_lsb_per_gauss, Scales::DEFAULT.mag_lsb_per_gauss),
    }
}

/// Convert raw wire integers into an SI [`Sample`] (a magnetometer overflow drops `mag_ut` and
/// sets [`SampleFlags::MAG_OVERFLOW`]).
pub fn to_sample(f: &RawSampleFrame, sc: Scales) -> Sample {
    let scale3 = |v: [i16; 3], k: f64| {
        [
            f64::from(v[0]) * k,
            f64::from(v[1]) * k,
            f64::from(v[2]) * k,
        ]
    };
    let overflow = f.mag.is_some_and(|m| m.contains(&MAG_OVERFLOW));
    let mag = f
        .mag
        .filter(|_| !overflow)
        .map(|m| scale3(m, UT_PER_GAUSS / sc.mag_lsb_per_gauss));
    let mut flags = f.flags & !SampleFlags::MAG_OVERFLOW;
    if overflow {
        flags |= SampleFlags::MAG_OVERFLOW;
    }
    Sample {
        sensor_id: f.sensor_id,
        seq: Some(Seq {
            value: u32::from(f.sample_seq),
            modulus: 1 << 16,
        }),
        device_time_us: Some(f.t_us),
        quat_wxyz: f.quat.map(|q| q.map(|x| f64::from(x) / Q14_ONE)),
        accel_mps2: f
            .accel
            .map(|a| scale3(a, crate::kinematics::GRAVITY_MPS2 / sc.accel_lsb_per_g)),
        gyro_radps: f
            .gyro
            .map(|g| scale3(g, std::f64::consts::PI / 180.0 / sc.gyro_lsb_per_dps)),
        mag_ut: mag,
        flags: SampleFlags(flags),
    }
}

impl Decoder for FrameDecoder {
    fn feed(&mut self, bytes: &[u8], out: &mut Vec<Message>) {
        self.stats.bytes += bytes.len() as u64;
        let mut rest = bytes;
        while let Some(i) = rest.iter().position(|&b| b == 0) {
            self.push_bytes(&rest[..i]);
            self.end_of_chunk(out);
            rest = &rest[i + 1..];
        }
        self.push_bytes(rest);
    }

    fn stats(&self) -> LinkStats {
        self.stats
    }

    fn protocol(&self) -> crate::protocol::Protocol {
        crate::protocol::Protocol::Frame
    }
}
