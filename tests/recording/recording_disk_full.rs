//! A disk that fills up during `armcap record` (simulated with a file-size limit): the error is
//! reported at once in the report lines' `recording` object and once on stderr, the loss is
//! counted in the final `recorded` line, acquisition keeps running, the command ends with a
//! failure naming the session, and what was written still reads back.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use armcap::recording::session::Session;
use serde_json::Value;

/// How long any one wait may take (debug build, loaded machine).
const WAIT: Duration = Duration::from_secs(30);

/// The next status line (the recorder prints one a second) for which `done` holds.
fn wait_line(lines: &Receiver<Value>, seen: &mut Vec<Value>, done: impl Fn(&Value) -> bool) {
    let deadline = Instant::now() + WAIT;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let l = lines
            .recv_timeout(left)
            .unwrap_or_else(|e| panic!("no such status line ({e}); seen: {seen:?}"));
        let hit = done(&l);
        seen.push(l);
        if hit {
            return;
        }
    }
}

#[test]
fn a_full_disk_is_reported_counted_and_survived() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("session");
    // 60 blocks of 512 bytes: samples.csv outgrows it in half a second. SIGXFSZ is ignored so
    // the write fails with EFBIG, as on a full disk, instead of killing the process. `exec`
    // makes the shell's pid armcap's, for the signal below.
    let script = format!(
        "ulimit -f 60 && trap '' XFSZ && exec '{}' record --port sim -o '{}'",
        env!("CARGO_BIN_EXE_armcap"),
        dir.display()
    );
    let mut child = Command::new("sh")
        .args(["-c", &script])
        .current_dir(tmp.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run armcap record");
    let stdout = child.stdout.take().expect("stdout");
    let stderr = child.stderr.take().expect("stderr");
    let (etx, errs) = channel();
    let err_reader = std::thread::spawn(move || {
        for l in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = etx.send(l);
        }
    });
    let (tx, lines) = channel();
    std::thread::spawn(move || {
        for l in BufReader::new(stdout).lines().map_while(Result::ok) {
            let v: Value = serde_json::from_str(&l).expect("JSON status line");
            if tx.send(v).is_err() {
                return;
            }
        }
    });
    // The error shows in a status line while it records, and the next line still reports
    // a connected link: acquisition runs on. Then stop it as a user would.
    let mut seen = Vec::new();
    wait_line(&lines, &mut seen, |l| !l["recording"]["error"].is_null());
    wait_line(&lines, &mut seen, |l| l["link"]["state"] == "connected");
    // Stderr says it while it records, not only at the end (before: nothing until the end).
    let mut said = Vec::new();
    let deadline = Instant::now() + WAIT;
    while !said
        .iter()
        .any(|l: &String| l.contains("counted as dropped"))
    {
        let left = deadline.saturating_duration_since(Instant::now());
        let l = errs
            .recv_timeout(left)
            .unwrap_or_else(|e| panic!("no write error on stderr ({e}): {said:?}"));
        said.push(l);
    }
    assert!(
        child.try_wait().expect("wait").is_none(),
        "said while running"
    );
    let pid = child.id().to_string();
    let sent = Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill");
    assert!(sent.success());
    let out = child.wait_with_output().expect("wait");
    seen.extend(lines.iter()); // the final line, until end of file
    err_reader.join().expect("stderr reader");
    said.extend(errs.try_iter());
    let stderr = said.join("\n");
    let warned = said
        .iter()
        .filter(|l| l.contains("counted as dropped"))
        .count();
    assert_eq!(warned, 1, "said once: {stderr}");
    assert!(!out.status.success(), "must fail: {seen:?}");
    assert!(stderr.contains("recording incomplete"), "{stderr}");
    assert!(
        stderr.contains(&dir.display().to_string()),
        "names the session: {stderr}"
    );
    let last = seen.last().expect("a final line");
    assert_eq!(last["recorded"], dir.display().to_string());
    assert!(last["dropped"].as_u64().expect("dropped") > 0);
    assert!(last["written"].as_u64().expect("written") > 0);
    let s = Session::open(&dir).expect("open");
    assert!(!s.samples().expect("samples").is_empty());
}
