//! Both arms with the simulated subject's five boards (torso, right upper arm and forearm, left
//! upper arm and forearm, ids 0–4 as the built-in five-sensor map): one guided T+N calibration
//! calibrates both arms and each arm's angles follow the simulator's truth of that arm; the
//! set-up checks name the left and right arm boards swapped, or one arm's upper arm and forearm
//! swapped on that arm; undo and the heading reset act on both arms; the guided assignment
//! learns all five boards; the status carries `arms.right` and `arms.left` with the angles and
//! the truth.

use armcap::calibration::Phase;
use armcap::calibration::plausibility::{SetupFault, SwapVerdict};
use armcap::config::{Config, SensorConfig};
use armcap::engine::EngineCommand;
use armcap::engine::EngineOptions;
use armcap::engine::command::AssignStep;
use armcap::engine::harness::SimHarness;
use armcap::kinematics::{Arms, BodySegment, Segment, Side};
use armcap::pipeline::CalibrationRequest;
use armcap::setup::AssignmentPhase;

/// Largest error of any of an arm's five angles against that arm's truth over one loop of the
/// script after one calibration, degrees (measured ≤ 1.79° right, ≤ 1.60° left with the
/// default noise, seeds 7, 21, 64: the boards' quaternion noise, Q14 rounding and up to one
/// sample of lag between the output and the truth now).
const ANGLE_TOLERANCE_DEG: f64 = 3.0;
/// Simulated time allowed for a guided calibration, s.
const CALIBRATION_WITHIN_S: f64 = 40.0;
/// Simulated time allowed after a calibration for the motion checks' verdicts, s.
const VERDICT_WITHIN_S: f64 = 45.0;
/// Simulated time allowed for the five assignment steps, s.
const ASSIGNMENT_WITHIN_S: f64 = 50.0;

/// A both-arms configuration (the built-in five-sensor map) of a subject drawn from `seed`.
fn both(seed: u64) -> Config {
    let mut cfg = Config::with_arms(Arms::Both);
    cfg.simulator.seed = seed;
    cfg
}

/// The sensor map of `cfg` with the segments in `order` given ids 0–4.
fn mapped(mut cfg: Config, order: [BodySegment; 5]) -> Config {
    for (s, segment) in cfg.sensors.iter_mut().zip(order) {
        *s = SensorConfig { segment, ..*s };
    }
    cfg
}

fn arm(segment: Segment, side: Side) -> BodySegment {
    BodySegment::arm(segment, side)
}

fn harness(cfg: &Config) -> SimHarness {
    SimHarness::new(cfg, EngineOptions::default()).with_probe()
}

/// Calibrate from now (guided T+N); panics if it fails or takes too long.
fn calibrate(h: &mut SimHarness) -> f64 {
    h.command(EngineCommand::Calibrate(CalibrationRequest::Guided));
    let (start, generation) = (h.now_s, h.engine.calibration_changes());
    while h.engine.calibration_changes() == generation {
        h.step(0.01);
        if let Phase::Failed(why) = h.engine.calibrations().phase() {
            panic!("calibration failed: {why}");
        }
        assert!(h.now_s < start + CALIBRATION_WITHIN_S, "no calibration");
    }
    h.now_s
}

/// Below this elevation the plane of elevation is not compared, degrees: near the hanging arm
/// it is ill-conditioned (at 11° of elevation a 0.7° error of the arm's direction turns the
/// plane by 4°).
const PLANE_FROM_ELEVATION_DEG: f64 = 30.0;

/// The worst angle error of the arm on `side` against its truth now, degrees (the plane of
/// elevation only where it is well defined).
fn arm_error(h: &SimHarness, side: Side) -> f64 {
    let out = h.engine.pipeline().arm_output(side).expect("calibrated");
    let truth = h.sim.truth_of(side, h.now_s).expect("simulated").angles;
    let got = out.angles.values();
    let want = truth.values();
    (0..5)
        .filter(|&i| i != 0 || (out.angles.plane_valid && want[1] >= PLANE_FROM_ELEVATION_DEG))
        .map(|i| ((got[i] - want[i] + 540.0).rem_euclid(360.0) - 180.0).abs())
        .fold(0.0, f64::max)
}

/// The worst error of each arm (right, left) over `span_s` from now, sampled every 0.1 s.
fn worst_errors(h: &mut SimHarness, span_s: f64) -> [f64; 2] {
    let mut worst = [0.0f64; 2];
    let end = h.now_s + span_s;
    while h.now_s < end {
        h.run_until(h.now_s + 0.1);
        for (w, side) in worst.iter_mut().zip([Side::Right, Side::Left]) {
            *w = w.max(arm_error(h, side));
        }
    }
    worst
}

