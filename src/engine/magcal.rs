//! Guided magnetometer calibration: collect raw magnetometer samples of every sensor while the
//! operator turns the sensors slowly in all directions, show a coverage meter, then fit hard and
//! soft iron per sensor ([`crate::fusion::magcal::fit_ellipsoid`]).
//!
//! Owns the capture ([`MagCapture`], pure and time-injected) and when the engine runs it and
//! hands its calibrations to the chain. Must not save them (that is the front-end's, through
//! [`Effects::mag_calibrations`]).

use std::collections::BTreeMap;

use super::Effects;
use crate::fusion::magcal::{self, MagCalError, MagCalibration};
use crate::pipeline::CalibrationRequest;

/// Coverage (fraction of sphere directions) at which a sensor counts as done.
pub const TARGET_COVERAGE: f64 = 0.85;
/// Lowest coverage at which a fit is still accepted when the capture is stopped early.
pub const MIN_COVERAGE: f64 = 0.5;
/// The capture gives up after this long, s.
pub const TIMEOUT_S: f64 = 90.0;
/// Coverage is re-evaluated at most this often, s (it refits the ellipsoid).
const EVAL_PERIOD_S: f64 = 0.5;
/// At most this many samples are kept per sensor (older ones are thinned out).
const MAX_SAMPLES: usize = 4000;

/// Progress of one sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagProgress {
    /// Sensor id.
    pub id: u8,
    /// Samples collected.
    pub samples: usize,
    /// Direction coverage 0..1.
    pub coverage: f64,
    /// RMS residual of the preliminary fit, µT.
    pub residual_ut: Option<f64>,
}

/// A magnetometer capture in progress.
#[derive(Clone, Debug)]
pub struct MagCapture {
    started_s: f64,
    last_eval_s: f64,
    samples: BTreeMap<u8, Vec<[f64; 3]>>,
    progress: BTreeMap<u8, MagProgress>,
}

/// Result of a finished capture, per sensor.
pub type MagResults = Vec<(u8, Result<MagCalibration, String>)>;

impl MagCapture {
    /// Start collecting at `now_s` for the sensors `ids`.
    pub fn new(now_s: f64, ids: impl IntoIterator<Item = u8>) -> Self {
        let samples: BTreeMap<u8, Vec<[f64; 3]>> =
            ids.into_iter().map(|id| (id, Vec::new())).collect();
        let progress = samples
            .keys()
            .map(|&id| {
                (
                    id,
                    MagProgress {
                        id,
                        samples: 0,
                        coverage: 0.0,
                        residual_ut: None,
                    },
                )
            })
            .collect();
        MagCapture {
            started_s: now_s,
            last_eval_s: now_s,
            samples,
            progress,
        }
    }

    /// Take one raw magnetometer sample (µT, sensor frame).
    pub fn push(&mut self, id: u8, raw_ut: [f64; 3]) {
        let Some(v) = self.samples.get_mut(&id) else {
            return;
        };
        if raw_ut.iter().all(|x| x.is_finite()) {
            if v.len() >= MAX_SAMPLES {
                // Keep every other sample: the set still spans the whole capture.
                let mut i = 0;
                v.retain(|_| {
                    i += 1;
                    i % 2 == 0
                });
            }
            v.push(raw_ut);
        }
    }

    /// Re-evaluate coverage if due; true when every sensor reached [`TARGET_COVERAGE`] or the
    /// capture timed out (then call [`MagCapture::finish`]).
    pub fn tick(&mut self, now_s: f64) -> bool {
        if now_s - self.last_eval_s >= EVAL_PERIOD_S {
            self.last_eval_s = now_s;
            for (id, v) in &self.samples {
                let fit = magcal::fit_ellipsoid(v, None).ok();
                let coverage = fit.as_ref().map_or(0.0, |c| magcal::coverage(v, c));
                let p = MagProgress {
                    id: *id,
                    samples: v.len(),
                    coverage,
                    residual_ut: fit.map(|c| c.residual_ut),
                };
                self.progress.insert(*id, p);
            }
        }
        let all_done = self
            .progress
            .values()
            .all(|p| p.coverage >= TARGET_COVERAGE);
        all_done || now_s - self.started_s >= TIMEOUT_S
    }

