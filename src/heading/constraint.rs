//! The elbow's 2-DOF constraint as measurement equations of the heading filter, with their
//! Jacobians, and the filter's state layout.
//!
//! The forearm relative to the upper arm is `R(j₁, flexion) · C · R(j₂, pronation)`: j₁ fixed in
//! the upper arm, j₂ fixed in the forearm, C constant. Hence the angle between the two axes
//! never changes: with `a = G_ua·j₁` and `b = R_Y(δ)·G_fa·j₂` in the world frame (+Y up),
//! `a · b = c` at all times (orientation constraint), and its time derivative,
//! `(a × b) · (R_Y(δ)·ω_fa − ω_ua) = 0`, says the relative angular velocity lies in the plane
//! of the two axes (angular-rate constraint). δ is the heading (about world +Y) that takes the
//! forearm sensor's earth frame into the upper-arm sensor's.
//!
//! Soft tissue: the upper-arm sensor sits on skin that lags the humerus's axial rotation, so
//! its frame turns against the bone about the humerus's long axis `u` by a slowly varying ε.
//! The flexion axis it sees is then `a = R_u(ε)·G_ua·j₁`: with the humerus vertical that turn is
//! exactly a heading change, so without ε in the model the filter would read the skin as
//! heading. ε is a state: it follows a fraction (the lag, a state too) of the humerus's turns
//! about itself and returns toward the bone in between. Owns the algebra only.

use glam::{DQuat, DVec3};

use super::linalg::Vector;

/// Number of state variables.
pub const STATE_LEN: usize = 9;
/// δ: heading of the forearm's earth frame relative to the upper arm's, rad.
pub const OFFSET: usize = 0;
/// dδ/dt, rad/s.
pub const RATE: usize = 1;
/// Two tangent coordinates of the flexion axis j₁ about upper-arm +Y (toward +X, toward +Z).
pub const FLEXION: usize = 2;
/// Two tangent coordinates of the pronation axis j₂ about forearm +Z (toward +X, toward +Y).
pub const PRONATION: usize = 4;
/// c: cosine of the fixed angle between the two axes (0 = perpendicular).
pub const COSINE: usize = 6;
/// ε: rotation of the upper-arm sensor's skin against the humerus about its long axis, rad.
pub const SKIN: usize = 7;
/// k: the fraction of each turn of the humerus about itself that the skin misses (ε grows by
/// k times the turn the sensor sees), 1.
pub const LAG: usize = 8;

/// A unit axis near a nominal direction, from two tangent coordinates, and its derivatives.
#[derive(Clone, Copy, Debug)]
pub struct TangentAxis {
    /// The unit axis.
    pub axis: DVec3,
    /// ∂axis/∂p for the two coordinates.
    pub d: [DVec3; 2],
}

impl TangentAxis {
    /// `normalize(nominal + p₀·e₀ + p₁·e₁)`.
    fn new(nominal: DVec3, e: [DVec3; 2], p: [f64; 2]) -> Self {
        let v = nominal + e[0] * p[0] + e[1] * p[1];
        let len = v.length();
        let axis = v / len;
        let d = e.map(|ei| (ei - axis * axis.dot(ei)) / len);
        TangentAxis { axis, d }
    }

    /// The flexion axis j₁ (upper-arm frame) of state `x`.
    pub fn flexion(x: &Vector<STATE_LEN>) -> Self {
        Self::new(DVec3::Y, [DVec3::X, DVec3::Z], [x[FLEXION], x[FLEXION + 1]])
    }

    /// The pronation axis j₂ (forearm frame) of state `x`.
    pub fn pronation(x: &Vector<STATE_LEN>) -> Self {
        Self::new(
            DVec3::Z,
            [DVec3::X, DVec3::Y],
            [x[PRONATION], x[PRONATION + 1]],
        )
    }

    /// Angle from the nominal axis, rad.
    pub fn tilt_rad(&self, nominal: DVec3) -> f64 {
        self.axis.angle_between(nominal)
    }
}

/// The pair of segment orientations one measurement sees, both in the world frame (+Y up).
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct Pair {
    /// G_ua.
    pub upper_arm: DQuat,
    /// G_fa, before any heading correction.
    pub forearm: DQuat,
}

/// The world-frame vectors both constraints share, for state `x`.
struct Geometry {
    /// a = R_u(ε)·G_ua·j₁.
    a: DVec3,
    /// ∂a/∂ε = u × a.
    da_skin: DVec3,
    /// b = R_Y(δ)·G_fa·j₂.
    b: DVec3,
    /// ∂a/∂p (flexion coordinates).
    da: [DVec3; 2],
    /// ∂b/∂p (pronation coordinates).
    db: [DVec3; 2],
    /// R_Y(δ).
    turn: DQuat,
}

