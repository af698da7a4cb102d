//! `armcap simulate`: the simulated subject's wire bytes, in real time, on a pseudo-terminal
//! (`--pty`), on stdout, or as wireless boards on UDP (`--udp`, [`udp`]), so
//! the real serial and UDP paths can be exercised without hardware.
//!
//! Owns pacing and the pty's lifetime; the bytes come from [`crate::sim::Simulator`]. Must not
//! decode anything: whoever opens the pty does that, exactly as with a board.

use std::io::Write;
pub mod udp;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use anyhow::Context;

use crate::protocol::frame::decode_cues;
use crate::sim::{Cue, Faults, SimSettings, Simulator};

/// Pacing step: bytes are produced and written every this long.
const TICK: Duration = Duration::from_millis(5);
/// How long one write to the pty may block before we try again next tick (nobody reading).
const WRITE_TIMEOUT: Duration = Duration::from_millis(20);
/// Unsent bytes kept while nobody reads; beyond this whole frames are dropped, as a board does.
const BACKLOG_CAP: usize = 16 * 1024;
/// Read timeout of the cue reader (it only waits for the host).
const CUE_READ_TIMEOUT: Duration = Duration::from_millis(200);

/// Flags of `armcap simulate`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct SimulateArgs {
    /// Create a pseudo-terminal, print its path on the first stdout line and stream there.
    #[arg(long)]
    pub pty: bool,
    /// Per-sensor sample rate, Hz (1..2000).
    #[arg(long, value_name = "HZ", default_value_t = 100.0, value_parser = crate::cli::values::sim_rate_hz)]
    pub rate: f64,
    /// Injected faults as probabilities per frame, e.g. `garbage=0.01,drop=0.005,corrupt=0.01,zero_quat=0.002`.
    #[arg(long, value_name = "LIST")]
    pub faults: Option<String>,
    /// Seed for mountings, headings, noise and faults.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// The subject's arms: right (three boards), left (the mirror image) or both (five boards on
    /// one Due behind its multiplexer, ids 0–4 as the built-in five-sensor map: torso, right
    /// upper arm, right forearm, left upper arm, left forearm).
    #[arg(long, value_enum, default_value_t = crate::kinematics::Arms::Right)]
    pub arms: crate::kinematics::Arms,
    /// Quaternion-only frames (no raw accelerometer/gyroscope/magnetometer fields).
    #[arg(long)]
    pub quat_only: bool,
    /// Stop after this many seconds, 0..1e7 (default: until Ctrl-C / SIGTERM).
    #[arg(long, value_name = "SECONDS", value_parser = crate::cli::values::duration_s)]
    pub duration: Option<f64>,
    /// Stream as wireless boards: UDP datagrams of whole frames to the monitor at ADDR:PORT
    /// (`armcap --port udp://ADDR:PORT`), each board from its own socket.
    #[arg(long, value_name = "ADDR:PORT")]
    pub udp: Option<String>,
    /// With --udp: the sensor ids of each board, boards separated by `/` (default `0/1/2`: one
    /// board per sensor; `0/1,2`: a torso board and an arm board).
    #[arg(long, value_name = "IDS/IDS/…")]
    pub boards: Option<String>,
    /// With --udp: probability a datagram is lost, 0..1.
    #[arg(long, value_name = "P", value_parser = crate::cli::values::probability)]
    pub loss: Option<f64>,
    /// With --udp: probability a datagram arrives twice, 0..1.
    #[arg(long, value_name = "P", value_parser = crate::cli::values::probability)]
    pub duplicate: Option<f64>,
    /// With --udp: probability a datagram is overtaken by the next one, 0..1.
    #[arg(long, value_name = "P", value_parser = crate::cli::values::probability)]
    pub reorder: Option<f64>,
    /// With --udp: every datagram is delayed by 0..MS, uniformly (0..1000).
    #[arg(long, value_name = "MS", value_parser = crate::cli::values::jitter_ms)]
    pub jitter_ms: Option<f64>,
    /// With --udp: each board's clock skew, ppm, comma-separated (e.g. `100,-100`; −1000..1000).
    #[arg(long, value_name = "PPM,…", value_parser = crate::cli::values::skews_ppm)]
    pub skew_ppm: Option<crate::cli::values::Skews>,
    /// With --udp: board BOARD (0, 1, …) reboots at SECONDS: silent for 0.5 s, then HELLO,
    /// clock and sequences from zero.
    #[arg(long, value_name = "BOARD@SECONDS", value_parser = crate::cli::values::reboot_at)]
    pub reboot: Option<(usize, f64)>,
    /// With --udp: print the subject's true angles on stdout, 20 lines a second
    /// (`truth SIM_TIME PLANE ELEVATION ROTATION ELBOW FOREARM`, s and °).
    #[arg(long)]
    pub truth: bool,
}

