//! The native LSL outlet against the reference liblsl (pylsl): a real inlet in a Python process
//! resolves the stream by name over LSL's discovery, reads the channel labels from the full XML
//! info, opens the data feed (test-pattern handshake), receives the samples with the timestamps
//! they were pushed with, and measures the clock offset through the service port.
//!
//! Needs a Python with `pylsl` (`ARMCAP_PYTHON`, else `python3`); skips with a message without.
//! Discovery stays on this machine: the outlet serves at `machine` scope and the inlet reads an
//! `lsl_api.cfg` with `ResolveScope = machine`, so nothing leaves the loopback interface. With
//! `ARMCAP_LSL_TEST_SCOPE=site` both use LSL's default `site` scope (multicast and broadcast
//! discovery); run that only inside a network namespace of its own, e.g.
//! `unshare -rn sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo && cargo test --test
//! recording lsl_pylsl'`.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use armcap::lsl::{LslClock, LslOutlet, OutletSettings, Scope, local_clock, mocap};

use crate::support::lsl;

/// Samples pushed.
const SAMPLES: usize = 600;
/// Generous deadline for each step (the machine is shared and slow).
const DEADLINE: Duration = Duration::from_secs(60);

fn python() -> Option<PathBuf> {
    let exe = std::env::var_os("ARMCAP_PYTHON").map_or_else(|| "python3".into(), PathBuf::from);
    let ok = Command::new(&exe)
        .args(["-c", "import pylsl"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    ok.then_some(exe)
}

/// The discovery scope under test (see the module docs).
fn scope() -> Scope {
    match std::env::var("ARMCAP_LSL_TEST_SCOPE").as_deref() {
        Ok("site") => Scope::Site,
        _ => Scope::Machine,
    }
}

fn spawn_inlet(py: &Path, cfg_dir: &Path, name: &str) -> Child {
    let cfg = cfg_dir.join("lsl_api.cfg");
    let resolve = match scope() {
        Scope::Machine => "machine",
        Scope::Site => "site",
    };
    std::fs::write(&cfg, format!("[multicast]\nResolveScope = {resolve}\n")).expect("cfg");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/lsl_inlet_check.py");
    Command::new(py)
        .arg(script)
        .args([name, &SAMPLES.to_string(), "--idle", "20"])
        .env("LSLAPICFG", &cfg)
        .current_dir(cfg_dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start the inlet")
}

/// Lines of the child's stdout, delivered on a channel so waits can have deadlines.
fn lines(child: &mut Child) -> mpsc::Receiver<String> {
    let out = child.stdout.take().expect("stdout");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

fn wait_line(rx: &mpsc::Receiver<String>, what: &str) -> String {
    rx.recv_timeout(DEADLINE)
        .unwrap_or_else(|_| panic!("no {what} from the inlet within {DEADLINE:?}"))
}

/// Sample k: a ramp per channel, NaN angles for the first 100 samples (before calibration).
fn values(k: usize) -> Vec<f32> {
    (0..mocap::CHANNEL_COUNT)
        .map(|c| {
            if c < 5 && k < 100 {
                f32::NAN
            } else {
                (k * 100 + c) as f32 * 0.25
            }
        })
        .collect()
}

#[test]
fn pylsl_resolves_reads_labels_and_receives_the_pushed_samples() {
    let Some(py) = python() else {
        eprintln!("skipping: no Python with pylsl (set ARMCAP_PYTHON to one that has it)");
        return;
    };
    let _turn = lsl::resolving();
    let name = format!("armcap-pylsl-{}", std::process::id());
    let settings = OutletSettings {
        scope: scope(),
        ..OutletSettings::default()
    };
    let info = mocap::stream_info(
        &name,
        "armcap:sim",
        100.0,
        &[armcap::kinematics::Side::Right],
    );
    let outlet = LslOutlet::open_with(info, &settings).expect("open the outlet");
    let tmp = tempfile::tempdir().expect("tmp");
    let mut child = spawn_inlet(&py, tmp.path(), &name);
    let rx = lines(&mut child);
    assert_eq!(wait_line(&rx, "ready"), "ready");
    let start = Instant::now();
    while outlet.stats().inlets == 0 {
        assert!(
            start.elapsed() < DEADLINE,
            "the inlet never joined the feed"
        );
        std::thread::yield_now();
    }
    // Sample times: 10 ms apart on the acquisition clock, mapped onto LSL's clock.
    let epoch = Instant::now();
    let clock = LslClock::for_epoch(epoch);
    let pushed: Vec<f64> = (0..SAMPLES)
        .map(|k| clock.to_lsl(k as f64 * 0.01))
        .collect();
    for (k, t) in pushed.iter().enumerate() {
        outlet.push(&values(k), *t).expect("push");
    }
    let report: serde_json::Value =
        serde_json::from_str(&wait_line(&rx, "report")).expect("JSON report");
    let status = child.wait().expect("inlet exit");
    assert!(status.success(), "inlet failed: {report}");
    check_report(&report, &name, &pushed);
    assert_eq!(outlet.stats().pushed, SAMPLES as u64);
}

fn check_report(r: &serde_json::Value, name: &str, pushed: &[f64]) {
    assert_eq!(r["name"], name);
    assert_eq!(r["type"], "MoCap");
    assert_eq!(r["channel_count"], mocap::CHANNEL_COUNT);
    assert_eq!(r["nominal_srate"], 100.0);
    assert_eq!(r["source_id"], "armcap:sim");
    let channels = r["channels"].as_array().expect("channels");
    let want = mocap::channels(&[armcap::kinematics::Side::Right]);
    assert_eq!(channels.len(), want.len());
    for (got, want) in channels.iter().zip(&want) {
        assert_eq!(got["label"], want.label.as_str());
        assert_eq!(got["unit"], want.unit.as_str());
        assert_eq!(got["type"], want.type_.as_str());
    }
    let stamps: Vec<f64> = r["timestamps"]
        .as_array()
        .expect("timestamps")
        .iter()
        .map(|t| t.as_f64().expect("number"))
        .collect();
    assert!(
        stamps.len() * 100 >= pushed.len() * 95,
        "received {} of {} samples",
        stamps.len(),
        pushed.len()
    );
    assert!(
        stamps.windows(2).all(|w| w[1] > w[0]),
        "timestamps not monotonic"
    );
    // Every received timestamp is one that was pushed, to the bit, in order.
    let first = pushed
        .iter()
        .position(|t| *t == stamps[0])
        .expect("first stamp pushed");
    assert_eq!(&pushed[first..first + stamps.len()], &stamps[..]);
    // Angles are NaN before calibration, then values.
    assert!(r["first"][0].is_null() && r["first"][5].as_f64().is_some());
    let last = r["last"][0].as_f64().expect("angle after calibration");
    assert_eq!(last, ((first + stamps.len() - 1) * 100) as f64 * 0.25);
    // Same machine, same clock: the measured offset is tiny, and pylsl's clock is ours.
    let offset = r["time_correction_s"].as_f64().expect("time correction");
    assert!(offset.abs() < 0.01, "time correction {offset} s");
    eprintln!(
        "pylsl {} (liblsl {}): {} of {} samples, timestamps identical, time correction {:.6} ms",
        r["pylsl"],
        r["liblsl"],
        stamps.len(),
        pushed.len(),
        offset * 1e3
    );
    let theirs = r["local_clock_s"].as_f64().expect("clock");
    assert!(
        (theirs - local_clock()).abs() < 30.0,
        "pylsl clock {theirs} vs {}",
        local_clock()
    );
}

/// A stream of both arms: the synthetic two-armed subject's calibrated frames (the arms move
/// differently) pushed as the engine's LSL sink pushes them; pylsl reads every per-side label
/// and gets each side's values back as pushed.
#[test]
fn pylsl_reads_a_both_arms_streams_labels_and_values() {
    use armcap::kinematics::Side;
    let Some(py) = python() else {
        eprintln!("skipping: no Python with pylsl (set ARMCAP_PYTHON to one that has it)");
        return;
    };
    let samples = both_arms_samples();
    let _turn = lsl::resolving();
    let name = format!("armcap-pylsl-both-{}", std::process::id());
    let settings = OutletSettings {
        scope: scope(),
        ..OutletSettings::default()
    };
    let sides = [Side::Right, Side::Left];
    let info = mocap::stream_info(&name, "armcap:both", 100.0, &sides);
    let outlet = LslOutlet::open_with(info, &settings).expect("open the outlet");
    let tmp = tempfile::tempdir().expect("tmp");
    let mut child = spawn_inlet(&py, tmp.path(), &name);
    let rx = lines(&mut child);
    assert_eq!(wait_line(&rx, "ready"), "ready");
    let start = Instant::now();
    while outlet.stats().inlets == 0 {
        assert!(
            start.elapsed() < DEADLINE,
            "the inlet never joined the feed"
        );
        std::thread::yield_now();
    }
    let clock = LslClock::for_epoch(Instant::now());
    let pushed: Vec<f64> = (0..SAMPLES)
        .map(|k| clock.to_lsl(k as f64 * 0.01))
        .collect();
    for (values, t) in samples.iter().zip(&pushed) {
        outlet.push(values, *t).expect("push");
    }
    let r: serde_json::Value =
        serde_json::from_str(&wait_line(&rx, "report")).expect("JSON report");
    assert!(
        child.wait().expect("inlet exit").success(),
        "inlet failed: {r}"
    );
    let want = mocap::channels(&sides);
    assert_eq!(r["channel_count"], want.len());
    let labels: Vec<&str> = r["channels"]
        .as_array()
        .expect("channels")
        .iter()
        .map(|c| c["label"].as_str().expect("label"))
        .collect();
    let want_labels: Vec<&str> = want.iter().map(|c| c.label.as_str()).collect();
    assert_eq!(labels, want_labels);
    assert!(labels.contains(&"left_shoulder_elevation") && labels.contains(&"right_wrist_z"));
    let n = r["timestamps"].as_array().expect("timestamps").len();
    let first = pushed
        .iter()
        .position(|t| *t == r["timestamps"][0])
        .expect("first pushed");
    let last = &samples[first + n - 1];
    let got: Vec<f32> = r["last"]
        .as_array()
        .expect("last")
        .iter()
        .map(|v| v.as_f64().expect("finite") as f32)
        .collect();
    assert_eq!(&got, last, "each side's values as pushed");
    let elevation = |side: &str| {
        let i = want_labels
            .iter()
            .position(|l| *l == format!("{side}_shoulder_elevation"));
        got[i.expect("column")]
    };
    assert!(
        (elevation("right") - elevation("left")).abs() > 1.0,
        "the arms differ"
    );
}

/// [`SAMPLES`] LSL samples of the synthetic both-arms session's calibrated frames (from 5 s on,
/// while the arms move), as `mocap::body_sample` makes them.
fn both_arms_samples() -> Vec<Vec<f32>> {
    use armcap::calibration::Pose;
    use armcap::engine::export::ExportOptions;
    let tmp = tempfile::tempdir().expect("tmp");
    crate::support::both_arms::record(tmp.path(), 13.0);
    let session = armcap::recording::session::Session::open(tmp.path()).expect("open");
    let opts = ExportOptions {
        calibrate: vec![(Pose::TPose, 1.0), (Pose::NPose, 4.0)],
        ..ExportOptions::default()
    };
    let (_, run) = armcap::engine::export::run(&session, &opts).expect("run");
    let samples: Vec<Vec<f32>> = run
        .frames
        .iter()
        .filter(|f| f.t_s >= 5.0 && f.calibrated())
        .map(|f| {
            let arms: Vec<_> = f.arms.iter().map(|a| a.output.as_ref()).collect();
            mocap::body_sample(&arms)
        })
        .take(SAMPLES)
        .collect();
    assert_eq!(samples.len(), SAMPLES);
    samples
}
