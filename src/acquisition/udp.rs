//! Wireless boards on UDP: a socket that takes datagrams of whole frames (the same COBS frames,
//! each ending in 0x00, as on serial), and the [`Source`] the acquisition thread reads them from.
//!
//! Owns the socket, its receive thread (`armcap-udp`) and everything that keeps bad input out
//! before it costs anything: the allow-list, datagram size, frames that do not check, a frame
//! budget per sender and in total, a bounded queue (a flood is counted and dropped, never
//! buffered without bound). Each accepted frame leaves wrapped in a layout-2 FORWARD envelope
//! (`via` = UDP, the sender's IPv4 address and port as its tag, the arrival time in session µs),
//! so the acquisition thread, the recorder (`raw.bin`), replay and export all see one byte
//! stream that says which board sent what when; the board layer ([`super::boards`]) routes it.
//! Host → board frames go to a board's source address: a SEND_TO to its tag, or any plain frame
//! to every board heard. Must not decode further than checking a frame, nor know the engine.

use std::collections::HashMap;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};

use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::allow::AllowList;
use super::clock_fit::stamp_of_session_s;
use super::intake::IntakeStats;
use super::source::{Connection, Connector, LinkError, OpenError, Source};
use crate::protocol::frame::{
    BoardTag, ForwardVia, MAX_HOST_FORWARDED_FRAME, PROTO_V1, cobs_encode, decode_frame_into,
    encode_host_forward, msg,
};

/// How a UDP port is written where a serial path could be: `udp://ADDR:PORT`.
pub const UDP_SCHEME: &str = "udp://";
/// The boards' default port (firmware `HOST_PORT`).
pub const DEFAULT_UDP_PORT: u16 = 47800;
/// Largest datagram a board sends (firmware `UDP_MAX_DATAGRAM`), bytes; longer is refused.
pub const MAX_DATAGRAM: usize = 1460;
/// Datagrams waiting for the acquisition thread at most; beyond, new ones are dropped.
pub const QUEUE_DATAGRAMS: usize = 512;
/// Senders tracked at most (a spoofed flood from many addresses cannot grow the table).
pub const MAX_SENDERS: usize = 64;
/// Frames per second one sender may send (a board with five sensors at 200 Hz sends ~1 000).
pub const SENDER_FRAMES_PER_S: f64 = 5_000.0;
/// Frames per second taken in from all senders together.
pub const TOTAL_FRAMES_PER_S: f64 = 20_000.0;
/// A sender's budget holds this many seconds of its rate (bursts).
const BURST_S: f64 = 0.5;
/// A sender heard within this long gets host → board frames, s.
pub const SENDER_LIVE_S: f64 = 5.0;
/// Receive buffer: larger than any UDP payload, so an oversized datagram is seen whole.
const RECV_BUF: usize = 65_536;
/// How long the receive thread blocks before it looks at its stop flag.
const RECV_TIMEOUT: Duration = Duration::from_millis(50);
/// Senders refused by the allow-list remembered for the report.
const REJECTED_KEPT: usize = 8;
/// Kernel receive buffer asked for, bytes (absorbs bursts while the thread is descheduled).
const SOCKET_RCVBUF: usize = 1 << 20;
/// Name of the receive thread.
pub const UDP_THREAD: &str = "armcap-udp";

/// `Some` if `s` names a UDP port (`udp://ADDR:PORT`, `udp://:PORT`, `udp://ADDR`): the IPv4
/// address and port, or why it is not one. ESP32 boards send IPv4, so only IPv4 is taken.
pub fn parse_udp_port(s: &str) -> Option<Result<SocketAddrV4, String>> {
    let rest = s.strip_prefix(UDP_SCHEME)?;
    Some(parse_udp_addr(rest).map_err(|e| format!("`{s}`: {e}")))
}