impl SimulateArgs {
    /// The flags that mean something only with `--udp`, by name, if given.
    fn udp_only_flag(&self) -> Option<&'static str> {
        [
            (self.boards.is_some(), "--boards"),
            (self.loss.is_some(), "--loss"),
            (self.duplicate.is_some(), "--duplicate"),
            (self.reorder.is_some(), "--reorder"),
            (self.jitter_ms.is_some(), "--jitter-ms"),
            (self.skew_ppm.is_some(), "--skew-ppm"),
            (self.reboot.is_some(), "--reboot"),
            (self.truth, "--truth"),
        ]
        .into_iter()
        .find_map(|(set, flag)| set.then_some(flag))
    }
}

/// Parse `key=probability` pairs separated by commas.
pub fn parse_faults(spec: &str) -> anyhow::Result<Faults> {
    let mut f = Faults::default();
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (key, value) = item
            .split_once('=')
            .with_context(|| format!("--faults: `{item}` is not key=probability"))?;
        let p: f64 = value
            .trim()
            .parse()
            .with_context(|| format!("--faults: `{value}` is not a number"))?;
        anyhow::ensure!(
            (0.0..=1.0).contains(&p),
            "--faults: {key}={p} is not in 0..1"
        );
        let slot = match key.trim() {
            "garbage" => &mut f.garbage,
            "drop" => &mut f.drop,
            "corrupt" => &mut f.corrupt,
            "zero_quat" => &mut f.zero_quat,
            other => anyhow::bail!(
                "--faults: unknown fault `{other}` (garbage, drop, corrupt, zero_quat)"
            ),
        };
        *slot = p;
    }
    Ok(f)
}

/// The simulator settings these flags ask for.
pub fn sim_settings(args: &SimulateArgs) -> anyhow::Result<SimSettings> {
    anyhow::ensure!(
        args.rate.is_finite() && args.rate > 0.0,
        "--rate must be a positive number of Hz"
    );
    Ok(SimSettings {
        rate_hz: args.rate,
        seed: args.seed,
        raw: !args.quat_only,
        left: args.arms == crate::kinematics::Arms::Left,
        both_arms: args.arms == crate::kinematics::Arms::Both,
        faults: args
            .faults
            .as_deref()
            .map(parse_faults)
            .transpose()?
            .unwrap_or_default(),
        ..SimSettings::default()
    })
}

/// Run `armcap simulate`.
pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    let udp = match &args.udp {
        Some(a) => Some(
            crate::acquisition::udp::parse_udp_addr(a).map_err(|e| anyhow::anyhow!("--udp {e}"))?,
        ),
        None => None,
    };
    match (&udp, args.udp_only_flag()) {
        (None, Some(flag)) => anyhow::bail!("{flag} shapes the wireless boards of --udp"),
        (Some(_), _) if args.pty => anyhow::bail!("--pty and --udp: one or the other"),
        (Some(_), _) if args.faults.is_some() => anyhow::bail!(
            "--faults damages a serial byte stream; on --udp use --loss, --duplicate, --reorder \
             and --jitter-ms"
        ),
        _ => {}
    }
    let sim = Simulator::new(sim_settings(&args)?);
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).context("installing signal handler")?;
    }
    if let Some(target) = udp {
        if target.ip().is_unspecified() {
            anyhow::bail!("--udp {target}: send to the monitor's address, e.g. 127.0.0.1:47800");
        }
        return udp::run(&args, target, &stop);
    }
    if !args.pty {
        crate::term::refuse_binary_on_terminal()?;
        let stdout = std::io::stdout();
        let mut out = stdout.lock();
        return stream(sim, args.duration, &stop, None, |b| {
            out.write_all(b).map(|()| b.len())
        });
    }
    let (mut master, slave) = serialport::TTYPort::pair().context("creating a pseudo-terminal")?;
    let path = serialport::SerialPort::name(&slave).context("pseudo-terminal has no path")?;
    serialport::SerialPort::set_timeout(&mut master, WRITE_TIMEOUT)
        .context("setting the pty write timeout")?;
    println!("{path}");
    std::io::stdout().flush().context("writing to stdout")?;
    eprintln!("armcap: streaming the simulator on {path} (Ctrl-C to stop)");
    let cues = spawn_cue_reader(&master)?;
    // `slave` stays open so the path exists even while no reader has it open.
    let result = stream(sim, args.duration, &stop, Some(&cues), |b| {
        write_dropping(&mut master, b)
    });
    drop(slave);
    result
}

/// Read what the host writes (CUE frames of a guided calibration: the simulated subject follows
/// them, as over the built-in source) on a thread of its own.
fn spawn_cue_reader(master: &serialport::TTYPort) -> anyhow::Result<Receiver<Option<Cue>>> {
    let mut reader = master
        .try_clone_native()
        .context("cloning the pty for reading")?;
    serialport::SerialPort::set_timeout(&mut reader, CUE_READ_TIMEOUT)
        .context("pty read timeout")?;
    let (tx, rx) = channel();
    std::thread::Builder::new()
        .name("armcap-sim-cues".into())
        .spawn(move || {
            let mut buf = [0u8; 256];
            let mut pending = Vec::new();
            loop {
                match std::io::Read::read(&mut reader, &mut buf) {
                    Ok(n) => pending.extend_from_slice(&buf[..n]),
                    Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
                    Err(_) => return,
                }
                // Decode whole frames only; keep a partial one for the next read.
                let Some(end) = pending.iter().rposition(|b| *b == 0) else {
                    continue;
                };
                for cue in decode_cues(&pending[..=end]) {
                    if tx.send(cue).is_err() {
                        return;
                    }
                }
                pending.drain(..=end);
            }
        })
        .context("starting the cue reader")?;
    Ok(rx)
}

