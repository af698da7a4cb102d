//! Lab Streaming Layer (LSL) outlet, native: LSL's UDP discovery and TCP data protocol 1.10.
//!
//! LSL is how labs put EMG, EEG, force plates and motion capture on one clock and record them
//! into one XDF file (LabRecorder). This module serves one stream to any number of inlets of
//! the reference library (liblsl ≥ 1.10, e.g. pylsl, LabRecorder) with no system library:
//! [`LslOutlet::open`] binds the discovery port 16571 (shared with other outlets, joined to
//! LSL's multicast groups at the default `site` scope, or loopback only at `machine` scope), a
//! UDP service port (clock-offset probes) and a TCP data port; [`LslOutlet::push`] stamps a
//! sample with its own time on LSL's clock. [`mocap`] lays out armcap's stream.
//!
//! Clock: liblsl's `local_clock()` is the monotonic clock (`CLOCK_MONOTONIC` on Linux, seconds);
//! [`local_clock`] reads the same clock, and [`LslClock`] maps armcap's host times (seconds
//! since an `Instant` epoch, which on Linux is the same clock) onto it, so a sample keeps the
//! time it was measured at, not the time it was pushed.
//!
//! Owns the protocol and the sockets (in [`wire`], [`xml`], `query` and `server`). Must not
//! know the pipeline or the UI: callers hand it channel values and times.

pub mod mocap;
mod query;
mod server;
pub mod wire;
pub mod xml;

use std::hash::{BuildHasher, Hasher};
use std::net::Ipv4Addr;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

/// Everything that can go wrong opening or feeding an outlet.
#[derive(Debug, thiserror::Error)]
pub enum LslError {
    /// A socket or thread could not be set up.
    #[error("LSL {what}: {source}")]
    Io {
        /// What was being set up.
        what: String,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// The stream description cannot be served.
    #[error("LSL stream info: {0}")]
    InvalidInfo(String),
    /// A pushed sample has the wrong number of values.
    #[error("LSL sample has {got} values, the stream has {expected} channels")]
    ChannelCount {
        /// Channels of the stream.
        expected: usize,
        /// Values pushed.
        got: usize,
    },
}

/// One channel's description (`desc/channels/channel` in the stream's XML).
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelInfo {
    /// Channel label, e.g. `elbow_flexion`, `wrist_x`.
    pub label: String,
    /// The joint or segment the value belongs to (XDF mocap `marker`), e.g. `elbow`.
    pub marker: String,
    /// Channel type, e.g. `JointAngle`, `PositionX`, `OrientationA`.
    pub type_: String,
    /// Unit, e.g. `degrees`, `meters`, `normalized`.
    pub unit: String,
}

/// What a stream is: LSL's header fields and the channel descriptions. The channel format is
/// always `float32`; the channel count is `channels.len()`.
#[derive(Clone, Debug, PartialEq)]
pub struct StreamInfo {
    /// Stream name (what inlets resolve by), non-empty.
    pub name: String,
    /// Content type, e.g. `MoCap`.
    pub type_: String,
    /// Samples per second the source produces (0 = irregular).
    pub nominal_srate: f64,
    /// Identifies the device across restarts, so a recorder can pick the stream up again.
    pub source_id: String,
    /// One entry per channel, in sample order.
    pub channels: Vec<ChannelInfo>,
    /// `desc/acquisition/manufacturer` (empty = left out).
    pub manufacturer: String,
}

/// Which discovery queries an outlet answers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Scope {
    /// This machine only: every socket on 127.0.0.1 (resolvers configured with LSL's
    /// `ResolveScope = machine`).
    Machine,
    /// LSL's default: the local network (any address, multicast groups and broadcast).
    #[default]
    Site,
}

/// How an outlet is served.
#[derive(Clone, Debug, PartialEq)]
pub struct OutletSettings {
    /// Discovery scope.
    pub scope: Scope,
    /// LSL session id: only resolvers of the same session see the stream.
    pub session_id: String,
}

impl Default for OutletSettings {
    fn default() -> Self {
        OutletSettings {
            scope: Scope::Site,
            session_id: DEFAULT_SESSION_ID.into(),
        }
    }
}

/// LSL's session id unless a lab configures another.
pub const DEFAULT_SESSION_ID: &str = "default";

/// Counters of an outlet.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OutletStats {
    /// Samples pushed.
    pub pushed: u64,
    /// Deliveries dropped because an inlet fell too far behind.
    pub dropped: u64,
    /// Inlets receiving the feed now.
    pub inlets: usize,
}

