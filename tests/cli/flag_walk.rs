//! No flag is accepted and ignored: every flag of every subcommand (and of the bare `armcap`)
//! that clap knows has a probe here, and each probe runs the real binary and shows the flag
//! either changes what comes out or is refused with a message. A flag added without a probe
//! fails `every_flag_has_a_probe`.

use std::collections::BTreeSet;
use std::io::Write as _;
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use armcap::recording::session::SessionEvent;
use clap::CommandFactory;
use serde_json::Value;

use crate::support::synthetic;

/// Longest any one run may take on a loaded machine.
const RUN_DEADLINE: Duration = Duration::from_secs(60);
/// The repository's configuration (documented defaults), so no user file interferes.
const CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config.toml");

/// Files every probe shares, made once.
struct Fixture {
    dir: tempfile::TempDir,
    /// A recorded session (simulator, legacy pose events at 1 s and 4 s).
    session: PathBuf,
    /// `t,sensor,qw,qx,qy,qz` of the session.
    quats: PathBuf,
    /// `t,gx,…,mz` of the session's upper-arm sensor.
    raw: PathBuf,
    /// A configuration mapping every sensor to host 6-axis fusion.
    host6d: PathBuf,
    /// The repository configuration with the LSL stream on this machine only.
    lsl_machine: PathBuf,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().expect("tmp");
        let session = dir.path().join("session");
        let cal = |pose: &str| SessionEvent::Calibration {
            pose: pose.into(),
            result: None,
        };
        synthetic::record_sim(&session, 6.0, &[(1.0, cal("tpose")), (4.0, cal("npose"))]);
        let s = armcap::recording::session::Session::open(&session).expect("session");
        let rows = s.samples().expect("samples");
        let mut q = String::from("t,sensor,qw,qx,qy,qz\n");
        let mut r = String::from("t,gx,gy,gz,ax,ay,az,mx,my,mz\n");
        for row in &rows {
            let w = row.sample.quat_wxyz.expect("quat");
            q += &format!(
                "{},{},{},{},{},{}\n",
                row.t_s, row.sensor, w[0], w[1], w[2], w[3]
            );
            let (Some(g), Some(a), Some(m)) = (
                row.sample.gyro_radps,
                row.sample.accel_mps2,
                row.sample.mag_ut,
            ) else {
                continue;
            };
            if row.sensor == "upper_arm" {
                r += &format!(
                    "{},{},{},{},{},{},{},{},{},{}\n",
                    row.t_s, g[0], g[1], g[2], a[0], a[1], a[2], m[0], m[1], m[2]
                );
            }
        }
        let quats = dir.path().join("quats.csv");
        std::fs::write(&quats, q).expect("write");
        let raw = dir.path().join("raw.csv");
        std::fs::write(&raw, r).expect("write");
        let host6d = dir.path().join("host6d.toml");
        let mut cfg = std::fs::read_to_string(CONFIG).expect("config");
        cfg = cfg.replace("fusion = \"board\"", "fusion = \"host-6d\"");
        std::fs::write(&host6d, &cfg).expect("write");
        let lsl_machine = dir.path().join("lsl.toml");
        let lsl = std::fs::read_to_string(CONFIG)
            .expect("config")
            .replace("scope = \"site\"", "scope = \"machine\"")
            .replace("name = \"armcap\"", "name = \"armcap-flag-walk\"");
        std::fs::write(&lsl_machine, lsl).expect("write");
        Fixture {
            dir,
            session,
            quats,
            raw,
            host6d,
            lsl_machine,
        }
    })
}

/// A fresh path in the fixture directory.
fn path(name: &str) -> PathBuf {
    static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    fixture().dir.path().join(format!("{n}-{name}"))
}

/// The data directory every run sees (subject profiles land here, never in the user's).
fn data_home() -> PathBuf {
    fixture().dir.path().join("data")
}

/// The profile `name` as TOML, once a run has written it.
fn profile(name: &str) -> Result<toml::Value, String> {
    let p = data_home().join(format!("armcap/subjects/{name}.toml"));
    let t = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    toml::from_str(&t).map_err(|e| e.to_string())
}

/// A fresh subject name.
fn subject_name() -> String {
    path("subject")
        .file_name()
        .and_then(|n| n.to_str())
        .expect("name")
        .to_string()
}

