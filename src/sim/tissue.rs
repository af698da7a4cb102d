//! Soft tissue and shoulder girdle of the simulated subject: how the skin carrying each arm
//! sensor moves against the bone (soft-tissue artefact, STA), and how the glenohumeral centre
//! moves against the sternum as the arm rises (scapulohumeral rhythm).
//!
//! Both are options of the `[simulator]` table and off by default (a rigid skin and a fixed
//! shoulder centre: the monitor's default subject is unchanged); studies switch them on with
//! [`SoftTissue::TYPICAL`] and [`Scapula::TYPICAL`]. Right-arm sense throughout: the simulator
//! mirrors the whole right-arm construction for a left arm.
//!
//! Owns the artefact's rotations and the centre's displacement as pure functions of the pose and
//! time. Must not touch the wire, the sensor noise or the movement script.

use std::f64::consts::TAU;

use glam::{DQuat, DVec3};

use super::motion::ArmAngles;
use super::rng::Rng;

/// Salt mixed into the simulator seed so the wobble does not share another random stream.
const WOBBLE_SALT: u64 = 0x57A0_0B1E_0000_0003;
/// Sinusoids per sensor axis in the wobble (two incommensurate frequencies).
const WOBBLE_TONES: usize = 2;
/// Axis of the muscle-bulge tilt in the upper-arm segment frame (before normalising): mostly
/// about the anterior axis X (the skin on the lateral side tips as the biceps and brachialis
/// thicken in front), a little about the long axis Z.
const BULGE_AXIS: DVec3 = DVec3::new(1.0, 0.0, 0.5);

/// Soft-tissue artefact of the two arm sensors (`[simulator.soft_tissue]`). Every field is
/// optional; all zero (the default) is a rigid skin: each sensor turns exactly with its bone.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SoftTissue {
    /// Fraction of the humeral axial rotation (`shoulder_rotation` from the T-pose) that the
    /// skin under the upper-arm sensor does not follow, 1: at 0.15 the sensor turns 15 % less
    /// about the humerus than the bone does.
    pub upper_arm_axial_lag: f64,
    /// The same for the forearm sensor and forearm rotation (pronation/supination), 1.
    pub forearm_axial_lag: f64,
    /// Tilt of the upper-arm sensor by the muscle bulge with the elbow fully flexed (180°),
    /// degrees; it grows as `(1 − cos flexion) / 2` (half of it at 90°).
    pub bulge_tilt_deg: f64,
    /// Wobble of each arm sensor per axis, degrees: its amplitude once the sensor's segment
    /// turns at [`SoftTissue::wobble_full_speed_dps`] or faster, in proportion below (a resting
    /// arm does not wobble).
    pub wobble_deg: f64,
    /// Lowest and highest wobble frequency, Hz: every sensor axis wobbles at two frequencies
    /// drawn between them from the simulator seed.
    pub wobble_hz: [f64; 2],
    /// Angular speed of a segment at which its sensor's wobble reaches full amplitude, °/s.
    pub wobble_full_speed_dps: f64,
}

impl SoftTissue {
    /// A rigid skin.
    pub const NONE: SoftTissue = SoftTissue {
        upper_arm_axial_lag: 0.0,
        forearm_axial_lag: 0.0,
        bulge_tilt_deg: 0.0,
        wobble_deg: 0.0,
        wobble_hz: [1.0, 4.0],
        wobble_full_speed_dps: 90.0,
    };

    /// A typical skin-mounted sensor: the upper-arm skin misses 15 % of the humeral axial
    /// rotation, the distal forearm 5 % of the forearm rotation, the biceps bulge tilts the
    /// upper-arm sensor 5° at full flexion, and a moving segment's sensor wobbles by 0.4° at
    /// 1–4 Hz (a few degrees in all, as reported for the upper arm).
    pub const TYPICAL: SoftTissue = SoftTissue {
        upper_arm_axial_lag: 0.15,
        forearm_axial_lag: 0.05,
        bulge_tilt_deg: 5.0,
        wobble_deg: 0.4,
        wobble_hz: [1.0, 4.0],
        wobble_full_speed_dps: 90.0,
    };

    /// True when the skin is rigid (no field moves a sensor against its bone).
    pub fn is_off(&self) -> bool {
        self.upper_arm_axial_lag == 0.0
            && self.forearm_axial_lag == 0.0
            && self.bulge_tilt_deg == 0.0
            && self.wobble_deg == 0.0
    }

    /// The same settings with every non-finite number replaced by 0 (off) and the lags kept
    /// within −1..1.
    pub fn sanitised(&self) -> SoftTissue {
        let f = |x: f64| if x.is_finite() { x } else { 0.0 };
        let hz = self.wobble_hz.map(|h| f(h).abs());
        SoftTissue {
            upper_arm_axial_lag: f(self.upper_arm_axial_lag).clamp(-1.0, 1.0),
            forearm_axial_lag: f(self.forearm_axial_lag).clamp(-1.0, 1.0),
            bulge_tilt_deg: f(self.bulge_tilt_deg),
            wobble_deg: f(self.wobble_deg),
            wobble_hz: [hz[0].min(hz[1]), hz[0].max(hz[1])],
            wobble_full_speed_dps: f(self.wobble_full_speed_dps).abs().max(1e-3),
        }
    }
}

