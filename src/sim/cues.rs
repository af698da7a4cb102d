//! How the simulated subject follows the host's cues: what pose each cue asks of each arm, the
//! log of cued intervals, and the blend into a cued pose and back to the script.
//!
//! Owns the cue timeline and the pose a cue asks for, as pure functions of time; the script
//! itself is the caller's (a closure). Must not touch sensors, the wire or the body geometry.

use glam::DQuat;

use super::motion::{self, ArmAngles};
use crate::calibration::Cue;

/// Seconds the simulated subject takes to move into a cued pose (or back to the script).
pub const CUE_BLEND_S: f64 = 1.0;

/// Frequency of the assignment cues' movements, Hz (a comfortable swing).
const CUE_SWING_HZ: f64 = 0.8;

/// Where an arm rests while a cue moves another segment: nearly hanging, elbow a little bent.
const REST: ArmAngles = ArmAngles::new(0.0, 10.0, 0.0, 10.0, 0.0);

/// Which arm a pose is asked of: the only arm of a one-arm subject, or one of two.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArmRole {
    /// The one arm (right or left: the assignment cues of the right arm move it, the left
    /// arm's cues are not for it).
    Only,
    /// The right arm of two: moves on the unsided assignment cues, rests on the left's.
    Right,
    /// The left arm of two: moves on the left's assignment cues, rests on the right's.
    Left,
}

/// The swing of the upper-arm cue: the arm swung at the shoulder, elbow fixed.
fn upper_arm_swing(swing: f64) -> ArmAngles {
    ArmAngles::new(30.0, 50.0 + 30.0 * swing, 0.0, 20.0, 0.0)
}

/// The bend of the forearm cue: the elbow bent and straightened, upper arm fixed.
fn forearm_bend(swing: f64) -> ArmAngles {
    ArmAngles::new(30.0, 20.0, 0.0, 60.0 + 45.0 * swing, 0.0)
}

/// The pose (torso, arm) a cue asks of the arm in `role` `s_s` seconds after it was given;
/// `None` = stay as you are. The assignment cues move one segment and keep the others still:
/// the upper-arm cue swings the arm at the shoulder (elbow fixed), the forearm cue bends the
/// elbow (upper arm fixed), the torso cue leans the trunk (the arms ride along); with two arms,
/// the arm a cue is not for rests.
pub fn cue_pose(cue: Cue, role: ArmRole, s_s: f64) -> Option<(DQuat, ArmAngles)> {
    let swing = (std::f64::consts::TAU * CUE_SWING_HZ * s_s).sin();
    let upright = DQuat::IDENTITY;
    let arm = match (cue, role) {
        (Cue::TPose, _) => ArmAngles::T_POSE,
        (Cue::NPose, _) => ArmAngles::N_POSE,
        (Cue::Rotate, _) => return None,
        (Cue::MoveLeftUpperArm | Cue::MoveLeftForearm, ArmRole::Only) => return None,
        (Cue::MoveUpperArm, ArmRole::Only | ArmRole::Right)
        | (Cue::MoveLeftUpperArm, ArmRole::Left) => upper_arm_swing(swing),
        (Cue::MoveForearm, ArmRole::Only | ArmRole::Right)
        | (Cue::MoveLeftForearm, ArmRole::Left) => forearm_bend(swing),
        (Cue::MoveUpperArm | Cue::MoveForearm, ArmRole::Left)
        | (Cue::MoveLeftUpperArm | Cue::MoveLeftForearm, ArmRole::Right) => REST,
        (Cue::LeanTorso, _) => {
            return Some((DQuat::from_rotation_z(-15f64.to_radians() * swing), REST));
        }
    };
    Some((upright, arm))
}

/// A slow tumble that points every sensor axis in every direction within about half a minute
/// (incommensurate rates about z, x, z), s → rotation.
pub fn tumble(t_s: f64) -> DQuat {
    DQuat::from_rotation_z(0.9 * t_s)
        * DQuat::from_rotation_x(0.55 * t_s)
        * DQuat::from_rotation_z(1.3 * t_s)
}

/// One interval during which the subject followed a cue instead of its script.
#[derive(Clone, Copy, Debug, PartialEq)]
struct CueSpan {
    start_s: f64,
    end_s: f64,
    cue: Cue,
}

/// Every cue given so far, in order.
#[derive(Clone, Debug, Default)]
pub struct CueLog {
    spans: Vec<CueSpan>,
}

