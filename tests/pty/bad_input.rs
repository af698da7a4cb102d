//! Absurd flags and wrong paths, given the way an operator would: through the real binary.
//! Every numeric flag refuses non-finite and out-of-range values (clap's usage error, exit 2,
//! naming the flag); a grid export whose length would not fit is refused before allocating;
//! an OS error is printed once; a directory, a regular file or a FIFO given as the port is
//! refused at once with one plain message.

use std::os::unix::fs::FileTypeExt as _;
use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use armcap::protocol::Sample;
use armcap::recording::session::{SessionMeta, SessionWriter};

use crate::support::pty;

fn armcap(args: &[&str]) -> Output {
    pty::output(
        Command::new(env!("CARGO_BIN_EXE_armcap"))
            .args(args)
            .env("ARMCAP_NO_USER_CONFIG", "1"),
    )
    .expect("run armcap")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A session with one sample per segment at each of `times`.
fn session(dir: &Path, times: &[f64]) {
    let mut w = SessionWriter::create(
        dir,
        &SessionMeta::new("test", armcap::protocol::Protocol::Frame, 0.0),
    )
    .expect("create");
    for &t in times {
        for (id, name) in [(0, "torso"), (1, "upper_arm"), (2, "forearm")] {
            let s = Sample {
                sensor_id: id,
                quat_wxyz: Some([1.0, 0.0, 0.0, 0.0]),
                ..Sample::default()
            };
            w.write_sample(t, name, &s).expect("row");
        }
    }
    w.finish(&Default::default()).expect("finish");
}

#[test]
fn every_numeric_flag_refuses_non_finite_and_out_of_range_values() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    session(&dir, &[0.0, 0.01, 0.02]);
    let csv = tmp.path().join("in.csv");
    std::fs::write(&csv, "t,sensor,qw,qx,qy,qz\n0,torso,1,0,0,0\n").expect("csv");
    let (d, c, out) = (
        dir.to_str().expect("utf-8"),
        csv.to_str().expect("utf-8"),
        tmp.path().join("out").to_str().expect("utf-8").to_owned(),
    );
    let floats = ["nan", "NaN", "inf", "-inf", "1e20", "1e309", "-1"];
    let ints = ["0", "-1", "nan", "1e20", "99999999999"];
    let pose = ["tpose@nan", "tpose@inf", "tpose@1e20", "tpose@-1"];
    let segs = [
        "nan,0.2,0.3,0.2",
        "inf,0.2,0.3,0.2",
        "1e20,0.2,0.3,0.2",
        "0,0.2,0.3,0.2",
    ];
    let export: &[&str] = &["export", d, "-f", "bvh", "-o", &out];
    let fuse: &[&str] = &["fuse", c, "-o", &out];
    let process: &[&str] = &["process", c, "-o", &out];
    let cases: Vec<(&[&str], &str, &[&str])> = vec![
        (&[], "--duration", &floats),
        (&["monitor"], "--duration", &floats),
        (&["monitor"], "--speed", &["0", "nan", "inf", "-1", "1e9"]),
        (&["monitor"], "--fps", &ints),
        (&["monitor"], "--baud", &ints),
        (&["record"], "--duration", &floats),
        (
            &["monitor"],
            "--height",
            &["0", "0.4", "3", "nan", "inf", "-1"],
        ),
        (&["monitor"], "--segments", &segs),
        (&["record"], "--height", &["0", "nan", "inf"]),
        (process, "--height", &["0", "nan", "inf", "-1", "1e9"]),
        (export, "--rate", &["0", "nan", "inf", "-1", "1e9"]),
        (export, "--calibrate", &pose),
        (export, "--segments", &segs),
        (fuse, "--rate", &["0", "nan", "inf", "-1", "1e9"]),
        (
            process,
            "--stillness-deg",
            &["0", "nan", "inf", "-1", "1e9"],
        ),
        (process, "--segments", &segs),
        (
            process,
            "--calibrate",
            &["tpose@nan", "tpose@inf", "tpose@1e20"],
        ),
        (&["simulate"], "--rate", &["0", "nan", "inf", "-1", "1e9"]),
        (&["simulate"], "--duration", &floats),
    ];
    for (prefix, flag, values) in cases {
        for v in values {
            let arg = format!("{flag}={v}");
            let mut args = prefix.to_vec();
            args.push(&arg);
            let o = armcap(&args);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
            assert!(
                err.contains(flag) && !err.contains("panicked"),
                "{args:?}: {err}"
            );
        }
    }
    assert!(!Path::new(&out).exists(), "nothing written");
}

