//! Which board is which, with the simulated subject wired up with its ids shuffled
//! (`[simulator] sensor_ids`): identify names the board being moved, and the guided
//! assignment — the subject follows the engine's "move the upper arm / forearm / lean the
//! torso" cues — learns the permutation, applies it on confirmation (the calibration that
//! follows gives the true angles) and hands the subject profile out to be saved.

use armcap::calibration::Cue;
use armcap::config::Config;
use armcap::config::subjects::SubjectProfile;
use armcap::engine::EngineCommand;
use armcap::engine::command::{AssignStep, Switch};
use armcap::kinematics::{BodySegment, Segment, Side};
use armcap::setup::AssignmentPhase;

use crate::support::harness::Harness;

/// Simulated time allowed for the three assignment steps, s.
const ASSIGNMENT_WITHIN_S: f64 = 30.0;
/// Largest error of the five angles against the simulator's truth after calibrating, degrees
/// (the board quaternions' noise and Q14 rounding stay far below).
const ANGLE_TOLERANCE_DEG: f64 = 3.0;

/// The screen at 120×40: its text, and for each line whether it is drawn reversed (the
/// identify highlight) at its second column.
fn screen(h: &Harness) -> (Vec<String>, Vec<bool>) {
    use ratatui::style::Modifier;
    let mut t = ratatui::Terminal::new(ratatui::backend::TestBackend::new(120, 40)).expect("t");
    t.draw(|f| armcap::ui::render(f, &h.app)).expect("draw");
    let buf = t.backend().buffer().clone();
    let text = (0..40)
        .map(|y| (0..120).map(|x| buf[(x, y)].symbol().to_string()).collect())
        .collect();
    let reversed = (0..40)
        .map(|y| buf[(1, y)].modifier.contains(Modifier::REVERSED))
        .collect();
    (text, reversed)
}

fn shuffled(ids: [u8; 3]) -> Config {
    let mut cfg = Config::default();
    cfg.simulator.sensor_ids = ids;
    cfg
}

#[test]
fn identify_names_the_board_being_moved_and_nothing_when_still() {
    // The forearm's board sends id 0, which the configuration maps to the torso.
    let mut h = Harness::new(&shuffled([2, 1, 0]));
    h.run_until(1.0);
    let fx = h.sim.command(EngineCommand::Identify(Switch::On));
    assert!(matches!(fx.reply, Some(Ok(_))), "{:?}", fx.reply);
    assert!(h.sim.engine.identify_active());
    // Held still in the T-pose: nothing is named.
    h.sim.sim.cue(h.sim.now_s, Some(Cue::TPose));
    h.run_until(h.now_s + 4.0);
    assert_eq!(h.sim.engine.identified(), None);
    assert!(h.app.setup.identified.is_none());
    // Bend the elbow: the forearm's board (id 0) is named, in the engine, the view and JSON.
    h.sim.sim.cue(h.sim.now_s, Some(Cue::MoveForearm));
    h.run_until(h.now_s + 2.5);
    let named = h.sim.engine.identified().expect("a board is named");
    assert_eq!((named.id, named.moving), (0, true), "{named:?}");
    assert!(named.rate_dps > 60.0, "{named:?}");
    let view = h
        .app
        .setup
        .identified
        .clone()
        .expect("the row is highlighted");
    assert_eq!((view.id, view.segment.as_deref()), (0, Some("torso")));
    assert_eq!(view.slot.as_deref(), Some("Wire ch0"), "the HELLO's slot");
    let report = h.sim.engine.status(h.now_s);
    let json = serde_json::to_value(&report).expect("json");
    assert_eq!(json["setup"]["identify"]["sensor"], 0, "{json}");
    assert_eq!(json["setup"]["identify"]["slot"], "Wire ch0");
    assert_eq!(json["sensors"]["torso"]["slot"], "Wire ch0");
    // On screen: that row reversed, the others not; the overlay names it.
    let (text, reversed) = screen(&h);
    let row = |start: &str| text.iter().position(|l| l.starts_with(start)).expect(start);
    assert!(reversed[row("│0   torso")], "{text:#?}");
    assert!(!reversed[row("│1   upper_arm")] && !reversed[row("│2   forearm")]);
    assert!(
        text.iter()
            .any(|l| l.contains("Identify: shake or tap a board"))
    );
    assert!(
        text.iter()
            .any(|l| l.contains("sensor 0 (torso, Wire ch0) moving")),
        "{text:#?}"
    );
    // Still again: the name lingers, then goes.
    h.sim.sim.cue(h.sim.now_s, Some(Cue::TPose));
    h.run_until(h.now_s + 1.8);
    assert!(h.sim.engine.identified().is_some_and(|n| !n.moving));
    h.run_until(h.now_s + 3.0);
    assert_eq!(h.sim.engine.identified(), None);
    h.sim.command(EngineCommand::Identify(Switch::Off));
    assert!(!h.sim.engine.identify_active());
}

