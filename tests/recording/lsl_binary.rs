//! `armcap monitor --headless --lsl` on the simulated subject, read by the reference liblsl
//! (pylsl) in another process: the stream resolves by name, its channels are labelled, the
//! samples arrive at the nominal rate with monotonic timestamps (≥ 95 % of what was played),
//! NaN before the calibration and finite after. Skips with a message without a Python that has
//! pylsl (`ARMCAP_PYTHON`, else `python3`).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use crate::support::lsl;

/// Samples the inlet asks for (15 s at 100 Hz).
const COUNT: usize = 1500;
/// Deadline for the inlet's whole run.
const DEADLINE: Duration = Duration::from_secs(120);

/// The Python to run the inlet with (`ARMCAP_PYTHON`, else `python3`), if it has pylsl.
fn python() -> Option<PathBuf> {
    let exe = std::env::var_os("ARMCAP_PYTHON").map_or_else(|| "python3".into(), PathBuf::from);
    let ok = Command::new(&exe)
        .args(["-c", "import pylsl"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    ok.then_some(exe)
}

/// Writes into `dir` the repository configuration with the stream renamed to `name` and
/// scoped to this machine, and an `lsl_api.cfg` that resolves on this machine only; returns
/// the configuration's path.
fn write_machine_config(dir: &Path, name: &str) -> PathBuf {
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config.toml"))
        .expect("config");
    let cfg = base
        .replace("name = \"armcap\"", &format!("name = \"{name}\""))
        .replace("scope = \"site\"", "scope = \"machine\"");
    let cfg_path = dir.join("config.toml");
    std::fs::write(&cfg_path, cfg).expect("write config");
    std::fs::write(
        dir.join("lsl_api.cfg"),
        "[multicast]\nResolveScope = machine\n",
    )
    .expect("lsl cfg");
    cfg_path
}

/// Starts the headless monitor on the simulator with `--lsl` and a guided calibration, for at
/// most 90 s, with the configuration at `cfg_path`.
fn spawn_monitor(cfg_path: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args([
            "monitor",
            "--headless",
            "--port",
            "sim",
            "--lsl",
            "--calibrate",
            "guided",
        ])
        .arg("--config")
        .arg(cfg_path)
        .args(["--duration", "90"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start armcap")
}

/// Runs the pylsl inlet script on the stream `name` (LSL configured from `dir`) and waits for
/// it within the deadline; returns its output.
fn run_inlet(py: &Path, name: &str, dir: &Path) -> Output {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/lsl_inlet_check.py");
    let inlet = Command::new(py)
        .arg(script)
        .args([
            name,
            &COUNT.to_string(),
            "--idle",
            "20",
            "--resolve-timeout",
            "60",
        ])
        .env("LSLAPICFG", dir.join("lsl_api.cfg"))
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start the inlet");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let out = inlet.wait_with_output().expect("inlet output");
        let _ = tx.send(out);
    });
    rx.recv_timeout(DEADLINE)
        .expect("the inlet finished in time")
}

/// The JSON result line of the inlet's output.
fn inlet_result(out: &Output) -> serde_json::Value {
    let result = BufReader::new(&out.stdout[..])
        .lines()
        .map_while(Result::ok)
        .find(|l| l.starts_with('{'))
        .expect("the inlet's result line");
    serde_json::from_str(&result).expect("JSON")
}

/// The timestamps of the inlet's result `v`.
fn timestamps(v: &serde_json::Value) -> Vec<f64> {
    v["timestamps"]
        .as_array()
        .expect("timestamps")
        .iter()
        .filter_map(serde_json::Value::as_f64)
        .collect()
}

#[test]
fn the_monitor_serves_every_frame_to_a_reference_lsl_inlet() {
    let Some(py) = python() else {
        eprintln!("skipping: no Python with pylsl (set ARMCAP_PYTHON to one that has it)");
        return;
    };
    let _turn = lsl::resolving();
    let tmp = tempfile::tempdir().expect("tmp");
    let name = format!("armcap-binary-{}", std::process::id());
    let cfg_path = write_machine_config(tmp.path(), &name);
    let mut monitor = spawn_monitor(&cfg_path);
    let out = run_inlet(&py, &name, tmp.path());
    let _ = monitor.kill();
    let _ = monitor.wait();
    let v = inlet_result(&out);
    assert!(v["error"].is_null(), "{v}");
    assert_eq!(v["type"], "MoCap");
    assert_eq!(v["nominal_srate"], 100.0);
    assert_eq!(v["channel_count"], 31);
    let labels: Vec<&str> = v["channels"]
        .as_array()
        .expect("channels")
        .iter()
        .filter_map(|c| c["label"].as_str())
        .collect();
    assert_eq!(&labels[..5], &armcap::kinematics::JointAngles::NAMES);
    let ts = timestamps(&v);
    assert!(ts.len() == COUNT, "{} samples of {COUNT}", ts.len());
    assert!(ts.windows(2).all(|w| w[1] > w[0]), "timestamps increase");
    // Every frame was served: the span holds at most 5 % more frames than arrived.
    let span_frames = (ts[ts.len() - 1] - ts[0]) * 100.0 + 1.0;
    assert!(
        ts.len() as f64 >= 0.95 * span_frames,
        "{} samples over {span_frames:.0} frame periods",
        ts.len()
    );
    assert!(
        v["first"][0].is_null(),
        "angles are NaN before the calibration: {}",
        v["first"]
    );
    assert!(
        v["last"][1].as_f64().is_some(),
        "angles after the calibration: {}",
        v["last"]
    );
}
