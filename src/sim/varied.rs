//! A seeded "varied" movement script for long sessions: the calibration poses, then random
//! reaches, rests, pure elbow flexion and pure forearm rotation, with the torso swaying and
//! turning. Deterministic from its seed, a pure function of time like the paper's script.
//!
//! Owns only the timeline (clinical angles and torso orientation); the segments are built by
//! [`super::motion`]. Must not touch the sensor model.

use glam::DQuat;

use super::motion::{ArmAngles, Key, ease, interpolate};
use super::rng::Rng;

/// Length of generated script before it loops (it ends in the T-pose, like the paper's), s.
const HORIZON_S: f64 = 3600.0;
/// Salt mixed into the simulator seed so the motion does not share the noise's random stream.
const MOTION_SALT: u64 = 0x5EED_A11E_0F0F_0001;
/// Time of the first free movement: T-pose 0–2 s, N-pose 3–5 s come first, s.
const FREE_FROM_S: f64 = 5.0;

/// The generated timeline.
#[derive(Clone, Debug)]
pub struct VariedScript {
    keys: Vec<Key>,
    /// Scale of the trunk's sway and turning, 1 (0 = a still trunk).
    trunk_scale: f64,
}

impl VariedScript {
    /// A script drawn from `seed`.
    pub fn new(seed: u64) -> Self {
        let mut rng = Rng::new(seed ^ MOTION_SALT);
        let mut keys = vec![
            key(0.0, ArmAngles::T_POSE),
            key(2.0, ArmAngles::T_POSE),
            key(3.0, ArmAngles::N_POSE),
            key(FREE_FROM_S, ArmAngles::N_POSE),
        ];
        while keys.last().is_some_and(|k| k.t_s < HORIZON_S) {
            next_episode(&mut rng, &mut keys);
        }
        let end = keys.last().map_or(HORIZON_S, |k| k.t_s);
        keys.push(key(end + 2.0, ArmAngles::T_POSE));
        VariedScript {
            keys,
            trunk_scale: 1.0,
        }
    }

    /// The same script with the trunk's sway and turning scaled by `scale` (0 = still; the
    /// arm's angles against the trunk are unchanged).
    pub fn with_trunk_scale(self, scale: f64) -> Self {
        VariedScript {
            trunk_scale: if scale.is_finite() { scale } else { 1.0 },
            ..self
        }
    }

    /// The arm's clinical angles at `t_s` (looping), eased between key poses.
    pub fn angles_at(&self, t_s: f64) -> ArmAngles {
        interpolate(&self.keys, t_s)
    }

    /// Torso orientation at `t_s`: still for the calibration poses, then (eased in over 3 s) a
    /// slow sway (±5° lean) and turning (±25° about the vertical).
    pub fn torso_at(&self, t_s: f64) -> DQuat {
        let ramp = self.trunk_scale * ease((t_s - FREE_FROM_S) / 3.0);
        let lean = 5f64.to_radians() * ramp * (0.21 * t_s).sin();
        let side = 3f64.to_radians() * ramp * (0.13 * t_s).sin();
        let turn = 25f64.to_radians() * ramp * (0.031 * t_s).sin() * (0.007 * t_s).cos();
        DQuat::from_rotation_y(turn) * DQuat::from_rotation_x(lean) * DQuat::from_rotation_z(side)
    }
}

fn key(t_s: f64, angles: ArmAngles) -> Key {
    Key { t_s, angles }
}

/// A random reachable pose: plane −40…130°, elevation 5…160°, rotation ±70°, elbow 0…145°,
/// forearm ±85°.
fn random_pose(rng: &mut Rng) -> ArmAngles {
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
    ArmAngles::new(
        u(-40.0, 130.0),
        u(5.0, 160.0),
        u(-70.0, 70.0),
        u(0.0, 145.0),
        u(-85.0, 85.0),
    )
}

/// Append one episode: a reach (55 %), a rest (15 %), pure flexion (15 %) or pure forearm
/// rotation (15 %).
fn next_episode(rng: &mut Rng, keys: &mut Vec<Key>) {
    let Some(last) = keys.last().copied() else {
        return;
    };
    let mut t = last.t_s;
    let mut push = |t: f64, a: ArmAngles| keys.push(key(t, a));
    let kind = rng.uniform();
    if kind < 0.55 {
        let pose = random_pose(rng);
        t += 1.0 + 2.5 * rng.uniform();
        push(t, pose);
        t += 0.6 * rng.uniform();
        push(t, pose);
    } else if kind < 0.70 {
        t += 3.0 + 17.0 * rng.uniform();
        push(t, last.angles);
    } else {
        let flexion = kind < 0.85;
        let mut a = last.angles;
        for cycle in 0..3 {
            t += 1.0 + 0.6 * rng.uniform();
            let high = cycle % 2 == 0;
            if flexion {
                a.elbow_deg = if high { 130.0 } else { 10.0 };
            } else {
                a.elbow_deg = a.elbow_deg.clamp(60.0, 120.0);
                a.forearm_deg = if high { 75.0 } else { -75.0 };
            }
            push(t, a);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_with_the_calibration_poses_and_is_deterministic() {
        let a = VariedScript::new(3);
        let b = VariedScript::new(3);
        assert_eq!(a.angles_at(1.0), ArmAngles::T_POSE);
        assert_eq!(a.angles_at(4.0), ArmAngles::N_POSE);
        assert_eq!(a.angles_at(123.4), b.angles_at(123.4));
        assert_ne!(a.angles_at(123.4), VariedScript::new(4).angles_at(123.4));
    }

    #[test]
    fn moves_and_rests() {
        let s = VariedScript::new(11);
        let speeds: Vec<f64> = (0..6000)
            .map(|i| {
                let t = 10.0 + i as f64 * 0.1;
                let (a, b) = (s.angles_at(t), s.angles_at(t + 0.1));
                ((a.elbow_deg - b.elbow_deg).abs() + (a.elevation_deg - b.elevation_deg).abs())
                    / 0.1
            })
            .collect();
        let resting = speeds.iter().filter(|v| **v < 1e-9).count();
        let moving = speeds.iter().filter(|v| **v > 20.0).count();
        assert!(resting > 300 && moving > 1500, "{resting} {moving}");
    }
}
