//! The replay clock and seeks on a real recorded session (the simulator recorded in-process):
//! the playhead never runs past the end whatever the wall clock does; after the end a seek or
//! a jump to a marker plays again; and no seek, forwards or backwards, counts a sample as lost
//! or counts one twice. The same through the real binary: a headless replay ends at the
//! recording's end, its last `t` within the recording.

use armcap::config::Config;
use armcap::engine::offline::recorded_timeline;
use armcap::engine::replay::Replayer;
use armcap::engine::{Engine, EngineOptions};
use armcap::recording::session::{Session, SessionEvent};

use crate::support::synthetic;

/// Simulated seconds recorded.
const SECONDS: f64 = 6.0;
/// Marker times, session seconds (the recording starts at 0).
const MARKERS: [f64; 3] = [1.0, 2.5, 4.0];

fn recorded() -> (tempfile::TempDir, Session) {
    let tmp = tempfile::tempdir().expect("tmp");
    let events: Vec<_> = MARKERS
        .iter()
        .map(|&t| {
            let label = format!("m{t}");
            (t, SessionEvent::Marker { label })
        })
        .collect();
    synthetic::record_sim(tmp.path(), SECONDS, &events);
    let s = Session::open(tmp.path()).expect("open");
    (tmp, s)
}

/// A replay of `s` into a frame-collecting engine, begun at wall time 0.
fn replay(s: &Session) -> (Replayer, Engine) {
    let cfg = Config::default();
    let (timeline, _) = recorded_timeline(s, &cfg).expect("timeline");
    let mut r = Replayer::open(s, timeline).expect("replay");
    let opts = EngineOptions {
        collect_frames: true,
        ..EngineOptions::default()
    };
    let mut e = Engine::new(&cfg, opts);
    r.begin(&mut e, 0.0);
    (r, e)
}

/// Counters that must never move on a clean recording: per-sensor `lost` and the link's lost
/// frames, and the per-sensor sample counts.
fn counters(e: &Engine, now_s: f64) -> (u64, u64, Vec<u64>) {
    let snap = e.health().snapshot(now_s);
    let lost = snap.sensors.iter().map(|s| s.lost).sum();
    let samples = snap.sensors.iter().map(|s| s.samples).collect();
    let lost_frames = e.link().map_or(0, |l| l.stats.lost_frames);
    (lost, lost_frames, samples)
}

/// Pump from `wall` in steps of `step_s` until the playhead is at the end; returns the wall
/// time reached and the frames made. Fails if the end is not reached within `limit_s`.
fn play_to_end(
    r: &mut Replayer,
    e: &mut Engine,
    mut wall: f64,
    step_s: f64,
    limit_s: f64,
) -> (f64, Vec<armcap::engine::OutputFrame>) {
    let start = wall;
    let mut frames = Vec::new();
    let end = r.clock().span().1;
    while !r.clock().at_end(wall) {
        wall += step_s;
        let pos = r.pump(e, wall);
        assert!(pos <= end, "playhead {pos} past the end {end}");
        e.on_frame(pos);
        frames.extend(e.take_frames());
        assert!(wall - start < limit_s, "the end was never reached");
    }
    r.pump(e, wall);
    frames.extend(e.take_frames());
    (wall, frames)
}

#[test]
fn the_playhead_never_runs_past_the_end_and_the_status_says_end() {
    let (_tmp, s) = recorded();
    let (mut r, mut e) = replay(&s);
    let (first, last) = r.clock().span();
    assert!(last - first > SECONDS - 0.1, "span {first}..{last}");
    r.set_speed(8.0, 0.0);
    let (wall, frames) = play_to_end(&mut r, &mut e, 0.0, 0.05, 10.0);
    assert!(frames.len() > 500, "{} frames", frames.len());
    // The wall clock keeps going (a TUI left open, a stalled machine): the playhead stays.
    for later in [wall + 1.0, wall + 60.0, wall + 3600.0, wall + 1e9] {
        let pos = r.pump(&mut e, later);
        assert_eq!(pos, last, "at wall {later}");
        assert!(e.take_frames().is_empty(), "nothing left to play");
        let status = r.status(later);
        let words: Vec<&str> = status.split_whitespace().collect();
        let shown = words
            .windows(2)
            .find(|w| w[1] == "s" && w[0].contains('/'))
            .map(|w| w[0])
            .expect("position/end in the status");
        let (at, end) = shown.split_once('/').expect("a/b");
        let (at, end): (f64, f64) = (at.parse().expect("at"), end.parse().expect("end"));
        assert!(at <= end, "{status}");
        assert!(status.ends_with(", end"), "{status}");
    }
    // Speed changes after the end do not move it either.
    r.set_speed(64.0, wall + 1e9);
    assert_eq!(r.clock().position(wall + 2e9), last);
}

