//! The real binary: `armcap monitor --headless --port <pty> [--duration S]`, fed a faulty stream
//! through a pseudo-terminal; its JSON lines must carry exactly the injected counts.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::Duration;

use serde_json::Value;

use crate::support::pty::{self, FaultStream, Ledger, Rng, pty, repoint, write_chunked};

/// How long any one wait may take (debug build, loaded machine).
const WAIT: Duration = Duration::from_secs(30);
/// `--duration` of the self-ending run, s: long enough for a loaded machine to start, connect
/// and count every byte written, the per-second lines being what is checked.
const DURATION_S: f64 = 6.0;

/// Start the monitor on `port`; returns the child and a channel of its stderr lines.
fn start(port: &str, protocol: &str, duration_s: Option<&str>) -> (Child, Receiver<String>) {
    let mut child = pty::spawn(
        Command::new(env!("CARGO_BIN_EXE_armcap"))
            .args([
                "monitor",
                "--headless",
                "--port",
                port,
                "--protocol",
                protocol,
            ])
            .args(duration_s.map(|d| ["--duration", d]).into_iter().flatten())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    )
    .expect("start armcap");
    let stderr = child.stderr.take().expect("stderr");
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    (child, rx)
}

/// Block until the monitor prints `n` more "connected to" messages.
fn wait_connected(rx: &Receiver<String>, n: usize) {
    let mut seen = 0;
    let mut log = Vec::new();
    while seen < n {
        let line = rx
            .recv_timeout(WAIT)
            .unwrap_or_else(|e| panic!("monitor did not connect ({e}); stderr: {log:?}"));
        seen += usize::from(line.contains("connected to") && !line.contains("disconnected"));
        log.push(line);
    }
}

/// Parse stdout lines as they come.
fn lines_of(child: &mut Child) -> Receiver<Value> {
    let stdout = child.stdout.take().expect("stdout");
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let v =
                serde_json::from_str(&line).unwrap_or_else(|e| panic!("bad JSON {line:?}: {e}"));
            if tx.send(v).is_err() {
                return;
            }
        }
    });
    rx
}

/// Read report lines until one shows `bytes` counted (the monitor prints one a second).
fn wait_for_bytes(lines: &Receiver<Value>, bytes: u64) {
    let deadline = std::time::Instant::now() + WAIT;
    let mut last = Value::Null;
    loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        let Ok(line) = lines.recv_timeout(left) else {
            panic!("no line counted {bytes} bytes; last: {last}");
        };
        if line["link"]["bytes"] == bytes {
            return;
        }
        last = line;
    }
}

/// Wait for exit and parse every stdout line as JSON.
fn finish(child: Child) -> Vec<Value> {
    let out = child.wait_with_output().expect("wait");
    assert!(out.status.success(), "exit status {:?}", out.status);
    let text = String::from_utf8(out.stdout).expect("utf8");
    text.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad JSON {l:?}: {e}")))
        .collect()
}

fn check_final(last: &Value, want: &Ledger) {
    let link = &last["link"];
    assert_eq!(link["state"], "connected");
    assert_eq!(link["bytes"], want.bytes);
    assert_eq!(link["frames"], want.frames);
    assert_eq!(link["crc_errors"], want.crc_errors);
    assert_eq!(link["framing_errors"], want.framing_errors);
    assert_eq!(link["parse_errors"], want.parse_errors);
    for (id, name) in [(0u8, "torso"), (1, "upper_arm"), (2, "forearm")] {
        let s = &last["sensors"][name];
        assert_eq!(s["samples"], want.samples[&id], "{name}");
        assert_eq!(
            s["lost"],
            want.lost.get(&id).copied().unwrap_or(0),
            "{name}"
        );
        assert_eq!(
            s["invalid"],
            want.invalid.get(&id).copied().unwrap_or(0),
            "{name}"
        );
        assert!(
            s["age_ms"].as_f64().is_some_and(|a| a >= 0.0),
            "{name}: {s}"
        );
        assert!(s["rate_hz"].is_number() && s["norm_error_max"].as_f64() > Some(0.5));
    }
}

