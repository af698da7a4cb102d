//! Per-sensor and per-link health accounting, shared by the TUI and the headless monitor.
//!
//! Owns the definitions of "lost", "backlog", "invalid", "frozen", "stale", "settling" and the
//! rate and jitter estimates. Pure and time-injected: every call takes `now_s` (seconds on the
//! same monotonic clock as [`super::TimedSample::host_time_s`]). Must not touch I/O, threads or
//! clocks.

use std::collections::{BTreeMap, VecDeque};

use super::{Event, LinkSnapshot, LinkState, TimedSample};
use crate::protocol::{Message, Sample, SampleFlags, SensorStatus, Seq, SeqStep, SeqTracker};

/// Thresholds of the health tracker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HealthSettings {
    /// No sample for longer than this, s → [`SensorState::Stale`].
    pub stale_after_s: f64,
    /// Identical quaternions for longer than this, s → frozen (a live DMP always jitters by LSBs).
    pub frozen_after_s: f64,
    /// A quaternion whose norm differs from 1 by more than this is invalid (Q14 rounding is
    /// ~1e-4; two-decimal text output ~1e-2).
    pub max_norm_error: f64,
    /// Sensors count as settling for this long after the first HELLO of a (re)booted device, s
    /// (the DMP's yaw drifts strongly for ~15 s after boot; its output is usable sooner).
    pub settling_after_hello_s: f64,
    /// Window over which rate and jitter are estimated, s.
    pub rate_window_s: f64,
}

impl HealthSettings {
    /// The defaults documented in `docs/ACQUISITION.md`.
    pub const DEFAULT: HealthSettings = HealthSettings {
        stale_after_s: 0.5,
        frozen_after_s: 1.0,
        max_norm_error: crate::kinematics::MAX_QUAT_NORM_ERROR,
        settling_after_hello_s: 5.0,
        rate_window_s: 2.0,
    };
}

impl Default for HealthSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// STATUS `state` codes (spec §1).
mod status_state {
    /// Sensor not present.
    pub const ABSENT: u8 = 0;
    /// DMP settling.
    pub const SETTLING: u8 = 2;
    /// Sensor failed.
    pub const ERROR: u8 = 4;
}

mod backlog;

pub use backlog::BACKLOG_BEHIND_S;
use backlog::{Arrival, Backlog, ConnectPhase};

/// A device time this far behind the newest one is a reordered sample, not a reboot, µs.
const REORDER_TOLERANCE_US: u32 = 1_000_000;
/// Microseconds per second.
const US_PER_S: f64 = 1e6;
/// Milliseconds per second.
const MS_PER_S: f64 = 1e3;

/// Overall verdict for one sensor, worst first.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorState {
    /// Never seen (or the device reports it absent).
    #[default]
    Absent,
    /// Device error, frozen stream or an invalid latest quaternion.
    Error,
    /// Samples stopped arriving.
    Stale,
    /// Streaming, but the DMP is still settling.
    Settling,
    /// Streaming and plausible.
    Ok,
}

impl SensorState {
    /// Delivering samples (its orientation is current).
    pub fn is_live(self) -> bool {
        matches!(self, SensorState::Ok | SensorState::Settling)
    }

    /// Lowercase name for JSON and the UI.
    pub fn name(self) -> &'static str {
        match self {
            SensorState::Absent => "absent",
            SensorState::Error => "error",
            SensorState::Stale => "stale",
            SensorState::Settling => "settling",
            SensorState::Ok => "ok",
        }
    }
}