/// A served stream. Dropping it stops the threads and closes the sockets.
#[derive(Debug)]
pub struct LslOutlet {
    shared: Arc<server::Shared>,
    threads: Mutex<Vec<JoinHandle<()>>>,
    ports: (u16, u16),
}

impl LslOutlet {
    /// Serve `info` at LSL's default scope (`site`, session `default`).
    pub fn open(info: StreamInfo) -> Result<LslOutlet, LslError> {
        Self::open_with(info, &OutletSettings::default())
    }

    /// Serve `info` as `settings` say.
    pub fn open_with(info: StreamInfo, settings: &OutletSettings) -> Result<LslOutlet, LslError> {
        validate(&info)?;
        let sockets = Sockets::bind(settings.scope)?;
        let endpoint = xml::Endpoint {
            uid: new_uid(),
            created_at: local_clock(),
            session_id: settings.session_id.clone(),
            hostname: hostname(),
            v4data_port: sockets.ports.0,
            v4service_port: sockets.ports.1,
        };
        let shared = Arc::new(shared_state(&info, &endpoint));
        let Sockets {
            tcp,
            service,
            discovery,
            ports,
        } = sockets;
        let (a, b, c) = (
            Arc::clone(&shared),
            Arc::clone(&shared),
            Arc::clone(&shared),
        );
        let threads = vec![
            server::spawn("lsl-discovery", move || {
                server::serve_udp(discovery, a, false)
            })?,
            server::spawn("lsl-service", move || server::serve_udp(service, b, true))?,
            server::spawn("lsl-data", move || server::serve_tcp(tcp, c))?,
        ];
        Ok(LslOutlet {
            shared,
            threads: Mutex::new(threads),
            ports,
        })
    }

    /// Send one sample stamped `timestamp_lsl_s` (LSL clock, see [`LslClock`]) to every inlet.
    /// Never blocks on the network.
    pub fn push(&self, values: &[f32], timestamp_lsl_s: f64) -> Result<(), LslError> {
        if values.len() != self.shared.channels {
            return Err(LslError::ChannelCount {
                expected: self.shared.channels,
                got: values.len(),
            });
        }
        let mut bytes = Vec::new();
        wire::encode_sample(&mut bytes, timestamp_lsl_s, values);
        self.shared.fan_out(Arc::new(bytes));
        Ok(())
    }

    /// Counters: pushed, dropped, inlets connected.
    pub fn stats(&self) -> OutletStats {
        OutletStats {
            pushed: self.shared.pushed.load(Ordering::Relaxed),
            dropped: self.shared.dropped.load(Ordering::Relaxed),
            inlets: self.shared.inlets.lock().map_or(0, |i| i.len()),
        }
    }

    /// The stream's uid (changes with every outlet).
    pub fn uid(&self) -> &str {
        &self.shared.uid
    }

    /// TCP data port and UDP service port.
    pub fn ports(&self) -> (u16, u16) {
        self.ports
    }

    /// Stop serving: disconnect every inlet and end the threads.
    pub fn close(&self) {
        self.shared.shutdown.store(true, Ordering::Relaxed);
        if let Ok(mut inlets) = self.shared.inlets.lock() {
            inlets.clear();
        }
        let mut all: Vec<JoinHandle<()>> = self
            .threads
            .lock()
            .map_or(Vec::new(), |mut t| t.drain(..).collect());
        if let Ok(mut s) = self.shared.sessions.lock() {
            all.extend(s.drain(..));
        }
        for h in all {
            let _ = h.join();
        }
    }
}

impl Drop for LslOutlet {
    fn drop(&mut self) {
        self.close();
    }
}

/// The outlet's three sockets and its (data, service) ports.
struct Sockets {
    tcp: std::net::TcpListener,
    service: std::net::UdpSocket,
    discovery: std::net::UdpSocket,
    ports: (u16, u16),
}

impl Sockets {
    /// Bind for `scope`: loopback only at `machine`, every interface and LSL's multicast groups
    /// at `site`.
    fn bind(scope: Scope) -> Result<Sockets, LslError> {
        let (ip, groups): (Ipv4Addr, &[Ipv4Addr]) = match scope {
            Scope::Machine => (Ipv4Addr::LOCALHOST, &[]),
            Scope::Site => (Ipv4Addr::UNSPECIFIED, &server::SITE_GROUPS),
        };
        let tcp = server::bind_tcp(ip)?;
        let service = server::bind_udp(ip)?;
        let discovery = server::bind_discovery(ip, groups)?;
        let port = |r: std::io::Result<std::net::SocketAddr>, what: &str| {
            r.map(|a| a.port()).map_err(|source| LslError::Io {
                what: what.into(),
                source,
            })
        };
        let ports = (
            port(tcp.local_addr(), "TCP data port")?,
            port(service.local_addr(), "UDP service port")?,
        );
        Ok(Sockets {
            tcp,
            service,
            discovery,
            ports,
        })
    }
}

