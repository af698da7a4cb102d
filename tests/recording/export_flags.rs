//! `export` and `process` flags as an operator gives them to the real binary: a flag is honoured
//! or refused, never ignored (`--from` past the end, `--causal` without the heading correction,
//! `--offline` on board-fused sensors, motion flags on the OpenSim model), and what the BVH
//! writer puts in its `Frame Time`.

use std::path::Path;
use std::process::{Command, Output};

use crate::support::synthetic;

/// Runs the binary where no configuration file applies (an empty scratch directory as working
/// directory and as the user's configuration home): what a user gets from the defaults.
fn armcap(args: &[&str]) -> Output {
    let scratch = tempfile::tempdir().expect("scratch");
    Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(args)
        .current_dir(scratch.path())
        .env("XDG_CONFIG_HOME", scratch.path())
        .output()
        .expect("run armcap")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8")
}

/// Runs `args`, which must fail (exit 1) with every fragment of `says` on stderr and leave no
/// `out` behind.
fn refused(args: &[&str], out: &Path, says: &[&str]) {
    let _ = std::fs::remove_file(out);
    let o = armcap(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
    for s in says {
        assert!(err.contains(s), "{args:?}: expected `{s}` in {err}");
    }
    assert!(!out.exists(), "{args:?}: nothing written");
}

#[test]
fn from_past_the_end_is_refused_saying_where_the_session_ends() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    // record_sim records 4 s of session time from t = 0.
    synthetic::record_sim(&dir, 4.0, &[]);
    let cal = ["--calibrate", "tpose@0.5", "--heading", "shared"];
    for format in ["csv", "bvh", "mot", "sto"] {
        let out = tmp.path().join(format!("o.{format}"));
        let args = [
            &[
                "export",
                s(&dir),
                "-f",
                format,
                "-o",
                s(&out),
                "--from",
                "100",
            ][..],
            &cal,
        ]
        .concat();
        refused(
            &args,
            &out,
            &["--from 100 s: nothing to write", "the session ends at 4.0"],
        );
        // Inside the session it writes rows (before: rc 0 and an empty file either way).
        let args = [
            &[
                "export",
                s(&dir),
                "-f",
                format,
                "-o",
                s(&out),
                "--from",
                "2",
            ][..],
            &cal,
        ]
        .concat();
        let o = armcap(&args);
        assert!(o.status.success(), "{format}: {}", stderr(&o));
        let text = std::fs::read_to_string(&out).expect("written");
        assert!(text.lines().count() > 100, "{format}: {text}");
    }
}

/// A recorded session with board-fused sensors (the built-in defaults) and independent
/// headings: the elbow correction is on.
fn board_session() -> (tempfile::TempDir, std::path::PathBuf) {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    synthetic::record_sim(&dir, 4.0, &[]);
    (tmp, dir)
}

const CAL: [&str; 2] = ["--calibrate", "tpose@0.5"];

#[test]
fn motion_flags_on_osim_are_refused() {
    let (tmp, dir) = board_session();
    let d = s(&dir);
    let osim = tmp.path().join("m.osim");
    let o = s(&osim);
    for flags in [
        &["--rate", "50"][..],
        &["--offline"],
        &["--causal"],
        &["--from", "1"],
        &["--calibrate", "tpose@0.5"],
        &["--fusion", "host-6d"],
        &["--heading-correction", "off"],
        &["--heading", "shared"],
    ] {
        let args = [&["export", d, "-f", "osim", "-o", o][..], flags].concat();
        let says = format!("{} has no effect on --format osim", flags[0]);
        refused(&args, &osim, &[&says, "--side and --segments apply"]);
    }
    let ok = armcap(&["export", d, "-f", "osim", "-o", o, "--side", "left"]);
    assert!(ok.status.success(), "{}", stderr(&ok));
}

#[test]
fn offline_on_board_fused_sensors_is_refused() {
    let (tmp, dir) = board_session();
    let d = s(&dir);
    let csv = tmp.path().join("o.csv");
    let c = s(&csv);
    let offline = "--offline smooths the host fusion, and every sensor of this session uses \
                   the board's own orientation";
    refused(
        &[&["export", d, "-f", "csv", "-o", c, "--offline"][..], &CAL].concat(),
        &csv,
        &[offline, "--fusion host-6d"],
    );
    refused(
        &[&["process", d, "-o", c, "--offline"][..], &CAL].concat(),
        &csv,
        &[offline],
    );
    let host = [
        &["export", d, "-f", "csv", "-o", c, "--offline"][..],
        &CAL,
        &["--fusion", "host-6d"],
    ]
    .concat();
    let r = armcap(&host);
    assert!(r.status.success(), "{}", stderr(&r));
}

#[test]
fn causal_without_the_heading_correction_is_refused() {
    let (tmp, dir) = board_session();
    let d = s(&dir);
    let csv = tmp.path().join("o.csv");
    let c = s(&csv);
    let causal = "--causal says how the elbow heading correction is applied, and it is off here";
    let samples = dir.join("samples.csv");
    let sm = s(&samples);
    let off = ["--causal", "--heading-correction", "off"];
    let shared = ["--causal", "--heading", "shared"];
    for args in [
        [&["export", d, "-f", "csv", "-o", c][..], &off].concat(),
        [&["export", d, "-f", "sto", "-o", c][..], &shared].concat(),
        [&["process", d, "-o", c][..], &off].concat(),
        [&["process", sm, "-o", c][..], &off].concat(),
        [&["process", sm, "-o", c][..], &shared].concat(),
    ] {
        refused(
            &[&args[..], &CAL].concat(),
            &csv,
            &[causal, "--heading-correction elbow"],
        );
    }
    let r = armcap(&[&["export", d, "-f", "csv", "-o", c, "--causal"][..], &CAL].concat());
    assert!(r.status.success(), "{}", stderr(&r));
}

#[test]
fn the_bvh_frame_time_has_at_least_nine_significant_digits() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    synthetic::record_sim(&dir, 3.0, &[]);
    let out = tmp.path().join("o.bvh");
    for (rate, text) in [
        (None, "0.0100000000"),
        (Some("120"), "0.008333333333333333"),
    ] {
        let mut args = vec![
            "export",
            s(&dir),
            "-f",
            "bvh",
            "-o",
            s(&out),
            "--calibrate",
            "tpose@0.5",
        ];
        args.extend(rate.iter().flat_map(|r| ["--rate", r]));
        let o = armcap(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let bvh = std::fs::read_to_string(&out).expect("bvh");
        let line = bvh
            .lines()
            .find(|l| l.starts_with("Frame Time: "))
            .expect("Frame Time");
        // Before: `Frame Time: 0.01` at 100 Hz, not what docs/FORMATS.md promises.
        assert_eq!(line, format!("Frame Time: {text}"), "--rate {rate:?}");
    }
}