/// Health of one sensor at one instant.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SensorHealth {
    /// Device sensor id.
    pub id: u8,
    /// Overall verdict.
    pub state: SensorState,
    /// Samples received (valid or not).
    pub samples: u64,
    /// Receive rate over the window, Hz (host clock).
    pub rate_hz: f64,
    /// Sample rate from device timestamps over the window, Hz, if the protocol has them.
    pub device_rate_hz: Option<f64>,
    /// Standard deviation of the sample interval over the window, ms (device clock if any).
    pub jitter_ms: Option<f64>,
    /// Samples missing according to the per-sensor sequence (wrap-aware; not across reboots;
    /// counted from the first live sample of a connection, not inside a backlog).
    pub lost: u64,
    /// Samples (of `samples`) that arrived in a connect backlog: buffered before the port was
    /// opened, device times far behind (see the backlog module).
    pub backlog: u64,
    /// Samples with NaN/inf values, a zero quaternion or a norm error above the threshold.
    pub invalid: u64,
    /// Largest finite `| |q| − 1 |` seen.
    pub norm_error_max: f64,
    /// `| |q| − 1 |` of the latest quaternion.
    pub last_norm_error: Option<f64>,
    /// Time since the latest sample was received, s.
    pub age_s: Option<f64>,
    /// Identical quaternions for longer than the frozen threshold.
    pub frozen: bool,
    /// Device says settling (flag or STATUS) or within the settling time after a HELLO.
    pub settling: bool,
    /// Latest device STATUS entry for this sensor.
    pub status: Option<SensorStatus>,
}

/// Health of the link and all sensors at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct HealthSnapshot {
    /// Latest link report from the acquisition thread.
    pub link: Option<LinkSnapshot>,
    /// Sensors by ascending id.
    pub sensors: Vec<SensorHealth>,
}

/// One entry of the rate window: receive time, unwrapped device time and host time minus
/// device time (the least delay seen so far: far above the newest in a backlog), s.
#[derive(Clone, Copy, Debug)]
struct Tick {
    rx_s: f64,
    dev_s: Option<f64>,
    behind_s: Option<f64>,
}

#[derive(Clone, Debug, Default)]
struct SensorTracker {
    samples: u64,
    lost: u64,
    backlog: u64,
    connect: ConnectPhase,
    invalid: u64,
    norm_error_max: f64,
    last_norm_error: Option<f64>,
    last_invalid: bool,
    seq: SeqTracker,
    /// Last raw device time and its unwrapped value, µs.
    dev_clock: Option<(u32, u64)>,
    last_rx_s: Option<f64>,
    window: VecDeque<Tick>,
    last_quat: Option<[f64; 4]>,
    quat_since_s: f64,
    /// Some quaternion had more resolution than two decimals (so repeats mean a stuck stream).
    fine_resolution: bool,
    flag_settling: bool,
    status: Option<SensorStatus>,
}

/// Accumulates health from acquisition events; see the module docs.
#[derive(Clone, Debug, Default)]
pub struct HealthTracker {
    settings: HealthSettings,
    sensors: BTreeMap<u8, SensorTracker>,
    link: Option<LinkSnapshot>,
    /// Settling window after the first HELLO of a boot ends here, s.
    settle_until_s: Option<f64>,
    seen_hello: bool,
    last_uptime_ms: Option<u32>,
    /// The link's lost frames when the current connection began (its own count starts there).
    link_lost_at_connect: u64,
    /// Link frames lost inside connect backlogs: earlier connections, this one.
    link_backlog_lost: (u64, u64),
}

impl HealthTracker {
    /// An empty tracker with these thresholds.
    pub fn new(settings: HealthSettings) -> Self {
        HealthTracker {
            settings,
            ..Self::default()
        }
    }

    /// Register a sensor that should exist (shown as absent until it streams).
    pub fn expect(&mut self, id: u8) {
        self.sensors.entry(id).or_default();
    }

    /// Feed any acquisition event received at `now_s`.
    pub fn on_event(&mut self, ev: &Event, now_s: f64) {
        match ev {
            Event::Sample(s) => self.on_sample(s, now_s),
            Event::Device(m) => self.on_message(m, now_s),
            Event::Stats(l) => {
                for t in self.sensors.values_mut() {
                    t.connect.on_link_report(l.stats.lost_frames);
                }
                self.link = Some(l.clone());
            }
            Event::Link(LinkState::Connected { .. }) => self.on_connected(),
            Event::Link(_)
            | Event::CaptureStarted { .. }
            | Event::CaptureStopped
            | Event::Boards(_) => {}
        }
    }

    /// A (re)connection: its first samples may be a backlog again.
    fn on_connected(&mut self) {
        for t in self.sensors.values_mut() {
            t.connect = ConnectPhase::default();
        }
        let (before, this) = self.link_backlog_lost;
        self.link_backlog_lost = (before + this, 0);
        self.link_lost_at_connect = self.link.as_ref().map_or(0, |l| l.stats.lost_frames);
    }

