//! The wireless part of the status: one object per board of a multi-board link (UDP, an
//! ESP-NOW dongle, extra serial ports), what the UDP socket took in and dropped, and the
//! dongle itself, inside `link` (`link.boards`, `link.udp`, `link.dongle`).
//!
//! Owns their JSON names and the making of them from the acquisition's
//! [`BoardsReport`]. Must not do I/O nor phrase anything for a screen.

use serde::Serialize;

use super::{round1_opt, round2, round2_opt, round6_opt};
use crate::acquisition::boards::{BoardReport, BoardsReport};
use crate::acquisition::intake::IntakeStats;
use crate::protocol::frame::{BoardLink, BoardStatus, ForwardVia};

/// One board.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BoardView {
    /// `192.168.1.23:47800`, `24:6f:28:aa:bb:cc`, `serial port 0`.
    pub name: String,
    /// `udp`, `espnow` or `serial`.
    pub via: &'static str,
    /// `live`, `stale`, `gone` or `moved`.
    pub state: &'static str,
    /// Its HELLO's firmware.
    pub firmware: Option<String>,
    /// Sensor ids it carries.
    pub sensors: Vec<u8>,
    /// Samples per second.
    #[serde(serialize_with = "round2")]
    pub rate_hz: f64,
    /// Frames received.
    pub frames: u64,
    /// Frames missing from its link sequence (lost datagrams' frames).
    pub lost_frames: u64,
    /// Frames received twice (dropped; not loss).
    pub duplicates: u64,
    /// Frames that arrived out of order (used; not loss).
    pub reordered: u64,
    /// Median delay from a sample's instant to its arrival, ms.
    #[serde(serialize_with = "round2_opt")]
    pub latency_ms: Option<f64>,
    /// Shortest recent PING/PONG round trip, ms.
    #[serde(serialize_with = "round2_opt")]
    pub rtt_ms: Option<f64>,
    /// Session time minus board time now, s.
    #[serde(serialize_with = "round6_opt")]
    pub offset_s: Option<f64>,
    /// How much faster the board's clock runs than the session clock, ppm.
    #[serde(serialize_with = "round1_opt")]
    pub drift_ppm: Option<f64>,
    /// Signal strength, dBm.
    pub rssi_dbm: Option<i8>,
    /// Battery, mV.
    pub battery_mv: Option<u16>,
    /// Restarts seen.
    pub reboots: u64,
    /// Seconds since the last restart.
    #[serde(serialize_with = "round1_opt")]
    pub since_reboot_s: Option<f64>,
    /// The address it came back from another one from.
    pub moved_from: Option<String>,
    /// Time since its last frame, ms.
    #[serde(serialize_with = "round1_opt")]
    pub age_ms: Option<f64>,
    /// Sensor ids another live board also sends.
    pub conflicts: Vec<u8>,
    /// Its samples ignored for a conflict.
    pub ignored_samples: u64,
    /// Its latest BOARD_STATUS.
    pub board_status: Option<BoardStatusView>,
}

/// A BOARD_STATUS.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BoardStatusView {
    /// `serial`, `udp`, `espnow`, `dongle` or the code.
    pub link: &'static str,
    /// Wi-Fi channel.
    pub channel: Option<u8>,
    /// Link recoveries since boot.
    pub reconnects: u16,
    /// Uptime, ms.
    pub uptime_ms: u32,
    /// Frames the board could not send since boot.
    pub dropped_frames: u32,
}

/// The dongle the boards come through.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DongleView {
    /// Its HELLO's firmware.
    pub firmware: Option<String>,
    /// Its clock against the session clock, ppm.
    #[serde(serialize_with = "round1_opt")]
    pub drift_ppm: Option<f64>,
    /// Shortest recent PING/PONG round trip, ms.
    #[serde(serialize_with = "round2_opt")]
    pub rtt_ms: Option<f64>,
    /// Its own BOARD_STATUS.
    pub board_status: Option<BoardStatusView>,
}

/// What the UDP socket took in and dropped.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct UdpView {
    /// The socket's address.
    pub bind: String,
    /// Datagrams received.
    pub datagrams: u64,
    /// Bytes received.
    pub bytes: u64,
    /// Datagrams passed on.
    pub accepted: u64,
    /// Frames passed on.
    pub frames: u64,
    /// Datagrams dropped, by reason.
    pub dropped: UdpDropped,
    /// Pieces of accepted datagrams that were not a frame.
    pub bad_frames: u64,
    /// Most datagrams ever queued for decoding.
    pub queue_max: u64,
    /// Queue capacity, datagrams.
    pub queue_capacity: u64,
    /// Senders heard in the last 5 s.
    pub senders: u64,
    /// The latest senders refused by the allow-list.
    pub rejected: Vec<String>,
}

