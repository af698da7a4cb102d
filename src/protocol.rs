//! Wire formats: pure, incremental decoders (`feed(&[u8])` → messages) and the frame encoder.
//!
//! Owns byte-level parsing and link accounting. Must not touch I/O, threads, clocks or the UI:
//! host receive time is attached by [`crate::acquisition`], never here.
//!
//! Quaternions leave this module exactly as the wire carries them: scalar-first `[w, x, y, z]`,
//! not normalised (the health counters need the raw norm). Conversion to glam happens in
//! [`crate::kinematics::quat_from_wxyz`] and nowhere else.
//!
//! Protocols (see `docs/PROTOCOLS.md`):
//! - [`frame`]: armcap frame protocol v1 (COBS + CRC-16/CCITT-FALSE), our firmware's format.
//! - [`teapot`]: MPU6050 DMP "teapot" packets of the stock i2cdevlib example sketch.
//! - [`text`]: i2cdevlib readable `quat` lines, plain CSV quaternions and raw 9-axis CSV.
//! - [`auto`]: a sniffer that tries all three and locks onto the one the stream speaks.
//!
//! Counting rule shared by every decoder: `framing_errors` counts *runs* of undecodable bytes
//! (one per stretch of garbage between two recognised units, however long), while
//! `crc_errors` and `parse_errors` count individual frames/lines.

pub mod auto;
pub mod frame;
pub mod teapot;
pub mod text;

/// Which wire format to decode (`--protocol`).
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    Hash,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// Sniff the stream and lock onto whichever protocol it speaks.
    #[default]
    Auto,
    /// armcap frame protocol v1.
    Frame,
    /// MPU6050 DMP teapot packets.
    Teapot,
    /// Text lines (i2cdevlib readable quaternions, CSV).
    Text,
}

impl Protocol {
    /// The lowercase name used on the command line and in the UI.
    pub fn as_str(self) -> &'static str {
        match self {
            Protocol::Auto => "auto",
            Protocol::Frame => "frame",
            Protocol::Teapot => "teapot",
            Protocol::Text => "text",
        }
    }
}

impl std::fmt::Display for Protocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Decoder options that a protocol cannot discover from the stream itself.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DecoderOptions {
    /// Teapot packets carry a sensor id in byte 10 (an extension; stock sketches send 0x00).
    pub teapot_sensor_id_byte: bool,
}

/// A boxed decoder for `protocol` with default options.
///
/// ```
/// use armcap::protocol::{Message, Protocol, decoder_for};
///
/// let mut d = decoder_for(Protocol::Teapot);
/// let mut out = Vec::new();
/// // The spec's identity packet, counter 5, split across two reads.
/// d.feed(&[0x24, 0x02, 0x40, 0, 0, 0, 0], &mut out);
/// d.feed(&[0, 0, 0, 0x00, 0x05, 0x0D, 0x0A], &mut out);
/// assert!(matches!(&out[..], [Message::Sample(s)] if s.quat_wxyz == Some([1.0, 0.0, 0.0, 0.0])));
/// assert_eq!(d.stats().frames, 1);
/// ```
pub fn decoder_for(protocol: Protocol) -> Box<dyn Decoder> {
    decoder_with(protocol, DecoderOptions::default())
}

/// A boxed decoder for `protocol` with explicit options.
pub fn decoder_with(protocol: Protocol, options: DecoderOptions) -> Box<dyn Decoder> {
    match protocol {
        Protocol::Auto => Box::new(auto::AutoDecoder::new(options)),
        Protocol::Frame => Box::new(frame::FrameDecoder::new()),
        Protocol::Teapot => Box::new(teapot::TeapotDecoder::new(options.teapot_sensor_id_byte)),
        Protocol::Text => Box::new(text::TextDecoder::new()),
    }
}

/// Bit flags a device attaches to one sample (frame protocol `flags` byte).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SampleFlags(pub u8);

impl SampleFlags {
    /// The magnetometer reading is an older one repeated.
    pub const MAG_STALE: u8 = 0x01;
    /// The device's FIFO overflowed since the previous sample of this sensor.
    pub const FIFO_OVERFLOW: u8 = 0x02;
    /// The on-chip filter is still settling after boot.
    pub const SETTLING: u8 = 0x04;
    /// At least one raw channel is saturated.
    pub const SATURATED: u8 = 0x08;
    /// Host-set: the magnetometer reported overflow (−4096) in some axis, so `mag_ut` is
    /// `None`. Wire bit 7 is reserved; the frame decoder always overwrites it.
    pub const MAG_OVERFLOW: u8 = 0x80;

    /// True if every bit of `mask` is set.
    pub fn has(self, mask: u8) -> bool {
        self.0 & mask == mask
    }
}

