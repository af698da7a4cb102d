//! One rule for unusable rows, through the real binary, and `process`/`fuse` reading what
//! armcap itself writes:
//!
//! - armcap's own files (`samples.csv`, a session directory): a row whose sample is unusable
//!   (NaN, impossible raw values, no usable quaternion, an unmapped sensor) is skipped and
//!   counted, and the count is reported — by `process`, `fuse` and `export` alike;
//! - a user's CSV: the same row is an error at `file:line`, unless `--skip-invalid`;
//! - `process` of a CSV takes the configuration files (`./config.toml`, `--config`) under its
//!   flags; of a session directory it refuses `--config`;
//! - `fuse` reads armcap's `samples.csv` and session directories, and `--mode 6d` needs no
//!   magnetometer columns.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use armcap::protocol::Sample;
use armcap::recording::session::{SessionMeta, SessionWriter};
use glam::DQuat;

use crate::support::synthetic;

fn armcap_in(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(args)
        .current_dir(cwd)
        .env("XDG_CONFIG_HOME", cwd)
        .output()
        .expect("run armcap")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8")
}

/// Torso in the T-pose, facing heading 0, sensor +z anterior (body axes to world axes, then
/// the board turned so its +z points forward).
fn torso_q() -> DQuat {
    let body_to_world = DQuat::from_mat3(&glam::DMat3::from_cols(
        glam::DVec3::Y,
        glam::DVec3::Z,
        glam::DVec3::X,
    ));
    body_to_world * DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2)
}

/// A still subject in the T-pose, 100 Hz for 1.5 s: (segment, quaternion) per sensor id.
fn still_sample(id: u8) -> Sample {
    let q = if id == 0 { torso_q() } else { DQuat::IDENTITY };
    Sample {
        sensor_id: id,
        quat_wxyz: Some([q.w, q.x, q.y, q.z]),
        gyro_radps: Some([0.001, -0.002, 0.0]),
        accel_mps2: Some([0.0, 0.0, 9.81]),
        mag_ut: Some([20.0, 0.0, -40.0]),
        ..Sample::default()
    }
}

const NAMES: [&str; 3] = ["torso", "upper_arm", "forearm"];
/// Rows of the still recording.
const STEPS: usize = 150;

/// A session written by armcap's writer (no raw bytes: `samples.csv` is what it holds), with
/// `bad` rows (line-free: appended among the good ones at steps 20, 40, …).
fn own_session(dir: &Path, bad: &[(&str, Sample)]) {
    let mut w = SessionWriter::create(
        dir,
        &SessionMeta::new("test", armcap::protocol::Protocol::Frame, 0.0),
    )
    .expect("w");
    for k in 0..STEPS {
        let t = k as f64 * 0.01;
        for id in 0..3u8 {
            w.write_sample(t, NAMES[usize::from(id)], &still_sample(id))
                .expect("row");
        }
        if k % 20 == 19
            && let Some((name, sample)) = bad.get(k / 20)
        {
            w.write_sample(t + 0.001, name, sample).expect("bad row");
        }
    }
    w.finish(&Default::default()).expect("finish");
}

/// Unusable samples as a faulty device would send them.
fn bad_samples() -> Vec<(&'static str, Sample)> {
    let nan_q = Sample {
        quat_wxyz: Some([f64::NAN, 0.0, 0.0, 0.0]),
        ..still_sample(1)
    };
    let wild_gyro = Sample {
        gyro_radps: Some([1e300, 0.0, 0.0]),
        ..still_sample(2)
    };
    let zero_q = Sample {
        quat_wxyz: Some([0.0; 4]),
        ..still_sample(0)
    };
    let unmapped = Sample {
        sensor_id: 7,
        ..still_sample(1)
    };
    vec![
        ("upper_arm", nan_q),
        ("forearm", wild_gyro),
        ("torso", zero_q),
        ("7", unmapped),
    ]
}

/// The same still data as a user's CSV `t,sensor,qw,qx,qy,qz`, with `bad` lines spliced in.
fn user_csv(bad: &[&str]) -> String {
    let mut csv = String::from("t,sensor,qw,qx,qy,qz\n");
    for k in 0..STEPS {
        let t = k as f64 * 0.01;
        for id in 0..3u8 {
            let [w, x, y, z] = still_sample(id).quat_wxyz.expect("q");
            let _ = writeln!(csv, "{t},{},{w},{x},{y},{z}", NAMES[usize::from(id)]);
        }
        if k % 20 == 19
            && let Some(b) = bad.get(k / 20)
        {
            let _ = writeln!(csv, "{b}");
        }
    }
    csv
}

