//! Several sources at once (`--port /dev/ttyACM0 --port udp://0.0.0.0:47800`): a wired board for
//! the torso and wireless arm boards, or two dongles. Every frame of every port goes into one
//! stream, wrapped in a layout-2 FORWARD that says where it came from and when it arrived (a
//! serial port's frames with `via` = serial and the port's index as the tag, a UDP socket's as
//! it always does), so the acquisition thread, the recorder (one `raw.bin`), replay and export
//! see one link whose boards the board layer tells apart. A dongle's own FORWARDs pass through
//! (renumbered into the stream).
//!
//! Owns each serial port's reader thread (`armcap-port-N`: open, read, reopen after a loss,
//! never giving up) and where host → device frames go: a SEND_TO for a serial port's tag to that
//! port, one for a UDP board to the socket, one for a dongle's board (a MAC) to every serial
//! port; plain frames to every port and every UDP board. Only the frame protocol: a serial port
//! here must speak it (text and teapot streams have no frames to wrap). Must not decode beyond
//! checking a frame.

use std::net::SocketAddrV4;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::allow::AllowList;
use super::clock_fit::stamp_of_session_s;
use super::intake::IntakeStats;
use super::source::{Connection, Connector, LinkError, OpenError, SerialConnector, Source};
use super::udp::{
    Counters, Outbox, Pushed, Queue, UDP_SCHEME, UdpConnector, UdpIntake, parse_send_to, stats,
};
use crate::protocol::frame::{
    BoardTag, ForwardVia, MAX_ENCODED, MAX_HOST_FORWARDED_FRAME, PROTO_V1, cobs_encode,
    decode_frame_into, encode_frame, encode_host_forward, msg,
};

/// Pause between attempts to reopen a lost serial port.
const REOPEN_INTERVAL: Duration = Duration::from_millis(250);
/// Serial read timeout (the stop flag is looked at this often).
const READ_TIMEOUT: Duration = Duration::from_millis(50);
/// Read buffer, bytes.
const READ_BUF: usize = 4096;
/// Datagrams and reads waiting for the acquisition thread at most.
const QUEUE: usize = super::udp::QUEUE_DATAGRAMS;

/// The tag of serial port `index` in a layout-2 FORWARD.
pub fn serial_tag(index: u8) -> BoardTag {
    BoardTag([0, 0, 0, 0, 0, index])
}

/// Opens every port of a multi-source link.
pub struct MultiConnector {
    serial: Vec<SerialConnector>,
    udp: Option<UdpConnector>,
    epoch: Instant,
}

impl MultiConnector {
    /// Serial ports `paths` at `baud`, and a UDP socket on `udp` (allow-list `allow`), stamping
    /// arrivals in session time since `epoch`.
    pub fn new(
        paths: &[PathBuf],
        baud: u32,
        udp: Option<SocketAddrV4>,
        allow: AllowList,
        epoch: Instant,
    ) -> MultiConnector {
        MultiConnector {
            serial: paths
                .iter()
                .map(|p| SerialConnector {
                    path: p.clone(),
                    baud,
                    read_timeout: READ_TIMEOUT,
                })
                .collect(),
            udp: udp.map(|a| UdpConnector::new(a, allow, epoch)),
            epoch,
        }
    }
}

impl Connector for MultiConnector {
    fn connect(&mut self) -> Result<Connection, OpenError> {
        let counters = self
            .udp
            .as_ref()
            .map_or_else(Arc::default, UdpConnector::counters);
        let (outbox, rx) = Outbox::new(QUEUE, Arc::clone(&counters));
        let udp = self
            .udp
            .as_ref()
            .map(|u| u.open_intake(&outbox))
            .transpose()?;
        let stop = Arc::new(AtomicBool::new(false));
        let mut ports = Vec::new();
        for (i, c) in self.serial.iter().enumerate() {
            let index = u8::try_from(i).unwrap_or(u8::MAX);
            ports.push(SerialPart::spawn(
                c.clone(),
                index,
                Arc::clone(&outbox),
                Arc::clone(&stop),
                self.epoch,
            )?);
        }
        let path = self.describe();
        Ok(Connection {
            source: Box::new(MultiSource {
                rx: Queue::new(rx, Arc::clone(&counters)),
                udp,
                ports,
                counters,
                stop,
            }),
            path,
        })
    }

