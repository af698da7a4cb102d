use super::super::shoulder_synthetic::{Scenario, input, offset, true_lever_m};
use super::*;

const SWAY: Scenario = Scenario {
    arm_moves: false,
    trunk_sways: true,
    trunk_shifts: false,
};
const SHIFT: Scenario = Scenario {
    arm_moves: true,
    trunk_sways: false,
    trunk_shifts: true,
};
const STILL: Scenario = Scenario {
    arm_moves: false,
    trunk_sways: false,
    trunk_shifts: false,
};
/// The defaults told that the data are exact (the geometry tests).
const EXACT: ShoulderSettings = ShoulderSettings {
    orientation_noise_deg: 0.01,
    rigid_skin_deg: 0.01,
    centre_noise_mps2: 0.01,
    centre_scapula_mps2: 0.0,
    ..ShoulderSettings::DEFAULT
};

/// Feed `[t0, t1)` at 100 Hz; returns the largest step of the output relative to σ.
fn run(f: &mut ShoulderHeading, t0: f64, t1: f64, s: Scenario, raw: bool) -> f64 {
    let mut worst: f64 = 0.0;
    let mut last = f.correction();
    let n = ((t1 - t0) * 100.0).round() as usize;
    for k in 0..n {
        let t = t0 + k as f64 / 100.0;
        f.update(t, &input(t, s, raw));
        let c = f.correction();
        worst = worst.max((c.offset_rad - last.offset_rad).abs() / last.sigma_rad);
        last = c;
    }
    worst
}

fn error_deg(f: &ShoulderHeading, t: f64) -> f64 {
    (f.correction().offset_rad - offset(t)).to_degrees()
}

#[test]
fn the_rigid_constraint_recovers_the_offset_of_a_still_shoulder_on_a_swaying_trunk() {
    for raw in [false, true] {
        let mut f = ShoulderHeading::new(EXACT, BodyModel::default());
        assert!(!f.status().active);
        let jump = run(&mut f, 0.0, 60.0, SWAY, raw);
        let (e, s) = (error_deg(&f, 60.0), f.status());
        assert!(e.abs() < 0.1, "raw {raw}: {e}° {s:?}");
        assert!(s.updates.rigid > 500, "{s:?}");
        assert!(!s.needs_motion && !s.cannot_see, "{s:?}");
        assert!((s.drift_rate_deg_per_min - 7.2).abs() < 3.0, "{s:?}");
        // At most `max_step_sigma` per update, plus the rate's extrapolation between them.
        assert!(
            jump <= 2.0 * ShoulderSettings::DEFAULT.max_step_sigma,
            "{jump}"
        );
    }
}

#[test]
fn the_joint_centre_constraint_recovers_the_offset_when_the_trunk_shifts() {
    let mut f = ShoulderHeading::new(EXACT, BodyModel::default());
    run(&mut f, 0.0, 60.0, SHIFT, true);
    let (e, s) = (error_deg(&f, 60.0), f.status());
    assert!(e.abs() < 0.1, "{e}° {s:?}");
    assert!(s.updates.centre > 500 && s.updates.rigid == 0, "{s:?}");
    let lever = DVec3::from_array(s.upper_arm_lever_m);
    assert!((lever - true_lever_m()).length() < 3e-3, "{lever}");
    // Quaternions alone see nothing here: the offset stays where calibration left it.
    let mut q = ShoulderHeading::new(ShoulderSettings::DEFAULT, BodyModel::default());
    run(&mut q, 0.0, 60.0, SHIFT, false);
    assert_eq!(q.correction().offset_rad, 0.0);
    assert!(q.status().cannot_see, "{:?}", q.status());
}

#[test]
fn at_rest_it_holds_and_says_when_it_cannot_see() {
    let mut f = ShoulderHeading::new(ShoulderSettings::DEFAULT, BodyModel::default());
    run(&mut f, 0.0, 40.0, SWAY, false);
    // Everything still for two minutes: once the last sway has left the rigid window, only
    // the learnt drift rate moves δ.
    let t0 = 40.0;
    let settle = ShoulderSettings::DEFAULT.rigid_window_max_s + 1.0;
    run(&mut f, t0, t0 + settle, STILL, true);
    let (learnt, at) = (f.status(), f.correction().offset_rad);
    run(&mut f, t0 + settle, t0 + 120.0, STILL, true);
    let s = f.status();
    let expected = at + learnt.drift_rate_deg_per_min.to_radians() / 60.0 * (120.0 - settle);
    assert!((f.correction().offset_rad - expected).abs() < 1e-6, "{s:?}");
    assert!(
        s.at_rest && s.last_update_age_s.is_some_and(|a| a > 115.0),
        "{s:?}"
    );
    assert!(
        s.cannot_see && s.sigma_deg > learnt.sigma_deg,
        "{s:?} vs {learnt:?}"
    );
    // The trunk sways again: it sees again.
    run(&mut f, t0 + 120.0, t0 + 160.0, SWAY, false);
    let s = f.status();
    assert!(
        !s.cannot_see && error_deg(&f, t0 + 160.0).abs() < 0.2,
        "{s:?}"
    );
}

