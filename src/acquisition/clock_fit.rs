//! One board's device clock fitted onto the session clock: an offset **and** a drift.
//!
//! Owns unwrapping a board's 32-bit µs clock (wrap, reordering, reboot), the fit and the
//! latency floor. Every sample's arrival is an upper bound on the board's clock offset
//! (`session − device ≤ arrival − t_dev`: the sample was taken before it arrived), so the
//! offsets lie on or above one line whose slope is the drift. The fit keeps the smallest
//! `arrival − t_dev` of every [`BUCKET_S`] of device time over the last [`WINDOW_S`] (arrival
//! jitter only ever raises a point, so the bucket minima hug the line), fits the slope to the
//! lower half of them (least squares, twice) and puts the line under all of them: the earliest
//! arrival of a sample taken at any device time. PING/PONG round trips give what that line
//! still contains — the board's wait before sending and the one-way delay: a PONG's `t_us` was
//! read between the PING leaving (`tx`) and the PONG arriving (`rx`); the round trip with the
//! shortest time (the least queueing either way) puts that instant at `(tx + rx) / 2`, and how
//! far the arrival line lies after it is the floor subtracted from every mapped time
//! (symmetric paths assumed; 0 without PONGs). Pure: every observation carries its host time.
//! Must not do I/O or know boards.

use std::collections::VecDeque;

/// Device time covered by one minimum bucket, s.
pub const BUCKET_S: f64 = 0.25;
/// Device time the fit looks back over, s (a replay from mid-session fits exactly what the
/// live monitor fitted once this much of it has passed).
pub const WINDOW_S: f64 = 10.0;
/// Shortest span of buckets from which a drift is fitted (before: offset only), s.
pub const MIN_DRIFT_SPAN_S: f64 = 2.0;
/// Largest drift believed, ppm (crystals are within ±50 ppm; beyond this the fit is noise).
pub const MAX_DRIFT_PPM: f64 = 1000.0;
/// A backward device-time step up to this is reordering, beyond it a reboot, µs.
pub const REBOOT_STEP_US: u32 = 1_000_000;
/// A PONG whose round trip is longer than this is not used (or not ours), s.
pub const MAX_RTT_S: f64 = 1.0;
/// PONGs remembered for the floor at most (those of the last [`WINDOW_S`]).
const PONGS_KEPT: usize = 64;
/// Least-squares passes on the lower half of the points.
const LOWER_HALF_PASSES: usize = 2;
/// Half the u32 range: forward steps below it are forward (possibly across a wrap).
const HALF_RANGE: u32 = 1 << 31;
/// Microseconds per second.
const US_PER_S: f64 = 1e6;
/// Parts per million.
const PPM: f64 = 1e6;

/// One upper bound on the offset: device time `x` (s, unwrapped) and `y = arrival − x` (s).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Point {
    x: f64,
    y: f64,
}

/// `y = y0 + slope · (x − x0)`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Line {
    x0: f64,
    y0: f64,
    slope: f64,
}

impl Line {
    fn at(&self, x: f64) -> f64 {
        self.y0 + self.slope * (x - self.x0)
    }
}

/// One PING/PONG round trip: device time of the PONG, PING sent, PONG arrived (session s).
#[derive(Clone, Copy, Debug, PartialEq)]
struct RoundTrip {
    x: f64,
    tx: f64,
    rx: f64,
}

/// A 32-bit µs device clock, unwrapped.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Unwrap {
    /// Newest raw value and its unwrapped µs.
    last: Option<(u32, u64)>,
}

/// What one device timestamp is.
enum Step {
    /// Unwrapped device time, s.
    At(f64),
    /// The clock went back by more than [`REBOOT_STEP_US`]: the board restarted.
    Reboot,
}

impl Unwrap {
    fn step(&mut self, t_us: u32) -> Step {
        let Some((raw, u)) = self.last else {
            self.last = Some((t_us, u64::from(t_us)));
            return Step::At(u64::from(t_us) as f64 / US_PER_S);
        };
        let fwd = t_us.wrapping_sub(raw);
        if fwd < HALF_RANGE {
            let v = u + u64::from(fwd);
            self.last = Some((t_us, v));
            return Step::At(v as f64 / US_PER_S);
        }
        let back = raw.wrapping_sub(t_us);
        if back <= REBOOT_STEP_US && u >= u64::from(back) {
            return Step::At((u - u64::from(back)) as f64 / US_PER_S);
        }
        Step::Reboot
    }
}

