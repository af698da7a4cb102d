//! Synthetic subject for the truth tests: an independent construction of arm poses, the sensor
//! model `q_i = K_i · G_s · M_i` and noise, written without the crate's kinematics helpers so
//! that tests compare two implementations.

use std::f64::consts::FRAC_PI_2;

use glam::{DMat3, DQuat, DVec3, dvec3};

/// Deterministic xorshift64* generator (tests must be reproducible).
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    pub fn gauss(&mut self) -> f64 {
        let u1 = self.unit().max(1e-300);
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
    pub fn bool(&mut self) -> bool {
        self.next_u64() & 1 == 1
    }
    /// Uniformly distributed rotation (Shoemake).
    pub fn rotation(&mut self) -> DQuat {
        let (u1, u2, u3) = (self.unit(), self.unit(), self.unit());
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        let t = std::f64::consts::TAU;
        DQuat::from_xyzw(
            a * (t * u2).sin(),
            a * (t * u2).cos(),
            b * (t * u3).sin(),
            b * (t * u3).cos(),
        )
        .normalize()
    }
    /// Small random rotation: per-axis Gaussian rotation vector with `sigma_deg`.
    pub fn jitter(&mut self, sigma_deg: f64) -> DQuat {
        let s = sigma_deg.to_radians();
        DQuat::from_scaled_axis(dvec3(self.gauss() * s, self.gauss() * s, self.gauss() * s))
    }
}

/// Arm pose parameters (degrees), right-arm sense; the left arm is its mirror image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPose {
    pub plane: f64,
    pub elevation: f64,
    pub rotation: f64,
    pub flexion: f64,
    pub forearm: f64,
}

impl ArmPose {
    pub const T: ArmPose = ArmPose {
        plane: 0.0,
        elevation: 90.0,
        rotation: 0.0,
        flexion: 0.0,
        forearm: 0.0,
    };
    pub const N: ArmPose = ArmPose {
        plane: 0.0,
        elevation: 0.0,
        rotation: 0.0,
        flexion: 0.0,
        forearm: 0.0,
    };
}

/// Body axis change written as a matrix: body X → earth y, body Y → earth z, body Z → earth x.
pub fn axis_change() -> DQuat {
    DQuat::from_mat3(&DMat3::from_cols(
        dvec3(0.0, 1.0, 0.0),
        dvec3(0.0, 0.0, 1.0),
        dvec3(1.0, 0.0, 0.0),
    ))
}

/// K for a heading, independently of the crate.
pub fn k_of(heading_rad: f64) -> DQuat {
    DQuat::from_axis_angle(DVec3::Z, heading_rad) * axis_change()
}

/// Mirror through the sagittal plane, as a conjugation with diag(1, 1, −1) on the matrix.
pub fn mirror(q: DQuat) -> DQuat {
    let m = DMat3::from_diagonal(dvec3(1.0, 1.0, -1.0));
    DQuat::from_mat3(&(m * DMat3::from_quat(q) * m))
}

/// Segment orientations [torso, upper arm, forearm] for a torso orientation and arm pose.
pub fn segments(torso: DQuat, arm: ArmPose, left: bool) -> [DQuat; 3] {
    let (p, e) = (arm.plane.to_radians(), arm.elevation.to_radians());
    let u = dvec3(e.sin() * p.sin(), -e.cos(), e.sin() * p.cos());
    let swing = if (u - DVec3::Z).length() < 1e-12 {
        DQuat::IDENTITY
    } else {
        let axis = DVec3::Z.cross(u).normalize();
        DQuat::from_axis_angle(axis, DVec3::Z.angle_between(u))
    };
    let rel_ua = swing * DQuat::from_axis_angle(DVec3::Z, arm.rotation.to_radians());
    let rel_fa = DQuat::from_axis_angle(DVec3::Y, arm.flexion.to_radians())
        * DQuat::from_axis_angle(DVec3::Z, arm.forearm.to_radians());
    let (rel_ua, rel_fa) = if left {
        (mirror(rel_ua), mirror(rel_fa))
    } else {
        (rel_ua, rel_fa)
    };
    let torso = if left { mirror(torso) } else { torso };
    let ua = torso * rel_ua;
    [torso, ua, ua * rel_fa]
}

/// Joint positions [neck, shoulder, elbow, wrist] from segment orientations.
pub fn positions(g: &[DQuat; 3], lengths: [f64; 4], left: bool) -> [DVec3; 4] {
    let s = if left { -1.0 } else { 1.0 };
    let neck = g[0] * dvec3(0.0, lengths[0], 0.0);
    let shoulder = neck + g[0] * dvec3(0.0, 0.0, s * lengths[1]);
    let elbow = shoulder + g[1] * dvec3(0.0, 0.0, s * lengths[2]);
    [
        neck,
        shoulder,
        elbow,
        elbow + g[2] * dvec3(0.0, 0.0, s * lengths[3]),
    ]
}

/// The unknowns of one synthetic session.
#[derive(Debug, Clone, Copy)]
pub struct Rig {
    pub left: bool,
    pub mounting: [DQuat; 3],
    pub heading_rad: [f64; 3],
}

impl Rig {
    /// Random arm mountings; torso mounting either any rotation (`torso_any`) or with sensor +z
    /// anterior (any roll about it); one random heading, or one per sensor (`independent`).
    pub fn random(rng: &mut Rng, left: bool, independent: bool, torso_any: bool) -> Rig {
        let torso = if torso_any {
            rng.rotation()
        } else {
            // Sensor +z → body X, then any roll about body X.
            DQuat::from_axis_angle(DVec3::X, rng.range(-3.1, 3.1))
                * DQuat::from_axis_angle(DVec3::Y, FRAC_PI_2)
        };
        let h = rng.range(-3.1, 3.1);
        let heading_rad = if independent {
            [
                rng.range(-3.1, 3.1),
                rng.range(-3.1, 3.1),
                rng.range(-3.1, 3.1),
            ]
        } else {
            [h; 3]
        };
        Rig {
            left,
            mounting: [torso, rng.rotation(), rng.rotation()],
            heading_rad,
        }
    }

    /// Sensor quaternions for segment orientations g (random sign per sensor when `flip`).
    pub fn sense(&self, g: &[DQuat; 3], rng: &mut Rng, noise_deg: f64, flip: bool) -> [DQuat; 3] {
        std::array::from_fn(|i| {
            let mut q = k_of(self.heading_rad[i]) * g[i] * self.mounting[i];
            if noise_deg > 0.0 {
                q *= rng.jitter(noise_deg);
            }
            if flip && rng.bool() { -q } else { q }
        })
    }
}

/// Q14 quantisation of a quaternion, as on the wire (then renormalised by the reader).
pub fn q14(q: DQuat) -> DQuat {
    let r = |v: f64| (v * 16384.0).round() / 16384.0;
    DQuat::from_xyzw(r(q.x), r(q.y), r(q.z), r(q.w)).normalize()
}

/// Shortest angular difference of two angles in degrees.
pub fn angle_diff_deg(a: f64, b: f64) -> f64 {
    (a - b + 540.0).rem_euclid(360.0) - 180.0
}