impl Default for SoftTissue {
    fn default() -> Self {
        Self::NONE
    }
}

/// Scapulohumeral rhythm (`[simulator.scapula]`): the glenohumeral (GH) centre moves against
/// the sternum as the arm rises, in the torso frame (X anterior, Y up, Z right). Each shift
/// grows as `(1 − cos elevation) / 2` (0 with the arm hanging, half at 90°, all overhead).
/// Every field is optional; all zero (the default) is a shoulder centre fixed in the torso.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scapula {
    /// Rise of the GH centre with the arm overhead, m.
    pub superior_m: f64,
    /// Medial shift (toward the midline) with the arm overhead, m.
    pub medial_m: f64,
    /// Anterior shift (protraction) with the arm overhead in forward flexion, m; it scales with
    /// the sine of the plane of elevation (retraction behind the frontal plane).
    pub anterior_m: f64,
}

impl Scapula {
    /// The GH centre rises 3 cm, moves 2 cm medially and up to 1.5 cm forward over a full
    /// elevation (±2–3 cm against the sternum, as the scapula rotates upward and protracts).
    pub const TYPICAL: Scapula = Scapula {
        superior_m: 0.03,
        medial_m: 0.02,
        anterior_m: 0.015,
    };

    /// Displacement of the GH centre from its hanging-arm position at `angles`, torso frame,
    /// right arm, m.
    pub fn displacement_m(&self, angles: &ArmAngles) -> DVec3 {
        let rise = 0.5 * (1.0 - angles.elevation_deg.to_radians().cos());
        let forward = angles.plane_deg.to_radians().sin();
        DVec3::new(
            self.anterior_m * forward * rise,
            self.superior_m * rise,
            -self.medial_m * rise,
        )
    }

    /// The same settings with every non-finite number replaced by 0.
    pub fn sanitised(&self) -> Scapula {
        let f = |x: f64| if x.is_finite() { x } else { 0.0 };
        Scapula {
            superior_m: f(self.superior_m),
            medial_m: f(self.medial_m),
            anterior_m: f(self.anterior_m),
        }
    }
}

/// One sinusoid of the wobble.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Tone {
    hz: f64,
    phase_rad: f64,
}

/// The seeded wobble tones of both arm sensors: `[sensor][axis][tone]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Wobble {
    tones: [[[Tone; WOBBLE_TONES]; 3]; 2],
}

impl Wobble {
    /// Tones with frequencies in `hz` drawn from `seed`.
    pub fn new(seed: u64, hz: [f64; 2]) -> Self {
        let mut rng = Rng::new(seed ^ WOBBLE_SALT);
        let mut tone = || Tone {
            hz: hz[0] + (hz[1] - hz[0]) * rng.uniform(),
            phase_rad: TAU * rng.uniform(),
        };
        let mut axis = || [tone(), tone()];
        let mut sensor = || [axis(), axis(), axis()];
        Wobble {
            tones: [sensor(), sensor()],
        }
    }

    /// The wobble rotation of arm sensor `arm` (0 upper arm, 1 forearm) at `t_s` with
    /// amplitude `amplitude_rad` per axis (segment frame).
    fn rotation(&self, arm: usize, t_s: f64, amplitude_rad: f64) -> DQuat {
        if amplitude_rad == 0.0 {
            return DQuat::IDENTITY;
        }
        let angle = |tones: &[Tone; WOBBLE_TONES]| {
            let sum: f64 = tones
                .iter()
                .map(|k| (TAU * k.hz * t_s + k.phase_rad).sin())
                .sum();
            amplitude_rad * sum / WOBBLE_TONES as f64
        };
        let [x, y, z] = &self.tones[arm.min(1)];
        DQuat::from_scaled_axis(DVec3::new(angle(x), angle(y), angle(z)))
    }
}

/// What the skin model needs about the arm at one instant (right-arm sense).
#[derive(Clone, Copy, Debug)]
pub struct ArmMotion {
    /// The clinical angles (bone).
    pub angles: ArmAngles,
    /// Angular speed of the upper-arm and forearm bones, rad/s.
    pub speed_radps: [f64; 2],
}