/// A wrapping sequence number together with its modulus (2^16 for frames, 2^8 for teapot).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Seq {
    /// The value as received.
    pub value: u32,
    /// The value after which the counter wraps to 0, plus one (e.g. 65536).
    pub modulus: u32,
}

impl Seq {
    /// Samples missing between `prev` and `self` (0 when consecutive), wrap-aware.
    ///
    /// A step of zero or "backwards" by less than half the modulus is a duplicate/reorder and
    /// counts as no loss. A modulus of 0 is treated as 2^32.
    pub fn gap_since(self, prev: Seq) -> u32 {
        let m = self.modulus_u64();
        let step = (u64::from(self.value) + m - u64::from(prev.value) % m) % m;
        if step == 0 || step > m / 2 {
            0
        } else {
            u32::try_from(step - 1).unwrap_or(u32::MAX)
        }
    }

    fn modulus_u64(self) -> u64 {
        if self.modulus == 0 {
            1 << 32
        } else {
            u64::from(self.modulus)
        }
    }

    /// Forward distance from `prev` to `self` modulo the modulus (0 = same value).
    fn step_from(self, prev: Seq) -> u64 {
        let m = self.modulus_u64();
        (u64::from(self.value) % m + m - u64::from(prev.value) % m) % m
    }
}

/// How one sequence number relates to the previous one seen ([`SeqTracker::observe`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeqStep {
    /// The first value seen.
    First,
    /// Exactly one after the previous value.
    Next,
    /// Forward by more than one: this many values are missing.
    Gap(u32),
    /// The same value again.
    Duplicate,
    /// Behind the highest value seen, and not received before: a reordered value that fills a
    /// hole an earlier [`SeqStep::Gap`] counted as lost. Callers take one off their loss count.
    Filled,
    /// Slightly behind the highest value seen, too far back to tell whether it is new: no loss,
    /// not counted.
    Late,
    /// Far behind (device restart, or more loss than the counter can tell): tracking restarts.
    Jump,
}

/// Wrap-aware tracker of one sequence counter: counts gaps, ignores duplicates and reorders.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SeqTracker {
    last: Option<Seq>,
    /// Bit `d` set = value `last − d` was received (bit 0 is `last` itself).
    seen: u64,
}

/// How far back [`SeqTracker`] remembers which values it received.
const SEEN_WINDOW: u64 = 64;

/// Fraction of the modulus (1/16) behind the newest value still taken as a late arrival.
const LATE_WINDOW_DIVISOR: u64 = 16;

impl SeqTracker {
    /// A tracker that has seen nothing.
    pub fn new() -> Self {
        SeqTracker {
            last: None,
            seen: 0,
        }
    }

    /// Forget the history (e.g. after a device restart).
    pub fn reset(&mut self) {
        self.last = None;
        self.seen = 0;
    }

    /// The newest value seen, if any.
    pub fn last(&self) -> Option<Seq> {
        self.last
    }

    /// Classify `s` against the newest value seen and remember it if it moves forward.
    pub fn observe(&mut self, s: Seq) -> SeqStep {
        let Some(prev) = self.last else {
            self.last = Some(s);
            self.seen = 1;
            return SeqStep::First;
        };
        let m = s.modulus_u64();
        let step = s.step_from(prev);
        let back = m - step;
        let verdict = match step {
            0 => SeqStep::Duplicate,
            1 => SeqStep::Next,
            _ if step <= m / 2 => SeqStep::Gap(u32::try_from(step - 1).unwrap_or(u32::MAX)),
            _ if back < SEEN_WINDOW && self.seen & (1 << back) != 0 => SeqStep::Duplicate,
            _ if back < SEEN_WINDOW => {
                self.seen |= 1 << back;
                SeqStep::Filled
            }
            _ if back <= m / LATE_WINDOW_DIVISOR => SeqStep::Late,
            _ => SeqStep::Jump,
        };
        match verdict {
            SeqStep::Next | SeqStep::Gap(_) => {
                self.seen = if step < SEEN_WINDOW {
                    (self.seen << step) | 1
                } else {
                    1
                };
                self.last = Some(s);
            }
            SeqStep::Jump => {
                self.seen = 1;
                self.last = Some(s);
            }
            _ => {}
        }
        verdict
    }
}

#[cfg(test)]
mod seq_tests {
    use super::*;

    fn seq(v: u32) -> Seq {
        Seq {
            value: v,
            modulus: 1 << 16,
        }
    }

