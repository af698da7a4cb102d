//! Replay: a recorded session's `raw.bin` fed into the engine on a playhead that advances with
//! wall time × speed, with pause, speed and seek. The session clock during a replay is the
//! playhead: every event carries its recorded time, so a replay is the export's computation
//! paced for a human.
//!
//! Owns the playhead ([`ReplayClock`], pure, wall time injected) and the cursor into the
//! recording. A seek re-feeds the engine (silently, sinks muted) from the start — backwards —
//! or from the cursor — forwards — so host filters and recorded calibrations are exactly where
//! they would be had it played through; nothing is lost or counted twice. Must not decode by
//! itself (the shared [`crate::acquisition::ChunkDecoder`], through [`super::feed`]) nor draw.

use super::Engine;
use super::feed::SessionFeed;
use super::offline::plan;
use crate::acquisition::{Event, LinkSnapshot, LinkState};
use crate::calibration::Timeline;
use crate::fusion::FilterSeed;
use crate::recording::RecordingError;
use crate::recording::session::Session;

/// Slowest and fastest replay speed factors.
pub const SPEED_RANGE: (f64, f64) = (0.125, 64.0);
/// Session seconds after a marker during which "previous marker" skips it for the one before
/// (the playhead has hardly moved on since it jumped there).
pub const MARKER_BACK_GRACE_S: f64 = 1.5;

/// The playhead: session time as a function of wall time, clamped to the recording.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplayClock {
    span: (f64, f64),
    anchor_t: f64,
    anchor_wall: f64,
    speed: f64,
    paused: bool,
}

impl ReplayClock {
    /// A clock over `span` (first, last session time) starting at its beginning at `wall_s`.
    pub fn new(span: (f64, f64), wall_s: f64) -> ReplayClock {
        ReplayClock {
            span,
            anchor_t: span.0,
            anchor_wall: wall_s,
            speed: 1.0,
            paused: false,
        }
    }

    /// First and last session time of the recording.
    pub fn span(&self) -> (f64, f64) {
        self.span
    }

    /// Session time at wall time `wall_s`; never past the end.
    pub fn position(&self, wall_s: f64) -> f64 {
        let t = if self.paused {
            self.anchor_t
        } else {
            self.anchor_t + (wall_s - self.anchor_wall) * self.speed
        };
        t.clamp(self.span.0, self.span.1.max(self.span.0))
    }

    /// True once the playhead has reached the end.
    pub fn at_end(&self, wall_s: f64) -> bool {
        self.position(wall_s) >= self.span.1
    }

    fn reanchor(&mut self, wall_s: f64) {
        self.anchor_t = self.position(wall_s);
        self.anchor_wall = wall_s;
    }

    /// Speed factor (1 = real time).
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Set the speed from `wall_s` on, clamped to [`SPEED_RANGE`]; NaN is ignored.
    pub fn set_speed(&mut self, speed: f64, wall_s: f64) {
        if speed.is_nan() {
            return;
        }
        self.reanchor(wall_s);
        self.speed = speed.clamp(SPEED_RANGE.0, SPEED_RANGE.1);
    }

    /// True while paused.
    pub fn is_paused(&self) -> bool {
        self.paused
    }

    /// Pause or resume at `wall_s`.
    pub fn set_paused(&mut self, paused: bool, wall_s: f64) {
        if paused != self.paused {
            self.reanchor(wall_s);
            self.paused = paused;
        }
    }

    /// Put the playhead at `t_s` (clamped) at `wall_s`.
    pub fn seek(&mut self, t_s: f64, wall_s: f64) {
        if t_s.is_nan() {
            return;
        }
        self.anchor_t = t_s.clamp(self.span.0, self.span.1.max(self.span.0));
        self.anchor_wall = wall_s;
    }
}

/// A session being replayed into an engine.
pub struct Replayer {
    feed: SessionFeed,
    clock: ReplayClock,
    seeds: Vec<FilterSeed>,
    heading_seed: Option<serde_json::Value>,
    output_rate_hz: Option<f64>,
    markers: Vec<f64>,
    timeline: Option<Timeline>,
    label: String,
    ended: bool,
    /// The recording's decoder problems have been said (once, at the first end).
    problems_said: bool,
    /// What reading the session met (corrupt stretches, a cut tail, samples.csv read instead).
    notes: Vec<String>,
}

