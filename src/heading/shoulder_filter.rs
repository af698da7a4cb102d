//! The live shoulder heading filter: a Kalman filter on the upper arm's heading offset δ against
//! the torso and its drift rate, fed by the rigid and joint-centre constraints and the
//! range-of-motion prior of [`super::shoulder_constraint`]. Causal, time-injected,
//! allocation-free per sample.
//!
//! Owns the filter state and its bookkeeping (averaging, the window of past updates, rest,
//! status). Must not touch calibration, the pipeline or the UI.

use std::collections::VecDeque;

use glam::{DQuat, DVec3, DVec4};

use super::Correction;
use super::linalg::{self, Matrix, Vector};
use super::process;
use super::shoulder_centre::{LeverFit, SegmentMotion};
use super::shoulder_constraint::{self as constraint, Ranges, horizontal};
use super::shoulder_settings::{
    ShoulderHeadingStatus, ShoulderInput, ShoulderMeasurement, ShoulderSettings,
    ShoulderUpdateCounts,
};
use crate::kinematics::{BodyModel, rotation_angle};

/// Number of state variables: δ and its rate.
pub(super) const STATE_LEN: usize = 2;
/// δ: heading of the upper arm's earth frame relative to the torso's, rad.
pub(super) const OFFSET: usize = 0;
/// dδ/dt, rad/s.
pub(super) const RATE: usize = 1;

/// Past updates kept: the longest rigid window (`rigid_window_max_s`, 4 s by default) at the
/// default update interval, with room to spare; the joint-centre constraint needs two.
const HISTORY: usize = 96;
/// The rigid constraint checks the shoulder's stillness at every this many past updates.
const STILL_CHECK_STRIDE: usize = 2;
/// The δ uncertainty allowed for in the stillness check, standard deviations.
const STILL_HEADING_SIGMAS: f64 = 3.0;
/// A measurement teaches δ only when its sensitivity to δ is at least this many times its
/// noise (below it the gradient is mostly noise itself: the rest lock).
const MIN_SIGNAL_TO_NOISE: f64 = 2.0;
/// Each noise term of a rigid window is shared by two windows (its start and its end): the
/// measurement variance is multiplied by this so the information is not counted twice.
const RIGID_REUSE: f64 = 2.0;
/// Span over which rates are differenced from orientations for the rest check, s.
const RATE_SPAN_S: f64 = 0.5;
/// A gap between inputs longer than this restarts the averaging and the history, s.
const MAX_GAP_S: f64 = 2.0;
/// An interval is complete when its samples span this fraction of the update interval.
const INTERVAL_SLACK: f64 = 0.999;
/// Range-of-motion violations whose gradient in δ is below this are not used (the angle hardly
/// depends on the heading there), 1.
const MIN_ROM_GRADIENT: f64 = 0.2;
/// Floor on every variance, so no state becomes perfectly known.
const MIN_VARIANCE: f64 = 1e-14;

/// One update's mean input.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct Snapshot {
    t_s: f64,
    torso: DQuat,
    upper_arm: DQuat,
    rates: Option<[DVec3; 2]>,
    accel: Option<[DVec3; 2]>,
}

/// Running sums over one update interval (sign-aligned quaternions).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
struct Accumulator {
    count: u32,
    rate_count: u32,
    accel_count: u32,
    t_first_s: f64,
    t_last_s: f64,
    t_sum_s: f64,
    torso: DVec4,
    upper_arm: DVec4,
    rates: [DVec3; 2],
    accel: [DVec3; 2],
}

impl Accumulator {
    fn push(&mut self, t_s: f64, input: &ShoulderInput) {
        let align = |sum: DVec4, q: DQuat| {
            let v = DVec4::from(q.to_array());
            if sum.dot(v) < 0.0 { -v } else { v }
        };
        if self.count == 0 {
            *self = Accumulator {
                t_first_s: t_s,
                ..Accumulator::default()
            };
        }
        self.torso += align(self.torso, input.torso);
        self.upper_arm += align(self.upper_arm, input.upper_arm);
        if let Some([a, b]) = input.rates_segment_radps {
            self.rates = [self.rates[0] + a, self.rates[1] + b];
            self.rate_count += 1;
            if let Some([c, d]) = input.accel_segment_mps2 {
                self.accel = [self.accel[0] + c, self.accel[1] + d];
                self.accel_count += 1;
            }
        }
        self.count += 1;
        self.t_sum_s += t_s;
        self.t_last_s = t_s;
    }

