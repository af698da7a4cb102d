//! The joint-centre side of the shoulder heading filter: the specific force at the
//! glenohumeral (GH) centre as each sensor sees it, and the upper-arm sensor's lever arm to that
//! centre, learned from the arm's own motion.
//!
//! A rigid segment turning at ω with angular acceleration α carries a point at lever r from its
//! sensor with specific force `f + α × r + ω × (ω × r)` (f the sensor's, all in the segment
//! frame). Both sensors must agree on the GH centre's: that is the joint-centre constraint
//! (Seel, Schauer, Raisch 2012 for the lever arms; Weygers et al. 2020 for the heading). Its
//! vertical part is the same for any heading; only a horizontal acceleration of the centre
//! itself says anything about the heading (see [`super::ShoulderHeading`]).
//!
//! The upper-arm lever is observable without knowing the heading: the vertical part of the GH
//! centre's specific force is the same in every earth frame, so the torso's (through its own,
//! fixed lever) is a reference the upper arm's must match; its horizontal part is near zero
//! whenever the torso's says so (the centre not accelerating sideways). Owns that least-squares
//! fit. Must not touch the heading state.

use glam::{DMat3, DQuat, DVec3};

/// Standard gravity, m/s² (the tests' synthetic accelerometers).
#[cfg(test)]
pub const GRAVITY_MPS2: f64 = 9.80665;
/// Below this weight of the motion's information against the prior (trace of the normal
/// matrices) the fit is not solved again: the prior holds, 1.
const MIN_INFORMATION_RATIO: f64 = 1e-9;

/// Specific force at lever `lever_m` of a rigid segment: `f + α × r + ω × (ω × r)`, in the
/// segment frame (m/s²; ω rad/s, α rad/s², r m).
pub fn at_lever(
    force_mps2: DVec3,
    rate_radps: DVec3,
    accel_radps2: DVec3,
    lever_m: DVec3,
) -> DVec3 {
    force_mps2 + accel_radps2.cross(lever_m) + rate_radps.cross(rate_radps.cross(lever_m))
}

/// `K` with `K · r = α × r + ω × (ω × r)`: the lever's regressor.
fn regressor(rate_radps: DVec3, accel_radps2: DVec3) -> DMat3 {
    let skew = |v: DVec3| {
        DMat3::from_cols(
            DVec3::new(0.0, v.z, -v.y),
            DVec3::new(-v.z, 0.0, v.x),
            DVec3::new(v.y, -v.x, 0.0),
        )
    };
    let w = skew(rate_radps);
    skew(accel_radps2) + w * w
}

/// One segment's motion at one instant, in its segment frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentMotion {
    /// Orientation `G` (segment → world, +Y up).
    pub orientation: DQuat,
    /// Angular velocity, rad/s.
    pub rate_radps: DVec3,
    /// Angular acceleration, rad/s².
    pub accel_radps2: DVec3,
    /// Specific force at the sensor, m/s².
    pub force_mps2: DVec3,
}

impl SegmentMotion {
    /// Specific force at lever `lever_m` in the world frame, m/s².
    pub fn world_force_at(&self, lever_m: DVec3) -> DVec3 {
        self.orientation * at_lever(self.force_mps2, self.rate_radps, self.accel_radps2, lever_m)
    }
}

/// Least-squares fit of the upper-arm sensor's lever to the GH centre, with a prior and an
/// exponential forgetting (a strap may slip). Serialises with the filter.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LeverFit {
    /// Prior lever, segment frame, m.
    prior_m: DVec3,
    /// Prior information (1/σ² per axis), 1/m².
    prior_information: f64,
    /// Normal matrix of the motion so far (forgotten over time).
    normal: DMat3,
    /// Right-hand side of the motion so far.
    rhs: DVec3,
    /// The current estimate, m.
    estimate_m: DVec3,
}

impl LeverFit {
    /// A fit that starts at `prior_m` with standard deviation `prior_sigma_m` per axis.
    pub fn new(prior_m: DVec3, prior_sigma_m: f64) -> Self {
        LeverFit {
            prior_m,
            prior_information: 1.0 / (prior_sigma_m * prior_sigma_m).max(1e-12),
            normal: DMat3::ZERO,
            rhs: DVec3::ZERO,
            estimate_m: prior_m,
        }
    }