#[test]
fn a_grid_export_too_long_to_hold_is_refused_before_allocating_and_an_absurd_time_is_skipped() {
    let tmp = tempfile::tempdir().expect("tmp");
    // 10⁶ s in steps a reader accepts (under a day each; a larger jump is a damaged time).
    let long: Vec<f64> = [0.0, 0.01]
        .into_iter()
        .chain((1..=13).map(|k| f64::from(k) * 80_000.0))
        .collect();
    let dir = tmp.path().join("long");
    session(&dir, &long);
    let out = tmp.path().join("long.sto");
    let started = Instant::now();
    let o = armcap(&[
        "export",
        dir.to_str().expect("utf-8"),
        "-f",
        "sto",
        "--rate",
        "100",
        "-o",
        out.to_str().expect("utf-8"),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("frames") && err.contains("--rate"), "{err}");
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "refused at once"
    );
    assert!(!out.exists());
    // A time no grid can hold is a damaged row: skipped and named, not sized.
    let dir = tmp.path().join("huge_t");
    session(&dir, &[0.0, 0.01, 1e300, 0.02]);
    let out = tmp.path().join("huge_t.sto");
    let started = Instant::now();
    // `--heading shared --from 0`: these orientations need no calibration to share one frame,
    // and row 0 stands for the T-pose.
    let o = armcap(&[
        "export",
        dir.to_str().expect("utf-8"),
        "--heading",
        "shared",
        "--from",
        "0",
        "-f",
        "sto",
        "--rate",
        "100",
        "-o",
        out.to_str().expect("utf-8"),
    ]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("a damaged time"), "{err}");
    assert!(started.elapsed() < Duration::from_secs(30));
}

#[test]
fn an_os_error_is_printed_once() {
    let tmp = tempfile::tempdir().expect("tmp");
    let file = tmp.path().join("file");
    std::fs::write(&file, "x").expect("file");
    let f = file.to_str().expect("utf-8");
    let under = format!("{f}/sub");
    let missing = tmp.path().join("missing.csv");
    let m = missing.to_str().expect("utf-8");
    let out = tmp.path().join("o").to_str().expect("utf-8").to_owned();
    let cases: Vec<Vec<&str>> = vec![
        vec!["record", "--port", "sim", "--duration", "0.1", "-o", f],
        vec!["record", "--port", "sim", "--duration", "0.1", "-o", &under],
        vec!["export", m, "-f", "sto", "-o", &out],
        vec!["fuse", m, "-o", &out],
        vec!["process", m, "-o", &out],
        vec![
            "monitor",
            "--headless",
            "--config",
            m,
            "--port",
            "sim",
            "--duration",
            "0.1",
        ],
    ];
    for args in cases {
        let o = armcap(&args);
        let err = stderr(&o);
        assert!(!o.status.success(), "{args:?}");
        assert!(err.matches("(os error").count() <= 1, "{args:?}: {err}");
        for reason in [
            "File exists",
            "Not a directory",
            "No such file or directory",
        ] {
            assert!(err.matches(reason).count() <= 1, "{args:?}: {err}");
        }
    }
}

