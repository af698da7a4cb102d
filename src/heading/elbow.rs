//! The live elbow heading filter: an extended Kalman filter on the forearm's heading offset δ,
//! its drift rate, the elbow's two joint axes and their angle (self-calibration), and the
//! upper-arm skin's turn against the humerus with its lag (soft tissue), fed by the 2-DOF
//! constraint of [`super::constraint`]. Causal, time-injected, allocation-free per sample.
//!
//! Soft tissue: the skin under the upper-arm sensor lags the humerus's axial rotation, which
//! turns the flexion axis the sensor sees about the humerus; with the humerus vertical that is
//! exactly a heading change. The skin's turn is a state that grows by the lag (a state too)
//! times each turn of the humerus about itself: the caller's humeral rotation against the
//! thorax when given ([`ElbowHeading::update_with_humeral_rotation`]), otherwise the upper-arm
//! sensor's own turns, which also carry the trunk's and the arm's path (so then it also
//! returns toward the bone over `skin_memory_s`). The skin's tilt across the humerus (muscle
//! bulge) is measurement noise.
//!
//! Owns the filter state and its bookkeeping (decimation, rest, status). Must not touch
//! calibration, the pipeline or the UI.

use glam::{DQuat, DVec3};

use super::average::{IntervalMean, Mean};
use super::constraint::{
    self, COSINE, FLEXION, LAG, OFFSET, PRONATION, Pair, RATE, SKIN, STATE_LEN,
};
use super::linalg::{self, Matrix, Vector};
use super::process;
use super::{Correction, ElbowHeadingStatus, ElbowInput, Settings};
use crate::kinematics::wrap_pi;

/// Orientation pairs kept for angular rates from quaternions alone (one per update): rates
/// are differenced over this many update intervals (0.5 s by default), which keeps the
/// orientation noise of a 100 Hz stream well below the rest and joint-motion thresholds.
const RATE_RING: usize = 10;
/// δ learns from a measurement only when the measurement's sensitivity to δ is at least this
/// fraction of its largest possible value (orientation constraint: 1 with both axes horizontal
/// and perpendicular; rate constraint: relative to the segments' angular speed). Below it δ is
/// nearly unobservable and the linearisation would let axis errors move it. Such updates are
/// also what the status calls "real".
const MIN_OFFSET_SENSITIVITY: f64 = 0.2;
/// Root-mean-square joint motion assumed while the joint counts as frozen, as a fraction of
/// `Settings::rigid_joint_dps` (rates below the limit are mostly well below it).
const RIGID_ALLOWANCE: f64 = 0.5;
/// A gap between inputs longer than this restarts the averaging and the rate ring, s.
const MAX_GAP_S: f64 = 2.0;
/// An interval is complete when its samples span this fraction of the update interval (so
/// that sample times rounded down do not delay the update by a whole sample).
const INTERVAL_SLACK: f64 = 0.999;

/// One forward step, kept for the offline smoother: the state predicted to this update
/// (including any rebase since the previous step) and the state after it.
#[derive(Clone, Copy, Debug)]
pub(super) struct Step {
    /// Time of the update, s.
    pub t_s: f64,
    /// Time since the previous step, s (0 for the first).
    pub dt_s: f64,
    /// The skin state's decay factor over `dt_s` (its transition), 1.
    pub skin_decay: f64,
    /// The humerus's turn about itself over `dt_s`, rad: the skin grows by the lag times it.
    pub axial_turn_rad: f64,
    /// Predicted state and covariance.
    pub x_prior: Vector<STATE_LEN>,
    /// Predicted covariance.
    pub p_prior: Matrix<STATE_LEN>,
    /// State after the measurements.
    pub x_post: Vector<STATE_LEN>,
    /// Covariance after the measurements.
    pub p_post: Matrix<STATE_LEN>,
}

