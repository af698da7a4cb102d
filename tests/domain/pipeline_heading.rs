//! The live pipeline's elbow heading correction on the simulated subject with its DMP-like
//! heading drift switched up: simulator wire bytes → decoder → board quaternions (independent
//! headings, drifting) → guided T+N calibration (following the cues) → heading correction →
//! joint angles, compared with the truth along the paper's movement script; and what the
//! correction does when the calibration changes (heading reset, undo, a new calibration).

use armcap::config::Config;
use armcap::heading::HeadingCorrection;
use armcap::kinematics::{BodyModel, SegmentOrientations, joint_angles};
use armcap::pipeline::CalibrationRequest;

use crate::support::harness::Harness;

/// Per-sensor heading drift of the test subject, °/min (torso, upper arm, forearm): upper arm
/// and forearm drift apart at 16 °/min.
const DRIFT_DEG_PER_MIN: [f64; 3] = [3.0, 8.0, -8.0];

fn drifting(mode: HeadingCorrection) -> Config {
    let mut cfg = Config::default();
    if std::env::var("NODRIFT").is_err() {
        cfg.simulator.heading_drift_deg_per_min = DRIFT_DEG_PER_MIN;
        cfg.simulator.heading_walk_deg_per_sqrt_min = 1.0;
    }
    cfg.calibration.heading_correction = Some(mode);
    cfg
}

/// Elbow flexion and forearm rotation errors against the truth at `h.now_s`, degrees.
fn elbow_errors(h: &Harness) -> [f64; 2] {
    let out = h
        .pipeline()
        .arm_output(armcap::kinematics::Side::Right)
        .expect("calibrated output");
    let truth = SegmentOrientations::from_array(h.sim.sim.truth_at(h.now_s).segments);
    let want = joint_angles(&BodyModel::default(), &truth);
    let wrap = |a: f64| (a + 540.0).rem_euclid(360.0) - 180.0;
    [
        out.angles.elbow_flexion_deg - want.elbow_flexion_deg,
        wrap(out.angles.forearm_rotation_deg - want.forearm_rotation_deg),
    ]
}

/// (RMS, worst) of both elbow errors from `from_s` to `to_s` after the calibration, every 0.1 s.
fn run_scored(h: &mut Harness, from_s: f64, to_s: f64) -> [(f64, f64); 2] {
    let start = h.now_s;
    let (mut sq, mut worst, mut n) = ([0.0; 2], [0.0f64; 2], 0usize);
    let mut t = start;
    while t < start + to_s {
        t += 0.1;
        h.run_until(t);
        if t - start < from_s {
            continue;
        }
        let e = elbow_errors(h);
        for i in 0..2 {
            sq[i] += e[i] * e[i];
            worst[i] = worst[i].max(e[i].abs());
        }
        n += 1;
    }
    std::array::from_fn(|i| ((sq[i] / n as f64).sqrt(), worst[i]))
}

/// Ask for `request` and run until the guided sequence it starts has finished.
fn finish(h: &mut Harness, request: CalibrationRequest) {
    h.request(request);
    let start = h.now_s;
    while h
        .engine()
        .calibrations()
        .finished_at_s()
        .is_none_or(|f| f < start)
    {
        h.run_until(h.now_s + 0.1);
        assert!(h.now_s < start + 30.0, "{request:?} did not finish");
    }
}

fn calibrated(cfg: &Config) -> Harness {
    let mut h = Harness::new(cfg);
    h.run_until(0.5);
    h.calibrate();
    h
}