/// `ADDR:PORT`, `:PORT` or `ADDR` (port [`DEFAULT_UDP_PORT`]) as an IPv4 socket address.
pub fn parse_udp_addr(rest: &str) -> Result<SocketAddrV4, String> {
    let (host, port) = match rest.rsplit_once(':') {
        Some((h, p)) => (
            h,
            p.parse::<u16>()
                .map_err(|_| format!("`{p}` is not a port number"))?,
        ),
        None => (rest, DEFAULT_UDP_PORT),
    };
    let host = if host.is_empty() { "0.0.0.0" } else { host };
    let ip: Ipv4Addr = host.parse().map_err(|_| {
        format!("`{host}` is not an IPv4 address (boards send IPv4; e.g. udp://0.0.0.0:47800)")
    })?;
    Ok(SocketAddrV4::new(ip, port))
}

/// Counters shared by the receive thread and the source.
#[derive(Debug, Default)]
pub(crate) struct Counters {
    pub(crate) datagrams: AtomicU64,
    pub(crate) bytes: AtomicU64,
    pub(crate) accepted: AtomicU64,
    pub(crate) frames: AtomicU64,
    pub(crate) not_allowed: AtomicU64,
    pub(crate) oversized: AtomicU64,
    pub(crate) empty: AtomicU64,
    pub(crate) malformed: AtomicU64,
    pub(crate) truncated: AtomicU64,
    pub(crate) bad_frames: AtomicU64,
    pub(crate) frame_too_long: AtomicU64,
    pub(crate) rate_limited: AtomicU64,
    pub(crate) queue_full: AtomicU64,
    pub(crate) too_many_senders: AtomicU64,
    pub(crate) queued: AtomicU64,
    pub(crate) queue_max: AtomicU64,
    pub(crate) rejected: Mutex<Vec<String>>,
}

fn bump(c: &AtomicU64, n: u64) {
    c.fetch_add(n, Ordering::Relaxed);
}

/// What [`Outbox::push`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Pushed {
    /// Nothing to send (no good frame).
    Empty,
    /// Queued, with this many frames.
    Queued(u32),
    /// The queue was full: dropped (counted).
    Full,
    /// Nobody reads the queue any more.
    Gone,
}

/// The bounded queue of wrapped frames to the acquisition thread, shared by every intake of
/// one source (the UDP socket, extra serial ports): it numbers the envelopes in queue order, so
/// the stream's own `link_seq` has no gaps but the queue's drops.
pub(crate) struct Outbox {
    tx: SyncSender<Vec<u8>>,
    seq: Mutex<u16>,
    counters: Arc<Counters>,
}

impl Outbox {
    /// An outbox of `capacity` items and the receiving end.
    pub(crate) fn new(
        capacity: usize,
        counters: Arc<Counters>,
    ) -> (Arc<Outbox>, Receiver<Vec<u8>>) {
        let (tx, rx) = std::sync::mpsc::sync_channel(capacity.max(1));
        let o = Outbox {
            tx,
            seq: Mutex::new(0),
            counters,
        };
        (Arc::new(o), rx)
    }

    /// Build one item with `make(first_seq, out)` (returning the frames it wrote) and queue it.
    pub(crate) fn push(&self, make: impl FnOnce(u16, &mut Vec<u8>) -> u32) -> Pushed {
        let mut seq = self
            .seq
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let mut out = Vec::new();
        let frames = make(*seq, &mut out);
        if frames == 0 {
            return Pushed::Empty;
        }
        let c = &self.counters;
        let queued = c.queued.fetch_add(1, Ordering::Relaxed) + 1;
        match self.tx.try_send(out) {
            Ok(()) => {
                c.queue_max.fetch_max(queued, Ordering::Relaxed);
                *seq = seq.wrapping_add(frames as u16);
                bump(&c.frames, u64::from(frames));
                Pushed::Queued(frames)
            }
            Err(e) => {
                c.queued.fetch_sub(1, Ordering::Relaxed);
                match e {
                    TrySendError::Full(_) => {
                        bump(&c.queue_full, 1);
                        Pushed::Full
                    }
                    TrySendError::Disconnected(_) => Pushed::Gone,
                }
            }
        }
    }
}