    fn describe(&self) -> String {
        let mut parts: Vec<String> = self
            .serial
            .iter()
            .map(|c| c.path.display().to_string())
            .collect();
        if let Some(u) = &self.udp {
            parts.push(u.describe());
        }
        parts.join(" + ")
    }
}

/// One serial port of the link: its reader thread and a handle to write to it.
struct SerialPart {
    writer: Arc<Mutex<Option<serialport::TTYPort>>>,
    join: Option<JoinHandle<()>>,
}

impl SerialPart {
    fn spawn(
        connector: SerialConnector,
        index: u8,
        outbox: Arc<Outbox>,
        stop: Arc<AtomicBool>,
        epoch: Instant,
    ) -> Result<SerialPart, OpenError> {
        let writer = Arc::new(Mutex::new(None));
        let mut reader = PortReader {
            connector,
            index,
            outbox,
            stop,
            epoch,
            writer: Arc::clone(&writer),
            chunk: Vec::new(),
            dec: Vec::new(),
        };
        let join = std::thread::Builder::new()
            .name(format!("armcap-port-{index}"))
            .spawn(move || reader.run())
            .map_err(|e| OpenError::Other {
                path: format!("serial port {index}"),
                message: e.to_string(),
            })?;
        Ok(SerialPart {
            writer,
            join: Some(join),
        })
    }

    /// Write whole wire bytes to the port, if it is open (best effort: a port that went away
    /// is being reopened).
    fn write(&self, wire: &[u8]) {
        let mut w = self
            .writer
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(port) = w.as_mut() {
            let _ = std::io::Write::write_all(port, wire);
        }
    }
}

/// A serial port's reader thread.
struct PortReader {
    connector: SerialConnector,
    index: u8,
    outbox: Arc<Outbox>,
    stop: Arc<AtomicBool>,
    epoch: Instant,
    writer: Arc<Mutex<Option<serialport::TTYPort>>>,
    /// Bytes of the frame being received (up to the next 0x00).
    chunk: Vec<u8>,
    dec: Vec<u8>,
}

impl PortReader {
    fn run(&mut self) {
        let mut said: Option<String> = None;
        while !self.stop.load(Ordering::Relaxed) {
            match self.connector.open_native() {
                Ok((port, path)) => {
                    log::info!("serial port {}: {path} open", self.index);
                    said = None;
                    self.serve(port);
                }
                Err(e) => {
                    let why = e.to_string();
                    if said.as_ref() != Some(&why) {
                        log::warn!("serial port {}: {why} (retrying)", self.index);
                        said = Some(why);
                    }
                    std::thread::sleep(REOPEN_INTERVAL);
                }
            }
        }
    }

    /// Read until the port fails or the link stops; the writer clone lives as long.
    fn serve(&mut self, mut port: serialport::TTYPort) {
        *self.lock_writer() = port.try_clone_native().ok();
        self.chunk.clear();
        let mut buf = vec![0u8; READ_BUF];
        while !self.stop.load(Ordering::Relaxed) {
            match std::io::Read::read(&mut port, &mut buf) {
                Ok(0) => break,
                Ok(n) => {
                    if !self.take(&buf[..n.min(buf.len())]) {
                        break;
                    }
                }
                Err(e) if super::source::read_error(&e).is_ok() => {}
                Err(_) => break,
            }
        }
        *self.lock_writer() = None;
        log::warn!("serial port {}: lost (reopening)", self.index);
    }