#[test]
fn a_path_that_can_never_be_a_port_is_refused_at_once() {
    let tmp = tempfile::tempdir().expect("tmp");
    let file = tmp.path().join("regular");
    std::fs::write(&file, "not a port").expect("file");
    let fifo = tmp.path().join("fifo");
    let made = pty::status(Command::new("mkfifo").arg(&fifo)).expect("mkfifo");
    assert!(made.success());
    let dir = tmp.path().to_path_buf();
    for (path, what) in [
        (&dir, "is a directory"),
        (&file, "is a regular file"),
        (&fifo, "is a FIFO"),
    ] {
        let p = path.to_str().expect("utf-8");
        let sess = tmp.path().join("rec").join(what.replace(' ', "_"));
        let s = sess.to_str().expect("utf-8");
        for args in [
            vec!["monitor", "--headless", "--port", p, "--duration", "60"],
            vec!["record", "--port", p, "--duration", "60", "-o", s],
        ] {
            let started = Instant::now();
            let o = armcap(&args);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
            assert!(
                err.contains(what) && err.contains("not a serial device"),
                "{args:?}: {err}"
            );
            assert!(!err.contains("typewriter"), "{args:?}: {err}");
            assert_eq!(err.lines().count(), 1, "{args:?}: one plain message: {err}");
            assert!(
                started.elapsed() < Duration::from_secs(20),
                "{args:?}: no retry"
            );
        }
    }
}

#[test]
fn a_character_device_that_is_not_a_terminal_is_not_retried() {
    // /dev/null is a character device, so only opening it tells: one message, then stopped.
    let o = armcap(&[
        "monitor",
        "--headless",
        "--port",
        "/dev/null",
        "--duration",
        "3",
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("not a serial device"), "{err}");
    assert!(!err.contains("typewriter"), "{err}");
    // Said as it is (before: `… (retrying)`, then `never connected: no connection was made`).
    assert!(err.contains("stopped, not retried"), "{err}");
    assert!(!err.contains("retrying"), "{err}");
    assert!(
        err.contains("never connected: /dev/null: not a serial device"),
        "{err}"
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    let last = stdout.lines().last().unwrap_or("");
    // Retrying would leave the link `disconnected`; a permanent error stops it.
    assert!(last.contains("\"state\":\"stopped\""), "{last}");
}

#[test]
fn the_tui_refuses_a_pipe_or_a_file_and_simulate_writes_to_a_pipe() {
    for term in ["xterm-256color", "dumb"] {
        let o = pty::output(
            Command::new(env!("CARGO_BIN_EXE_armcap"))
                .args(["monitor", "--port", "sim", "--duration", "1"])
                .env("TERM", term),
        )
        .expect("run");
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{term}: {err}");
        assert!(
            err.contains("--headless") && err.contains("not a terminal"),
            "{err}"
        );
        assert!(o.stdout.is_empty(), "{term}: nothing drawn into the pipe");
    }
    let o = armcap(&["simulate", "--duration", "0.3"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(o.stdout.len() > 100, "frames go down a pipe");
}

#[test]
fn the_tui_refuses_term_dumb_and_simulate_refuses_a_terminal() {
    use portable_pty::{CommandBuilder, PtySize, native_pty_system};
    let cases: [(&[&str], &str, &str); 2] = [
        (
            &["monitor", "--port", "sim", "--duration", "5"],
            "dumb",
            "TERM=dumb",
        ),
        (&["simulate", "--duration", "5"], "xterm-256color", "--pty"),
    ];
    for (args, term, want) in cases {
        let size = PtySize {
            rows: 24,
            cols: 80,
            pixel_width: 0,
            pixel_height: 0,
        };
        // Under the fd lock: openpty marks its fds close-on-exec only after making them.
        let pair = {
            let _fds = pty::lock_fds();
            native_pty_system().openpty(size).expect("pty")
        };
        let mut cmd = CommandBuilder::new(env!("CARGO_BIN_EXE_armcap"));
        cmd.args(args);
        cmd.env("TERM", term);
        let tmp = tempfile::tempdir().expect("tmp");
        cmd.env("XDG_CONFIG_HOME", tmp.path());
        let mut child = pair.slave.spawn_command(cmd).expect("spawn");
        drop(pair.slave);
        let mut reader = pair.master.try_clone_reader().expect("reader");
        let mut text = Vec::new();
        let _ = std::io::Read::read_to_end(&mut reader, &mut text);
        let status = child.wait().expect("wait");
        let text = String::from_utf8_lossy(&text);
        assert!(!status.success(), "{args:?}: {text}");
        assert!(text.contains(want), "{args:?}: {text}");
        assert!(
            !text.contains('\u{1b}'),
            "{args:?}: no escape codes: {text:?}"
        );
    }
}

/// The arguments of `export … -f sto` of the synthetic session in `d` into `out`. (The
/// synthetic session has no calibration: its orientations are exported as sharing one
/// heading, from t = 0.)
fn export_sto_args<'a>(d: &'a str, out: &'a str) -> [&'a str; 10] {
    [
        "export",
        d,
        "-f",
        "sto",
        "--heading",
        "shared",
        "--from",
        "0",
        "-o",
        out,
    ]
}

/// `export … -f sto` of the synthetic session in `d` into `out` (no calibration needed).
fn export_sto(d: &str, out: &str) -> Output {
    armcap(&export_sto_args(d, out))
}

/// The files in `dir` whose name says they are a partial output.
fn partial_files(dir: &Path) -> Vec<std::fs::DirEntry> {
    std::fs::read_dir(dir)
        .expect("ls")
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .collect()
}

/// An export of the session in `d` into /dev/full, a device that refuses every write: an
/// error naming it, and the node is still a device.
fn check_a_full_device(d: &str) {
    let o = export_sto(d, "/dev/full");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("/dev/full"), "{}", stderr(&o));
    let ft = std::fs::metadata("/dev/full").expect("stat").file_type();
    assert!(ft.is_char_device(), "/dev/full is still a device");
}

/// An export of the session in `d` to stdout, whole, and into a reader that stops early
/// (success, and no "Broken pipe").
fn check_stdout(d: &str) {
    let o = export_sto(d, "-");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).lines().count() > 1000);
    let sh = format!(
        "{} export {d} -f sto --heading shared --from 0 -o - | head -n 2 >/dev/null; echo ${{PIPESTATUS[0]}}",
        env!("CARGO_BIN_EXE_armcap")
    );
    let o = pty::output(Command::new("bash").args(["-c", &sh])).expect("bash");
    assert_eq!(
        String::from_utf8_lossy(&o.stdout).trim(),
        "0",
        "{}",
        stderr(&o)
    );
    assert!(!stderr(&o).contains("Broken pipe"), "{}", stderr(&o));
}