/// A token bucket: `rate` per second, holding [`BURST_S`] of it.
#[derive(Clone, Copy, Debug)]
struct Budget {
    tokens: f64,
    at: Instant,
    rate: f64,
}

impl Budget {
    fn new(rate: f64, now: Instant) -> Budget {
        Budget {
            tokens: rate * BURST_S,
            at: now,
            rate,
        }
    }

    fn refill(&mut self, now: Instant) {
        let dt = now.saturating_duration_since(self.at).as_secs_f64();
        self.tokens = (self.tokens + dt * self.rate).min(self.rate * BURST_S);
        self.at = now;
    }
}

/// One sender heard.
#[derive(Clone, Copy, Debug)]
struct Sender {
    last: Instant,
    budget: Budget,
}

/// Senders heard, shared by the receive thread (which adds them) and the source (which sends
/// to them).
type Senders = Arc<Mutex<HashMap<SocketAddrV4, Sender>>>;

/// What [`wrap_datagram`] found in one datagram.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Wrapped {
    /// Good frames wrapped.
    pub frames: u32,
    /// Pieces that were not a good frame.
    pub bad: u32,
    /// Good frames too long to wrap.
    pub too_long: u32,
    /// The datagram did not end with 0x00 (its last frame was cut).
    pub truncated: bool,
}

/// Wrap every good frame of one datagram from `from`, received at `rx_us` (session µs), in a
/// layout-2 FORWARD, numbered from `first_seq`, appended to `out`. `scratch` is reused.
pub fn wrap_datagram(
    from: SocketAddrV4,
    rx_us: u32,
    data: &[u8],
    first_seq: u16,
    scratch: &mut Vec<u8>,
    out: &mut Vec<u8>,
) -> Wrapped {
    let mut w = Wrapped::default();
    let tag = BoardTag::from_ipv4(from);
    let mut pieces = data.split(|b| *b == 0).peekable();
    while let Some(piece) = pieces.next() {
        if pieces.peek().is_none() {
            w.truncated = !piece.is_empty();
            break;
        }
        if piece.is_empty() {
            continue;
        }
        let good = decode_frame_into(piece, scratch).is_ok()
            && scratch.first() == Some(&PROTO_V1)
            && scratch.get(1) != Some(&msg::FORWARD);
        if !good {
            w.bad += 1;
        } else if scratch.len() > MAX_HOST_FORWARDED_FRAME {
            w.too_long += 1;
        } else {
            let seq = first_seq.wrapping_add(w.frames as u16);
            encode_host_forward(seq, tag, ForwardVia::HostUdp, rx_us, scratch, out);
            w.frames += 1;
        }
    }
    w
}

/// Opens the UDP socket; see the module docs.
pub struct UdpConnector {
    bind: SocketAddrV4,
    allow: AllowList,
    epoch: Instant,
    queue: usize,
    counters: Arc<Counters>,
}

impl UdpConnector {
    /// A socket on `bind`, taking datagrams from what `allow` allows, stamping arrivals in
    /// session time since `epoch`.
    pub fn new(bind: SocketAddrV4, allow: AllowList, epoch: Instant) -> UdpConnector {
        UdpConnector {
            bind,
            allow,
            epoch,
            queue: QUEUE_DATAGRAMS,
            counters: Arc::new(Counters::default()),
        }
    }

    /// Hold at most `datagrams` for the acquisition thread (tests of a flood).
    pub fn with_queue(mut self, datagrams: usize) -> UdpConnector {
        self.queue = datagrams.max(1);
        self
    }