impl Replayer {
    /// Open `session` for replay (its raw bytes, what it carried in, its calibrations).
    /// `timeline` is the calibrations to follow (the recorded ones; see [`super::offline`]).
    pub fn open(session: &Session, timeline: Option<Timeline>) -> Result<Replayer, RecordingError> {
        let (feed, notes) = SessionFeed::open(session)?;
        for n in &notes {
            log::warn!("replay: {n}");
        }
        let plan = plan(&session.events()?);
        Ok(Replayer {
            clock: ReplayClock::new(feed.span(), 0.0),
            feed,
            seeds: plan.seeds,
            heading_seed: plan.heading_seed,
            output_rate_hz: plan.output_rate_hz,
            markers: plan.markers,
            timeline,
            label: format!("replay {}", session.dir.display()),
            ended: false,
            problems_said: false,
            notes,
        })
    }

    /// True once a pump has fed the whole session and finished the engine (the end's frames
    /// made, its summary said): what "the replay ended" means to a front-end, whatever the
    /// wall clock says since.
    pub fn ended(&self) -> bool {
        self.ended
    }

    /// True when the session holds no sample to replay ([`SessionFeed::is_empty`]).
    pub fn is_empty(&self) -> bool {
        self.feed.is_empty()
    }

    /// What reading the session met, for the operator (empty for a clean session).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// Marker times, session seconds.
    pub fn markers(&self) -> &[f64] {
        &self.markers
    }

    /// The playhead's clock.
    pub fn clock(&self) -> &ReplayClock {
        &self.clock
    }

    /// Start at wall time `wall_s`: the engine sees a connection, the recorded filter states
    /// and the recorded calibrations.
    pub fn begin(&mut self, engine: &mut Engine, wall_s: f64) {
        self.clock = ReplayClock::new(self.clock.span(), wall_s);
        engine.log_decoder_problems_at_end();
        self.seed(engine);
        if let Some(rate_hz) = self.output_rate_hz {
            engine.set_sampling_if_unknown(super::Sampling::Grid { rate_hz });
        }
        if let Some(t) = &self.timeline {
            engine.follow_recorded(t.clone());
        }
        let t0 = self.clock.span().0;
        let link = Event::Link(LinkState::Connected {
            path: self.label.clone(),
        });
        engine.on_acquisition_event(&link, t0);
    }

    /// Feed every chunk due at wall time `wall_s`; returns the playhead position (the session
    /// time to run the engine's frame at).
    pub fn pump(&mut self, engine: &mut Engine, wall_s: f64) -> f64 {
        let pos = self.clock.position(wall_s);
        self.feed_until(engine, pos);
        let stats = Event::Stats(self.snapshot());
        engine.on_acquisition_event(&stats, pos);
        if self.feed.is_done() && !self.ended {
            self.ended = true;
            engine.finish();
            engine.on_acquisition_event(&Event::Link(LinkState::Stopped), pos);
            if !std::mem::replace(&mut self.problems_said, true)
                && let Some(p) = super::eventlog::problems_summary(&self.feed.stats())
            {
                log::warn!("replay: the recorded stream held {p} (counted in the link's figures)");
            }
        }
        pos
    }

    fn snapshot(&self) -> LinkSnapshot {
        let state = if self.feed.is_done() {
            LinkState::Stopped
        } else {
            LinkState::Connected {
                path: self.label.clone(),
            }
        };
        LinkSnapshot {
            state,
            stats: self.feed.stats(),
            reconnects: 0,
            paused: self.clock.is_paused(),
            protocol: self.feed.protocol(),
        }
    }

    fn feed_until(&mut self, engine: &mut Engine, t_s: f64) {
        self.feed.feed_until(t_s, |ev, at_s| {
            engine.on_acquisition_event(ev, at_s);
        });
    }

