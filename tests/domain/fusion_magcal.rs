//! Ellipsoid-fit recovery of a known hard + soft iron distortion, coverage and error cases.

use armcap::fusion::magcal::{MagCalError, coverage, field_norm_dip, fit_ellipsoid};
use glam::{DMat3, DVec3};

const FIELD_UT: f64 = 45.0;

/// Directions on a Fibonacci sphere (or only its upper cap when `cap` is set).
fn directions(n: usize, cap: bool) -> Vec<DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let u = (i as f64 + 0.5) / n as f64;
            let z = if cap { 1.0 - 0.3 * u } else { 1.0 - 2.0 * u };
            let r = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            DVec3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}

fn distort(dirs: &[DVec3], soft: DMat3, hard: DVec3) -> Vec<[f64; 3]> {
    dirs.iter()
        .enumerate()
        .map(|(i, d)| {
            let wobble = 0.05 * ((i as f64) * 0.7).sin(); // ±0.05 µT deterministic noise
            (soft * (*d * FIELD_UT) + hard + DVec3::splat(wobble)).to_array()
        })
        .collect()
}

#[test]
fn recovers_known_hard_and_soft_iron() {
    let soft =
        DMat3::from_cols_array_2d(&[[1.2, 0.1, -0.05], [0.1, 0.85, 0.08], [-0.05, 0.08, 1.05]]);
    let hard = DVec3::new(12.0, -30.0, 7.5);
    let raw = distort(&directions(400, false), soft, hard);
    let cal = fit_ellipsoid(&raw, Some(FIELD_UT)).expect("fits");
    let h = DVec3::from_array(cal.hard_iron_ut);
    assert!((h - hard).length() < 0.05, "hard iron {h:?} vs {hard:?}");
    let w = DMat3::from_cols_array_2d(&cal.soft_iron).transpose();
    let should_be_identity = w * soft;
    for (col, e) in [
        should_be_identity.x_axis,
        should_be_identity.y_axis,
        should_be_identity.z_axis,
    ]
    .iter()
    .zip([DVec3::X, DVec3::Y, DVec3::Z])
    {
        assert!((*col - e).length() < 2e-3, "W·A = {should_be_identity:?}");
    }
    assert!(cal.residual_ut < 0.1, "residual {}", cal.residual_ut);
    for r in &raw {
        let n = DVec3::from_array(cal.apply(*r)).length();
        assert!((n - FIELD_UT).abs() < 0.3, "calibrated norm {n}");
    }
    assert!(coverage(&raw, &cal) > 0.95);
}

#[test]
fn coverage_reports_a_partial_capture() {
    let raw = distort(&directions(300, true), DMat3::IDENTITY, DVec3::ZERO);
    let partial = coverage(&raw, &armcap::fusion::magcal::MagCalibration::IDENTITY);
    assert!(partial > 0.05 && partial < 0.35, "cap coverage {partial}");
}

#[test]
fn rejects_too_few_or_degenerate_samples() {
    let few = vec![[1.0, 2.0, 3.0]; 5];
    assert_eq!(
        fit_ellipsoid(&few, None),
        Err(MagCalError::TooFewSamples(5))
    );
    let planar: Vec<[f64; 3]> = (0..50)
        .map(|i| {
            let a = i as f64 * 0.2;
            [a.cos() * 40.0, a.sin() * 40.0, 0.0]
        })
        .collect();
    assert_eq!(fit_ellipsoid(&planar, None), Err(MagCalError::Degenerate));
}

#[test]
fn norm_and_dip_of_a_level_sensor() {
    let dip = 60f64.to_radians();
    let (n, d) = field_norm_dip([0.0, 45.0 * dip.cos(), -45.0 * dip.sin()], [0.0, 0.0, 1.0]);
    assert!(
        (n - 45.0).abs() < 1e-9 && (d - 60.0).abs() < 1e-9,
        "{n} {d}"
    );
}
