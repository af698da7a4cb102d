//! Calibration that survives a restart: a subject's profile, saved after a calibration and
//! read back from disk by a new engine, gives the same angles on the same simulated motion
//! without calibrating again; the screen says how old the calibration is and suggests `h`; a
//! recording carries the subject's name and the restored calibration (`calibrated`, origin
//! `adopted` when it is restored during the recording).

use armcap::config::Config;
use armcap::config::subjects::{self, SubjectProfile};
use armcap::engine::EngineCommand;
use armcap::engine::harness::STEP_S;
use armcap::heading::HeadingCorrection;
use armcap::kinematics::{BodySegment, Segment, Side};
use armcap::pipeline::CalibrationRequest;
use armcap::recording::session::{CalibrationOrigin, Session, SessionEvent};

use crate::support::harness::Harness;

/// Unix time of the first session's start (any fixed value: time is injected).
const UNIX0_S: f64 = 1.75e9;
/// The second session starts this long after the first, s.
const RESTART_AFTER_S: f64 = 3600.0;
/// Largest difference between the angles of the first engine and the restored one, degrees.
const SAME_ANGLES_DEG: f64 = 0.05;
/// Simulated time allowed for a guided calibration, s.
const CALIBRATION_WITHIN_S: f64 = 40.0;

fn new_profile(cfg: &Config) -> SubjectProfile {
    let map: Vec<(u8, BodySegment)> = cfg.sensors.iter().map(|s| (s.id, s.segment)).collect();
    SubjectProfile::new("p07", cfg.body.side, cfg.body.segments_m, &map)
}

/// Calibrate `h` from now; returns the profile the engine handed out to be saved.
fn calibrate_for_profile(h: &mut Harness) -> SubjectProfile {
    h.request(CalibrationRequest::Guided);
    let until = h.sim.now_s + CALIBRATION_WITHIN_S;
    loop {
        assert!(h.sim.now_s < until, "no calibration in time");
        if let Some(p) = h.sim.step(STEP_S).profile {
            h.now_s = h.sim.now_s;
            h.refresh();
            return p;
        }
    }
}

fn draw_header(h: &Harness) -> String {
    let mut t = ratatui::Terminal::new(ratatui::backend::TestBackend::new(160, 30)).expect("t");
    t.draw(|f| armcap::ui::render(f, &h.app)).expect("draw");
    let text = format!("{}", t.backend());
    text.lines().next().unwrap_or_default().to_string()
}

#[test]
fn a_restart_gives_the_same_angles_without_calibrating() {
    // The calibration is what a profile restores; the elbow heading correction is learnt
    // afresh by each session (its estimate is not saved), so it is off here to compare the
    // restored calibration alone.
    let mut cfg = Config::default();
    cfg.calibration.heading_correction = Some(HeadingCorrection::Off);
    let dir = tempfile::tempdir().expect("tempdir");
    let mut first = Harness::new(&cfg);
    first
        .sim
        .engine
        .set_subject(new_profile(&cfg), 0.0, UNIX0_S);
    first.run_until(1.0);
    let made = calibrate_for_profile(&mut first);
    let saved = made
        .calibration
        .clone()
        .expect("the calibration is in the profile");
    assert!((saved.made_unix_s - (UNIX0_S + first.now_s)).abs() < 0.1);
    subjects::save(dir.path(), &made).expect("save");

    // The restart: a new engine from the file, fed the very bytes the first one gets.
    let loaded = subjects::load(dir.path(), "p07")
        .expect("load")
        .expect("exists");
    assert_eq!(loaded, made, "the profile round-trips through its file");
    let mut second = Harness::new(&cfg);
    let now = first.sim.now_s;
    let said = second
        .sim
        .engine
        .set_subject(loaded, now, UNIX0_S + now + RESTART_AFTER_S);
    assert!(
        said.contains("restored") && said.contains("press h"),
        "{said}"
    );
    assert!(second.sim.engine.calibration_restored());
    let mut worst: f64 = 0.0;
    let mut compared = 0;
    let end = first.sim.now_s + 20.0;
    while first.sim.now_s < end {
        let bytes = first.sim.generate(STEP_S);
        first.sim.ingest(&bytes);
        first.sim.end_frame();
        second.sim.now_s = first.sim.now_s;
        second.sim.ingest(&bytes);
        second.sim.end_frame();
        let (Some(a), Some(b)) = (
            first.pipeline().arm_output(armcap::kinematics::Side::Right),
            second
                .pipeline()
                .arm_output(armcap::kinematics::Side::Right),
        ) else {
            continue;
        };
        let (a, b) = (a.angles.values(), b.angles.values());
        for i in 0..5 {
            let d = (a[i] - b[i] + 540.0).rem_euclid(360.0) - 180.0;
            worst = worst.max(d.abs());
        }
        compared += 1;
    }
    assert!(compared > 1500, "{compared} frames compared");
    assert!(
        worst < SAME_ANGLES_DEG,
        "restored angles differ by {worst}°"
    );
    println!("restart: {compared} frames, largest angle difference {worst:.2e}°");

    // The screen: how old the calibration is, and `h` for the heading.
    second.now_s = second.sim.now_s;
    second.refresh();
    let header = draw_header(&second);
    assert!(header.contains("cal T+N 60 min ago"), "{header}");
    assert!(header.contains("restored: h resets heading"), "{header}");
    let json = second.sim.engine.status(second.now_s);
    let age = json.calibration.age_s.expect("age");
    assert!((age - RESTART_AFTER_S - 20.0).abs() < 1.0, "{age}");
    assert!(json.setup.calibration_restored);
    // A heading reset makes it this session's calibration.
    second.request(CalibrationRequest::HeadingReset);
    second.run_until(second.now_s + 6.0);
    assert!(!second.sim.engine.calibration_restored());
}

