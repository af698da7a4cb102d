//! The LSL outlet over real loopback sockets, spoken to byte by byte as liblsl does: a UDP
//! `LSL:shortinfo` query and an `LSL:timedata` probe, TCP `LSL:fullinfo`, and a
//! `LSL:streamfeed/110` feed (header, the two test patterns, then the pushed samples).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{Ipv4Addr, TcpStream, UdpSocket};
use std::time::{Duration, Instant};

use armcap::lsl::{LslOutlet, OutletSettings, Scope, mocap, wire};

use crate::support::lsl;

/// Generous deadline for each exchange.
const DEADLINE: Duration = Duration::from_secs(30);

fn outlet(name: &str) -> LslOutlet {
    let settings = OutletSettings {
        scope: Scope::Machine,
        ..OutletSettings::default()
    };
    LslOutlet::open_with(
        mocap::stream_info(
            name,
            "armcap:test",
            100.0,
            &[armcap::kinematics::Side::Right],
        ),
        &settings,
    )
    .expect("open")
}

fn udp_exchange(to_port: u16, request: &[u8]) -> String {
    let sock = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).expect("bind");
    sock.set_read_timeout(Some(DEADLINE)).expect("timeout");
    let me = sock.local_addr().expect("addr").port();
    let text = String::from_utf8_lossy(request).replace("RETURN", &me.to_string());
    sock.send_to(text.as_bytes(), (Ipv4Addr::LOCALHOST, to_port))
        .expect("send");
    let mut buf = vec![0u8; 65536];
    let (n, _) = sock.recv_from(&mut buf).expect("a reply");
    String::from_utf8_lossy(&buf[..n]).into_owned()
}

#[test]
fn udp_service_port_answers_queries_and_clock_probes() {
    let _turn = lsl::outlets_only();
    let name = format!("udp-{}", std::process::id());
    let o = outlet(&name);
    let service = o.ports().1;
    let q = format!("LSL:shortinfo\r\nsession_id='default' and name='{name}'\r\nRETURN 77\r\n");
    let reply = udp_exchange(service, q.as_bytes());
    assert!(reply.starts_with("77\r\n<?xml"), "{reply}");
    assert!(reply.contains(&format!("<name>{name}</name>")));
    assert!(reply.contains(&format!("<uid>{}</uid>", o.uid())));
    assert!(
        reply.contains("<desc />"),
        "short info has no channel descriptions"
    );
    let reply = udp_exchange(service, b"LSL:timedata\r\n5 1000.25\r\n");
    let parts: Vec<f64> = reply
        .split_whitespace()
        .map(|p| p.parse().expect("number"))
        .collect();
    assert_eq!(&parts[..2], &[5.0, 1000.25]);
    assert!(parts[3] >= parts[2], "sent after received");
}

fn connect(port: u16) -> TcpStream {
    let s = TcpStream::connect((Ipv4Addr::LOCALHOST, port)).expect("connect");
    s.set_read_timeout(Some(DEADLINE)).expect("timeout");
    s
}

#[test]
fn full_info_carries_every_channel_label() {
    let _turn = lsl::outlets_only();
    let o = outlet("fullinfo-test");
    let mut s = connect(o.ports().0);
    s.write_all(b"LSL:fullinfo\r\n").expect("request");
    let mut xml = String::new();
    s.read_to_string(&mut xml).expect("reply, then close");
    for ch in mocap::channels(&[armcap::kinematics::Side::Right]) {
        assert!(
            xml.contains(&format!("<label>{}</label>", ch.label)),
            "{}",
            ch.label
        );
    }
    assert!(xml.contains("<type>MoCap</type>") && xml.contains("<unit>degrees</unit>"));
}

fn read_exact_n(r: &mut impl Read, n: usize) -> Vec<u8> {
    let mut buf = vec![0u8; n];
    r.read_exact(&mut buf).expect("bytes");
    buf
}

#[test]
fn feed_opens_with_test_patterns_then_streams_the_pushed_samples() {
    let _turn = lsl::outlets_only();
    let o = outlet("feed-test");
    let mut s = connect(o.ports().0);
    let request = format!(
        "LSL:streamfeed/110 {}\r\nNative-Byte-Order: 1234\r\nValue-Size: 4\r\n\
         Max-Buffer-Length: 1000\r\n\r\n",
        o.uid()
    );
    s.write_all(request.as_bytes()).expect("request");
    let mut r = BufReader::new(s);
    let mut head = Vec::new();
    loop {
        let mut line = String::new();
        r.read_line(&mut line).expect("header line");
        if line == "\r\n" {
            break;
        }
        head.push(line);
    }
    assert_eq!(head[0], "LSL/110 200 OK\r\n");
    assert!(head.contains(&format!("UID: {}\r\n", o.uid())));
    let sample_len = 1 + 8 + 4 * mocap::CHANNEL_COUNT;
    for offset in wire::TEST_PATTERN_OFFSETS {
        let mut want = Vec::new();
        let pattern = wire::test_pattern(mocap::CHANNEL_COUNT, offset);
        wire::encode_sample(&mut want, wire::TEST_PATTERN_TIMESTAMP, &pattern);
        assert_eq!(
            read_exact_n(&mut r, sample_len),
            want,
            "test pattern {offset}"
        );
    }
    let start = Instant::now();
    while o.stats().inlets == 0 {
        assert!(start.elapsed() < DEADLINE, "feed never registered");
        std::thread::yield_now();
    }
    let values = mocap::sample(None);
    for k in 0..3 {
        o.push(&values, 100.0 + f64::from(k)).expect("push");
    }
    for k in 0..3 {
        let mut want = Vec::new();
        wire::encode_sample(&mut want, 100.0 + f64::from(k), &values);
        assert_eq!(read_exact_n(&mut r, sample_len), want, "sample {k}");
    }
    assert!(o.push(&[1.0], 0.0).is_err(), "wrong channel count refused");
}

#[test]
fn another_streams_uid_is_not_found() {
    let _turn = lsl::outlets_only();
    let o = outlet("uid-test");
    let mut s = connect(o.ports().0);
    s.write_all(b"LSL:streamfeed/110 not-this-one\r\n\r\n")
        .expect("request");
    let mut reply = String::new();
    s.read_to_string(&mut reply).expect("status, then close");
    assert_eq!(reply, "LSL/110 404 Not found\r\n");
}