    fn span_s(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.t_last_s - self.t_first_s
        }
    }

    fn take(&mut self) -> Option<Snapshot> {
        let n = self.count;
        if n == 0 {
            return None;
        }
        let quat = |v: DVec4| DQuat::from_array(v.to_array()).normalize();
        let k = 1.0 / f64::from(n);
        let rates = (self.rate_count == n).then(|| self.rates.map(|r| r * k));
        let snapshot = Snapshot {
            t_s: self.t_sum_s * k,
            torso: quat(self.torso),
            upper_arm: quat(self.upper_arm),
            rates,
            accel: (rates.is_some() && self.accel_count == n).then(|| self.accel.map(|a| a * k)),
        };
        *self = Accumulator::default();
        Some(snapshot)
    }
}

/// One forward step, kept for the offline smoother.
#[derive(Clone, Copy, Debug)]
pub(super) struct Step {
    /// Time of the update, s.
    pub t_s: f64,
    /// Time since the previous step, s (0 for the first).
    pub dt_s: f64,
    /// Predicted state (including any rebase since the previous step).
    pub x_prior: Vector<STATE_LEN>,
    /// Predicted covariance.
    pub p_prior: Matrix<STATE_LEN>,
    /// State after the measurements.
    pub x_post: Vector<STATE_LEN>,
    /// Covariance after the measurements.
    pub p_post: Matrix<STATE_LEN>,
}

/// The live estimator. See the module docs and [`super`] for the caller's contract. Its state
/// serialises (without the smoother's recording), so a recording can seed a replay.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ShoulderHeading {
    settings: ShoulderSettings,
    model: BodyModel,
    x: Vector<STATE_LEN>,
    p: Matrix<STATE_LEN>,
    t_state_s: Option<f64>,
    t_input_s: Option<f64>,
    pending: Accumulator,
    /// Past updates' means, oldest first.
    history: VecDeque<Snapshot>,
    lever: LeverFit,
    at_rest: bool,
    last_real_update_s: Option<f64>,
    last_rom_update_s: Option<f64>,
    counts: ShoulderUpdateCounts,
    #[serde(default)]
    last_measurement: Option<ShoulderMeasurement>,
    #[serde(skip)]
    recorder: Option<Vec<Step>>,
}

impl ShoulderHeading {
    /// A filter with `settings` for the arm and segment lengths of `model`, in its
    /// just-calibrated state.
    pub fn new(settings: ShoulderSettings, model: BodyModel) -> Self {
        ShoulderHeading {
            settings,
            model,
            x: [0.0; STATE_LEN],
            p: prior_covariance(&settings),
            t_state_s: None,
            t_input_s: None,
            pending: Accumulator::default(),
            history: VecDeque::with_capacity(HISTORY),
            lever: LeverFit::new(lever_prior(&settings, &model), settings.lever_sigma_m),
            at_rest: false,
            last_real_update_s: None,
            last_rom_update_s: None,
            counts: ShoulderUpdateCounts::default(),
            last_measurement: None,
            recorder: None,
        }
    }

    /// The settings in force.
    pub fn settings(&self) -> &ShoulderSettings {
        &self.settings
    }

    /// Forget everything (a new calibration: new mountings).
    pub fn reset(&mut self) {
        let recorder = self.recorder.take();
        *self = ShoulderHeading::new(self.settings, self.model);
        self.recorder = recorder.map(|_| Vec::new());
    }

    /// Only the headings changed (undo of a heading reset, an adopted calibration with the same
    /// mountings): `delta_rad = Δψ_upper_arm − Δψ_torso`. The estimate moves by it, so the
    /// corrected upper arm stays where it was.
    pub fn rebase(&mut self, delta_rad: f64) {
        if delta_rad.is_finite() {
            self.x[OFFSET] += delta_rad;
        }
    }

    /// A heading reset (`h`) re-solved the headings from a known pose: rebase by
    /// `delta_rad = Δψ_upper_arm − Δψ_torso`, then take the reset as a measurement of δ = 0
    /// with the calibration's uncertainty (`initial_offset_sigma_deg`). The drift rate and the
    /// lever are kept.
    pub fn heading_reset(&mut self, delta_rad: f64) {
        self.rebase(delta_rad);
        let r = self.settings.initial_offset_sigma_deg.to_radians().powi(2);
        let ph = [self.p[OFFSET][OFFSET], self.p[RATE][OFFSET]];
        let s = ph[0] + r;
        let innovation = -self.x[OFFSET];
        for i in 0..STATE_LEN {
            self.x[i] += ph[i] / s * innovation;
            for j in 0..STATE_LEN {
                self.p[i][j] -= ph[i] * ph[j] / s;
            }
        }
        linalg::symmetrise(&mut self.p);
    }

