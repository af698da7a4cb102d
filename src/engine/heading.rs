//! The offline (non-causal) elbow heading correction of a whole run: what `export` and
//! `process` apply by default, where the live monitor could only use the past.
//!
//! Owns re-deriving each calibrated frame's forearms from the forward–backward smoothed heading
//! offset of each elbow ([`crate::heading::ElbowHeadingTrack`], mode `Smoothed`, one track per
//! arm). With `--causal` the frames are left as the engine made them — exactly what the live
//! monitor showed. Must not touch I/O.

use super::OutputFrame;
use crate::calibration::{ArmCalibration, Timeline};
use crate::heading::{ElbowHeadingTrack, ElbowInput, OfflineMode, Settings, segment_rate};
use crate::kinematics::{ArmState, Body, BodyModel, forward, joint_angles, wrap_pi};

/// How a new calibration relates to the previous one for the elbow filter.
fn continue_track(
    track: &mut ElbowHeadingTrack,
    prev: Option<&ArmCalibration>,
    next: &ArmCalibration,
) {
    match prev {
        Some(p) if p.mounting == next.mounting => {
            let d = |i: usize| next.heading_rad[i] - p.heading_rad[i];
            track.rebase(wrap_pi(d(2) - d(1)));
        }
        Some(_) => track.reset(),
        None => {}
    }
}

/// Replace every calibrated frame's arms by the smoothed elbow heading corrections'.
pub fn smooth_elbow(frames: &mut [OutputFrame], timeline: &Timeline, body: &Body) {
    for (k, model) in body.arms.iter().enumerate() {
        smooth_arm(frames, timeline, k, model);
    }
}

/// [`smooth_elbow`] of the `k`-th arm of every frame.
fn smooth_arm(frames: &mut [OutputFrame], timeline: &Timeline, k: usize, model: &BodyModel) {
    let mut track = ElbowHeadingTrack::new(Settings::DEFAULT);
    let mut used: Vec<(usize, ArmCalibration)> = Vec::new();
    let mut prev: Option<ArmCalibration> = None;
    for (i, frame) in frames.iter().enumerate() {
        let Some(f) = frame.arms.get(k).filter(|a| a.output.is_some()) else {
            continue;
        };
        let Some(cal) = timeline.at(frame.t_s).and_then(|c| c.arm(model.side)) else {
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
        track.push(frame.t_s, input);
        used.push((i, cal.clone()));
    }
    let corrections = track.corrections(OfflineMode::Smoothed);
    for ((i, cal), c) in used.into_iter().zip(corrections) {
        let f = &mut frames[i].arms[k];
        let mut g = cal.apply(&f.raw);
        g.forearm = c.rotation() * g.forearm;
        f.output = Some(ArmState {
            side: model.side,
            segments: g,
            positions: forward(model, &g),
            angles: joint_angles(model, &g),
        });
    }
}