#[test]
fn process_skips_and_counts_unusable_rows_of_armcaps_samples_csv() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    own_session(&dir, &bad_samples());
    // A torn last line, as a crash leaves it.
    let csv = dir.join("samples.csv");
    let mut text = std::fs::read_to_string(&csv).expect("csv");
    text.push_str("1.6,torso,0.5,0.5");
    std::fs::write(&csv, &text).expect("torn");
    let out = tmp.path().join("out.csv");
    let o = armcap_in(
        tmp.path(),
        &[
            "process",
            s(&csv),
            "-o",
            s(&out),
            "--calibrate",
            "tpose@0.5",
        ],
    );
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    // Line 1 is the header; step 19's three rows end at line 61, the first bad row follows.
    assert!(
        err.contains("4 unusable row(s) skipped (first at line 62: quaternion"),
        "{err}"
    );
    let rows = std::fs::read_to_string(&out).expect("out").lines().count() - 1;
    assert_eq!(rows, STEPS, "one row per instant, the bad rows left out");
}

#[test]
fn the_same_rows_in_a_users_csv_fail_at_their_line_unless_skip_invalid() {
    let tmp = tempfile::tempdir().expect("tmp");
    let bad = [
        "0.191,upper_arm,NaN,0,0,0",
        "0.391,torso,0,0,0,0",
        "0.591,forearm,2,0,0,0",
    ];
    let input = tmp.path().join("in.csv");
    std::fs::write(&input, user_csv(&bad)).expect("csv");
    let out = tmp.path().join("out.csv");
    let cal = ["--calibrate", "tpose@0.5"];
    let mut args = vec!["process", s(&input), "-o", s(&out)];
    args.extend(cal);
    let o = armcap_in(tmp.path(), &args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("in.csv:62: qw is not finite"), "{err}");
    assert!(!out.exists());
    args.push("--skip-invalid");
    let o = armcap_in(tmp.path(), &args);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("3 unusable row(s) skipped (first at line 62"),
        "{err}"
    );
}

