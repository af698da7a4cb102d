//! `armcap process` on a session directory: same offline path as `export csv`, calibration from
//! flags (or the session's recorded events); a session without either fails clearly.

use std::process::Command;

fn armcap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_armcap"))
}

#[test]
fn a_recorded_simulator_session_processes_with_flags_and_fails_clearly_without() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("session");
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/config.toml");
    let rec = armcap()
        .args([
            "record",
            "--config",
            cfg,
            "--port",
            "sim",
            "--duration",
            "6",
            "-o",
        ])
        .arg(&dir)
        .output()
        .expect("record");
    assert!(
        rec.status.success(),
        "{}",
        String::from_utf8_lossy(&rec.stderr)
    );

    let out = tmp.path().join("angles.csv");
    let bare = armcap()
        .arg("process")
        .arg(&dir)
        .arg("-o")
        .arg(&out)
        .output()
        .expect("process");
    assert!(!bare.status.success());
    assert!(String::from_utf8_lossy(&bare.stderr).contains("no calibration recorded"));
    assert!(!out.exists(), "no partial output left");

    let run = armcap()
        .arg("process")
        .arg(&dir)
        .arg("-o")
        .arg(&out)
        .args(["--calibrate", "tpose@1.0", "--calibrate", "npose@4.0"])
        .output()
        .expect("process");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = std::fs::read_to_string(&out).expect("output");
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    assert!(
        header.starts_with("t,shoulder_plane,shoulder_elevation,shoulder_rotation,elbow_flexion")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    // One row per output frame: 100 Hz over the 6 s recorded.
    assert!(rows.len() > 550, "{} rows", rows.len());
    // `record` starts the session clock with the simulator (t = 0 within a fraction of a
    // second): the T-pose (0–2 s) reads elevation 90, the N-pose (3–5 s) 0.
    let at = |t: f64| rows.iter().find(|r| r[0] >= t).expect("row");
    assert!(
        (at(1.0)[2] - 90.0).abs() < 2.0,
        "T-pose elevation {}",
        at(1.0)[2]
    );
    assert!(at(4.0)[2].abs() < 2.0, "N-pose elevation {}", at(4.0)[2]);
}

/// A still subject 0–1 s (torso +z forward, arms in the T-pose), with one forearm sample that
/// moved at exactly `t = 0.55` s, written as a session without raw bytes.
fn session_with_a_moved_sample_at(dir: &std::path::Path) {
    use armcap::protocol::Sample;
    use armcap::recording::session::{SessionMeta, SessionWriter};
    use glam::{DMat3, DQuat, DVec3};
    let meta = SessionMeta::new("test", armcap::protocol::Protocol::Frame, 0.0);
    let mut w = SessionWriter::create(dir, &meta).expect("session");
    let torso = DQuat::from_mat3(&DMat3::from_cols(DVec3::Y, DVec3::Z, DVec3::X))
        * DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
    let moved = DQuat::from_rotation_x(40f64.to_radians());
    for k in 0..=100 {
        let t = f64::from(k) * 0.01;
        for (id, name) in [(0u8, "torso"), (1, "upper_arm"), (2, "forearm")] {
            let mut q = if id == 0 { torso } else { DQuat::IDENTITY };
            if id == 2 && k == 55 {
                q = moved;
            }
            let s = Sample {
                sensor_id: id,
                quat_wxyz: Some([q.w, q.x, q.y, q.z]),
                ..Sample::default()
            };
            w.write_sample(t, name, &s).expect("row");
        }
    }
    w.finish(&Default::default()).expect("finish");
}

#[test]
fn a_csv_and_its_session_take_the_same_window_edges() {
    // tpose@0.3 is the window 0.05..0.55 s: the sample at 0.55 s is in it (0.55 - 0.3 is
    // 0.25000000000000006 in f64; the one window rule takes its edges), so the subject was not
    // still. tpose@0.29 ends at 0.54 s: still. `process DIR` and `process DIR/samples.csv` must
    // agree on both, through the same engine run and re-solve.
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    session_with_a_moved_sample_at(&dir);
    let csv = dir.join("samples.csv");
    let run = |input: &std::path::Path, at: &str| {
        let out = tmp.path().join("o.csv");
        let _ = std::fs::remove_file(&out);
        let o = armcap()
            .arg("process")
            .arg(input)
            .arg("-o")
            .arg(&out)
            .args(["--calibrate", &format!("tpose@{at}"), "--heading", "shared"])
            .env("ARMCAP_NO_USER_CONFIG", "1")
            .current_dir(tmp.path())
            .output()
            .expect("process");
        let text = std::fs::read_to_string(&out).unwrap_or_default();
        (o, text)
    };
    for input in [&dir, &csv] {
        let (o, _) = run(input, "0.3");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{input:?}: {err}");
        assert!(err.contains("forearm moving"), "{input:?}: {err}");
    }
    let (a, from_dir) = run(&dir, "0.29");
    let (b, from_csv) = run(&csv, "0.29");
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    assert!(b.status.success(), "{}", String::from_utf8_lossy(&b.stderr));
    assert!(from_dir.lines().count() > 50);
    // The session is written on its own grid (its output rate), the CSV at its sample times;
    // both start at the same first calibrated instant with the same angles.
    let first = |t: &str| t.lines().nth(1).map(str::to_string).expect("a row");
    assert_eq!(first(&from_dir), first(&from_csv));
}

/// `process SESSION/samples.csv` takes the heading mode, side, lengths and map from the
/// session's meta.json (it once defaulted to shared headings: up to 81° of elevation and 180°
/// of forearm rotation off), and a board-fused CSV outside a session defaults to independent
/// headings: both give what `process DIR` gives.
#[test]
fn a_sessions_samples_csv_is_processed_with_the_sessions_configuration() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    crate::support::synthetic::record_sim(&dir, 6.0, &[]);
    let loose = tmp.path().join("loose.csv");
    std::fs::copy(dir.join("samples.csv"), &loose).expect("copy");
    let run = |input: &std::path::Path, extra: &[&str]| {
        let out = tmp.path().join("o.csv");
        let _ = std::fs::remove_file(&out);
        let o = armcap()
            .arg("process")
            .arg(input)
            .arg("-o")
            .arg(&out)
            .args(["--calibrate", "tpose@1", "--calibrate", "npose@4"])
            .args(extra)
            .env("ARMCAP_NO_USER_CONFIG", "1")
            .current_dir(tmp.path())
            .output()
            .expect("process");
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(o.status.success(), "{input:?} {extra:?}: {err}");
        (std::fs::read_to_string(&out).expect("output"), err)
    };
    let (in_session, err) = run(&dir.join("samples.csv"), &[]);
    assert!(
        err.contains("configuration from the session's meta.json"),
        "{err}"
    );
    let (independent, _) = run(&dir.join("samples.csv"), &["--heading", "independent"]);
    let (shared, _) = run(&dir.join("samples.csv"), &["--heading", "shared"]);
    let (outside, _) = run(&loose, &[]);
    assert_eq!(in_session, independent, "the session's heading mode");
    assert_ne!(
        in_session, shared,
        "shared headings would change the angles"
    );
    // Outside a session, board quaternions (no raw channels) default to independent too.
    let rows = |t: &str| {
        t.lines()
            .skip(1)
            .take(50)
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    assert_eq!(rows(&outside), rows(&in_session));
}