    /// The current lever, segment frame, m.
    pub fn estimate_m(&self) -> DVec3 {
        self.estimate_m
    }

    /// Learn from one instant of `motion`: the GH centre's specific force should be
    /// `reference_mps2` (world frame; e.g. the vertical part of the torso's view of it, or `+g`
    /// up for a still centre), with standard deviation `noise_mps2` per axis; `forget` is the
    /// factor (0..1] the past is kept with.
    pub fn update(
        &mut self,
        motion: &SegmentMotion,
        reference_mps2: DVec3,
        noise_mps2: f64,
        forget: f64,
    ) {
        let k = regressor(motion.rate_radps, motion.accel_radps2);
        let y = motion.orientation.conjugate() * reference_mps2 - motion.force_mps2;
        if !(k.is_finite() && y.is_finite()) {
            return;
        }
        let w = 1.0 / (noise_mps2 * noise_mps2).max(1e-12);
        self.normal = self.normal * forget + k.transpose() * k * w;
        self.rhs = self.rhs * forget + k.transpose() * y * w;
        let info = self.normal.col(0).x + self.normal.col(1).y + self.normal.col(2).z;
        if info < MIN_INFORMATION_RATIO * self.prior_information {
            return;
        }
        let a = self.normal + DMat3::from_diagonal(DVec3::splat(self.prior_information));
        let b = self.rhs + self.prior_m * self.prior_information;
        let solved = a.inverse() * b;
        if solved.is_finite() {
            self.estimate_m = solved;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lever_term_is_the_rigid_body_acceleration() {
        // A point 0.3 m out along +Z of a segment spinning at 2 rad/s about +Y: centripetal
        // 1.2 m/s² toward the axis (−Z), tangential from α = 1 rad/s² about +Y: +0.3 along +X.
        let f = at_lever(DVec3::ZERO, DVec3::Y * 2.0, DVec3::Y, DVec3::Z * 0.3);
        assert!((f - DVec3::new(0.3, 0.0, -1.2)).length() < 1e-12, "{f}");
        let k = regressor(DVec3::new(0.3, -1.0, 2.0), DVec3::new(-0.5, 0.4, 1.5));
        let r = DVec3::new(0.1, -0.02, -0.25);
        let direct = at_lever(
            DVec3::ZERO,
            DVec3::new(0.3, -1.0, 2.0),
            DVec3::new(-0.5, 0.4, 1.5),
            r,
        );
        assert!((k * r - direct).length() < 1e-12);
    }

    #[test]
    fn the_fit_finds_the_lever_of_a_segment_turning_about_a_still_centre() {
        let lever = DVec3::new(0.0, -0.04, -0.24);
        let mut fit = LeverFit::new(DVec3::new(0.0, 0.0, -0.3), 0.05);
        for k in 0..400 {
            let t = k as f64 * 0.05;
            let orientation = DQuat::from_rotation_y(0.9 * (0.7 * t).sin())
                * DQuat::from_rotation_x(1.2 + 0.8 * (1.1 * t).sin());
            let w = DVec3::new(
                1.5 * (1.3 * t).cos(),
                0.8 * (0.9 * t).sin(),
                -1.1 * (0.5 * t).cos(),
            );
            let a = DVec3::new(
                -1.9 * (1.3 * t).sin(),
                0.7 * (0.9 * t).cos(),
                0.5 * (0.5 * t).sin(),
            );
            // The sensor's specific force: the centre's (+g up) minus the lever terms.
            let up = orientation.conjugate() * DVec3::Y * GRAVITY_MPS2;
            let force = up - (a.cross(lever) + w.cross(w.cross(lever)));
            let motion = SegmentMotion {
                orientation,
                rate_radps: w,
                accel_radps2: a,
                force_mps2: force,
            };
            fit.update(&motion, DVec3::Y * GRAVITY_MPS2, 0.1, 0.999);
        }
        assert!(
            (fit.estimate_m() - lever).length() < 1e-3,
            "{}",
            fit.estimate_m()
        );
    }
}