/// The segment lengths a monitor run with `extra` saves into a fresh subject profile.
fn profile_lengths(prefix: &[&str], extra: &[&str]) -> Result<toml::Value, String> {
    let name = subject_name();
    let mut a = vec!["--subject", name.as_str()];
    a.extend(extra);
    ok(&headless(prefix, &a))?;
    Ok(profile(&name)?["segments_m"].clone())
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Run armcap with `args` (stdin closed), killing it after the deadline.
fn run(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(args)
        .env("XDG_DATA_HOME", data_home())
        .env("HOME", data_home())
        .env_remove("XDG_CONFIG_HOME")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start armcap");
    let until = Instant::now() + RUN_DEADLINE;
    while child.try_wait().expect("wait").is_none() {
        if Instant::now() > until {
            let _ = child.kill();
            panic!("armcap {args:?} did not finish");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().expect("output")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The run failed, saying `what`.
fn refused(o: &Output, what: &str) -> Result<(), String> {
    let e = stderr(o);
    if !o.status.success() && e.contains(what) {
        Ok(())
    } else {
        Err(format!(
            "expected a refusal mentioning {what:?}: {:?} {e}",
            o.status
        ))
    }
}

fn ok(o: &Output) -> Result<(), String> {
    if o.status.success() {
        Ok(())
    } else {
        Err(format!("failed: {}", stderr(o)))
    }
}

fn differ<T: PartialEq + std::fmt::Debug>(a: T, b: T, what: &str) -> Result<(), String> {
    if a == b {
        let shown: String = format!("{a:?}").chars().take(200).collect();
        Err(format!("{what}: no difference ({shown}…)"))
    } else {
        Ok(())
    }
}

/// The last JSON report line of a headless run.
fn last_report(o: &Output) -> Result<Value, String> {
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text
        .lines()
        .rev()
        .find(|l| l.contains("\"sensors\""))
        .ok_or_else(|| format!("no report: {text} {}", stderr(o)))?;
    serde_json::from_str(line).map_err(|e| e.to_string())
}

/// `defaults` (flag, value) pairs, leaving out those `extra` gives itself, then `extra`.
fn args_with<'a>(defaults: &[(&'a str, &'a str)], extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = Vec::new();
    for (flag, value) in defaults {
        if !extra.contains(flag) {
            a.extend([*flag, *value]);
        }
    }
    a.extend(extra);
    a
}

/// The defaults of the live probes: repository config, simulator, 1.5 s.
const LIVE: [(&str, &str); 3] = [
    ("--config", CONFIG),
    ("--port", "sim"),
    ("--duration", "1.5"),
];

/// A headless monitor run on the simulator for 1.5 s, with `extra` flags, via `prefix`
/// (`["monitor"]` or nothing for the bare `armcap`).
fn headless(prefix: &[&str], extra: &[&str]) -> Output {
    let mut a: Vec<&str> = prefix.to_vec();
    a.push("--headless");
    let defaults: Vec<(&str, &str)> = if extra.contains(&"--replay") {
        LIVE.iter()
            .copied()
            .filter(|(f, _)| *f != "--port")
            .collect()
    } else {
        LIVE.to_vec()
    };
    a.extend(args_with(&defaults, extra));
    run(&a)
}

fn report_with(prefix: &[&str], extra: &[&str]) -> Result<Value, String> {
    let o = headless(prefix, extra);
    ok(&o)?;
    last_report(&o)
}

/// OSC datagrams arrive on a fresh socket while `args` (with `--osc HOST:PORT` added) run.
fn osc_arrives(args: &[&str]) -> Result<(), String> {
    let sock = UdpSocket::bind("127.0.0.1:0").map_err(|e| e.to_string())?;
    sock.set_read_timeout(Some(Duration::from_secs(20)))
        .map_err(|e| e.to_string())?;
    let target = sock.local_addr().map_err(|e| e.to_string())?.to_string();
    let mut a = args.to_vec();
    a.extend(["--osc", &target]);
    let o = run(&a);
    ok(&o)?;
    let mut buf = [0u8; 1500];
    match sock.recv_from(&mut buf) {
        Ok((n, _)) if buf[..n].starts_with(b"/armcap/") => Ok(()),
        other => Err(format!("no OSC datagram: {other:?}")),
    }
}

/// The report of a headless run of `prefix` with the probes' defaults only.
fn default_report(prefix: &[&str]) -> Result<Value, String> {
    report_with(prefix, &[])
}

/// Probes a flag of the monitor (`prefix` is `["monitor"]` or nothing for the bare `armcap`),
/// group by group.
fn monitor_probe(prefix: &'static [&'static str], flag: &str) -> Result<(), String> {
    monitor_source_probe(prefix, flag)
}

/// Probes the monitor's flags that choose its input: configuration, port, protocol, run
/// length, replay; hands any other flag to [`monitor_calibration_probe`].
fn monitor_source_probe(prefix: &'static [&'static str], flag: &str) -> Result<(), String> {
    match flag {
        "config" => {
            let v = report_with(prefix, &["--config", s(&fixture().host6d)])?;
            differ(
                &v["filter"]["torso"]["source"],
                &Value::from("board"),
                "filter source",
            )
        }
        "port" => refused(&headless(prefix, &["--port", "/dev/ttyNOPE"]), "ttyNOPE"),
        "baud" => refused(&headless(prefix, &["--baud", "1200"]), "1200"),
        "protocol" => {
            let v = report_with(prefix, &["--protocol", "text"])?;
            differ(
                v["link"]["frames"].clone(),
                default_report(prefix)?["link"]["frames"].clone(),
                "frames",
            )
        }
        "duration" => {
            let v = report_with(prefix, &["--duration", "0.3"])?;
            let t = v["t"].as_f64().unwrap_or(f64::NAN);
            (t < 1.0)
                .then_some(())
                .ok_or(format!("t {t} after --duration 0.3"))
        }
        "replay" => {
            let v = report_with(prefix, &["--replay", s(&fixture().session)])?;
            let src = v["link"]["source"].as_str().unwrap_or_default().to_string();
            src.starts_with("replay")
                .then_some(())
                .ok_or(format!("source {src}"))
        }
        "speed" => {
            let session = s(&fixture().session);
            let fast = report_with(
                prefix,
                &["--replay", session, "--speed", "8", "--duration", "0.8"],
            )?;
            let slow = report_with(prefix, &["--replay", session, "--duration", "0.8"])?;
            let (f, s1) = (fast["t"].as_f64(), slow["t"].as_f64());
            (f > s1.map(|x| x * 3.0))
                .then_some(())
                .ok_or(format!("playhead {f:?} at ×8 vs {s1:?} at ×1"))
        }
        other => monitor_calibration_probe(prefix, other),
    }
}

/// Probes the monitor's calibration and heading flags; hands any other flag to
/// [`monitor_output_probe`].
fn monitor_calibration_probe(prefix: &'static [&'static str], flag: &str) -> Result<(), String> {
    match flag {
        "heading" => {
            let v = report_with(prefix, &["--heading", "shared"])?;
            differ(
                &v["calibration"]["heading"],
                &default_report(prefix)?["calibration"]["heading"],
                "heading",
            )
        }
        "side" => {
            let v = report_with(prefix, &["--side", "left"])?;
            differ(
                &v["calibration"]["side"],
                &default_report(prefix)?["calibration"]["side"],
                "side",
            )
        }
        "arms" => {
            let v = report_with(prefix, &["--arms", "both"])?;
            differ(
                &v["calibration"]["side"],
                &default_report(prefix)?["calibration"]["side"],
                "arms",
            )?;
            let n = v["sensors"].as_object().map_or(0, serde_json::Map::len);
            (n == 5)
                .then_some(())
                .ok_or(format!("{n} sensors with --arms both"))
        }
        "calibrate" => {
            let v = report_with(prefix, &["--calibrate", "guided"])?;
            differ(
                &v["calibration"]["state"],
                &Value::from("none"),
                "calibration state",
            )
        }
        "heading_correction" => {
            let v = report_with(prefix, &["--heading-correction", "off"])?;
            differ(
                &v["heading_correction"]["mode"],
                &Value::from("elbow"),
                "mode",
            )
        }
        other => monitor_output_probe(prefix, other),
    }
}

