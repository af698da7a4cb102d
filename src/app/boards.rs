//! The wireless boards as the screen shows them: one row per board (address, state, sensors,
//! rate, loss, round trip, clock drift, RSSI, battery, what happened to it), the sensor-id
//! conflicts as sentences and what the UDP socket dropped.
//!
//! Owns the translation of the status's `link.boards` / `link.udp` into words. Must not read
//! the engine any other way nor draw.

use super::App;
use crate::engine::status::{BoardView, Status};

/// One board's row.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoardRow {
    /// `192.168.1.23:47800`, a MAC.
    pub name: String,
    /// `live`, `stale`, `gone`, `moved`.
    pub state: String,
    /// `1,2`.
    pub sensors: String,
    /// Samples per second.
    pub rate_hz: f64,
    /// Frames lost, and received (for the percentage).
    pub lost_frames: u64,
    /// Frames received.
    pub frames: u64,
    /// Shortest PING/PONG round trip, ms.
    pub rtt_ms: Option<f64>,
    /// Median delay from a sample's instant to its arrival, ms.
    pub latency_ms: Option<f64>,
    /// Clock drift against the session clock, ppm.
    pub drift_ppm: Option<f64>,
    /// Clock offset, session minus board time, s.
    pub offset_s: Option<f64>,
    /// RSSI, dBm.
    pub rssi_dbm: Option<i8>,
    /// Battery, mV.
    pub battery_mv: Option<u16>,
    /// What to know about it: a conflict, a restart, a move.
    pub note: Option<String>,
    /// The note is a problem (a conflict).
    pub bad: bool,
}

/// The boards pane's content.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoardsView {
    /// One row per board.
    pub rows: Vec<BoardRow>,
    /// Sensor ids sent by two boards, as sentences.
    pub conflicts: Vec<String>,
    /// Datagrams the UDP socket dropped, and how many of them came from senders the allow-list
    /// refuses.
    pub udp_dropped: Option<(u64, u64)>,
}

/// Restarts older than this are no longer mentioned, s.
const REBOOT_NOTE_S: f64 = 30.0;

fn note(b: &BoardView) -> (Option<String>, bool) {
    if !b.conflicts.is_empty() {
        let ids: Vec<String> = b.conflicts.iter().map(u8::to_string).collect();
        let what = if b.ignored_samples > 0 {
            "ignored"
        } else {
            "used"
        };
        return (
            Some(format!("id {} on 2 boards ({what})", ids.join(","))),
            true,
        );
    }
    if let Some(from) = &b.moved_from {
        return (Some(format!("moved from {from}")), false);
    }
    match b.since_reboot_s {
        Some(s) if s < REBOOT_NOTE_S => (Some(format!("restarted {s:.0} s ago")), false),
        _ if b.reboots > 0 => (Some(format!("{} restart(s)", b.reboots)), false),
        _ => (None, false),
    }
}

fn row(b: &BoardView) -> BoardRow {
    let (note, bad) = note(b);
    BoardRow {
        name: b.name.clone(),
        state: b.state.into(),
        sensors: b
            .sensors
            .iter()
            .map(u8::to_string)
            .collect::<Vec<_>>()
            .join(","),
        rate_hz: b.rate_hz,
        lost_frames: b.lost_frames,
        frames: b.frames,
        rtt_ms: b.rtt_ms,
        latency_ms: b.latency_ms,
        drift_ppm: b.drift_ppm,
        offset_s: b.offset_s,
        rssi_dbm: b.rssi_dbm,
        battery_mv: b.battery_mv,
        note,
        bad,
    }
}

impl App {
    /// The boards pane from the status.
    pub(super) fn refresh_boards(&mut self, s: &Status) {
        let conflicts = s
            .warnings
            .iter()
            .filter(|w| w.contains("is sent by two boards"))
            .cloned()
            .collect();
        self.boards = BoardsView {
            rows: s.link.boards.iter().map(row).collect(),
            conflicts,
            udp_dropped: s.link.udp.as_ref().map(|u| {
                let d = &u.dropped;
                let all = d.not_allowed
                    + d.oversized
                    + d.empty
                    + d.malformed
                    + d.rate_limited
                    + d.queue_full
                    + d.too_many_senders;
                (all, d.not_allowed)
            }),
        };
    }
}
