//! End-to-end tests of `armcap process`: the real binary on synthetic sessions, compared with an
//! independent construction; every kind of bad input gives file:line:reason, a non-zero exit and
//! no OUT.
#![allow(clippy::needless_range_loop)]

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use glam::DQuat;

use crate::support::subject::{self, ArmPose, Rig, Rng, angle_diff_deg, positions, segments};

const HEADER: &str = "t,shoulder_plane,shoulder_elevation,shoulder_rotation,elbow_flexion,\
forearm_rotation,neck_x,neck_y,neck_z,shoulder_x,shoulder_y,shoulder_z,elbow_x,elbow_y,elbow_z,\
wrist_x,wrist_y,wrist_z";
const NAMES: [&str; 3] = ["torso", "upper_arm", "forearm"];
const RATE_HZ: f64 = 100.0;
const LENGTHS: [f64; 4] = [0.2, 0.18, 0.3, 0.25];

/// Arm pose over a 6 s session: T-pose 0–1.5 s, N-pose 2.5–3.5 s, then a reach.
fn script(t: f64) -> ArmPose {
    let lerp = |a: f64, b: f64, s: f64| a + (b - a) * s.clamp(0.0, 1.0);
    if t < 1.5 {
        ArmPose::T
    } else if t < 2.5 {
        ArmPose {
            elevation: lerp(90.0, 0.0, t - 1.5),
            ..ArmPose::T
        }
    } else if t < 3.5 {
        ArmPose::N
    } else {
        let s = (t - 3.5) / 2.5;
        ArmPose {
            plane: lerp(0.0, 80.0, s),
            elevation: lerp(0.0, 120.0, s),
            rotation: lerp(0.0, 40.0, s),
            flexion: lerp(0.0, 100.0, s),
            forearm: lerp(0.0, -60.0, s),
        }
    }
}

/// Session CSV and the truth per time step.
fn session(rig: &Rig, rng: &mut Rng) -> (String, Vec<(f64, ArmPose, [glam::DVec3; 4])>) {
    let mut csv = String::from("t,sensor,qw,qx,qy,qz\n");
    let mut truth = Vec::new();
    for k in 0..(6.0 * RATE_HZ) as usize {
        let t = k as f64 / RATE_HZ;
        let arm = script(t);
        let g = segments(DQuat::IDENTITY, arm, rig.left);
        let q = rig.sense(&g, rng, 0.0, true);
        for i in [2, 0, 1] {
            let [x, y, z, w] = q[i].to_array();
            writeln!(csv, "{t},{},{w},{x},{y},{z}", NAMES[i]).expect("write");
        }
        truth.push((t, arm, positions(&g, LENGTHS, rig.left)));
    }
    (csv, truth)
}

fn armcap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(args)
        .output()
        .expect("run armcap")
}

fn process(dir: &Path, csv: &str, extra: &[&str]) -> (Output, PathBuf) {
    let input = dir.join("in.csv");
    let output = dir.join("out.csv");
    std::fs::write(&input, csv).expect("write input");
    let mut args = vec![
        "process",
        input.to_str().expect("utf8"),
        "-o",
        output.to_str().expect("utf8"),
    ];
    args.extend_from_slice(extra);
    (armcap(&args), output)
}

fn rows(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .expect("output")
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().expect("number"))
                .collect()
        })
        .collect()
}

#[test]
fn recovers_the_scripted_session_within_tolerance() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut rng = Rng::new(11);
    for (left, heading) in [(false, "shared"), (true, "shared"), (false, "independent")] {
        let rig = Rig::random(
            &mut rng,
            left,
            heading == "independent",
            heading == "shared",
        );
        let (csv, truth) = session(&rig, &mut rng);
        let side = if left { "left" } else { "right" };
        let args = [
            "--heading",
            heading,
            "--calibrate",
            "tpose@1",
            "--calibrate",
            "npose@3",
            "--segments",
            "0.2,0.18,0.3,0.25",
            "--side",
            side,
        ];
        let (out, path) = process(dir.path(), &csv, &args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = std::fs::read_to_string(&path).expect("out");
        assert!(text.starts_with(HEADER), "{}", &text[..200]);
        let rows = rows(&path);
        assert_eq!(rows.len(), truth.len());
        for (row, (t, arm, p)) in rows.iter().zip(&truth) {
            assert!((row[0] - t).abs() < 1e-9);
            if arm.elevation > 15.0 {
                assert!(
                    angle_diff_deg(row[1], arm.plane).abs() < 0.2,
                    "t={t} {row:?}"
                );
            }
            assert!((row[2] - arm.elevation).abs() < 0.2, "t={t} {row:?}");
            assert!(
                angle_diff_deg(row[3], arm.rotation).abs() < 0.2,
                "t={t} {row:?}"
            );
            assert!((row[4] - arm.flexion).abs() < 0.2, "t={t} {row:?}");
            assert!(
                angle_diff_deg(row[5], arm.forearm).abs() < 0.2,
                "t={t} {row:?}"
            );
            for j in 0..4 {
                for c in 0..3 {
                    assert!(
                        (row[6 + 3 * j + c] - p[j][c]).abs() < 0.002,
                        "t={t} {row:?}"
                    );
                }
            }
        }
        let dir_entries = std::fs::read_dir(dir.path()).expect("dir").count();
        assert_eq!(dir_entries, 2, "temporary file left behind");
    }
}