    #[test]
    fn a_reordered_value_fills_the_hole_it_left_and_a_repeat_is_a_duplicate() {
        let mut t = SeqTracker::new();
        let steps: Vec<SeqStep> = [1, 2, 4, 3, 5, 3, 40000, 40001]
            .iter()
            .map(|v| t.observe(seq(*v)))
            .collect();
        assert_eq!(
            steps[..6],
            [
                SeqStep::First,
                SeqStep::Next,
                SeqStep::Gap(1),
                SeqStep::Filled,
                SeqStep::Next,
                SeqStep::Duplicate
            ]
        );
        assert_eq!(steps[6], SeqStep::Jump, "far behind: a restart");
        assert_eq!(steps[7], SeqStep::Next, "counting resumes");
        let mut w = SeqTracker::new();
        let wrap: Vec<SeqStep> = [65534, 0, 65535]
            .iter()
            .map(|v| w.observe(seq(*v)))
            .collect();
        assert_eq!(
            wrap,
            [SeqStep::First, SeqStep::Gap(1), SeqStep::Filled],
            "across the wrap"
        );
    }
}

/// One sensor reading at one instant, in SI units, as decoded from the wire (before fusion).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sample {
    /// Device-side sensor id (mapped to a segment by the config).
    pub sensor_id: u8,
    /// Per-sensor sample sequence number, if the protocol carries one.
    pub seq: Option<Seq>,
    /// Device clock at acquisition, µs, wrapping at 2^32, if the protocol carries one.
    pub device_time_us: Option<u32>,
    /// Orientation, scalar-first `[w, x, y, z]`, exactly as received (not normalised).
    pub quat_wxyz: Option<[f64; 4]>,
    /// Specific force, m/s², sensor frame.
    pub accel_mps2: Option<[f64; 3]>,
    /// Angular rate, rad/s, sensor frame.
    pub gyro_radps: Option<[f64; 3]>,
    /// Magnetic field, µT, sensor frame.
    pub mag_ut: Option<[f64; 3]>,
    /// Device flags.
    pub flags: SampleFlags,
}

/// Per-sensor description from a device HELLO.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SensorInfo {
    /// Sensor id used in SAMPLE frames.
    pub id: u8,
    /// IMU kind (1 = MPU6050).
    pub imu: u8,
    /// Magnetometer kind (0 none, 1 HMC5883L, 2 QMC5883L).
    pub mag: u8,
    /// Nominal output rate, Hz.
    pub rate_hz: u16,
    /// Accelerometer scale, LSB per g.
    pub accel_lsb_per_g: f32,
    /// Gyroscope scale, LSB per °/s.
    pub gyro_lsb_per_dps: f32,
    /// Magnetometer scale, LSB per gauss.
    pub mag_lsb_per_gauss: f32,
    /// Raw-channel low-pass cut-off, Hz (0 = none).
    pub lpf_cutoff_hz: f32,
    /// Where the board is wired (armcap firmware's HELLO slot block), if the device says.
    #[serde(default)]
    pub slot: Option<BusSlot>,
}

/// Where a sensor board is wired on the armcap firmware's controller: its I2C bus and, behind a
/// TCA9548A, the mux channel (`SENSOR_TABLE` in `firmware/armcap_due/config.h`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct BusSlot {
    /// I2C controller: 0 = `Wire` (SDA 20 / SCL 21), 1 = `Wire1` (SDA1 / SCL1).
    pub bus: u8,
    /// TCA9548A channel 0..7; `None` = directly on the bus.
    pub mux_channel: Option<u8>,
}

impl BusSlot {
    /// How the operator reads it: `Wire ch0`, `Wire1`, `bus 3 ch2`.
    pub fn label(&self) -> String {
        let bus = match self.bus {
            0 => "Wire".to_string(),
            1 => "Wire1".to_string(),
            n => format!("bus {n}"),
        };
        match self.mux_channel {
            Some(ch) => format!("{bus} ch{ch}"),
            None => bus,
        }
    }
}

/// A device HELLO: firmware version and its sensors.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DeviceInfo {
    /// Firmware version string.
    pub firmware: String,
    /// The sensors the device reports.
    pub sensors: Vec<SensorInfo>,
}

/// Per-sensor state from a device STATUS.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SensorStatus {
    /// Sensor id.
    pub id: u8,
    /// 0 absent, 1 init, 2 settling, 3 ok, 4 error.
    pub state: u8,
    /// Error code (see the wire spec).
    pub err: u8,
    /// FIFO overflows since boot.
    pub fifo_overflows: u16,
    /// I2C errors since boot.
    pub i2c_errors: u16,
}

/// A device STATUS message.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct DeviceStatus {
    /// Per-sensor status.
    pub sensors: Vec<SensorStatus>,
    /// Device uptime, ms.
    pub uptime_ms: u32,
}

/// Why some bytes were not turned into a message (each reason has its own counter).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Problem {
    /// A frame's CRC did not match.
    Crc,
    /// COBS decoding failed, or a frame was too long or too short.
    Framing,
    /// A well-framed message whose content did not parse (bad length, unknown type, bad text).
    Parse(String),
}

