//! Live streaming out: a minimal Open Sound Control 1.0 encoder and a non-blocking UDP sender.
//!
//! Owns the OSC byte encoding and the address space below (also in `docs/FORMATS.md`). Must not
//! block or fail its caller: the socket is non-blocking, and a send that would block or is
//! refused (nobody listening) is counted and forgotten.
//!
//! Addresses (all floats are f32, angles in degrees, positions in metres, body frame):
//! - `/armcap/angles` `ffffff`: t (s), shoulder_plane, shoulder_elevation, shoulder_rotation,
//!   elbow_flexion, forearm_rotation.
//! - `/armcap/joint/<neck|shoulder|elbow|wrist>` `fff`: x, y, z position.
//! - `/armcap/segment/<torso|upper_arm|forearm>` `ffff`: calibrated orientation w, x, y, z.
//! - `/armcap/inclination` `fff`: t (s), humeral_inclination, forearm_inclination (the long
//!   axes' angles to the vertical, which no heading drift moves), after the segments.
//! - `/armcap/sensor/<segment>/health` `ffii`: rate_hz, age_ms, lost samples, invalid samples.
//!
//! With both arms tracked, each arm's frame goes under its side: `/armcap/right/angles`,
//! `/armcap/left/joint/elbow`, `/armcap/left/segment/forearm`, … (the torso under each), and the
//! health of the arm sensors is `/armcap/sensor/upper_arm_left/health`.

use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};

use crate::kinematics::{
    JointAngles, JointPositions, Segment, SegmentOrientations, Side, quat_to_wxyz,
};

/// Where `--osc` sends by default: loopback, the port many OSC tools listen on.
pub const DEFAULT_TARGET: &str = "127.0.0.1:9000";
/// Joint names of `/armcap/joint/<name>`, in the order of [`OscFrame::joints_m`].
pub const JOINTS: [&str; 4] = ["neck", "shoulder", "elbow", "wrist"];

/// One OSC argument.
#[derive(Clone, Debug, PartialEq)]
pub enum OscArg {
    /// 32-bit float, tag `f`.
    Float(f32),
    /// 32-bit signed integer, tag `i`.
    Int(i32),
    /// String, tag `s`.
    Str(String),
}

/// Append `s` as an OSC string: the bytes, a NUL, then NULs up to a multiple of 4.
fn push_padded_str(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(s.as_bytes());
    let pad = 4 - s.len() % 4;
    out.extend(std::iter::repeat_n(0u8, pad));
}

/// Encode one OSC message (address, type tags, big-endian arguments) into `out`.
pub fn encode_message(address: &str, args: &[OscArg], out: &mut Vec<u8>) {
    push_padded_str(out, address);
    let mut tags = String::with_capacity(args.len() + 1);
    tags.push(',');
    for a in args {
        tags.push(match a {
            OscArg::Float(_) => 'f',
            OscArg::Int(_) => 'i',
            OscArg::Str(_) => 's',
        });
    }
    push_padded_str(out, &tags);
    for a in args {
        match a {
            OscArg::Float(f) => out.extend_from_slice(&f.to_be_bytes()),
            OscArg::Int(i) => out.extend_from_slice(&i.to_be_bytes()),
            OscArg::Str(s) => push_padded_str(out, s),
        }
    }
}

/// What one live frame streams.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OscFrame {
    /// Time, seconds.
    pub t_s: f64,
    /// The arm, when both arms are tracked (its addresses start `/armcap/<side>/`).
    pub side: Option<Side>,
    /// shoulder_plane, shoulder_elevation, shoulder_rotation, elbow_flexion, forearm_rotation, °.
    pub angles_deg: [f64; 5],
    /// humeral_inclination, forearm_inclination, °.
    pub inclination_deg: [f64; 2],
    /// neck, shoulder, elbow, wrist positions, metres.
    pub joints_m: [[f64; 3]; 4],
    /// torso, upper_arm, forearm calibrated orientations, scalar-first.
    pub segments_wxyz: [[f64; 4]; 3],
}

impl OscFrame {
    /// The frame of one pipeline output.
    pub fn new(
        t_s: f64,
        segments: &SegmentOrientations,
        positions: &JointPositions,
        angles: &JointAngles,
    ) -> OscFrame {
        let p = positions;
        OscFrame {
            t_s,
            side: None,
            angles_deg: angles.values(),
            inclination_deg: [
                angles.humeral_inclination_deg,
                angles.forearm_inclination_deg,
            ],
            joints_m: [p.neck, p.shoulder, p.elbow, p.wrist].map(|v| v.to_array()),
            segments_wxyz: segments.as_array().map(quat_to_wxyz),
        }
    }
}

/// One sensor's health as streamed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OscHealth {
    /// Segment name.
    pub segment: String,
    /// Measured rate, Hz.
    pub rate_hz: f64,
    /// Age of the last sample, ms.
    pub age_ms: f64,
    /// Samples lost (sequence gaps).
    pub lost: u64,
    /// Invalid samples.
    pub invalid: u64,
}