    fn open_socket(&self) -> Result<UdpSocket, OpenError> {
        let fail = |e: std::io::Error| {
            let path = format!("{UDP_SCHEME}{}", self.bind);
            match e.kind() {
                std::io::ErrorKind::AddrInUse => OpenError::Busy { path },
                std::io::ErrorKind::PermissionDenied => OpenError::PermissionDenied { path },
                _ => OpenError::Other {
                    path,
                    message: e.to_string(),
                },
            }
        };
        let sock = socket2::Socket::new(
            socket2::Domain::IPV4,
            socket2::Type::DGRAM,
            Some(socket2::Protocol::UDP),
        )
        .map_err(fail)?;
        // Best effort: the kernel caps it at net.core.rmem_max.
        let _ = sock.set_recv_buffer_size(SOCKET_RCVBUF);
        sock.bind(&SocketAddr::V4(self.bind).into()).map_err(fail)?;
        let sock: UdpSocket = sock.into();
        sock.set_read_timeout(Some(RECV_TIMEOUT)).map_err(fail)?;
        Ok(sock)
    }
}

impl UdpConnector {
    /// Open the socket and start its receive thread, queueing into `outbox`.
    pub(crate) fn open_intake(&self, outbox: &Arc<Outbox>) -> Result<UdpIntake, OpenError> {
        let sock = self.open_socket()?;
        let local = sock
            .local_addr()
            .map_or_else(|_| self.bind.to_string(), |a| a.to_string());
        let other = |e: std::io::Error| OpenError::Other {
            path: format!("{UDP_SCHEME}{local}"),
            message: e.to_string(),
        };
        let send = sock.try_clone().map_err(other)?;
        let senders: Senders = Arc::default();
        let stop = Arc::new(AtomicBool::new(false));
        let mut intake = Intake {
            sock,
            allow: self.allow.clone(),
            epoch: self.epoch,
            counters: Arc::clone(&self.counters),
            senders: Arc::clone(&senders),
            outbox: Arc::clone(outbox),
            stop: Arc::clone(&stop),
            total: Budget::new(TOTAL_FRAMES_PER_S, Instant::now()),
            scratch: Vec::new(),
        };
        let join = std::thread::Builder::new()
            .name(UDP_THREAD.into())
            .spawn(move || intake.run())
            .map_err(other)?;
        Ok(UdpIntake {
            send,
            senders,
            local,
            stop,
            join: Some(join),
        })
    }

    /// The counters of this connector's intakes.
    pub(crate) fn counters(&self) -> Arc<Counters> {
        Arc::clone(&self.counters)
    }
}

impl Connector for UdpConnector {
    fn connect(&mut self) -> Result<Connection, OpenError> {
        let (outbox, rx) = Outbox::new(self.queue, Arc::clone(&self.counters));
        let intake = self.open_intake(&outbox)?;
        let path = format!("{UDP_SCHEME}{}", intake.local);
        Ok(Connection {
            source: Box::new(UdpSource {
                rx: Queue::new(rx, Arc::clone(&self.counters)),
                intake,
                counters: Arc::clone(&self.counters),
                capacity: self.queue as u64,
            }),
            path,
        })
    }

    fn describe(&self) -> String {
        format!("{UDP_SCHEME}{}", self.bind)
    }
}

/// The receive thread's state.
struct Intake {
    sock: UdpSocket,
    allow: AllowList,
    epoch: Instant,
    counters: Arc<Counters>,
    senders: Senders,
    outbox: Arc<Outbox>,
    stop: Arc<AtomicBool>,
    total: Budget,
    scratch: Vec<u8>,
}

impl Intake {
    fn run(&mut self) {
        let mut buf = vec![0u8; RECV_BUF];
        while !self.stop.load(Ordering::Relaxed) {
            match self.sock.recv_from(&mut buf) {
                Ok((n, from)) => {
                    let rx_us = stamp_of_session_s(self.epoch.elapsed().as_secs_f64());
                    if !self.take(from, rx_us, &buf[..n.min(buf.len())]) {
                        return; // the source is gone
                    }
                }
                // Timeouts, and ICMP "port unreachable" from a board that went away.
                Err(_) => continue,
            }
        }
    }