/// The live estimator. See the module docs and [`super`] for the caller's contract.
/// Its state serialises (without the smoother's recording), so a recording can seed a replay.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ElbowHeading {
    settings: Settings,
    x: Vector<STATE_LEN>,
    p: Matrix<STATE_LEN>,
    /// Time of `x`, s; `None` before the first input since a reset.
    t_state_s: Option<f64>,
    /// Latest input time, s.
    t_input_s: Option<f64>,
    /// Recent (t, pair) at update instants, oldest first, for rates from quaternions.
    ring: [Option<(f64, Pair)>; RATE_RING],
    at_rest: bool,
    #[serde(with = "crate::fusion::nonfinite")]
    last_rest_update_s: f64,
    last_real_update_s: Option<f64>,
    /// Samples since the last update, averaged into the next one.
    pending: IntervalMean,
    /// The humerus's axial rotation against the thorax given with the latest sample, rad.
    #[serde(default)]
    humeral_rotation_rad: Option<f64>,
    /// The same at the last update, rad.
    #[serde(default)]
    humeral_rotation_at_step_rad: Option<f64>,
    #[serde(skip)]
    recorder: Option<Vec<Step>>,
}

impl ElbowHeading {
    /// A filter with `settings`, in its just-calibrated state.
    pub fn new(settings: Settings) -> Self {
        ElbowHeading {
            settings,
            x: [0.0; STATE_LEN],
            p: prior_covariance(&settings),
            t_state_s: None,
            t_input_s: None,
            ring: [None; RATE_RING],
            at_rest: false,
            last_rest_update_s: f64::NEG_INFINITY,
            last_real_update_s: None,
            pending: IntervalMean::default(),
            humeral_rotation_rad: None,
            humeral_rotation_at_step_rad: None,
            recorder: None,
        }
    }

    /// The settings in force.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Forget everything (a new calibration: new mountings, so new axes too).
    pub fn reset(&mut self) {
        let recorder = self.recorder.take();
        *self = ElbowHeading::new(self.settings);
        self.recorder = recorder.map(|_| Vec::new());
    }

    /// Start again from a prior on the axes (the offline smoother's second pass): state `x`
    /// and covariance `p` for the axis and cosine entries; δ and its rate keep their
    /// just-calibrated prior.
    pub(super) fn seed_axes(&mut self, x: &Vector<STATE_LEN>, p: &Matrix<STATE_LEN>) {
        for i in FLEXION..=COSINE {
            self.x[i] = x[i];
            self.p[i][FLEXION..=COSINE].copy_from_slice(&p[i][FLEXION..=COSINE]);
        }
    }

    /// The headings changed but the mountings did not (a heading reset or its undo): the
    /// forearm's world frame turned by `delta_rad` about +Y relative to the upper arm's
    /// (`forearm heading change − upper-arm heading change`). The estimate follows, so the
    /// corrected forearm does not move; axes and confidence are kept.
    pub fn rebase(&mut self, delta_rad: f64) {
        if delta_rad.is_finite() {
            self.x[OFFSET] += delta_rad;
            // The world frames just turned: old orientations would read as a fast rotation.
            self.ring = [None; RATE_RING];
        }
    }

    /// Keep every forward step for [`super::ElbowHeadingTrack`]'s smoother.
    pub(super) fn record(&mut self) {
        self.recorder = Some(Vec::new());
    }

    /// The recorded steps (empty unless recording).
    pub(super) fn steps(&self) -> &[Step] {
        self.recorder.as_deref().unwrap_or(&[])
    }

    /// Take one sample pair at time `t_s` (s, any epoch, non-decreasing). Samples are averaged
    /// over `Settings::update_interval_s` and the filter updates once per interval, at the
    /// samples' mean time; non-finite input and time going backwards are ignored.
    pub fn update(&mut self, t_s: f64, input: &ElbowInput) {
        self.update_with_humeral_rotation(t_s, input, None);
    }