    /// Keep every step from now on (for [`super::ShoulderHeadingTrack`]).
    pub(super) fn record(&mut self) {
        self.recorder = Some(Vec::new());
    }

    /// The recorded steps (empty unless recording).
    pub(super) fn steps(&self) -> &[Step] {
        self.recorder.as_deref().unwrap_or(&[])
    }

    /// Take one sample at time `t_s` (s, any epoch, non-decreasing). Samples are averaged over
    /// `update_interval_s` and the filter updates once per interval; non-finite orientations
    /// and time going backwards are ignored (non-finite rates or forces drop those channels).
    pub fn update(&mut self, t_s: f64, input: &ShoulderInput) {
        if !t_s.is_finite() || !input.torso.is_finite() || !input.upper_arm.is_finite() {
            return;
        }
        if let Some(last) = self.t_input_s {
            if t_s < last {
                return;
            }
            if t_s - last > MAX_GAP_S {
                self.pending = Accumulator::default();
                self.history.clear();
            }
        }
        self.t_input_s = Some(t_s);
        let finite = |v: &[DVec3; 2]| v.iter().all(|w| w.is_finite());
        let clean = ShoulderInput {
            rates_segment_radps: input.rates_segment_radps.filter(finite),
            accel_segment_mps2: input.accel_segment_mps2.filter(finite),
            ..*input
        };
        self.pending.push(t_s, &clean);
        let due = self.t_state_s.is_none()
            || self.pending.span_s() >= self.settings.update_interval_s * INTERVAL_SLACK;
        if due {
            if let Some(mean) = self.pending.take() {
                self.step(&mean);
            }
        }
    }

