//! One engine over UDP too: a session of simulated wireless boards (a torso board and an arm
//! board, 3 ms of jitter, 1 % loss, duplication and reordering on the way) recorded live, then
//! replayed and exported, agree within the serial path's bound (`engine_parity`): `raw.bin`
//! carries each board's frames wrapped with its address and arrival time (FORWARD layout 2), so
//! replay and export route them to the same boards and fit the same clocks. The live angles
//! follow the subject's truth.

use armcap::acquisition::clock_fit::WINDOW_S;
use armcap::config::Config;
use armcap::engine::export::{ExportOptions, session_config};
use armcap::engine::harness_udp::UdpHarness;
use armcap::engine::offline::{OfflineOptions, recorded_timeline, run_session};
use armcap::engine::replay::Replayer;
use armcap::engine::{Engine, EngineCommand, EngineOptions, OutputFrame};
use armcap::fusion::Mode;
use armcap::recording::session::Session;
use armcap::sim::boards::{BoardsSettings, NetFaults};

/// Agreement between live, replay and export, degrees (`engine_parity`'s).
const AGREE_DEG: f64 = 3.0;
/// Agreement of elevation and elbow flexion with the truth, degrees: the serial path's 2°
/// plus what jitter and reordering add (a sensor's orientation is held until its late sample
/// arrives; 1 % of datagrams are lost).
const TRUTH_DEG: f64 = 3.0;
/// Agreement once the clock fit's window has passed, degrees.
const SETTLED_DEG: f64 = 0.01;
/// Seconds recorded.
const RECORD_S: f64 = 20.0;
/// Harness step, s.
const STEP_S: f64 = 0.01;

/// Elevation and elbow flexion: defined everywhere.
fn core(f: &OutputFrame) -> Option<[f64; 2]> {
    let a = f.primary().output?.angles.values();
    Some([a[1], a[3]])
}

fn worst(live: &[OutputFrame], other: &[OutputFrame]) -> (f64, usize) {
    let (mut w, mut n) = (0.0_f64, 0);
    for f in live {
        let Some(a) = core(f) else { continue };
        let i = other.partition_point(|o| o.t_s < f.t_s - 1e-6);
        let Some(b) = other
            .get(i)
            .filter(|o| (o.t_s - f.t_s).abs() < 1e-6)
            .and_then(core)
        else {
            continue;
        };
        w = w.max((a[0] - b[0]).abs().max((a[1] - b[1]).abs()));
        n += 1;
    }
    (w, n)
}

