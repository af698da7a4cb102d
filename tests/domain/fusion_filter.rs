//! Synthetic-truth tests of the causal fusion filter: static bias, constant rotation, magnetic
//! disturbance step, translation, rest detection, slow magnetometer with jittered timestamps.

use armcap::fusion::{Filter, FilterState, Settings};
use armcap::kinematics::quat_from_wxyz;
use glam::{DQuat, DVec3};

const G: f64 = 9.81;
const DT: f64 = 0.005;
const FIELD_UT: f64 = 45.0;
const DIP_DEG: f64 = 65.0;

/// Earth field in ENU: north and down.
fn field_enu() -> DVec3 {
    let dip = DIP_DEG.to_radians();
    DVec3::new(0.0, FIELD_UT * dip.cos(), -FIELD_UT * dip.sin())
}

/// Deterministic pseudo-random noise in [-1, 1).
struct Noise(u64);
impl Noise {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    fn vec(&mut self, scale: f64) -> DVec3 {
        DVec3::new(self.next(), self.next(), self.next()) * scale
    }
}

/// Measurements of a sensor at orientation `q` (sensor → ENU) with earth-frame linear
/// acceleration `lin` and extra earth-frame field `extra_field`.
fn measure(q: DQuat, lin: DVec3, extra_field: DVec3) -> ([f64; 3], [f64; 3]) {
    let inv = q.conjugate();
    let accel = inv * (DVec3::Z * G + lin);
    let mag = inv * (field_enu() + extra_field);
    (accel.to_array(), mag.to_array())
}

fn angle_deg(a: DQuat, b: DQuat) -> f64 {
    let d = (a * b.conjugate()).normalize();
    (2.0 * d.w.abs().min(1.0).acos()).to_degrees()
}

fn estimate(f: &Filter) -> DQuat {
    quat_from_wxyz(f.quat_wxyz())
}

fn inclination_deg(est: DQuat, truth: DQuat) -> f64 {
    let up_est = est.conjugate() * DVec3::Z;
    let up_true = truth.conjugate() * DVec3::Z;
    up_est.angle_between(up_true).to_degrees()
}

#[test]
fn static_sensor_bias_converges_and_rest_is_detected() {
    let bias = DVec3::new(0.008, -0.005, 0.006);
    let q = DQuat::from_rotation_x(0.3) * DQuat::from_rotation_z(1.0);
    let mut f = Filter::new(Settings::DEFAULT, DT);
    let mut noise = Noise(1);
    for _ in 0..(30.0 / DT) as usize {
        let (a, m) = measure(q, DVec3::ZERO, DVec3::ZERO);
        let gyro = bias + noise.vec(0.002);
        f.update(gyro.to_array(), a, Some(m));
    }
    let st = f.status();
    let est = DVec3::from_array(st.gyro_bias_radps);
    assert!((est - bias).length() < 5e-4, "bias {est:?} vs {bias:?}");
    assert!(
        st.gyro_bias_sigma_radps < 0.1f64.to_radians(),
        "sigma {}",
        st.gyro_bias_sigma_radps
    );
    assert!(
        st.at_rest.value && st.at_rest.since_s > 20.0,
        "{:?}",
        st.at_rest
    );
    assert_eq!(st.state, FilterState::Converged);
    assert!(
        angle_deg(estimate(&f), q) < 1.0,
        "error {}",
        angle_deg(estimate(&f), q)
    );
}

#[test]
fn constant_rotation_is_tracked_in_9d() {
    let omega = DVec3::new(0.3, -0.2, 0.6);
    let mut q = DQuat::from_rotation_y(0.2);
    let mut f = Filter::new(Settings::DEFAULT, DT);
    let mut worst_late = 0.0f64;
    for i in 0..(40.0 / DT) as usize {
        q = (q * DQuat::from_scaled_axis(omega * DT)).normalize();
        let (a, m) = measure(q, DVec3::ZERO, DVec3::ZERO);
        f.update(omega.to_array(), a, Some(m));
        if i as f64 * DT > 20.0 {
            worst_late = worst_late.max(angle_deg(estimate(&f), q));
        }
    }
    assert!(worst_late < 1.0, "worst error after 20 s: {worst_late}°");
}

/// Yaw swings (peak 29 °/s, enough to accept the first field) with a 30 µT disturbance between 30 s and 50 s; returns the worst heading error
/// during the disturbance and whether it was flagged.
fn disturbance_run(settings: Settings) -> (f64, bool) {
    let mut f = Filter::new(settings, DT);
    let mut flagged = false;
    let mut worst = 0.0f64;
    for i in 0..(50.0 / DT) as usize {
        let t = i as f64 * DT;
        let q = DQuat::from_rotation_z(1.0 * (0.5 * t).sin()) * DQuat::from_rotation_x(0.2);
        let yaw_rate = 1.0 * 0.5 * (0.5 * t).cos();
        let gyro = q.conjugate() * DVec3::new(0.0, 0.0, yaw_rate);
        let extra = if t >= 30.0 {
            DVec3::new(30.0, 0.0, 0.0)
        } else {
            DVec3::ZERO
        };
        let (a, m) = measure(q, DVec3::ZERO, extra);
        f.update(gyro.to_array(), a, Some(m));
        if t >= 30.0 {
            flagged |= f.status().mag_disturbed.value;
            worst = worst.max(angle_deg(estimate(&f), q));
        }
    }
    (worst, flagged)
}