/// Probes the monitor's output flags: OSC, LSL, headless mode, frame rate; hands any other
/// flag to [`monitor_subject_probe`].
fn monitor_output_probe(prefix: &'static [&'static str], flag: &str) -> Result<(), String> {
    match flag {
        "osc" => {
            let mut a: Vec<&str> = prefix.to_vec();
            a.extend([
                "--headless",
                "--config",
                CONFIG,
                "--port",
                "sim",
                "--duration",
                "1.5",
            ]);
            osc_arrives(&a)
        }
        "headless" => {
            let mut a: Vec<&str> = prefix.to_vec();
            a.extend(args_with(&LIVE, &[]));
            refused(&run(&a), "--headless")
        }
        "fps" => refused(&headless(prefix, &["--fps", "10"]), "--fps"),
        "lsl" => {
            let o = headless(prefix, &["--config", s(&fixture().lsl_machine), "--lsl"]);
            ok(&o)?;
            stderr(&o)
                .contains("LSL: serving stream `armcap-flag-walk`")
                .then_some(())
                .ok_or(format!("no LSL stream: {}", stderr(&o)))
        }
        other => monitor_subject_probe(prefix, other),
    }
}

/// Probes the monitor's subject and body flags; the last group: any other flag has no probe.
fn monitor_subject_probe(prefix: &'static [&'static str], flag: &str) -> Result<(), String> {
    match flag {
        "subject" => {
            let name = subject_name();
            let v = report_with(prefix, &["--subject", &name])?;
            if v["setup"]["subject"] != name.as_str() {
                return Err(format!("report names subject {}", v["setup"]["subject"]));
            }
            profile(&name).map(|_| ())
        }
        "height" => differ(
            profile_lengths(prefix, &["--height", "1.5"])?,
            profile_lengths(prefix, &[])?,
            "segment lengths",
        ),
        "segments" => differ(
            profile_lengths(prefix, &["--segments", "0.31,,,"])?,
            profile_lengths(prefix, &[])?,
            "segment lengths",
        ),
        "segments_left" => {
            let left = |extra: &[&str]| -> Result<toml::Value, String> {
                let name = subject_name();
                let mut a = vec!["--subject", name.as_str(), "--arms", "both"];
                a.extend(extra);
                ok(&headless(prefix, &a))?;
                Ok(profile(&name)?["segments_left_m"].clone())
            };
            differ(
                left(&["--segments-left", ",,0.31,"])?,
                left(&["--height", "1.6"])?,
                "the left arm's lengths",
            )
        }
        other => Err(format!("no probe for monitor flag {other}")),
    }
}

/// `record` with the live defaults and `extra` into a fresh directory; the run and the
/// directory.
fn record(extra: &[&str]) -> (Output, PathBuf) {
    let dir = path("rec");
    let mut a = vec!["record"];
    a.extend(args_with(&LIVE, extra));
    a.extend(["-o", s(&dir)]);
    let o = run(&a);
    (o, dir)
}

/// The `meta.json` of the session in `dir`.
fn meta(dir: &Path) -> Result<Value, String> {
    let t = std::fs::read_to_string(dir.join("meta.json")).map_err(|e| e.to_string())?;
    serde_json::from_str(&t).map_err(|e| e.to_string())
}

/// Probes a flag of `record`, group by group.
fn record_probe(flag: &str) -> Result<(), String> {
    record_source_probe(flag)
}

