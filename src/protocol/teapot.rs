//! MPU6050 DMP "teapot" packets, as the stock i2cdevlib `MPU6050_DMP6` example sends them with
//! `OUTPUT_TEAPOT`: `$ 0x02 w w x x y y z z 0x00 counter \r \n` (quaternion big-endian Q14).
//!
//! Owns packet sync, the per-sensor packet counter and the text the sketch prints before it
//! starts streaming. Must not touch I/O or clocks: teapot packets carry no timestamp, so the
//! acquisition layer stamps them with host receive time. See `docs/PROTOCOLS.md`.

use super::{
    Decoder, GarbageRun, LinkStats, Message, Problem, Sample, Seq, SeqStep, SeqTracker,
    is_text_byte,
};

/// Bytes per packet.
pub const PACKET_LEN: usize = 14;
/// First sync byte, `$`.
pub const SYNC0: u8 = b'$';
/// Second sync byte.
pub const SYNC1: u8 = 0x02;
/// Offset of the optional sensor id (stock sketch: always 0x00).
pub const SENSOR_ID_OFFSET: usize = 10;
/// Offset of the packet counter.
pub const COUNTER_OFFSET: usize = 11;
/// The counter is a u8.
const COUNTER_MODULUS: u32 = 256;
/// Q14 fixed point: 1.0 = 16384.
const Q14_ONE: f64 = 16384.0;
/// Longest text line kept as chatter before it is flushed anyway, bytes.
const MAX_CHATTER: usize = 256;
/// Number of distinct sensor ids.
const SENSOR_IDS: usize = 256;

/// True if `p` (at least [`PACKET_LEN`] bytes) starts with a well-formed packet.
fn is_packet(p: &[u8]) -> bool {
    p.len() >= PACKET_LEN && p[0] == SYNC0 && p[1] == SYNC1 && p[12] == b'\r' && p[13] == b'\n'
}

/// Encode one teapot packet (for tests, benches and simulators).
pub fn encode_packet(quat_q14: [i16; 4], sensor_id: u8, counter: u8, out: &mut Vec<u8>) {
    out.extend_from_slice(&[SYNC0, SYNC1]);
    for v in quat_q14 {
        out.extend_from_slice(&v.to_be_bytes());
    }
    out.extend_from_slice(&[sensor_id, counter, b'\r', b'\n']);
}

/// Whether a `$` starts a packet.
enum Verdict {
    /// Not enough bytes yet to tell.
    Wait,
    /// A packet.
    Accept,
    /// Not a packet: skip the `$`.
    Reject,
}

/// Incremental teapot decoder: waits for `$`, checks `[1]`, `[12]`, `[13]`, else drops one byte.
#[derive(Debug)]
pub struct TeapotDecoder {
    buf: Vec<u8>,
    segment: Vec<u8>,
    segment_binary: bool,
    run: GarbageRun,
    sensor_id_byte: bool,
    counters: Vec<SeqTracker>,
    stats: LinkStats,
}

impl Default for TeapotDecoder {
    fn default() -> Self {
        Self::new(false)
    }
}

impl TeapotDecoder {
    /// A decoder; `sensor_id_byte` reads byte 10 as the sensor id (else every packet is id 0).
    pub fn new(sensor_id_byte: bool) -> Self {
        TeapotDecoder {
            buf: Vec::with_capacity(2 * PACKET_LEN),
            segment: Vec::with_capacity(MAX_CHATTER),
            segment_binary: false,
            run: GarbageRun::default(),
            sensor_id_byte,
            counters: vec![SeqTracker::new(); SENSOR_IDS],
            stats: LinkStats::default(),
        }
    }

    /// Scan `buf`, consuming packets and skipped bytes; keeps an incomplete tail.
    fn scan(&mut self, buf: &[u8], out: &mut Vec<Message>) -> usize {
        let mut i = 0;
        while i < buf.len() {
            if buf[i] == SYNC0 {
                match Self::judge(buf, i) {
                    Verdict::Wait => break,
                    Verdict::Accept => {
                        self.end_segment(out);
                        self.packet(&buf[i..i + PACKET_LEN], out);
                        i += PACKET_LEN;
                        continue;
                    }
                    Verdict::Reject => {}
                }
            }
            self.skip(buf[i], out);
            i += 1;
        }
        i
    }

