//! The shoulder heading filter over a whole recording: the causal output the live monitor would
//! have shown, or a forward–backward (Rauch–Tung–Striebel) smoothed one.
//!
//! Smoothing: the live filter runs forward and keeps every step; a backward pass gives each step
//! the estimate that uses the whole recording, so the heading between two informative moments
//! (the shoulder still while the trunk leans) is interpolated instead of extrapolated.
//! Calibration changes split the recording: a reset starts an independent segment, a rebase is a
//! known shift inside one, and a heading reset (a measurement the steps do not record) is a
//! barrier the backward pass does not cross.
//!
//! Owns the event list and the smoother; the filter is [`ShoulderHeading`], unchanged. Must
//! not touch I/O or the pipeline.

use super::linalg::{self, Matrix, Vector};
use super::process;
use super::shoulder_filter::{OFFSET, RATE, STATE_LEN, ShoulderHeading, Step};
use super::shoulder_settings::{ShoulderInput, ShoulderSettings};
use super::{Correction, OfflineMode};
use crate::kinematics::BodyModel;

/// What happened, in order.
#[derive(Debug, Clone, Copy)]
enum Event {
    Sample(f64, ShoulderInput),
    Reset,
    Rebase(f64),
    HeadingReset(f64),
}

/// A recording's worth of shoulder filter input; see the module docs.
#[derive(Debug, Clone)]
pub struct ShoulderHeadingTrack {
    settings: ShoulderSettings,
    model: BodyModel,
    events: Vec<Event>,
}

/// Where one sample's output comes from: the step in force and the shift since it.
#[derive(Debug, Clone, Copy)]
struct SampleRef {
    t_s: f64,
    step: Option<usize>,
    shift_rad: f64,
}

/// One forward pass over a segment (between resets).
struct Pass {
    steps: Vec<Step>,
    /// Index of the first step after each heading reset (the backward pass stops there).
    barriers: Vec<usize>,
    samples: Vec<SampleRef>,
    prior_sigma_rad: f64,
}

impl ShoulderHeadingTrack {
    /// An empty track for `settings` and the arm of `model`.
    pub fn new(settings: ShoulderSettings, model: BodyModel) -> Self {
        ShoulderHeadingTrack {
            settings,
            model,
            events: Vec::new(),
        }
    }

    /// Add one sample (same contract as [`ShoulderHeading::update`]).
    pub fn push(&mut self, t_s: f64, input: ShoulderInput) {
        self.events.push(Event::Sample(t_s, input));
    }

    /// A new calibration from here on (see [`ShoulderHeading::reset`]).
    pub fn reset(&mut self) {
        self.events.push(Event::Reset);
    }

    /// Only the headings changed from here on (see [`ShoulderHeading::rebase`]).
    pub fn rebase(&mut self, delta_rad: f64) {
        self.events.push(Event::Rebase(delta_rad));
    }

    /// A heading reset from here on (see [`ShoulderHeading::heading_reset`]).
    pub fn heading_reset(&mut self, delta_rad: f64) {
        self.events.push(Event::HeadingReset(delta_rad));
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
                .flat_map(|segment| {
                    let pass = self.forward(segment);
                    let states = smooth(&pass);
                    corrections(&pass, &states)
                })
                .collect(),
        }
    }

    /// The live filter, sample by sample.
    fn causal(&self) -> Vec<Correction> {
        let mut live = ShoulderHeading::new(self.settings, self.model);
        let mut out = Vec::with_capacity(self.events.len());
        for e in &self.events {
            match *e {
                Event::Sample(t, input) => {
                    live.update(t, &input);
                    out.push(live.correction());
                }
                Event::Reset => live.reset(),
                Event::Rebase(d) => live.rebase(d),
                Event::HeadingReset(d) => live.heading_reset(d),
            }
        }
        out
    }

    /// Run the live filter over `segment`, recording every step.
    fn forward(&self, segment: &[Event]) -> Pass {
        let mut f = ShoulderHeading::new(self.settings, self.model);
        f.record();
        let prior_sigma_rad = f.correction().sigma_rad;
        let (mut samples, mut barriers) = (Vec::new(), Vec::new());
        let (mut shift, mut steps_seen) = (0.0, 0);
        for e in segment {
            match *e {
                Event::Sample(t, input) => {
                    f.update(t, &input);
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
                Event::HeadingReset(d) => {
                    // The samples until the next step read the live filter's jump as a shift.
                    let before = f.correction().offset_rad;
                    f.heading_reset(d);
                    shift += f.correction().offset_rad - before;
                    barriers.push(f.steps().len());
                }
                Event::Reset => {}
            }
        }
        Pass {
            steps: f.steps().to_vec(),
            barriers,
            samples,
            prior_sigma_rad,
        }
    }
}

