//! One engine: for every orientation source (board quaternions, host 6-axis, host 9-axis), what
//! the live monitor computed, what a replay of the recording shows and what a causal export
//! writes agree within 0.1° on every angle outside its singular poses (measured: ≤ 0.020°), the
//! default export (the elbow heading correction smoothed forward and backward) within 0.5°
//! (measured: ≤ 0.22°), and the
//! live angles are within 2° of the simulated subject's truth on shoulder elevation and elbow
//! flexion, within 3° on the plane and the rotations where they are conditioned. The recording starts after the calibration, in
//! the middle of the motion, so it must carry the calibration in force and the host filters'
//! states in with it. With the shoulder's heading filter on too (board, host 6-axis), replay
//! and the causal export agree within the same 0.1° (measured: ≤ 0.019°): the recording's
//! first samples must meet the calibration and the heading state live had.

use armcap::config::Config;
use armcap::engine::export::{ExportOptions, session_config};
use armcap::engine::harness::{STEP_S, SimHarness};
use armcap::engine::offline::{OfflineOptions, recorded_timeline, run_session};
use armcap::engine::replay::Replayer;
use armcap::engine::{Engine, EngineCommand, EngineOptions, OutputFrame};
use armcap::fusion::Mode;
use armcap::heading::HeadingCorrection;
use armcap::recording::session::Session;

/// Agreement between live, replay and the causal export, degrees.
const AGREE_DEG: f64 = 0.1;
/// Agreement between live and the smoothed export (a different, better estimate), degrees.
const AGREE_SMOOTHED_DEG: f64 = 0.5;
/// Agreement between live and the smoothed export with the shoulder's correction on too (it
/// smooths the shoulder's heading as well: measured ≤ 1.73°), degrees.
const AGREE_SMOOTHED_SHOULDER_DEG: f64 = 2.5;
/// Agreement with the simulator's truth where an angle is conditioned, degrees.
const TRUTH_CONDITIONED_DEG: f64 = 3.0;
/// Agreement with the simulator's truth, degrees.
const TRUTH_DEG: f64 = 2.0;
/// Seconds recorded.
const RECORD_S: f64 = 24.0;

/// The plane of elevation is compared only this far from its singular poses (arm hanging or
/// overhead), degrees of elevation: an error ε in the arm's direction moves it by
/// ε/sin(elevation), √2 times as much at 45°.
const PLANE_MARGIN_DEG: f64 = 45.0;

/// A twist (shoulder or forearm rotation) is compared only while its segment's swing from its
/// parent is below this, degrees: the swing-twist decomposition amplifies noise by
/// 1/cos(swing/2), twice at 120°, without bound towards 180°.
const TWIST_SWING_LIMIT_DEG: f64 = 120.0;

/// Which of the five angles are well conditioned in this frame.
type Valid = [bool; 5];

/// Angles compared: all five, but each only well away from its singular poses.
fn angles(f: &OutputFrame) -> Option<([f64; 5], Valid)> {
    let out = f.primary().output?;
    let a = out.angles;
    let e = a.shoulder_elevation_deg;
    let plane = a.plane_valid && (PLANE_MARGIN_DEG..=180.0 - PLANE_MARGIN_DEG).contains(&e);
    let swing = |parent: glam::DQuat, child: glam::DQuat| {
        let z = (parent.conjugate() * child) * glam::DVec3::Z;
        z.angle_between(glam::DVec3::Z).to_degrees()
    };
    let s = out.segments;
    let shoulder_ok = swing(s.torso, s.upper_arm) < TWIST_SWING_LIMIT_DEG;
    let forearm_ok = swing(s.upper_arm, s.forearm) < TWIST_SWING_LIMIT_DEG;
    Some((a.values(), [plane, true, shoulder_ok, true, forearm_ok]))
}

fn worst(a: &[f64; 5], b: &[f64; 5], valid: Valid) -> f64 {
    (0..5)
        .filter(|&i| valid[i])
        .map(|i| {
            armcap::kinematics::wrap_pi((a[i] - b[i]).to_radians())
                .to_degrees()
                .abs()
        })
        .fold(0.0, f64::max)
}

struct Run {
    live: Vec<OutputFrame>,
    truth: Vec<(f64, [f64; 5])>,
    session: Session,
    _tmp: tempfile::TempDir,
}

fn record(mode: Mode, correction: HeadingCorrection) -> Run {
    let mut cfg = Config::default();
    cfg.calibration.countdown_s = 1.0;
    cfg.calibration.heading_correction = Some(correction);
    cfg.calibration.heading = match mode {
        Mode::Host9d => armcap::calibration::HeadingMode::Shared,
        _ => armcap::calibration::HeadingMode::Independent,
    };
    for s in &mut cfg.sensors {
        s.fusion = mode;
    }
    let opts = EngineOptions {
        collect_frames: true,
        can_record: true,
        source_label: "simulator".into(),
        ..EngineOptions::default()
    };
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    let mut h = SimHarness::new(&cfg, opts);
    h.run_until(2.0);
    let done = h.calibrate().expect("calibrated");
    h.run_until(done + 3.3);
    let fx = h.command(EngineCommand::RecordStart {
        dir: Some(dir.clone()),
    });
    assert!(matches!(fx.reply, Some(Ok(_))), "{:?}", fx.reply);
    h.engine.take_frames();
    let start = h.now_s;
    while h.now_s < start + RECORD_S {
        h.step(STEP_S);
    }
    let live = h.engine.take_frames();
    let truth = live
        .iter()
        .map(|f| {
            let a = h.sim.truth_at(f.t_s).angles;
            (f.t_s, a.values())
        })
        .collect();
    let fx = h.command(EngineCommand::RecordStop);
    assert!(matches!(fx.reply, Some(Ok(_))), "{:?}", fx.reply);
    assert!(h.engine.recording().is_none(), "the recording closed");
    let session = Session::open(&dir).expect("session");
    Run {
        live,
        truth,
        session,
        _tmp: tmp,
    }
}

