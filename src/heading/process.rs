//! Time-update pieces both heading filters share: the random walk of a heading offset and its
//! drift rate, and one backward (Rauch–Tung–Striebel) step of their smoothers.
//!
//! Owns these formulas only; each filter owns its state layout. Must not touch measurements.

use super::linalg::{self, Matrix, Vector};

/// A random-walk density from "standard deviation after one minute" in degrees: rad/√s.
pub fn per_sqrt_min(deg: f64) -> f64 {
    deg.to_radians() / 60f64.sqrt()
}

/// Add the process noise of an offset (index `offset`, rad) that random-walks by
/// `offset_walk_deg_per_sqrt_min` and integrates a rate (index `rate`, rad/s) that random-walks
/// by `rate_walk_deg_per_min_per_sqrt_min` (continuous white noise on the rate), over `dt` s.
pub fn add_drift_noise<const N: usize>(
    p: &mut Matrix<N>,
    [offset, rate]: [usize; 2],
    dt: f64,
    offset_walk_deg_per_sqrt_min: f64,
    rate_walk_deg_per_min_per_sqrt_min: f64,
) {
    let q_offset = per_sqrt_min(offset_walk_deg_per_sqrt_min);
    let qr = (per_sqrt_min(rate_walk_deg_per_min_per_sqrt_min) / 60.0).powi(2);
    p[offset][offset] += q_offset * q_offset * dt + qr * dt * dt * dt / 3.0;
    p[offset][rate] += qr * dt * dt / 2.0;
    p[rate][offset] += qr * dt * dt / 2.0;
    p[rate][rate] += qr * dt;
}

/// One Rauch–Tung–Striebel backward step: the smoothed state and covariance of a step from its
/// filtered ones (`x_post`, `p_post`), the transition `f` to the next step, the next step's
/// prediction (`x_prior_next`, `p_prior_next`) and its smoothed values.
pub fn smooth_step<const N: usize>(
    (x_post, p_post): (&Vector<N>, &Matrix<N>),
    f: &Matrix<N>,
    (x_prior_next, p_prior_next): (&Vector<N>, &Matrix<N>),
    (xs_next, ps_next): (&Vector<N>, &Matrix<N>),
) -> (Vector<N>, Matrix<N>) {
    let pf = linalg::mul(p_post, &linalg::transpose(f));
    let gain = linalg::right_solve_spd(&pf, p_prior_next);
    let dx: Vector<N> = std::array::from_fn(|i| xs_next[i] - x_prior_next[i]);
    let corr = linalg::mul_vec(&gain, &dx);
    let x: Vector<N> = std::array::from_fn(|i| x_post[i] + corr[i]);
    let dp: Matrix<N> =
        std::array::from_fn(|i| std::array::from_fn(|j| ps_next[i][j] - p_prior_next[i][j]));
    let spread = linalg::mul(&linalg::mul(&gain, &dp), &linalg::transpose(&gain));
    let mut p: Matrix<N> =
        std::array::from_fn(|i| std::array::from_fn(|j| p_post[i][j] + spread[i][j]));
    linalg::symmetrise(&mut p);
    (x, p)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With nothing learnt after it, the smoothed step is the filtered one; with the next step
    /// known exactly, the smoothed offset follows it back along the rate.
    #[test]
    fn a_smoothing_step_carries_the_next_estimate_back() {
        let dt = 2.0;
        let f: Matrix<2> = [[1.0, dt], [0.0, 1.0]];
        let (x, p): (Vector<2>, Matrix<2>) = ([0.1, 0.01], [[1e-2, 0.0], [0.0, 1e-4]]);
        let mut prior_p = linalg::mul(&linalg::mul(&f, &p), &linalg::transpose(&f));
        add_drift_noise(&mut prior_p, [0, 1], dt, 1.0, 0.5);
        let prior_x = linalg::mul_vec(&f, &x);
        let (same, _) = smooth_step((&x, &p), &f, (&prior_x, &prior_p), (&prior_x, &prior_p));
        assert!((same[0] - x[0]).abs() < 1e-15 && (same[1] - x[1]).abs() < 1e-15);
        let known: Matrix<2> = [[1e-12, 0.0], [0.0, 1e-12]];
        let later = [prior_x[0] + 0.05, prior_x[1]];
        let (back, ps) = smooth_step((&x, &p), &f, (&prior_x, &prior_p), (&later, &known));
        assert!(back[0] > x[0] && back[0] < x[0] + 0.05, "{back:?}");
        assert!(ps[0][0] < p[0][0], "{ps:?}");
    }
}