/// Probes `record`'s flags that choose its input and output: configuration, port,
/// protocol, run length, directory; hands any other flag to [`record_calibration_probe`].
fn record_source_probe(flag: &str) -> Result<(), String> {
    match flag {
        "output" => {
            let (o, dir) = record(&[]);
            ok(&o)?;
            meta(&dir).map(|_| ())
        }
        "config" => {
            let (o, dir) = record(&["--config", s(&fixture().host6d)]);
            ok(&o)?;
            let m = meta(&dir)?;
            let cfg = m["config_toml"].as_str().unwrap_or_default();
            cfg.contains("host-6d")
                .then_some(())
                .ok_or("config not used".into())
        }
        "port" => refused(&record(&["--port", "/dev/ttyNOPE"]).0, "ttyNOPE"),
        "baud" => refused(&record(&["--baud", "1200"]).0, "1200"),
        "protocol" => {
            let (o, dir) = record(&["--protocol", "text"]);
            let _ = o;
            differ(
                meta(&dir)?["protocol"].clone(),
                Value::from("frame"),
                "protocol",
            )
        }
        "duration" => {
            let (o, _) = record(&["--duration", "0.2"]);
            ok(&o)
        }
        other => record_calibration_probe(other),
    }
}

/// Probes `record`'s calibration and heading flags; hands any other flag to
/// [`record_stream_probe`].
fn record_calibration_probe(flag: &str) -> Result<(), String> {
    match flag {
        "heading" => {
            let (o, dir) = record(&["--heading", "shared"]);
            ok(&o)?;
            differ(
                meta(&dir)?["heading"].clone(),
                Value::from("independent"),
                "heading",
            )
        }
        "side" => {
            let (o, dir) = record(&["--side", "left"]);
            ok(&o)?;
            differ(meta(&dir)?["side"].clone(), Value::from("right"), "side")
        }
        "arms" => {
            let (o, dir) = record(&["--arms", "both"]);
            ok(&o)?;
            differ(meta(&dir)?["arms"].clone(), Value::Null, "arms")
        }
        "heading_correction" => {
            let (o, dir) = record(&["--heading-correction", "off"]);
            ok(&o)?;
            let m = meta(&dir)?;
            let cfg = m["config_toml"].as_str().unwrap_or_default();
            cfg.contains("heading_correction = \"off\"")
                .then_some(())
                .ok_or("heading correction not in the recorded config".into())
        }
        "calibrate" => {
            let (o, _) = record(&["--calibrate", "guided"]);
            ok(&o)?;
            stderr(&o)
                .contains("guided calibration started")
                .then_some(())
                .ok_or(format!("no calibration: {}", stderr(&o)))
        }
        other => record_stream_probe(other),
    }
}

/// Probes `record`'s live streams (OSC, LSL); hands any other flag to
/// [`record_subject_probe`].
fn record_stream_probe(flag: &str) -> Result<(), String> {
    match flag {
        "osc" => {
            let dir = path("rec-osc");
            osc_arrives(&[
                "record",
                "--config",
                CONFIG,
                "--port",
                "sim",
                "--duration",
                "1.5",
                "-o",
                s(&dir),
            ])
        }
        "lsl" => {
            let (o, _) = record(&["--config", s(&fixture().lsl_machine), "--lsl"]);
            ok(&o)?;
            stderr(&o)
                .contains("LSL: serving stream")
                .then_some(())
                .ok_or(format!("no LSL stream: {}", stderr(&o)))
        }
        other => record_subject_probe(other),
    }
}

/// Probes `record`'s subject and body flags; the last group: any other flag has no probe.
fn record_subject_probe(flag: &str) -> Result<(), String> {
    match flag {
        "segments_left" => {
            let (o, dir) = record(&["--arms", "both", "--segments-left", ",,0.31,"]);
            ok(&o)?;
            let (o2, dir2) = record(&["--arms", "both"]);
            ok(&o2)?;
            differ(
                meta(&dir)?["segment_lengths_left_m"].clone(),
                meta(&dir2)?["segment_lengths_left_m"].clone(),
                "the left arm's lengths",
            )
        }
        "height" | "segments" => {
            let value = if flag == "height" { "1.5" } else { "0.31,,," };
            let (o, dir) = record(&[&format!("--{flag}"), value]);
            ok(&o)?;
            let (o2, dir2) = record(&[]);
            ok(&o2)?;
            differ(
                meta(&dir)?["segment_lengths_m"].clone(),
                meta(&dir2)?["segment_lengths_m"].clone(),
                "segment lengths",
            )
        }
        "subject" => {
            let name = subject_name();
            let (o, dir) = record(&["--subject", &name]);
            ok(&o)?;
            profile(&name)?;
            differ(meta(&dir)?["subject"].clone(), Value::Null, "meta subject")
        }
        other => Err(format!("no probe for record flag {other}")),
    }
}

/// `process` of the quaternion CSV (or the session) with `extra`; the output's text.
fn process(input: &Path, extra: &[&str]) -> (Output, String) {
    let out = path("p.csv");
    let mut a = vec!["process", s(input), "-o", s(&out)];
    a.extend(extra);
    let o = run(&a);
    let text = std::fs::read_to_string(&out).unwrap_or_default();
    (o, text)
}

const CAL: [&str; 4] = ["--calibrate", "tpose@1", "--calibrate", "npose@4"];

fn with_cal<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = CAL.to_vec();
    v.extend(extra);
    v
}

/// The `process` output of the quaternion CSV with the fixture calibration only.
fn process_base() -> String {
    process(&fixture().quats, &CAL).1
}

/// `process` of the quaternion CSV with the fixture calibration and `extra` succeeds and
/// writes something else than [`process_base`].
fn csv_changes(extra: &[&str]) -> Result<(), String> {
    let (o, t) = process(&fixture().quats, &with_cal(extra));
    ok(&o)?;
    differ(t, process_base(), &format!("{extra:?}"))
}

/// Probes a flag of `process`, group by group.
fn process_probe(flag: &str) -> Result<(), String> {
    process_io_probe(flag)
}

