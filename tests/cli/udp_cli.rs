//! Wireless boards through the real binaries on loopback: `armcap simulate --udp` (a torso
//! board and an arm board, with loss, duplication, reordering and jitter on the way) streams
//! to `armcap monitor --headless --port udp://…`; `calibrate` on stdin runs the guided
//! calibration (the cues go back to the boards' addresses and the simulated subject follows
//! them), and the angles then follow the subject's truth, which the simulator prints on its
//! own clock and the monitor's fitted board clock maps onto the session clock. `armcap ports
//! --udp` lists the boards it hears.

use std::io::{BufRead, BufReader, Write};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use serde_json::Value;

/// Deadline for the calibration on a loaded machine.
const CALIBRATION_DEADLINE: Duration = Duration::from_secs(120);
/// Deadline for a line.
const LINE: Duration = Duration::from_secs(30);
/// The repository's configuration (documented defaults).
const CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config.toml");
/// Angles must follow the truth this closely, degrees (as over the built-in source).
const TRUTH_DEG: f64 = 3.0;

fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start armcap")
}

fn lines(r: impl std::io::Read + Send + 'static) -> Receiver<String> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for l in BufReader::new(r).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                return;
            }
        }
    });
    rx
}

/// Kills the child when the test ends, however it ends.
struct Reaper(Child);

impl Drop for Reaper {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The simulator's output: each board's clock, and the truth over time.
#[derive(Default)]
struct Sim {
    /// Board 0's clock at simulated time 0, µs, and skew, ppm.
    clock0: Option<(u32, f64)>,
    /// (simulated time, five angles).
    truth: Vec<(f64, [f64; 5])>,
}

impl Sim {
    /// Take the simulator's lines until its truth reaches simulated time `t` (or a line is
    /// late: the caller then finds no truth).
    fn read_past(&mut self, rx: &Receiver<String>, t: f64) {
        while self.truth.last().is_none_or(|(x, _)| *x <= t) {
            match rx.recv_timeout(LINE) {
                Ok(l) => self.line(&l),
                Err(_) => return,
            }
        }
    }

    fn read(&mut self, rx: &Receiver<String>) {
        let pending: Vec<String> = rx.try_iter().collect();
        for l in pending {
            self.line(&l);
        }
    }

    fn line(&mut self, l: &str) {
        let f: Vec<&str> = l.split_whitespace().collect();
        match f.as_slice() {
            ["board", "0", _, "sensors", _, "boot_us", b, "skew_ppm", s] => {
                self.clock0 = b.parse().ok().zip(s.parse().ok());
            }
            ["truth", t, rest @ ..] if rest.len() == 5 => {
                let v: Vec<f64> = rest.iter().filter_map(|x| x.parse().ok()).collect();
                if let (Ok(t), Ok(a)) = (t.parse(), <[f64; 5]>::try_from(v)) {
                    self.truth.push((t, a));
                }
            }
            _ => {}
        }
    }

