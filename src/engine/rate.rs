//! The output rate when no session states one: the device's nominal rate (its HELLO), else the
//! median interval of the first samples; once known, the grid of output instants is set.
//!
//! Owns only that choice (and when to make it). Must not choose instants itself (that is
//! [`super::sampler`]) nor touch sensor data beyond sample times.

use super::Engine;
use super::sampler::{self, Sampler, Sampling};

/// Samples per sensor used to estimate the output rate when nobody says what it is.
const RATE_ESTIMATE_SAMPLES: usize = 50;

impl Engine {
    /// Set the grid once the rate is known: the device's HELLO, else the sample times.
    pub(super) fn estimate_rate(&mut self, sensor_id: u8, t_s: f64) {
        let nominal = self
            .pipeline
            .sensors()
            .map(|(id, _)| self.nominal_rate_hz(id))
            .fold(0.0_f64, f64::max);
        let rate = if nominal > 0.0 {
            Some(nominal.clamp(sampler::MIN_RATE_HZ, sampler::MAX_RATE_HZ))
        } else {
            self.rate_samples.push((sensor_id, t_s));
            let per = self
                .rate_samples
                .iter()
                .filter(|(i, _)| *i == sensor_id)
                .count();
            (per >= RATE_ESTIMATE_SAMPLES)
                .then(|| median_rate_hz(&self.rate_samples))
                .flatten()
                .map(|r| r.clamp(sampler::MIN_RATE_HZ, sampler::MAX_RATE_HZ))
        };
        if let Some(rate_hz) = rate {
            log::info!("output frames at {rate_hz:.1} Hz");
            self.sampler = Some(Sampler::new(Sampling::Grid { rate_hz }));
            for s in &mut self.sinks {
                s.rate_known(rate_hz);
            }
            self.rate_samples.clear();
        }
    }
}

/// The reciprocal of the median interval between one sensor's consecutive samples, rounded to
/// 0.1 Hz.
pub(super) fn median_rate_hz(samples: &[(u8, f64)]) -> Option<f64> {
    let mut dts = Vec::new();
    let mut last: std::collections::BTreeMap<u8, f64> = std::collections::BTreeMap::new();
    for &(id, t) in samples {
        if let Some(p) = last.insert(id, t)
            && t > p
        {
            dts.push(t - p);
        }
    }
    dts.sort_by(f64::total_cmp);
    let median = *dts.get(dts.len() / 2)?;
    Some(((1.0 / median) * 10.0).round() / 10.0).filter(|r| r.is_finite() && *r > 0.0)
}