/// Ten minutes of the script at 16 °/min relative drift, corrected: within 2° of the truth, and
/// as good as the same subject without any drift where that is not (the script's fast elbow
/// flexion to 140°, near the forearm twist's singularity, peaks at ≈2.4° with or without drift
/// or correction). Without the correction the errors are tens of degrees.
#[test]
fn ten_minutes_of_drift_read_as_well_as_no_drift() {
    let mut still = Config::default();
    still.calibration.heading_correction = Some(HeadingCorrection::Off);
    let [flexion_ref, forearm_ref] = run_scored(&mut calibrated(&still), 60.0, 600.0);
    eprintln!("no drift, uncorrected: flexion {flexion_ref:?}, forearm {forearm_ref:?}");
    let mut on = calibrated(&drifting(HeadingCorrection::Elbow));
    let [flexion, forearm] = run_scored(&mut on, 60.0, 600.0);
    eprintln!("drift, corrected: flexion {flexion:?}, forearm rotation {forearm:?}");
    let mut off = calibrated(&drifting(HeadingCorrection::Off));
    let [flexion_off, forearm_off] = run_scored(&mut off, 60.0, 600.0);
    eprintln!("drift, uncorrected: flexion {flexion_off:?}, forearm rotation {forearm_off:?}");
    for (got, floor) in [(flexion, flexion_ref), (forearm, forearm_ref)] {
        assert!(
            got.0 < 1.0 && got.0 < floor.0 + 0.3,
            "RMS {got:?} vs {floor:?}"
        );
        // Within 2° of the truth, or where the drift-free reading itself is further off,
        // no worse than it.
        assert!(got.1 < floor.1.max(2.0) + 0.1, "worst {got:?} vs {floor:?}");
    }
    assert!(
        flexion_off.0 > 10.0 && forearm_off.0 > 10.0,
        "the drift must show without the correction: {flexion_off:?} {forearm_off:?}"
    );
    let status = on
        .pipeline()
        .heading_correction_status(armcap::kinematics::Side::Right);
    let elbow = status.elbow.expect("elbow status");
    assert!(elbow.active && !elbow.needs_motion, "{elbow:?}");
    let rate = DRIFT_DEG_PER_MIN[1] - DRIFT_DEG_PER_MIN[2];
    assert!(
        (elbow.drift_rate_deg_per_min - rate).abs() < 3.0,
        "{elbow:?}"
    );
    let shoulder = status.shoulder_drift.expect("shoulder status");
    assert!(
        shoulder.reset_due && shoulder.expected_deg > 20.0,
        "{shoulder:?}"
    );
    assert!(
        off.pipeline()
            .heading_correction_status(armcap::kinematics::Side::Right)
            .elbow
            .is_none()
    );
    // The estimate ran while off: switching on corrects at once.
    off.pipeline_mut()
        .set_heading_correction(HeadingCorrection::Elbow);
    let e = elbow_errors(&off);
    assert!(
        e.iter().all(|x| x.abs() < 2.5),
        "{e:?} right after switching on"
    );
}

#[test]
fn a_heading_reset_and_its_undo_rebase_the_correction() {
    let mut h = calibrated(&drifting(HeadingCorrection::Elbow));
    let t = h.now_s;
    h.run_until(t + 90.0);
    let before = h
        .pipeline()
        .heading_correction_status(armcap::kinematics::Side::Right)
        .elbow
        .expect("status");
    let headings = h
        .engine()
        .calibration()
        .expect("cal")
        .calibration
        .primary()
        .heading_rad;
    // A heading reset (`h`) re-solves the headings from a T-pose: the elbow keeps its estimate,
    // moved by the change of relative heading, so the corrected forearm does not jump.
    finish(&mut h, CalibrationRequest::HeadingReset);
    let after = h
        .pipeline()
        .heading_correction_status(armcap::kinematics::Side::Right)
        .elbow
        .expect("status");
    let new = h
        .engine()
        .calibration()
        .expect("cal")
        .calibration
        .primary()
        .heading_rad;
    let shift = ((new[2] - headings[2]) - (new[1] - headings[1])).to_degrees();
    let moved = after.offset_deg - before.offset_deg;
    let drift_meanwhile = (h.now_s - t - 90.0) * before.drift_rate_deg_per_min / 60.0;
    assert!(
        (moved - shift - drift_meanwhile).abs() < 2.0,
        "offset moved {moved:.2}°, headings by {shift:.2}°"
    );
    assert!(
        after.sigma_deg < 2.0 && shift.abs() > 5.0,
        "{after:?} {shift}"
    );
    let shoulder = h
        .pipeline()
        .heading_correction_status(armcap::kinematics::Side::Right)
        .shoulder_drift
        .expect("s");
    assert!(
        shoulder.since_reset_s < 2.0,
        "the heading reset resets the detector"
    );
    let [flexion, forearm] = run_scored(&mut h, 0.0, 20.0);
    assert!(
        flexion.1 < 2.0 && forearm.1 < 2.0,
        "{flexion:?} {forearm:?}"
    );
    // Undo goes back to the old headings (same mountings): rebased back, still tracking.
    h.request(CalibrationRequest::Undo);
    let [flexion, forearm] = run_scored(&mut h, 0.0, 10.0);
    assert!(
        flexion.1 < 2.0 && forearm.1 < 2.0,
        "{flexion:?} {forearm:?}"
    );
}

