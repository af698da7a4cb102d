//! Damaged session files found by the fuzz targets (`fuzz/`), as an operator meets them:
//! through the real binary, `export` and a headless replay. Each once hung or ran out of memory
//! (a negative output rate in `events.jsonl` made an endless grid) or panicked (a `t` of 1e300
//! in `samples.csv` overflowed the grid index); now each ends at once with its data exported
//! and the damage named.

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use armcap::protocol::Sample;
use armcap::recording::session::{SessionMeta, SessionWriter};

use crate::support::synthetic;

/// How long one command may take on a damaged session (debug build, shared machine).
const AT_ONCE: Duration = Duration::from_secs(60);

fn armcap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(args)
        .output()
        .expect("run armcap")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8")
}

/// Export `dir` as STO, its orientations taken as sharing one heading with row 0 as the
/// reference (no calibration needed); returns stderr and the data rows written.
fn export(dir: &Path, out: &Path) -> (String, usize) {
    let started = Instant::now();
    let o = armcap(&[
        "export",
        s(dir),
        "--heading",
        "shared",
        "--from",
        "0",
        "-f",
        "sto",
        "-o",
        s(out),
    ]);
    assert!(
        started.elapsed() < AT_ONCE,
        "export took {:?}",
        started.elapsed()
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(out).expect("sto");
    let rows = text
        .lines()
        .skip_while(|l| !l.starts_with("time"))
        .skip(1)
        .count();
    (stderr(&o), rows)
}

#[test]
fn an_impossible_output_rate_in_the_events_is_ignored() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    synthetic::record_sim(&dir, 3.0, &[]);
    let out = tmp.path().join("o.sto");
    let (_, clean_rows) = export(&dir, &out);
    assert!(clean_rows > 150 && clean_rows < 300, "{clean_rows}");
    let events = dir.join("events.jsonl");
    let original = std::fs::read_to_string(&events).expect("events");
    for rate in ["-22.0", "0.0", "1e300", "1e-300"] {
        let start =
            format!("{{\"t\":0.0,\"kind\":\"start\",\"output_rate_hz\":{rate},\"fusion\":[]}}\n");
        std::fs::write(&events, format!("{start}{original}")).expect("damage");
        let (_, rows) = export(&dir, &out);
        assert_eq!(
            rows, clean_rows,
            "{rate}: the rate estimated from the samples"
        );
        let started = Instant::now();
        let o = armcap(&["monitor", "--headless", "--replay", s(&dir), "--speed", "8"]);
        assert!(o.status.success(), "{rate}: {}", stderr(&o));
        assert!(started.elapsed() < AT_ONCE, "{rate}: replay ended");
    }
}

#[test]
fn a_damaged_time_in_samples_csv_is_skipped_and_named() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    let mut w = SessionWriter::create(
        &dir,
        &SessionMeta::new("test", armcap::protocol::Protocol::Frame, 0.0),
    )
    .expect("create");
    let steps: u32 = 300;
    for k in 0..steps {
        for (id, name) in [(0, "torso"), (1, "upper_arm"), (2, "forearm")] {
            let sample = Sample {
                sensor_id: id,
                quat_wxyz: Some([1.0, 0.0, 0.0, 0.0]),
                ..Sample::default()
            };
            let t = match (k, id) {
                (100, 1) => 1e300,
                (200, 2) => 1e12,
                _ => f64::from(k) * 0.01,
            };
            w.write_sample(t, name, &sample).expect("row");
        }
    }
    w.finish(&Default::default()).expect("finish");
    let out = tmp.path().join("o.sto");
    let (err, rows) = export(&dir, &out);
    assert!(
        err.contains("samples.csv: 2 unusable rows skipped") && err.contains("a damaged time"),
        "{err}"
    );
    assert!(
        rows >= steps as usize - 2,
        "every instant but the edges: {rows}"
    );
}