#[test]
fn one_calibration_calibrates_both_arms_and_each_follows_its_truth() {
    for seed in [7, 21, 64] {
        let mut h = harness(&both(seed));
        h.run_until(1.0);
        calibrate(&mut h);
        let c = h.engine.calibrations().current().expect("calibrated");
        let sides: Vec<Side> = c.calibration.arms().iter().map(|a| a.side).collect();
        assert_eq!(sides, [Side::Right, Side::Left], "seed {seed}");
        assert!(c.calibration.suspected().is_empty(), "seed {seed}");
        let [right, left] = worst_errors(&mut h, 33.0);
        println!("seed {seed}: worst right {right:.2}°, left {left:.2}°");
        assert!(right < ANGLE_TOLERANCE_DEG, "seed {seed}: right {right}");
        assert!(left < ANGLE_TOLERANCE_DEG, "seed {seed}: left {left}");
    }
}

#[test]
fn the_two_arms_move_differently() {
    let mut h = harness(&both(7));
    h.run_until(1.0);
    calibrate(&mut h);
    let mut largest = 0.0f64;
    for _ in 0..100 {
        h.run_until(h.now_s + 0.2);
        let out = |side| h.engine.pipeline().arm_output(side).expect("c").angles;
        let (r, l) = (out(Side::Right).values(), out(Side::Left).values());
        largest = largest.max((r[1] - l[1]).abs());
    }
    assert!(
        largest > 20.0,
        "the elevations differ by {largest}° at most"
    );
}

/// The set-up faults suspected once both arms' motion checks decided (or the time passed).
fn faults_after_motion(cfg: &Config) -> Vec<(Side, SetupFault)> {
    let mut h = harness(cfg);
    h.run_until(1.0);
    let done = calibrate(&mut h);
    let decided = |h: &SimHarness| {
        [Side::Right, Side::Left].iter().all(|&s| {
            let v = h.engine.calibrations().arm_verdicts(s).expect("arm");
            v.0.is_some() && v.1.is_some()
        })
    };
    while !decided(&h) && h.now_s < done + VERDICT_WITHIN_S {
        h.step(0.01);
    }
    let c = h.engine.calibrations().current().expect("calibrated");
    c.calibration.suspected()
}

#[test]
fn left_and_right_boards_swapped_are_named_arms_swapped() {
    use Segment::{Forearm, UpperArm};
    let cfg = mapped(
        both(7),
        [
            BodySegment::TORSO,
            arm(UpperArm, Side::Left),
            arm(Forearm, Side::Left),
            arm(UpperArm, Side::Right),
            arm(Forearm, Side::Right),
        ],
    );
    let faults = faults_after_motion(&cfg);
    assert!(
        faults.contains(&(Side::Right, SetupFault::ArmsSwapped))
            && faults.contains(&(Side::Left, SetupFault::ArmsSwapped)),
        "{faults:?}"
    );
}

#[test]
fn upper_arm_and_forearm_swapped_on_one_arm_are_named_for_that_arm() {
    use Segment::{Forearm, UpperArm};
    for side in [Side::Left, Side::Right] {
        let other = if side == Side::Left {
            Side::Right
        } else {
            Side::Left
        };
        let mut order = [
            BodySegment::TORSO,
            arm(UpperArm, Side::Right),
            arm(Forearm, Side::Right),
            arm(UpperArm, Side::Left),
            arm(Forearm, Side::Left),
        ];
        let i = order
            .iter()
            .position(|s| *s == arm(UpperArm, side))
            .expect("i");
        order.swap(i, i + 1);
        let cfg = mapped(both(11), order);
        let mut h = harness(&cfg);
        h.run_until(1.0);
        let done = calibrate(&mut h);
        let verdict = |h: &SimHarness, s| h.engine.calibrations().arm_verdicts(s).expect("v").0;
        while verdict(&h, side).is_none() && h.now_s < done + VERDICT_WITHIN_S {
            h.step(0.01);
        }
        assert_eq!(verdict(&h, side), Some(SwapVerdict::Swapped), "{side:?}");
        assert_ne!(verdict(&h, other), Some(SwapVerdict::Swapped), "{other:?}");
        let c = h.engine.calibrations().current().expect("c");
        let faults = c.calibration.suspected();
        assert!(
            faults.contains(&(side, SetupFault::ArmSensorsSwapped)),
            "{faults:?}"
        );
        assert!(!faults.iter().any(|(s, _)| *s == other), "{faults:?}");
        let warnings = c.calibration.warnings();
        let named = format!("{side} arm: upper arm and forearm look swapped");
        assert!(
            warnings.iter().any(|w| w.starts_with(&named)),
            "{warnings:?}"
        );
    }
}

