//! Guided magnetometer calibration through the real pipeline: the simulated subject turns its
//! distorted sensors when cued, coverage grows, and the fit removes the distortion.

use armcap::config::Config;
use armcap::fusion::Mode;
use armcap::pipeline::CalibrationRequest;
use armcap::sim::EARTH_FIELD_UT;

use crate::support::harness::Harness;

#[test]
fn m_key_capture_calibrates_every_distorted_magnetometer() {
    let mut cfg = Config::default();
    cfg.simulator.mag_distortion = 1.0;
    for s in &mut cfg.sensors {
        s.fusion = Mode::Host9d;
    }
    let mut h = Harness::new(&cfg);
    h.run_until(1.0);
    h.request(CalibrationRequest::Magnetometer);
    let start = h.now_s;
    while h.engine().mag_capture().is_some() && h.now_s < start + 95.0 {
        h.run_until(h.now_s + 0.5);
    }
    assert!(h.engine().mag_capture().is_none(), "capture did not finish");
    let results = h.engine().take_mag_results().expect("results");
    assert_eq!(results.len(), 3);
    let field = EARTH_FIELD_UT.length();
    for (id, r) in results {
        let c = r.unwrap_or_else(|e| panic!("sensor {id}: {e}"));
        assert!(
            c.residual_ut < 1.0,
            "sensor {id}: residual {} µT",
            c.residual_ut
        );
        // The fit maps to the ellipsoid's mean radius: the true field within the soft-iron scale.
        assert!(
            (c.field_ut - field).abs() / field < 0.1,
            "sensor {id}: |B| {} vs {field}",
            c.field_ut
        );
    }
    assert_eq!(h.pipeline().mag_calibrations().len(), 3);
    assert!(h.engine().cue().is_none(), "the subject is released");
}

#[test]
fn esc_cancels_a_magnetometer_capture() {
    let mut h = Harness::new(&Config::default());
    h.run_until(0.5);
    h.request(CalibrationRequest::Magnetometer);
    h.run_until(2.0);
    assert!(
        h.app
            .calibration
            .guided
            .as_ref()
            .is_some_and(|g| g.title.contains("all directions"))
    );
    h.request(CalibrationRequest::Cancel);
    h.run_until(2.5);
    assert!(h.engine().mag_capture().is_none());
    assert!(h.app.calibration.guided.is_none());
    assert!(h.pipeline().mag_calibrations().is_empty());
}
