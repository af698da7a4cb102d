//! A deterministic synthetic wire stream, and the built-in simulator recorded in-process: the
//! sessions the recording, export and command-line tests work on.

use armcap::protocol::frame::{RawSampleFrame, encode_sample};

/// Sensors in the stream (ids 0, 1, 2 = torso, upper_arm, forearm).
pub const SENSORS: u8 = 3;
/// Per-sensor rate of the synthetic stream, Hz.
pub const RATE_HZ: f64 = 100.0;

/// A tiny deterministic generator (64-bit LCG), so tests need no RNG crate.
pub struct Lcg(pub u64);

impl Lcg {
    /// Next value in 0..n.
    pub fn below(&mut self, n: u64) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 33) % n
    }
}

/// Q14 of a unit quaternion rotating `angle` about a fixed, per-sensor axis.
pub fn q14(sensor: u8, angle: f64) -> [i16; 4] {
    let axis = match sensor {
        0 => [0.0, 1.0, 0.0],
        1 => [0.6, 0.0, 0.8],
        _ => [0.0, 0.8, -0.6],
    };
    let (s, c) = (angle / 2.0).sin_cos();
    let q = [c, axis[0] * s, axis[1] * s, axis[2] * s];
    q.map(|x| (x * 16384.0).round() as i16)
}

/// One sample frame of `sensor` at step `k` (raw channels on sensor 1 only).
pub fn frame(sensor: u8, k: u32) -> RawSampleFrame {
    let t = f64::from(k) / RATE_HZ;
    let raw = sensor == 1;
    RawSampleFrame {
        sensor_id: sensor,
        flags: 0,
        sample_seq: k as u16,
        t_us: (k as u64 * 10_000) as u32,
        quat: Some(q14(sensor, (t * (1.0 + f64::from(sensor))).sin())),
        accel: raw.then_some([100, -200, 16000 + (k % 7) as i16]),
        gyro: raw.then_some([(k % 50) as i16, -3, 7]),
        mag: raw.then_some([300, -120, (k % 11) as i16 * 10]),
    }
}

/// Wire bytes of `steps` steps (every sensor once per step), starting at step `first`.
pub fn stream(first: u32, steps: u32) -> Vec<u8> {
    let mut out = Vec::new();
    for k in first..first + steps {
        for s in 0..SENSORS {
            let link = (k * u32::from(SENSORS) + u32::from(s)) as u16;
            encode_sample(link, &frame(s, k), &mut out);
        }
    }
    out
}

/// Cut `bytes` into chunks of 1..=max bytes, the way a port read returns them.
pub fn chunk(bytes: &[u8], max: u64, seed: u64) -> Vec<Vec<u8>> {
    let mut rng = Lcg(seed);
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let n = (1 + rng.below(max) as usize).min(bytes.len() - i);
        out.push(bytes[i..i + n].to_vec());
        i += n;
    }
    out
}

/// Record `seconds` of the built-in simulator into `dir` in-process (100 port reads a second,
/// receive times with a little jitter), with `events` (session times) added; returns nothing,
/// the session is on disk when this returns.
pub fn record_sim(
    dir: &std::path::Path,
    seconds: f64,
    events: &[(f64, armcap::recording::session::SessionEvent)],
) {
    use armcap::acquisition::ChunkDecoder;
    use armcap::recording::session::SessionMeta;
    use armcap::recording::writer::{DEFAULT_QUEUE_RECORDS, Recorder};
    use armcap::sim::{SimSettings, Simulator};
    let t0 = 50.0;
    let reads_per_s = 100.0;
    let meta = SessionMeta::new("simulator", armcap::protocol::Protocol::Frame, t0);
    let rec = Recorder::start_decoding(dir, meta, DEFAULT_QUEUE_RECORDS, ChunkDecoder::frame())
        .expect("start");
    let tx = rec.sender();
    let mut sim = Simulator::new(SimSettings::default());
    let mut buf = Vec::new();
    tx.raw(t0, &[]);
    let mut pending = events.to_vec();
    for i in 0..(seconds * reads_per_s) as usize {
        buf.clear();
        sim.advance(1.0 / reads_per_s, &mut buf);
        let t = t0 + (i + 1) as f64 / reads_per_s + 0.000_37 * (i % 5) as f64;
        assert!(tx.raw(t, &buf));
        pending.retain(|(te, ev)| {
            let due = t0 + te <= t;
            if due {
                assert!(tx.event(t0 + te, ev.clone()));
            }
            !due
        });
    }
    let st = rec.stop();
    assert_eq!((st.dropped, st.last_error), (0, None));
}
