//! Plausibility of the set-up at and after calibration, with the simulated subject wired up
//! wrongly the way an operator would do it: upper-arm and forearm boards swapped (the
//! simulator's `sensor_ids` permuted against the configuration's map), a right arm calibrated
//! with `--side left` (and the mirror case), the torso board on the upper arm. Each must be
//! named with its cause, and 200 correct set-ups (random seeds = mountings and headings,
//! facings, sides, noise, calibration times) must never be flagged.

use armcap::calibration::HeadingMode;
use armcap::calibration::Phase;
use armcap::calibration::plausibility::{SetupFault, SideVerdict, SwapVerdict};
use armcap::config::Config;
use armcap::engine::EngineOptions;
use armcap::engine::harness::SimHarness;
use armcap::fusion::Mode;
use armcap::kinematics::Side;

use crate::support::harness::Harness;

/// Simulated time allowed after a calibration for the motion check's verdict, s: the script
/// bends the elbow within its 33 s loop.
const VERDICT_WITHIN_S: f64 = 45.0;
/// Simulated time allowed for a guided calibration, s.
const CALIBRATION_WITHIN_S: f64 = 40.0;
/// Step of simulated time, s.
const STEP_S: f64 = 0.01;

/// A set-up: the subject (simulator) and how the operator configured it.
#[derive(Clone, Copy, Debug)]
struct Setup {
    seed: u64,
    facing_deg: f64,
    left_arm: bool,
    configured_side: Side,
    sensor_ids: [u8; 3],
    noise_deg: f64,
    raw: bool,
    calibrate_at_s: f64,
    /// Host 9-axis fusion with one shared heading instead of the boards' own quaternions.
    shared_heading: bool,
}

impl Setup {
    fn correct(seed: u64) -> Setup {
        Setup {
            seed,
            facing_deg: 30.0,
            left_arm: false,
            configured_side: Side::Right,
            sensor_ids: [0, 1, 2],
            noise_deg: 0.2,
            raw: false,
            calibrate_at_s: 1.0,
            shared_heading: false,
        }
    }

    fn config(&self) -> Config {
        let mut cfg = Config::default();
        cfg.simulator.seed = self.seed;
        cfg.simulator.facing_deg = self.facing_deg;
        cfg.simulator.left = self.left_arm;
        cfg.simulator.sensor_ids = self.sensor_ids;
        cfg.simulator.noise_deg = self.noise_deg;
        cfg.simulator.raw = self.raw;
        cfg.body.side = self.configured_side;
        if self.shared_heading {
            cfg.simulator.raw = true;
            cfg.calibration.heading = HeadingMode::Shared;
            for s in &mut cfg.sensors {
                s.fusion = Mode::Host9d;
            }
        }
        cfg
    }
}

/// What the checks said about one set-up.
#[derive(Debug)]
struct Outcome {
    /// The guided calibration's failure, if it failed.
    failed: Option<String>,
    suspected: Vec<SetupFault>,
    warnings: Vec<String>,
    verdict: Option<SwapVerdict>,
    side: Option<SideVerdict>,
    /// Simulated seconds from the end of the calibration to the motion checks' verdicts.
    verdict_after_s: Option<f64>,
    /// The headless report's `calibration.warning`.
    report_warning: Option<String>,
}

/// Calibrate at `setup.calibrate_at_s`, then let the subject move until both motion checks
/// have a verdict (or [`VERDICT_WITHIN_S`] passed).
fn run(setup: &Setup) -> Outcome {
    let mut h = SimHarness::new(&setup.config(), EngineOptions::default());
    h.run_until(setup.calibrate_at_s);
    h.command(armcap::engine::EngineCommand::Calibrate(
        armcap::pipeline::CalibrationRequest::Guided,
    ));
    let start = h.now_s;
    let generation = h.engine.calibration_changes();
    while h.engine.calibration_changes() == generation {
        h.step(STEP_S);
        if let Phase::Failed(why) = h.engine.calibrations().phase() {
            return Outcome {
                failed: Some(why),
                suspected: Vec::new(),
                warnings: Vec::new(),
                verdict: None,
                side: None,
                verdict_after_s: None,
                report_warning: None,
            };
        }
        assert!(
            h.now_s < start + CALIBRATION_WITHIN_S,
            "{setup:?}: no calibration"
        );
    }
    let done = h.now_s;
    let decided = |h: &SimHarness| {
        let c = h.engine.calibrations();
        c.swap_verdict().is_some() && c.side_verdict().is_some()
    };
    while !decided(&h) && h.now_s < done + VERDICT_WITHIN_S {
        h.step(STEP_S);
    }
    let p = h.engine.calibrations();
    let q = &p
        .current()
        .expect("calibrated")
        .calibration
        .primary()
        .quality;
    let report = h.engine.status(h.now_s);
    Outcome {
        failed: None,
        suspected: q.suspected.clone(),
        warnings: q.warnings.clone(),
        verdict: p.swap_verdict(),
        side: p.side_verdict(),
        verdict_after_s: decided(&h).then_some(h.now_s - done),
        report_warning: report.calibration.warning,
    }
}

#[test]
fn swapped_arm_boards_are_named_once_the_elbow_moves() {
    for seed in [3, 11, 42] {
        // The board on the upper arm sends id 2 (configured as the forearm) and vice versa.
        let setup = Setup {
            sensor_ids: [0, 2, 1],
            ..Setup::correct(seed)
        };
        let o = run(&setup);
        assert_eq!(o.failed, None, "{setup:?}: the solve itself cannot see it");
        assert_eq!(o.verdict, Some(SwapVerdict::Swapped), "{setup:?}: {o:?}");
        assert_eq!(o.suspected, [SetupFault::ArmSensorsSwapped], "{o:?}");
        let first = o.warnings.first().expect("a warning");
        assert!(
            first.starts_with("upper arm and forearm look swapped"),
            "{first}"
        );
        let w = o.report_warning.expect("the JSON report carries it");
        assert!(w.contains("look swapped"), "{w}");
    }
}