fn replay(s: &Session) -> Vec<OutputFrame> {
    let (cfg, _) = session_config(&s.meta, &ExportOptions::default()).expect("meta.json");
    let (timeline, _) = recorded_timeline(s, &cfg).expect("timeline");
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

/// The default configuration with every sensor in `mode` and a short calibration countdown.
fn config(mode: Mode) -> Config {
    let mut cfg = Config::default();
    cfg.calibration.countdown_s = 1.0;
    for s in &mut cfg.sensors {
        s.fusion = mode;
    }
    cfg
}

/// A torso board and an arm board with skewed clocks on a lossy, jittery network.
fn lossy_boards() -> BoardsSettings {
    BoardsSettings {
        groups: vec![vec![0], vec![1, 2]],
        skew_ppm: vec![80.0, -60.0],
        net: NetFaults {
            loss: 0.01,
            duplicate: 0.01,
            reorder: 0.01,
            jitter_s: 0.003,
        },
        ..BoardsSettings::default()
    }
}

/// What the live session gave: its frames, the truth at each, and when recording started.
struct Live {
    frames: Vec<OutputFrame>,
    truth: Vec<(f64, [f64; 5])>,
    start_s: f64,
}

/// Calibrate over UDP, then record [`RECORD_S`] into `dir`; the live frames of the recording.
fn record_live(cfg: &Config, dir: &std::path::Path) -> Live {
    let opts = EngineOptions {
        collect_frames: true,
        can_record: true,
        source_label: "udp://127.0.0.1:47800".into(),
        ..EngineOptions::default()
    };
    let mut h = UdpHarness::new(cfg, opts, &lossy_boards());
    h.run_until(2.0, STEP_S);
    let done = h.calibrate(STEP_S).expect("calibrated over UDP");
    h.run_until(done + 3.3, STEP_S);
    let fx = h.command(EngineCommand::RecordStart {
        dir: Some(dir.to_path_buf()),
    });
    assert!(matches!(fx.reply, Some(Ok(_))), "{:?}", fx.reply);
    h.engine.take_frames();
    let start_s = h.now_s;
    h.run_until(start_s + RECORD_S, STEP_S);
    let frames = h.engine.take_frames();
    let truth = frames
        .iter()
        .map(|f| (f.t_s, h.boards.sim().truth_at(f.t_s).angles.values()))
        .collect();
    let fx = h.command(EngineCommand::RecordStop);
    assert!(matches!(fx.reply, Some(Ok(_))), "{:?}", fx.reply);
    Live {
        frames,
        truth,
        start_s,
    }
}

/// The session exported causally (as the live engine ran).
fn export_causal(session: &Session) -> Vec<OutputFrame> {
    let (scfg, _) = session_config(&session.meta, &ExportOptions::default()).expect("meta");
    let causal = OfflineOptions {
        causal: true,
        ..OfflineOptions::default()
    };
    run_session(session, &scfg, &causal).expect("export").frames
}

/// Live agrees with `other` within [`AGREE_DEG`], and within [`SETTLED_DEG`] once the clock
/// fit's window has passed.
fn assert_agrees(mode: Mode, live: &Live, name: &str, other: &[OutputFrame]) {
    let n = live.frames.len();
    // Once the clock fit's window has passed, the recording's fit is the live one: what is left
    // is the serial path's own small difference (the heading correction's seeded state).
    let settled: Vec<OutputFrame> = live
        .frames
        .iter()
        .filter(|f| f.t_s > live.start_s + WINDOW_S + 1.0)
        .cloned()
        .collect();
    let (w, matched) = worst(&live.frames, other);
    let (after, _) = worst(&settled, other);
    println!(
        "{mode} over UDP: live vs {name}: worst {w:.3}° over {matched} frames, {after:.2e}° \
         after the first {WINDOW_S} s"
    );
    assert!(
        matched as f64 > n as f64 * 0.97,
        "{mode} {name}: {matched}/{n}"
    );
    assert!(w < AGREE_DEG, "{mode}: live vs {name} {w:.2}°");
    assert!(
        after < SETTLED_DEG,
        "{mode}: live vs {name} {after:.2e}° once settled"
    );
}

/// Live elevation and elbow flexion follow the subject's truth within [`TRUTH_DEG`].
fn assert_follows_truth(mode: Mode, live: &Live) {
    let mut off = 0.0_f64;
    for (f, (_, tr)) in live.frames.iter().zip(&live.truth) {
        if let Some([e, el]) = core(f) {
            off = off.max((e - tr[1]).abs().max((el - tr[3]).abs()));
        }
    }
    println!("{mode} over UDP: live vs truth: elevation/elbow {off:.3}°");
    assert!(off < TRUTH_DEG, "{mode}: {off:.2}° off the truth");
}

fn check(mode: Mode) {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    let live = record_live(&config(mode), &dir);
    let session = Session::open(&dir).expect("session");
    let export = export_causal(&session);
    let replayed = replay(&session);
    let n = live.frames.len();
    assert!(n as f64 > RECORD_S * 90.0, "{mode}: {n} live frames");
    for (name, other) in [("export --causal", &export), ("replay", &replayed)] {
        assert_agrees(mode, &live, name, other);
    }
    assert_follows_truth(mode, &live);
}

#[test]
fn board_quaternions_over_udp_live_replay_and_export_agree() {
    check(Mode::Board);
}

#[test]
fn host_6d_over_udp_live_replay_and_export_agree() {
    check(Mode::Host6d);
}