#[test]
fn after_the_end_a_seek_and_a_marker_play_again() {
    let (_tmp, s) = recorded();
    let (mut r, mut e) = replay(&s);
    r.set_speed(16.0, 0.0);
    let (wall, first_pass) = play_to_end(&mut r, &mut e, 0.0, 0.05, 10.0);
    assert_eq!(r.markers().len(), MARKERS.len(), "{:?}", r.markers());
    let end = r.clock().span().1;

    // The previous marker from the end is the last one; jumping there plays on from it.
    let m = r.marker_from(wall, false).expect("a marker before the end");
    assert!((m - MARKERS[2]).abs() < 0.02, "{m}");
    r.seek(&mut e, m, wall);
    assert!(
        !r.clock().at_end(wall),
        "a seek after the end leaves the end"
    );
    let (wall, from_marker) = play_to_end(&mut r, &mut e, wall, 0.05, 10.0);
    assert!(
        from_marker.first().is_some_and(|f| f.t_s >= m - 0.011),
        "frames before the marker are not made again: {:?}",
        from_marker.first().map(|f| f.t_s)
    );
    let expected: Vec<_> = first_pass
        .iter()
        .filter(|f| f.t_s >= from_marker[0].t_s - 1e-9)
        .cloned()
        .collect();
    assert!(from_marker.len() > 100, "{} frames", from_marker.len());
    assert_eq!(from_marker, expected, "the same frames as the first pass");

    // A relative seek back from the end plays again too.
    r.seek_by(&mut e, -3.0, wall);
    let pos = r.clock().position(wall);
    assert!((pos - (end - 3.0)).abs() < 1e-9, "{pos}");
    let (_, again) = play_to_end(&mut r, &mut e, wall, 0.05, 10.0);
    assert!(
        again.len() > 200,
        "{} frames after seeking back",
        again.len()
    );
}

/// Pump from `wall` in steps of `step_s` until the playhead is at `t_s` or later; returns the
/// wall time reached (the moment an operator presses a key).
fn play_to(r: &mut Replayer, e: &mut Engine, mut wall: f64, step_s: f64, t_s: f64) -> f64 {
    while r.clock().position(wall) < t_s {
        wall += step_s;
        let pos = r.pump(e, wall);
        e.on_frame(pos);
    }
    wall
}

#[test]
fn previous_marker_while_playing_just_after_one_goes_to_the_one_before() {
    use armcap::engine::replay::MARKER_BACK_GRACE_S;
    let (_tmp, s) = recorded();
    let (mut r, mut e) = replay(&s);
    let [m1, m2, m3] = MARKERS.map(|m| {
        let near = r.markers().iter().copied().find(|t| (t - m).abs() < 0.02);
        near.expect("the recorded marker")
    });
    // `n` twice from the start lands on the second marker; play on 1 s, as the replay does
    // while the operator reaches for `b`: the previous marker is the first, not the second
    // again (before: the second, for ever, when `b` came more than 0.5 s after it).
    let mut wall = 0.0;
    for _ in 0..2 {
        let t = r.marker_from(wall, true).expect("a marker ahead");
        r.seek(&mut e, t, wall);
    }
    assert!((r.clock().position(wall) - m2).abs() < 1e-9);
    wall = play_to(&mut r, &mut e, wall, 0.05, m2 + 1.0);
    assert_eq!(r.marker_from(wall, false), Some(m1));
    // Past the grace, `b` goes back to the start of the marker being played.
    r.seek(&mut e, m2, wall);
    wall = play_to(&mut r, &mut e, wall, 0.05, m2 + MARKER_BACK_GRACE_S + 0.1);
    assert_eq!(r.marker_from(wall, false), Some(m2));
    // From the third marker, `b` at once and `b` again 1 s later walk back one at a time.
    r.seek(&mut e, m3, wall);
    let t = r.marker_from(wall, false).expect("previous");
    assert_eq!(t, m2);
    r.seek(&mut e, t, wall);
    wall = play_to(&mut r, &mut e, wall, 0.05, m2 + 1.0);
    assert_eq!(r.marker_from(wall, false), Some(m1));
    // Within the grace after the first marker there is none before it.
    r.seek(&mut e, m1, wall);
    assert_eq!(r.marker_from(wall, false), None);
}