#[test]
fn headless_monitor_reports_exact_counts_as_json() {
    let (mut master, path, _keep) = pty();
    let (child, stderr) = start(&path, "frame", Some(&DURATION_S.to_string()));
    wait_connected(&stderr, 1);
    let mut device = FaultStream::new(21);
    let mut bytes = device.bytes(1000);
    device.unknown_type(&mut bytes);
    device.clean_round(&mut bytes);
    write_chunked(&mut master, &bytes, &mut Rng::new(9));
    let lines = finish(child);
    assert!(
        lines.len() >= 2,
        "a line a second plus one at exit: {lines:?}"
    );
    let t: Vec<f64> = lines.iter().filter_map(|l| l["t"].as_f64()).collect();
    assert!(
        t.windows(2).all(|w| w[0] <= w[1]) && t.last() >= Some(&(DURATION_S - 0.5)),
        "{t:?}"
    );
    let bytes_seen: Vec<u64> = lines
        .iter()
        .filter_map(|l| l["link"]["bytes"].as_u64())
        .collect();
    assert!(
        bytes_seen.windows(2).all(|w| w[0] <= w[1]),
        "cumulative: {bytes_seen:?}"
    );
    let last = lines.last().expect("last line");
    check_final(last, &device.ledger);
    assert_eq!(last["link"]["lost_frames"], device.ledger.lost_frames);
    assert_eq!(last["link"]["reconnects"], 0);
}

#[test]
fn headless_monitor_counts_a_replug_behind_a_symlink() {
    let dir = tempfile::tempdir().expect("tempdir");
    let link = dir.path().join("ttyArmcap");
    let (mut master_a, path_a, keep_a) = pty();
    repoint(&link, &path_a);
    // No --duration: this test stops the monitor with SIGTERM once its per-second lines show
    // every byte, so a loaded machine cannot make it flaky.
    let (mut child, stderr) = start(link.to_str().expect("utf8 path"), "auto", None);
    let stdout = lines_of(&mut child);
    wait_connected(&stderr, 1);
    let mut device = FaultStream::new(33);
    let part1 = device.bytes(300);
    write_chunked(&mut master_a, &part1, &mut Rng::new(1));
    // Unplug only once the monitor has counted every byte (bytes still in the pty die with it).
    wait_for_bytes(&stdout, device.ledger.bytes);
    drop(master_a);
    drop(keep_a);
    let (mut master_b, path_b, _keep_b) = pty();
    repoint(&link, &path_b);
    wait_connected(&stderr, 1);
    let mut part2 = vec![0];
    device.ledger.bytes += 1;
    device.clean_round(&mut part2);
    for _ in 0..300 {
        device.round(&mut part2);
    }
    device.clean_round(&mut part2);
    write_chunked(&mut master_b, &part2, &mut Rng::new(2));
    wait_for_bytes(&stdout, device.ledger.bytes);
    let pid = child.id().to_string();
    let killed = pty::status(Command::new("kill").args(["-TERM", &pid])).expect("kill");
    assert!(killed.success());
    assert!(
        child.wait().expect("wait").success(),
        "SIGTERM is a clean exit"
    );
    let lines: Vec<Value> = stdout.iter().collect(); // until EOF
    let last = lines.last().expect("a final line at exit");
    check_final(last, &device.ledger);
    assert_eq!(last["link"]["reconnects"], 1);
    // Written in a burst, but the device clock says 100 Hz (a few percent are lost frames):
    // never the burst's thousands. Once the stream has been silent for the stale time, the
    // rate falls with the silence (it stopped), on either clock.
    for name in ["torso", "upper_arm", "forearm"] {
        let s = &last["sensors"][name];
        let r = s["rate_hz"].as_f64().expect("rate");
        assert!(r <= 101.0, "{name}: {r} Hz");
        if s["state"] != "stale" {
            assert!(r >= 85.0, "{name}: {r} Hz while {}", s["state"]);
        }
    }
}