/// Datagrams dropped, by reason.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct UdpDropped {
    /// Senders the allow-list does not name.
    pub not_allowed: u64,
    /// Longer than 1460 bytes.
    pub oversized: u64,
    /// Empty.
    pub empty: u64,
    /// No good frame in it.
    pub malformed: u64,
    /// Its last frame cut (counted; its good frames are used).
    pub truncated: u64,
    /// A good frame too long to wrap (counted; the rest is used).
    pub frame_too_long: u64,
    /// Over a sender's or the total frame budget.
    pub rate_limited: u64,
    /// The decoding queue was full.
    pub queue_full: u64,
    /// A new sender beyond the 64 tracked.
    pub too_many_senders: u64,
}

fn via_name(v: Option<ForwardVia>) -> &'static str {
    match v {
        Some(ForwardVia::HostUdp) => "udp",
        Some(ForwardVia::HostSerial) => "serial",
        Some(ForwardVia::Radio) => "espnow",
        _ => "other",
    }
}

fn status_view(s: &BoardStatus) -> BoardStatusView {
    BoardStatusView {
        link: match s.link {
            BoardLink::Serial => "serial",
            BoardLink::WifiUdp => "udp",
            BoardLink::EspNow => "espnow",
            BoardLink::Dongle => "dongle",
            BoardLink::Other(_) => "other",
        },
        channel: s.channel,
        reconnects: s.reconnects,
        uptime_ms: s.uptime_ms,
        dropped_frames: s.dropped_frames,
    }
}

fn board_view(b: &BoardReport) -> BoardView {
    BoardView {
        name: b.name.clone(),
        via: via_name(b.via),
        state: b.state.name(),
        firmware: b.firmware.clone(),
        sensors: b.sensors.clone(),
        rate_hz: b.rate_hz,
        frames: b.frames,
        lost_frames: b.lost_frames,
        duplicates: b.duplicates,
        reordered: b.reordered,
        latency_ms: b.latency_ms,
        rtt_ms: b.rtt_ms,
        offset_s: b.offset_s,
        drift_ppm: b.drift_ppm,
        rssi_dbm: b.rssi_dbm,
        battery_mv: b.battery_mv,
        reboots: b.reboots,
        since_reboot_s: b.since_reboot_s,
        moved_from: b.moved_from.clone(),
        age_ms: Some(b.age_s * 1e3),
        conflicts: b.conflicts.clone(),
        ignored_samples: b.ignored_samples,
        board_status: b.board_status.as_ref().map(status_view),
    }
}

fn udp_view(i: &IntakeStats) -> UdpView {
    UdpView {
        bind: i.bind.clone(),
        datagrams: i.datagrams,
        bytes: i.bytes,
        accepted: i.accepted,
        frames: i.frames,
        dropped: UdpDropped {
            not_allowed: i.not_allowed,
            oversized: i.oversized,
            empty: i.empty,
            malformed: i.malformed,
            truncated: i.truncated,
            frame_too_long: i.frame_too_long,
            rate_limited: i.rate_limited,
            queue_full: i.queue_full,
            too_many_senders: i.too_many_senders,
        },
        bad_frames: i.bad_frames,
        queue_max: i.queue_max,
        queue_capacity: i.queue_capacity,
        senders: i.senders,
        rejected: i.rejected.clone(),
    }
}

/// The boards, the UDP socket and the dongle of `r` (all empty for a single device).
pub fn views(r: Option<&BoardsReport>) -> (Vec<BoardView>, Option<UdpView>, Option<DongleView>) {
    let Some(r) = r else {
        return (Vec::new(), None, None);
    };
    let dongle = r.receiver.as_ref().map(|d| DongleView {
        firmware: d.firmware.clone(),
        drift_ppm: d.drift_ppm,
        rtt_ms: d.rtt_ms,
        board_status: d.board_status.as_ref().map(status_view),
    });
    (
        r.boards.iter().map(board_view).collect(),
        r.intake.as_ref().map(udp_view),
        dongle,
    )
}
