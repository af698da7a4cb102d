//! The offline (non-causal) elbow heading correction of a whole run: what `export` and
//! `process` apply by default, where the live monitor could only use the past.
//!
//! Owns re-deriving each calibrated frame's forearm from the forward–backward smoothed heading
//! offset ([`crate::heading::ElbowHeadingTrack`], mode `Smoothed`). With `--causal` the frames
//! are left as the engine made them — exactly what the live monitor showed. Must not touch I/O.

use super::OutputFrame;
use crate::calibration::Calibration;
use crate::calibration::Timeline;
use crate::heading::{ElbowHeadingTrack, ElbowInput, OfflineMode, Settings, segment_rate};
use crate::kinematics::ArmState;
use crate::kinematics::{BodyModel, forward, joint_angles, wrap_pi};

/// How a new calibration relates to the previous one for the elbow filter.
fn continue_track(track: &mut ElbowHeadingTrack, prev: Option<&Calibration>, next: &Calibration) {
    match prev {
        Some(p) if p.mounting == next.mounting => {
            let d = |i: usize| next.heading_rad[i] - p.heading_rad[i];
            track.rebase(wrap_pi(d(2) - d(1)));
        }
        Some(_) => track.reset(),
        None => {}
    }
}

/// Replace every calibrated frame's arm by the smoothed elbow heading correction's.
pub fn smooth_elbow(frames: &mut [OutputFrame], timeline: &Timeline, model: &BodyModel) {
    let mut track = ElbowHeadingTrack::new(Settings::DEFAULT);
    let mut used: Vec<(usize, Calibration)> = Vec::new();
    let mut prev: Option<Calibration> = None;
    for (i, f) in frames.iter().enumerate() {
        let (Some(cal), Some(_)) = (timeline.at(f.t_s), f.output) else {
            continue;
        };
        if prev.as_ref() != Some(cal) {
            continue_track(&mut track, prev.as_ref(), cal);
            prev = Some(cal.clone());
        }
        let g = cal.apply(&f.raw);
        let rates = match f.gyro_radps {
            [_, Some(ua), Some(fa)] => Some([
                segment_rate(cal.mounting[1], ua),
                segment_rate(cal.mounting[2], fa),
            ]),
            _ => None,
        };
        let input = ElbowInput {
            upper_arm: g.upper_arm,
            forearm: g.forearm,
            rates_segment_radps: rates,
        };
        track.push(f.t_s, input);
        used.push((i, cal.clone()));
    }
    let corrections = track.corrections(OfflineMode::Smoothed);
    for ((i, cal), c) in used.into_iter().zip(corrections) {
        let f = &mut frames[i];
        let mut g = cal.apply(&f.raw);
        g.forearm = c.rotation() * g.forearm;
        f.output = Some(ArmState {
            segments: g,
            positions: forward(model, &g),
            angles: joint_angles(model, &g),
        });
    }
}
