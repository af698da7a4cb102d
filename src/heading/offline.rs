//! The elbow heading filter over a whole recording: the causal output the live monitor would
//! have shown, or a forward–backward (Rauch–Tung–Striebel) smoothed one.
//!
//! Smoothing: the live filter runs forward and keeps every step; a backward pass then gives
//! each step the estimate that uses the whole recording. Since the joint axes are (nearly)
//! constant, the smoothed axes at the start already know all the motion; a second forward pass
//! starts from them and is smoothed again, so the first minute is as good as the rest.
//! Calibration changes split the recording: a reset starts an independent segment, a rebase is
//! a known shift inside one.
//!
//! Owns the event list and the smoother; the filter is [`ElbowHeading`], unchanged.

use super::constraint::{LAG, OFFSET, RATE, SKIN, STATE_LEN};
use super::elbow::{ElbowHeading, Step};
use super::linalg::{self, Matrix, Vector};
use super::process;
use super::{Correction, ElbowInput, Settings};

/// Which output [`ElbowHeadingTrack::corrections`] gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OfflineMode {
    /// Exactly what the live filter output after each sample (`--causal`).
    Causal,
    /// Forward–backward smoothed: every sample's estimate uses the whole recording.
    Smoothed,
}

/// What happened, in order.
#[derive(Debug, Clone, Copy)]
enum Event {
    Sample(f64, ElbowInput, Option<f64>),
    Reset,
    Rebase(f64),
}

/// A recording's worth of elbow filter input; see the module docs.
#[derive(Debug, Clone)]
pub struct ElbowHeadingTrack {
    settings: Settings,
    events: Vec<Event>,
}

/// Where one sample's output comes from: the step in force and the shift since it.
#[derive(Debug, Clone, Copy)]
struct SampleRef {
    t_s: f64,
    step: Option<usize>,
    shift_rad: f64,
}

/// One forward pass over a segment.
struct Pass {
    steps: Vec<Step>,
    samples: Vec<SampleRef>,
    prior_sigma_rad: f64,
}

impl ElbowHeadingTrack {
    /// An empty track for `settings`.
    pub fn new(settings: Settings) -> Self {
        ElbowHeadingTrack {
            settings,
            events: Vec::new(),
        }
    }

    /// Add one sample (same contract as [`ElbowHeading::update`]).
    pub fn push(&mut self, t_s: f64, input: ElbowInput) {
        self.events.push(Event::Sample(t_s, input, None));
    }

    /// Add one sample with the humerus's axial rotation (same contract as
    /// [`ElbowHeading::update_with_humeral_rotation`]).
    pub fn push_with_humeral_rotation(
        &mut self,
        t_s: f64,
        input: ElbowInput,
        humeral_rotation_rad: Option<f64>,
    ) {
        self.events
            .push(Event::Sample(t_s, input, humeral_rotation_rad));
    }

    /// A new calibration from here on (see [`ElbowHeading::reset`]).
    pub fn reset(&mut self) {
        self.events.push(Event::Reset);
    }

    /// Only the headings changed from here on (see [`ElbowHeading::rebase`]).
    pub fn rebase(&mut self, delta_rad: f64) {
        self.events.push(Event::Rebase(delta_rad));
    }

    /// Number of samples pushed.
    pub fn len(&self) -> usize {
        self.events
            .iter()
            .filter(|e| matches!(e, Event::Sample(..)))
            .count()
    }

    /// True when no sample was pushed.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// One correction per pushed sample, in push order.
    pub fn corrections(&self, mode: OfflineMode) -> Vec<Correction> {
        match mode {
            OfflineMode::Causal => self.causal(),
            OfflineMode::Smoothed => self
                .events
                .split(|e| matches!(e, Event::Reset))
                .flat_map(|segment| self.smoothed(segment))
                .collect(),
        }
    }

    /// The live filter, sample by sample.
    fn causal(&self) -> Vec<Correction> {
        let mut live = ElbowHeading::new(self.settings);
        let mut out = Vec::with_capacity(self.events.len());
        for e in &self.events {
            match *e {
                Event::Sample(t, input, rotation) => {
                    live.update_with_humeral_rotation(t, &input, rotation);
                    out.push(live.correction());
                }
                Event::Reset => live.reset(),
                Event::Rebase(d) => live.rebase(d),
            }
        }
        out
    }

    /// Two smoothed passes over one calibration segment.
    fn smoothed(&self, segment: &[Event]) -> Vec<Correction> {
        let first = forward(self.settings, segment, None);
        let Some(start) = smooth(&first.steps).first().copied() else {
            return corrections(&first, &[]);
        };
        let second = forward(self.settings, segment, Some(&start));
        let states = smooth(&second.steps);
        corrections(&second, &states)
    }
}

/// Run the live filter over `segment`, recording every step; `seed` starts the axes there.
fn forward(
    settings: Settings,
    segment: &[Event],
    seed: Option<&(Vector<STATE_LEN>, Matrix<STATE_LEN>)>,
) -> Pass {
    let mut f = ElbowHeading::new(settings);
    f.record();
    if let Some((x, p)) = seed {
        f.seed_axes(x, p);
    }
    let prior_sigma_rad = f.correction().sigma_rad;
    let (mut samples, mut shift, mut steps_seen) = (Vec::new(), 0.0, 0);
    for e in segment {
        match *e {
            Event::Sample(t, input, rotation) => {
                f.update_with_humeral_rotation(t, &input, rotation);
                let n = f.steps().len();
                if n != steps_seen {
                    steps_seen = n;
                    shift = 0.0;
                }
                samples.push(SampleRef {
                    t_s: t,
                    step: n.checked_sub(1),
                    shift_rad: shift,
                });
            }
            Event::Rebase(d) => {
                f.rebase(d);
                shift += d;
            }
            Event::Reset => {}
        }
    }
    Pass {
        steps: f.steps().to_vec(),
        samples,
        prior_sigma_rad,
    }
}