    fn lock_writer(&self) -> std::sync::MutexGuard<'_, Option<serialport::TTYPort>> {
        self.writer
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Wrap every whole frame of one read; `false` once nobody reads the stream.
    fn take(&mut self, bytes: &[u8]) -> bool {
        let rx_us = stamp_of_session_s(self.epoch.elapsed().as_secs_f64());
        let mut frames: Vec<Vec<u8>> = Vec::new();
        for &b in bytes {
            if b != 0 {
                if self.chunk.len() <= MAX_ENCODED {
                    self.chunk.push(b);
                }
                continue;
            }
            let good = decode_frame_into(&self.chunk, &mut self.dec).is_ok()
                && self.dec.first() == Some(&PROTO_V1);
            if good {
                frames.push(std::mem::take(&mut self.dec));
            }
            self.chunk.clear();
        }
        if frames.is_empty() {
            return true;
        }
        let tag = serial_tag(self.index);
        let pushed = self.outbox.push(|seq, out| {
            let mut n = 0u32;
            for f in &frames {
                let s = seq.wrapping_add(n as u16);
                if f[1] == msg::FORWARD {
                    // A dongle's envelope: kept, renumbered into this stream.
                    encode_frame(msg::FORWARD, s, &f[4..f.len() - 2], out);
                } else if f.len() <= MAX_HOST_FORWARDED_FRAME {
                    encode_host_forward(s, tag, ForwardVia::HostSerial, rx_us, f, out);
                } else {
                    continue;
                }
                n += 1;
            }
            n
        });
        pushed != Pushed::Gone
    }
}

/// Every port of the link as one [`Source`].
struct MultiSource {
    rx: Queue,
    udp: Option<UdpIntake>,
    ports: Vec<SerialPart>,
    counters: Arc<Counters>,
    stop: Arc<AtomicBool>,
}

impl MultiSource {
    fn to_ports(&self, dec: &[u8]) {
        let mut wire = Vec::with_capacity(dec.len() + 4);
        cobs_encode(dec, &mut wire);
        wire.push(0);
        for p in &self.ports {
            p.write(&wire);
        }
    }

    /// Where one host → device frame goes (see the module docs).
    fn route(&self, dec: &[u8]) {
        if dec.len() < 6 || dec[1] != msg::SEND_TO {
            self.to_ports(dec);
            if let Some(u) = &self.udp {
                u.write_frame(dec);
            }
            return;
        }
        let Some((tag, inner)) = parse_send_to(&dec[4..dec.len() - 2]) else {
            return;
        };
        let serial = self
            .ports
            .iter()
            .enumerate()
            .find(|(i, _)| serial_tag(u8::try_from(*i).unwrap_or(u8::MAX)) == tag);
        if let Some((_, p)) = serial {
            let mut wire = Vec::with_capacity(inner.len() + 4);
            cobs_encode(inner, &mut wire);
            wire.push(0);
            p.write(&wire);
        } else if !self.udp.as_ref().is_some_and(|u| u.write_frame(dec)) {
            // Not ours: a board behind a dongle on one of the ports.
            self.to_ports(dec);
        }
    }
}

impl Source for MultiSource {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        self.rx.read(buf)
    }

    fn write(&mut self, bytes: &[u8]) -> Result<(), LinkError> {
        let mut dec = Vec::new();
        for enc in bytes.split(|b| *b == 0).filter(|c| !c.is_empty()) {
            if decode_frame_into(enc, &mut dec).is_ok() {
                self.route(&dec);
            }
        }
        Ok(())
    }

    fn intake(&self) -> Option<IntakeStats> {
        let u = self.udp.as_ref()?;
        Some(stats(&self.counters, u.local(), QUEUE as u64, u.senders()))
    }
}

impl Drop for MultiSource {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for p in &mut self.ports {
            if let Some(j) = p.join.take() {
                let _ = j.join();
            }
        }
    }
}

/// Is `port` a UDP port of a multi-source list?
pub fn is_udp(port: &str) -> bool {
    port.starts_with(UDP_SCHEME)
}