    /// [`Self::update`], also given the humerus's axial rotation against the thorax
    /// (`shoulder_rotation` with the shoulder's heading corrected, rad) when the caller has it:
    /// the skin's lag follows it instead of the upper-arm sensor's own turns (which also carry
    /// the trunk's turns and the path the arm took).
    pub fn update_with_humeral_rotation(
        &mut self,
        t_s: f64,
        input: &ElbowInput,
        humeral_rotation_rad: Option<f64>,
    ) {
        let pair = Pair {
            upper_arm: input.upper_arm,
            forearm: input.forearm,
        };
        if !t_s.is_finite() || !pair.upper_arm.is_finite() || !pair.forearm.is_finite() {
            return;
        }
        if let Some(last) = self.t_input_s {
            if t_s < last {
                return;
            }
            if t_s - last > MAX_GAP_S {
                self.pending.clear();
                self.ring = [None; RATE_RING];
            }
        }
        self.t_input_s = Some(t_s);
        self.humeral_rotation_rad = humeral_rotation_rad.filter(|r| r.is_finite());
        let rates = input
            .rates_segment_radps
            .filter(|g| g.iter().all(|w| w.is_finite()));
        self.pending.push(t_s, &pair, rates);
        let due = self.t_state_s.is_none()
            || self.pending.span_s() >= self.settings.update_interval_s * INTERVAL_SLACK;
        if due {
            if let Some(mean) = self.pending.take() {
                self.step(&mean);
            }
        }
    }

    /// One filter step at the mean of an interval's samples.
    fn step(&mut self, mean: &Mean) {
        let t_s = mean.t_s;
        let dt = self.t_state_s.map_or(0.0, |t| (t_s - t).max(0.0));
        let (skin_decay, axial_turn_rad) = self.predict(dt, &mean.pair);
        let (x_prior, p_prior) = (self.x, self.p);
        let rates = self.rates_world(t_s, &mean.pair, mean.rates_segment_radps);
        self.measure(t_s, &mean.pair, rates);
        self.push_ring(t_s, mean.pair);
        self.humeral_rotation_at_step_rad = self.humeral_rotation_rad;
        self.t_state_s = Some(t_s);
        if let Some(rec) = self.recorder.as_mut() {
            rec.push(Step {
                t_s,
                dt_s: dt,
                skin_decay,
                axial_turn_rad,
                x_prior,
                p_prior,
                x_post: self.x,
                p_post: self.p,
            });
        }
    }