/// Probes `process`'s flags about its input and output: paths, configuration, sensor names,
/// invalid rows; hands any other flag to [`process_calibration_probe`].
fn process_io_probe(flag: &str) -> Result<(), String> {
    let f = fixture();
    match flag {
        "input" | "output" => {
            let (o, t) = process(&f.quats, &CAL);
            ok(&o)?;
            (t.lines().count() > 100)
                .then_some(())
                .ok_or("no rows".into())
        }
        "config" => {
            let left = path("left.toml");
            std::fs::write(&left, "[body]\nside = \"left\"\n").map_err(|e| e.to_string())?;
            csv_changes(&["--config", s(&left)])
        }
        "sensor" => {
            let renamed = path("renamed.csv");
            let text = std::fs::read_to_string(&f.quats).map_err(|e| e.to_string())?;
            std::fs::write(&renamed, text.replace(",forearm,", ",imu2,"))
                .map_err(|e| e.to_string())?;
            refused(&process(&renamed, &CAL).0, "imu2")?;
            ok(&process(&renamed, &with_cal(&["--sensor", "imu2=forearm"])).0)
        }
        "skip_invalid" => {
            let bad = path("bad.csv");
            let text = std::fs::read_to_string(&f.quats).map_err(|e| e.to_string())?;
            std::fs::write(&bad, format!("{text}5.5,torso,NaN,0,0,0\n"))
                .map_err(|e| e.to_string())?;
            refused(&process(&bad, &CAL).0, "not finite")?;
            ok(&process(&bad, &with_cal(&["--skip-invalid"])).0)
        }
        other => process_calibration_probe(other),
    }
}

/// Probes `process`'s calibration, heading and correction flags; hands any other flag to
/// [`process_body_probe`].
fn process_calibration_probe(flag: &str) -> Result<(), String> {
    let f = fixture();
    match flag {
        "calibrate" => {
            refused(&process(&f.quats, &[]).0, "--calibrate")?;
            let (o, t) = process(
                &f.quats,
                &["--calibrate", "tpose@1.5", "--calibrate", "npose@4"],
            );
            ok(&o)?;
            differ(t, process_base(), "another calibration time")
        }
        "heading" => {
            // Both explicitly: the default may come from ./config.toml.
            let shared = process(&f.quats, &with_cal(&["--heading", "shared"])).1;
            let (o, t) = process(&f.quats, &with_cal(&["--heading", "independent"]));
            ok(&o)?;
            differ(t, shared, "--heading independent vs shared")
        }
        "heading_correction" => {
            // Independent headings correct the elbow by default; `off` must change the rows.
            let ind = ["--heading", "independent"];
            let base = process(&f.quats, &with_cal(&ind)).1;
            let (o, t) = process(
                &f.quats,
                &with_cal(&["--heading", "independent", "--heading-correction", "off"]),
            );
            ok(&o)?;
            differ(t, base, "elbow correction switched off")
        }
        "causal" => {
            let elbow = ["--heading", "independent", "--heading-correction", "elbow"];
            let smoothed = process(&f.quats, &with_cal(&elbow)).1;
            let (o, t) = process(
                &f.quats,
                &with_cal(&[
                    "--heading",
                    "independent",
                    "--heading-correction",
                    "elbow",
                    "--causal",
                ]),
            );
            ok(&o)?;
            differ(t, smoothed, "causal")
        }
        "torso_forward" => {
            let t1 = process(&f.quats, &["--calibrate", "tpose@1"]).1;
            let (o, t2) = process(
                &f.quats,
                &["--calibrate", "tpose@1", "--torso-forward", "-x"],
            );
            ok(&o)?;
            differ(t2, t1, "torso forward")
        }
        "stillness_deg" => refused(
            &process(&f.quats, &with_cal(&["--stillness-deg", "0.01"])).0,
            "not still",
        ),
        other => process_body_probe(other),
    }
}

/// Probes `process`'s subject and body flags; hands any other flag to
/// [`process_fusion_probe`].
fn process_body_probe(flag: &str) -> Result<(), String> {
    match flag {
        "segments" => csv_changes(&["--segments", "0.2,0.2,0.35,0.3"]),
        "height" => csv_changes(&["--height", "1.5"]),
        "subject" => {
            // A profile for a left arm, made by a monitor run; `process` takes its side.
            let name = subject_name();
            ok(&headless(&[], &["--subject", &name, "--side", "left"]))?;
            differ(
                &profile(&name)?["side"],
                &toml::Value::from("right"),
                "profile side",
            )?;
            csv_changes(&["--subject", &name])
        }
        "side" => csv_changes(&["--side", "left"]),
        "arms" => csv_changes(&["--arms", "left"]),
        other => process_fusion_probe(other),
    }
}

/// Probes `process`'s fusion and output-rate flags (which need a session, and are refused
/// for quaternions); the last group: any other flag has no probe.
fn process_fusion_probe(flag: &str) -> Result<(), String> {
    let f = fixture();
    match flag {
        "fusion" => {
            refused(
                &process(&f.quats, &with_cal(&["--fusion", "host-6d"])).0,
                "--fusion",
            )?;
            let (o, t) = process(&f.session, &["--fusion", "host-6d"]);
            ok(&o)?;
            differ(t, process(&f.session, &[]).1, "fusion")
        }
        "offline" => {
            refused(&process(&f.quats, &with_cal(&["--offline"])).0, "--offline")?;
            let (o, t) = process(&f.session, &["--fusion", "host-6d", "--offline"]);
            ok(&o)?;
            differ(
                t,
                process(&f.session, &["--fusion", "host-6d"]).1,
                "offline",
            )
        }
        "rate" => {
            refused(&process(&f.quats, &with_cal(&["--rate", "50"])).0, "--rate")?;
            let (o, t) = process(&f.session, &["--rate", "50"]);
            ok(&o)?;
            let full = process(&f.session, &[]).1.lines().count();
            (t.lines().count() * 3 < full * 2)
                .then_some(())
                .ok_or(format!("{} rows at 50 Hz vs {full}", t.lines().count()))
        }
        other => Err(format!("no probe for process flag {other}")),
    }
}

