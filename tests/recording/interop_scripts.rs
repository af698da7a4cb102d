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

/// The synthetic two-armed session (`support::both_arms`, T-pose at 1 s, N-pose at 4 s) in
/// `dir`, and armcap's own segment orientations of its calibrated grid frames as the Blender
/// script reads them (`[t, [torso, right upper arm, right forearm, left upper arm, left
/// forearm]]`, scalar-first).
fn both_arms_session(dir: &Path) -> std::path::PathBuf {
    use armcap::calibration::Pose;
    use armcap::engine::export::{ExportOptions, run};
    use armcap::kinematics::quat_to_wxyz;
    let session_dir = dir.join("both");
    crate::support::both_arms::record(&session_dir, 16.0);
    let session = armcap::recording::session::Session::open(&session_dir).expect("open");
    let opts = ExportOptions {
        calibrate: vec![(Pose::TPose, 1.0), (Pose::NPose, 4.0)],
        ..ExportOptions::default()
    };
    let (_, offline) = run(&session, &opts).expect("run");
    let frames: Vec<serde_json::Value> = offline
        .frames
        .iter()
        .filter(|f| f.calibrated())
        .map(|f| {
            let mut q = vec![quat_to_wxyz(
                f.arms[0].output.expect("calibrated").segments.torso,
            )];
            for a in &f.arms {
                let g = a.output.expect("calibrated").segments;
                q.extend([quat_to_wxyz(g.upper_arm), quat_to_wxyz(g.forearm)]);
            }
            serde_json::json!([f.t_s, q])
        })
        .collect();
    let segments = dir.join("segments.json");
    std::fs::write(&segments, serde_json::Value::from(frames).to_string()).expect("segments");
    session_dir
}

#[test]
fn blender_imports_both_arms_under_one_root_with_armcaps_rotations() {
    let tmp = tempfile::tempdir().expect("tmp");
    let session = both_arms_session(tmp.path());
    let segments = tmp.path().join("segments.json");
    let args = [
        "--session",
        session.to_str().expect("path"),
        "--arms",
        "both",
        "--segments",
        segments.to_str().expect("path"),
    ];
    let Some(results) = run_script("validate_blender.py", &args) else {
        return;
    };
    assert_eq!(results.len(), 2, "session rate and 120 Hz");
    for r in &results {
        let bones: Vec<&str> = r["bones"]
            .as_array()
            .expect("bones")
            .iter()
            .map(|b| b.as_str().expect("name"))
            .collect();
        for joint in [
            "torso",
            "neck",
            "shoulder_r",
            "elbow_r",
            "shoulder_l",
            "elbow_l",
        ] {
            assert!(bones.contains(&joint), "{joint} missing: {r}");
        }
        assert_eq!(r["fps_exact"], true, "{r}");
        assert_eq!(r["faces_minus_y"], true, "{r}");
        assert!(r["joint_max_m"].as_f64().expect("distance") < 1e-4, "{r}");
    }
    let rot = results[0]["rotation_max_deg"]
        .as_f64()
        .expect("rotations compared");
    eprintln!(
        "Blender both arms: joints {} m, rotations {rot}°",
        results[0]["joint_max_m"]
    );
    assert!(rot < 0.02, "bone rotations off armcap's by {rot}°");
}

#[test]
fn opensense_tracks_both_arms_from_the_five_imu_file() {
    let tmp = tempfile::tempdir().expect("tmp");
    let session = both_arms_session(tmp.path());
    let args = [
        "--session",
        session.to_str().expect("path"),
        "--arms",
        "both",
        "--limit-deg",
        "3",
    ];
    let Some(results) = run_script("validate_opensense.py", &args) else {
        return;
    };
    assert_eq!(results.len(), 2, "right and left arm");
    for r in &results {
        eprintln!("{r}");
        let cmp = &r["opensense_vs_csv"];
        for angle in ["shoulder_elevation", "elbow_flexion"] {
            let rms = cmp[angle]["rms_deg"].as_f64().expect("rms");
            eprintln!("both arms, {}: {angle} {rms:.2}° RMS", r["side"]);
            assert!(rms <= 3.0, "{}: {angle} {rms}° RMS", r["side"]);
        }
        let wrist = r["mot_on_model"]["wrist_max_m"].as_f64().expect("wrist");
        assert!(wrist <= 0.01, "{}: MOT wrist {wrist} m", r["side"]);
    }
}