#[test]
fn a_new_calibration_starts_the_correction_again() {
    let mut h = calibrated(&drifting(HeadingCorrection::Elbow));
    let t = h.now_s;
    h.run_until(t + 60.0);
    let status = |h: &Harness| {
        h.pipeline()
            .heading_correction_status(armcap::kinematics::Side::Right)
            .elbow
            .expect("status")
    };
    let before = status(&h);
    assert!(
        before.offset_deg.abs() > 10.0 && before.sigma_deg < 1.0,
        "{before:?}"
    );
    // New mountings: the estimate referred to the old ones and starts again.
    finish(&mut h, CalibrationRequest::Guided);
    let fresh = status(&h);
    assert!(
        fresh.offset_deg.abs() < 1.0 && fresh.sigma_deg > 2.0,
        "{fresh:?}"
    );
    let [flexion, forearm] = run_scored(&mut h, 30.0, 60.0);
    assert!(
        flexion.1 < 2.5 && forearm.1 < 2.5,
        "{flexion:?} {forearm:?}"
    );
}

/// The screen shows the correction as it runs: the filter pane's bottom line carries the
/// forearm offset and its confidence, and once the shoulder's expected heading error passes
/// the threshold the header asks for a heading reset, saying elevation is unaffected; the reset
/// clears the prompt.
#[test]
fn the_screen_shows_the_correction_and_asks_for_a_heading_reset_when_due() {
    let sized = |h: &Harness, w: u16, rows: u16| {
        let backend = ratatui::backend::TestBackend::new(w, rows);
        let mut t = ratatui::Terminal::new(backend).expect("terminal");
        t.draw(|f| armcap::ui::render(f, &h.app)).expect("draw");
        format!("{}", t.backend())
    };
    let screen = |h: &Harness| sized(h, 200, 50);
    let mut h = calibrated(&drifting(HeadingCorrection::Elbow));
    h.refresh();
    let first = screen(&h);
    assert!(first.contains("heading: elbow δ"), "{first}");
    assert!(!first.contains("may have drifted up to"), "{first}");
    let t = h.now_s;
    h.run_until(t + 90.0);
    h.refresh();
    let due = screen(&h);
    let header = due.lines().next().expect("header");
    assert!(
        header.contains("shoulder may have drifted up to") && header.contains("°: h"),
        "{header}"
    );
    // At 80×24 too: the field ranks beside the link state.
    let small = sized(&h, 80, 24);
    let header = small.lines().next().expect("header");
    assert!(header.contains("drifted up to"), "{small}");
    let status = h
        .pipeline()
        .heading_correction_status(armcap::kinematics::Side::Right);
    let elbow = status.elbow.expect("elbow");
    let shown = format!("δ {:+.1}° ±{:.1}°", elbow.offset_deg, elbow.sigma_deg);
    assert!(due.contains(&shown), "{shown} not on screen\n{due}");
    assert!(elbow.offset_deg.abs() > 10.0, "{elbow:?}");
    finish(&mut h, CalibrationRequest::HeadingReset);
    h.refresh();
    let after = screen(&h);
    assert!(
        !after
            .lines()
            .next()
            .expect("header")
            .contains("drifted up to"),
        "{after}"
    );
}

/// A subject whose sensors do not drift is never asked for a heading reset: the shoulder's
/// bound follows the elbow's measured drift (none) instead of a prior that grows with time, and
/// stays small for ten minutes. The same bound grows past the threshold when the sensors drift
/// (the test above).
#[test]
fn a_drift_free_subject_is_never_asked_for_a_heading_reset() {
    let mut cfg = Config::default();
    cfg.calibration.heading_correction = Some(HeadingCorrection::Elbow);
    let mut h = calibrated(&cfg);
    let start = h.now_s;
    let mut worst: f64 = 0.0;
    while h.now_s < start + 600.0 {
        h.run_until(h.now_s + 5.0);
        let s = h.sim.engine.status(h.now_s);
        let shoulder = s.heading_correction.shoulder.expect("the shoulder's bound");
        worst = worst.max(shoulder.bound_deg);
        assert!(
            !shoulder.reset_due,
            "asked for h at {:.0} s: {shoulder:?}",
            h.now_s - start
        );
        assert!(
            !h.app
                .arm()
                .heading
                .shoulder
                .as_ref()
                .is_some_and(|v| v.reset_due)
        );
    }
    println!("drift-free subject: largest shoulder bound in 10 min {worst:.2}°");
    assert!(worst < 5.0, "bound {worst:.2}°");
}
