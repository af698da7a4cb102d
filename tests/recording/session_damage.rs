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
    let mut w =
        SessionWriter::create(&dir, &SessionMeta::new("test", "frame", 0.0)).expect("create");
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
