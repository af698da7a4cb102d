//! The live pipeline's shoulder heading correction on the simulated subject with its sensors'
//! headings drifting (torso and upper arm 20 °/min apart): simulator wire bytes → decoder →
//! board quaternions with gyros and accelerometers → guided T+N calibration (following the
//! cues) → the shoulder and elbow filters of the arm's chain → joint angles, against the
//! truth along the varied script (the trunk swaying and turning), after the first minute; and
//! the heading-reset advice: none while the filter tracks, `h` when a still trunk leaves it
//! blind, and correct angles after pressing it.

use armcap::config::Config;
use armcap::engine::status::ShoulderState;
use armcap::heading::HeadingCorrection;
use armcap::kinematics::{BodyModel, SegmentOrientations, Side, joint_angles};
use armcap::pipeline::CalibrationRequest;
use armcap::sim::SimMotion;

use crate::support::harness::Harness;

/// Per-sensor heading drift, °/min (torso, upper arm, forearm): the shoulder study's fast case.
const DRIFT_DEG_PER_MIN: [f64; 3] = [10.0, -10.0, 4.0];
/// Scoring starts this long after the calibration, s (the study's first minute).
const SCORE_FROM_S: f64 = 60.0;
/// The shoulder plane is scored only with the true elevation above this, ° (as the study).
const PLANE_MIN_ELEVATION_DEG: f64 = 20.0;
/// The study's causal target with a rigid skin: plane and rotation RMS within this, °.
const CAUSAL_BOUND_DEG: f64 = 4.0;
/// The header's heading-reset prompt.
const PROMPT: &str = "may have drifted up to";

fn drifting(mode: HeadingCorrection, trunk_scale: f64) -> Config {
    let mut cfg = Config::default();
    cfg.simulator.motion = SimMotion::Varied;
    cfg.simulator.varied_trunk_scale = trunk_scale;
    cfg.simulator.heading_drift_deg_per_min = DRIFT_DEG_PER_MIN;
    cfg.simulator.heading_walk_deg_per_sqrt_min = 1.0;
    cfg.calibration.heading_correction = Some(mode);
    cfg
}

fn calibrated(cfg: &Config) -> Harness {
    let mut h = Harness::new(cfg);
    h.run_until(2.0);
    h.calibrate();
    h
}

/// Shoulder plane (when scored) and rotation errors against the truth now, degrees.
fn shoulder_errors(h: &Harness) -> (Option<f64>, f64) {
    let out = h.pipeline().arm_output(Side::Right).expect("calibrated");
    let truth = SegmentOrientations::from_array(h.sim.sim.truth_at(h.now_s).segments);
    let want = joint_angles(&BodyModel::default(), &truth);
    let wrap = |a: f64| (a + 540.0).rem_euclid(360.0) - 180.0;
    let plane = (want.plane_valid && want.shoulder_elevation_deg > PLANE_MIN_ELEVATION_DEG)
        .then(|| wrap(out.angles.shoulder_plane_deg - want.shoulder_plane_deg));
    let rotation = wrap(out.angles.shoulder_rotation_deg - want.shoulder_rotation_deg);
    (plane, rotation)
}

/// What a scored run saw.
#[derive(Debug, Default)]
struct Run {
    plane_rms_deg: f64,
    rotation_rms_deg: f64,
    /// Scored instants at which the header asked for `h`.
    prompts: usize,
    /// Scored instants at which it asked while the filter could see the heading.
    prompts_while_seeing: usize,
    /// Scored instants at which the status said the filter cannot see.
    blind: usize,
    scored: usize,
}

/// Run `minutes` after the calibration, scoring every 0.5 s after the first minute.
fn run_scored(h: &mut Harness, minutes: f64) -> Run {
    let start = h.now_s;
    let (mut plane, mut rotation, mut run) = ((0.0, 0usize), 0.0, Run::default());
    while h.now_s < start + minutes * 60.0 {
        h.run_until(h.now_s + 0.5);
        if h.now_s - start < SCORE_FROM_S {
            continue;
        }
        let (p, r) = shoulder_errors(h);
        if let Some(p) = p {
            plane = (plane.0 + p * p, plane.1 + 1);
        }
        rotation += r * r;
        run.scored += 1;
        let (prompt, blind) = (
            header(h).contains(PROMPT),
            shoulder_state(h) == Some(ShoulderState::CannotSee),
        );
        run.prompts += usize::from(prompt);
        run.prompts_while_seeing += usize::from(prompt && !blind);
        run.blind += usize::from(blind);
    }
    run.plane_rms_deg = (plane.0 / plane.1.max(1) as f64).sqrt();
    run.rotation_rms_deg = (rotation / run.scored.max(1) as f64).sqrt();
    run
}

fn header(h: &Harness) -> String {
    let backend = ratatui::backend::TestBackend::new(200, 50);
    let mut t = ratatui::Terminal::new(backend).expect("terminal");
    t.draw(|f| armcap::ui::render(f, &h.app)).expect("draw");
    let screen = format!("{}", t.backend());
    screen.lines().next().unwrap_or_default().to_string()
}