    /// The heading correction for the latest input time: δ extrapolated along its rate.
    pub fn correction(&self) -> Correction {
        let ahead = match (self.t_state_s, self.t_input_s) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        };
        Correction {
            offset_rad: self.x[OFFSET] + self.x[RATE] * ahead,
            sigma_rad: self.p[OFFSET][OFFSET].max(0.0).sqrt(),
        }
    }

    /// `R_Y(δ)`: multiply the forearm's segment orientation by it, on the left, before
    /// kinematics (`G_fa ← R_Y(δ) · G_fa`).
    pub fn forearm_correction(&self) -> DQuat {
        self.correction().rotation()
    }

    /// What the filter pane shows.
    pub fn status(&self) -> ElbowHeadingStatus {
        let c = self.correction();
        let j1 = constraint::TangentAxis::flexion(&self.x);
        let j2 = constraint::TangentAxis::pronation(&self.x);
        let sigma_deg = c.sigma_rad.to_degrees();
        ElbowHeadingStatus {
            active: self.t_state_s.is_some(),
            offset_deg: c.offset_rad.to_degrees(),
            sigma_deg,
            drift_rate_deg_per_min: self.x[RATE].to_degrees() * 60.0,
            needs_motion: sigma_deg > self.settings.needs_motion_sigma_deg,
            at_rest: self.at_rest,
            last_update_age_s: self
                .last_real_update_s
                .zip(self.t_input_s)
                .map(|(u, now)| now - u),
            flexion_axis_tilt_deg: j1.tilt_rad(DVec3::Y).to_degrees(),
            pronation_axis_tilt_deg: j2.tilt_rad(DVec3::Z).to_degrees(),
            axes_angle_deg: self.x[COSINE].clamp(-1.0, 1.0).acos().to_degrees(),
        }
    }

    /// Time update over `dt` s to the orientations `pair`: δ moves along its rate; the axes
    /// random-walk; the skin state decays toward the bone and grows by the lag times the
    /// humerus's turn about itself since the last update. Returns the skin's decay factor and
    /// that turn (the transition's entries).
    fn predict(&mut self, dt: f64, pair: &Pair) -> (f64, f64) {
        if dt <= 0.0 {
            return (1.0, 0.0);
        }
        let s = &self.settings;
        let (decay, turn) = match (self.humeral_rotation_rad, self.humeral_rotation_at_step_rad) {
            // The lag of a known rotation: the skin follows it, no return needed.
            (Some(now), Some(then)) => (1.0, wrap_pi(now - then)),
            _ => (
                (-dt / s.skin_memory_s.max(1e-3)).exp(),
                self.axial_turn_rad(pair),
            ),
        };
        self.x[OFFSET] += self.x[RATE] * dt;
        self.x[SKIN] = decay * self.x[SKIN] + turn * self.x[LAG];
        let mut f: Matrix<STATE_LEN> = linalg::identity();
        f[OFFSET][RATE] = dt;
        f[SKIN][SKIN] = decay;
        f[SKIN][LAG] = turn;
        let mut p = linalg::mul(&linalg::mul(&f, &self.p), &linalg::transpose(&f));
        process::add_drift_noise(
            &mut p,
            [OFFSET, RATE],
            dt,
            s.offset_walk_deg_per_sqrt_min,
            s.rate_walk_deg_per_min_per_sqrt_min,
        );
        let q_axis = process::per_sqrt_min(s.axis_walk_deg_per_sqrt_min);
        for (i, row) in p.iter_mut().enumerate().take(COSINE + 1).skip(FLEXION) {
            row[i] += q_axis * q_axis * dt;
        }
        p[SKIN][SKIN] += (s.skin_turn_noise * turn).powi(2);
        self.p = p;
        (decay, turn)
    }

    /// How far the humerus turned about its own long axis since the last update, rad (0
    /// without one).
    fn axial_turn_rad(&self, pair: &Pair) -> f64 {
        let Some((_, last)) = self.ring[RATE_RING - 1] else {
            return 0.0;
        };
        let mut d = pair.upper_arm * last.upper_arm.conjugate();
        if d.w < 0.0 {
            d = -d;
        }
        d.to_scaled_axis().dot(pair.upper_arm * DVec3::Z)
    }

    /// World-frame angular velocities of both segments: from the gyros when given, else from
    /// the orientation change over the rate ring. `None` until there is history.
    fn rates_world(&self, t_s: f64, pair: &Pair, gyro: Option<[DVec3; 2]>) -> Option<Rates> {
        if let Some([wu, wf]) = gyro.filter(|g| g.iter().all(|w| w.is_finite())) {
            return Some(Rates {
                world: [pair.upper_arm * wu, pair.forearm * wf],
                from_gyro: true,
            });
        }
        let (t0, old) = self.ring.iter().flatten().next()?;
        let dt = t_s - t0;
        (dt > 0.0).then(|| Rates {
            world: [
                world_rate(old.upper_arm, pair.upper_arm, dt),
                world_rate(old.forearm, pair.forearm, dt),
            ],
            from_gyro: false,
        })
    }

    /// The frozen-joint update (flexion and pronation below `Settings::rigid_joint_dps`): both
    /// segments must turn about one world axis; a heading error turns the forearm's about the
    /// vertical. Learns δ (and its rate) only. With gyros it compares angular velocities,
    /// otherwise the rotations over the rate ring. Returns true when it was informative.
    fn rigid_update(&mut self, t_s: f64, pair: &Pair, rates: Rates) -> bool {
        let s = self.settings;
        let limit = s.rigid_joint_dps.to_radians();
        // Per component: the sensors' noise (of a gyro, or of a rotation over the ring) and
        // the joint motion still allowed below the limit (its RMS, half the limit).
        let allowed = RIGID_ALLOWANCE * limit;
        // The skin may miss part of the humerus's own axial turn.
        let axial = |w: DVec3| s.skin_axial_lag * w.dot(pair.upper_arm * DVec3::Z).abs();
        let (rotations, sigma) = if rates.from_gyro {
            let sigma = s.gyro_noise_dps.to_radians().hypot(allowed);
            (rates.world, sigma.hypot(axial(rates.world[0])))
        } else {
            let Some((t0, _)) = self.ring.iter().flatten().next() else {
                return false;
            };
            let dt = t_s - t0;
            let noise = std::f64::consts::SQRT_2 * s.orientation_noise_deg.to_radians();
            let rotations = rates.world.map(|w| w * dt);
            let sigma = noise.hypot(allowed * dt).hypot(axial(rotations[0]));
            (rotations, sigma)
        };
        let (residual, gradient) = constraint::rigid(&self.x, rotations);
        let mut learn = [false; STATE_LEN];
        learn[OFFSET] = true;
        learn[RATE] = true;
        for i in 0..3 {
            let mut h = [0.0; STATE_LEN];
            h[OFFSET] = gradient[i];
            self.scalar_update(residual[i], &h, sigma * sigma, &learn);
        }
        self.informative(gradient.length(), sigma)
    }

    /// True when a measurement with this sensitivity to δ and noise tells at least as much
    /// about δ as the orientation constraint at `MIN_OFFSET_SENSITIVITY`.
    fn informative(&self, sensitivity: f64, sigma: f64) -> bool {
        let reference = self.settings.orientation_noise_deg.to_radians();
        sensitivity * reference >= MIN_OFFSET_SENSITIVITY * sigma
    }

    fn push_ring(&mut self, t_s: f64, pair: Pair) {
        self.ring.rotate_left(1);
        self.ring[RATE_RING - 1] = Some((t_s, pair));
    }

    /// Measurement updates at `t_s`: the orientation constraint (thinned at rest); while the
    /// joint moves, the angular-rate constraint (with gyros); while it is frozen, the rigid
    /// constraint. Which axis states learn: [`Self::learnable`].
    fn measure(&mut self, t_s: f64, pair: &Pair, rates: Option<Rates>) {
        let s = self.settings;
        let rest_limit = s.rest_rate_dps.to_radians();
        let speeds = rates.map(|r| r.world.map(DVec3::length));
        self.at_rest = speeds.is_some_and(|v| v.iter().all(|w| *w < rest_limit));
        if self.at_rest && t_s - self.last_rest_update_s < s.rest_update_interval_s {
            return;
        }
        if self.at_rest {
            self.last_rest_update_s = t_s;
        }
        let joint = rates.map(|r| constraint::joint_rates(&self.x, pair, r.world));
        let frozen_limit = s.rigid_joint_dps.to_radians();
        let frozen = joint.is_some_and(|j| j.iter().all(|w| w.abs() < frozen_limit));
        let mut real = self.two_dof_updates(pair, rates, joint, frozen);
        if let Some(r) = rates.filter(|_| frozen && !self.at_rest) {
            real |= self.rigid_update(t_s, pair, r);
        }
        if real && !self.at_rest {
            self.last_real_update_s = Some(t_s);
        }
    }

    /// The orientation and (with gyros, while the joint moves) angular-rate constraints. δ
    /// learns from them only when the measurement is sensitive to it. Returns true when one
    /// was informative about δ.
    fn two_dof_updates(
        &mut self,
        pair: &Pair,
        rates: Option<Rates>,
        joint: Option<[f64; 2]>,
        frozen: bool,
    ) -> bool {
        let s = self.settings;
        let speeds = rates.map(|r| r.world.map(DVec3::length));
        let mut learn = self.learnable(joint);
        let skew = speeds.map_or(0.0, |v| (v[0] + v[1]) * s.timing_skew_s);
        let sigma = s.orientation_noise_deg.to_radians().hypot(skew);
        let skin = SkinExposure::new(&self.x, pair);
        let (residual, h) = constraint::orientation(&self.x, pair);
        let sensitive = h[OFFSET].abs() >= MIN_OFFSET_SENSITIVITY;
        learn[OFFSET] = sensitive;
        learn[RATE] = sensitive;
        let variance = sigma * sigma + skin.orientation_variance(&s);
        let real = self.scalar_update(residual, &h, variance, &learn) && sensitive;
        let Some(r) = rates.filter(|r| r.from_gyro && !self.at_rest && !frozen) else {
            return real;
        };
        let (residual, h) = constraint::angular_rate(&self.x, pair, r.world);
        let speed = speeds.map_or(0.0, |v| v[0].max(v[1]));
        learn[OFFSET] = h[OFFSET].abs() >= MIN_OFFSET_SENSITIVITY * speed;
        learn[RATE] = learn[OFFSET];
        let spread = speeds.map_or(0.0, |v| v[0] + v[1]) * s.gyro_relative_noise;
        let sigma = s.gyro_noise_dps.to_radians().hypot(spread);
        let variance = sigma * sigma + skin.rate_variance(&s, r.world[0]);
        self.scalar_update(residual, &h, variance, &learn);
        real
    }

    /// Which axis states an update may change (δ and its rate are decided per measurement).
    /// An axis is only observable while the joint turns about it: with flexion (pronation)
    /// still, the data fix only the axis's component along the other one, and the EKF's
    /// linearisation would let noise walk the rest of it, and δ with it (their product enters
    /// the constraint). So the flexion axis learns only while flexion moves, the pronation axis
    /// only while pronation moves, the axes' cosine while either does (Schmidt–Kalman: the
    /// others are considered, not updated). `joint` are the flexion and pronation rates.
    fn learnable(&self, joint: Option<[f64; 2]>) -> [bool; STATE_LEN] {
        let mut learn = [false; STATE_LEN];
        let Some(rates) = joint else {
            return learn;
        };
        let limit = self.settings.joint_motion_dps.to_radians();
        let moving = rates.iter().any(|w| w.abs() >= limit);
        for l in learn.iter_mut().take(COSINE + 1).skip(FLEXION) {
            *l = moving;
        }
        // The skin state is bounded by its own prior (it returns toward the bone): it may
        // learn whenever the joint is seen.
        learn[SKIN] = true;
        learn[LAG] = true;
        learn
    }

    /// One scalar EKF update with innovation `residual` (measured − predicted is −residual),
    /// gradient `h` and noise variance `r`. The innovation is clipped at
    /// `Settings::innovation_gate_sigma`, and the whole correction is scaled so δ moves by at
    /// most `Settings::max_step_sigma` of its standard deviation. States not in `learn` keep
    /// their value (zero gain; the covariance update is the general one for any gain).
    /// Returns false when rejected.
    fn scalar_update(
        &mut self,
        residual: f64,
        h: &Vector<STATE_LEN>,
        r: f64,
        learn: &[bool; STATE_LEN],
    ) -> bool {
        let ph = linalg::mul_vec(&self.p, h);
        let s = linalg::dot(h, &ph) + r;
        if !(s.is_finite() && s > 0.0 && residual.is_finite()) {
            return false;
        }
        let gain: Vector<STATE_LEN> =
            std::array::from_fn(|i| if learn[i] { ph[i] / s } else { 0.0 });
        let gate = self.settings.innovation_gate_sigma * s.sqrt();
        let innovation = (-residual).clamp(-gate, gate);
        let mut dx: Vector<STATE_LEN> = std::array::from_fn(|i| gain[i] * innovation);
        let max_step = self.settings.max_step_sigma * self.p[OFFSET][OFFSET].max(0.0).sqrt();
        if dx[OFFSET].abs() > max_step {
            let k = max_step / dx[OFFSET].abs();
            dx.iter_mut().for_each(|d| *d *= k);
        }
        for (x, d) in self.x.iter_mut().zip(dx) {
            *x += d;
        }
        // P − K·(PH)ᵀ − (PH)·Kᵀ + S·K·Kᵀ (= P − PH·PHᵀ/S when nothing is held).
        for i in 0..STATE_LEN {
            for j in 0..STATE_LEN {
                self.p[i][j] += -gain[i] * ph[j] - ph[i] * gain[j] + s * gain[i] * gain[j];
            }
            self.p[i][i] = self.p[i][i].max(MIN_VARIANCE);
        }
        linalg::symmetrise(&mut self.p);
        true
    }
}