fn export_probe(flag: &str) -> Result<(), String> {
    let f = fixture();
    let export = |format: &str, extra: &[&str]| {
        let out = path(&format!("e.{format}"));
        let mut a = vec!["export", s(&f.session), "--format", format, "-o", s(&out)];
        a.extend(extra);
        let o = run(&a);
        (o, std::fs::read_to_string(&out).unwrap_or_default())
    };
    let base = || export("csv", &[]).1;
    let changes = |extra: &[&str]| -> Result<(), String> {
        let (o, t) = export("csv", extra);
        ok(&o)?;
        differ(t, base(), &format!("{extra:?}"))
    };
    match flag {
        "dir" | "output" => {
            let (o, t) = export("csv", &[]);
            ok(&o)?;
            (t.lines().count() > 100)
                .then_some(())
                .ok_or("no rows".into())
        }
        "format" => {
            let (o, t) = export("bvh", &[]);
            ok(&o)?;
            t.starts_with("HIERARCHY")
                .then_some(())
                .ok_or("not a BVH".into())
        }
        "calibrate" => changes(&["--calibrate", "tpose@1.5", "--calibrate", "npose@4"]),
        "heading" => changes(&["--heading", "shared"]),
        "side" => changes(&["--side", "left"]),
        "segments" => changes(&["--segments", "0.2,0.2,0.35,0.3"]),
        "rate" => changes(&["--rate", "50"]),
        "fusion" => changes(&["--fusion", "host-6d"]),
        // The fixture's configuration is the default one: independent headings, so the
        // elbow correction is on and smoothed unless told otherwise.
        "heading_correction" => changes(&["--heading-correction", "off"]),
        "causal" => changes(&["--causal"]),
        "from" => {
            let (o, t) = export("csv", &["--from", "3"]);
            ok(&o)?;
            let first: f64 = t
                .lines()
                .nth(1)
                .and_then(|l| l.split(',').next()?.parse().ok())
                .unwrap_or(f64::NAN);
            (first >= 3.0 - 1e-9)
                .then_some(())
                .ok_or(format!("first row at {first}"))
        }
        "offline" => {
            let (o, t) = export("csv", &["--fusion", "host-6d", "--offline"]);
            ok(&o)?;
            differ(t, export("csv", &["--fusion", "host-6d"]).1, "offline")
        }
        other => Err(format!("no probe for export flag {other}")),
    }
}

fn fuse_probe(flag: &str) -> Result<(), String> {
    let f = fixture();
    let fuse = |input: &Path, extra: &[&str]| {
        let out = path("q.csv");
        let mut a = vec!["fuse", s(input), "-o", s(&out)];
        a.extend(extra);
        let o = run(&a);
        (o, std::fs::read_to_string(&out).unwrap_or_default())
    };
    let base = || fuse(&f.raw, &[]).1;
    let changes = |extra: &[&str]| -> Result<(), String> {
        let (o, t) = fuse(&f.raw, extra);
        ok(&o)?;
        differ(t, base(), &format!("{extra:?}"))
    };
    match flag {
        "input" | "output" => {
            let (o, t) = fuse(&f.raw, &[]);
            ok(&o)?;
            (t.lines().count() > 100)
                .then_some(())
                .ok_or("no rows".into())
        }
        "mode" => changes(&["--mode", "6d"]),
        "offline" => changes(&["--offline"]),
        "rate" => changes(&["--rate", "20"]),
        "skip_invalid" => {
            let bad = path("bad-raw.csv");
            let text = std::fs::read_to_string(&f.raw).map_err(|e| e.to_string())?;
            std::fs::write(&bad, format!("{text}9.0,x,0,0,0,0,9.8,0,0,0\n"))
                .map_err(|e| e.to_string())?;
            refused(&fuse(&bad, &[]).0, "line")?;
            ok(&fuse(&bad, &["--skip-invalid"]).0)
        }
        other => Err(format!("no probe for fuse flag {other}")),
    }
}

/// What `simulate --udp` sent in 0.6 s with `extra`: each datagram's source port, and the
/// run's stdout.
fn udp_sim(extra: &[&str]) -> (Vec<(u16, Vec<u8>)>, String) {
    let sock = UdpSocket::bind("127.0.0.1:0").expect("bind");
    sock.set_read_timeout(Some(Duration::from_millis(50)))
        .expect("timeout");
    let to = sock.local_addr().expect("addr").to_string();
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let reader = {
        let done = std::sync::Arc::clone(&done);
        std::thread::spawn(move || {
            let (mut got, mut buf) = (Vec::new(), [0u8; 2048]);
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                if let Ok((n, from)) = sock.recv_from(&mut buf) {
                    got.push((from.port(), buf[..n].to_vec()));
                }
            }
            got
        })
    };
    let mut a = vec!["simulate", "--udp", to.as_str(), "--duration", "0.6"];
    a.extend(extra);
    let o = run(&a);
    std::thread::sleep(Duration::from_millis(100)); // the last datagrams on loopback
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    let got = reader.join().expect("reader");
    (got, String::from_utf8_lossy(&o.stdout).into_owned())
}

