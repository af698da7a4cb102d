//! The simulated arms: one (right, or its mirror image for a left arm) or two, the left of two
//! following the right's script late and smaller, so the two arms never move alike.
//!
//! Owns how each arm's pose derives from the script and the cues (its role, delay, scale and
//! mirroring) and the arm's own subject (geometry, skin, scapula, seeded wobble). Must not touch
//! sensors, headings or the wire.

use glam::DQuat;

use super::body::{BodyPose, Subject};
use super::cues::{ArmRole, CueLog};
use super::motion::{self, ArmAngles, ElbowAxes};
use super::tissue::Wobble;
use crate::kinematics::{Arms, BodySegment, Segment, Side, mirror, rotation_angle};

/// With both arms, the left arm's script is the right's this much earlier, s.
pub const LEFT_DELAY_S: f64 = 1.5;
/// With both arms, the left arm's angles are the right's (delayed) times this.
pub const LEFT_SCALE: f64 = 0.8;
/// Salt mixed into the seed for the left arm of two (its mountings, wobble, heading walk), so
/// the right arm's random streams are those of a one-arm subject.
pub const LEFT_SALT: u64 = 0x1EF7_A2B0_0000_0004;
/// Half-step of the central difference that gives the bones' angular speed for the wobble, s.
const SPEED_STEP_S: f64 = 5e-3;

/// The wire ids of the left upper arm and forearm boards in the built-in five-sensor map
/// (their places in [`Arms::Both`]'s segments, as the configuration's default map).
pub fn default_left_ids() -> [u8; 2] {
    let segments = Arms::Both.segments();
    let id = |segment| {
        let wanted = BodySegment::arm(segment, Side::Left);
        segments.iter().position(|s| *s == wanted).unwrap_or(0) as u8
    };
    [id(Segment::UpperArm), id(Segment::Forearm)]
}

/// One simulated arm.
#[derive(Clone, Debug)]
pub struct SimArm {
    /// Its side.
    pub side: Side,
    /// Which cues move it.
    role: ArmRole,
    /// The right-arm construction is mirrored (a left arm).
    mirrored: bool,
    /// The torso is another arm's (mirrored going in, so it comes out as that arm's).
    shared_torso: bool,
    /// Its script is the script this much earlier, s.
    delay_s: f64,
    /// Its angles are the script's times this.
    scale: f64,
    /// Geometry, skin and scapula.
    pub subject: Subject,
}

impl SimArm {
    /// The only arm of a subject, on `side`.
    pub fn only(side: Side, subject: Subject) -> SimArm {
        SimArm {
            side,
            role: ArmRole::Only,
            mirrored: side == Side::Left,
            shared_torso: false,
            delay_s: 0.0,
            scale: 1.0,
            subject,
        }
    }

    /// The two arms of a subject: the right as the one-arm subject's, the left following the
    /// script [`LEFT_DELAY_S`] late, scaled by [`LEFT_SCALE`], with its own wobble.
    pub fn both(right: Subject, seed: u64) -> [SimArm; 2] {
        let mut left_subject = right.clone();
        left_subject.wobble = Wobble::new(seed ^ LEFT_SALT, right.tissue.wobble_hz);
        [
            SimArm {
                role: ArmRole::Right,
                ..SimArm::only(Side::Right, right)
            },
            SimArm {
                side: Side::Left,
                role: ArmRole::Left,
                mirrored: true,
                shared_torso: true,
                delay_s: LEFT_DELAY_S,
                scale: LEFT_SCALE,
                subject: left_subject,
            },
        ]
    }

    /// This arm's scripted pose at script time `tau_s`, from the script's (torso, angles).
    fn scripted(
        &self,
        script: &dyn Fn(f64) -> (DQuat, ArmAngles),
        tau_s: f64,
    ) -> (DQuat, ArmAngles) {
        if self.delay_s == 0.0 && self.scale == 1.0 {
            return script(tau_s);
        }
        let (torso, _) = script(tau_s);
        let (_, a) = script(tau_s - self.delay_s);
        let k = self.scale;
        let angles = ArmAngles::new(
            a.plane_deg * k,
            a.elevation_deg * k,
            a.rotation_deg * k,
            a.elbow_deg * k,
            a.forearm_deg * k,
        );
        (torso, angles)
    }