    /// One datagram; `false` once nobody reads the queue.
    fn take(&mut self, from: SocketAddr, rx_us: u32, data: &[u8]) -> bool {
        let c = Arc::clone(&self.counters);
        bump(&c.datagrams, 1);
        bump(&c.bytes, data.len() as u64);
        let from = match from {
            SocketAddr::V4(a) if self.allow.allows_udp(a) => a,
            other => {
                bump(&c.not_allowed, 1);
                remember_rejected(&c, other);
                return true;
            }
        };
        if data.is_empty() {
            bump(&c.empty, 1);
            return true;
        }
        if data.len() > MAX_DATAGRAM {
            bump(&c.oversized, 1);
            return true;
        }
        let mut scratch = std::mem::take(&mut self.scratch);
        let (mut w, mut over) = (Wrapped::default(), false);
        let outbox = Arc::clone(&self.outbox);
        // Wrapped under the outbox's numbering; only its good frames are charged to the budgets.
        let pushed = outbox.push(|seq, out| {
            w = wrap_datagram(from, rx_us, data, seq, &mut scratch, out);
            if w.frames > 0 && !self.within_budget(from, w.frames) {
                over = true;
                return 0;
            }
            w.frames
        });
        self.scratch = scratch;
        bump(&c.bad_frames, u64::from(w.bad));
        bump(&c.frame_too_long, u64::from(w.too_long));
        bump(&c.truncated, u64::from(w.truncated));
        match pushed {
            Pushed::Empty if over => {}
            Pushed::Empty => bump(&c.malformed, 1),
            Pushed::Queued(_) => bump(&c.accepted, 1),
            Pushed::Full => {}
            Pushed::Gone => return false,
        }
        true
    }

    /// Note the sender and charge `frames` to its budget and the total one; `false` (counted)
    /// if over either or if there is no room for a new sender.
    fn within_budget(&mut self, from: SocketAddrV4, frames: u32) -> bool {
        let c = &self.counters;
        let now = Instant::now();
        let mut senders = self
            .senders
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if !senders.contains_key(&from) && senders.len() >= MAX_SENDERS {
            senders.retain(|_, s| now.duration_since(s.last).as_secs_f64() < SENDER_LIVE_S);
            if senders.len() >= MAX_SENDERS {
                bump(&c.too_many_senders, 1);
                return false;
            }
        }
        let s = senders.entry(from).or_insert(Sender {
            last: now,
            budget: Budget::new(SENDER_FRAMES_PER_S, now),
        });
        s.last = now;
        s.budget.refill(now);
        self.total.refill(now);
        let n = f64::from(frames);
        if s.budget.tokens < n || self.total.tokens < n {
            bump(&c.rate_limited, 1);
            return false;
        }
        s.budget.tokens -= n;
        self.total.tokens -= n;
        true
    }
}

fn remember_rejected(c: &Counters, from: SocketAddr) {
    let mut r = c
        .rejected
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let s = from.to_string();
    r.retain(|x| *x != s);
    if r.len() >= REJECTED_KEPT {
        r.remove(0);
    }
    r.push(s);
}

/// The receiving end of an [`Outbox`], read as a byte stream.
pub(crate) struct Queue {
    rx: Receiver<Vec<u8>>,
    pending: Vec<u8>,
    counters: Arc<Counters>,
}

impl Queue {
    /// Read from `rx`, noting each item taken in `counters`.
    pub(crate) fn new(rx: Receiver<Vec<u8>>, counters: Arc<Counters>) -> Queue {
        Queue {
            rx,
            pending: Vec::new(),
            counters,
        }
    }

    /// As [`Source::read`]: what is queued, waiting up to the receive timeout.
    pub(crate) fn read(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        if self.pending.is_empty() {
            match self.rx.recv_timeout(RECV_TIMEOUT) {
                Ok(bytes) => {
                    self.counters.queued.fetch_sub(1, Ordering::Relaxed);
                    self.pending = bytes;
                }
                Err(RecvTimeoutError::Timeout) => return Ok(0),
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(LinkError::Disconnected(
                        "the receive threads stopped".into(),
                    ));
                }
            }
        }
        let n = self.pending.len().min(buf.len());
        buf[..n].copy_from_slice(&self.pending[..n]);
        self.pending.drain(..n);
        Ok(n)
    }
}