    /// One filter step at the mean of an interval's samples.
    fn step(&mut self, now: &Snapshot) {
        let dt = self.t_state_s.map_or(0.0, |t| (now.t_s - t).max(0.0));
        self.predict(dt);
        let (x_prior, p_prior) = (self.x, self.p);
        self.measure(now);
        if self.history.len() == HISTORY {
            self.history.pop_front();
        }
        self.history.push_back(*now);
        self.t_state_s = Some(now.t_s);
        if let Some(rec) = self.recorder.as_mut() {
            rec.push(Step {
                t_s: now.t_s,
                dt_s: dt,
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

    /// `R_Y(δ)`: multiply the upper arm's and the forearm's segment orientations by it, on the
    /// left, before kinematics (`G_ua ← R_Y(δ)·G_ua`, `G_fa ← R_Y(δ)·G_fa`, the forearm also
    /// after its own elbow correction; the turns about +Y commute).
    pub fn upper_arm_correction(&self) -> DQuat {
        self.correction().rotation()
    }

    /// What the filter pane shows.
    pub fn status(&self) -> ShoulderHeadingStatus {
        let c = self.correction();
        let sigma_deg = c.sigma_rad.to_degrees();
        let s = &self.settings;
        ShoulderHeadingStatus {
            active: self.t_state_s.is_some(),
            offset_deg: c.offset_rad.to_degrees(),
            sigma_deg,
            drift_rate_deg_per_min: self.x[RATE].to_degrees() * 60.0,
            needs_motion: sigma_deg > s.needs_motion_sigma_deg,
            cannot_see: sigma_deg > s.cannot_see_sigma_deg,
            at_rest: self.at_rest,
            last_update_age_s: self
                .last_real_update_s
                .zip(self.t_input_s)
                .map(|(u, now)| now - u),
            upper_arm_lever_m: self.lever.estimate_m().to_array(),
            updates: self.counts,
            last_measurement: self.last_measurement,
        }
    }

    /// Time update over `dt` s: δ moves along its rate; both random-walk.
    fn predict(&mut self, dt: f64) {
        if dt <= 0.0 {
            return;
        }
        let s = &self.settings;
        self.x[OFFSET] += self.x[RATE] * dt;
        let mut f: Matrix<STATE_LEN> = linalg::identity();
        f[OFFSET][RATE] = dt;
        let mut p = linalg::mul(&linalg::mul(&f, &self.p), &linalg::transpose(&f));
        process::add_drift_noise(
            &mut p,
            [OFFSET, RATE],
            dt,
            s.offset_walk_deg_per_sqrt_min,
            s.rate_walk_deg_per_min_per_sqrt_min,
        );
        self.p = p;
    }

    /// Measurement updates at `now`: the rigid constraint whenever the shoulder is still; while
    /// the arm moves, the joint-centre constraint (with gyros and accelerometers) and the
    /// range-of-motion prior.
    fn measure(&mut self, now: &Snapshot) {
        let speeds = self.speeds(now);
        let rest = self.settings.rest_rate_dps.to_radians();
        self.at_rest = speeds.is_some_and(|v| v.iter().all(|w| *w < rest));
        let mut real = self.rigid_update(now);
        if !self.at_rest {
            real |= self.centre_update(now);
            real |= self.range_update(now);
        }
        if real {
            self.last_real_update_s = Some(now.t_s);
        }
    }

    /// Both segments' angular speeds: from the gyros when given, else from the orientations
    /// over about `RATE_SPAN_S`. `None` until there is history.
    fn speeds(&self, now: &Snapshot) -> Option<[f64; 2]> {
        if let Some(r) = now.rates {
            return Some(r.map(DVec3::length));
        }
        let then = self
            .history
            .iter()
            .rev()
            .find(|e| now.t_s - e.t_s >= RATE_SPAN_S)
            .or_else(|| self.history.front())?;
        let dt = now.t_s - then.t_s;
        (dt > 0.0).then(|| {
            [
                rotation_angle(then.torso, now.torso) / dt,
                rotation_angle(then.upper_arm, now.upper_arm) / dt,
            ]
        })
    }

    /// The rigid constraint over the longest window (from `rigid_window_s` up to
    /// `rigid_window_max_s`) through which the shoulder stayed still: torso and upper arm then
    /// turned by one world rotation, and its horizontal axis fixes δ (a slow trunk sway needs
    /// the longer windows). Returns true when it was informative.
    fn rigid_update(&mut self, now: &Snapshot) -> bool {
        let s = self.settings;
        let Some(first) = self.still_since(now) else {
            return false;
        };
        let start = self.history[first];
        let rotation = |a: DQuat, b: DQuat| {
            let d = b * a.conjugate();
            if d.w < 0.0 { -d } else { d }.to_scaled_axis()
        };
        let (phi_t, phi_u) = (
            rotation(start.torso, now.torso),
            rotation(start.upper_arm, now.upper_arm),
        );
        // What no heading can change: the horizontal turns' sizes and the vertical turns (the
        // upper arm's less the drift over the window).
        let span = now.t_s - start.t_s;
        let still = s.rigid_still_deg.to_radians();
        let drift = self.x[RATE] * span;
        let vertical_allowed = still + STILL_HEADING_SIGMAS * self.rate_sigma() * span;
        if (horizontal(phi_t) - horizontal(phi_u)).abs() > still
            || (phi_t.y - phi_u.y - drift).abs() > vertical_allowed
        {
            return false;
        }
        let noise = 2.0 * s.orientation_noise_deg.to_radians();
        let sigma = noise.hypot(s.rigid_skin_deg.to_radians());
        if horizontal(phi_u) < MIN_SIGNAL_TO_NOISE * sigma {
            return false;
        }
        self.counts.rigid += 1;
        self.last_measurement = Some(ShoulderMeasurement::Rigid);
        // The window's rotations see the heading of its middle.
        let lag = 0.5 * (now.t_s - start.t_s);
        self.agreement_updates(phi_t, phi_u, lag, RIGID_REUSE * sigma * sigma);
        true
    }

    /// The oldest past update, at least `rigid_window_s` and at most `rigid_window_max_s`
    /// before `now`, since which the shoulder stayed still (checked at every
    /// `STILL_CHECK_STRIDE`-th update). The shoulder's relative orientation is read with δ as
    /// it was then; what δ's own uncertainty can do to it is a turn about the torso's vertical
    /// (allowed for), any other change is motion and must stay within `rigid_still_deg` (plus
    /// what a δ error does while the trunk turns).
    fn still_since(&self, now: &Snapshot) -> Option<usize> {
        let s = &self.settings;
        let sigma_offset = self.p[OFFSET][OFFSET].max(0.0).sqrt();
        let rate_sigma = self.rate_sigma();
        let relative = |e: &Snapshot| {
            let delta = self.x[OFFSET] - self.x[RATE] * (now.t_s - e.t_s);
            e.torso.conjugate() * DQuat::from_rotation_y(delta) * e.upper_arm
        };
        let now_relative = relative(now);
        let vertical = now.torso.conjugate() * DVec3::Y;
        let still = s.rigid_still_deg.to_radians();
        let (min, max) = (
            s.rigid_window_s * INTERVAL_SLACK,
            s.rigid_window_max_s.max(s.rigid_window_s),
        );
        let mut found = None;
        for i in (0..self.history.len()).rev().step_by(STILL_CHECK_STRIDE) {
            let e = &self.history[i];
            let age = now.t_s - e.t_s;
            if age > max {
                break;
            }
            // Small-angle horizontal part of the torso's turn since then.
            let d = now.torso * e.torso.conjugate();
            let swept = 2.0 * d.x.hypot(d.z);
            let allowed = still + STILL_HEADING_SIGMAS * sigma_offset * swept;
            let change = now_relative * relative(e).conjugate();
            let change = if change.w < 0.0 { -change } else { change };
            let twist = 2.0 * change.xyz().dot(vertical).atan2(change.w);
            let swing = 2.0 * (change.xyz() - vertical * change.xyz().dot(vertical)).length();
            let twist_allowed = allowed + STILL_HEADING_SIGMAS * rate_sigma * age;
            if swing > allowed || twist.abs() > twist_allowed {
                break;
            }
            if age >= min {
                found = Some(i);
            }
        }
        found
    }

    /// Standard deviation of the drift rate, rad/s.
    fn rate_sigma(&self) -> f64 {
        self.p[RATE][RATE].max(0.0).sqrt()
    }

    /// The joint-centre constraint at the previous update (its angular accelerations are
    /// central differences): both sensors' specific force at the glenohumeral centre, and the
    /// lever fit. Returns true when it was informative (the centre accelerated horizontally).
    fn centre_update(&mut self, now: &Snapshot) -> bool {
        let n = self.history.len();
        let (Some(before), Some(mid)) = (
            n.checked_sub(2).map(|i| self.history[i]),
            self.history.back().copied(),
        ) else {
            return false;
        };
        let (Some(w0), Some(w1), Some(w2), Some(f1)) =
            (before.rates, mid.rates, now.rates, mid.accel)
        else {
            return false;
        };
        let dt = now.t_s - before.t_s;
        if !(dt > 0.0 && dt < MAX_GAP_S) {
            return false;
        }
        let s = self.settings;
        let motion = |i: usize, orientation: DQuat| SegmentMotion {
            orientation,
            rate_radps: w1[i],
            accel_radps2: (w2[i] - w0[i]) / dt,
            force_mps2: f1[i],
        };
        let (torso, arm) = (motion(0, mid.torso), motion(1, mid.upper_arm));
        let f_t = torso.world_force_at(torso_lever(&self.model));
        let base = std::f64::consts::SQRT_2 * s.centre_noise_mps2.hypot(s.centre_scapula_mps2);
        // The lever fit's reference: the torso's view carried into the upper arm's earth frame
        // by the current δ; the uncertainty of δ makes its horizontal part noisier.
        let lag = now.t_s - mid.t_s;
        let delta = self.x[OFFSET] - self.x[RATE] * lag;
        let reference = DQuat::from_rotation_y(-delta) * f_t;
        let sigma_offset = self.p[OFFSET][OFFSET].max(0.0).sqrt();
        let noise = base.hypot(sigma_offset * horizontal(f_t));
        let forget = (-lag.max(0.0) / s.lever_memory_s.max(1e-3)).exp();
        self.lever.update(&arm, reference, noise, forget);
        let f_u = arm.world_force_at(self.lever.estimate_m());
        if horizontal(f_t).min(horizontal(f_u)) < MIN_SIGNAL_TO_NOISE * base {
            return false;
        }
        self.counts.centre += 1;
        self.last_measurement = Some(ShoulderMeasurement::Centre);
        self.agreement_updates(f_t, f_u, lag, base * base);
        true
    }

    /// The range-of-motion prior, at most every `rom_interval_s`: a pose outside the shoulder's
    /// range pulls δ back toward the nearest limit. Returns true when it was applied.
    fn range_update(&mut self, now: &Snapshot) -> bool {
        let s = self.settings;
        if self
            .last_rom_update_s
            .is_some_and(|t| now.t_s - t < s.rom_interval_s)
        {
            return false;
        }
        let ranges = Ranges {
            plane_deg: s.rom_plane_deg,
            plane_elevation_deg: s.rom_plane_elevation_deg,
            rotation_deg: s.rom_rotation_deg,
        };
        let violations = constraint::range_violations(
            &self.model,
            &ranges,
            now.torso,
            now.upper_arm,
            self.x[OFFSET],
        );
        let mut applied = false;
        for v in violations.into_iter().flatten() {
            if v.gradient.abs() < MIN_ROM_GRADIENT {
                continue;
            }
            let mut h = [0.0; STATE_LEN];
            h[OFFSET] = v.gradient;
            let r = s.rom_sigma_deg.to_radians().powi(2);
            applied |= self.scalar_update(v.residual, &h, r, false);
        }
        if applied {
            self.last_rom_update_s = Some(now.t_s);
            self.counts.range_of_motion += 1;
            self.last_measurement = Some(ShoulderMeasurement::RangeOfMotion);
        }
        applied
    }

    /// The agreement of `torso` and `upper_arm` (world vectors seen by each sensor `lag_s`
    /// before the state's time): its two horizontal components (the vertical one does not
    /// depend on δ), each with variance `r`.
    fn agreement_updates(&mut self, torso: DVec3, upper_arm: DVec3, lag_s: f64, r: f64) {
        let delta = self.x[OFFSET] - self.x[RATE] * lag_s;
        let (residual, gradient) = constraint::agreement(delta, torso, upper_arm);
        for (res, grad) in [(residual.x, gradient.x), (residual.z, gradient.z)] {
            let mut h = [0.0; STATE_LEN];
            h[OFFSET] = grad;
            h[RATE] = -grad * lag_s;
            self.scalar_update(res, &h, r, true);
        }
    }

    /// One scalar update with innovation `residual` (measured − predicted is −residual),
    /// gradient `h` and noise variance `r`; the innovation clipped at `innovation_gate_sigma`,
    /// the step in δ limited to `max_step_sigma` of its standard deviation. With `informs`
    /// false the state moves but the covariance does not shrink (a one-sided limit, such as the
    /// range of motion, says where δ is not, not where it is). Returns false when rejected.
    fn scalar_update(
        &mut self,
        residual: f64,
        h: &Vector<STATE_LEN>,
        r: f64,
        informs: bool,
    ) -> bool {
        let ph = linalg::mul_vec(&self.p, h);
        let s = linalg::dot(h, &ph) + r;
        if !(s.is_finite() && s > 0.0 && residual.is_finite()) {
            return false;
        }
        let gate = self.settings.innovation_gate_sigma * s.sqrt();
        let innovation = (-residual).clamp(-gate, gate);
        let mut dx: Vector<STATE_LEN> = std::array::from_fn(|i| ph[i] / s * innovation);
        let max_step = self.settings.max_step_sigma * self.p[OFFSET][OFFSET].max(0.0).sqrt();
        if dx[OFFSET].abs() > max_step {
            let k = max_step / dx[OFFSET].abs();
            dx.iter_mut().for_each(|d| *d *= k);
        }
        for (x, d) in self.x.iter_mut().zip(dx) {
            *x += d;
        }
        if !informs {
            return true;
        }
        for i in 0..STATE_LEN {
            for j in 0..STATE_LEN {
                self.p[i][j] -= ph[i] * ph[j] / s;
            }
            self.p[i][i] = self.p[i][i].max(MIN_VARIANCE);
        }
        linalg::symmetrise(&mut self.p);
        true
    }
}

/// The torso sensor's lever to the shoulder centre, torso frame: the body model's `v1 + v2`.
fn torso_lever(model: &BodyModel) -> DVec3 {
    let l = model.lengths;
    DVec3::new(0.0, l.l1_m, model.side.z_sign() * l.l2_m)
}

/// The upper-arm sensor's lever to the shoulder centre before any motion: up the humerus by
/// `upper_arm_sensor_fraction` of L3.
fn lever_prior(s: &ShoulderSettings, model: &BodyModel) -> DVec3 {
    DVec3::new(
        0.0,
        0.0,
        -model.side.z_sign() * s.upper_arm_sensor_fraction * model.lengths.l3_m,
    )
}

/// The just-calibrated covariance of δ and its rate.
fn prior_covariance(s: &ShoulderSettings) -> Matrix<STATE_LEN> {
    linalg::diagonal(&[
        s.initial_offset_sigma_deg.to_radians().powi(2),
        (s.initial_rate_sigma_deg_per_min.to_radians() / 60.0).powi(2),
    ])
}

#[cfg(test)]
mod tests;
