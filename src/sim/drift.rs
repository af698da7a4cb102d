//! DMP-like heading drift of the simulated sensors: each sensor's earth frame turns about the
//! vertical at a constant rate plus a random walk (what a 6-axis filter's uncorrected gyro bias
//! about the vertical does).
//!
//! Owns the drift angle as a function of time. The random walk is generated in one-second knots
//! (linearly interpolated) as time advances, so the drift at a time already reached never
//! changes. Must not touch orientations or the wire.

use super::rng::Rng;

/// Spacing of the random-walk knots, s.
const KNOT_S: f64 = 1.0;
/// Salt mixed into the simulator seed so the walk does not share the noise's random stream.
const WALK_SALT: u64 = 0xD81F_7000_0000_0002;

/// Heading drift of a group of sensors (each its own rate and walk).
#[derive(Clone, Debug)]
pub struct HeadingDrift {
    rate_rad_per_s: Vec<f64>,
    /// Standard deviation of one knot-to-knot step, rad.
    step_rad: f64,
    rng: Rng,
    /// Walk value at knot k (time k · KNOT_S), per sensor.
    knots: Vec<Vec<f64>>,
}

impl HeadingDrift {
    /// Drift at `rate_deg_per_min` per sensor (one entry each) plus a walk whose change over
    /// one minute has a standard deviation of `walk_deg_per_sqrt_min`.
    pub fn new(seed: u64, rate_deg_per_min: &[f64], walk_deg_per_sqrt_min: f64) -> Self {
        let per_s = |deg_per_min: f64| deg_per_min.to_radians() / 60.0;
        HeadingDrift {
            rate_rad_per_s: rate_deg_per_min.iter().map(|r| per_s(*r)).collect(),
            step_rad: walk_deg_per_sqrt_min.to_radians() * (KNOT_S / 60.0).sqrt(),
            rng: Rng::new(seed ^ WALK_SALT),
            knots: vec![vec![0.0]; rate_deg_per_min.len()],
        }
    }

    /// True when there is no drift at all (the sensors keep their headings).
    pub fn is_off(&self) -> bool {
        self.step_rad == 0.0 && self.rate_rad_per_s.iter().all(|r| *r == 0.0)
    }

    /// Generate the walk up to time `t_s` (call before asking for times up to it).
    pub fn extend_to(&mut self, t_s: f64) {
        if self.step_rad == 0.0 {
            return;
        }
        let needed = (t_s.max(0.0) / KNOT_S).ceil() as usize + 2;
        while self.knots.first().is_some_and(|k| k.len() < needed) {
            for k in &mut self.knots {
                let last = k.last().copied().unwrap_or(0.0);
                k.push(last + self.step_rad * self.rng.normal());
            }
        }
    }

    /// Drift of sensor `index` at `t_s`, rad (counter-clockwise seen from above). Past the
    /// generated walk, the walk holds its last value.
    pub fn at(&self, index: usize, t_s: f64) -> f64 {
        let (Some(rate), Some(k)) = (self.rate_rad_per_s.get(index), self.knots.get(index)) else {
            return 0.0;
        };
        let linear = rate * t_s;
        let x = (t_s.max(0.0) / KNOT_S).min((k.len() - 1) as f64);
        let i = (x.floor() as usize).min(k.len().saturating_sub(2));
        let walk = match (k.get(i), k.get(i + 1)) {
            (Some(a), Some(b)) => a + (b - a) * (x - i as f64),
            (Some(a), None) => *a,
            _ => 0.0,
        };
        linear + walk
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_and_walk_have_the_configured_size() {
        let mut d = HeadingDrift::new(1, &[6.0, -3.0, 0.0], 0.0);
        d.extend_to(120.0);
        assert!((d.at(0, 60.0).to_degrees() - 6.0).abs() < 1e-9);
        assert!((d.at(1, 120.0).to_degrees() + 6.0).abs() < 1e-9);
        let mut spread = 0.0;
        let n = 200;
        for seed in 0..n {
            let mut w = HeadingDrift::new(seed, &[0.0; 3], 2.0);
            w.extend_to(61.0);
            spread += w.at(2, 60.0).to_degrees().powi(2) / n as f64;
        }
        assert!(
            (spread.sqrt() - 2.0).abs() < 0.4,
            "σ after 1 min {}",
            spread.sqrt()
        );
    }

    #[test]
    fn the_past_does_not_change_as_time_advances() {
        let mut d = HeadingDrift::new(9, &[1.0; 3], 1.0);
        d.extend_to(10.0);
        let before = d.at(1, 7.3);
        d.extend_to(500.0);
        assert_eq!(before, d.at(1, 7.3));
        assert!(d.at(1, 400.0) != d.at(1, 401.0));
    }
}