    /// The truth at simulated time `t`, interpolated.
    fn at(&self, t: f64) -> Option<[f64; 5]> {
        let i = self.truth.partition_point(|(x, _)| *x < t);
        let (a, b) = (self.truth.get(i.checked_sub(1)?)?, self.truth.get(i)?);
        let k = (t - a.0) / (b.0 - a.0);
        Some(std::array::from_fn(|j| a.1[j] + k * (b.1[j] - a.1[j])))
    }
}

/// The simulated time of session time `t`, from board 0's fitted offset in report `v`.
fn sim_time(v: &Value, t: f64, clock0: (u32, f64)) -> Option<f64> {
    let board = v["link"]["boards"]
        .as_array()?
        .iter()
        .find(|b| b["sensors"] == serde_json::json!([0]))?;
    let offset = board["offset_s"].as_f64()?;
    let (boot_us, skew_ppm) = clock0;
    // Session = device + offset; device = boot + sim·(1 + skew) (unwrapped from the boot).
    Some((t - offset - f64::from(boot_us) / 1e6) / (1.0 + skew_ppm / 1e6))
}

/// Three reports' elevation and elbow flexion against the simulator's truth at the same instant,
/// mapped through board 0's fitted clock.
fn compare_with_truth(out: &Receiver<String>, sim_out: &Receiver<String>) {
    let mut s = Sim::default();
    let mut compared = 0;
    while compared < 3 {
        let l = out.recv_timeout(LINE).expect("report");
        let v: Value = serde_json::from_str(&l).expect("JSON");
        let t = v["angles"]["t"].as_f64().expect("angles");
        s.read(sim_out);
        let clock0 = s.clock0.expect("the simulator's board lines");
        let st = sim_time(&v, t, clock0).expect("board 0's clock offset");
        s.read_past(sim_out, st);
        let truth = s.at(st).expect("the truth at that instant");
        for (i, k) in [(1, "shoulder_elevation"), (3, "elbow_flexion")] {
            let got = v["angles"][k].as_f64().expect("angle");
            println!("{k}: {got:.2}° vs truth {:.2}° at t {t:.3}", truth[i]);
            assert!(
                (got - truth[i]).abs() < TRUTH_DEG,
                "{k}: {got:.2}° vs truth {:.2}° in {l}",
                truth[i]
            );
        }
        compared += 1;
    }
}

#[test]
fn a_simulated_pair_of_boards_on_udp_calibrates_and_the_angles_follow_the_truth() {
    let mut monitor = spawn(&[
        "monitor",
        "--headless",
        "--config",
        CONFIG,
        "--port",
        "udp://127.0.0.1:0",
    ]);
    let out = lines(monitor.stdout.take().expect("stdout"));
    let err = lines(monitor.stderr.take().expect("stderr"));
    let mut stdin = monitor.stdin.take().expect("stdin");
    let monitor = Reaper(monitor);
    let port = loop {
        let l = err
            .recv_timeout(LINE)
            .expect("the monitor says where it listens");
        if let Some((_, p)) = l.split_once("connected to udp://127.0.0.1:") {
            break p.trim().to_string();
        }
    };
    let target = format!("127.0.0.1:{port}");
    let mut sim = spawn(&[
        "simulate",
        "--udp",
        &target,
        "--boards",
        "0/1,2",
        "--loss",
        "0.01",
        "--duplicate",
        "0.01",
        "--reorder",
        "0.02",
        "--jitter-ms",
        "3",
        "--skew-ppm",
        "60,-40",
        "--truth",
        "--duration",
        "300",
    ]);
    let sim_out = lines(sim.stdout.take().expect("stdout"));
    let _sim = Reaper(sim);
    // Streaming first: two boards, three sensors.
    let until = Instant::now() + CALIBRATION_DEADLINE;
    loop {
        assert!(Instant::now() < until, "no stream");
        let l = out.recv_timeout(LINE).expect("a report");
        let v: Value = serde_json::from_str(&l).expect("JSON");
        let boards = v["link"]["boards"].as_array().map_or(0, Vec::len);
        let samples = v["sensors"]["forearm"]["samples"].as_u64().unwrap_or(0);
        if boards == 2 && samples > 200 {
            break;
        }
    }
    writeln!(stdin, "calibrate").expect("stdin");
    let calibrated = loop {
        assert!(Instant::now() < until, "no calibration in time");
        let l = out.recv_timeout(LINE).expect("a report");
        let v: Value = serde_json::from_str(&l).expect("JSON");
        if v["calibration"]["state"] == "calibrated" && !v["angles"].is_null() {
            break v;
        }
    };
    assert_eq!(calibrated["calibration"]["kind"], "T+N", "{calibrated}");
    compare_with_truth(&out, &sim_out);
    // Losses were counted on the boards and per sensor; duplicates and reorders were not loss.
    let v = &calibrated;
    let boards = v["link"]["boards"].as_array().expect("boards");
    assert!(boards.iter().all(|b| b["state"] == "live"), "{v}");
    assert!(
        boards.iter().any(|b| b["duplicates"].as_u64() > Some(0)),
        "{v}"
    );
    assert!(
        boards.iter().all(|b| b["rtt_ms"].is_number()),
        "PONGs came: {v}"
    );
    writeln!(stdin, "quit").expect("stdin");
    drop(monitor);
}

#[test]
fn ports_lists_the_boards_it_hears_on_a_udp_port() {
    let probe = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
    let port = probe.local_addr().expect("addr").port();
    drop(probe);
    let target = format!("127.0.0.1:{port}");
    let sim = spawn(&[
        "simulate",
        "--udp",
        &target,
        "--boards",
        "0/1,2",
        "--duration",
        "60",
    ]);
    let _sim = Reaper(sim);
    let o = Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args([
            "ports",
            "--udp",
            &format!("127.0.0.1:{port}"),
            "--listen",
            "2",
            "--json",
        ])
        .current_dir(std::env::temp_dir())
        .output()
        .expect("run ports");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let boards: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON line"))
        .collect();
    let ids: Vec<&Value> = boards.iter().map(|b| &b["sensors"]).collect();
    assert_eq!(boards.len(), 2, "{text}");
    assert!(ids.contains(&&serde_json::json!([0])) && ids.contains(&&serde_json::json!([1, 2])));
    assert!(
        boards.iter().all(|b| b["frames"].as_u64() > Some(50)),
        "{text}"
    );
}

#[test]
fn serial_only_flags_on_a_udp_port_are_refused() {
    for (extra, says) in [
        (&["--baud", "9600"][..], "--baud"),
        (&["--protocol", "text"][..], "--protocol text"),
        (&["--speed", "2"][..], "--speed"),
    ] {
        let mut a = vec![
            "monitor",
            "--headless",
            "--config",
            CONFIG,
            "--port",
            "udp://127.0.0.1:0",
        ];
        a.extend(extra);
        a.extend(["--duration", "0.5"]);
        let o = Command::new(env!("CARGO_BIN_EXE_armcap"))
            .args(&a)
            .output()
            .expect("run");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && e.contains(says), "{extra:?}: {e}");
    }
    let o = Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args([
            "monitor",
            "--headless",
            "--config",
            CONFIG,
            "--port",
            "udp://[::]:47800",
        ])
        .output()
        .expect("run");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("IPv4"), "{e}");
}