#[test]
fn fuse_reads_samples_csv_and_a_session_and_counts_what_it_skips() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    own_session(&dir, &bad_samples());
    let out = tmp.path().join("fused.csv");
    // samples.csv: the 1e300 gyro is skipped (its row holds the previous orientation).
    let csv = dir.join("samples.csv");
    let o = armcap_in(tmp.path(), &["fuse", s(&csv), "-o", s(&out)]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    // The NaN quaternion and the 1e300 gyro make their rows unusable, as the session reader
    // has it; the zero quaternion and the unmapped sensor have good raw channels.
    assert!(
        err.contains("skipped 2 unusable rows (first: line 62: quaternion"),
        "{err}"
    );
    let text = std::fs::read_to_string(&out).expect("out");
    assert!(text.starts_with("sensor,t,qw,qx,qy,qz\n"), "{text:.80}");
    assert_eq!(
        text.lines().count() - 1,
        STEPS * 3 + 2,
        "one row per usable row"
    );
    assert!(text.lines().skip(1).all(|l| !l.contains("NaN")));
    // The session directory: the same samples (decoded as export decodes them).
    let from_dir = tmp.path().join("fused_dir.csv");
    let o = armcap_in(tmp.path(), &["fuse", s(&dir), "-o", s(&from_dir)]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("samples.csv: 2 unusable rows skipped"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(&from_dir).expect("out"),
        text,
        "the same rows and orientations"
    );
}

#[test]
fn fuse_six_axis_needs_no_magnetometer_columns() {
    let tmp = tempfile::tempdir().expect("tmp");
    let mut csv = String::from("sensor,t,gx,gy,gz,ax,ay,az\n");
    for k in 0..500 {
        let _ = writeln!(csv, "a,{},0.01,0,0,0,0,9.81", f64::from(k) * 0.01);
    }
    let input = tmp.path().join("six.csv");
    std::fs::write(&input, &csv).expect("csv");
    let out = tmp.path().join("q.csv");
    let o = armcap_in(
        tmp.path(),
        &["fuse", s(&input), "-o", s(&out), "--mode", "6d"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(&out).expect("out").lines().count(),
        501
    );
    // 9d without magnetometer data says what to do instead.
    let o = armcap_in(tmp.path(), &["fuse", s(&input), "-o", s(&out)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("--mode 6d"), "{err}");
}

#[test]
fn export_reports_unusable_samples_and_corrupt_raw_bytes() {
    let tmp = tempfile::tempdir().expect("tmp");
    // samples.csv only (no raw bytes): the reader skips and the export says so.
    let dir = tmp.path().join("s");
    own_session(&dir, &bad_samples());
    let out = tmp.path().join("o.sto");
    // One heading, row 0 as the reference: no calibration needed.
    let shared = ["--heading", "shared", "--from", "0", "-f", "sto"];
    let mut args = vec!["export", s(&dir), "-o", s(&out)];
    args.extend(shared);
    let o = armcap_in(tmp.path(), &args);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    // Every bad row is accounted for: two by the reader, one by the engine (a zero
    // quaternion), one sensor the session does not map.
    for want in [
        "samples.csv: 2 unusable rows skipped (first at line 62",
        "1 sample(s) not usable as orientations",
        "1 sample(s) from sensors the session does not map (ids 7) ignored",
    ] {
        assert!(err.contains(want), "{want}: {err}");
    }
    // process DIR is the same run, and says the same.
    let o = armcap_in(
        tmp.path(),
        &[
            "process",
            s(&dir),
            "-o",
            s(&out),
            "--calibrate",
            "tpose@0.5",
        ],
    );
    assert!(
        stderr(&o).contains("2 unusable rows skipped"),
        "{}",
        stderr(&o)
    );
    // raw.bin with a damaged chunk and invalid quaternions on the wire.
    let rec = tmp.path().join("r");
    record_with_zero_quats(&rec, 5);
    let raw = rec.join("raw.bin");
    let mut bytes = std::fs::read(&raw).expect("raw");
    let at = bytes.len() / 2;
    bytes[at..at + 12].fill(0xff);
    std::fs::write(&raw, bytes).expect("damage");
    let mut args = vec!["export", s(&rec), "-o", s(&out)];
    args.extend(shared);
    let o = armcap_in(tmp.path(), &args);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("raw.bin: 1 corrupt stretch(es) skipped"),
        "{err}"
    );
    assert!(
        err.contains("5 sample(s) not usable as orientations"),
        "{err}"
    );
}

/// Record the synthetic stream through armcap's decoding writer, `zero` of its forearm
/// samples with a zero quaternion.
fn record_with_zero_quats(dir: &Path, zero: u32) {
    use armcap::acquisition::ChunkDecoder;
    use armcap::protocol::frame::encode_sample;
    use armcap::recording::writer::{DEFAULT_QUEUE_RECORDS, Recorder};
    let rec = Recorder::start_decoding(
        dir,
        SessionMeta::new("test", armcap::protocol::Protocol::Frame, 0.0),
        DEFAULT_QUEUE_RECORDS,
        ChunkDecoder::frame(),
    )
    .expect("start");
    let tx = rec.sender();
    let mut link = 0u16;
    for k in 0..400u32 {
        let mut bytes = Vec::new();
        for id in 0..3u8 {
            let mut f = synthetic::frame(id, k);
            if id == 2 && k % 50 == 7 && k / 50 < zero {
                f.quat = Some([0; 4]);
            }
            encode_sample(link, &f, &mut bytes);
            link = link.wrapping_add(1);
        }
        assert!(tx.raw(f64::from(k) / 100.0, &bytes));
    }
    assert_eq!(rec.stop().dropped, 0);
}

#[test]
fn process_of_a_csv_takes_the_configuration_files_under_its_flags() {
    let tmp = tempfile::tempdir().expect("tmp");
    let input = tmp.path().join("in.csv");
    // Sensor ids instead of names: the config's [[sensor]] map names them.
    let csv = user_csv(&[])
        .replace(",torso,", ",10,")
        .replace(",upper_arm,", ",11,")
        .replace(",forearm,", ",12,");
    std::fs::write(&input, csv).expect("csv");
    let run = |cwd: &Path, extra: &[&str]| -> (Output, String) {
        let out = cwd.join(format!("out{}.csv", extra.len()));
        let mut args = vec![
            "process",
            s(&input),
            "-o",
            s(&out),
            "--calibrate",
            "tpose@0.5",
        ];
        args.extend_from_slice(extra);
        let o = armcap_in(cwd, &args);
        let text = std::fs::read_to_string(&out).unwrap_or_default();
        (o, text)
    };
    let sensors = "[[sensor]]\nid = 10\nsegment = \"torso\"\n[[sensor]]\nid = 11\n\
                   segment = \"upper_arm\"\n[[sensor]]\nid = 12\nsegment = \"forearm\"\n";
    let cwd = tmp.path().join("work");
    std::fs::create_dir(&cwd).expect("mkdir");
    std::fs::write(
        cwd.join("config.toml"),
        format!("{sensors}[body]\nside = \"left\"\n"),
    )
    .expect("config");
    let (o, from_file) = run(&cwd, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("configuration from config.toml"),
        "{}",
        stderr(&o)
    );
    let (o, left) = run(&cwd, &["--side", "left"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (o, right) = run(&cwd, &["--side", "right", "--heading", "shared"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(from_file, left, "./config.toml's side is used");
    assert_ne!(left, right, "the flag beats the file");
    // --config FILE instead of ./config.toml.
    let other = tmp.path().join("other.toml");
    std::fs::write(&other, sensors).expect("other");
    let (o, with_other) = run(&cwd, &["--config", s(&other)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        with_other, right,
        "right arm and shared heading: this command's defaults"
    );
    // A bad config file is refused as everywhere, at its line.
    std::fs::write(&other, "[body]\nside = \"middle\"\n").expect("bad");
    let (o, _) = run(&cwd, &["--config", s(&other)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("other.toml:2: body.side"),
        "{}",
        stderr(&o)
    );
    // A session directory carries its own configuration.
    let dir = tmp.path().join("s");
    own_session(&dir, &[]);
    let out = tmp.path().join("x.csv");
    let o = armcap_in(
        tmp.path(),
        &["process", s(&dir), "-o", s(&out), "--config", s(&other)],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("carries the configuration"),
        "{}",
        stderr(&o)
    );
    assert!(!PathBuf::from(&out).exists());
}

/// A run of more than 30 digits: a number printed in full instead of in `{:e}` form.
fn has_long_number(s: &str) -> bool {
    s.split(|c: char| !c.is_ascii_digit())
        .any(|run| run.len() > 30)
}

#[test]
fn an_absurd_time_in_a_users_csv_fails_at_its_line_unless_skip_invalid() {
    let tmp = tempfile::tempdir().expect("tmp");
    // Both signs: the negative one once vanished without a count.
    let bad = ["1e300,upper_arm,1,0,0,0", "-1e300,forearm,1,0,0,0"];
    let input = tmp.path().join("in.csv");
    std::fs::write(&input, user_csv(&bad)).expect("csv");
    let out = tmp.path().join("out.csv");
    let mut args = vec![
        "process",
        s(&input),
        "-o",
        s(&out),
        "--calibrate",
        "tpose@0.5",
    ];
    let o = armcap_in(tmp.path(), &args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("in.csv:62: t = 1e300 s is beyond"), "{err}");
    assert!(!has_long_number(&err), "{err}");
    assert!(!out.exists());
    args.push("--skip-invalid");
    let o = armcap_in(tmp.path(), &args);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("2 unusable row(s) skipped (first at line 62"),
        "{err}"
    );
    assert!(!has_long_number(&err), "{err}");
    let text = std::fs::read_to_string(&out).expect("out");
    let times: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().expect("t").parse().expect("number"))
        .collect();
    assert_eq!(times.len(), STEPS, "one row per real instant");
    assert!(times.iter().all(|t| (0.0..2.0).contains(t)), "{times:?}");
    // fuse: the same rule for a raw CSV.
    let mut raw = String::from("t,gx,gy,gz,ax,ay,az\n");
    for k in 0..50 {
        let _ = writeln!(raw, "{},0,0,0,0,0,9.81", f64::from(k) * 0.01);
    }
    raw.push_str("-1e300,0,0,0,0,0,9.81\n");
    let input = tmp.path().join("raw.csv");
    std::fs::write(&input, raw).expect("raw");
    let mut args = vec!["fuse", s(&input), "--mode", "6d", "-o", s(&out)];
    let o = armcap_in(tmp.path(), &args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("line 52") && err.contains("-1e300"), "{err}");
    assert!(!has_long_number(&err), "{err}");
    args.push("--skip-invalid");
    let o = armcap_in(tmp.path(), &args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("skipped 1"), "{}", stderr(&o));
}