/// What a decoder produces from the bytes it is fed.
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    /// A sensor sample.
    Sample(Sample),
    /// Device description.
    Hello(DeviceInfo),
    /// Device status.
    Status(DeviceStatus),
    /// A log line from the device (level 0 error … 4 trace).
    Log {
        /// 0 error, 1 warn, 2 info, 3 debug, 4 trace.
        level: u8,
        /// The text.
        text: String,
    },
    /// Answer to a PING.
    Pong {
        /// The nonce sent.
        nonce: u32,
        /// Device clock, µs.
        t_us: u32,
    },
    /// A wireless board's link health: battery, RSSI, reconnects (frame protocol).
    BoardStatus(frame::BoardStatus),
    /// A board's frame forwarded by an ESP-NOW dongle, with the board's tag (frame protocol).
    Forwarded(frame::Forwarded),
    /// Human-readable text that is not data (banners, start-up chatter).
    Chatter(String),
    /// Bytes that could not be decoded, and why (already counted in [`LinkStats`]).
    Problem(Problem),
    /// The device printed `DMP Initialization failed (code N)`: it will send no data.
    DmpInitFailed {
        /// The DMP error code (1 = memory load failed, 2 = configuration updates failed).
        code: Option<u8>,
        /// The line as received.
        text: String,
    },
    /// The `auto` sniffer locked onto a protocol (also after a re-sniff).
    Locked(Protocol),
    /// An advisory from the decoder itself (e.g. limited resolution, re-sniffing).
    Notice(String),
}

impl Message {
    /// True for messages that show the decoder understands the stream (data or device talk).
    pub fn is_good(&self) -> bool {
        matches!(
            self,
            Message::Sample(_)
                | Message::Hello(_)
                | Message::Status(_)
                | Message::Log { .. }
                | Message::Pong { .. }
                | Message::BoardStatus(_)
                | Message::Forwarded(_)
        )
    }
}

/// Link-level counters a decoder keeps, cumulative since it was created.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkStats {
    /// Bytes fed.
    pub bytes: u64,
    /// Frames/packets/data lines decoded into a message (chatter and errors excluded).
    pub frames: u64,
    /// Frames with a bad CRC (frame protocol only).
    pub crc_errors: u64,
    /// Runs of undecodable bytes (COBS, length, lost sync, over-long or binary lines): one per
    /// stretch of garbage between two recognised units.
    pub framing_errors: u64,
    /// Well-framed but unparsable messages (bad length, unknown type or version, bad numbers).
    pub parse_errors: u64,
    /// Frames missing according to the link sequence (frame) or packet counter (teapot).
    pub lost_frames: u64,
    /// Bytes no protocol could decode: the quiet stretches `--protocol auto` gave up a lock
    /// over (0 for a fixed protocol, whose garbage shows as framing errors).
    pub undecodable_bytes: u64,
}

impl LinkStats {
    /// Field-wise sum (used when a sniffer replaces its decoder).
    pub fn plus(self, o: LinkStats) -> LinkStats {
        LinkStats {
            bytes: self.bytes + o.bytes,
            frames: self.frames + o.frames,
            crc_errors: self.crc_errors + o.crc_errors,
            framing_errors: self.framing_errors + o.framing_errors,
            parse_errors: self.parse_errors + o.parse_errors,
            lost_frames: self.lost_frames + o.lost_frames,
            undecodable_bytes: self.undecodable_bytes + o.undecodable_bytes,
        }
    }
}

/// Tracks whether the current stretch of garbage has already been counted, so that a burst of
/// bad bytes (even one containing delimiters) is one framing error.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct GarbageRun {
    open: bool,
}

impl GarbageRun {
    /// Undecodable bytes seen: true if this starts a new run (count it).
    pub(crate) fn hit(&mut self) -> bool {
        !std::mem::replace(&mut self.open, true)
    }

    /// A recognised unit (frame, packet, line) ends the current run.
    pub(crate) fn close(&mut self) {
        self.open = false;
    }
}

/// True for bytes a text line may contain besides its end: printable ASCII and tab.
pub(crate) fn is_text_byte(b: u8) -> bool {
    b == b'\t' || (0x20..0x7F).contains(&b)
}

/// A pure incremental decoder for one wire format.
pub trait Decoder: Send {
    /// Consume `bytes` (any split), appending every complete message to `out`.
    fn feed(&mut self, bytes: &[u8], out: &mut Vec<Message>);
    /// Counters since creation.
    fn stats(&self) -> LinkStats;
    /// The protocol it decodes (`auto` until an auto decoder locks).
    fn protocol(&self) -> Protocol;
}
