//! Shoulder heading drift bound: how far the torso/upper-arm heading may have drifted since it
//! was last set, and when a heading reset (`h`) is worth asking for.
//!
//! The shoulder is a 3-DOF joint: no constraint of the orientations alone ties the upper-arm
//! sensor's heading to the torso's. Its drift moves the shoulder plane and rotation by about the
//! drift angle; elevation is an angle from the torso's long axis and is immune (a leaning torso
//! lets it err by at most twice the lean).
//!
//! What *is* measured is the drift between the upper-arm and forearm sensors: the elbow filter's
//! offset `e` since the reset, known to `σ_e`. Model: each sensor's heading drifts at its own
//! rate, of spread `σ` (the sensors are of one kind), over the time `T` since the reset. The
//! elbow pair and the shoulder pair share the upper-arm sensor, so the shoulder's drift `s`
//! given `e` has mean `−e/2` and spread `√1.5 · σ · T`. The spread of the rates is what the
//! elbow measures: the pair's rate is `r = e/T ± σ_e/T`, so `σ² = r²/2 + (σ_e/T)²` once that is
//! known better than the prior (`σ_e/T` below [`ShoulderDriftSettings::prior_rate_deg_per_min`]),
//! the prior before. The bound is `|e|/2 + k · √1.5 · σ · T` with `k` =
//! [`ShoulderDriftSettings::bound_sigmas`]: a drift-free pair of arm sensors keeps it small, a
//! drifting one makes it grow, and it is the bound the operator reads ("may have drifted by up
//! to N°"), only when it exceeds [`ShoulderDriftSettings::reset_due_deg`].
//!
//! Owns only this bookkeeping; the measurement comes from [`super::ElbowHeading`].

use serde::{Deserialize, Serialize};

/// Tuning of [`ShoulderDrift`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShoulderDriftSettings {
    /// Say a heading reset is due when the bound exceeds this, °.
    pub reset_due_deg: f64,
    /// Spread of one 6-axis sensor's drift rate before the elbow has measured one, °/min.
    pub prior_rate_deg_per_min: f64,
    /// Standard deviations the bound reaches, 1 (2: about 95 %).
    pub bound_sigmas: f64,
}

impl ShoulderDriftSettings {
    /// 5° reset threshold; 5 °/min prior (a DMP after warm-up drifts ≈1–10 °/min); a
    /// two-sigma bound.
    pub const DEFAULT: ShoulderDriftSettings = ShoulderDriftSettings {
        reset_due_deg: 5.0,
        prior_rate_deg_per_min: 5.0,
        bound_sigmas: 2.0,
    };
}

impl Default for ShoulderDriftSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What the filter pane shows about the shoulder.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ShoulderDriftStatus {
    /// Time since the shoulder's headings were last set (calibration or heading reset), s.
    pub since_reset_s: f64,
    /// Relative drift the elbow pair showed over the same time, degrees.
    pub elbow_drift_deg: f64,
    /// Expected (root-mean-square) heading error between torso and upper arm by now, degrees.
    pub expected_deg: f64,
    /// How far it may have drifted (the bound), degrees: shoulder plane and rotation may be off
    /// by up to this much; elevation is not affected.
    pub bound_deg: f64,
    /// The bound is above the threshold: ask for a heading reset (`h`).
    pub reset_due: bool,
}

/// The elbow filter's figures the bound follows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Measured {
    /// Time, s.
    t_s: f64,
    /// Elbow offset and its standard deviation, rad.
    offset_rad: f64,
    sigma_rad: f64,
}

/// The bound. Call [`ShoulderDrift::reset`] whenever the shoulder's headings are set, then
/// [`ShoulderDrift::update`] with the elbow filter's current figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShoulderDrift {
    settings: ShoulderDriftSettings,
    /// (time, elbow offset) when the headings were last set.
    reference: Option<(f64, f64)>,
    latest: Option<Measured>,
}

impl ShoulderDrift {
    /// A detector with no reference yet.
    pub fn new(settings: ShoulderDriftSettings) -> Self {
        ShoulderDrift {
            settings,
            reference: None,
            latest: None,
        }
    }