/// A sample's time on the session clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mapped {
    /// Session time the sample was taken at, s.
    pub t_s: f64,
    /// The device clock went back (the board restarted): the fit started afresh here.
    pub rebooted: bool,
}

/// The fit for one device clock; see the module docs.
#[derive(Clone, Debug, Default)]
pub struct ClockFit {
    clock: Unwrap,
    /// The open bucket (its index on the grid of [`BUCKET_S`]) and its lowest point.
    bucket: Option<(f64, Point)>,
    /// Closed buckets' lowest points, oldest first.
    points: VecDeque<Point>,
    line: Option<Line>,
    /// One-way delay the arrival line contains (from the PONGs), s.
    floor_s: f64,
    trips: VecDeque<RoundTrip>,
    newest_x: f64,
    resets: u64,
}

impl ClockFit {
    /// A fit with no history.
    pub fn new() -> ClockFit {
        ClockFit::default()
    }

    /// Forget everything (a new connection, a reboot); the reboot count stays.
    pub fn reset(&mut self) {
        let resets = self.resets;
        *self = ClockFit {
            resets,
            ..ClockFit::default()
        };
    }

    /// Times the device clock went back (board restarts seen).
    pub fn reboots(&self) -> u64 {
        self.resets
    }

    /// Unwrap `t_us`; a reboot resets the fit (and is reported) and starts it at `t_us`.
    fn device_s(&mut self, t_us: u32) -> (f64, bool) {
        match self.clock.step(t_us) {
            Step::At(x) => (x, false),
            Step::Reboot => {
                self.reset();
                self.resets += 1;
                match self.clock.step(t_us) {
                    Step::At(x) => (x, true),
                    Step::Reboot => (f64::from(t_us) / US_PER_S, true),
                }
            }
        }
    }

    /// A sample stamped `t_us` by the device arrived at `arrival_s` (session time): its
    /// session time (never after its arrival).
    pub fn sample(&mut self, t_us: u32, arrival_s: f64) -> Mapped {
        let (x, rebooted) = self.device_s(t_us);
        let y = arrival_s - x;
        self.add(Point { x, y });
        let open = self.open_min().unwrap_or(y);
        let fitted = self.line.map_or(open, |l| l.at(x).min(open));
        Mapped {
            t_s: x + fitted - self.floor_s,
            rebooted,
        }
    }

    /// A PONG carrying device time `t_us` answered a PING sent at `tx_s` and arrived at
    /// `rx_s` (session time). Returns false if the round trip is not plausible.
    pub fn pong(&mut self, t_us: u32, tx_s: f64, rx_s: f64) -> bool {
        let rtt = rx_s - tx_s;
        if !(0.0..=MAX_RTT_S).contains(&rtt) {
            return false;
        }
        let (x, _) = self.device_s(t_us);
        if self.trips.len() >= PONGS_KEPT {
            self.trips.pop_front();
        }
        self.trips.push_back(RoundTrip {
            x,
            tx: tx_s,
            rx: rx_s,
        });
        self.refit_floor();
        true
    }

    /// The lowest point of the open bucket.
    fn open_min(&self) -> Option<f64> {
        self.bucket.map(|(_, p)| p.y)
    }

    /// Buckets lie on a fixed grid of device time, so a replay that starts mid-session has
    /// the live fit's very points (and line) once [`WINDOW_S`] of it has passed.
    fn add(&mut self, p: Point) {
        self.newest_x = self.newest_x.max(p.x);
        let key = (p.x / BUCKET_S).floor();
        match &mut self.bucket {
            Some((open, min)) if key == *open => {
                if p.y < min.y {
                    *min = p;
                }
                return;
            }
            // A reordered sample of a bucket already closed: it waited longer than the bucket's
            // minimum did, so it cannot lower the envelope.
            Some((open, _)) if key < *open => return,
            Some((_, min)) => {
                let closed = *min;
                self.points.push_back(closed);
            }
            None => {}
        }
        self.bucket = Some((key, p));
        while self
            .points
            .front()
            .is_some_and(|f| f.x < self.newest_x - WINDOW_S)
        {
            self.points.pop_front();
        }
        self.trips.retain(|t| t.x >= self.newest_x - WINDOW_S);
        self.refit();
    }

    /// The line under every closed bucket's point, its slope fitted to their lower half.
    fn refit(&mut self) {
        let pts: Vec<Point> = self.points.iter().copied().collect();
        let (Some(first), Some(last)) = (
            pts.iter().map(|p| p.x).min_by(f64::total_cmp),
            pts.iter().map(|p| p.x).max_by(f64::total_cmp),
        ) else {
            return;
        };
        let mean = pts.iter().map(|p| p.x).sum::<f64>() / pts.len() as f64;
        let max = MAX_DRIFT_PPM / PPM;
        let slope = if last - first < MIN_DRIFT_SPAN_S {
            0.0
        } else {
            lower_slope(&pts).unwrap_or(0.0).clamp(-max, max)
        };
        self.line = lowest_with_slope(&pts, mean, slope);
        self.refit_floor();
    }