#[test]
fn undo_and_the_heading_reset_act_on_both_arms() {
    let mut h = harness(&both(21));
    h.run_until(1.0);
    calibrate(&mut h);
    let first = h
        .engine
        .calibrations()
        .current()
        .expect("c")
        .calibration
        .clone();
    h.run_until(h.now_s + 3.0);
    // A heading reset (T-pose held): both arms re-solved, mountings kept, angles still true.
    h.sim.cue(h.now_s, Some(armcap::calibration::Cue::TPose));
    h.run_until(h.now_s + 2.0);
    h.command(EngineCommand::Calibrate(CalibrationRequest::HeadingReset));
    let generation = h.engine.calibration_changes();
    let start = h.now_s;
    while h.engine.calibration_changes() == generation && h.now_s < start + CALIBRATION_WITHIN_S {
        h.step(0.01);
    }
    let reset = h
        .engine
        .calibrations()
        .current()
        .expect("c")
        .calibration
        .clone();
    assert_ne!(reset, first, "the heading reset made a new calibration");
    assert_eq!(reset.arms().len(), 2, "of both arms");
    h.sim.cue(h.now_s, None);
    let [right, left] = worst_errors(&mut h, 20.0);
    assert!(
        right < ANGLE_TOLERANCE_DEG && left < ANGLE_TOLERANCE_DEG,
        "{right} {left}"
    );
    // Undo brings back the first calibration of both arms.
    h.command(EngineCommand::Calibrate(CalibrationRequest::Undo));
    h.step(0.01);
    let now = h
        .engine
        .calibrations()
        .current()
        .expect("c")
        .calibration
        .clone();
    assert_eq!(now, first);
    let [right, left] = worst_errors(&mut h, 5.0);
    assert!(
        right < ANGLE_TOLERANCE_DEG && left < ANGLE_TOLERANCE_DEG,
        "{right} {left}"
    );
}

#[test]
fn the_guided_assignment_learns_all_five_boards() {
    // The boards are worn on other segments than the map says: the simulator sends torso 3,
    // right upper arm 0, right forearm 4, left upper arm 2, left forearm 1.
    let mut cfg = both(7);
    cfg.simulator.sensor_ids = [3, 0, 4];
    cfg.simulator.left_sensor_ids = [2, 1];
    let mut h = harness(&cfg);
    h.run_until(1.0);
    let fx = h.command(EngineCommand::Assign(AssignStep::Start));
    assert!(matches!(fx.reply, Some(Ok(_))), "{:?}", fx.reply);
    let until = h.now_s + ASSIGNMENT_WITHIN_S;
    let mut cued = Vec::new();
    while h.now_s < until {
        h.run_until(h.now_s + 0.1);
        match h.engine.assignment() {
            AssignmentPhase::Step { segment, .. } => {
                if cued.last() != Some(&segment) {
                    cued.push(segment);
                }
            }
            _ => break,
        }
    }
    assert_eq!(cued.len(), 5, "{cued:?}");
    let AssignmentPhase::Proposed { proposal, .. } = h.engine.assignment() else {
        panic!("{:?}", h.engine.assignment())
    };
    let want = [
        (BodySegment::TORSO, 3),
        (arm(Segment::UpperArm, Side::Right), 0),
        (arm(Segment::Forearm, Side::Right), 4),
        (arm(Segment::UpperArm, Side::Left), 2),
        (arm(Segment::Forearm, Side::Left), 1),
    ];
    assert_eq!(proposal.ids, want);
    let fx = h.command(EngineCommand::Assign(AssignStep::Confirm));
    assert!(matches!(fx.reply, Some(Ok(_))), "{:?}", fx.reply);
    calibrate(&mut h);
    let [right, left] = worst_errors(&mut h, 20.0);
    assert!(
        right < ANGLE_TOLERANCE_DEG && left < ANGLE_TOLERANCE_DEG,
        "{right} {left}"
    );
}

#[test]
fn the_status_has_each_arm_with_its_angles_and_truth() {
    let mut h = harness(&both(7));
    h.run_until(1.0);
    calibrate(&mut h);
    h.run_until(h.now_s + 8.0);
    let json = serde_json::to_value(h.engine.status(h.now_s)).expect("json");
    assert!(
        json["angles"].is_null() && json["sim_angles"].is_null(),
        "{json}"
    );
    for side in ["right", "left"] {
        let a = &json["arms"][side];
        for key in ["angles", "sim_angles"] {
            let v = a[key]["shoulder_elevation"].as_f64();
            assert!(v.is_some(), "arms.{side}.{key}: {a}");
        }
        let (got, want) = (
            a["angles"]["elbow_flexion"].as_f64().expect("e"),
            a["sim_angles"]["elbow_flexion"].as_f64().expect("t"),
        );
        assert!(
            (got - want).abs() < ANGLE_TOLERANCE_DEG,
            "{side}: {got} vs {want}"
        );
    }
    let (r, l) = (&json["arms"]["right"], &json["arms"]["left"]);
    assert_ne!(
        r["sim_angles"], l["sim_angles"],
        "the arms move differently"
    );
}