    /// Pause or resume.
    pub fn set_paused(&mut self, paused: bool, wall_s: f64) {
        self.clock.set_paused(paused, wall_s);
    }

    /// Change the speed factor (clamped to [`SPEED_RANGE`]).
    pub fn set_speed(&mut self, speed: f64, wall_s: f64) {
        self.clock.set_speed(speed, wall_s);
    }

    /// Move the playhead to `t_s`: the engine is brought there exactly (re-fed silently from
    /// the start when seeking backwards), so nothing is lost and nothing is counted twice.
    pub fn seek(&mut self, engine: &mut Engine, t_s: f64, wall_s: f64) {
        self.clock.seek(t_s, wall_s);
        let target = self.clock.position(wall_s);
        let fed = self.feed.fed_until_s();
        engine.mute_before(target);
        if target < fed {
            self.feed.restart();
            self.ended = false;
            engine.restart_stream();
            self.seed(engine);
        }
        self.feed_until(engine, target);
    }

    /// What the recording carried in: the host filters' and the heading correction's states.
    fn seed(&self, engine: &mut Engine) {
        for s in &self.seeds {
            engine.pipeline_mut().apply_fusion_seed(s);
        }
        if let Some(h) = &self.heading_seed {
            engine.pipeline_mut().apply_heading_seed(h);
        }
    }

    /// Move the playhead by `dt_s`.
    pub fn seek_by(&mut self, engine: &mut Engine, dt_s: f64, wall_s: f64) {
        let t = self.clock.position(wall_s) + dt_s;
        self.seek(engine, t, wall_s);
    }

    /// The next marker more than half a second ahead of the playhead, or the previous one: the
    /// start of the marker being played, or within [`MARKER_BACK_GRACE_S`] after it the one
    /// before it (a player's "previous track"), so `b` pressed again while playing does not
    /// land on the same marker.
    pub fn marker_from(&self, wall_s: f64, next: bool) -> Option<f64> {
        let pos = self.clock.position(wall_s);
        if next {
            self.markers.iter().copied().find(|t| *t > pos + 0.5)
        } else {
            // The marker being played (the playhead is at it or past it), unless it began
            // within the grace: then the one before it.
            let mut passed = self
                .markers
                .iter()
                .rev()
                .copied()
                .filter(|t| *t <= pos + 1e-6);
            let current = passed.next()?;
            if pos - current < MARKER_BACK_GRACE_S {
                passed.next()
            } else {
                Some(current)
            }
        }
    }

    /// The playhead in words, `replay DIR 12.3/75.4 s ×1, paused` (the TUI's header draws
    /// the same facts from [`ReplayClock`] as a field of their own).
    pub fn status(&self, wall_s: f64) -> String {
        let paused = if self.clock.is_paused() {
            ", paused"
        } else {
            ""
        };
        let end = if self.clock.at_end(wall_s) {
            ", end"
        } else {
            ""
        };
        format!(
            "{} {:.1}/{:.1} s ×{}{paused}{end}",
            self.label,
            self.clock.position(wall_s),
            self.clock.span().1,
            self.clock.speed()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_playhead_follows_wall_time_and_never_runs_past_the_end() {
        let mut c = ReplayClock::new((10.0, 20.0), 100.0);
        assert_eq!(c.position(100.0), 10.0);
        assert_eq!(c.position(104.0), 14.0);
        c.set_speed(2.0, 104.0);
        assert_eq!(c.position(105.0), 16.0);
        assert_eq!(c.position(1000.0), 20.0, "clamped at the end");
        assert!(c.at_end(1000.0));
        c.seek(12.0, 1000.0);
        assert_eq!(c.position(1000.0), 12.0, "a seek after the end plays again");
        c.set_paused(true, 1000.5);
        assert_eq!(c.position(2000.0), 13.0);
        c.set_speed(1e9, 2000.0);
        assert_eq!(c.speed(), SPEED_RANGE.1);
        c.set_speed(0.0, 2000.0);
        assert_eq!(c.speed(), SPEED_RANGE.0);
        c.seek(f64::NAN, 2000.0);
        assert_eq!(c.position(2000.0), 13.0);
    }
}