/// Run the guided assignment until it proposes (or fails); returns the final phase.
fn assign(h: &mut Harness) -> AssignmentPhase {
    let fx = h.sim.command(EngineCommand::Assign(AssignStep::Start));
    assert!(matches!(fx.reply, Some(Ok(_))), "{:?}", fx.reply);
    let until = h.now_s + ASSIGNMENT_WITHIN_S;
    let mut cues = Vec::new();
    while h.now_s < until {
        h.run_until(h.now_s + 0.1);
        if let AssignmentPhase::Step { segment, step, .. } = h.sim.engine.assignment() {
            if cues.last() != Some(&segment) {
                cues.push(segment);
                let title = format!(
                    "Sensor assignment {}/3: move the {}",
                    step + 1,
                    segment.label()
                );
                let (text, _) = screen(h);
                assert!(
                    text.iter().any(|l| l.contains(&title)),
                    "{title}: {text:#?}"
                );
            }
            continue;
        }
        break;
    }
    assert_eq!(
        cues,
        [Segment::UpperArm, Segment::Forearm, Segment::Torso].map(BodySegment::unsided),
        "the subject was cued in order"
    );
    h.sim.engine.assignment()
}

fn worst_angle_error(h: &Harness) -> f64 {
    let out = h
        .pipeline()
        .arm_output(armcap::kinematics::Side::Right)
        .expect("calibrated");
    let truth = h.sim.truth();
    let got = out.angles.values();
    let plane_valid = out.angles.plane_valid;
    (0..5)
        .filter(|&i| i != 0 || plane_valid)
        .map(|i| {
            let d = (got[i] - truth[i] + 540.0).rem_euclid(360.0) - 180.0;
            d.abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn guided_assignment_learns_every_wiring_of_the_simulated_subject() {
    let wirings = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    for ids in wirings {
        let mut h = Harness::new(&shuffled(ids));
        h.run_until(1.0);
        match assign(&mut h) {
            AssignmentPhase::Proposed { proposal, .. } => {
                let got: Vec<u8> = proposal.ids.iter().map(|(_, id)| *id).collect();
                assert_eq!(got, ids, "wiring {ids:?}")
            }
            other => panic!("wiring {ids:?}: {other:?}"),
        }
        let overlay = h.app.setup.overlay.clone().expect("the result is shown");
        assert_eq!(overlay.title, "Sensor assignment learnt");
        let (text, _) = screen(&h);
        assert!(
            text.iter().any(|l| l.contains("Enter keeps it")),
            "{text:#?}"
        );
    }
}

#[test]
fn a_confirmed_assignment_is_applied_saved_and_calibrates_true() {
    let ids = [2, 0, 1];
    let mut h = Harness::new(&shuffled(ids));
    let profile = SubjectProfile::new(
        "anna",
        Side::Right,
        [0.2, 0.18, 0.3, 0.25],
        &[
            (0, Segment::Torso.into()),
            (1, Segment::UpperArm.into()),
            (2, Segment::Forearm.into()),
        ],
    );
    h.sim.engine.set_subject(profile, 0.0, 1.7e9);
    h.run_until(1.0);
    assert!(matches!(assign(&mut h), AssignmentPhase::Proposed { .. }));
    let fx = h.sim.command(EngineCommand::Assign(AssignStep::Confirm));
    let reply = fx.reply.expect("reply").expect("confirmed");
    assert!(reply.contains("torso 2, upper_arm 0, forearm 1"), "{reply}");
    assert!(reply.contains("saved for subject anna"), "{reply}");
    let saved = fx.profile.expect("the profile goes out to be saved");
    let map: Vec<(u8, BodySegment)> = saved.map();
    assert_eq!(
        map,
        [
            (2, Segment::Torso.into()),
            (0, Segment::UpperArm.into()),
            (1, Segment::Forearm.into())
        ]
    );
    let mut now: Vec<(u8, BodySegment)> = h.pipeline().sensors().collect();
    now.sort_by_key(|(_, s)| *s);
    assert_eq!(now, map, "the engine runs with the learnt map");
    assert_eq!(
        h.sim.engine.config().sensors[0].id,
        2,
        "a recording's metadata says so too"
    );
    // Calibrate on the new map: the angles follow the truth and nothing is suspected.
    let done = h.calibrate();
    assert!(h.engine().calibration().is_some());
    h.run_until(done + 30.0);
    let q = &h
        .engine()
        .calibration()
        .expect("c")
        .calibration
        .primary()
        .quality;
    assert!(q.suspected.is_empty(), "{:?}", q.warnings);
    assert!(
        worst_angle_error(&h) < ANGLE_TOLERANCE_DEG,
        "{}",
        worst_angle_error(&h)
    );
    assert_eq!(h.sim.engine.subject().map(|p| p.map()), Some(map));
}

#[test]
fn an_unclear_assignment_fails_and_can_be_dismissed() {
    let mut h = Harness::new(&Config::default());
    h.run_until(1.0);
    h.sim.command(EngineCommand::Assign(AssignStep::Start));
    // The subject ignores the cues and holds still in the T-pose throughout.
    let until = h.now_s + ASSIGNMENT_WITHIN_S;
    while h.now_s < until && matches!(h.sim.engine.assignment(), AssignmentPhase::Step { .. }) {
        h.sim.sim.cue(h.sim.now_s, Some(Cue::TPose));
        h.run_until(h.now_s + 0.1);
    }
    match h.sim.engine.assignment() {
        AssignmentPhase::Failed(why) => assert!(why.contains("no board moved clearly"), "{why}"),
        other => panic!("{other:?}"),
    }
    let fx = h.sim.command(EngineCommand::Assign(AssignStep::Confirm));
    assert!(matches!(fx.reply, Some(Err(_))), "nothing to confirm");
    h.sim.command(EngineCommand::Calibrate(
        armcap::pipeline::CalibrationRequest::Cancel,
    ));
    assert_eq!(
        h.sim.engine.assignment(),
        AssignmentPhase::Idle,
        "Esc closes it"
    );
}

#[test]
fn undo_after_a_confirmed_assignment_never_brings_back_a_calibration_of_the_old_map() {
    // The arm boards' wires swapped (0, 2, 1) but configured 0, 1, 2: the calibration solves
    // (wrongly mapped), then the assignment learns the real map.
    let ids = [0, 2, 1];
    let mut h = Harness::new(&shuffled(ids));
    h.run_until(1.0);
    let done = h.calibrate();
    assert!(
        h.engine().calibration().is_some(),
        "calibrated on the old map"
    );
    h.run_until(done + 13.0);
    assert!(matches!(assign(&mut h), AssignmentPhase::Proposed { .. }));
    let fx = h.sim.command(EngineCommand::Assign(AssignStep::Confirm));
    let reply = fx.reply.expect("reply").expect("confirmed");
    assert!(reply.contains("calibrate again"), "{reply}");
    assert!(
        h.engine().calibration().is_none(),
        "the old map's calibration is dropped"
    );
    // u must not restore it (it was solved for the other map): refused, still uncalibrated.
    let fx = h.sim.command(EngineCommand::Calibrate(
        armcap::pipeline::CalibrationRequest::Undo,
    ));
    let why = fx.reply.expect("reply").expect_err("refused").to_string();
    assert!(why.contains("another sensor map"), "{why}");
    assert!(h.engine().calibration().is_none());
    h.run_until(h.now_s + 1.0);
    assert!(
        h.app.arm().angles.is_none(),
        "no angles from the old map's calibration"
    );
    // Calibrate on the new map: the angles follow the truth; an undo goes back to the
    // uncalibrated state of this map, and no further (never to the old map's solve).
    let done = h.calibrate();
    h.run_until(done + 10.0);
    assert!(worst_angle_error(&h) < ANGLE_TOLERANCE_DEG);
    let undo = EngineCommand::Calibrate(armcap::pipeline::CalibrationRequest::Undo);
    let fx = h.sim.command(undo.clone());
    assert!(matches!(fx.reply, Some(Ok(_))), "{:?}", fx.reply);
    assert!(h.engine().calibration().is_none(), "back to uncalibrated");
    let fx = h.sim.command(undo);
    let why = fx.reply.expect("reply").expect_err("refused").to_string();
    assert!(why.contains("another sensor map"), "{why}");
    assert!(h.engine().calibration().is_none());
}

#[test]
fn confirming_an_assignment_that_changes_nothing_keeps_the_calibration() {
    let mut h = Harness::new(&Config::default());
    h.run_until(1.0);
    let done = h.calibrate();
    // Past the result overlay (it covers the set-up overlay while it is shown).
    h.run_until(done + 13.0);
    let before = h
        .engine()
        .calibration()
        .expect("calibrated")
        .calibration
        .clone();
    assert!(matches!(assign(&mut h), AssignmentPhase::Proposed { .. }));
    let fx = h.sim.command(EngineCommand::Assign(AssignStep::Confirm));
    let reply = fx.reply.expect("reply").expect("confirmed");
    assert!(reply.contains("calibration is kept"), "{reply}");
    let after = h
        .engine()
        .calibration()
        .expect("still calibrated")
        .calibration
        .clone();
    assert_eq!(after, before);
    h.run_until(h.now_s + 5.0);
    assert!(worst_angle_error(&h) < ANGLE_TOLERANCE_DEG);
}