    /// Account one sample received at `now_s`.
    pub fn on_sample(&mut self, ts: &TimedSample, now_s: f64) {
        let st = self.settings;
        let t = self.sensors.entry(ts.sample.sensor_id).or_default();
        let Some(b) = t.record(ts, now_s, &st) else {
            return;
        };
        // The link's gaps up to its first report after the first live sample were the backlog's.
        let latest = self.link.as_ref().map(|l| l.stats.lost_frames);
        if let Some(lost) = b.link_lost_frames.or(latest) {
            let this = lost.saturating_sub(self.link_lost_at_connect);
            self.link_backlog_lost.1 = self.link_backlog_lost.1.max(this);
        }
    }

    /// Link frames lost inside connect backlogs (the link's `lost_frames` includes them).
    pub fn link_backlog_lost_frames(&self) -> u64 {
        self.link_backlog_lost.0 + self.link_backlog_lost.1
    }

    /// Account a non-sample message (HELLO starts settling, STATUS updates device state).
    pub fn on_message(&mut self, m: &Message, now_s: f64) {
        match m {
            Message::Hello(info) => {
                for s in &info.sensors {
                    self.expect(s.id);
                }
                if !self.seen_hello {
                    self.seen_hello = true;
                    self.settle_until_s = Some(now_s + self.settings.settling_after_hello_s);
                }
            }
            Message::Status(st) => {
                if self.last_uptime_ms.is_some_and(|u| st.uptime_ms < u) {
                    // Uptime went back: the device rebooted, its next HELLO restarts settling.
                    self.seen_hello = false;
                }
                self.last_uptime_ms = Some(st.uptime_ms);
                for s in &st.sensors {
                    self.sensors.entry(s.id).or_default().status = Some(s.clone());
                }
            }
            _ => {}
        }
    }

    /// Latest link report, if any arrived.
    pub fn link(&self) -> Option<&LinkSnapshot> {
        self.link.as_ref()
    }

    /// Health of one sensor at `now_s`.
    pub fn sensor(&self, id: u8, now_s: f64) -> Option<SensorHealth> {
        let t = self.sensors.get(&id)?;
        let hello_settling = self.settle_until_s.is_some_and(|u| now_s < u);
        Some(t.health(id, now_s, hello_settling, &self.settings))
    }

    /// Health of the link and every known sensor at `now_s`.
    pub fn snapshot(&self, now_s: f64) -> HealthSnapshot {
        HealthSnapshot {
            link: self.link.clone(),
            sensors: self
                .sensors
                .keys()
                .filter_map(|&id| self.sensor(id, now_s))
                .collect(),
        }
    }
}

/// `| |q| − 1 |` and whether the sample is invalid: a quaternion that is not finite or not
/// near unit norm, or raw values that are not physically possible (the rule every reader
/// applies, [`crate::fusion::validity::check_raw`]).
fn check_values(s: &Sample, max_norm_error: f64) -> (Option<f64>, bool) {
    let raw_bad = crate::fusion::validity::check_raw(s.gyro_radps, s.accel_mps2, s.mag_ut).is_err();
    let Some(q) = s.quat_wxyz else {
        return (None, raw_bad);
    };
    if q.iter().any(|x| !x.is_finite()) {
        return (None, true);
    }
    let err = (q.iter().map(|x| x * x).sum::<f64>().sqrt() - 1.0).abs();
    (Some(err), raw_bad || err > max_norm_error)
}

impl SensorTracker {
    /// Account one sample taken at `now_s`; returns the backlog its connection began with,
    /// once this sample shows the stream is live.
    fn record(&mut self, ts: &TimedSample, now_s: f64, st: &HealthSettings) -> Option<Backlog> {
        let s = &ts.sample;
        let samples_before = self.samples;
        self.samples += 1;
        let (norm_err, invalid) = check_values(s, st.max_norm_error);
        if let Some(e) = norm_err {
            self.norm_error_max = self.norm_error_max.max(e);
        }
        self.last_norm_error = norm_err;
        self.last_invalid = invalid;
        self.invalid += u64::from(invalid);
        let (rebooted, own_us) = self.advance_clock(s.device_time_us);
        let lost_before = self.lost;
        self.count_lost(s.seq, rebooted);
        if !invalid {
            self.track_frozen(s.quat_wxyz, now_s);
        }
        self.flag_settling = s.flags.has(SampleFlags::SETTLING);
        self.last_rx_s = Some(now_s);
        let own_s = own_us.map(|u| u as f64 / US_PER_S);
        let behind_s = own_s.map(|d| ts.host_time_s - d);
        self.push_tick(now_s, behind_s, st);
        let (Some(dev_s), Some(offset_s)) = (own_s, behind_s) else {
            self.connect.end();
            return None;
        };
        let arrival = Arrival {
            rx_s: now_s,
            dev_s,
            offset_s,
            samples_before,
            lost_before,
            lost_with: self.lost,
        };
        let found = self.connect.observe(arrival)?;
        // Loss counting starts from the first live sample; the burst is counted apart.
        self.backlog += found.samples;
        self.lost = self.lost.saturating_sub(found.lost);
        Some(found)
    }