    /// Per-sensor progress, by id.
    pub fn progress(&self) -> Vec<MagProgress> {
        self.progress.values().copied().collect()
    }

    /// Seconds since the capture started.
    pub fn elapsed_s(&self, now_s: f64) -> f64 {
        now_s - self.started_s
    }

    /// Fit every sensor; a sensor whose coverage stayed below [`MIN_COVERAGE`] fails.
    pub fn finish(&self) -> MagResults {
        self.samples
            .iter()
            .map(|(id, v)| {
                let r = magcal::fit_ellipsoid(v, None)
                    .map_err(|e: MagCalError| e.to_string())
                    .and_then(|c| {
                        let cov = magcal::coverage(v, &c);
                        if cov < MIN_COVERAGE {
                            Err(format!(
                                "coverage {:.0} % < {:.0} %: turn it in more directions",
                                cov * 100.0,
                                MIN_COVERAGE * 100.0
                            ))
                        } else {
                            Ok(c)
                        }
                    });
                (*id, r)
            })
            .collect()
    }
}

impl super::Engine {
    /// Start a magnetometer capture (any guided calibration stops).
    pub(super) fn start_mag_capture(&mut self, now_s: f64) {
        let map = self.sensor_map();
        self.calibrations
            .request(CalibrationRequest::Cancel, now_s, &map);
        let ids: Vec<u8> = self.pipeline.sensors().map(|(id, _)| id).collect();
        self.mag_capture = Some(MagCapture::new(now_s, ids));
        log::info!("magnetometer calibration: turn each sensor slowly in all directions");
    }

    /// Advance the magnetometer capture; when it ends, the chain takes its calibrations.
    pub(super) fn tick_mag_capture(&mut self, now_s: f64, fx: &mut Effects) {
        let Some(cap) = self.mag_capture.as_mut() else {
            return;
        };
        if !cap.tick(now_s) {
            return;
        }
        let results = cap.finish();
        self.mag_capture = None;
        for (id, r) in &results {
            match r {
                Ok(c) => {
                    log::info!(
                        "magnetometer {id}: |B| {:.1} µT, residual {:.2} µT",
                        c.field_ut,
                        c.residual_ut
                    );
                    self.pipeline.set_mag_calibration(*id, *c);
                }
                Err(e) => log::warn!("magnetometer {id}: not calibrated: {e}"),
            }
        }
        let ok = results.iter().any(|(_, r)| r.is_ok());
        fx.mag_calibrations = ok.then(|| self.pipeline.mag_calibrations());
        self.mag_results = Some(results);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DQuat, DVec3};

    #[test]
    fn a_tumbled_distorted_sensor_is_recovered_and_coverage_grows() {
        let field = DVec3::new(0.0, 20.0, -45.0);
        let hard = DVec3::new(12.0, -7.0, 3.0);
        let mut cap = MagCapture::new(0.0, [5]);
        let mut done = false;
        for i in 0..6000 {
            let t = f64::from(i) * 0.01;
            let q = DQuat::from_rotation_z(0.9 * t)
                * DQuat::from_rotation_x(0.55 * t)
                * DQuat::from_rotation_z(1.3 * t);
            let raw = q.inverse() * field * 1.1 + hard;
            cap.push(5, raw.to_array());
            done = cap.tick(t);
            if done {
                break;
            }
        }
        assert!(done);
        assert!(cap.progress()[0].coverage >= TARGET_COVERAGE);
        let results = cap.finish();
        let cal = results[0].1.as_ref().expect("fit");
        assert!(
            (DVec3::from_array(cal.hard_iron_ut) - hard).length() < 0.1,
            "{cal:?}"
        );
    }

    #[test]
    fn too_little_rotation_fails_with_a_reason() {
        let mut cap = MagCapture::new(0.0, [1]);
        for i in 0..200 {
            let q = DQuat::from_rotation_z(f64::from(i) * 0.001);
            cap.push(1, (q * DVec3::new(20.0, 0.0, -40.0)).to_array());
        }
        let r = cap.finish();
        assert!(r[0].1.is_err());
    }
}
