//! The start of a connection, where bytes buffered before the port was opened (by the OS, or by
//! a device that kept writing while nobody read) arrive first: a **backlog**, a burst of samples
//! whose device times lie far behind, after which the stream runs in real time. A backlog is
//! not loss: its samples are counted apart, and loss counting starts from the first live sample.
//!
//! Owns the rule that tells a backlog from a stream. Two clocks per sample: its arrival (health
//! `now_s`) against its device time says whether the stream runs in real time; its host time
//! (the device time mapped by [`crate::acquisition::timebase`], whose offset is the least delay
//! seen so far) says how far behind the first samples were — that offset falls by the age of the
//! backlog once live samples arrive, and not at all when samples merely waited in the monitor's
//! own queue (a slow first frame). A stream that never settles into real time (a test writing
//! faster than real time, bursts with pauses) is counted as before. Pure, time-injected; must
//! not touch the counters (the health tracker applies the verdict).

/// The first samples of a connection this much further behind (host time minus device time)
/// than the live stream after them were buffered before the port was opened: a backlog, s.
pub const BACKLOG_BEHIND_S: f64 = 1.0;
/// Arrival minus device time may wander this much while a stream counts as real time (the
/// monitor takes samples in batches, once per frame), s.
const PACE_TOLERANCE_S: f64 = 0.25;
/// A stream that has run in real time this long (arrival time) is live, s.
const LIVE_AFTER_S: f64 = 0.3;
/// Only a connection's first this many seconds (arrival time) can turn out to be a backlog, s.
const CONNECT_PHASE_S: f64 = 5.0;

/// One sample as the connect phase sees it, with the tracker's counters around it.
#[derive(Clone, Copy, Debug)]
pub(super) struct Arrival {
    /// When it was taken (health `now_s`), s.
    pub rx_s: f64,
    /// Its device time (unwrapped), s.
    pub dev_s: f64,
    /// Its host time minus its device time, s.
    pub offset_s: f64,
    /// Samples the tracker had counted before it.
    pub samples_before: u64,
    /// Samples the tracker had counted lost before it.
    pub lost_before: u64,
    /// The same with the gap this sample ended.
    pub lost_with: u64,
}

/// A backlog found at the start of a connection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Backlog {
    /// Samples that arrived in it.
    pub samples: u64,
    /// Sequence gaps inside it and up to the first live sample: not loss.
    pub lost: u64,
    /// The link's lost frames in its first report after the first live sample, if one came.
    pub link_lost_frames: Option<u64>,
}

/// Where a connection's start is; a fresh one per connection.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct ConnectPhase {
    /// Decided (or not decidable): nothing more to find until the next connection.
    over: bool,
    /// The connection's first sample.
    first: Option<Arrival>,
    /// The first sample of the real-time stretch running now.
    live: Option<Arrival>,
    /// The link's lost frames in its first report after `live`.
    link_lost_frames: Option<u64>,
}

impl ConnectPhase {
    /// Nothing to find on this connection (a protocol without device times).
    pub fn end(&mut self) {
        self.over = true;
    }

    /// A link report with `lost_frames` arrived.
    pub fn on_link_report(&mut self, lost_frames: u64) {
        if !self.over && self.live.is_some() && self.link_lost_frames.is_none() {
            self.link_lost_frames = Some(lost_frames);
        }
    }

    /// Take one sample; once the stream has run in real time for [`LIVE_AFTER_S`] the phase is
    /// over, with the backlog before it if its first samples were far enough behind.
    pub fn observe(&mut self, a: Arrival) -> Option<Backlog> {
        if self.over {
            return None;
        }
        let first = *self.first.get_or_insert(a);
        if a.rx_s - first.rx_s > CONNECT_PHASE_S {
            self.over = true;
            return None;
        }
        let live = match self.live {
            Some(l) if in_pace(&l, &a) => l,
            _ => {
                self.live = Some(a);
                self.link_lost_frames = None;
                return None;
            }
        };
        if a.rx_s - live.rx_s < LIVE_AFTER_S {
            return None;
        }
        self.over = true;
        (first.offset_s - live.offset_s > BACKLOG_BEHIND_S).then(|| Backlog {
            samples: live.samples_before - first.samples_before,
            lost: live.lost_with.saturating_sub(first.lost_before),
            link_lost_frames: self.link_lost_frames,
        })
    }
}