fn floats(v: &[f64]) -> Vec<OscArg> {
    v.iter().map(|&x| OscArg::Float(x as f32)).collect()
}

fn count(n: u64) -> OscArg {
    OscArg::Int(i32::try_from(n).unwrap_or(i32::MAX))
}

/// The messages of one frame, in a fixed order.
pub fn frame_messages(f: &OscFrame) -> Vec<(String, Vec<OscArg>)> {
    let mut msgs = Vec::with_capacity(2 + JOINTS.len() + Segment::ALL.len());
    let root = match f.side {
        Some(side) => format!("/armcap/{side}"),
        None => "/armcap".to_string(),
    };
    let mut angles = vec![f.t_s];
    angles.extend_from_slice(&f.angles_deg);
    msgs.push((format!("{root}/angles"), floats(&angles)));
    for (name, p) in JOINTS.iter().zip(&f.joints_m) {
        msgs.push((format!("{root}/joint/{name}"), floats(p)));
    }
    for (name, q) in Segment::ALL.iter().map(|s| s.name()).zip(&f.segments_wxyz) {
        msgs.push((format!("{root}/segment/{name}"), floats(q)));
    }
    // Added after the older addresses, which keep their order.
    let [humeral, forearm] = f.inclination_deg;
    msgs.push((
        format!("{root}/inclination"),
        floats(&[f.t_s, humeral, forearm]),
    ));
    msgs
}

/// The health message of one sensor.
pub fn health_message(h: &OscHealth) -> (String, Vec<OscArg>) {
    let args = vec![
        OscArg::Float(h.rate_hz as f32),
        OscArg::Float(h.age_ms as f32),
        count(h.lost),
        count(h.invalid),
    ];
    (format!("/armcap/sensor/{}/health", h.segment), args)
}

/// A non-blocking OSC sender to one UDP target.
#[derive(Debug)]
pub struct OscSender {
    socket: UdpSocket,
    target: SocketAddr,
    buf: Vec<u8>,
    /// Datagrams handed to the OS.
    pub sent: u64,
    /// Datagrams not sent (would block, refused, unreachable).
    pub failed: u64,
}

impl OscSender {
    /// Resolve `HOST:PORT` and open a non-blocking socket for it.
    pub fn new(target: &str) -> std::io::Result<OscSender> {
        let target = target.to_socket_addrs()?.next().ok_or_else(|| {
            std::io::Error::new(std::io::ErrorKind::InvalidInput, "no address for target")
        })?;
        let local: SocketAddr = if target.is_ipv4() {
            ([0, 0, 0, 0], 0).into()
        } else {
            (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
        };
        let socket = UdpSocket::bind(local)?;
        socket.set_nonblocking(true)?;
        Ok(OscSender {
            socket,
            target,
            buf: Vec::with_capacity(128),
            sent: 0,
            failed: 0,
        })
    }

    /// The resolved target.
    pub fn target(&self) -> SocketAddr {
        self.target
    }

    /// Send one message; never blocks, never errors (failures are counted in `failed`).
    pub fn send(&mut self, address: &str, args: &[OscArg]) {
        self.buf.clear();
        encode_message(address, args, &mut self.buf);
        match self.socket.send_to(&self.buf, self.target) {
            Ok(_) => self.sent += 1,
            Err(_) => self.failed += 1,
        }
    }

    /// Send every message of a frame.
    pub fn send_frame(&mut self, f: &OscFrame) {
        for (addr, args) in frame_messages(f) {
            self.send(&addr, &args);
        }
    }

    /// Send one sensor's health.
    pub fn send_health(&mut self, h: &OscHealth) {
        let (addr, args) = health_message(h);
        self.send(&addr, &args);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodes_the_osc_spec_example() {
        // OSC 1.0 spec example: "/oscillator/4/frequency" ,f 440.0
        let mut out = Vec::new();
        encode_message("/oscillator/4/frequency", &[OscArg::Float(440.0)], &mut out);
        let mut want = b"/oscillator/4/frequency\0".to_vec();
        want.extend_from_slice(b",f\0\0");
        want.extend_from_slice(&[0x43, 0xdc, 0x00, 0x00]);
        assert_eq!(out, want);
    }

    #[test]
    fn pads_strings_and_ints() {
        let mut out = Vec::new();
        encode_message(
            "/abc",
            &[OscArg::Int(-2), OscArg::Str("hi".into())],
            &mut out,
        );
        let want: &[u8] = b"/abc\0\0\0\0,is\0\xff\xff\xff\xfehi\0\0";
        assert_eq!(out, want);
    }

    #[test]
    fn sending_to_nobody_never_blocks_or_errors() {
        let mut s = OscSender::new("127.0.0.1:9").expect("socket");
        for _ in 0..1000 {
            s.send("/x", &[OscArg::Float(1.0)]);
        }
        assert_eq!(s.sent + s.failed, 1000);
    }
}