/// How a rotation of the upper-arm sensor's skin against the humerus enters the 2-DOF
/// constraints: a small skin rotation ε (world frame) turns the flexion axis `a` into
/// `a + ε × a`, changing both constraints by `ε · n` with `n = a × b`. The part of `n` along
/// the humerus's long axis `u` meets the skin's turn (a state for the orientation constraint,
/// noise for the rate constraint; nothing with the elbow straight), the rest its tilt.
struct SkinExposure {
    /// `u · n`.
    along: f64,
    /// `|n|² − (u · n)²`.
    across_sq: f64,
    /// `u`, world frame.
    long_axis: DVec3,
}

impl SkinExposure {
    fn new(x: &Vector<STATE_LEN>, pair: &Pair) -> Self {
        let (a, b) = constraint::axes_world(x, pair);
        let n = a.cross(b);
        let u = pair.upper_arm * DVec3::Z;
        let along = u.dot(n);
        SkinExposure {
            along,
            across_sq: (n.length_squared() - along * along).max(0.0),
            long_axis: u,
        }
    }

    /// Variance the skin's tilt adds to the orientation constraint (its turn about the
    /// humerus is the skin state), 1.
    fn orientation_variance(&self, s: &Settings) -> f64 {
        s.skin_tilt_deg.to_radians().powi(2) * self.across_sq
    }

