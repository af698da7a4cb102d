//! The lab tools themselves, through the validation scripts: OpenSim's OpenSense (IMUPlacer and
//! IMU inverse kinematics on `export --format sto` with the `--format osim` model, against the
//! CSV) and Blender's own BVH importer (frame rate, joint positions, facing).
//!
//! Each needs a Python with the tool's package (`ARMCAP_PYTHON`, else `python3`): the scripts
//! exit 77 without it, and the test then skips with a message. They record simulated sessions
//! with this build's `armcap` binary in real time, so each takes tens of seconds.

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// Exit code of a script whose Python package is missing.
const SKIP: i32 = 77;
/// Generous deadline for a whole script (it records in real time on a shared machine).
const DEADLINE: Duration = Duration::from_secs(900);

/// Run `scripts/NAME` with `args`; `None` when it says its package is missing.
fn run_script(name: &str, args: &[&str]) -> Option<Vec<serde_json::Value>> {
    let py = std::env::var_os("ARMCAP_PYTHON").unwrap_or_else(|| "python3".into());
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scripts")
        .join(name);
    let child = Command::new(&py)
        .arg(&script)
        .args(args)
        .env("ARMCAP_BIN", env!("CARGO_BIN_EXE_armcap"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let Ok(child) = child else {
        eprintln!("skipping {name}: cannot start {py:?}");
        return None;
    };
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    let out = rx
        .recv_timeout(DEADLINE)
        .unwrap_or_else(|_| panic!("{name} did not finish within {DEADLINE:?}"))
        .expect("script output");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(SKIP) {
        eprintln!("skipping {name}: {}", stderr.trim());
        return None;
    }
    let results: Vec<serde_json::Value> = stdout
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).expect("JSON result line"))
        .collect();
    assert!(out.status.success(), "{name} failed:\n{stdout}\n{stderr}");
    Some(results)
}

#[test]
fn opensense_reads_the_sto_and_model_as_armcap_does() {
    let Some(results) = run_script("validate_opensense.py", &["--duration", "20"]) else {
        return;
    };
    assert_eq!(
        results.len(),
        3,
        "independent and shared headings, right and left arm"
    );
    for r in &results {
        let cmp = &r["opensense_vs_csv"];
        for angle in ["shoulder_elevation", "elbow_flexion"] {
            let rms = cmp[angle]["rms_deg"].as_f64().expect("rms");
            eprintln!("{} {} {angle}: {rms:.2}° RMS", r["mode"], r["side"]);
            assert!(
                rms <= 2.0,
                "{} {}: {angle} {rms}° RMS",
                r["mode"],
                r["side"]
            );
        }
    }
}

#[test]
fn blender_imports_the_bvh_at_the_session_rate_facing_minus_y() {
    let Some(results) = run_script("validate_blender.py", &[]) else {
        return;
    };
    assert_eq!(results.len(), 2, "session rate and 120 Hz");
    for r in &results {
        assert_eq!(r["fps_exact"], true, "{r}");
        assert_eq!(r["faces_minus_y"], true, "{r}");
        assert!(r["joint_max_m"].as_f64().expect("distance") < 1e-4, "{r}");
    }
}