fn shoulder_state(h: &Harness) -> Option<ShoulderState> {
    let s = h.sim.engine.status(h.now_s);
    s.heading_correction.shoulder.and_then(|s| s.state)
}

/// With the correction on, shoulder plane and rotation stay within the study's causal bound
/// after the first minute, the filter tracks nearly all the time (the study: blind 0–4 % of
/// it), and `h` is asked for only while it is blind; with it off the same subject's shoulder
/// drifts by tens of degrees (and the drift bound asks for `h`).
#[test]
fn the_live_shoulder_correction_holds_plane_and_rotation_against_drift() {
    let mut on = calibrated(&drifting(HeadingCorrection::Both, 1.0));
    let corrected = run_scored(&mut on, 3.0);
    eprintln!("shoulder correction on: {corrected:?}");
    let status = on.sim.engine.status(on.now_s);
    let shoulder = status.heading_correction.shoulder.expect("shoulder status");
    eprintln!("{shoulder:?}");
    let mut off = calibrated(&drifting(HeadingCorrection::Elbow, 1.0));
    let drifted = run_scored(&mut off, 3.0);
    eprintln!("shoulder correction off: {drifted:?}");
    assert!(
        corrected.plane_rms_deg < CAUSAL_BOUND_DEG && corrected.rotation_rms_deg < CAUSAL_BOUND_DEG,
        "{corrected:?}"
    );
    assert!(
        drifted.plane_rms_deg > 10.0 && drifted.rotation_rms_deg > 10.0,
        "the drift must show without the correction: {drifted:?}"
    );
    assert!(shoulder.applied && shoulder.updates.is_some_and(|u| u.rigid > 0));
    assert_eq!(corrected.prompts_while_seeing, 0, "{corrected:?}");
    assert_eq!(corrected.prompts, corrected.blind, "{corrected:?}");
    assert!(
        corrected.blind * 10 < corrected.scored,
        "the filter must see the heading most of the time: {corrected:?}"
    );
    assert!(drifted.prompts > 0, "{drifted:?}");
}

/// A still trunk leaves the filter blind: the header asks for `h`, and pressing it gives
/// correct shoulder angles again (and no prompt until it is blind once more).
#[test]
fn a_blind_shoulder_filter_asks_for_h_and_the_reset_gives_correct_angles() {
    let mut h = calibrated(&drifting(HeadingCorrection::Both, 0.0));
    let blind = run_scored(&mut h, 2.0);
    eprintln!("still trunk: {blind:?}");
    assert_eq!(shoulder_state(&h), Some(ShoulderState::CannotSee));
    assert!(header(&h).contains(PROMPT), "{}", header(&h));
    assert!(blind.rotation_rms_deg > CAUSAL_BOUND_DEG, "{blind:?}");
    h.request(CalibrationRequest::HeadingReset);
    let start = h.now_s;
    while h
        .engine()
        .calibrations()
        .finished_at_s()
        .is_none_or(|f| f < start)
    {
        h.run_until(h.now_s + 0.1);
        assert!(h.now_s < start + 30.0, "the heading reset did not finish");
    }
    let after = header(&h);
    assert!(!after.contains(PROMPT), "{after}");
    let mut worst = 0.0f64;
    let reset_at = h.now_s;
    while h.now_s < reset_at + 5.0 {
        h.run_until(h.now_s + 0.25);
        let (p, r) = shoulder_errors(&h);
        worst = worst.max(r.abs()).max(p.map_or(0.0, f64::abs));
    }
    assert!(worst < CAUSAL_BOUND_DEG, "after h: worst {worst:.2}°");
}

/// The arm's whole heading state, shoulder filter included, seeds a replay: a chain that
/// continues from its own state read back from JSON reads what the chain that kept it does.
#[test]
fn the_heading_state_seeds_a_replay_with_the_shoulder_filter() {
    let cfg = drifting(HeadingCorrection::Both, 1.0);
    let (mut kept, mut seeded) = (calibrated(&cfg), calibrated(&cfg));
    kept.run_until(kept.now_s + 20.0);
    seeded.run_until(seeded.now_s + 20.0);
    let seed = seeded.pipeline().heading_seed().expect("seed");
    let text = seed.to_string();
    assert!(text.contains("shoulder_filter"), "{text:.200}");
    let back: serde_json::Value = serde_json::from_str(&text).expect("json");
    assert!(
        seeded.pipeline_mut().apply_heading_seed(&back),
        "the seed must parse back"
    );
    kept.run_until(kept.now_s + 30.0);
    seeded.run_until(seeded.now_s + 30.0);
    let status = |h: &Harness| h.pipeline().heading_correction_status(Side::Right);
    assert_eq!(status(&seeded).shoulder, status(&kept).shoulder);
    assert_eq!(status(&seeded).elbow, status(&kept).elbow);
}