/// Rauch–Tung–Striebel backward pass within each block between barriers: smoothed (state,
/// covariance) per step.
fn smooth(pass: &Pass) -> Vec<(Vector<STATE_LEN>, Matrix<STATE_LEN>)> {
    let steps = &pass.steps;
    let mut out: Vec<_> = steps.iter().map(|s| (s.x_post, s.p_post)).collect();
    for k in (0..steps.len().saturating_sub(1)).rev() {
        if pass.barriers.contains(&(k + 1)) {
            continue;
        }
        let (now, next) = (&steps[k], &steps[k + 1]);
        let mut f: Matrix<STATE_LEN> = linalg::identity();
        f[OFFSET][RATE] = next.dt_s;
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

/// Per-sample corrections of a pass from per-step `states`.
fn corrections(pass: &Pass, states: &[(Vector<STATE_LEN>, Matrix<STATE_LEN>)]) -> Vec<Correction> {
    pass.samples
        .iter()
        .map(|s| match s.step {
            None => Correction {
                offset_rad: s.shift_rad,
                sigma_rad: pass.prior_sigma_rad,
            },
            Some(k) => {
                let (x, p) = &states[k];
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
    use super::super::shoulder_synthetic::{Scenario, input, offset};
    use super::*;

    /// Sway for 10 s, move the arm (nothing to see) for 20 s, sway again: three times.
    fn scenario(t: f64) -> Scenario {
        Scenario {
            arm_moves: t.rem_euclid(30.0) >= 10.0,
            trunk_sways: t.rem_euclid(30.0) < 10.0,
            trunk_shifts: false,
        }
    }

    fn track() -> (ShoulderHeadingTrack, Vec<f64>) {
        let exact = ShoulderSettings {
            orientation_noise_deg: 0.01,
            rigid_skin_deg: 0.01,
            ..ShoulderSettings::DEFAULT
        };
        let mut track = ShoulderHeadingTrack::new(exact, BodyModel::default());
        let times: Vec<f64> = (0..9000).map(|k| k as f64 / 100.0).collect();
        for t in &times {
            track.push(*t, input(*t, scenario(*t), false));
        }
        (track, times)
    }

    fn rms_error_deg(c: &[Correction], times: &[f64], from_s: f64, to_s: f64) -> f64 {
        let e: Vec<f64> = c
            .iter()
            .zip(times)
            .filter(|(_, t)| (from_s..to_s).contains(*t))
            .map(|(c, t)| (c.offset_rad - offset(*t)).to_degrees().powi(2))
            .collect();
        (e.iter().sum::<f64>() / e.len() as f64).sqrt()
    }

    #[test]
    fn causal_mode_is_exactly_the_live_filter() {
        let (track, times) = track();
        let mut live = ShoulderHeading::new(track.settings, BodyModel::default());
        let causal = track.corrections(OfflineMode::Causal);
        assert_eq!(causal.len(), times.len());
        for (c, t) in causal.iter().zip(&times) {
            live.update(*t, &input(*t, scenario(*t), false));
            assert_eq!(*c, live.correction());
        }
    }

    #[test]
    fn smoothing_bridges_the_blind_stretches() {
        let (track, times) = track();
        // Scored over the second blind stretch, which has data on both sides (the last one has
        // none after it: there the smoother can only extrapolate, as the live filter does).
        let [causal, smoothed] = [OfflineMode::Causal, OfflineMode::Smoothed]
            .map(|m| rms_error_deg(&track.corrections(m), &times, 40.0, 60.0));
        assert!(
            smoothed < 0.7 * causal,
            "smoothed {smoothed:.3}° vs causal {causal:.3}°"
        );
        assert!(
            smoothed < 0.1,
            "smoothed {smoothed:.3}° (causal {causal:.3}°)"
        );
    }

    #[test]
    fn resets_split_and_rebases_shift_the_recording() {
        let mut track = ShoulderHeadingTrack::new(ShoulderSettings::DEFAULT, BodyModel::default());
        let sway = scenario(0.0);
        for k in 0..3000 {
            let t = k as f64 / 100.0;
            track.push(t, input(t, sway, false));
        }
        track.rebase(0.2);
        track.push(30.0, input(30.0, sway, false));
        track.heading_reset(0.0);
        track.push(30.01, input(30.01, sway, false));
        track.reset();
        track.push(30.02, input(30.02, sway, false));
        assert_eq!(track.len(), 3003);
        for mode in [OfflineMode::Causal, OfflineMode::Smoothed] {
            let c = track.corrections(mode);
            assert_eq!(c.len(), 3003);
            let jump = c[3000].offset_rad - c[2999].offset_rad;
            assert!((jump - 0.2).abs() < 0.01, "{mode:?}: rebase moved {jump}");
            // The reset says δ = 0 ± 3°; the confident estimate moves toward it, a little.
            let (pre, post) = (c[3000].offset_rad, c[3001].offset_rad);
            assert!(post < pre && post > 0.0, "{mode:?}: {pre} → {post}");
            let restart = c[3002];
            assert!(restart.offset_rad.abs() < 1e-9, "{mode:?}: {restart:?}");
            assert!(
                restart.sigma_rad > 2f64.to_radians(),
                "{mode:?}: {restart:?}"
            );
        }
    }
}
