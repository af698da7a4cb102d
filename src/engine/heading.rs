//! The offline (non-causal) heading corrections of a whole run: what `export` and `process`
//! apply by default, where the live monitor could only use the past.
//!
//! Owns re-deriving each calibrated frame's upper arm and forearm from the forward–backward
//! smoothed heading offsets of each arm: the shoulder's ([`crate::heading::ShoulderHeadingTrack`])
//! and the elbow's ([`crate::heading::ElbowHeadingTrack`], told the humerus's axial rotation read
//! with the smoothed shoulder correction when that is on), mode `Smoothed`, one track per arm
//! and joint. With `--causal` the frames are left as the engine made them — exactly what the
//! live monitor showed. Must not touch I/O.

use super::OutputFrame;
use crate::calibration::{ArmCalibration, CalibrationMethod, Timeline};
use crate::heading::{
    Correction, ElbowHeadingTrack, ElbowInput, HeadingCorrection, OfflineMode, Settings,
    ShoulderHeadingTrack, ShoulderInput, ShoulderSettings, apply_heading_corrections, segment_rate,
};
use crate::kinematics::{ArmState, Body, BodyModel, Segment, forward, joint_angles, wrap_pi};

/// The headings' change from `prev` to `next` when only the headings changed (same
/// mountings), rad per segment; `None` for a new solve.
fn heading_change(prev: &ArmCalibration, next: &ArmCalibration) -> Option<[f64; 3]> {
    (prev.mounting == next.mounting)
        .then(|| std::array::from_fn(|i| next.heading_rad[i] - prev.heading_rad[i]))
}

/// How a new calibration relates to the previous one for the elbow filter.
fn continue_elbow(
    track: &mut ElbowHeadingTrack,
    prev: Option<&ArmCalibration>,
    next: &ArmCalibration,
) {
    let Some(p) = prev else { return };
    match heading_change(p, next) {
        Some(d) => track.rebase(wrap_pi(
            d[Segment::Forearm.index()] - d[Segment::UpperArm.index()],
        )),
        None => track.reset(),
    }
}

/// How a new calibration relates to the previous one for the shoulder filter: a heading
/// reset (`h`) is its measurement, other heading changes a rebase.
fn continue_shoulder(
    track: &mut ShoulderHeadingTrack,
    prev: Option<&ArmCalibration>,
    next: &ArmCalibration,
) {
    let Some(p) = prev else { return };
    match heading_change(p, next) {
        Some(d) => {
            let delta = wrap_pi(d[Segment::UpperArm.index()] - d[Segment::Torso.index()]);
            if next.quality.method == CalibrationMethod::HeadingReset {
                track.heading_reset(delta);
            } else {
                track.rebase(delta);
            }
        }
        None => track.reset(),
    }
}

/// Replace every calibrated frame's arms by the smoothed heading corrections' of `mode`.
pub fn smooth_headings(
    frames: &mut [OutputFrame],
    timeline: &Timeline,
    body: &Body,
    mode: HeadingCorrection,
) {
    for (k, model) in body.arms.iter().enumerate() {
        smooth_arm(frames, timeline, k, model, mode);
    }
}

/// The `k`-th arm's calibrated frames: (frame index, calibration in force).
fn calibrated_frames(
    frames: &[OutputFrame],
    timeline: &Timeline,
    k: usize,
    model: &BodyModel,
) -> Vec<(usize, ArmCalibration)> {
    let mut used: Vec<(usize, ArmCalibration)> = Vec::new();
    for (i, frame) in frames.iter().enumerate() {
        let Some(_) = frame.arms.get(k).filter(|a| a.output.is_some()) else {
            continue;
        };
        let Some(cal) = timeline.at(frame.t_s).and_then(|c| c.arm(model.side)) else {
            continue;
        };
        used.push((i, cal.clone()));
    }
    used
}

/// The shoulder and elbow filter inputs of the `k`-th arm of `frame` under `cal`.
fn inputs(frame: &OutputFrame, k: usize, cal: &ArmCalibration) -> (ShoulderInput, ElbowInput) {
    let f = &frame.arms[k];
    let g = cal.apply(&f.raw);
    let m = cal.mounting;
    let pair = |v: [Option<[f64; 3]>; 3], i: [usize; 2]| {
        Some([
            segment_rate(m[i[0]], v[i[0]]?),
            segment_rate(m[i[1]], v[i[1]]?),
        ])
    };
    let shoulder = ShoulderInput {
        torso: g.torso,
        upper_arm: g.upper_arm,
        rates_segment_radps: pair(f.gyro_radps, [0, 1]),
        accel_segment_mps2: pair(f.accel_mps2, [0, 1]),
    };
    let elbow = ElbowInput {
        upper_arm: g.upper_arm,
        forearm: g.forearm,
        rates_segment_radps: pair(f.gyro_radps, [1, 2]),
    };
    (shoulder, elbow)
}

/// The smoothed shoulder corrections of the `k`-th arm's calibrated frames `used`.
fn smoothed_shoulder(
    frames: &[OutputFrame],
    used: &[(usize, ArmCalibration)],
    k: usize,
    model: &BodyModel,
) -> Vec<Correction> {
    let mut track = ShoulderHeadingTrack::new(ShoulderSettings::DEFAULT, *model);
    let mut prev: Option<&ArmCalibration> = None;
    for (i, cal) in used {
        if prev != Some(cal) {
            continue_shoulder(&mut track, prev, cal);
            prev = Some(cal);
        }
        track.push(frames[*i].t_s, inputs(&frames[*i], k, cal).0);
    }
    track.corrections(OfflineMode::Smoothed)
}

/// [`smooth_headings`] of the `k`-th arm of every frame.
fn smooth_arm(
    frames: &mut [OutputFrame],
    timeline: &Timeline,
    k: usize,
    model: &BodyModel,
    mode: HeadingCorrection,
) {
    let used = calibrated_frames(frames, timeline, k, model);
    let shoulder = match mode.shoulder() {
        true => smoothed_shoulder(frames, &used, k, model),
        false => vec![Correction::NONE; used.len()],
    };
    let mut elbow = ElbowHeadingTrack::new(Settings::DEFAULT);
    let mut prev: Option<&ArmCalibration> = None;
    for ((i, cal), s) in used.iter().zip(&shoulder) {
        if prev != Some(cal) {
            continue_elbow(&mut elbow, prev, cal);
            prev = Some(cal);
        }
        let (_, input) = inputs(&frames[*i], k, cal);
        // Told the humerus's axial rotation read with the smoothed shoulder correction.
        let rotation = mode.shoulder().then(|| {
            let g = apply_heading_corrections(
                &cal.apply(&frames[*i].arms[k].raw),
                s,
                &Correction::NONE,
            );
            joint_angles(model, &g).shoulder_rotation_deg.to_radians()
        });
        elbow.push_with_humeral_rotation(frames[*i].t_s, input, rotation);
    }
    let elbow = match mode.elbow() {
        true => elbow.corrections(OfflineMode::Smoothed),
        false => vec![Correction::NONE; used.len()],
    };
    for (((i, cal), s), e) in used.into_iter().zip(shoulder).zip(elbow) {
        let f = &mut frames[i].arms[k];
        let mut g = cal.apply(&f.raw);
        let turned = apply_heading_corrections(&g, &s, &e);
        if mode.shoulder() {
            g.upper_arm = turned.upper_arm;
        }
        g.forearm = turned.forearm;
        f.output = Some(ArmState {
            side: model.side,
            segments: g,
            positions: forward(model, &g),
            angles: joint_angles(model, &g),
        });
    }
}
