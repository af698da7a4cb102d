//! What the UDP intake reports: the cumulative counts of what its socket took in and dropped,
//! carried up through [`super::Source`], the boards report and the status.
//!
//! Owns only that report, so the source trait ([`super::source`]), the board layer and the
//! socket ([`super::udp`]) share it without importing each other for it. Must not count
//! anything itself (the socket's receive thread does) nor know sockets.

/// What the UDP intake took in and dropped, cumulative.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct IntakeStats {
    /// The socket's local address.
    pub bind: String,
    /// Datagrams received.
    pub datagrams: u64,
    /// Bytes received.
    pub bytes: u64,
    /// Datagrams passed on (at least one good frame).
    pub accepted: u64,
    /// Frames passed on.
    pub frames: u64,
    /// Datagrams from senders the allow-list does not name (or not IPv4).
    pub not_allowed: u64,
    /// Datagrams longer than [`MAX_DATAGRAM`](super::udp::MAX_DATAGRAM).
    pub oversized: u64,
    /// Empty datagrams.
    pub empty: u64,
    /// Datagrams without one good frame (random bytes, damaged frames).
    pub malformed: u64,
    /// Datagrams whose last frame was cut (no final 0x00).
    pub truncated: u64,
    /// Pieces between delimiters that were not a good frame (COBS, length, CRC, version).
    pub bad_frames: u64,
    /// Good frames too long to wrap (more than 235 decoded bytes).
    pub frame_too_long: u64,
    /// Datagrams over a sender's or the total frame budget.
    pub rate_limited: u64,
    /// Datagrams dropped because the queue to the acquisition thread was full.
    pub queue_full: u64,
    /// Datagrams from new senders beyond [`MAX_SENDERS`](super::udp::MAX_SENDERS).
    pub too_many_senders: u64,
    /// Most datagrams ever waiting in the queue.
    pub queue_max: u64,
    /// The queue's capacity, datagrams.
    pub queue_capacity: u64,
    /// Senders heard within [`SENDER_LIVE_S`](super::udp::SENDER_LIVE_S).
    pub senders: u64,
    /// The latest senders refused by the allow-list.
    pub rejected: Vec<String>,
}