    /// The one-way delay in the arrival line, from the shortest round trip remembered.
    fn refit_floor(&mut self) {
        let Some(best) = self
            .trips
            .iter()
            .min_by(|a, b| (a.rx - a.tx).total_cmp(&(b.rx - b.tx)))
            .copied()
        else {
            self.floor_s = 0.0;
            return;
        };
        let y = self
            .line
            .map(|l| l.at(best.x))
            .or(self.open_min())
            .unwrap_or(best.rx - best.x);
        let arrival = best.x + y;
        let mid = 0.5 * (best.tx + best.rx);
        let most = (arrival - best.tx).min(0.5 * (best.rx - best.tx)).max(0.0);
        self.floor_s = (arrival - mid).clamp(0.0, most);
    }

    /// Session time minus device time now (the offset of the newest sample's instant), s.
    pub fn offset_s(&self) -> Option<f64> {
        let y = match self.line {
            Some(l) => l
                .at(self.newest_x)
                .min(self.open_min().unwrap_or(f64::INFINITY)),
            None => self.open_min()?,
        };
        Some(y - self.floor_s)
    }

    /// How much faster the device's clock runs than the session clock, ppm (negative: slower),
    /// once the fit spans [`MIN_DRIFT_SPAN_S`].
    pub fn drift_ppm(&self) -> Option<f64> {
        let span = match (self.points.front(), self.points.back()) {
            (Some(a), Some(b)) => b.x - a.x,
            _ => 0.0,
        };
        (span >= MIN_DRIFT_SPAN_S)
            .then(|| self.line.map(|l| -l.slope * PPM))
            .flatten()
    }

    /// The one-way delay subtracted from every mapped time (from the PONGs), s.
    pub fn floor_s(&self) -> f64 {
        self.floor_s
    }

    /// The shortest PING/PONG round trip remembered, s.
    pub fn rtt_s(&self) -> Option<f64> {
        self.trips
            .iter()
            .map(|t| t.rx - t.tx)
            .min_by(f64::total_cmp)
    }

    /// The latest PING/PONG round trip, s.
    pub fn last_rtt_s(&self) -> Option<f64> {
        self.trips.back().map(|t| t.rx - t.tx)
    }
}

/// The highest line of `slope` under every point of `pts`, anchored at `x0`.
fn lowest_with_slope(pts: &[Point], x0: f64, slope: f64) -> Option<Line> {
    let y0 = pts
        .iter()
        .map(|p| p.y - slope * (p.x - x0))
        .min_by(f64::total_cmp)?;
    Some(Line { x0, y0, slope })
}

/// Least-squares slope of `pts`, refitted to the points on or under the line (the lower
/// half) [`LOWER_HALF_PASSES`] times: the points jitter lifted least decide it.
fn lower_slope(pts: &[Point]) -> Option<f64> {
    let mut slope = fit_slope(pts.iter())?;
    for _ in 0..LOWER_HALF_PASSES {
        let mut r: Vec<f64> = pts.iter().map(|p| p.y - slope * p.x).collect();
        r.sort_by(f64::total_cmp);
        let median = r[r.len() / 2];
        let lower = pts.iter().filter(|p| p.y - slope * p.x <= median);
        match fit_slope(lower) {
            Some(s) => slope = s,
            None => break,
        }
    }
    Some(slope)
}

/// Least-squares slope of y over x; `None` with fewer than two distinct x.
fn fit_slope<'a>(pts: impl Iterator<Item = &'a Point> + Clone) -> Option<f64> {
    let n = pts.clone().count() as f64;
    if n < 2.0 {
        return None;
    }
    let (mx, my) = pts
        .clone()
        .fold((0.0, 0.0), |(a, b), p| (a + p.x / n, b + p.y / n));
    let (sxy, sxx) = pts.fold((0.0, 0.0), |(a, b), p| {
        (a + (p.x - mx) * (p.y - my), b + (p.x - mx) * (p.x - mx))
    });
    (sxx > 0.0).then(|| sxy / sxx)
}