    /// Variance the skin's axial lag adds to the angular-rate constraint, given the upper
    /// arm's world angular velocity, (rad/s)².
    fn rate_variance(&self, s: &Settings, upper_arm_world: DVec3) -> f64 {
        let axial = s.skin_axial_lag * upper_arm_world.dot(self.long_axis);
        (axial * self.along).powi(2)
    }
}

/// Floor on every variance, so no state becomes perfectly known (rad², or its square unit).
const MIN_VARIANCE: f64 = 1e-14;

/// Both segments' angular velocities in the world frame, rad/s.
#[derive(Clone, Copy, Debug)]
struct Rates {
    world: [DVec3; 2],
    from_gyro: bool,
}

/// World-frame angular velocity that turns `from` into `to` in `dt` s.
fn world_rate(from: DQuat, to: DQuat, dt: f64) -> DVec3 {
    let mut d = to * from.conjugate();
    if d.w < 0.0 {
        d = -d;
    }
    d.to_scaled_axis() / dt
}

/// The just-calibrated covariance: δ, its rate, the axes' tilts and their cosine.
fn prior_covariance(s: &Settings) -> Matrix<STATE_LEN> {
    let tilt = s.axis_tilt_sigma_deg.to_radians().tan();
    let mut d = [0.0; STATE_LEN];
    d[OFFSET] = s.initial_offset_sigma_deg.to_radians().powi(2);
    d[RATE] = (s.initial_rate_sigma_deg_per_min.to_radians() / 60.0).powi(2);
    d[FLEXION..PRONATION + 2].fill(tilt * tilt);
    d[COSINE] = s.axis_cosine_sigma.powi(2);
    // Calibration poses hold the humerus unturned: the skin starts on the bone (d[SKIN] = 0).
    d[LAG] = s.skin_axial_lag.powi(2);
    linalg::diagonal(&d)
}