impl CueLog {
    /// From `now_s` on, follow `cue` (or, with `None`, go back to the script where it was left).
    pub fn cue(&mut self, now_s: f64, cue: Option<Cue>) {
        if let Some(last) = self.spans.last_mut().filter(|c| c.end_s > now_s) {
            if Some(last.cue) == cue {
                return;
            }
            last.end_s = now_s.max(last.start_s);
        }
        if let Some(cue) = cue {
            self.spans.push(CueSpan {
                start_s: now_s,
                end_s: f64::INFINITY,
                cue,
            });
        }
    }

    /// Script time at `t_s`: wall time minus the time spent following cues.
    pub fn script_time(&self, t_s: f64) -> f64 {
        let cued: f64 = self
            .spans
            .iter()
            .filter(|c| c.start_s < t_s)
            .map(|c| c.end_s.min(t_s) - c.start_s)
            .sum();
        t_s - cued
    }

    /// How long the rotate cue in force at `t_s` has been, s; `None` when none is.
    pub fn rotating_for(&self, t_s: f64) -> Option<f64> {
        self.spans
            .iter()
            .find(|c| c.cue == Cue::Rotate && c.start_s <= t_s && t_s < c.end_s)
            .map(|c| t_s - c.start_s)
    }

    /// The pose of the arm in `role` at `t_s`, following every cue; `script` gives the scripted
    /// (torso, arm) at a script time.
    pub fn pose_at(
        &self,
        t_s: f64,
        role: ArmRole,
        script: &dyn Fn(f64) -> (DQuat, ArmAngles),
    ) -> (DQuat, ArmAngles) {
        self.pose_before(t_s, self.spans.len(), role, script)
    }

    /// The pose at `t_s` ignoring cues from `depth` on (for blending out of a span).
    fn pose_before(
        &self,
        t_s: f64,
        depth: usize,
        role: ArmRole,
        script: &dyn Fn(f64) -> (DQuat, ArmAngles),
    ) -> (DQuat, ArmAngles) {
        let spans = &self.spans[..depth];
        let Some(span) = spans.iter().rev().find(|c| c.start_s <= t_s) else {
            return script(self.script_time(t_s));
        };
        let index = spans.iter().rposition(|c| c == span).unwrap_or(0);
        let start = || self.pose_before(span.start_s, index, role, script);
        let target = |t: f64| cue_pose(span.cue, role, t - span.start_s).unwrap_or_else(start);
        let blend = |from: (DQuat, ArmAngles), to: (DQuat, ArmAngles), s: f64| {
            let e = motion::ease(s);
            (from.0.slerp(to.0, e), ArmAngles::lerp(&from.1, &to.1, e))
        };
        let held = |t: f64| blend(start(), target(t), (t - span.start_s) / CUE_BLEND_S);
        if t_s < span.end_s {
            held(t_s)
        } else {
            let scripted = script(self.script_time(t_s));
            blend(held(span.end_s), scripted, (t_s - span.end_s) / CUE_BLEND_S)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn with_two_arms_the_arm_a_cue_is_not_for_rests() {
        for (cue, moving, resting) in [
            (Cue::MoveUpperArm, ArmRole::Right, ArmRole::Left),
            (Cue::MoveForearm, ArmRole::Right, ArmRole::Left),
            (Cue::MoveLeftUpperArm, ArmRole::Left, ArmRole::Right),
            (Cue::MoveLeftForearm, ArmRole::Left, ArmRole::Right),
        ] {
            let at = |role, s| cue_pose(cue, role, s).expect("a pose").1;
            assert_ne!(at(moving, 0.1), at(moving, 0.4), "{cue:?} moves {moving:?}");
            assert_eq!(at(resting, 0.1), REST, "{cue:?} rests {resting:?}");
            assert_eq!(at(resting, 0.4), REST);
        }
        // One arm: the left arm's cues are not for it; the calibration poses are for every arm.
        assert_eq!(cue_pose(Cue::MoveLeftForearm, ArmRole::Only, 0.3), None);
        for role in [ArmRole::Only, ArmRole::Right, ArmRole::Left] {
            let t = cue_pose(Cue::TPose, role, 2.0).expect("t");
            assert_eq!(t.1, ArmAngles::T_POSE);
            assert_eq!(cue_pose(Cue::LeanTorso, role, 0.2).expect("lean").1, REST);
        }
    }
}