fn validate(info: &StreamInfo) -> Result<(), LslError> {
    let bad = |m: &str| Err(LslError::InvalidInfo(m.into()));
    if info.name.is_empty() {
        return bad("the stream name must not be empty");
    }
    if !(info.nominal_srate.is_finite() && info.nominal_srate >= 0.0) {
        return bad("the nominal rate must be a finite number ≥ 0");
    }
    if info.channels.is_empty() {
        return bad("a stream needs at least one channel");
    }
    Ok(())
}

fn shared_state(info: &StreamInfo, ep: &xml::Endpoint) -> server::Shared {
    let fields = vec![
        ("name", info.name.clone()),
        ("type", info.type_.clone()),
        ("channel_count", info.channels.len().to_string()),
        ("channel_format", "float32".to_string()),
        ("source_id", info.source_id.clone()),
        ("nominal_srate", info.nominal_srate.to_string()),
        ("uid", ep.uid.clone()),
        ("session_id", ep.session_id.clone()),
        ("hostname", ep.hostname.clone()),
    ];
    server::Shared {
        shortinfo: xml::info_xml(info, ep, false),
        fullinfo: xml::info_xml(info, ep, true),
        uid: ep.uid.clone(),
        channels: info.channels.len(),
        fields,
        inlets: Mutex::new(Vec::new()),
        shutdown: Default::default(),
        pushed: Default::default(),
        dropped: Default::default(),
        sessions: Mutex::new(Vec::new()),
    }
}

/// A random uid in UUID text form (from the standard library's per-process random hash keys,
/// the clock and a counter; unique enough to tell outlets apart).
fn new_uid() -> String {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let mut words = [0u64; 2];
    for (i, w) in words.iter_mut().enumerate() {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u64(COUNTER.fetch_add(1, Ordering::Relaxed));
        h.write_u64(local_clock().to_bits() ^ i as u64);
        h.write_u32(std::process::id());
        *w = h.finish();
    }
    let hex = format!("{:016x}{:016x}", words[0], words[1]);
    format!(
        "{}-{}-{}-{}-{}",
        &hex[..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..]
    )
}

/// This machine's host name (`localhost` when it cannot be read).
fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_owned())
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "localhost".into())
}

/// LSL's clock now: the monotonic clock in seconds, as liblsl's `local_clock()` reads it.
pub fn local_clock() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Maps host times (seconds since an `Instant` epoch) onto LSL's clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LslClock {
    /// LSL time of the epoch, s.
    pub epoch_lsl_s: f64,
}

impl LslClock {
    /// The mapping for host times counted from `epoch` (e.g. the acquisition epoch). On Linux
    /// `Instant` is `CLOCK_MONOTONIC` too, so the offset is exact up to the two clock reads.
    pub fn for_epoch(epoch: Instant) -> LslClock {
        let elapsed = epoch.elapsed().as_secs_f64();
        LslClock {
            epoch_lsl_s: local_clock() - elapsed,
        }
    }

    /// The LSL time of host time `host_time_s`.
    pub fn to_lsl(&self, host_time_s: f64) -> f64 {
        self.epoch_lsl_s + host_time_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_is_monotonic_and_maps_an_epoch() {
        let a = local_clock();
        let epoch = Instant::now();
        let clock = LslClock::for_epoch(epoch);
        let b = local_clock();
        assert!(a.is_finite() && b >= a);
        assert!(clock.to_lsl(0.0) >= a - 1e-6 && clock.to_lsl(0.0) <= b + 1e-6);
        assert_eq!(clock.to_lsl(2.5) - clock.to_lsl(0.0), 2.5);
    }

    #[test]
    fn uids_look_like_uuids_and_differ() {
        let (a, b) = (new_uid(), new_uid());
        assert_ne!(a, b);
        assert_eq!(a.len(), 36);
        assert_eq!(a.matches('-').count(), 4);
    }

    #[test]
    fn invalid_infos_are_refused() {
        let info = mocap::stream_info("armcap", "sim", 100.0, &[crate::kinematics::Side::Right]);
        assert!(validate(&info).is_ok());
        let empty = StreamInfo {
            name: String::new(),
            ..info.clone()
        };
        assert!(validate(&empty).is_err());
        let rate = StreamInfo {
            nominal_srate: f64::NAN,
            ..info
        };
        assert!(validate(&rate).is_err());
    }
}