    /// The torso and this arm's angles at `t_s`, following the cues.
    pub fn angles_at(
        &self,
        cues: &CueLog,
        script: &dyn Fn(f64) -> (DQuat, ArmAngles),
        t_s: f64,
    ) -> (DQuat, ArmAngles) {
        let own = |tau: f64| self.scripted(script, tau);
        cues.pose_at(t_s, self.role, &own)
    }

    /// The bones [torso, upper arm, forearm] in right-arm sense (before any mirroring).
    fn bones_in_right_sense(
        &self,
        torso: DQuat,
        angles: &ArmAngles,
        elbow: &ElbowAxes,
    ) -> [DQuat; 3] {
        let torso = if self.shared_torso {
            mirror(torso)
        } else {
            torso
        };
        motion::segments_with_elbow(torso, angles, elbow)
    }

    /// This arm's true segments [torso, upper arm, forearm] (world) for the pose `(torso,
    /// angles)`.
    pub fn segments(&self, torso: DQuat, angles: &ArmAngles, elbow: &ElbowAxes) -> [DQuat; 3] {
        let bones = self.bones_in_right_sense(torso, angles, elbow);
        if self.mirrored {
            bones.map(mirror)
        } else {
            bones
        }
    }

    /// This arm's body at `t_s`: bones, skins, sensor positions (world).
    pub fn pose_at(
        &self,
        cues: &CueLog,
        script: &dyn Fn(f64) -> (DQuat, ArmAngles),
        elbow: &ElbowAxes,
        t_s: f64,
    ) -> BodyPose {
        let bones_at = |t: f64| {
            let (torso, angles) = self.angles_at(cues, script, t);
            (self.bones_in_right_sense(torso, &angles, elbow), angles)
        };
        let (bones, angles) = bones_at(t_s);
        let speed = if self.subject.tissue.wobble_deg == 0.0 {
            [0.0; 2]
        } else {
            let (a, b) = (
                bones_at(t_s - SPEED_STEP_S).0,
                bones_at(t_s + SPEED_STEP_S).0,
            );
            [1, 2].map(|i| rotation_angle(a[i], b[i]) / (2.0 * SPEED_STEP_S))
        };
        let pose = self.subject.pose(t_s, bones, &angles, speed);
        if self.mirrored { pose.mirrored() } else { pose }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::frame::FrameDecoder;
    use crate::protocol::{Decoder, Message};
    use crate::sim::{Cue, SimSettings, Simulator, motion};

    fn both() -> Simulator {
        Simulator::new(SimSettings {
            both_arms: true,
            ..SimSettings::default()
        })
    }

    #[test]
    fn the_default_left_ids_follow_the_five_sensor_map() {
        assert_eq!(default_left_ids(), [3, 4]);
    }

    #[test]
    fn both_arms_stream_five_boards_behind_the_multiplexer() {
        let mut sim = both();
        let mut bytes = Vec::new();
        sim.advance(2.0, &mut bytes);
        let mut out = Vec::new();
        FrameDecoder::new().feed(&bytes, &mut out);
        let mut per_id = [0usize; 5];
        for m in &out {
            if let Message::Sample(s) = m {
                per_id[usize::from(s.sensor_id)] += 1;
            }
        }
        assert_eq!(per_id, [200; 5], "five sensors × 100 Hz × 2 s");
        let Some(Message::Hello(h)) = out.iter().find(|m| matches!(m, Message::Hello(_))) else {
            panic!("no HELLO")
        };
        let slots: Vec<(u8, u8, Option<u8>)> = h
            .sensors
            .iter()
            .map(|s| {
                let slot = s.slot.expect("slot");
                (s.id, slot.bus, slot.mux_channel)
            })
            .collect();
        let want: Vec<(u8, u8, Option<u8>)> = (0..5).map(|i| (i, 0, Some(i))).collect();
        assert_eq!(slots, want);
    }

    #[test]
    fn the_right_arm_is_the_one_arm_subject_and_the_left_follows_late_and_smaller() {
        let one = Simulator::new(SimSettings::default());
        let two = both();
        for t in [0.5, 6.0, 12.3, 20.0, 27.7] {
            let right = two.truth_of(Side::Right, t).expect("right");
            assert_eq!(right, one.truth_at(t), "t = {t}");
            let left = two.truth_of(Side::Left, t).expect("left").angles.values();
            let late = motion::angles_at(t - LEFT_DELAY_S).values();
            for (l, r) in left.iter().zip(late) {
                assert!((l - LEFT_SCALE * r).abs() < 1e-9, "t = {t}: {left:?}");
            }
        }
        assert_eq!(two.truths_at(1.0).len(), 2);
        assert!(one.truth_of(Side::Left, 1.0).is_none());
        // One torso: the left arm's torso segment is the right's.
        let (r, l) = (
            two.truth_of(Side::Right, 14.0).expect("r"),
            two.truth_of(Side::Left, 14.0).expect("l"),
        );
        assert!(rotation_angle(r.segments[0], l.segments[0]) < 1e-12);
        let (pr, pl) = (
            two.body_pose_of(Side::Right, 14.0).expect("r"),
            two.body_pose_of(Side::Left, 14.0).expect("l"),
        );
        assert!((pr.sensors_m[0] - pl.sensors_m[0]).length() < 1e-12);
        assert!(pl.glenohumeral_m.z < 0.0 && pr.glenohumeral_m.z > 0.0);
    }

    /// How far (degrees) each arm's upper arm and forearm turn against their parents between
    /// 1.3 s and 1.6 s after `cue`: [right upper, right fore, left upper, left fore].
    fn moved(cue: Cue) -> [f64; 4] {
        let mut sim = both();
        sim.cue(0.0, Some(cue));
        let rel = |side, t| {
            let g = sim.truth_of(side, t).expect("arm").segments;
            [g[0].inverse() * g[1], g[1].inverse() * g[2]]
        };
        let turned = |side| {
            let (a, b) = (rel(side, 1.3), rel(side, 1.6));
            [rotation_angle(a[0], b[0]), rotation_angle(a[1], b[1])].map(f64::to_degrees)
        };
        let (r, l) = (turned(Side::Right), turned(Side::Left));
        [r[0], r[1], l[0], l[1]]
    }

    #[test]
    fn each_cue_moves_its_own_arm_and_the_calibration_poses_both() {
        let [ru, rf, lu, lf] = moved(Cue::MoveUpperArm);
        assert!(
            ru > 10.0 && rf < 1e-9 && lu < 1e-9 && lf < 1e-9,
            "{ru} {rf} {lu} {lf}"
        );
        let [ru, rf, lu, lf] = moved(Cue::MoveForearm);
        assert!(
            rf > 10.0 && ru < 1e-9 && lu < 1e-9 && lf < 1e-9,
            "{ru} {rf} {lu} {lf}"
        );
        let [ru, rf, lu, lf] = moved(Cue::MoveLeftUpperArm);
        assert!(
            lu > 10.0 && lf < 1e-9 && ru < 1e-9 && rf < 1e-9,
            "{ru} {rf} {lu} {lf}"
        );
        let [ru, rf, lu, lf] = moved(Cue::MoveLeftForearm);
        assert!(
            lf > 10.0 && lu < 1e-9 && ru < 1e-9 && rf < 1e-9,
            "{ru} {rf} {lu} {lf}"
        );
        let mut sim = both();
        sim.cue(9.0, Some(Cue::TPose));
        sim.cue(12.0, Some(Cue::NPose));
        for (t, pose) in [(11.5, ArmAngles::T_POSE), (14.5, ArmAngles::N_POSE)] {
            for (side, a) in sim.truths_at(t) {
                assert_eq!(a, pose, "{side:?} at {t}");
            }
        }
    }

    #[test]
    fn the_left_sensors_drift_at_their_own_rates() {
        let mut sim = Simulator::new(SimSettings {
            both_arms: true,
            heading_drift_deg_per_min: [0.0, 1.0, 2.0],
            heading_drift_left_deg_per_min: [-3.0, 4.0],
            ..SimSettings::default()
        });
        sim.advance(60.0, &mut Vec::new());
        let drift: Vec<f64> = (0..5)
            .map(|i| sim.heading_drift_rad(i, 60.0).to_degrees())
            .collect();
        for (d, want) in drift.iter().zip([0.0, 1.0, 2.0, -3.0, 4.0]) {
            assert!((d - want).abs() < 1e-9, "{drift:?}");
        }
    }
}