/// Write what the pty takes within the timeout (a full pty means nobody is reading). Returns
/// the bytes accepted; the caller keeps the rest.
fn write_dropping(master: &mut serialport::TTYPort, bytes: &[u8]) -> std::io::Result<usize> {
    let mut done = 0;
    while done < bytes.len() {
        match master.write(&bytes[done..]) {
            Ok(0) => break,
            Ok(n) => done += n,
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => break,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(done)
}

/// Drop the backlog beyond `cap`, but only whole frames: a frame already partly written is
/// completed first, so the reader never sees two frames glued together. Returns bytes dropped.
fn trim_backlog(pending: &mut Vec<u8>, in_flight: bool, cap: usize) -> usize {
    if pending.len() <= cap {
        return 0;
    }
    let keep = if in_flight {
        pending
            .iter()
            .position(|&b| b == 0)
            .map_or(pending.len(), |i| i + 1)
    } else {
        0
    };
    let dropped = pending.len() - keep;
    pending.truncate(keep);
    dropped
}

/// Pace the simulator in real time and hand its bytes to `sink` until stopped.
fn stream(
    mut sim: Simulator,
    duration_s: Option<f64>,
    stop: &AtomicBool,
    cues: Option<&Receiver<Option<Cue>>>,
    mut sink: impl FnMut(&[u8]) -> std::io::Result<usize>,
) -> anyhow::Result<()> {
    let start = Instant::now();
    let mut pending = Vec::new();
    let (mut sent, mut dropped, mut last_byte) = (0u64, 0u64, 0u8);
    while !stop.load(Ordering::Relaxed) {
        let now_s = start.elapsed().as_secs_f64();
        for cue in cues.into_iter().flat_map(Receiver::try_iter) {
            sim.cue(sim.time_s(), cue);
        }
        let end_s = duration_s.map_or(now_s, |d| now_s.min(d));
        sim.advance(end_s - sim.time_s(), &mut pending);
        if !pending.is_empty() {
            let n = sink(&pending).context("writing simulated bytes")?;
            if n > 0 {
                last_byte = pending[n - 1];
            }
            pending.drain(..n);
            sent += n as u64;
            let cut = trim_backlog(&mut pending, last_byte != 0, BACKLOG_CAP) as u64;
            if cut > 0 && dropped == 0 {
                eprintln!(
                    "armcap: nobody is reading: dropping whole frames beyond {} KiB held back",
                    BACKLOG_CAP / 1024
                );
            }
            dropped += cut;
        }
        if duration_s.is_some_and(|d| now_s >= d) {
            break;
        }
        std::thread::sleep(TICK);
    }
    eprintln!("armcap: simulator sent {sent} bytes, dropped {dropped} (no reader)");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_parse_and_reject_nonsense() {
        let f = parse_faults("garbage=0.01, drop=0.5,corrupt=0,zero_quat=1").expect("valid");
        assert_eq!(
            (f.garbage, f.drop, f.corrupt, f.zero_quat),
            (0.01, 0.5, 0.0, 1.0)
        );
        for bad in ["nope=0.1", "drop", "drop=x", "drop=1.5"] {
            assert!(parse_faults(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn backlog_drops_only_whole_frames() {
        let mut p = vec![5, 6, 0, 1, 2, 0, 3, 0];
        assert_eq!(trim_backlog(&mut p, true, 4), 5);
        assert_eq!(p, [5, 6, 0]);
        let mut p = vec![1, 2, 0, 3, 0];
        assert_eq!(trim_backlog(&mut p, false, 4), 5);
        assert!(p.is_empty());
        let mut p = vec![1, 0];
        assert_eq!(trim_backlog(&mut p, true, 4), 0);
    }

    #[test]
    fn stream_paces_to_the_duration() {
        let settings = SimSettings {
            rate_hz: 200.0,
            ..SimSettings::default()
        };
        let mut bytes = Vec::new();
        let stop = AtomicBool::new(false);
        stream(Simulator::new(settings), Some(0.05), &stop, None, |b| {
            bytes.extend_from_slice(b);
            Ok(b.len())
        })
        .expect("stream");
        let mut d = crate::protocol::frame::FrameDecoder::new();
        let mut out = Vec::new();
        crate::protocol::Decoder::feed(&mut d, &bytes, &mut out);
        let samples = out
            .iter()
            .filter(|m| matches!(m, crate::protocol::Message::Sample(_)))
            .count();
        // 3 sensors × 200 Hz × 0.05 s = 30 samples, whatever the scheduler did.
        assert!((29..=31).contains(&samples), "{samples}");
    }
}