#[cfg(test)]
mod tests {
    use super::super::synthetic::{arm, input, offset};
    use super::*;

    /// Feed `[t0, t1)` at 100 Hz; returns the largest step of the output relative to σ.
    fn run(f: &mut ElbowHeading, t0: f64, t1: f64, gyro: bool, pronate: bool, still: bool) -> f64 {
        let mut worst: f64 = 0.0;
        let mut last = f.correction();
        let n = ((t1 - t0) * 100.0).round() as usize;
        for k in 0..n {
            let t = t0 + k as f64 / 100.0;
            f.update(t, &input(t, gyro, pronate, still));
            let c = f.correction();
            worst = worst.max((c.offset_rad - last.offset_rad).abs() / last.sigma_rad);
            last = c;
        }
        worst
    }

    fn error_deg(f: &ElbowHeading, t: f64) -> f64 {
        (f.correction().offset_rad - offset(t)).to_degrees()
    }

    #[test]
    fn converges_within_seconds_with_or_without_gyros() {
        for gyro in [true, false] {
            let mut f = ElbowHeading::new(Settings::DEFAULT);
            assert!(f.status().needs_motion && !f.status().active);
            // From a 6° calibration error (and 6 °/min drift, tilted axes): within 2° in 10 s.
            let mut jump = run(&mut f, 0.0, 10.0, gyro, true, false);
            let (e, s) = (error_deg(&f, 10.0), f.status());
            assert!(
                e.abs() < 2.0 && e.abs() < 2.0 * s.sigma_deg,
                "gyro {gyro}: {e} {s:?}"
            );
            jump = jump.max(run(&mut f, 10.0, 25.0, gyro, true, false));
            // σ allows for the skin's possible lag as the synthetic humerus turns about itself.
            let (e, s) = (error_deg(&f, 25.0), f.status());
            assert!(e.abs() < 0.5 && s.sigma_deg < 0.6, "gyro {gyro}: {e} {s:?}");
            assert!(!s.needs_motion, "{s:?}");
            assert!(s.last_update_age_s.is_some_and(|a| a < 0.2), "{s:?}");
            assert!(
                jump <= Settings::DEFAULT.max_step_sigma + 1e-9,
                "step {jump} σ"
            );
        }
    }