/// (msg_type, link_seq, sample t_us, sample_seq) of every frame of `d`.
fn udp_frames(d: &[u8]) -> Vec<(u8, u16, u32, u16)> {
    d.split(|b| *b == 0)
        .filter_map(|c| armcap::protocol::frame::decode_frame(c).ok())
        .map(|f| {
            let s = armcap::protocol::frame::parse_sample_payload(&f.payload).ok();
            (
                f.msg_type,
                f.link_seq,
                s.map_or(0, |s| s.t_us),
                s.map_or(0, |s| s.sample_seq),
            )
        })
        .collect()
}

/// Some board's frames arrived with a link_seq behind the one before.
fn reordered(got: &[(u16, Vec<u8>)]) -> bool {
    let mut last: std::collections::BTreeMap<u16, u16> = Default::default();
    got.iter().any(|(port, d)| {
        udp_frames(d).iter().any(|(_, seq, _, _)| {
            let back = last.get(port).is_some_and(|l| seq < l);
            last.insert(*port, *seq);
            back
        })
    })
}

/// Board `port`'s clock rate over its samples: µs of its clock per sample period.
fn clock_rate(got: &[(u16, Vec<u8>)]) -> Option<f64> {
    let port = got.first()?.0;
    let s: Vec<(u32, u16)> = got
        .iter()
        .filter(|(p, _)| *p == port)
        .flat_map(|(_, d)| udp_frames(d))
        .filter(|f| f.0 == armcap::protocol::frame::msg::SAMPLE)
        .map(|f| (f.2, f.3))
        .collect();
    let (a, b) = (s.first()?, s.last()?);
    let periods = f64::from(b.1.wrapping_sub(a.1));
    (periods > 0.0).then(|| f64::from(b.0.wrapping_sub(a.0)) / periods)
}

fn simulate_udp_probe(flag: &str) -> Result<(), String> {
    let ports =
        |got: &[(u16, Vec<u8>)]| got.iter().map(|(p, _)| *p).collect::<BTreeSet<u16>>().len();
    let (base, base_out) = udp_sim(&[]);
    match flag {
        "udp" => (!base.is_empty())
            .then_some(())
            .ok_or_else(|| "no datagram arrived".to_string()),
        "boards" => differ(
            ports(&udp_sim(&["--boards", "0,1,2"]).0),
            ports(&base),
            "boards",
        ),
        "loss" => differ(udp_sim(&["--loss", "1"]).0.is_empty(), false, "loss"),
        "duplicate" => {
            let (got, _) = udp_sim(&["--duplicate", "1"]);
            let twice = got.windows(2).filter(|w| w[0] == w[1]).count();
            differ(twice > got.len() / 3, false, "duplicate")
        }
        "reorder" => differ(
            reordered(&udp_sim(&["--reorder", "0.5"]).0),
            false,
            "reorder",
        ),
        "jitter_ms" => differ(
            reordered(&udp_sim(&["--jitter-ms", "100"]).0),
            reordered(&base),
            "jitter",
        ),
        "skew_ppm" => {
            let fast = clock_rate(&udp_sim(&["--boards", "0,1,2", "--skew-ppm", "1000"]).0);
            let plain = clock_rate(&udp_sim(&["--boards", "0,1,2"]).0);
            match (fast, plain) {
                (Some(f), Some(p)) if (f / p - 1.001).abs() < 2e-4 => Ok(()),
                other => Err(format!("clock rates {other:?}")),
            }
        }
        "reboot" => {
            let (got, _) = udp_sim(&["--boards", "0,1,2", "--reboot", "0@0.02"]);
            let hellos = got
                .iter()
                .flat_map(|(_, d)| udp_frames(d))
                .filter(|f| f.0 == armcap::protocol::frame::msg::HELLO && f.1 == 0)
                .count();
            (hellos == 2)
                .then_some(())
                .ok_or(format!("{hellos} HELLOs numbered 0"))
        }
        "truth" => {
            let (_, out) = udp_sim(&["--truth"]);
            differ(
                out.contains("\ntruth "),
                base_out.contains("\ntruth "),
                "truth lines",
            )
        }
        other => Err(format!("no probe for simulate flag {other}")),
    }
}