#[test]
fn the_screen_says_check_the_sensors_when_the_motion_finds_a_swap() {
    let setup = Setup {
        sensor_ids: [0, 2, 1],
        ..Setup::correct(3)
    };
    let mut h = Harness::new(&setup.config());
    h.run_until(1.0);
    let done = h.calibrate();
    assert!(h.app.setup.overlay.is_none(), "nothing found yet");
    while h.engine().calibrations().swap_verdict().is_none() && h.now_s < done + VERDICT_WITHIN_S {
        h.run_until(h.now_s + 0.1);
    }
    let o = h.app.setup.overlay.clone().expect("the finding is shown");
    assert_eq!(o.title, "Check the sensors");
    assert!(o.lines[0].contains("look swapped"), "{o:?}");
    h.run_until(h.now_s + armcap::app::SETUP_WARNING_SHOWN_S + 0.5);
    assert!(
        h.app.setup.overlay.is_none(),
        "for a while, then the figure again"
    );
    assert!(
        h.engine().calibration().expect("c").calibration.warnings()[0].contains("look swapped"),
        "the warning stays with the calibration"
    );
}

#[test]
fn a_wrong_side_is_named_not_blamed_on_the_n_pose() {
    // Boards' own headings (the default): the solve cannot see it, the first raised arm can.
    // One shared heading (host 9-axis fusion): the T→N swing already shows it.
    for shared_heading in [false, true] {
        for (left_arm, configured) in [(false, Side::Left), (true, Side::Right)] {
            let setup = Setup {
                left_arm,
                configured_side: configured,
                shared_heading,
                ..Setup::correct(5)
            };
            let o = run(&setup);
            assert_eq!(o.failed, None, "{setup:?}");
            assert_eq!(
                o.suspected.first(),
                Some(&SetupFault::WrongSide { configured }),
                "{setup:?}: {o:?}"
            );
            let first = o.warnings.first().expect("a warning");
            assert!(first.starts_with("`--side` looks wrong"), "{first}");
            assert!(o.warnings.iter().all(|w| !w.contains("arms up")), "{o:?}");
            let w = o.report_warning.expect("JSON");
            assert!(w.contains("`--side` looks wrong"), "{w}");
        }
    }
}

#[test]
fn a_torso_board_on_the_arm_fails_the_calibration_with_the_cause() {
    // The torso board sends id 1 (configured upper arm): it stays still through T→N while the
    // board configured as the torso swings with the arm.
    let setup = Setup {
        sensor_ids: [1, 0, 2],
        ..Setup::correct(9)
    };
    let why = run(&setup).failed.expect("the solve refuses it");
    assert!(why.contains("torso and upper_arm look swapped"), "{why}");
}

/// A random correct set-up: seed (mountings, headings), facing, arm, noise, raw channels and
/// when the operator calibrates all drawn from `i`.
fn random_correct(i: u64) -> Setup {
    let mut x = i.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut unit = || {
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    };
    let left_arm = unit() < 0.5;
    Setup {
        seed: 1000 + i,
        facing_deg: 360.0 * unit(),
        left_arm,
        configured_side: if left_arm { Side::Left } else { Side::Right },
        sensor_ids: [0, 1, 2],
        noise_deg: 0.5 * unit(),
        raw: unit() < 0.25,
        calibrate_at_s: 0.5 + 30.0 * unit(),
        shared_heading: unit() < 0.1,
    }
}

#[test]
fn two_hundred_correct_setups_are_never_flagged() {
    let (mut arm_ok, mut side_ok) = (0, 0);
    let mut slowest_s: f64 = 0.0;
    for i in 0..200 {
        let setup = random_correct(i);
        let o = run(&setup);
        assert_eq!(o.failed, None, "{setup:?}");
        assert!(o.suspected.is_empty(), "{setup:?} flagged: {o:?}");
        assert_ne!(o.verdict, Some(SwapVerdict::Swapped), "{setup:?}: {o:?}");
        assert_ne!(o.side, Some(SideVerdict::Mirrored), "{setup:?}: {o:?}");
        arm_ok += usize::from(o.verdict == Some(SwapVerdict::Consistent));
        side_ok += usize::from(o.side == Some(SideVerdict::Consistent));
        slowest_s = slowest_s.max(o.verdict_after_s.unwrap_or(VERDICT_WITHIN_S));
    }
    println!(
        "200 correct set-ups: 0 flagged; arm boards confirmed in {arm_ok}, side in {side_ok} \
         (slowest {slowest_s:.1} s of motion after calibrating)"
    );
    assert_eq!(
        (arm_ok, side_ok),
        (200, 200),
        "every check reached its verdict"
    );
}

#[test]
fn the_same_setups_with_the_arm_boards_swapped_are_all_caught() {
    let mut slowest_s: f64 = 0.0;
    for i in 0..50 {
        let setup = Setup {
            sensor_ids: [0, 2, 1],
            ..random_correct(i)
        };
        let o = run(&setup);
        assert_eq!(o.verdict, Some(SwapVerdict::Swapped), "{setup:?}: {o:?}");
        assert_eq!(o.suspected, [SetupFault::ArmSensorsSwapped], "{setup:?}");
        slowest_s = slowest_s.max(o.verdict_after_s.unwrap_or(0.0));
    }
    println!("50 swapped set-ups: 50 caught (slowest {slowest_s:.1} s after calibrating)");
}