/// `a` arrived as far after `from` as its device time is after `from`'s (real time).
fn in_pace(from: &Arrival, a: &Arrival) -> bool {
    ((a.rx_s - from.rx_s) - (a.dev_s - from.dev_s)).abs() <= PACE_TOLERANCE_S
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples at 100 Hz of device time `dev0 + i/100`, arriving at `rx(i)`, mapped to host
    /// time with the least delay seen so far; `gaps` are the indices that end a gap of one.
    fn run(
        n: u32,
        dev0: f64,
        rx: impl Fn(u32) -> f64,
        gaps: &[u32],
    ) -> (ConnectPhase, Option<Backlog>) {
        let mut p = ConnectPhase::default();
        let (mut least, mut lost, mut found) = (f64::INFINITY, 0, None);
        for i in 0..n {
            let dev_s = dev0 + f64::from(i) * 0.01;
            least = f64::min(least, rx(i) - dev_s);
            let lost_before = lost;
            lost += u64::from(gaps.contains(&i));
            let a = Arrival {
                rx_s: rx(i),
                dev_s,
                offset_s: least,
                samples_before: u64::from(i),
                lost_before,
                lost_with: lost,
            };
            if let Some(b) = p.observe(a) {
                assert!(found.is_none(), "one verdict");
                found = Some(b);
            }
        }
        (p, found)
    }

    #[test]
    fn a_burst_of_old_samples_then_real_time_is_a_backlog_and_its_gaps_are_not_loss() {
        // 300 samples buffered (3 s of device time, one gap inside), drained in 30 ms at
        // t = 1 s, then the live stream in real time.
        let rx = |i: u32| {
            if i < 300 {
                1.0 + f64::from(i) * 1e-4
            } else {
                1.03 + f64::from(i - 300) * 0.01
            }
        };
        let (_, found) = run(400, 0.0, rx, &[150, 350]);
        let b = found.expect("a backlog");
        // The last samples of the burst are within the pace tolerance of the live stream.
        assert!((270..=300).contains(&b.samples), "{b:?}");
        assert_eq!(b.lost, 1, "the gap inside the backlog, not the live one");
    }

    #[test]
    fn a_stream_faster_than_real_time_or_in_bursts_is_no_backlog() {
        // 10 s of device time written in 0.5 s: never in real time.
        let (p, found) = run(1000, 0.0, |i| f64::from(i) * 5e-4, &[500]);
        assert!(found.is_none() && !p.over, "undecided, counted as before");
        // Bursts of 1 s of device time, each in 10 ms, 2 s apart.
        let bursts = |i: u32| f64::from(i / 100) * 2.0 + f64::from(i % 100) * 1e-4;
        assert!(run(600, 0.0, bursts, &[50, 250]).1.is_none());
    }

    #[test]
    fn a_slow_first_frame_is_no_backlog() {
        // A second of samples waited in the monitor's queue (arrivals taken late), but the
        // device clock kept pace with their true arrival: host time minus device time is flat.
        let mut p = ConnectPhase::default();
        for i in 0..300u32 {
            let dev_s = 20.0 + f64::from(i) * 0.01;
            let rx_s = if i < 100 { 1.0 } else { dev_s - 19.0 };
            let a = Arrival {
                rx_s,
                dev_s,
                offset_s: -19.0,
                samples_before: u64::from(i),
                lost_before: 0,
                lost_with: 0,
            };
            assert_eq!(p.observe(a), None, "sample {i}");
        }
        assert!(p.over, "decided: a live stream without a backlog");
    }
}