/// Rotation of each arm sensor's skin against its bone, in the bone's segment frame: the
/// sensor's segment-level orientation is `G_bone · S` ([upper arm, forearm]).
pub fn skin_rotations(
    tissue: &SoftTissue,
    wobble: &Wobble,
    t_s: f64,
    arm: &ArmMotion,
) -> [DQuat; 2] {
    let a = &arm.angles;
    let full = tissue.wobble_full_speed_dps.to_radians();
    let amplitude =
        |i: usize| tissue.wobble_deg.to_radians() * (arm.speed_radps[i] / full).clamp(0.0, 1.0);
    let bulge = tissue.bulge_tilt_deg.to_radians() * 0.5 * (1.0 - a.elbow_deg.to_radians().cos());
    let upper = DQuat::from_rotation_z(-tissue.upper_arm_axial_lag * a.rotation_deg.to_radians())
        * DQuat::from_axis_angle(BULGE_AXIS.normalize(), bulge)
        * wobble.rotation(0, t_s, amplitude(0));
    let forearm = DQuat::from_rotation_z(-tissue.forearm_axial_lag * a.forearm_deg.to_radians())
        * wobble.rotation(1, t_s, amplitude(1));
    [upper.normalize(), forearm.normalize()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{rotation_angle, twist_angle_z};

    fn motion(angles: ArmAngles, speed_dps: f64) -> ArmMotion {
        ArmMotion {
            angles,
            speed_radps: [speed_dps.to_radians(); 2],
        }
    }

    #[test]
    fn a_rigid_skin_and_the_calibration_poses_leave_the_sensors_on_their_bones() {
        let w = Wobble::new(1, [1.0, 4.0]);
        let arm = motion(ArmAngles::new(30.0, 80.0, 50.0, 100.0, 40.0), 200.0);
        for s in skin_rotations(&SoftTissue::NONE, &w, 3.3, &arm) {
            assert!(rotation_angle(s, DQuat::IDENTITY) < 1e-12);
        }
        // T-pose and N-pose at rest: no rotation, no flexion, no speed: no artefact at all.
        for pose in [ArmAngles::T_POSE, ArmAngles::N_POSE] {
            for s in skin_rotations(&SoftTissue::TYPICAL, &w, 1.7, &motion(pose, 0.0)) {
                assert!(rotation_angle(s, DQuat::IDENTITY) < 1e-12);
            }
        }
    }

    #[test]
    fn the_skin_lags_axial_rotation_and_tilts_with_flexion() {
        let w = Wobble::new(1, [1.0, 4.0]);
        let still = SoftTissue {
            wobble_deg: 0.0,
            ..SoftTissue::TYPICAL
        };
        let arm = motion(ArmAngles::new(0.0, 40.0, 60.0, 0.0, -80.0), 0.0);
        let [u, f] = skin_rotations(&still, &w, 0.0, &arm);
        assert!(
            (twist_angle_z(u).to_degrees() + 9.0).abs() < 1e-9,
            "15 % of 60°"
        );
        assert!(
            (twist_angle_z(f).to_degrees() - 4.0).abs() < 1e-9,
            "5 % of −80°"
        );
        let bent = motion(ArmAngles::new(0.0, 40.0, 0.0, 90.0, 0.0), 0.0);
        let [u, _] = skin_rotations(&still, &w, 0.0, &bent);
        assert!((rotation_angle(u, DQuat::IDENTITY).to_degrees() - 2.5).abs() < 1e-9);
    }

    #[test]
    fn the_wobble_scales_with_speed_and_stays_within_its_amplitude() {
        let w = Wobble::new(5, [1.0, 4.0]);
        let only = SoftTissue {
            upper_arm_axial_lag: 0.0,
            forearm_axial_lag: 0.0,
            bulge_tilt_deg: 0.0,
            ..SoftTissue::TYPICAL
        };
        let mut largest: f64 = 0.0;
        for k in 0..2000 {
            let t = k as f64 * 0.005;
            let fast = skin_rotations(&only, &w, t, &motion(ArmAngles::T_POSE, 180.0));
            let slow = skin_rotations(&only, &w, t, &motion(ArmAngles::T_POSE, 45.0));
            let (a, b) = (
                rotation_angle(fast[0], DQuat::IDENTITY),
                rotation_angle(slow[0], DQuat::IDENTITY),
            );
            assert!(
                (b - a / 2.0).abs() < 1e-6,
                "half the speed, half the wobble"
            );
            largest = largest.max(a.to_degrees());
        }
        assert!(
            largest > 0.3 && largest <= 0.4 * 3f64.sqrt() + 1e-9,
            "{largest}"
        );
    }

    #[test]
    fn the_shoulder_centre_rises_and_moves_medially_with_elevation() {
        let s = Scapula::TYPICAL;
        assert_eq!(s.displacement_m(&ArmAngles::N_POSE), DVec3::ZERO);
        let overhead = s.displacement_m(&ArmAngles::new(90.0, 180.0, 0.0, 0.0, 0.0));
        assert!((overhead - DVec3::new(0.015, 0.03, -0.02)).length() < 1e-12);
        let side = s.displacement_m(&ArmAngles::T_POSE);
        assert!((side - DVec3::new(0.0, 0.015, -0.01)).length() < 1e-12);
    }
}