    /// Add a tick at `now_s` to the rate window and drop those older than the window.
    fn push_tick(&mut self, now_s: f64, behind_s: Option<f64>, st: &HealthSettings) {
        let dev_s = self.dev_clock.map(|(_, u)| u as f64 / US_PER_S);
        self.window.push_back(Tick {
            rx_s: now_s,
            dev_s,
            behind_s,
        });
        while self
            .window
            .front()
            .is_some_and(|f| f.rx_s < now_s - st.rate_window_s)
        {
            self.window.pop_front();
        }
    }

    /// Unwrap the device clock: `true` if it jumped backwards (reboot: forget sequences), and
    /// this sample's own unwrapped time (behind the newest for a reordered one), µs.
    fn advance_clock(&mut self, t_us: Option<u32>) -> (bool, Option<u64>) {
        let Some(t) = t_us else {
            return (false, None);
        };
        match self.dev_clock {
            Some((raw, u)) if t.wrapping_sub(raw) < 1 << 31 => {
                let own = u + u64::from(t.wrapping_sub(raw));
                self.dev_clock = Some((t, own));
                (false, Some(own))
            }
            // Slightly behind the newest: a reordered sample, not a reboot.
            Some((raw, u)) if raw.wrapping_sub(t) <= REORDER_TOLERANCE_US => {
                (false, u.checked_sub(u64::from(raw.wrapping_sub(t))))
            }
            Some(_) => {
                self.dev_clock = Some((t, u64::from(t)));
                self.window.clear();
                (true, Some(u64::from(t)))
            }
            None => {
                self.dev_clock = Some((t, u64::from(t)));
                (false, Some(u64::from(t)))
            }
        }
    }

    /// Sequence gaps are lost samples (wrap-aware; duplicates, late arrivals and big jumps
    /// are not loss); a reboot or a change of counter width restarts tracking.
    fn count_lost(&mut self, seq: Option<Seq>, rebooted: bool) {
        let Some(cur) = seq else { return };
        if rebooted || self.seq.last().is_some_and(|p| p.modulus != cur.modulus) {
            self.seq.reset();
        }
        match self.seq.observe(cur) {
            SeqStep::Gap(n) => self.lost += u64::from(n),
            SeqStep::Filled => self.lost = self.lost.saturating_sub(1),
            _ => {}
        }
    }

    fn track_frozen(&mut self, q: Option<[f64; 4]>, now_s: f64) {
        if let Some(v) = q {
            self.fine_resolution |= v.iter().any(|x| !is_coarse(*x));
        }
        if q.is_some() && q == self.last_quat {
            return;
        }
        self.last_quat = q;
        self.quat_since_s = now_s;
    }