    /// The headings were set at `t_s` (calibration, heading reset); `elbow_offset_rad` is the
    /// elbow filter's offset then (0 right after a calibration).
    pub fn reset(&mut self, t_s: f64, elbow_offset_rad: f64) {
        self.reference = Some((t_s, elbow_offset_rad));
        self.latest = None;
    }

    /// Forget the reference (no calibration).
    pub fn clear(&mut self) {
        self.reference = None;
        self.latest = None;
    }

    /// Note the elbow filter's offset and its standard deviation (rad) at `t_s`.
    pub fn update(&mut self, t_s: f64, elbow_offset_rad: f64, elbow_sigma_rad: f64) {
        let finite = [t_s, elbow_offset_rad, elbow_sigma_rad]
            .iter()
            .all(|v| v.is_finite());
        if self.reference.is_some() && finite {
            self.latest = Some(Measured {
                t_s,
                offset_rad: elbow_offset_rad,
                sigma_rad: elbow_sigma_rad,
            });
        }
    }

    /// The estimate now, if there is a reference.
    pub fn status(&self) -> Option<ShoulderDriftStatus> {
        let (t0, d0) = self.reference?;
        let s = &self.settings;
        let (since, elbow, spread) = match self.latest {
            Some(m) => {
                let since = (m.t_s - t0).max(0.0);
                let elbow = (m.offset_rad - d0).to_degrees();
                let minutes = since / 60.0;
                let rate_sigma = m.sigma_rad.to_degrees() / minutes;
                let spread = if rate_sigma <= s.prior_rate_deg_per_min {
                    let rate = elbow / minutes;
                    (rate * rate / 2.0 + rate_sigma * rate_sigma).sqrt()
                } else {
                    s.prior_rate_deg_per_min
                };
                (since, elbow, spread)
            }
            None => (0.0, 0.0, s.prior_rate_deg_per_min),
        };
        let sd = 1.5f64.sqrt() * spread * since / 60.0;
        let bound = elbow.abs() / 2.0 + s.bound_sigmas * sd;
        Some(ShoulderDriftStatus {
            since_reset_s: since,
            elbow_drift_deg: elbow,
            expected_deg: (elbow * elbow / 4.0 + sd * sd).sqrt(),
            bound_deg: bound,
            reset_due: bound > s.reset_due_deg,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_drift_free_elbow_keeps_the_bound_small_and_a_drifting_one_asks_for_h() {
        let mut d = ShoulderDrift::new(ShoulderDriftSettings::DEFAULT);
        assert!(d.status().is_none());
        d.reset(10.0, 0.1);
        let s = d.status().expect("status");
        assert_eq!((s.bound_deg, s.reset_due), (0.0, false));
        // Ten minutes of an elbow pair that does not drift, its offset known to ±0.3°: the
        // pair's rate is 0 ± 0.03 °/min.
        let sigma = 0.3f64.to_radians();
        d.update(610.0, 0.1, sigma);
        let s = d.status().expect("status");
        let bound = 2.0 * 1.5f64.sqrt() * (0.3 / 10.0) * 10.0;
        assert!((s.bound_deg - bound).abs() < 1e-9, "{s:?}");
        assert!(
            !s.reset_due,
            "no h for a subject that does not drift: {s:?}"
        );
        // The same ten minutes with the pair drifting 4 °/min: 40° of elbow drift.
        d.update(610.0, 0.1 + 40f64.to_radians(), sigma);
        let s = d.status().expect("status");
        let sd = 1.5f64.sqrt() * (8.0f64 + 0.03f64.powi(2)).sqrt() * 10.0;
        assert!((s.bound_deg - (20.0 + 2.0 * sd)).abs() < 1e-9, "{s:?}");
        assert!(s.reset_due);
        // While the elbow knows less than the prior (a second after the reset, ±3°: ±180 °/min),
        // the prior spread applies.
        d.reset(0.0, 0.0);
        d.update(1.0, 0.0, 3f64.to_radians());
        let s = d.status().expect("status");
        let prior = 2.0 * 1.5f64.sqrt() * 5.0 / 60.0;
        assert!((s.bound_deg - prior).abs() < 1e-9, "{s:?}");
        // A heading reset starts over.
        d.reset(60.0, 0.0);
        assert!(!d.status().expect("status").reset_due);
    }
}