#[test]
fn heading_reset_and_rebase_move_the_estimate_as_documented() {
    let mut f = ShoulderHeading::new(ShoulderSettings::DEFAULT, BodyModel::default());
    run(&mut f, 0.0, 30.0, SWAY, false);
    let before = f.correction();
    f.rebase(0.25);
    let after = f.correction();
    assert!((after.offset_rad - before.offset_rad - 0.25).abs() < 1e-12);
    assert_eq!(after.sigma_rad, before.sigma_rad);
    // A heading reset: rebased, then pulled toward 0 by the reset's own σ (3°).
    f.rebase(-0.25);
    f.heading_reset(-before.offset_rad);
    let reset = f.correction();
    assert!(reset.offset_rad.abs() < 1e-3, "{reset:?}");
    assert!(reset.sigma_rad <= before.sigma_rad, "{reset:?}");
    f.reset();
    assert_eq!(f.correction().offset_rad, 0.0);
    assert!(!f.status().active);
}

/// The documented rebase keeps the corrected shoulder where it was: new headings turn
/// each calibrated segment by `R_Y(−Δψ_i)` (docs/CONVENTIONS.md), and rebasing by
/// `Δψ_upper_arm − Δψ_torso` undoes that in `G_t⁻¹ · R_Y(δ) · G_ua`.
#[test]
fn rebasing_by_the_heading_changes_keeps_the_corrected_shoulder() {
    let mut f = ShoulderHeading::new(ShoulderSettings::DEFAULT, BodyModel::default());
    run(&mut f, 0.0, 20.0, SWAY, false);
    let g = input(20.0, SWAY, false);
    let (dt, du) = (0.4, -0.9);
    let shoulder = |f: &ShoulderHeading, torso: DQuat, upper: DQuat| {
        torso.conjugate() * f.upper_arm_correction() * upper
    };
    let before = shoulder(&f, g.torso, g.upper_arm);
    f.rebase(du - dt);
    let after = shoulder(
        &f,
        DQuat::from_rotation_y(-dt) * g.torso,
        DQuat::from_rotation_y(-du) * g.upper_arm,
    );
    assert!(rotation_angle(before, after) < 1e-9);
}

#[test]
fn the_range_of_motion_pulls_an_impossible_heading_back() {
    // No rigid or joint-centre information (arm moving, trunk still); the calibration is
    // 30° off and the arm reaches its limits. Exact data: the offset is constant 30°.
    let settings = ShoulderSettings {
        initial_offset_sigma_deg: 30.0,
        initial_rate_sigma_deg_per_min: 0.1,
        ..ShoulderSettings::DEFAULT
    };
    let mut f = ShoulderHeading::new(settings, BodyModel::default());
    let truth = 30f64.to_radians();
    for k in 0..12_000 {
        let t = k as f64 / 100.0;
        // Arm horizontal, sweeping the plane from −55° to 145° and back.
        let plane = (45.0 + 100.0 * (0.2 * t).sin()).to_radians();
        let upper = DQuat::from_rotation_y(plane);
        let sample = ShoulderInput {
            torso: DQuat::IDENTITY,
            upper_arm: DQuat::from_rotation_y(-truth) * upper,
            rates_segment_radps: None,
            accel_segment_mps2: None,
        };
        f.update(t, &sample);
    }
    let e = (f.correction().offset_rad - truth).to_degrees();
    let s = f.status();
    assert!(e.abs() < 10.0, "{e}° {s:?}");
    assert!(s.updates.range_of_motion >= 5 && s.cannot_see, "{s:?}");
}

#[test]
fn ignores_bad_input_and_time_going_back() {
    let mut f = ShoulderHeading::new(ShoulderSettings::DEFAULT, BodyModel::default());
    run(&mut f, 0.0, 5.0, SWAY, true);
    let before = f.correction();
    let nan = ShoulderInput {
        torso: DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0),
        ..input(6.0, SWAY, true)
    };
    f.update(6.0, &nan);
    f.update(1.0, &input(1.0, SWAY, true));
    assert_eq!(f.correction(), before);
}