/// An open UDP socket's receive thread and what sends to its boards.
pub(crate) struct UdpIntake {
    send: UdpSocket,
    senders: Senders,
    local: String,
    stop: Arc<AtomicBool>,
    join: Option<JoinHandle<()>>,
}

impl UdpIntake {
    /// The socket's local address.
    pub(crate) fn local(&self) -> &str {
        &self.local
    }

    /// Senders heard recently enough to get host → board frames.
    fn live_senders(&self) -> Vec<SocketAddrV4> {
        let now = Instant::now();
        let senders = self
            .senders
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let mut v: Vec<SocketAddrV4> = senders
            .iter()
            .filter(|(_, s)| now.duration_since(s.last).as_secs_f64() < SENDER_LIVE_S)
            .map(|(a, _)| *a)
            .collect();
        v.sort_unstable();
        v
    }

    fn send_frame(&self, to: &[SocketAddrV4], decoded: &[u8]) {
        let mut wire = Vec::with_capacity(decoded.len() + 4);
        cobs_encode(decoded, &mut wire);
        wire.push(0);
        for a in to {
            // Best effort, as UDP is: a board that went away shows as silent.
            let _ = self.send.send_to(&wire, *a);
        }
    }

    /// One host → device frame (decoded bytes): a SEND_TO to a board heard here goes to it (to
    /// every one for the broadcast tag), any other frame to every board heard; `false` if the
    /// frame is a SEND_TO for a board this socket does not know.
    pub(crate) fn write_frame(&self, dec: &[u8]) -> bool {
        let everyone = self.live_senders();
        if dec.len() < 6 || dec[1] != msg::SEND_TO {
            self.send_frame(&everyone, dec);
            return true;
        }
        let Some((tag, inner)) = parse_send_to(&dec[4..dec.len() - 2]) else {
            return true;
        };
        if tag == BoardTag::BROADCAST {
            self.send_frame(&everyone, inner);
            true
        } else if everyone.contains(&tag.to_ipv4()) {
            self.send_frame(&[tag.to_ipv4()], inner);
            true
        } else {
            false
        }
    }

    /// Senders heard within [`SENDER_LIVE_S`].
    pub(crate) fn senders(&self) -> u64 {
        self.live_senders().len() as u64
    }
}

impl Drop for UdpIntake {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(j) = self.join.take() {
            let _ = j.join();
        }
    }
}

/// The inner frame and board tag of a SEND_TO payload (layout ≥ 1), if well formed.
pub(crate) fn parse_send_to(p: &[u8]) -> Option<(BoardTag, &[u8])> {
    use crate::protocol::frame::SEND_TO_HEADER_LEN;
    let (&layout, rest) = p.split_first()?;
    let header = usize::from(*rest.first()?);
    if layout == 0 || header < SEND_TO_HEADER_LEN || header > p.len() {
        return None;
    }
    let mut mac = [0u8; 6];
    mac.copy_from_slice(p.get(2..8)?);
    Some((BoardTag(mac), &p[header..]))
}

/// Counters as the status reports them.
pub(crate) fn stats(c: &Counters, bind: &str, capacity: u64, senders: u64) -> IntakeStats {
    let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
    IntakeStats {
        bind: bind.to_string(),
        datagrams: g(&c.datagrams),
        bytes: g(&c.bytes),
        accepted: g(&c.accepted),
        frames: g(&c.frames),
        not_allowed: g(&c.not_allowed),
        oversized: g(&c.oversized),
        empty: g(&c.empty),
        malformed: g(&c.malformed),
        truncated: g(&c.truncated),
        bad_frames: g(&c.bad_frames),
        frame_too_long: g(&c.frame_too_long),
        rate_limited: g(&c.rate_limited),
        queue_full: g(&c.queue_full),
        too_many_senders: g(&c.too_many_senders),
        queue_max: g(&c.queue_max),
        queue_capacity: capacity,
        senders,
        rejected: c
            .rejected
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone(),
    }
}

