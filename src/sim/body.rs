//! The simulated subject's geometry: where its joint centres and sensors are, so that each
//! accelerometer reads the specific force of its own sensor's position.
//!
//! Positions are in the world frame of the simulation (the body frame at the T-pose: X
//! anterior, Y up, Z right), in metres, origin at the sternum sensor in the T-pose. The trunk
//! turns about a centre low in the spine, so a leaning or turning trunk carries the sternum
//! sensor and the shoulder along; the glenohumeral (GH) centre sits at the body model's
//! shoulder (`L1` up, `L2` lateral) plus the scapula's displacement; the upper-arm sensor sits
//! near the elbow and the forearm sensor near the wrist, each on the skin above its bone.
//!
//! Owns the geometry and the pose of every sensor (orientation with the skin's artefact, and
//! position). Must not touch the wire, noise, headings or the movement script.

use glam::{DQuat, DVec3};

use super::motion::ArmAngles;
use super::tissue::{self, ArmMotion, Scapula, SoftTissue, Wobble};
use crate::kinematics::{SegmentLengths, mirror};

/// Body geometry of the simulated subject (`[simulator.body]`). Every field is optional.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimBody {
    /// L1..L4 of the body model (sternum sensor → neck base, neck base → shoulder, shoulder →
    /// elbow, elbow → wrist), m. Default: the monitor's default body model.
    pub segments_m: [f64; 4],
    /// Upper-arm sensor: [distance from the GH centre along the humerus, height above the bone
    /// axis on the lateral side], m.
    pub upper_arm_sensor_m: [f64; 2],
    /// Forearm sensor: [distance from the elbow centre along the forearm, height above the
    /// forearm's axis on its back (dorsal side)], m.
    pub forearm_sensor_m: [f64; 2],
    /// The sternum sensor relative to the trunk's centre of rotation (low in the lumbar
    /// spine), torso frame (X anterior, Y up, Z right), m.
    pub sternum_from_trunk_centre_m: [f64; 3],
}

impl SimBody {
    /// An adult of the default body model; the upper-arm sensor 0.24 m down the humerus (near
    /// the elbow), 4 cm above its axis; the forearm sensor 0.21 m from the elbow (near the
    /// wrist), 3 cm above its axis; the sternum sensor 45 cm above and 10 cm in front of the
    /// trunk's centre of rotation.
    pub const DEFAULT: SimBody = SimBody {
        segments_m: [
            SegmentLengths::DEFAULT.l1_m,
            SegmentLengths::DEFAULT.l2_m,
            SegmentLengths::DEFAULT.l3_m,
            SegmentLengths::DEFAULT.l4_m,
        ],
        upper_arm_sensor_m: [0.24, 0.04],
        forearm_sensor_m: [0.21, 0.03],
        sternum_from_trunk_centre_m: [0.10, 0.45, 0.0],
    };

    /// The same geometry with every non-finite number replaced by its default.
    pub fn sanitised(&self) -> SimBody {
        let d = SimBody::DEFAULT;
        let pick = |x: f64, y: f64| if x.is_finite() { x } else { y };
        SimBody {
            segments_m: std::array::from_fn(|i| pick(self.segments_m[i], d.segments_m[i])),
            upper_arm_sensor_m: std::array::from_fn(|i| {
                pick(self.upper_arm_sensor_m[i], d.upper_arm_sensor_m[i])
            }),
            forearm_sensor_m: std::array::from_fn(|i| {
                pick(self.forearm_sensor_m[i], d.forearm_sensor_m[i])
            }),
            sternum_from_trunk_centre_m: std::array::from_fn(|i| {
                pick(
                    self.sternum_from_trunk_centre_m[i],
                    d.sternum_from_trunk_centre_m[i],
                )
            }),
        }
    }
}