/// Rauch–Tung–Striebel backward pass: smoothed (state, covariance) per step.
fn smooth(steps: &[Step]) -> Vec<(Vector<STATE_LEN>, Matrix<STATE_LEN>)> {
    let Some(last) = steps.last() else {
        return Vec::new();
    };
    let mut out = vec![(last.x_post, last.p_post); steps.len()];
    for k in (0..steps.len() - 1).rev() {
        let (now, next) = (&steps[k], &steps[k + 1]);
        let mut f: Matrix<STATE_LEN> = linalg::identity();
        f[OFFSET][RATE] = next.dt_s;
        f[SKIN][SKIN] = next.skin_decay;
        f[SKIN][LAG] = next.axial_turn_rad;
        let (xs_next, ps_next) = out[k + 1];
        out[k] = process::smooth_step(
            (&now.x_post, &now.p_post),
            &f,
            (&next.x_prior, &next.p_prior),
            (&xs_next, &ps_next),
        );
    }
    out
}

/// Per-sample corrections of a pass from per-step `states` (the pass's own filtered states
/// when `states` is empty).
fn corrections(pass: &Pass, states: &[(Vector<STATE_LEN>, Matrix<STATE_LEN>)]) -> Vec<Correction> {
    pass.samples
        .iter()
        .map(|s| match s.step {
            None => Correction {
                offset_rad: s.shift_rad,
                sigma_rad: pass.prior_sigma_rad,
            },
            Some(k) => {
                let (x, p) = states
                    .get(k)
                    .map_or((&pass.steps[k].x_post, &pass.steps[k].p_post), |(x, p)| {
                        (x, p)
                    });
                Correction {
                    offset_rad: x[OFFSET] + x[RATE] * (s.t_s - pass.steps[k].t_s) + s.shift_rad,
                    sigma_rad: p[OFFSET][OFFSET].max(0.0).sqrt(),
                }
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::synthetic::{input, offset};
    use super::*;

    /// A minute of synthetic motion at 100 Hz, quaternions only.
    fn track(settings: Settings) -> (ElbowHeadingTrack, Vec<f64>) {
        let mut track = ElbowHeadingTrack::new(settings);
        let times: Vec<f64> = (0..6000).map(|k| k as f64 / 100.0).collect();
        for t in &times {
            track.push(*t, input(*t, false, true, false));
        }
        (track, times)
    }

    fn rms_error_deg(c: &[Correction], times: &[f64], from_s: f64) -> f64 {
        let e: Vec<f64> = c
            .iter()
            .zip(times)
            .filter(|(_, t)| **t >= from_s)
            .map(|(c, t)| (c.offset_rad - offset(*t)).to_degrees().powi(2))
            .collect();
        (e.iter().sum::<f64>() / e.len() as f64).sqrt()
    }

    #[test]
    fn causal_mode_is_exactly_the_live_filter() {
        let (track, times) = track(Settings::DEFAULT);
        let mut live = ElbowHeading::new(Settings::DEFAULT);
        let causal = track.corrections(OfflineMode::Causal);
        assert_eq!(causal.len(), times.len());
        for (c, t) in causal.iter().zip(&times) {
            live.update(*t, &input(*t, false, true, false));
            assert_eq!(*c, live.correction());
        }
    }

    #[test]
    fn smoothing_uses_the_whole_recording() {
        let (track, times) = track(Settings::DEFAULT);
        let causal = rms_error_deg(&track.corrections(OfflineMode::Causal), &times, 0.0);
        let smoothed = track.corrections(OfflineMode::Smoothed);
        let all = rms_error_deg(&smoothed, &times, 0.0);
        assert!(
            all < 0.5 * causal,
            "smoothed {all:.3}° vs causal {causal:.3}°"
        );
        assert!(all < 0.3, "smoothed {all:.3}°");
        // The start is as good as the rest: the axes are known from the whole minute.
        assert!(rms_error_deg(&smoothed[..1000], &times[..1000], 0.0) < 0.5);
    }

    #[test]
    fn resets_split_and_rebases_shift_the_recording() {
        let mut track = ElbowHeadingTrack::new(Settings::DEFAULT);
        for k in 0..3000 {
            let t = k as f64 / 100.0;
            track.push(t, input(t, false, true, false));
        }
        track.rebase(0.2);
        track.push(30.0, input(30.0, false, true, false));
        track.reset();
        track.push(30.01, input(30.01, false, true, false));
        assert_eq!(track.len(), 3002);
        for mode in [OfflineMode::Causal, OfflineMode::Smoothed] {
            let c = track.corrections(mode);
            assert_eq!(c.len(), 3002);
            let jump = c[3000].offset_rad - c[2999].offset_rad;
            assert!((jump - 0.2).abs() < 0.01, "{mode:?}: rebase moved {jump}");
            let (restart, before) = (c[3001], c[2999]);
            assert!(
                restart.offset_rad.abs() < 0.02,
                "{mode:?}: {restart:?} after reset"
            );
            assert!(
                restart.sigma_rad > 4f64.to_radians(),
                "{mode:?}: {restart:?}"
            );
            assert!(before.sigma_rad < 1f64.to_radians(), "{mode:?}: {before:?}");
        }
    }
}