/// `meta.json` of `dir` with `edit` applied to its JSON.
fn edit_meta(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let path = dir.join("meta.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("meta")).expect("json");
    edit(&mut v);
    std::fs::write(&path, serde_json::to_string_pretty(&v).expect("json")).expect("write");
}

/// A run of more than 30 digits: a number printed in full instead of in `{:e}` form.
fn has_long_number(s: &str) -> bool {
    s.split(|c: char| !c.is_ascii_digit())
        .any(|run| run.len() > 30)
}

/// Records a 3 s simulator session into `dir` with the binary itself (its meta.json then holds
/// the configuration snapshot), from `cwd` and without the user's configuration.
fn record_with_binary(dir: &Path, cwd: &Path) {
    let o = Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(["record", "--port", "sim", "--duration", "3", "-o", s(dir)])
        .env("ARMCAP_NO_USER_CONFIG", "1")
        .current_dir(cwd)
        .output()
        .expect("record");
    assert!(o.status.success(), "{}", stderr(&o));
}

/// An edit of meta.json's JSON.
type Edit = fn(&mut serde_json::Value);

/// Segment lengths that get a session with damaged lengths exported.
const LENGTHS: &str = "0.2,0.18,0.3,0.25";

/// Damages of meta.json: what it is, the edit, what the refusal names, and the flags that get
/// the export through anyway (none when nothing does).
const META_DAMAGES: [(&str, Edit, &str, &[&str]); 8] = [
    (
        "a snapshot that does not parse",
        |v| v["config_toml"] = "[body\nside = ".into(),
        "config_toml",
        &[],
    ),
    (
        "a snapshot that does not validate",
        |v| {
            let t = v["config_toml"].as_str().expect("toml").to_owned();
            let t = t.replace("segments_m = [", "segments_m = [1e300, ");
            v["config_toml"] = t.into();
        },
        "body.segments_m",
        &[],
    ),
    (
        "an absurd length",
        |v| v["segment_lengths_m"][0] = 1e300.into(),
        "1e300",
        &["--segments", LENGTHS],
    ),
    (
        "a negative length",
        |v| v["segment_lengths_m"][2] = (-0.3).into(),
        "L3 = -0.3 m",
        &["--segments", LENGTHS],
    ),
    // A typed field with a value it cannot have: refused when the session is opened,
    // with the key and its line.
    (
        "no such side",
        |v| v["side"] = "middle".into(),
        "side: unknown variant `middle`",
        &[],
    ),
    (
        "no such heading mode",
        |v| v["heading"] = "sideways".into(),
        "heading: unknown variant `sideways`",
        &[],
    ),
    (
        "no such segment",
        |v| v["sensors"]["2"] = "elbow".into(),
        "sensors.2: unknown segment 'elbow'",
        &[],
    ),
    (
        "a side the snapshot contradicts",
        |v| v["side"] = "left".into(),
        "says right",
        &["--side", "left"],
    ),
];

/// Replaces `dir` with a copy of the files of the session `from`.
fn copy_session(from: &Path, dir: &Path) {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir(dir).expect("mkdir");
    for f in std::fs::read_dir(from).expect("ls").filter_map(Result::ok) {
        std::fs::copy(f.path(), dir.join(f.file_name())).expect("copy");
    }
}

/// Exports the damaged session `dir` into `out` and checks it is refused naming meta.json and
/// `named` (no number printed in full, nothing written), then, with `way_out` given, that
/// those flags get it exported.
fn check_export_refused(dir: &Path, out: &Path, what: &str, named: &str, way_out: &[&str]) {
    let _ = std::fs::remove_file(out);
    let base = ["export", s(dir), "--from", "0", "-f", "sto", "-o", s(out)];
    let o = armcap(&[&base[..], &["--heading", "shared"]].concat());
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{what}: {err}");
    assert!(err.contains("meta.json"), "{what}: {err}");
    assert!(err.contains(named), "{what}: expected `{named}` in {err}");
    assert!(!has_long_number(&err), "{what}: {err}");
    assert!(!out.exists(), "{what}: nothing written");
    if !way_out.is_empty() {
        let o = armcap(&[&base[..], &["--heading", "shared"], way_out].concat());
        assert!(
            o.status.success(),
            "{what} with {way_out:?}: {}",
            stderr(&o)
        );
        assert!(out.exists());
    }
}

#[test]
fn a_damaged_meta_json_is_refused_with_the_field_named() {
    let tmp = tempfile::tempdir().expect("tmp");
    let clean = tmp.path().join("clean");
    // A session the binary recorded itself: its meta.json holds the configuration snapshot.
    record_with_binary(&clean, tmp.path());
    for (what, edit, named, way_out) in META_DAMAGES {
        let dir = tmp.path().join("damaged");
        copy_session(&clean, &dir);
        edit_meta(&dir, edit);
        let out = tmp.path().join("o.sto");
        check_export_refused(&dir, &out, what, named, way_out);
    }
    // A replay refuses it the same way, naming the field.
    let dir = tmp.path().join("damaged");
    edit_meta(&dir, |v| v["side"] = "middle".into());
    let o = Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(["--replay", s(&dir), "--headless", "--duration", "1"])
        .env("ARMCAP_NO_USER_CONFIG", "1")
        .current_dir(tmp.path())
        .output()
        .expect("replay");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("side"), "{}", stderr(&o));
}

#[test]
fn a_session_that_does_not_exist_is_named_as_such() {
    let tmp = tempfile::tempdir().expect("tmp");
    let missing = tmp.path().join("nonexist");
    let o = armcap(&["export", s(&missing), "-f", "sto", "-o", "-"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));
    let o = armcap(&["--replay", s(&missing), "--headless", "--duration", "1"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));
}