#[test]
fn no_seek_counts_a_sample_as_lost_or_twice() {
    let (_tmp, s) = recorded();
    let rows = s.samples().expect("samples");
    let mut per_sensor = [0u64; 3];
    for row in &rows {
        per_sensor[usize::from(row.sample.sensor_id)] += 1;
    }
    let (mut r, mut e) = replay(&s);
    r.set_speed(4.0, 0.0);
    let mut wall = 0.0;
    let mut rng = synthetic::Lcg(5);
    // Forward and backward seeks, relative and absolute, markers, past both ends.
    for k in 0..40 {
        wall += 0.037;
        let pos = r.pump(&mut e, wall);
        e.on_frame(pos);
        match k % 5 {
            0 => r.seek_by(&mut e, 0.8, wall),
            1 => r.seek_by(&mut e, -1.3, wall),
            2 => r.seek(&mut e, rng.below(700) as f64 / 100.0, wall),
            3 => {
                if let Some(t) = r.marker_from(wall, rng.below(2) == 0) {
                    r.seek(&mut e, t, wall);
                }
            }
            _ => r.seek(&mut e, if rng.below(2) == 0 { -50.0 } else { 1e6 }, wall),
        }
        let now = r.clock().position(wall);
        let (lost, lost_frames, _) = counters(&e, now);
        assert_eq!((lost, lost_frames), (0, 0), "after seek {k} to {now}");
    }
    let (_, _) = play_to_end(&mut r, &mut e, wall, 0.05, 30.0);
    let end = r.clock().span().1;
    let (lost, lost_frames, samples) = counters(&e, end);
    assert_eq!((lost, lost_frames), (0, 0));
    assert_eq!(
        samples,
        per_sensor.to_vec(),
        "every recorded sample counted exactly once"
    );
}

#[test]
fn a_headless_replay_ends_at_the_recordings_end() {
    let (tmp, s) = recorded();
    let end = {
        let (r, _) = replay(&s);
        r.clock().span().1
    };
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(["monitor", "--headless", "--replay"])
        .arg(tmp.path())
        .args(["--speed", "4", "--duration", "120"])
        .output()
        .expect("run armcap");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().last().expect("a final line");
    let v: serde_json::Value = serde_json::from_str(last).expect("json");
    let t = v["t"].as_f64().expect("t");
    assert!(t <= end + 1e-3 && t >= end - 0.5, "final t {t}, end {end}");
    for line in stdout.lines() {
        let v: serde_json::Value = serde_json::from_str(line).expect("json");
        let t = v["t"].as_f64().expect("t");
        assert!(t <= end + 1e-3, "t {t} past the end {end}: {line}");
        let lost: u64 = v["sensors"]
            .as_object()
            .expect("sensors")
            .values()
            .map(|s| s["lost"].as_u64().expect("lost"))
            .sum();
        assert_eq!(lost, 0, "{line}");
    }
}

/// A calibration made before the recording started is replayed with its age as seen live
/// (made 9 s before the start: "9 s ago" at the start, not "0 s ago"), and one made during the
/// recording at its own time.
#[test]
fn a_replay_shows_the_calibrations_age_as_seen_live() {
    use armcap::engine::EngineCommand;
    use armcap::engine::export::{ExportOptions, session_config};
    use armcap::engine::harness::{STEP_S, SimHarness};
    let mut cfg = Config::default();
    cfg.calibration.countdown_s = 1.0;
    let opts = EngineOptions {
        can_record: true,
        source_label: "simulator".into(),
        ..EngineOptions::default()
    };
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    let mut h = SimHarness::new(&cfg, opts);
    h.run_until(2.0);
    let made = h.calibrate().expect("calibrated");
    h.run_until(made + 9.0);
    let live = h.engine.status(h.now_s).calibration.made_at_s;
    assert_eq!(live, Some(made));
    let fx = h.command(EngineCommand::RecordStart {
        dir: Some(dir.clone()),
    });
    assert!(matches!(fx.reply, Some(Ok(_))), "{:?}", fx.reply);
    let start = h.now_s;
    h.run_until(start + 3.0);
    let fx = h.command(EngineCommand::RecordStop);
    assert!(matches!(fx.reply, Some(Ok(_))), "{:?}", fx.reply);
    for _ in 0..200 {
        if h.engine.recording().is_none() {
            break;
        }
        h.step(STEP_S);
    }
    let s = Session::open(&dir).expect("session");
    let (cfg, _) = session_config(&s.meta, &ExportOptions::default()).expect("meta");
    let (timeline, _) = recorded_timeline(&s, &cfg).expect("timeline");
    let mut r = Replayer::open(&s, timeline).expect("replay");
    let mut e = Engine::new(&cfg, EngineOptions::default());
    r.begin(&mut e, 0.0);
    let mut wall = 0.0;
    let at = loop {
        wall += 0.05;
        let pos = r.pump(&mut e, wall);
        e.on_frame(pos);
        if let Some(m) = e.status(pos).calibration.made_at_s {
            break (pos, m);
        }
        assert!(
            wall < 10.0,
            "the replay never took the recorded calibration"
        );
    };
    let (pos, made_at) = at;
    assert!(
        (made_at - made).abs() < 1e-6,
        "made at {made_at} s, live {made} s"
    );
    let age = pos - made_at;
    assert!(
        (9.0..9.6).contains(&age),
        "age {age:.2} s at the replay's start"
    );
}