#[test]
fn heading_holds_through_a_magnetic_disturbance_step() {
    let (worst, flagged) = disturbance_run(Settings::DEFAULT);
    assert!(flagged, "disturbance not flagged");
    assert!(worst < 1.0, "heading error during disturbance {worst}°");
    let no_rejection = Settings {
        mag_disturbance_rejection: false,
        ..Settings::DEFAULT
    };
    let (worst_plain, _) = disturbance_run(no_rejection);
    assert!(
        worst_plain > 5.0 * worst.max(0.5),
        "rejection should matter: {worst_plain}° vs {worst}°"
    );
}

#[test]
fn inclination_holds_under_translation() {
    let q = DQuat::from_rotation_y(0.25);
    let mut f = Filter::new(Settings::DEFAULT, DT);
    let mut worst = 0.0f64;
    let mut worst_raw = 0.0f64;
    for i in 0..(40.0 / DT) as usize {
        let t = i as f64 * DT;
        let w = 2.0 * std::f64::consts::PI * 0.5;
        let lin = DVec3::new(
            3.0 * (w * t).sin(),
            2.0 * (w * t).cos(),
            1.0 * (2.0 * w * t).sin(),
        );
        let (a, m) = measure(q, lin, DVec3::ZERO);
        f.update([0.0; 3], a, Some(m));
        if t > 10.0 {
            worst = worst.max(inclination_deg(estimate(&f), q));
            worst_raw = worst_raw.max(
                DVec3::from_array(a)
                    .angle_between(q.conjugate() * DVec3::Z)
                    .to_degrees(),
            );
        }
    }
    assert!(worst_raw > 10.0, "test motion too gentle: {worst_raw}°");
    assert!(worst < 2.5, "inclination error under translation {worst}°");
}

#[test]
fn rest_flag_follows_motion_with_its_clock() {
    let mut f = Filter::new(Settings::DEFAULT, DT);
    let q = DQuat::IDENTITY;
    let (a, m) = measure(q, DVec3::ZERO, DVec3::ZERO);
    for _ in 0..(1.0 / DT) as usize {
        f.update([0.0; 3], a, Some(m));
    }
    assert!(!f.status().at_rest.value, "rest needs rest_min_time_s");
    for _ in 0..(4.0 / DT) as usize {
        f.update([0.0; 3], a, Some(m));
    }
    let st = f.status();
    assert!(
        st.at_rest.value && st.at_rest.since_s > 2.0,
        "{:?}",
        st.at_rest
    );
    f.update([0.5, 0.0, 0.0], a, Some(m));
    let st = f.status();
    assert!(
        !st.at_rest.value && st.at_rest.since_s == 0.0,
        "{:?}",
        st.at_rest
    );
}

#[test]
fn slow_magnetometer_and_jittered_timestamps_still_converge() {
    let omega = DVec3::new(0.0, 0.0, 0.4);
    let mut q = DQuat::from_rotation_x(0.3);
    let mut f = Filter::new(Settings::DEFAULT, DT);
    let mut noise = Noise(7);
    for i in 0..(40.0 / DT) as usize {
        let dt = DT * (1.0 + 0.3 * noise.next());
        q = (q * DQuat::from_scaled_axis(omega * dt)).normalize();
        let (a, m) = measure(q, DVec3::ZERO, DVec3::ZERO);
        let mag = (i % 13 == 0).then_some(m);
        f.update_dt(dt, omega.to_array(), a, mag);
    }
    let err = angle_deg(estimate(&f), q);
    assert!(err < 1.0, "error {err}°");
    assert!(f.status().mag_age_s < 13.0 * DT * 1.5);
}

#[test]
fn bad_inputs_do_not_break_the_filter() {
    let mut f = Filter::new(Settings::DEFAULT, DT);
    f.update([f64::NAN; 3], [0.0; 3], Some([0.0; 3]));
    f.update_dt(f64::INFINITY, [0.0; 3], [0.0, 0.0, G], Some([f64::NAN; 3]));
    f.update_dt(-1.0, [0.0; 3], [0.0, 0.0, G], None);
    let q = f.quat_wxyz();
    assert!(q.iter().all(|v| v.is_finite()), "{q:?}");
}

#[test]
fn impossible_samples_are_counted_not_fused_and_a_poisoned_state_restarts() {
    use armcap::fusion::{Filter, Settings};
    let mut f = Filter::new(Settings::DEFAULT, 0.01);
    let level = [0.0, 0.0, 9.81];
    for _ in 0..300 {
        f.update([0.0; 3], level, None);
    }
    let before = f.quat_wxyz();
    for bad in [
        [1e300, 0.0, 0.0],
        [f64::NAN, 0.0, 0.0],
        [0.0, f64::INFINITY, 0.0],
    ] {
        f.update(bad, level, None);
    }
    f.update([0.0; 3], [0.0, 0.0, 1e9], Some([0.0, 20.0, -40.0]));
    f.update([0.0; 3], level, Some([f64::NAN, 20.0, -40.0]));
    assert_eq!(f.status().invalid_samples, 5);
    assert_eq!(f.quat_wxyz(), before, "an invalid sample changes nothing");
    // A NaN preloaded bias (a damaged bias file) poisons the state; the filter restarts.
    f.set_bias_estimate([f64::NAN; 3], 0.01);
    f.update([0.1, 0.0, 0.0], level, None);
    let st = f.status();
    assert_eq!(st.resets, 1);
    assert_eq!(st.elapsed_s, 0.0, "restarted");
    for _ in 0..300 {
        f.update([0.0; 3], level, None);
    }
    assert!(f.quat_wxyz().iter().all(|x| x.is_finite()));
    assert!(f.quat_wxyz()[0].abs() > 0.999, "{:?}", f.quat_wxyz());
    assert_eq!(f.status().resets, 1);
}