/// An export of the session in `d` into a FIFO made in `tmp`: written into, not replaced.
fn check_a_fifo(tmp: &Path, d: &str) {
    let fifo = tmp.join("fifo");
    assert!(
        pty::status(Command::new("mkfifo").arg(&fifo))
            .expect("mkfifo")
            .success()
    );
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(&fifo).expect("read fifo"))
    };
    let o = export_sto(d, fifo.to_str().expect("utf-8"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(reader.join().expect("reader").len() > 1000);
    assert!(
        std::fs::metadata(&fifo)
            .expect("stat")
            .file_type()
            .is_fifo()
    );
}

/// Two exports of the session in `d` into one target in `tmp` at once: both succeed, no
/// partial file is left.
fn check_two_exports_at_once(tmp: &Path, d: &str) {
    let out = tmp.join("same.sto");
    let o = out.to_str().expect("utf-8").to_owned();
    let kids: Vec<_> = (0..2)
        .map(|_| {
            pty::spawn(Command::new(env!("CARGO_BIN_EXE_armcap")).args(export_sto_args(d, &o)))
                .expect("spawn")
        })
        .collect();
    for mut k in kids {
        assert!(k.wait().expect("wait").success());
    }
    let left = partial_files(tmp);
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn output_to_a_device_a_fifo_or_stdout_never_replaces_a_node() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    let times: Vec<f64> = (0..2000).map(|k| f64::from(k) * 0.01).collect();
    session(&dir, &times);
    let d = dir.to_str().expect("utf-8");
    check_a_full_device(d);
    check_stdout(d);
    check_a_fifo(tmp.path(), d);
    check_two_exports_at_once(tmp.path(), d);
}

/// `p` is itself a symbolic link (not followed).
fn is_link(p: &Path) -> bool {
    std::fs::symlink_metadata(p).is_ok_and(|m| m.file_type().is_symlink())
}

/// `fuse` and `process` of the session in `d` (and of a raw CSV made in `tmp`) through links
/// in `tmp` to files in `sub`: the targets are written, the links kept, no partial file left.
fn check_fuse_and_process_through_links(tmp: &Path, sub: &Path, d: &str) {
    let raw = tmp.join("raw.csv");
    let mut rows = String::from("t,gx,gy,gz,ax,ay,az\n");
    for k in 0..50 {
        rows.push_str(&format!("{},0,0,0,0,0,9.81\n", f64::from(k) * 0.01));
    }
    std::fs::write(&raw, rows).expect("raw");
    let link = tmp.join("fused-link");
    std::os::unix::fs::symlink(sub.join("fused.csv"), &link).expect("symlink");
    let o = armcap(&[
        "fuse",
        raw.to_str().expect("utf-8"),
        "--mode",
        "6d",
        "-o",
        link.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(is_link(&link) && sub.join("fused.csv").is_file());
    let link = tmp.join("processed-link");
    std::os::unix::fs::symlink(sub.join("processed.csv"), &link).expect("symlink");
    let o = armcap(&[
        "process",
        d,
        "--calibrate",
        "tpose@1",
        "--torso-forward",
        "+x",
        "-o",
        link.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(is_link(&link) && sub.join("processed.csv").is_file());
    let left = partial_files(sub);
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn an_output_through_a_symlink_writes_its_target_and_keeps_the_link() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    session(
        &dir,
        &(0..300).map(|k| f64::from(k) * 0.01).collect::<Vec<_>>(),
    );
    let d = dir.to_str().expect("utf-8");
    let sub = tmp.path().join("sub");
    std::fs::create_dir(&sub).expect("mkdir");
    // An existing target, a dangling one, a relative one, and a link to a link.
    std::fs::write(sub.join("old.sto"), "old").expect("old");
    let cases = [
        (
            "to-existing",
            sub.join("old.sto").to_string_lossy().into_owned(),
        ),
        (
            "to-missing",
            sub.join("new.sto").to_string_lossy().into_owned(),
        ),
        ("to-relative", "sub/rel.sto".to_owned()),
        (
            "to-link",
            tmp.path()
                .join("to-existing")
                .to_string_lossy()
                .into_owned(),
        ),
    ];
    for (link, to) in &cases {
        std::os::unix::fs::symlink(to, tmp.path().join(link)).expect("symlink");
    }
    for (link, _) in &cases {
        let path = tmp.path().join(link);
        let o = export_sto(d, path.to_str().expect("utf-8"));
        assert!(o.status.success(), "{link}: {}", stderr(&o));
        assert!(is_link(&path), "{link} is still a symlink");
        let text = std::fs::read_to_string(&path).expect("read through the link");
        assert!(text.contains("endheader"), "{link}: {text:.80}");
    }
    for written in ["old.sto", "new.sto", "rel.sto"] {
        let m = std::fs::symlink_metadata(sub.join(written)).expect("target exists");
        assert!(m.is_file(), "{written} is the regular file behind the link");
    }
    // `fuse` and `process` follow the same rule.
    check_fuse_and_process_through_links(tmp.path(), &sub, d);
}

#[test]
fn an_output_to_this_process_s_own_stdout_goes_through_the_descriptor() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    session(
        &dir,
        &(0..300).map(|k| f64::from(k) * 0.01).collect::<Vec<_>>(),
    );
    let d = dir.to_str().expect("utf-8");
    // A link of the test's own to /dev/stdout: if the rule broke, this link would be replaced,
    // never the system's /dev/stdout.
    let link = tmp.path().join("stdout-link");
    std::os::unix::fs::symlink("/dev/stdout", &link).expect("symlink");
    let out = tmp.path().join("out.sto");
    let bin = env!("CARGO_BIN_EXE_armcap");
    for (target, redirect, keep) in [
        (link.to_string_lossy().into_owned(), ">", ""),
        ("/dev/fd/1".to_owned(), ">", ""),
        ("/proc/self/fd/1".to_owned(), ">>", "kept line\n"),
    ] {
        std::fs::write(&out, keep).expect("reset");
        let sh = format!(
            "ARMCAP_NO_USER_CONFIG=1 {bin} export {d} -f sto --heading shared --from 0 -o {target} {redirect} {}",
            out.display()
        );
        let o = Command::new("bash")
            .args(["-c", &sh])
            .output()
            .expect("bash");
        assert!(o.status.success(), "{target}: {}", stderr(&o));
        let text = std::fs::read_to_string(&out).expect("out");
        assert!(text.starts_with(keep), "{target}: {text:.80}");
        assert!(text.contains("endheader"), "{target}: {text:.80}");
        assert!(
            text.lines().count() > 250,
            "{target}: the whole file arrived"
        );
    }
    assert!(is_link(&link), "the link to /dev/stdout is still a link");
    assert!(is_link(Path::new("/dev/stdout")));
}

#[test]
fn an_output_never_replaces_a_file_of_the_session_it_reads() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    session(
        &dir,
        &(0..300).map(|k| f64::from(k) * 0.01).collect::<Vec<_>>(),
    );
    let d = dir.to_str().expect("utf-8");
    let snapshot = || -> Vec<(String, Vec<u8>)> {
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .expect("ls")
            .filter_map(Result::ok)
            .map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                (name, std::fs::read(e.path()).expect("read"))
            })
            .collect();
        files.sort();
        files
    };
    let before = snapshot();
    assert!(before.iter().any(|(n, _)| n == "raw.bin"));
    std::fs::hard_link(dir.join("samples.csv"), tmp.path().join("hard.csv")).expect("hard link");
    std::os::unix::fs::symlink(dir.join("raw.bin"), tmp.path().join("soft.bin")).expect("link");
    let targets: Vec<String> = [
        "raw.bin",
        "samples.csv",
        "meta.json",
        "events.jsonl",
        "summary.json",
    ]
    .iter()
    .map(|f| format!("{d}/{f}"))
    .chain([format!("{d}/./../s/meta.json")])
    .chain(["hard.csv", "soft.bin"].map(|f| tmp.path().join(f).to_string_lossy().into_owned()))
    .collect();
    for t in &targets {
        let o = export_sto(d, t);
        assert_eq!(o.status.code(), Some(1), "export -o {t}: {}", stderr(&o));
        assert!(stderr(&o).contains("session being read"), "{}", stderr(&o));
        let o = armcap(&["process", d, "--calibrate", "tpose@1", "-o", t]);
        assert_eq!(o.status.code(), Some(1), "process -o {t}: {}", stderr(&o));
        assert!(stderr(&o).contains("session being read"), "{}", stderr(&o));
        let o = armcap(&["fuse", d, "--mode", "6d", "-o", t]);
        assert_eq!(o.status.code(), Some(1), "fuse -o {t}: {}", stderr(&o));
        assert!(stderr(&o).contains("session being read"), "{}", stderr(&o));
    }
    assert_eq!(snapshot(), before, "the session is untouched");
    // A new file inside the session directory is fine, and the session still opens.
    let o = export_sto(d, &format!("{d}/export.sto"));
    assert!(o.status.success(), "{}", stderr(&o));
    // process IN.csv never writes over its input, whatever name leads to it.
    let input = tmp.path().join("in.csv");
    std::fs::copy(dir.join("samples.csv"), &input).expect("copy");
    let alias = tmp.path().join("alias.csv");
    std::os::unix::fs::symlink(&input, &alias).expect("link");
    let kept = std::fs::read(&input).expect("read");
    for out in [&input, &alias] {
        let o = armcap(&[
            "process",
            input.to_str().expect("utf-8"),
            "--calibrate",
            "tpose@1",
            "--torso-forward",
            "+x",
            "-o",
            out.to_str().expect("utf-8"),
        ]);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(stderr(&o).contains("the input file"), "{}", stderr(&o));
    }
    assert_eq!(std::fs::read(&input).expect("read"), kept);
}
