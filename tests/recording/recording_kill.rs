//! `kill -9` during `armcap record --port sim`: the partial session opens and replays without
//! any repair, nothing flushed before the kill is lost, and at most the last second is missing.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use armcap::acquisition::ChunkDecoder;
use armcap::recording::session::Session;
use armcap::recording::session::decode_chunks;

/// The product's promise: data older than this at the moment of a crash is on disk.
const FLUSH_PROMISE_S: f64 = 1.0;
/// How long any one step may take (debug build, loaded machine).
const WAIT: Duration = Duration::from_secs(30);
/// Recorder time of the snapshot taken while it records, s.
const SNAPSHOT_AT_S: f64 = 1.0;
/// Recorder time of the kill, s.
const KILL_AT_S: f64 = 2.0;

/// The `t` (seconds since the recording started, by the recorder's own clock) of each status
/// line `armcap record` prints once a second.
fn status_times(child: &mut std::process::Child) -> Receiver<f64> {
    let stdout = child.stdout.take().expect("stdout");
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let v: serde_json::Value = serde_json::from_str(&line).expect("JSON status line");
            if tx.send(v["t"].as_f64().expect("t")).is_err() {
                return;
            }
        }
    });
    rx
}

/// The next status line's `t` at or after `t_s`.
fn status_at(times: &Receiver<f64>, t_s: f64) -> f64 {
    let deadline = Instant::now() + WAIT;
    loop {
        let t = times
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .unwrap_or_else(|e| panic!("no status line at {t_s} s: {e}"));
        if t >= t_s {
            return t;
        }
    }
}

#[test]
fn sigkill_mid_recording_loses_nothing_before_the_last_flush() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("session");
    let mut child = Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(["record", "--port", "sim", "-o"])
        .arg(&dir)
        .current_dir(tmp.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn armcap record");
    let times = status_times(&mut child);
    // The moments come from the recorder's own once-a-second status (its `t` is how long it
    // has been recording), not from its flushes nor from a guess at how fast a loaded machine
    // runs it. What a reader sees while it records:
    status_at(&times, SNAPSHOT_AT_S);
    let early = Session::open(&dir)
        .and_then(|s| s.read_raw())
        .expect("raw while recording");
    let age_at_kill = status_at(&times, KILL_AT_S);
    child.kill().expect("SIGKILL");
    child.wait().expect("reap");

    let s = Session::open(&dir).expect("a killed session opens without repair");
    assert!(s.summary.is_none(), "no clean-stop summary after kill -9");
    let raw = s.read_raw().expect("raw after kill");
    assert!(
        raw.len() >= early.len() && raw[..early.len()] == early[..],
        "flushed data lost"
    );
    let last_t = raw.last().map_or(0.0, |c| c.t_s);
    assert!(
        last_t >= age_at_kill - FLUSH_PROMISE_S,
        "only {last_t:.3} s on disk after {age_at_kill:.3} s of recording"
    );
    // samples.csv and the replay of raw.bin agree wherever both reached (each file is cut at
    // its own last write; both hold everything up to the last flush).
    let replayed = decode_chunks(&raw, ChunkDecoder::frame());
    let rows = s.samples().expect("samples after kill");
    assert!(!rows.is_empty() && !replayed.is_empty());
    for (row, (t, sample)) in rows.iter().zip(&replayed) {
        assert_eq!((row.t_s, &row.sample), (*t, sample));
    }
    let newest = rows.last().map_or(0.0, |r| r.t_s);
    assert!(
        newest >= age_at_kill - FLUSH_PROMISE_S - 0.1,
        "samples end at {newest:.3} s"
    );
}