    fn health(&self, id: u8, now_s: f64, hello: bool, st: &HealthSettings) -> SensorHealth {
        let age_s = self.last_rx_s.map(|t| (now_s - t).max(0.0));
        let frozen = self.fine_resolution
            && self.last_quat.is_some()
            && self
                .last_rx_s
                .is_some_and(|t| t - self.quat_since_s > st.frozen_after_s);
        let dev_state = self.status.as_ref().map(|s| s.state);
        let settling = self.flag_settling || dev_state == Some(status_state::SETTLING) || hello;
        let (rate_hz, device_rate_hz, jitter_ms) = self.rates(now_s, st);
        let state = if self.samples == 0 {
            match dev_state {
                Some(status_state::ERROR) => SensorState::Error,
                _ => SensorState::Absent,
            }
        } else if age_s.is_some_and(|a| a > st.stale_after_s) {
            SensorState::Stale
        } else if frozen
            || self.last_invalid
            || dev_state == Some(status_state::ERROR)
            || dev_state == Some(status_state::ABSENT)
        {
            SensorState::Error
        } else if settling {
            SensorState::Settling
        } else {
            SensorState::Ok
        };
        SensorHealth {
            id,
            state,
            samples: self.samples,
            rate_hz,
            device_rate_hz,
            jitter_ms,
            lost: self.lost,
            backlog: self.backlog,
            invalid: self.invalid,
            norm_error_max: self.norm_error_max,
            last_norm_error: self.last_norm_error,
            age_s,
            frozen,
            settling,
            status: self.status.clone(),
        }
    }

    /// Host rate, device rate and interval jitter over the ticks still inside the window, less
    /// those far behind the least delayed one (a backlog's: their device times would stretch
    /// the span over the samples the device dropped while nobody read).
    fn rates(&self, now_s: f64, st: &HealthSettings) -> (f64, Option<f64>, Option<f64>) {
        let recent = || {
            self.window
                .iter()
                .copied()
                .filter(|t| t.rx_s >= now_s - st.rate_window_s)
        };
        let least = recent().filter_map(|t| t.behind_s).reduce(f64::min);
        let ticks: Vec<Tick> = recent()
            .filter(|t| {
                t.behind_s
                    .zip(least)
                    .is_none_or(|(b, l)| b - l <= BACKLOG_BEHIND_S)
            })
            .collect();
        let (Some(first), Some(last)) = (ticks.first(), ticks.last()) else {
            return (0.0, None, None);
        };
        let n = (ticks.len() - 1) as f64;
        // A stream that stopped (stale) counts its silence too, so its rate falls at once
        // instead of holding the last value until the window empties — on either clock.
        let silence = if now_s - last.rx_s > st.stale_after_s {
            now_s - last.rx_s
        } else {
            0.0
        };
        let span = last.rx_s - first.rx_s + silence;
        let rate = if span > 0.0 { n / span } else { 0.0 };
        let dev_span = last.dev_s.zip(first.dev_s).map(|(l, f)| l - f + silence);
        let dev_rate = dev_span.filter(|s| *s > 0.0).map(|s| n / s);
        let intervals: Vec<f64> = ticks
            .windows(2)
            .map(|w| match (w[1].dev_s, w[0].dev_s) {
                (Some(b), Some(a)) => b - a,
                _ => w[1].rx_s - w[0].rx_s,
            })
            .collect();
        (rate, dev_rate, std_dev(&intervals).map(|s| s * MS_PER_S))
    }
}

/// Steps of text output that rounds to two decimals (i2cdevlib readable `quat` lines).
const COARSE_STEPS_PER_UNIT: f64 = 100.0;

/// True if `x` sits on the two-decimal grid: a resting sensor printed that coarsely repeats
/// itself legitimately, so such streams are never called frozen.
fn is_coarse(x: f64) -> bool {
    let k = x * COARSE_STEPS_PER_UNIT;
    (k - k.round()).abs() < 1e-6
}