impl Default for SimBody {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Everything about the body at one instant that the sensors see.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyPose {
    /// Bone orientations [torso, upper arm, forearm] (world): the simulator's truth.
    pub bones: [DQuat; 3],
    /// Orientation of the skin under each sensor at segment level, `G_bone · S` (the sensor's
    /// orientation is this times its mounting); equal to `bones` for a rigid skin.
    pub skins: [DQuat; 3],
    /// Sensor positions [torso, upper arm, forearm], world, m.
    pub sensors_m: [DVec3; 3],
    /// Glenohumeral centre, world, m.
    pub glenohumeral_m: DVec3,
    /// Elbow centre, world, m.
    pub elbow_m: DVec3,
}

impl BodyPose {
    /// The mirror image through the body's sagittal (XY) plane (the left arm).
    pub fn mirrored(&self) -> BodyPose {
        let flip = |v: DVec3| DVec3::new(v.x, v.y, -v.z);
        BodyPose {
            bones: self.bones.map(mirror),
            skins: self.skins.map(mirror),
            sensors_m: self.sensors_m.map(flip),
            glenohumeral_m: flip(self.glenohumeral_m),
            elbow_m: flip(self.elbow_m),
        }
    }
}

/// The parts of the subject that shape a pose besides the script.
#[derive(Clone, Debug, PartialEq)]
pub struct Subject {
    /// Geometry.
    pub body: SimBody,
    /// Soft-tissue artefact.
    pub tissue: SoftTissue,
    /// Scapulohumeral rhythm.
    pub scapula: Scapula,
    /// The seeded wobble tones.
    pub wobble: Wobble,
}

impl Subject {
    /// The right-arm pose at `t_s` from the bones (`bones`, right arm), the clinical angles
    /// and the bones' angular speeds (upper arm, forearm, rad/s; only the wobble uses them).
    pub fn pose(
        &self,
        t_s: f64,
        bones: [DQuat; 3],
        angles: &ArmAngles,
        speed: [f64; 2],
    ) -> BodyPose {
        let [torso, upper, forearm] = bones;
        let skin = if self.tissue.is_off() {
            [DQuat::IDENTITY; 2]
        } else {
            let motion = ArmMotion {
                angles: *angles,
                speed_radps: speed,
            };
            tissue::skin_rotations(&self.tissue, &self.wobble, t_s, &motion)
        };
        let b = &self.body;
        let [l1, l2, l3, _] = b.segments_m;
        let trunk = DVec3::from_array(b.sternum_from_trunk_centre_m);
        let sternum = torso * trunk - trunk;
        let gh = sternum + torso * (DVec3::new(0.0, l1, l2) + self.scapula.displacement_m(angles));
        let elbow = gh + upper * DVec3::new(0.0, 0.0, l3);
        let on_skin = |root: DVec3, bone: DQuat, s: DQuat, [along, above]: [f64; 2]| {
            root + bone * DVec3::new(0.0, 0.0, along) + bone * (s * DVec3::new(0.0, above, 0.0))
        };
        let skins = if self.tissue.is_off() {
            bones
        } else {
            [
                torso,
                (upper * skin[0]).normalize(),
                (forearm * skin[1]).normalize(),
            ]
        };
        BodyPose {
            bones,
            skins,
            sensors_m: [
                sternum,
                on_skin(gh, upper, skin[0], b.upper_arm_sensor_m),
                on_skin(elbow, forearm, skin[1], b.forearm_sensor_m),
            ],
            glenohumeral_m: gh,
            elbow_m: elbow,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::motion::segments_from_angles;

    fn subject(tissue: SoftTissue, scapula: Scapula) -> Subject {
        Subject {
            body: SimBody::DEFAULT,
            tissue,
            scapula,
            wobble: Wobble::new(3, [1.0, 4.0]),
        }
    }

    fn pose_of(s: &Subject, torso: DQuat, a: ArmAngles) -> BodyPose {
        s.pose(0.0, segments_from_angles(torso, &a), &a, [0.0; 2])
    }

    #[test]
    fn the_t_pose_lays_the_chain_out_along_the_body_model() {
        let s = subject(SoftTissue::NONE, Scapula::default());
        let p = pose_of(&s, DQuat::IDENTITY, ArmAngles::T_POSE);
        assert!(
            p.sensors_m[0].length() < 1e-12,
            "origin at the sternum sensor"
        );
        assert!((p.glenohumeral_m - DVec3::new(0.0, 0.20, 0.18)).length() < 1e-12);
        assert!((p.elbow_m - DVec3::new(0.0, 0.20, 0.48)).length() < 1e-12);
        assert!((p.sensors_m[1] - DVec3::new(0.0, 0.24, 0.42)).length() < 1e-12);
        assert!((p.sensors_m[2] - DVec3::new(0.0, 0.23, 0.69)).length() < 1e-12);
        assert_eq!(p.skins, p.bones);
    }

    #[test]
    fn a_leaning_trunk_carries_the_sternum_sensor_about_its_centre() {
        let s = subject(SoftTissue::NONE, Scapula::default());
        // 10° forward lean: Rz(−10°) tips the top of the trunk forward (+Y toward +X).
        let lean = DQuat::from_rotation_z(-10f64.to_radians());
        let p = pose_of(&s, lean, ArmAngles::N_POSE);
        let centre = -DVec3::from_array(SimBody::DEFAULT.sternum_from_trunk_centre_m);
        let r = (p.sensors_m[0] - centre).length();
        assert!((r - DVec3::new(0.10, 0.45, 0.0).length()).abs() < 1e-12);
        assert!(p.sensors_m[0].x > 0.07, "{:?}", p.sensors_m[0]);
    }

    #[test]
    fn the_scapula_moves_the_shoulder_centre_and_the_left_arm_mirrors() {
        let s = subject(SoftTissue::NONE, Scapula::TYPICAL);
        let a = ArmAngles::new(90.0, 180.0, 0.0, 0.0, 0.0);
        let p = pose_of(&s, DQuat::IDENTITY, a);
        let want = DVec3::new(0.015, 0.23, 0.16);
        assert!(
            (p.glenohumeral_m - want).length() < 1e-12,
            "{:?}",
            p.glenohumeral_m
        );
        let m = p.mirrored();
        assert!((m.glenohumeral_m - DVec3::new(0.015, 0.23, -0.16)).length() < 1e-12);
    }

    #[test]
    fn the_skin_rotation_moves_the_sensor_on_its_bone() {
        let s = subject(
            SoftTissue {
                wobble_deg: 0.0,
                bulge_tilt_deg: 0.0,
                ..SoftTissue::TYPICAL
            },
            Scapula::default(),
        );
        let a = ArmAngles::new(0.0, 90.0, 60.0, 0.0, 0.0);
        let p = pose_of(&s, DQuat::IDENTITY, a);
        let rigid = pose_of(
            &subject(SoftTissue::NONE, Scapula::default()),
            DQuat::IDENTITY,
            a,
        );
        // 9° of lag about the humerus at 4 cm from its axis: 6.3 mm along the skin.
        let moved = (p.sensors_m[1] - rigid.sensors_m[1]).length();
        assert!(
            (moved - 2.0 * 0.04 * (4.5f64.to_radians()).sin()).abs() < 1e-12,
            "{moved}"
        );
        assert!((p.glenohumeral_m - rigid.glenohumeral_m).length() < 1e-12);
    }
}