#[test]
fn a_calibration_for_another_side_or_map_is_not_restored() {
    let cfg = Config::default();
    let mut first = Harness::new(&cfg);
    first
        .sim
        .engine
        .set_subject(new_profile(&cfg), 0.0, UNIX0_S);
    first.run_until(1.0);
    let made = calibrate_for_profile(&mut first);
    let mut left = cfg.clone();
    left.body.side = Side::Left;
    let mut h = Harness::new(&left);
    let said = h.sim.engine.set_subject(made.clone(), 0.0, UNIX0_S);
    assert!(said.contains("for the right arm"), "{said}");
    assert!(h.engine().calibration().is_none());
    let mut moved = cfg.clone();
    moved.sensors.swap(1, 2);
    moved.sensors[1].segment = Segment::UpperArm.into();
    moved.sensors[2].segment = Segment::Forearm.into();
    let mut h = Harness::new(&moved);
    let said = h.sim.engine.set_subject(made, 0.0, UNIX0_S);
    assert!(said.contains("sensor map differs"), "{said}");
    assert!(h.engine().calibration().is_none());
}

#[test]
fn recordings_carry_the_subject_and_the_restored_calibration() {
    let cfg = Config::default();
    let mut first = Harness::new(&cfg);
    first
        .sim
        .engine
        .set_subject(new_profile(&cfg), 0.0, UNIX0_S);
    first.run_until(1.0);
    let made = calibrate_for_profile(&mut first);
    let restored = made.calibration.clone().expect("saved").calibration;
    let dir = tempfile::tempdir().expect("tempdir");

    // Restored before the recording: in force at its start, and named in its metadata.
    let before = dir.path().join("before");
    let mut h = Harness::new(&cfg);
    h.sim.engine.set_subject(made.clone(), 0.0, UNIX0_S);
    h.run_until(1.0);
    let fx = h.sim.command(EngineCommand::RecordStart {
        dir: Some(before.clone()),
    });
    assert!(matches!(fx.reply, Some(Ok(_))), "{:?}", fx.reply);
    h.run_until(3.0);
    h.sim.command(EngineCommand::RecordStop);
    let s = Session::open(&before).expect("session");
    assert_eq!(s.meta.subject.as_deref(), Some("p07"));
    let in_force = calibrations(&s);
    assert_eq!(
        in_force.first().map(|c| c.0),
        Some(CalibrationOrigin::InForce)
    );
    assert_eq!(in_force[0].1.as_ref(), Some(&restored));

    // Restored while recording: an `adopted` calibration from then on.
    let during = dir.path().join("during");
    let mut h = Harness::new(&cfg);
    h.run_until(1.0);
    h.sim.command(EngineCommand::RecordStart {
        dir: Some(during.clone()),
    });
    h.run_until(2.0);
    h.sim.engine.set_subject(made, h.sim.now_s, UNIX0_S + 60.0);
    h.run_until(3.0);
    h.sim.command(EngineCommand::RecordStop);
    let s = Session::open(&during).expect("session");
    let events = calibrations(&s);
    let adopted = events
        .iter()
        .find(|c| c.0 == CalibrationOrigin::Adopted)
        .unwrap_or_else(|| panic!("{events:?}"));
    assert_eq!(adopted.1.as_ref(), Some(&restored));
    assert!(
        (adopted.2 - 2.0).abs() < 0.1,
        "in force from the restore on: {}",
        adopted.2
    );
}

type Recorded = (
    CalibrationOrigin,
    Option<armcap::calibration::Calibration>,
    f64,
);

fn calibrations(s: &Session) -> Vec<Recorded> {
    s.events()
        .expect("events")
        .into_iter()
        .filter_map(|e| match e.event {
            SessionEvent::Calibrated {
                origin,
                calibration,
                ..
            } => Some((origin, calibration.map(|c| *c), e.t)),
            _ => None,
        })
        .collect()
}