    #[test]
    fn learns_the_tilted_axes() {
        let mut f = ElbowHeading::new(Settings::DEFAULT);
        run(&mut f, 0.0, 60.0, true, true, false);
        let s = f.status();
        let j1 = DQuat::from_rotation_x(0.1) * DQuat::from_rotation_z(0.05) * DVec3::Y;
        let j2 = DQuat::from_rotation_x(-0.06) * DQuat::from_rotation_y(0.08) * DVec3::Z;
        let want = [j1.angle_between(DVec3::Y), j2.angle_between(DVec3::Z)].map(f64::to_degrees);
        assert!(
            (s.flexion_axis_tilt_deg - want[0]).abs() < 0.5,
            "{s:?} vs {want:?}"
        );
        assert!(
            (s.pronation_axis_tilt_deg - want[1]).abs() < 0.5,
            "{s:?} vs {want:?}"
        );
        assert!(
            (s.axes_angle_deg - j1.angle_between(j2).to_degrees()).abs() < 0.5,
            "{s:?}"
        );
    }

    #[test]
    fn holds_through_rest_and_pure_flexion() {
        let mut f = ElbowHeading::new(Settings::DEFAULT);
        run(&mut f, 0.0, 40.0, false, true, false);
        let jump = run(&mut f, 40.0, 70.0, false, true, true);
        let s = f.status();
        assert!(
            s.at_rest && s.last_update_age_s.is_some_and(|a| a > 25.0),
            "{s:?}"
        );
        assert!(
            error_deg(&f, 70.0).abs() < 1.0,
            "after rest: {}",
            error_deg(&f, 70.0)
        );
        assert!(jump <= 1.0, "rest step {jump} σ");
        let jump = run(&mut f, 70.0, 130.0, false, false, false);
        assert!(
            error_deg(&f, 130.0).abs() < 1.0,
            "after flexion: {}",
            error_deg(&f, 130.0)
        );
        assert!(jump <= 1.0, "flexion step {jump} σ");
    }

    #[test]
    fn rebase_moves_the_offset_and_reset_forgets() {
        let mut f = ElbowHeading::new(Settings::DEFAULT);
        run(&mut f, 0.0, 10.0, true, true, false);
        let before = f.correction();
        f.rebase(0.25);
        let after = f.correction();
        assert!((after.offset_rad - before.offset_rad - 0.25).abs() < 1e-12);
        assert_eq!(after.sigma_rad, before.sigma_rad);
        f.reset();
        assert_eq!(f.correction().offset_rad, 0.0);
        assert!(!f.status().active);
    }

    #[test]
    fn ignores_bad_input_and_time_going_back() {
        let mut f = ElbowHeading::new(Settings::DEFAULT);
        run(&mut f, 0.0, 5.0, true, true, false);
        let before = f.correction();
        let nan = ElbowInput {
            upper_arm: DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0),
            forearm: DQuat::IDENTITY,
            rates_segment_radps: None,
        };
        f.update(6.0, &nan);
        let (ua, fa, _) = arm(1.0, true, false);
        let old = ElbowInput {
            upper_arm: ua,
            forearm: fa,
            rates_segment_radps: None,
        };
        f.update(1.0, &old);
        assert_eq!(f.correction(), before);
    }
}