#[test]
fn one_row_per_distinct_t_once_every_sensor_has_reported() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut csv = String::from("qw,qx,qy,qz,sensor,t,extra\n");
    let torso = torso_wxyz();
    // Torso from 0 s, upper arm from 0.005 s, forearm only from 0.5 s; all identity (T-pose).
    for k in 0..200 {
        let t = k as f64 * 0.01;
        writeln!(csv, "{torso},torso,{t},a").expect("write");
        writeln!(csv, "-1,0,0,0,upper_arm,{},b", t + 0.005).expect("write");
        if t >= 0.5 {
            writeln!(csv, "1,0,0,0,forearm,{t},c").expect("write");
        }
    }
    let (out, path) = process(dir.path(), &csv, &["--calibrate", "tpose@1"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = rows(&path);
    // From t = 0.5 on: two distinct times per 10 ms (torso/forearm at k·0.01, upper arm +5 ms).
    assert_eq!(rows.len(), 300);
    assert!((rows[0][0] - 0.5).abs() < 1e-12);
    assert!(rows.windows(2).all(|w| w[0][0] < w[1][0]));
}

#[test]
fn rows_out_of_time_order_are_sorted_first() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut blocks = [String::new(), String::new(), String::new()];
    let torso = torso_wxyz();
    for k in 0..150 {
        let t = k as f64 * 0.01;
        writeln!(blocks[0], "{t},torso,{torso}").expect("write");
        writeln!(blocks[1], "{t},upper_arm,1,0,0,0").expect("write");
        writeln!(blocks[2], "{t},forearm,1,0,0,0").expect("write");
    }
    let csv = format!(
        "t,sensor,qw,qx,qy,qz\n{}{}{}",
        blocks[2], blocks[0], blocks[1]
    );
    let (out, path) = process(dir.path(), &csv, &["--calibrate", "tpose@0.5"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(rows(&path).len(), 150);
}

/// Torso sensor quaternion `w,x,y,z` of a subject facing heading 0 in the T-pose, sensor +z
/// anterior (the default forward axis): identity would put the sternum board face-up.
fn torso_wxyz() -> String {
    let q = subject::k_of(0.0) * DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
    format!("{},{},{},{}", q.w, q.x, q.y, q.z)
}

fn still_csv() -> String {
    let mut csv = String::from("t,sensor,qw,qx,qy,qz\n");
    let torso = torso_wxyz();
    for k in 0..150 {
        let t = k as f64 * 0.01;
        writeln!(csv, "{t},torso,{torso}").expect("write");
        writeln!(csv, "{t},upper_arm,1,0,0,0").expect("write");
        writeln!(csv, "{t},forearm,1,0,0,0").expect("write");
    }
    csv
}

/// Run with `csv` and expect failure whose message contains every one of `needles`.
fn expect_failure(csv: &str, extra: &[&str], needles: &[&str]) {
    let dir = tempfile::tempdir().expect("tmp");
    let (out, path) = process(dir.path(), csv, extra);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "unexpected success");
    for needle in needles {
        assert!(stderr.contains(needle), "{needle:?} not in {stderr}");
    }
    assert!(!path.exists(), "OUT left behind: {stderr}");
    assert_eq!(
        std::fs::read_dir(dir.path()).expect("dir").count(),
        1,
        "temp file left"
    );
}

#[test]
fn bad_input_names_file_line_and_reason() {
    let cal = ["--calibrate", "tpose@0.5"];
    let good = still_csv();
    let missing = good.replacen("qz", "q_z", 1);
    expect_failure(&missing, &cal, &["in.csv:1:", "missing column 'qz'"]);
    let unknown = good.replacen("0,upper_arm", "0,elbow", 1);
    expect_failure(&unknown, &cal, &["in.csv:3:", "unknown sensor 'elbow'"]);
    let nan = good.replacen("0.01,forearm,1,0,0,0", "0.01,forearm,1,NaN,0,0", 1);
    expect_failure(&nan, &cal, &["in.csv:7:", "qx is not finite"]);
    let zero = good.replacen("0.02,upper_arm,1,0,0,0", "0.02,upper_arm,0,0,0,0", 1);
    expect_failure(&zero, &cal, &["in.csv:9:", "zero quaternion"]);
    expect_failure(
        &good,
        &["--calibrate", "tpose@9"],
        &["in.csv", "no torso samples"],
    );
    expect_failure(
        &good,
        &["--calibrate", "npose@0.5"],
        &["tpose@T is required"],
    );
}

#[test]
fn moving_subject_in_the_window_is_rejected_with_the_sensor_and_line() {
    let mut csv = String::from("t,sensor,qw,qx,qy,qz\n");
    for k in 0..150 {
        let t = k as f64 * 0.01;
        let moving = DQuat::from_rotation_x((t * 40.0).to_radians());
        for name in NAMES {
            let q = if name == "forearm" {
                moving
            } else {
                DQuat::IDENTITY
            };
            writeln!(csv, "{t},{name},{},{},{},{}", q.w, q.x, q.y, q.z).expect("write");
        }
    }
    expect_failure(
        &csv,
        &["--calibrate", "tpose@0.5"],
        &["in.csv:", "forearm moving", "tpose@0.5"],
    );
}

#[test]
fn failed_run_leaves_an_existing_out_untouched() {
    let dir = tempfile::tempdir().expect("tmp");
    let output = dir.path().join("out.csv");
    std::fs::write(&output, "previous").expect("write");
    let (out, _) = process(dir.path(), "t,sensor\n", &["--calibrate", "tpose@0.5"]);
    assert!(!out.status.success());
    assert_eq!(std::fs::read_to_string(&output).expect("read"), "previous");
}
