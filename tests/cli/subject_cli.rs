//! Subject profiles, body flags and set-up commands through the real binary: `--subject`
//! creates the profile on the XDG data path, `--height`/`--segments` reach the recording and
//! the profile, a calibration is saved into the profile and restored by the next run (no
//! calibration needed, the report says so), `process --subject` uses it offline, the
//! headless monitor takes `identify`/`assign`/`subject save` on stdin, and flags that would
//! do nothing are refused.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use serde_json::Value;

/// The repository's configuration (the documented defaults), so no user file interferes.
const CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config.toml");
/// Deadline for a guided calibration of the simulated subject on a loaded machine.
const CALIBRATION_DEADLINE: Duration = Duration::from_secs(90);
/// Deadline for one report line.
const LINE_DEADLINE: Duration = Duration::from_secs(30);
/// Deadline for a process to exit.
const EXIT_DEADLINE: Duration = Duration::from_secs(60);

fn command(data: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_armcap"));
    c.args(args)
        .env("XDG_DATA_HOME", data)
        .env_remove("XDG_CONFIG_HOME")
        .env("HOME", data);
    c
}

fn run(data: &Path, args: &[&str]) -> Output {
    let mut child = command(data, args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start armcap");
    let until = Instant::now() + EXIT_DEADLINE;
    while child.try_wait().expect("wait").is_none() {
        if Instant::now() > until {
            let _ = child.kill();
            panic!("armcap {args:?} did not exit");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

fn spawn(data: &Path, args: &[&str]) -> Child {
    command(data, args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start armcap")
}

fn lines(r: impl std::io::Read + Send + 'static) -> Receiver<String> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for l in BufReader::new(r).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                return;
            }
        }
    });
    rx
}

/// Wait for a report line satisfying `want` (failing after `deadline`).
fn report_where(
    out: &Receiver<String>,
    deadline: Duration,
    want: impl Fn(&Value) -> bool,
) -> Value {
    let until = Instant::now() + deadline;
    loop {
        assert!(Instant::now() < until, "no such report in time");
        let Ok(l) = out.recv_timeout(Duration::from_secs(5)) else {
            continue;
        };
        let v: Value = serde_json::from_str(&l).expect("JSON");
        if want(&v) {
            return v;
        }
    }
}

fn finish(mut child: Child) -> std::process::ExitStatus {
    let until = Instant::now() + EXIT_DEADLINE;
    loop {
        if let Some(st) = child.try_wait().expect("wait") {
            return st;
        }
        if Instant::now() > until {
            let _ = child.kill();
            panic!("armcap did not exit");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn profile(data: &Path, name: &str) -> toml::Table {
    let path = data.join("armcap/subjects").join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    toml::from_str(&text).expect("profile TOML")
}

fn lengths(v: &toml::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_float().expect("float"))
        .collect()
}

/// Step 1: records 2 s into `session` for the new subject anna, lengths from a height of
/// 1.80 m with the upper arm measured; checks meta.json and the profile, not yet calibrated.
fn record_a_new_subject(d: &Path, session: &Path) {
    let s = session.to_str().expect("utf-8");
    let o = run(
        d,
        &[
            "record",
            "-o",
            s,
            "--config",
            CONFIG,
            "--subject",
            "anna",
            "--height",
            "1.80",
            "--segments",
            ",,0.35,",
            "--duration",
            "2",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let meta: Value =
        serde_json::from_str(&std::fs::read_to_string(session.join("meta.json")).expect("meta"))
            .expect("JSON");
    assert_eq!(meta["subject"], "anna");
    let want = [0.098 * 1.8, 0.1295 * 1.8, 0.35, 0.146 * 1.8];
    let got: Vec<f64> = meta["segment_lengths_m"]
        .as_array()
        .expect("lengths")
        .iter()
        .map(|x| x.as_f64().expect("f64"))
        .collect();
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-9, "{got:?} vs {want:?}");
    }
    let p = profile(d, "anna");
    assert_eq!(p["name"].as_str(), Some("anna"));
    assert_eq!(p["side"].as_str(), Some("right"));
    assert_eq!(lengths(&p["segments_m"]), got, "the profile keeps them");
    assert!(p.get("calibration").is_none(), "not calibrated yet");
}

/// Step 2: one guided calibration of anna in the headless monitor; checks it went into the
/// profile with its time and quality.
fn calibrate_into_the_profile(d: &Path) {
    let mut child = spawn(
        d,
        &[
            "monitor",
            "--headless",
            "--config",
            CONFIG,
            "--subject",
            "anna",
            "--calibrate",
            "guided",
        ],
    );
    let out = lines(child.stdout.take().expect("stdout"));
    let mut stdin = child.stdin.take().expect("stdin");
    report_where(&out, CALIBRATION_DEADLINE, |v| {
        v["calibration"]["state"] == "calibrated"
    });
    writeln!(stdin, "quit").expect("stdin");
    assert!(finish(child).success());
    let p = profile(d, "anna");
    let cal = p["calibration"].as_table().expect("a saved calibration");
    assert!(cal["made_utc"].as_str().is_some_and(|t| t.ends_with('Z')));
    assert!(
        cal["quality"]
            .as_str()
            .is_some_and(|q| q.starts_with("T+N"))
    );
}

/// Step 3: the next monitor run of anna starts calibrated, its first angles near the
/// simulator's truth; `subject save` on stdin saves the profile, and stderr says both.
fn start_restored(d: &Path) {
    let mut child = spawn(
        d,
        &[
            "monitor",
            "--headless",
            "--config",
            CONFIG,
            "--subject",
            "anna",
        ],
    );
    let out = lines(child.stdout.take().expect("stdout"));
    let err = lines(child.stderr.take().expect("stderr"));
    let mut stdin = child.stdin.take().expect("stdin");
    let v = report_where(&out, LINE_DEADLINE, |v| !v["angles"].is_null());
    assert_eq!(v["calibration"]["state"], "calibrated");
    assert_eq!(v["setup"]["subject"], "anna");
    assert_eq!(v["setup"]["calibration_restored"], true);
    for (i, name) in ["shoulder_plane", "shoulder_elevation", "elbow_flexion"]
        .iter()
        .enumerate()
    {
        let (a, t) = (&v["angles"][name], &v["sim_angles"][name]);
        let d = (a.as_f64().expect("angle") - t.as_f64().expect("truth")).abs();
        assert!(
            d < 5.0 || (i == 0 && v["angles"]["shoulder_elevation"].as_f64() < Some(10.0)),
            "{name}: {a} vs {t}"
        );
    }
    writeln!(stdin, "subject save").expect("stdin");
    writeln!(stdin, "quit").expect("stdin");
    assert!(finish(child).success());
    let said: Vec<String> = err.try_iter().collect();
    assert!(
        said.iter()
            .any(|l| l.contains("calibration of") && l.contains("restored")),
        "{said:?}"
    );
    assert!(said.iter().any(|l| l.contains("profile saved")), "{said:?}");
}

/// Step 4: `process --subject anna` of the recording's samples uses the saved calibration.
fn process_with_the_subject(d: &Path, session: &Path) {
    let csv = session.join("samples.csv");
    let out_csv = d.join("angles.csv");
    let o = run(
        d,
        &[
            "process",
            csv.to_str().expect("utf-8"),
            "-o",
            out_csv.to_str().expect("utf-8"),
            "--subject",
            "anna",
        ],
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{e}");
    assert!(e.contains("from subject anna"), "{e}");
    let rows = std::fs::read_to_string(&out_csv)
        .expect("out")
        .lines()
        .count();
    assert!(rows > 100, "{rows} rows");
}

#[test]
fn a_subject_is_created_calibrated_restored_and_used_offline() {
    let data = tempfile::tempdir().expect("tempdir");
    let d = data.path();
    // 1. A recording for a new subject, lengths from the height with the upper arm measured.
    let session = d.join("s1");
    record_a_new_subject(d, &session);
    // 2. Calibrate once: the calibration goes into the profile.
    calibrate_into_the_profile(d);
    // 3. The next run starts calibrated: angles from the first report, no `c` pressed.
    start_restored(d);
    // 4. Offline: the recording's samples processed with the subject's calibration.
    process_with_the_subject(d, &session);
}

#[test]
fn flags_that_would_do_nothing_or_escape_are_refused() {
    let data = tempfile::tempdir().expect("tempdir");
    let d = data.path();
    let cases: [(&[&str], &str); 5] = [
        (
            &[
                "monitor",
                "--headless",
                "--subject",
                "../x",
                "--duration",
                "1",
            ],
            "subject name `../x`",
        ),
        (
            &[
                "monitor",
                "--headless",
                "--replay",
                "/nonexistent",
                "--subject",
                "a",
            ],
            "--subject has no effect with --replay",
        ),
        (
            &[
                "process",
                "/nonexistent.csv",
                "-o",
                "/tmp/x.csv",
                "--subject",
                "nobody",
            ],
            "no profile yet",
        ),
        (&["monitor", "--headless", "--height", "3"], "--height"),
        (
            &["record", "-o", "/tmp/x", "--segments", ",,,"],
            "no length given",
        ),
    ];
    for (args, want) in cases {
        let o = run(d, args);
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} accepted");
        assert!(e.contains(want), "{args:?}: {e}");
    }
}

/// Runs the headless monitor for the subject bo with the configuration `cfg` and drives it on
/// stdin: `identify on` shows the identify state, `assign` proposes the simulator's wiring
/// and `assign confirm` takes it; then `quit`.
fn identify_and_assign(d: &Path, cfg: &Path) {
    let mut child = spawn(
        d,
        &[
            "monitor",
            "--headless",
            "--config",
            cfg.to_str().expect("utf-8"),
            "--subject",
            "bo",
        ],
    );
    let out = lines(child.stdout.take().expect("stdout"));
    let mut stdin = child.stdin.take().expect("stdin");
    writeln!(stdin, "identify on").expect("stdin");
    let v = report_where(&out, LINE_DEADLINE, |v| !v["setup"]["identify"].is_null());
    assert!(v["setup"]["identify"].is_object(), "{v}");
    assert_eq!(v["sensors"]["torso"]["slot"], "Wire ch0");
    writeln!(stdin, "identify off").expect("stdin");
    writeln!(stdin, "assign").expect("stdin");
    report_where(&out, LINE_DEADLINE, |v| {
        v["setup"]["assignment"]["state"] == "running"
    });
    let v = report_where(&out, CALIBRATION_DEADLINE, |v| {
        v["setup"]["assignment"]["state"] != "running"
    });
    let a = &v["setup"]["assignment"];
    assert_eq!(a["state"], "proposed", "{a}");
    assert_eq!(
        (
            &a["proposal"]["torso"],
            &a["proposal"]["upper_arm"],
            &a["proposal"]["forearm"]
        ),
        (&Value::from(2), &Value::from(0), &Value::from(1)),
        "{a}"
    );
    writeln!(stdin, "assign confirm").expect("stdin");
    report_where(&out, LINE_DEADLINE, |v| v["sensors"]["torso"]["id"] == 2);
    writeln!(stdin, "quit").expect("stdin");
    assert!(finish(child).success());
}

/// The (sensor id, segment) pairs of the profile `p`, in its order.
fn profile_sensor_ids(p: &toml::Table) -> Vec<(i64, String)> {
    p["sensor"]
        .as_array()
        .expect("sensors")
        .iter()
        .map(|s| {
            (
                s["id"].as_integer().expect("id"),
                s["segment"].as_str().expect("segment").to_string(),
            )
        })
        .collect()
}

#[test]
fn headless_stdin_drives_identify_and_the_assignment() {
    let data = tempfile::tempdir().expect("tempdir");
    let d = data.path();
    // The simulated subject wired up differently from the configuration's map.
    let cfg = d.join("config.toml");
    std::fs::write(&cfg, "[simulator]\nsensor_ids = [2, 0, 1]\n").expect("config");
    identify_and_assign(d, &cfg);
    let p = profile(d, "bo");
    let ids = profile_sensor_ids(&p);
    assert_eq!(
        ids,
        [
            (2, "torso".to_string()),
            (0, "upper_arm".to_string()),
            (1, "forearm".to_string())
        ]
    );
    // The next run starts with the learnt map.
    let o = run(
        d,
        &[
            "monitor",
            "--headless",
            "--config",
            cfg.to_str().expect("utf-8"),
            "--subject",
            "bo",
            "--duration",
            "1.5",
        ],
    );
    let last = String::from_utf8_lossy(&o.stdout)
        .lines()
        .last()
        .map(str::to_string)
        .expect("a report");
    let v: Value = serde_json::from_str(&last).expect("JSON");
    assert_eq!(v["sensors"]["torso"]["id"], 2, "{last}");
}

#[test]
fn a_profile_stores_lengths_to_a_tenth_of_a_millimetre_and_reads_them_back_unchanged() {
    let data = tempfile::tempdir().expect("tempdir");
    let d = data.path();
    let path = d.join("armcap/subjects/bo.toml");
    let monitor = |extra: &[&str]| {
        let args = [
            &[
                "monitor",
                "--headless",
                "--port",
                "sim",
                "--duration",
                "0.3",
            ][..],
            &["--config", CONFIG, "--subject", "bo"],
            extra,
        ]
        .concat();
        let o = run(d, &args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read_to_string(&path).expect("profile")
    };
    // 1.68 m: the proportions give products like 0.098 × 1.68 = 0.16463999999999995.
    let first = monitor(&["--height", "1.68"]);
    let line = first
        .lines()
        .find(|l| l.starts_with("segments_m"))
        .expect("segments_m");
    assert_eq!(line, "segments_m = [0.1646, 0.2176, 0.3125, 0.2453]");
    // The next run reads them and stores them again byte for byte; a recording uses them.
    assert_eq!(monitor(&[]), first);
    let session = d.join("s");
    let o = run(
        d,
        &[
            "record",
            "-o",
            session.to_str().expect("utf-8"),
            "--port",
            "sim",
            "--duration",
            "0.3",
            "--config",
            CONFIG,
            "--subject",
            "bo",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let meta: Value =
        serde_json::from_str(&std::fs::read_to_string(session.join("meta.json")).expect("meta"))
            .expect("JSON");
    assert_eq!(
        meta["segment_lengths_m"],
        serde_json::json!([0.1646, 0.2176, 0.3125, 0.2453])
    );
}