/// The open socket as a [`Source`]: wrapped datagrams in arrival order.
struct UdpSource {
    rx: Queue,
    intake: UdpIntake,
    counters: Arc<Counters>,
    capacity: u64,
}

impl Source for UdpSource {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        self.rx.read(buf)
    }

    fn write(&mut self, bytes: &[u8]) -> Result<(), LinkError> {
        let mut dec = Vec::new();
        for enc in bytes.split(|b| *b == 0).filter(|c| !c.is_empty()) {
            if decode_frame_into(enc, &mut dec).is_ok() {
                self.intake.write_frame(&dec);
            }
        }
        Ok(())
    }

    fn intake(&self) -> Option<IntakeStats> {
        Some(stats(
            &self.counters,
            self.intake.local(),
            self.capacity,
            self.intake.senders(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::frame::{RawSampleFrame, encode_sample};
    use crate::protocol::{Decoder, Message};

    #[test]
    fn ports_parse_and_refuse_what_is_not_ipv4() {
        let p = |s: &str| parse_udp_port(s);
        assert_eq!(p("/dev/ttyACM0"), None);
        assert_eq!(
            p("udp://0.0.0.0:47800"),
            Some(Ok("0.0.0.0:47800".parse().expect("addr")))
        );
        assert_eq!(
            p("udp://:5000"),
            Some(Ok("0.0.0.0:5000".parse().expect("addr")))
        );
        assert_eq!(
            p("udp://127.0.0.1"),
            Some(Ok("127.0.0.1:47800".parse().expect("addr")))
        );
        for bad in ["udp://[::]:47800", "udp://host:1", "udp://1.2.3.4:x"] {
            assert!(matches!(p(bad), Some(Err(e)) if e.contains(bad)), "{bad}");
        }
    }

    #[test]
    fn a_datagram_of_frames_becomes_envelopes_and_damage_is_counted() {
        let mut data = Vec::new();
        for k in 0..3u16 {
            let s = RawSampleFrame {
                sensor_id: 1,
                sample_seq: k,
                t_us: 1000 * u32::from(k),
                quat: Some([16384, 0, 0, 0]),
                ..RawSampleFrame::default()
            };
            encode_sample(k, &s, &mut data);
        }
        data.extend_from_slice(&[7, 1, 2, 3, 0]); // not a frame
        data.extend_from_slice(&[5, 1, 2]); // cut, no delimiter
        let from: SocketAddrV4 = "10.0.0.5:47800".parse().expect("addr");
        let (mut scratch, mut out) = (Vec::new(), Vec::new());
        let w = wrap_datagram(from, 123, &data, 9, &mut scratch, &mut out);
        assert_eq!(
            w,
            Wrapped {
                frames: 3,
                bad: 1,
                too_long: 0,
                truncated: true
            }
        );
        let mut d = crate::protocol::frame::FrameDecoder::new();
        let mut msgs = Vec::new();
        d.feed(&out, &mut msgs);
        assert_eq!(msgs.len(), 3);
        for (k, m) in msgs.iter().enumerate() {
            let Message::Forwarded(f) = m else {
                panic!("{m:?}")
            };
            assert_eq!(f.board.to_ipv4(), from);
            assert_eq!((f.via, f.dongle_time_us), (ForwardVia::HostUdp, 123));
            assert_eq!(f.link_seq, k as u16, "the board's own link_seq");
            assert!(matches!(*f.message, Message::Sample(_)));
        }
        assert_eq!(d.stats().lost_frames, 0, "envelopes numbered 9, 10, 11");
    }
}