#[test]
fn a_session_without_raw_bytes_exports_and_replays_from_its_samples_csv() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    synthetic::record_sim(&dir, 3.0, &[]);
    let out = tmp.path().join("o.sto");
    let (_, with_raw) = export(&dir, &out);
    let reference = std::fs::read_to_string(&out).expect("sto");
    // raw.bin holding only its magic, then no raw.bin at all: the samples come from
    // samples.csv (decoded by the same decoder when it was written), and the file is the same.
    let raw = dir.join("raw.bin");
    std::fs::write(&raw, b"ARMCRAW1").expect("magic only");
    let (notes, rows) = export(&dir, &out);
    assert_eq!(rows, with_raw, "{notes}");
    assert!(notes.contains("raw.bin holds no bytes"), "{notes}");
    assert_eq!(std::fs::read_to_string(&out).expect("sto"), reference);
    std::fs::remove_file(&raw).expect("remove raw.bin");
    let (notes, rows) = export(&dir, &out);
    assert_eq!(rows, with_raw, "{notes}");
    assert!(notes.contains("no raw.bin"), "{notes}");
    assert_eq!(std::fs::read_to_string(&out).expect("sto"), reference);
    // A replay plays it too (it once said "never connected").
    let o = Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(["--replay", s(&dir), "--headless", "--speed", "64"])
        .env("ARMCAP_NO_USER_CONFIG", "1")
        .current_dir(tmp.path())
        .output()
        .expect("replay");
    assert!(o.status.success(), "{}", stderr(&o));
    let last: serde_json::Value = serde_json::from_str(
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .last()
            .expect("a report"),
    )
    .expect("json");
    assert!(
        last["sensors"]["torso"]["samples"].as_u64() > Some(200),
        "{last}"
    );
}

/// A headless replay of `dir` run to its end (fast), from `cwd`.
fn replay_headless(dir: &Path, cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(["--replay", s(dir), "--headless", "--speed", "64"])
        .current_dir(cwd)
        .env("XDG_CONFIG_HOME", cwd)
        .output()
        .expect("replay")
}

#[test]
fn an_empty_recording_is_said_to_be_one() {
    let tmp = tempfile::tempdir().expect("tmp");
    // A recording that ended before anything arrived: raw.bin holds its magic, samples.csv its
    // header, events.jsonl nothing.
    let dir = tmp.path().join("empty");
    let w = SessionWriter::create(
        &dir,
        &SessionMeta::new("test", armcap::protocol::Protocol::Frame, 0.0),
    )
    .expect("create");
    w.finish(&Default::default()).expect("finish");
    let says = "an empty recording: raw.bin holds no bytes and samples.csv no sample";
    let o = replay_headless(&dir, tmp.path());
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    // Before: `never connected: no connection was made`.
    assert!(
        err.contains(says) && err.contains("nothing to replay"),
        "{err}"
    );
    assert!(!err.contains("never connected"), "{err}");
    let out = tmp.path().join("o.sto");
    let o = armcap(&["export", s(&dir), "-f", "sto", "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains(says), "{}", stderr(&o));
    assert!(!out.exists());
}

#[test]
fn a_replay_of_a_damaged_raw_bin_says_one_summary_as_export_does() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    synthetic::record_sim(&dir, 6.0, &[]);
    let raw = dir.join("raw.bin");
    let mut bytes = std::fs::read(&raw).expect("raw.bin");
    let mut rng = synthetic::Lcg(21);
    for _ in 0..2000 {
        let at = 8 + rng.below(bytes.len() as u64 - 8) as usize;
        bytes[at] ^= 1 << rng.below(8);
    }
    std::fs::write(&raw, &bytes).expect("damage");
    let o = replay_headless(&dir, tmp.path());
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    // Before: a line per corrupt stretch and per decoder problem summary (173 lines).
    let lines: Vec<&str> = err.lines().collect();
    assert!(lines.len() <= 6, "{err}");
    let reading = lines
        .iter()
        .find(|l| l.contains("corrupt stretch(es) skipped"))
        .unwrap_or_else(|| panic!("the reading's summary: {err}"));
    let stream = lines
        .iter()
        .filter(|l| l.contains("the recorded stream held") && l.contains("CRC error(s)"))
        .count();
    assert_eq!(stream, 1, "{err}");
    assert!(!err.contains("corrupt data at byte"), "{err}");
    // Export says the same summary of the reading.
    let out = tmp.path().join("o.sto");
    let (notes, _) = export(&dir, &out);
    let sentence = reading.split("replay: ").nth(1).expect("replay: …");
    assert!(notes.contains(sentence), "{notes}\nvs {reading}");
}