/// Session time (s) of the µs stamp `stamp_us` (session µs, wrapping u32) taken at most
/// [`MAX_RTT_S`]·4 before `now_s`; `None` if it cannot be that.
pub fn session_s_of_stamp(stamp_us: u32, now_s: f64) -> Option<f64> {
    if !now_s.is_finite() || now_s < 0.0 {
        return None;
    }
    let now_us = (now_s * US_PER_S) as u64;
    let back = (now_us as u32).wrapping_sub(stamp_us);
    let back_s = f64::from(back) / US_PER_S;
    (back_s <= 4.0 * MAX_RTT_S).then_some(now_s - back_s)
}

/// A session time as the wrapping µs stamp [`session_s_of_stamp`] reads.
pub fn stamp_of_session_s(t_s: f64) -> u32 {
    if t_s.is_finite() && t_s > 0.0 {
        (t_s * US_PER_S) as u64 as u32
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::rng::Rng;

    /// A board clock with `skew_ppm` and boot offset; samples at 100 Hz from session t=1 s,
    /// arriving after `base_s` plus uniform jitter up to `jitter_s`.
    fn run(skew_ppm: f64, jitter_s: f64, seconds: f64, seed: u64) -> (ClockFit, f64) {
        let mut fit = ClockFit::new();
        let mut rng = Rng::new(seed);
        let base_s = 0.002;
        let boot_us = 4_280_000_000u64; // wraps after about 15 s
        let mut worst = 0.0_f64;
        let n = (seconds * 100.0) as usize;
        for k in 0..n {
            let t = 1.0 + k as f64 * 0.01;
            let dev_us = (boot_us as f64 + t * (1.0 + skew_ppm / PPM) * US_PER_S) as u64;
            let arrival = t + base_s + jitter_s * rng.uniform();
            let m = fit.sample(dev_us as u32, arrival);
            assert!(m.t_s <= arrival + 1e-9, "never after its arrival");
            if t > 5.0 {
                worst = worst.max((m.t_s - (t + base_s)).abs());
            }
        }
        (fit, worst)
    }

    #[test]
    fn offset_and_drift_are_fitted_under_jitter_and_the_clock_wraps() {
        for skew in [-150.0, 0.0, 100.0, 200.0] {
            let (fit, worst) = run(skew, 0.005, 60.0, 3);
            let drift = fit.drift_ppm().expect("drift");
            assert!((drift - skew).abs() < 20.0, "skew {skew}: drift {drift}");
            assert!(worst < 0.0007, "skew {skew}: worst {worst}");
            assert_eq!(fit.reboots(), 0, "the 32-bit clock wrapped, no reboot");
        }
    }

    #[test]
    fn a_pong_puts_the_floor_under_the_arrival_line() {
        let mut fit = ClockFit::new();
        // Device clock = session time; samples arrive 3 ms after they are taken.
        for k in 0..400 {
            let t = k as f64 * 0.01;
            fit.sample((t * US_PER_S) as u32, t + 0.003);
        }
        assert!(fit.offset_s().is_some_and(|o| (o - 0.003).abs() < 1e-6));
        // PING at 4.000, PONG read at 4.003, arrives 4.006: symmetric 3 ms each way.
        assert!(fit.pong(4_003_000, 4.0, 4.006));
        assert!((fit.floor_s() - 0.003).abs() < 1e-6, "{}", fit.floor_s());
        let m = fit.sample(4_010_000, 4.013);
        assert!((m.t_s - 4.010).abs() < 1e-6, "{m:?}");
        assert!(
            !fit.pong(4_020_000, 4.0, 9.0),
            "a 5 s round trip is not ours"
        );
        assert!(fit.rtt_s().is_some_and(|r| (r - 0.006).abs() < 1e-9));
    }

    #[test]
    fn reordering_is_not_a_reboot_and_a_restart_is() {
        let mut fit = ClockFit::new();
        fit.sample(50_000_000, 1.0);
        let late = fit.sample(49_990_000, 1.001);
        assert!(!late.rebooted && late.t_s < 1.0);
        let boot = fit.sample(1_000, 2.0);
        assert!(boot.rebooted);
        assert_eq!(fit.reboots(), 1);
        assert!((boot.t_s - 2.0).abs() < 1e-9);
    }

    #[test]
    fn session_stamps_round_trip_across_the_wrap() {
        let t = 4294.9 + 10.0; // past one wrap of the µs counter
        let s = stamp_of_session_s(t - 0.25);
        let back = session_s_of_stamp(s, t).expect("recent");
        assert!((back - (t - 0.25)).abs() < 2e-6);
        assert_eq!(session_s_of_stamp(stamp_of_session_s(t - 100.0), t), None);
    }
}