fn replay(s: &Session) -> Vec<OutputFrame> {
    let (cfg, _) = session_config(&s.meta, &ExportOptions::default()).expect("meta.json");
    let (timeline, notes) = recorded_timeline(s, &cfg).expect("timeline");
    assert!(
        notes.is_empty(),
        "a new session needs no re-solve: {notes:?}"
    );
    let mut r = Replayer::open(s, timeline).expect("replay");
    let opts = EngineOptions {
        collect_frames: true,
        ..EngineOptions::default()
    };
    let mut e = Engine::new(&cfg, opts);
    r.begin(&mut e, 0.0);
    r.set_speed(16.0, 0.0);
    let mut wall = 0.0;
    while !r.clock().at_end(wall) {
        wall += 0.02;
        let pos = r.pump(&mut e, wall);
        e.on_frame(pos);
    }
    r.pump(&mut e, wall + 1.0);
    e.take_frames()
}

/// Worst disagreement of `other` with `live` at the instants both have, and how many matched.
fn compare(live: &[OutputFrame], other: &[OutputFrame]) -> (f64, usize) {
    let mut worst_deg = 0.0_f64;
    let mut matched = 0;
    for f in live {
        let Some((a, valid)) = angles(f) else {
            continue;
        };
        let i = other.partition_point(|o| o.t_s < f.t_s - 1e-6);
        let Some(o) = other.get(i).filter(|o| (o.t_s - f.t_s).abs() < 1e-6) else {
            continue;
        };
        let (b, _) = angles(o).expect("calibrated in the file too");
        worst_deg = worst_deg.max(worst(&a, &b, valid));
        matched += 1;
    }
    (worst_deg, matched)
}

/// Live against replay and the causal export (within [`AGREE_DEG`]) and the smoothed export
/// (within `smoothed_deg`), and live against the truth.
fn check(mode: Mode, correction: HeadingCorrection, smoothed_deg: f64) {
    let run = record(mode, correction);
    let (cfg, _) = session_config(&run.session.meta, &ExportOptions::default()).expect("meta.json");
    let causal = OfflineOptions {
        causal: true,
        ..OfflineOptions::default()
    };
    let export = run_session(&run.session, &cfg, &causal)
        .expect("export")
        .frames;
    // The default export smooths the elbow heading correction forward and backward: not what
    // the monitor showed, but within the same bound of it.
    let smoothed = run_session(&run.session, &cfg, &OfflineOptions::default())
        .expect("export")
        .frames;
    let replayed = replay(&run.session);
    let n = run.live.len();
    assert!(n as f64 > RECORD_S * 90.0, "{mode}: {n} live frames");
    let others = [
        ("export --causal", &export, AGREE_DEG),
        ("export (smoothed)", &smoothed, smoothed_deg),
        ("replay", &replayed, AGREE_DEG),
    ];
    for (name, other, bound) in others {
        let (w, matched) = compare(&run.live, other);
        assert!(
            matched as f64 > n as f64 * 0.97,
            "{mode} {name}: {matched}/{n} instants"
        );
        assert!(w < bound, "{mode}: live vs {name} {w:.3}° (bound {bound}°)");
        println!("{mode}: live vs {name}: worst {w:.3}° over {matched} frames");
    }
    // Elevation and elbow flexion are defined everywhere (the issue's own measure); the plane
    // and the rotations, where conditioned, get the agreement bound.
    let (mut core, mut rest) = (0.0_f64, 0.0_f64);
    for f in &run.live {
        let Some((a, valid)) = angles(f) else {
            continue;
        };
        let k = run.truth.partition_point(|(t, _)| *t < f.t_s - 1e-6);
        let Some((_, tr)) = run.truth.get(k) else {
            continue;
        };
        core = core.max(worst(&a, tr, [false, true, false, true, false]));
        rest = rest.max(worst(&a, tr, valid));
    }
    println!("{mode}: live vs truth: elevation/elbow {core:.3}°, all conditioned {rest:.3}°");
    assert!(
        core < TRUTH_DEG,
        "{mode}: elevation/elbow {core:.2}° off the truth"
    );
    assert!(
        rest < TRUTH_CONDITIONED_DEG,
        "{mode}: {rest:.2}° off the truth"
    );
}

#[test]
fn board_quaternions_live_replay_and_export_agree() {
    check(Mode::Board, HeadingCorrection::Elbow, AGREE_SMOOTHED_DEG);
}

#[test]
fn host_6d_live_replay_and_export_agree() {
    check(Mode::Host6d, HeadingCorrection::Elbow, AGREE_SMOOTHED_DEG);
}

#[test]
fn host_9d_live_replay_and_export_agree() {
    check(Mode::Host9d, HeadingCorrection::Elbow, AGREE_SMOOTHED_DEG);
}

/// With the shoulder's heading filter on too (independent headings only: shared ones are
/// refused with it), replay and the causal export still see what live saw.
#[test]
fn board_quaternions_agree_with_the_shoulder_filter_on() {
    check(
        Mode::Board,
        HeadingCorrection::Both,
        AGREE_SMOOTHED_SHOULDER_DEG,
    );
}

#[test]
fn host_6d_agrees_with_the_shoulder_filter_on() {
    check(
        Mode::Host6d,
        HeadingCorrection::Both,
        AGREE_SMOOTHED_SHOULDER_DEG,
    );
}
