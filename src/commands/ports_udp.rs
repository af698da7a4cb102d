//! `armcap ports --udp ADDR:PORT [--listen S]`: listen on a UDP port for a while and list the
//! wireless boards heard there (address, sensors, firmware, rate, loss, round trip, clock
//! drift, RSSI, battery), marking those the configuration's `[source] allow` would refuse.
//!
//! Owns the listing; the socket, the decoding and the per-board figures are the monitor's own
//! ([`UdpConnector`], [`ChunkDecoder`]'s board layer). Must not keep the port: it is closed
//! when the listing is printed.

use std::time::Instant;

use anyhow::Context;

use crate::acquisition::allow::AllowList;
use crate::acquisition::boards::BoardReport;
use crate::acquisition::intake::IntakeStats;
use crate::acquisition::udp::{UdpConnector, parse_udp_addr};
use crate::acquisition::{ChunkDecoder, Connector};
use crate::protocol::frame::FrameDecoder;

/// How long `--udp` listens without `--listen`, s.
pub const DEFAULT_LISTEN_S: f64 = 2.0;
/// Read buffer, bytes.
const READ_BUF: usize = 8192;

/// One board as listed.
#[derive(Clone, Debug, serde::Serialize)]
pub struct HeardBoard {
    /// Its address.
    pub address: String,
    /// Sensor ids.
    pub sensors: Vec<u8>,
    /// HELLO firmware.
    pub firmware: Option<String>,
    /// Samples per second.
    pub rate_hz: f64,
    /// Frames received.
    pub frames: u64,
    /// Frames lost (link sequence gaps).
    pub lost_frames: u64,
    /// Shortest PING/PONG round trip, ms.
    pub rtt_ms: Option<f64>,
    /// Clock drift against this computer, ppm.
    pub drift_ppm: Option<f64>,
    /// RSSI, dBm.
    pub rssi_dbm: Option<i8>,
    /// Battery, mV.
    pub battery_mv: Option<u16>,
    /// The configuration's `[source] allow` takes it.
    pub allowed: bool,
}

fn heard(b: &BoardReport, allow: &AllowList) -> HeardBoard {
    let allowed = b
        .name
        .parse()
        .map_or(allow.is_empty(), |a| allow.allows_udp(a));
    HeardBoard {
        address: b.name.clone(),
        sensors: b.sensors.clone(),
        firmware: b.firmware.clone(),
        rate_hz: b.rate_hz,
        frames: b.frames,
        lost_frames: b.lost_frames,
        rtt_ms: b.rtt_ms,
        drift_ppm: b.drift_ppm,
        rssi_dbm: b.rssi_dbm,
        battery_mv: b.battery_mv,
        allowed,
    }
}

/// The line of one board.
fn format_board(b: &HeardBoard) -> String {
    let ids: Vec<String> = b.sensors.iter().map(u8::to_string).collect();
    let mut s = format!(
        "{}  sensors {}  {}  {:.0} Hz  {} frames, {} lost",
        b.address,
        if ids.is_empty() {
            "—".into()
        } else {
            ids.join(",")
        },
        b.firmware.as_deref().unwrap_or("(no HELLO yet)"),
        b.rate_hz,
        b.frames,
        b.lost_frames
    );
    if let Some(r) = b.rtt_ms {
        s += &format!("  rtt {r:.1} ms");
    }
    if let Some(d) = b.drift_ppm {
        s += &format!("  clock {d:+.0} ppm");
    }
    if let Some(r) = b.rssi_dbm {
        s += &format!("  {r} dBm");
    }
    if let Some(v) = b.battery_mv {
        s += &format!("  {:.2} V", f64::from(v) / 1e3);
    }
    if !b.allowed {
        s += "  (not in [source] allow: the monitor would drop it)";
    }
    s
}

fn summary(bind: &str, boards: usize, listen_s: f64, i: Option<&IntakeStats>) -> String {
    let (datagrams, dropped) = i.map_or((0, 0), |i| {
        let d = i.oversized + i.empty + i.malformed + i.rate_limited + i.queue_full;
        (i.datagrams, d + i.too_many_senders)
    });
    format!(
        "udp://{bind}: {boards} board(s) in {listen_s:.1} s ({datagrams} datagrams, {dropped} \
         not frames)"
    )
}

/// Listen on `addr` for `listen_s` (default [`DEFAULT_LISTEN_S`]) and print what was heard.
pub fn run(addr: &str, listen_s: Option<f64>, json: bool) -> anyhow::Result<()> {
    let bind = parse_udp_addr(addr.strip_prefix("udp://").unwrap_or(addr))
        .map_err(|e| anyhow::anyhow!("--udp {e}"))?;
    let listen_s = listen_s.unwrap_or(DEFAULT_LISTEN_S);
    let cfg = crate::config::load_layered(&crate::config::config_files(None))?;
    let allow =
        AllowList::parse(&cfg.source.allow).map_err(|e| anyhow::anyhow!("source.allow: {e}"))?;
    let epoch = Instant::now();
    let mut connector = UdpConnector::new(bind, AllowList::default(), epoch);
    let conn = connector
        .connect()
        .with_context(|| format!("listening on udp://{bind}"))?;
    let mut source = conn.source;
    let mut chunks = ChunkDecoder::with_boards(
        Box::new(|| Box::new(FrameDecoder::new())),
        crate::acquisition::boards::BoardSettings::default(),
    );
    let (mut buf, mut out, mut due) = (vec![0u8; READ_BUF], Vec::new(), Vec::new());
    let until = crate::cli::values::deadline(epoch, listen_s);
    while Instant::now() < until {
        let n = source
            .read(&mut buf)
            .map_err(|e| anyhow::anyhow!("udp://{bind}: {e}"))?;
        let now = epoch.elapsed().as_secs_f64();
        if n > 0 {
            chunks.feed(now, &buf[..n], &mut out);
            out.clear();
        }
        due.clear();
        chunks.outgoing(now, &mut due);
        if !due.is_empty() {
            let _ = source.write(&due); // PINGs: the round trips listed
        }
    }
    let now = epoch.elapsed().as_secs_f64();
    let boards: Vec<HeardBoard> = chunks
        .boards(now)
        .map(|r| r.boards.iter().map(|b| heard(b, &allow)).collect())
        .unwrap_or_default();
    let intake = source.intake();
    if json {
        for b in &boards {
            println!("{}", serde_json::to_string(b).context("encoding JSON")?);
        }
        return Ok(());
    }
    println!(
        "{}",
        summary(
            &conn.path.replace("udp://", ""),
            boards.len(),
            listen_s,
            intake.as_ref()
        )
    );
    for b in &boards {
        println!("  {}", format_board(b));
    }
    if boards.is_empty() {
        println!(
            "  nothing heard: is a board sending to this computer's address and port {}? \
             (firewall: sudo ufw allow {}/udp; see firmware/README.md)",
            bind.port(),
            bind.port()
        );
    }
    Ok(())
}