/// Population standard deviation; `None` for fewer than two values.
fn std_dev(v: &[f64]) -> Option<f64> {
    if v.len() < 2 {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    Some((v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{DeviceInfo, DeviceStatus};

    fn sample(id: u8, seq: u32, t_us: u32, q: [f64; 4]) -> TimedSample {
        TimedSample {
            host_time_s: f64::from(t_us) / US_PER_S,
            sample: Sample {
                sensor_id: id,
                seq: Some(Seq {
                    value: seq,
                    modulus: 1 << 16,
                }),
                device_time_us: Some(t_us),
                quat_wxyz: Some(q),
                ..Sample::default()
            },
        }
    }

    /// A slowly turning unit quaternion (never frozen).
    fn turning(i: u32) -> [f64; 4] {
        let a = f64::from(i) * 1e-3;
        [a.cos(), a.sin(), 0.0, 0.0]
    }

    fn stream(h: &mut HealthTracker, id: u8, seqs: impl Iterator<Item = u32>) -> f64 {
        let mut now = 0.0;
        for s in seqs {
            now = f64::from(s) * 0.01;
            h.on_sample(&sample(id, s % 65536, s * 10_000, turning(s)), now);
        }
        now
    }

    #[test]
    fn steady_100hz_is_ok_with_exact_rate() {
        let mut h = HealthTracker::new(HealthSettings::DEFAULT);
        let now = stream(&mut h, 1, 0..500);
        let s = h.sensor(1, now).expect("sensor");
        assert_eq!((s.samples, s.lost, s.invalid), (500, 0, 0));
        assert!((s.rate_hz - 100.0).abs() < 1e-6, "{}", s.rate_hz);
        assert!((s.device_rate_hz.expect("dev") - 100.0).abs() < 1e-6);
        assert!(s.jitter_ms.expect("jitter") < 1e-6);
        assert_eq!(s.state, SensorState::Ok);
    }

    /// A device streaming at 100 Hz since 20 s before the port was opened: the OS kept its
    /// first 128 samples, it dropped the next 1752 while nobody read and kept the 120 after
    /// them; then the live stream, which loses one sample (2100). Host times through the real
    /// timebase; a link report every 10 samples, counting the gaps as a frame decoder does.
    #[test]
    fn a_connect_backlog_is_counted_apart_and_neither_loss_nor_a_rate() {
        let mut h = HealthTracker::new(HealthSettings::DEFAULT);
        let mut tb = crate::acquisition::timebase::Timebase::new();
        h.on_event(&Event::Link(LinkState::Connected { path: "p".into() }), 0.1);
        let report = |lost_frames| {
            Event::Stats(LinkSnapshot {
                state: LinkState::Connected { path: "p".into() },
                stats: crate::protocol::LinkStats {
                    lost_frames,
                    ..Default::default()
                },
                reconnects: 0,
                paused: false,
                protocol: crate::protocol::Protocol::Frame,
            })
        };
        let seqs = (0..128).chain(1880..2100).chain(2101..2300);
        let (mut link_lost, mut now, mut rate_after_drain) = (0, 0.0, None);
        for (n, i) in seqs.enumerate() {
            let t_us = i * 10_000;
            let dev_s = f64::from(i) * 0.01;
            // The backlog drains in 25 ms from t = 0.1 s; then samples arrive as made.
            now = if i < 2000 {
                0.1 + n as f64 * 1e-4
            } else {
                dev_s - 19.875
            };
            let mut ts = sample(0, i, t_us, turning(i));
            ts.host_time_s = tb.map(t_us, now);
            h.on_sample(&ts, now);
            link_lost += u64::from(i == 1880) * 1752 + u64::from(i == 2101);
            if n % 10 == 9 {
                h.on_event(&report(link_lost), now);
            }
            if i == 2050 {
                rate_after_drain = h.sensor(0, now).and_then(|s| s.device_rate_hz);
            }
        }
        let s = h.sensor(0, now).expect("sensor");
        assert_eq!(s.samples, 128 + 220 + 199);
        assert_eq!(s.lost, 1, "only the live loss");
        assert!((200..=248).contains(&s.backlog), "{}", s.backlog);
        assert_eq!(h.link_backlog_lost_frames(), 1752);
        let rate = rate_after_drain.expect("rate");
        assert!(
            (rate - 100.0).abs() < 1.0,
            "0.5 s after the drain: {rate} Hz"
        );
        let rate = s.device_rate_hz.expect("rate");
        assert!((rate - 100.0).abs() < 1.0, "{rate} Hz");
    }

    #[test]
    fn gaps_count_lost_across_sequence_wrap() {
        let mut h = HealthTracker::new(HealthSettings::DEFAULT);
        // 65530..65546 with 65534 and 65536 (=0) and 65537 (=1) missing.
        let seqs = (65_530..65_546).filter(|s| ![65_534, 65_536, 65_537].contains(s));
        let now = stream(&mut h, 0, seqs);
        assert_eq!(h.sensor(0, now).expect("s").lost, 3);
    }

    #[test]
    fn invalid_quaternions_are_counted_with_norm_error() {
        let mut h = HealthTracker::new(HealthSettings::DEFAULT);
        let qs = [
            [f64::NAN, 0.0, 0.0, 0.0],
            [0.0; 4],
            [1.5, 0.0, 0.0, 0.0],
            [1.05, 0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0],
        ];
        for (i, q) in qs.iter().enumerate() {
            let i = i as u32;
            h.on_sample(&sample(2, i, i * 10_000, *q), f64::from(i) * 0.01);
        }
        let s = h.sensor(2, 0.05).expect("s");
        assert_eq!(s.invalid, 3);
        assert!((s.norm_error_max - 1.0).abs() < 1e-12);
        assert_eq!(s.state, SensorState::Ok);
    }

    #[test]
    fn stale_then_absent_and_rate_decays() {
        let mut h = HealthTracker::new(HealthSettings::DEFAULT);
        h.expect(2);
        let now = stream(&mut h, 1, 0..100);
        assert_eq!(h.sensor(2, now).expect("s").state, SensorState::Absent);
        let later = h.sensor(1, now + 0.6).expect("s");
        assert_eq!(later.state, SensorState::Stale);
        assert!((later.age_s.expect("age") - 0.6).abs() < 1e-9);
        let fresh = h.sensor(1, now).expect("s").rate_hz;
        assert!(
            later.rate_hz < 0.8 * fresh,
            "a silent sensor's rate falls at once: {} then {fresh}",
            later.rate_hz
        );
        assert_eq!(h.sensor(1, now + 10.0).expect("s").rate_hz, 0.0);
    }

    #[test]
    fn two_decimal_text_at_rest_is_not_frozen() {
        let mut h = HealthTracker::new(HealthSettings::DEFAULT);
        for i in 0..300u32 {
            let q = [0.71, 0.0, 0.71, 0.0];
            h.on_sample(&sample(0, i, i * 10_000, q), f64::from(i) * 0.01);
        }
        assert!(!h.sensor(0, 2.99).expect("s").frozen);
    }

    #[test]
    fn identical_quaternions_freeze_after_one_second() {
        let mut h = HealthTracker::new(HealthSettings::DEFAULT);
        h.on_sample(&sample(0, 999, 0, turning(3)), 0.0);
        for i in 0..150u32 {
            h.on_sample(
                &sample(0, i, i * 10_000, [1.0, 0.0, 0.0, 0.0]),
                f64::from(i) * 0.01,
            );
        }
        let s = h.sensor(0, 1.49).expect("s");
        assert!(s.frozen);
        assert_eq!(s.state, SensorState::Error);
        h.on_sample(&sample(0, 150, 1_500_000, turning(7)), 1.5);
        assert!(!h.sensor(0, 1.5).expect("s").frozen);
    }

    #[test]
    fn device_reboot_does_not_count_lost() {
        let mut h = HealthTracker::new(HealthSettings::DEFAULT);
        stream(&mut h, 0, 40_000..40_100);
        // Reboot: sequence and clock start again from zero.
        h.on_sample(&sample(0, 0, 5_000, turning(1)), 1000.0);
        h.on_sample(&sample(0, 1, 15_000, turning(2)), 1000.01);
        assert_eq!(h.sensor(0, 1000.01).expect("s").lost, 0);
    }

    #[test]
    fn hello_and_status_drive_settling_and_error() {
        let mut h = HealthTracker::new(HealthSettings::DEFAULT);
        let hello = DeviceInfo {
            firmware: "t".into(),
            sensors: vec![],
        };
        h.on_message(&Message::Hello(hello.clone()), 0.0);
        let now = stream(&mut h, 0, 0..100);
        assert_eq!(h.sensor(0, now).expect("s").state, SensorState::Settling);
        // A periodic HELLO later does not restart settling.
        h.on_message(&Message::Hello(hello), 6.0);
        let now = stream(&mut h, 0, 600..700);
        assert_eq!(h.sensor(0, now).expect("s").state, SensorState::Ok);
        let status = |state| DeviceStatus {
            sensors: vec![SensorStatus {
                id: 0,
                state,
                err: 0x10,
                fifo_overflows: 0,
                i2c_errors: 3,
            }],
            uptime_ms: 7000,
        };
        h.on_message(&Message::Status(status(4)), now);
        assert_eq!(h.sensor(0, now).expect("s").state, SensorState::Error);
        h.on_message(&Message::Status(status(2)), now);
        assert_eq!(h.sensor(0, now).expect("s").state, SensorState::Settling);
    }
}