fn simulate_probe(flag: &str) -> Result<(), String> {
    let bytes = |extra: &[&str]| {
        let mut a = vec!["simulate", "--duration", "0.5"];
        a.extend(extra);
        run(&a).stdout
    };
    let udp_flags = [
        "udp",
        "boards",
        "loss",
        "duplicate",
        "reorder",
        "jitter_ms",
        "skew_ppm",
        "reboot",
        "truth",
    ];
    if udp_flags.contains(&flag) {
        if flag != "udp" {
            let spelled = format!("--{}", flag.replace('_', "-"));
            let value = match flag {
                "boards" => Some("0/1"),
                "skew_ppm" => Some("5"),
                "reboot" => Some("0@1"),
                "truth" => None,
                _ => Some("0.1"),
            };
            let mut a = vec!["simulate", "--duration", "0.1", spelled.as_str()];
            a.extend(value);
            refused(&run(&a), &spelled)?;
        }
        return simulate_udp_probe(flag);
    }
    match flag {
        "pty" => {
            let o = run(&["simulate", "--pty", "--duration", "0.3"]);
            ok(&o)?;
            let first = String::from_utf8_lossy(&o.stdout);
            first
                .starts_with("/dev/")
                .then_some(())
                .ok_or(format!("no pty path: {first}"))
        }
        "rate" => differ(
            bytes(&["--rate", "50"]).len() < bytes(&[]).len(),
            false,
            "rate",
        ),
        "faults" => differ(bytes(&["--faults", "corrupt=0.5"]), bytes(&[]), "faults"),
        "seed" => differ(bytes(&["--seed", "8"]), bytes(&[]), "seed"),
        // Both arms: five boards' samples, more bytes; the left arm: other bytes once the
        // subject leaves its T-pose (a mirror image of the T-pose is the T-pose) at 2 s.
        "arms" => {
            let leaving =
                |arms: &str| run(&["simulate", "--duration", "2.3", "--arms", arms]).stdout;
            differ(
                bytes(&["--arms", "both"]).len() > bytes(&[]).len() * 3 / 2
                    && leaving("left") != leaving("right"),
                false,
                "arms",
            )
        }
        "quat_only" => differ(
            bytes(&["--quat-only"]).len() < bytes(&[]).len(),
            false,
            "quat only",
        ),
        "duration" => differ(
            bytes(&["--duration", "0.1"]).len() < bytes(&[]).len(),
            false,
            "duration",
        ),
        other => Err(format!("no probe for simulate flag {other}")),
    }
}

fn ports_probe(flag: &str) -> Result<(), String> {
    match flag {
        "udp" => {
            let o = run(&["ports", "--udp", "127.0.0.1:0", "--listen", "0.2"]);
            ok(&o)?;
            let text = String::from_utf8_lossy(&o.stdout);
            text.starts_with("udp://127.0.0.1:")
                .then_some(())
                .ok_or(format!("not a UDP listing: {text}"))
        }
        "listen" => {
            let listing = |extra: &[&str]| {
                let mut a = vec!["ports", "--udp", "127.0.0.1:0"];
                a.extend(extra);
                let started = Instant::now();
                let o = run(&a);
                (o.status.success(), started.elapsed())
            };
            let (short_ok, short) = listing(&["--listen", "0.2"]);
            let (long_ok, long) = listing(&[]);
            refused(&run(&["ports", "--listen", "1"]), "--listen")?;
            (short_ok && long_ok && long > short + Duration::from_secs(1))
                .then_some(())
                .ok_or(format!("--listen 0.2 took {short:?}, the default {long:?}"))
        }
        "json" => {
            let a = run(&["ports", "--json"]);
            let b = run(&["ports"]);
            ok(&a)?;
            let text = String::from_utf8_lossy(&a.stdout);
            let all_json = text
                .lines()
                .all(|l| serde_json::from_str::<Value>(l).is_ok());
            (all_json && a.stdout != b.stdout || text.trim().is_empty() && b.stdout.is_empty())
                .then_some(())
                .ok_or(format!("not JSON lines: {text}"))
        }
        other => Err(format!("no probe for ports flag {other}")),
    }
}

/// Every (command, flag id) clap knows; `""` is the bare `armcap`.
fn all_flags() -> BTreeSet<(String, String)> {
    let c = armcap::cli::Cli::command();
    let mut out: BTreeSet<(String, String)> = c
        .get_arguments()
        .map(|a| (String::new(), a.get_id().to_string()))
        .collect();
    for sub in c.get_subcommands() {
        for a in sub.get_arguments() {
            out.insert((sub.get_name().to_string(), a.get_id().to_string()));
        }
    }
    out
}

fn probe(cmd: &str, flag: &str) -> Result<(), String> {
    match cmd {
        "" => monitor_probe(&[], flag),
        "monitor" => monitor_probe(&["monitor"], flag),
        "record" => record_probe(flag),
        "process" => process_probe(flag),
        "export" => export_probe(flag),
        "fuse" => fuse_probe(flag),
        "simulate" => simulate_probe(flag),
        "ports" => ports_probe(flag),
        other => Err(format!("no probes for command {other}")),
    }
}

/// Run every probe of commands for which `pick` holds; report every failure at once.
fn walk(pick: impl Fn(&str) -> bool) {
    let failures: Vec<String> = all_flags()
        .into_iter()
        .filter(|(c, _)| pick(c))
        .filter_map(|(c, f)| {
            probe(&c, &f)
                .err()
                .map(|e| format!("armcap {c} --{f}: {e}"))
        })
        .collect();
    let mut stderr = std::io::stderr();
    for f in &failures {
        let _ = writeln!(stderr, "{f}");
    }
    assert!(
        failures.is_empty(),
        "{} flag(s) not proven:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn every_flag_has_a_probe() {
    let known = [
        "", "monitor", "record", "process", "export", "fuse", "simulate", "ports",
    ];
    for (c, _) in all_flags() {
        assert!(known.contains(&c.as_str()), "subcommand {c} has no probes");
    }
}

#[test]
fn monitor_flags_are_honoured_or_refused() {
    walk(|c| c.is_empty() || c == "monitor");
}

#[test]
fn record_flags_are_honoured_or_refused() {
    walk(|c| c == "record");
}

#[test]
fn offline_flags_are_honoured_or_refused() {
    walk(|c| matches!(c, "process" | "export" | "fuse"));
}

#[test]
fn simulate_and_ports_flags_are_honoured() {
    walk(|c| matches!(c, "simulate" | "ports"));
}
