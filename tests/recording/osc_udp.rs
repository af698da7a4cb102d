//! OSC out: messages received on a real UDP socket on 127.0.0.1 decode, with a small parser
//! written here from the OSC 1.0 spec, into exactly the addresses and values sent.

use std::net::UdpSocket;
use std::sync::mpsc;
use std::time::Duration;

use armcap::recording::osc::{OscArg, OscFrame, OscHealth, OscSender};

/// Frames sent with nobody listening.
const SENDS: u64 = 2000;
/// They must all be sent within this (a blocked send never returns).
const SEND_DEADLINE: Duration = Duration::from_secs(30);

#[derive(Debug, PartialEq)]
enum Arg {
    F(f32),
    I(i32),
    S(String),
}

/// Read a NUL-terminated, 4-byte-padded OSC string at `*pos`.
fn osc_string(b: &[u8], pos: &mut usize) -> String {
    let end = b[*pos..].iter().position(|&c| c == 0).expect("NUL") + *pos;
    let s = String::from_utf8(b[*pos..end].to_vec()).expect("utf8");
    *pos = (end + 4) & !3;
    s
}

fn word(b: &[u8], pos: &mut usize) -> [u8; 4] {
    let w = [b[*pos], b[*pos + 1], b[*pos + 2], b[*pos + 3]];
    *pos += 4;
    w
}

fn decode(b: &[u8]) -> (String, Vec<Arg>) {
    assert_eq!(b.len() % 4, 0, "OSC packets are a multiple of 4 bytes");
    let mut pos = 0;
    let addr = osc_string(b, &mut pos);
    let tags = osc_string(b, &mut pos);
    assert!(tags.starts_with(','));
    let args = tags[1..]
        .chars()
        .map(|t| match t {
            'f' => Arg::F(f32::from_be_bytes(word(b, &mut pos))),
            'i' => Arg::I(i32::from_be_bytes(word(b, &mut pos))),
            's' => Arg::S(osc_string(b, &mut pos)),
            other => panic!("unexpected tag {other}"),
        })
        .collect();
    assert_eq!(pos, b.len(), "no trailing bytes");
    (addr, args)
}

fn receive(sock: &UdpSocket, n: usize) -> Vec<(String, Vec<Arg>)> {
    let mut buf = [0u8; 1500];
    (0..n)
        .map(|_| {
            let (len, _) = sock.recv_from(&mut buf).expect("datagram");
            decode(&buf[..len])
        })
        .collect()
}

#[test]
fn frames_and_health_arrive_as_documented() {
    let sock = UdpSocket::bind("127.0.0.1:0").expect("bind");
    sock.set_read_timeout(Some(Duration::from_secs(5)))
        .expect("timeout");
    let target = sock.local_addr().expect("addr").to_string();
    let mut tx = OscSender::new(&target).expect("sender");
    let frame = OscFrame {
        t_s: 12.5,
        side: None,
        angles_deg: [10.0, 90.0, -5.5, 45.25, 3.0],
        inclination_deg: [80.0, 120.5],
        joints_m: [
            [0.0, 0.2, 0.0],
            [0.0, 0.2, 0.18],
            [0.1, 0.1, 0.4],
            [0.3, 0.0, 0.5],
        ],
        segments_wxyz: [
            [1.0, 0.0, 0.0, 0.0],
            [0.5, 0.5, 0.5, 0.5],
            [0.0, 0.0, 0.0, 1.0],
        ],
    };
    tx.send_frame(&frame);
    tx.send_health(&OscHealth {
        segment: "forearm".into(),
        rate_hz: 99.5,
        age_ms: 12.0,
        lost: 3,
        invalid: 1,
    });
    tx.send("/armcap/marker", &[OscArg::Str("start".into())]);
    let got = receive(&sock, 11);
    assert_eq!(tx.sent, 11);
    let f = |v: &[f64]| v.iter().map(|&x| Arg::F(x as f32)).collect::<Vec<_>>();
    assert_eq!(
        got[0],
        (
            "/armcap/angles".into(),
            f(&[12.5, 10.0, 90.0, -5.5, 45.25, 3.0])
        )
    );
    assert_eq!(got[1], ("/armcap/joint/neck".into(), f(&[0.0, 0.2, 0.0])));
    assert_eq!(got[4], ("/armcap/joint/wrist".into(), f(&[0.3, 0.0, 0.5])));
    assert_eq!(
        got[6],
        ("/armcap/segment/upper_arm".into(), f(&[0.5, 0.5, 0.5, 0.5]))
    );
    assert_eq!(got[7].0, "/armcap/segment/forearm");
    assert_eq!(
        got[8],
        ("/armcap/inclination".into(), f(&[12.5, 80.0, 120.5]))
    );
    assert_eq!(
        got[9],
        (
            "/armcap/sensor/forearm/health".into(),
            vec![Arg::F(99.5), Arg::F(12.0), Arg::I(3), Arg::I(1)]
        )
    );
    assert_eq!(
        got[10],
        ("/armcap/marker".into(), vec![Arg::S("start".into())])
    );
}

#[test]
fn sending_with_nobody_listening_never_blocks() {
    // Bind and drop a socket to get a loopback port that is (almost surely) closed.
    let port = UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("port")
        .port();
    let mut tx = OscSender::new(&format!("127.0.0.1:{port}")).expect("sender");
    // A sender that blocked would never finish: send on a thread and give it a deadline far
    // beyond what the sends cost even on a loaded machine.
    let (done_tx, done) = mpsc::channel();
    std::thread::spawn(move || {
        for _ in 0..SENDS {
            tx.send_frame(&OscFrame::default());
        }
        let _ = done_tx.send(tx.sent + tx.failed);
    });
    let sent = done
        .recv_timeout(SEND_DEADLINE)
        .expect("the sends finished: nothing blocked");
    assert_eq!(sent, SENDS * 9);
}