fn geometry(x: &Vector<STATE_LEN>, pair: &Pair) -> Geometry {
    let j1 = TangentAxis::flexion(x);
    let j2 = TangentAxis::pronation(x);
    let turn = DQuat::from_rotation_y(x[OFFSET]);
    let fa = turn * pair.forearm;
    let u = pair.upper_arm * DVec3::Z;
    let ua = DQuat::from_axis_angle(u, x[SKIN]) * pair.upper_arm;
    let a = ua * j1.axis;
    Geometry {
        a,
        da_skin: u.cross(a),
        b: fa * j2.axis,
        da: j1.d.map(|d| ua * d),
        db: j2.d.map(|d| fa * d),
        turn,
    }
}

/// The two joint axes in the world frame for state `x`: `(a, b) = (G_ua·j₁, R_Y(δ)·G_fa·j₂)`.
pub fn axes_world(x: &Vector<STATE_LEN>, pair: &Pair) -> (DVec3, DVec3) {
    let g = geometry(x, pair);
    (g.a, g.b)
}

/// Orientation constraint: residual `a·b − c` (expected 0) and its gradient in the state.
pub fn orientation(x: &Vector<STATE_LEN>, pair: &Pair) -> (f64, Vector<STATE_LEN>) {
    let g = geometry(x, pair);
    let mut h = [0.0; STATE_LEN];
    h[OFFSET] = g.a.dot(DVec3::Y.cross(g.b));
    h[FLEXION] = g.da[0].dot(g.b);
    h[FLEXION + 1] = g.da[1].dot(g.b);
    h[PRONATION] = g.a.dot(g.db[0]);
    h[PRONATION + 1] = g.a.dot(g.db[1]);
    h[COSINE] = -1.0;
    h[SKIN] = g.da_skin.dot(g.b);
    (g.a.dot(g.b) - x[COSINE], h)
}

/// Angular-rate constraint: residual `(a × b)·(R_Y(δ)·ω_fa − ω_ua)` (rad/s, expected 0) and its
/// gradient. `rates_world` are the two segments' angular velocities in the world frame, the
/// forearm's before heading correction.
pub fn angular_rate(
    x: &Vector<STATE_LEN>,
    pair: &Pair,
    rates_world: [DVec3; 2],
) -> (f64, Vector<STATE_LEN>) {
    let g = geometry(x, pair);
    let w_fa = g.turn * rates_world[1];
    let w = w_fa - rates_world[0];
    let n = g.a.cross(g.b);
    let mut h = [0.0; STATE_LEN];
    h[OFFSET] = g.a.cross(DVec3::Y.cross(g.b)).dot(w) + n.dot(DVec3::Y.cross(w_fa));
    h[FLEXION] = g.da[0].cross(g.b).dot(w);
    h[FLEXION + 1] = g.da[1].cross(g.b).dot(w);
    h[PRONATION] = g.a.cross(g.db[0]).dot(w);
    h[PRONATION + 1] = g.a.cross(g.db[1]).dot(w);
    h[SKIN] = g.da_skin.cross(g.b).dot(w);
    (n.dot(w), h)
}

/// Frozen-joint constraint: while flexion and pronation are still the two segments turn as one
/// body, so the forearm's world rotation, carried into the upper arm's earth frame, must equal
/// the upper arm's: residual `R_Y(δ)·φ_fa − φ_ua` (3-vector) and its gradient in δ (the other
/// states do not enter). `rotations_world` are rotation vectors over a common interval (rad)
/// or angular velocities (rad/s), the forearm's before heading correction. No joint axis is
/// involved, so it holds for a hinge and for any elbow while it does not bend or turn.
pub fn rigid(x: &Vector<STATE_LEN>, rotations_world: [DVec3; 2]) -> (DVec3, DVec3) {
    let turned = DQuat::from_rotation_y(x[OFFSET]) * rotations_world[1];
    (turned - rotations_world[0], DVec3::Y.cross(turned))
}

/// Flexion and pronation rates (rad/s) that best explain the relative angular velocity
/// `R_Y(δ)·ω_fa − ω_ua` as `α̇·a + β̇·b` (least squares; the two axes are not parallel).
pub fn joint_rates(x: &Vector<STATE_LEN>, pair: &Pair, rates_world: [DVec3; 2]) -> [f64; 2] {
    let g = geometry(x, pair);
    let w = g.turn * rates_world[1] - rates_world[0];
    let (wa, wb, ab) = (g.a.dot(w), g.b.dot(w), g.a.dot(g.b));
    let det = 1.0 - ab * ab;
    if det < PARALLEL_AXES_DET {
        return [0.0; 2];
    }
    [(wa - ab * wb) / det, (wb - ab * wa) / det]
}