    /// Is there a packet at `i`? Besides the sync bytes, a rival packet starting inside this
    /// one must be ruled out: a truncated packet glued to the next can line up as a false
    /// packet that swallows the real one. The rival wins unless this packet is followed by
    /// another one. Needs look-ahead only when the payload holds `$ 0x02`.
    fn judge(buf: &[u8], i: usize) -> Verdict {
        if buf.len() - i < PACKET_LEN {
            return Verdict::Wait;
        }
        if !is_packet(&buf[i..]) {
            return Verdict::Reject;
        }
        let rival = (i + 1..i + PACKET_LEN)
            .find(|&j| buf[j] == SYNC0 && buf.get(j + 1).is_none_or(|&b| b == SYNC1));
        let Some(j) = rival else {
            return Verdict::Accept;
        };
        let followed = |k: usize| (buf.len() >= k + PACKET_LEN).then(|| is_packet(&buf[k..]));
        match followed(j) {
            None => Verdict::Wait,
            Some(false) => Verdict::Accept,
            Some(true) => match (followed(i + PACKET_LEN), followed(j + PACKET_LEN)) {
                (Some(true), _) => Verdict::Accept,
                (_, None) => Verdict::Wait,
                _ => Verdict::Reject,
            },
        }
    }

    /// A byte outside any packet: part of a text line or of garbage.
    fn skip(&mut self, b: u8, out: &mut Vec<Message>) {
        if b == b'\n' {
            self.end_segment(out);
            return;
        }
        // A `$` that did not start a packet is a failed sync (e.g. a 1-byte truncated packet).
        if b == SYNC0 || (b != b'\r' && !is_text_byte(b)) {
            self.segment_binary = true;
        }
        if self.segment.len() >= MAX_CHATTER {
            self.end_segment(out);
        }
        self.segment.push(b);
    }

    /// Close the current run of skipped bytes: text becomes chatter, anything else one error.
    fn end_segment(&mut self, out: &mut Vec<Message>) {
        if std::mem::take(&mut self.segment_binary) {
            if self.run.hit() {
                self.stats.framing_errors += 1;
                out.push(Message::Problem(Problem::Framing));
            }
        } else {
            let t = String::from_utf8_lossy(&self.segment);
            let t = t.trim();
            if !t.is_empty() {
                out.push(Message::Chatter(t.to_owned()));
            }
        }
        self.segment.clear();
    }

    fn packet(&mut self, p: &[u8], out: &mut Vec<Message>) {
        self.run.close();
        let be = |k: usize| f64::from(i16::from_be_bytes([p[k], p[k + 1]])) / Q14_ONE;
        let sensor_id = if self.sensor_id_byte {
            p[SENSOR_ID_OFFSET]
        } else {
            0
        };
        let seq = Seq {
            value: u32::from(p[COUNTER_OFFSET]),
            modulus: COUNTER_MODULUS,
        };
        // No CRC protects the counter byte, so a value behind the newest is not trusted to fill
        // a hole (a damaged counter would look the same): teapot loss is never taken back.
        if let SeqStep::Gap(n) = self.counters[usize::from(sensor_id)].observe(seq) {
            self.stats.lost_frames += u64::from(n);
        }
        self.stats.frames += 1;
        out.push(Message::Sample(Sample {
            sensor_id,
            seq: Some(seq),
            quat_wxyz: Some([be(2), be(4), be(6), be(8)]),
            ..Sample::default()
        }));
    }
}

impl Decoder for TeapotDecoder {
    fn feed(&mut self, bytes: &[u8], out: &mut Vec<Message>) {
        self.stats.bytes += bytes.len() as u64;
        let mut buf = std::mem::take(&mut self.buf);
        buf.extend_from_slice(bytes);
        let used = self.scan(&buf, out);
        buf.drain(..used);
        self.buf = buf;
    }

    fn stats(&self) -> LinkStats {
        self.stats
    }

    fn protocol(&self) -> crate::protocol::Protocol {
        crate::protocol::Protocol::Teapot
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feed(d: &mut TeapotDecoder, b: &[u8]) -> Vec<Message> {
        let mut out = Vec::new();
        d.feed(b, &mut out);
        out
    }

    #[test]
    fn spec_identity_vector() {
        let mut d = TeapotDecoder::default();
        let out = feed(
            &mut d,
            &[
                0x24, 0x02, 0x40, 0, 0, 0, 0, 0, 0, 0, 0x00, 0x05, 0x0D, 0x0A,
            ],
        );
        let [Message::Sample(s)] = out.as_slice() else {
            panic!("{out:?}")
        };
        assert_eq!(s.quat_wxyz, Some([1.0, 0.0, 0.0, 0.0]));
        assert_eq!(
            s.seq,
            Some(Seq {
                value: 5,
                modulus: 256
            })
        );
        assert_eq!(s.device_time_us, None);
    }

    #[test]
    fn big_endian_signed_components() {
        let mut w = Vec::new();
        encode_packet([-16384, 8192, -1, 0x2400], 0, 0, &mut w);
        let mut d = TeapotDecoder::default();
        let out = feed(&mut d, &w);
        let [Message::Sample(s)] = out.as_slice() else {
            panic!("{out:?}")
        };
        let q = s.quat_wxyz.expect("quat");
        assert_eq!(q[0], -1.0);
        assert_eq!(q[1], 0.5);
        assert_eq!(q[2], -1.0 / 16384.0);
        assert_eq!(q[3], f64::from(0x2400) / 16384.0);
    }
}
