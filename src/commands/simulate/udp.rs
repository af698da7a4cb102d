//! `armcap simulate --udp ADDR:PORT`: the simulated subject as wireless boards, in real time,
//! each board on its own UDP socket sending datagrams of whole frames to the monitor, through
//! the network model (loss, duplication, reordering, jitter), answering PING with PONG and
//! following the monitor's calibration cues sent back to its address.
//!
//! Owns the sockets and the pacing; the boards and the network are [`SimBoards`]'. Must not
//! decode beyond what a board does with host commands.

use std::net::{SocketAddrV4, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;

use super::SimulateArgs;
use crate::sim::boards::{BoardsSettings, Datagram, NetFaults, SimBoards, parse_groups};

/// Pacing step.
const TICK: Duration = Duration::from_millis(2);
/// Receive buffer for host → board datagrams.
const RECV_BUF: usize = 2048;
/// Milliseconds per second.
const MS_PER_S: f64 = 1e3;
/// Interval of the `--truth` lines, s.
const TRUTH_PERIOD_S: f64 = 0.05;

/// The boards and network the flags ask for.
pub fn boards_settings(args: &SimulateArgs) -> anyhow::Result<BoardsSettings> {
    let every = match args.arms {
        crate::kinematics::Arms::Both => "0/1/2/3/4",
        _ => "0/1/2",
    };
    let groups = parse_groups(args.boards.as_deref().unwrap_or(every))
        .map_err(|e| anyhow::anyhow!("--boards {e}"))?;
    if let Some((b, _)) = args.reboot
        && b >= groups.len()
    {
        anyhow::bail!("--reboot {b}@…: there are boards 0..{}", groups.len() - 1);
    }
    if let Some(s) = &args.skew_ppm
        && s.0.len() > groups.len()
    {
        anyhow::bail!(
            "--skew-ppm gives {} skews for {} boards",
            s.0.len(),
            groups.len()
        );
    }
    Ok(BoardsSettings {
        groups,
        skew_ppm: args.skew_ppm.clone().unwrap_or_default().0,
        reboot: args.reboot,
        net: NetFaults {
            loss: args.loss.unwrap_or(0.0),
            duplicate: args.duplicate.unwrap_or(0.0),
            reorder: args.reorder.unwrap_or(0.0),
            jitter_s: args.jitter_ms.unwrap_or(0.0) / MS_PER_S,
        },
        seed: args.seed,
    })
}

/// Run the boards until `--duration` or a signal, sending to `target`.
pub fn run(args: &SimulateArgs, target: SocketAddrV4, stop: &AtomicBool) -> anyhow::Result<()> {
    let settings = boards_settings(args)?;
    let mut boards = SimBoards::new(super::sim_settings(args)?, &settings);
    let sockets = (0..boards.len())
        .map(|i| {
            let s = UdpSocket::bind("0.0.0.0:0").context("opening a board's UDP socket")?;
            s.set_nonblocking(true).context("UDP socket")?;
            let local = s.local_addr().context("UDP socket")?;
            let ids: Vec<String> = boards.ids(i).iter().map(u8::to_string).collect();
            let (boot_us, skew) = boards.clock(i).unwrap_or_default();
            println!(
                "board {i} {} sensors {} boot_us {boot_us} skew_ppm {skew}",
                local.port(),
                ids.join(",")
            );
            Ok(s)
        })
        .collect::<anyhow::Result<Vec<UdpSocket>>>()?;
    use std::io::Write as _;
    std::io::stdout().flush().context("writing to stdout")?;
    eprintln!(
        "armcap: {} simulated boards sending to udp://{target} (Ctrl-C to stop)",
        sockets.len()
    );
    let start = Instant::now();
    let mut in_flight: Vec<Datagram> = Vec::new();
    let mut buf = vec![0u8; RECV_BUF];
    let (mut sent, mut failed) = (0u64, 0u64);
    let mut next_truth_s = 0.0;
    while !stop.load(Ordering::Relaxed) {
        let now_s = start.elapsed().as_secs_f64();
        let end_s = args.duration.map_or(now_s, |d| now_s.min(d));
        boards.advance(end_s - boards.time_s(), &mut in_flight);
        if args.truth && boards.time_s() >= next_truth_s {
            next_truth_s = boards.time_s() + TRUTH_PERIOD_S;
            let t = boards.time_s();
            let a = boards.sim().truth_at(t).angles.values();
            println!(
                "truth {t:.6} {:.3} {:.3} {:.3} {:.3} {:.3}",
                a[0], a[1], a[2], a[3], a[4]
            );
        }
        for (i, s) in sockets.iter().enumerate() {
            while let Ok((n, _)) = s.recv_from(&mut buf) {
                boards.receive(i, &buf[..n.min(buf.len())], &mut in_flight);
            }
        }
        in_flight.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        let due = in_flight.partition_point(|d| d.at_s <= now_s);
        for d in in_flight.drain(..due) {
            match sockets.get(d.board).map(|s| s.send_to(&d.bytes, target)) {
                Some(Ok(_)) => sent += 1,
                // Nobody listening yet (ICMP port unreachable) or a full buffer: a lost datagram.
                _ => failed += 1,
            }
        }
        if args.duration.is_some_and(|d| now_s >= d) {
            break;
        }
        std::thread::sleep(TICK);
    }
    eprintln!("armcap: simulated boards sent {sent} datagrams ({failed} not sent)");
    Ok(())
}