/// Below this `1 − (a·b)²` the two axes count as parallel (no separate rates).
const PARALLEL_AXES_DET: f64 = 1e-6;

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> Vector<STATE_LEN> {
        [0.3, 0.0, 0.05, -0.08, 0.1, 0.04, 0.07, -0.12, 0.1]
    }

    fn pair() -> Pair {
        Pair {
            upper_arm: DQuat::from_axis_angle(DVec3::new(1.0, 2.0, -0.5).normalize(), 0.9),
            forearm: DQuat::from_axis_angle(DVec3::new(-0.3, 0.4, 1.0).normalize(), 1.7),
        }
    }

    /// Both analytic gradients match central differences.
    #[test]
    fn gradients_match_finite_differences() {
        let rates = [DVec3::new(0.3, -1.2, 0.5), DVec3::new(-0.7, 0.2, 1.1)];
        type Residual<'a> = &'a dyn Fn(&Vector<STATE_LEN>) -> (f64, Vector<STATE_LEN>);
        let residuals: [Residual; 2] = [&|x| orientation(x, &pair()), &|x| {
            angular_rate(x, &pair(), rates)
        }];
        for f in residuals {
            let (_, h) = f(&state());
            for i in 0..STATE_LEN {
                let (mut lo, mut hi) = (state(), state());
                lo[i] -= 1e-6;
                hi[i] += 1e-6;
                let numeric = (f(&hi).0 - f(&lo).0) / 2e-6;
                assert!((numeric - h[i]).abs() < 1e-7, "{i}: {numeric} vs {}", h[i]);
            }
        }
    }

    /// A skin turned by ε about the humerus's long axis is undone exactly by the skin state −ε.
    #[test]
    fn the_skin_state_undoes_a_turn_of_the_upper_arm_sensor_about_the_humerus() {
        let x = state();
        let j1 = TangentAxis::flexion(&x).axis;
        let j2 = TangentAxis::pronation(&x).axis;
        let bone = pair().upper_arm;
        let forearm = DQuat::from_rotation_y(-x[OFFSET])
            * bone
            * DQuat::from_axis_angle(j1, 0.9)
            * DQuat::from_axis_angle(j2, -0.4);
        let eps = 0.2;
        let skin = bone * DQuat::from_rotation_z(eps);
        let x = [x[0], 0.0, x[2], x[3], x[4], x[5], j1.dot(j2), -eps, 0.0];
        let p = Pair {
            upper_arm: skin,
            forearm,
        };
        assert!(orientation(&x, &p).0.abs() < 1e-12);
        let rigid = Pair {
            upper_arm: bone,
            ..p
        };
        let plain = [x[0], 0.0, x[2], x[3], x[4], x[5], x[6], 0.0, 0.0];
        assert!(orientation(&plain, &rigid).0.abs() < 1e-12);
        assert!(
            orientation(&plain, &p).0.abs() > 1e-3,
            "the skin's turn shows without it"
        );
    }

    /// The rigid residual vanishes at the true heading and its gradient matches a difference.
    #[test]
    fn rigid_constraint_matches_a_rotation_of_the_forearm_frame() {
        let w = DVec3::new(0.4, -0.2, 0.9);
        let x = state();
        let w_fa = DQuat::from_rotation_y(-x[OFFSET]) * w;
        let (r, h) = rigid(&x, [w, w_fa]);
        assert!(r.length() < 1e-12);
        let mut hi = x;
        hi[OFFSET] += 1e-6;
        let numeric = (rigid(&hi, [w, w_fa]).0 - r) / 1e-6;
        assert!((numeric - h).length() < 1e-6, "{numeric} vs {h}");
    }

    /// A true 2-DOF joint satisfies both constraints at the true heading, for any angles.
    #[test]
    fn a_two_dof_joint_satisfies_both_constraints() {
        let x = state();
        let j1 = TangentAxis::flexion(&x).axis;
        let j2 = TangentAxis::pronation(&x).axis;
        let c0 = DQuat::from_axis_angle(j1.cross(j2).normalize(), 0.0);
        let upper = pair().upper_arm;
        let joint = |t: f64| {
            upper * DQuat::from_axis_angle(j1, 1.3 * t) * c0 * DQuat::from_axis_angle(j2, -0.8 * t)
        };
        // The constraint's c for this joint is the axes' cosine; the skin sits on the bone.
        let x = [x[0], 0.0, x[2], x[3], x[4], x[5], j1.dot(j2), 0.0, 0.0];
        for t in [0.0, 0.4, 1.1] {
            let fa = DQuat::from_rotation_y(-x[OFFSET]) * joint(t);
            let p = Pair {
                upper_arm: upper,
                forearm: fa,
            };
            assert!(orientation(&x, &p).0.abs() < 1e-12);
            let w_ua = DVec3::ZERO;
            let w_rel = upper * (j1 * 1.3) + joint(t) * (j2 * -0.8);
            let w_fa = DQuat::from_rotation_y(-x[OFFSET]) * w_rel;
            assert!(angular_rate(&x, &p, [w_ua, w_fa]).0.abs() < 1e-12);
            let [flexion, pronation] = joint_rates(&x, &p, [w_ua, w_fa]);
            assert!((flexion - 1.3).abs() < 1e-9 && (pronation + 0.8).abs() < 1e-9);
        }
    }
}
