//! A mixed set-up as one link: the torso board wired on a serial port (a pty here) and an arm
//! board on UDP, both the same simulated subject, read by one acquisition thread through the
//! multi-port connector (`--port PTY --port udp://…`): the three sensors stream, the board table
//! has the serial board and the UDP board, both answer PINGs, and a cue reaches both.

use std::net::{SocketAddrV4, UdpSocket};
use std::sync::mpsc::channel;
use std::time::{Duration, Instant};

use armcap::acquisition::allow::AllowList;
use armcap::acquisition::boards::BoardsReport;
use armcap::acquisition::multi::MultiConnector;
use armcap::acquisition::{self, AcquisitionSettings, Command, Event, PortSpec};
use armcap::protocol::frame::{decode_cues, decode_frame, msg};
use armcap::sim::SimSettings;
use armcap::sim::boards::{BoardsSettings, SimBoards};

use crate::support::pty;

/// How long any one wait may take (loaded machine).
const WAIT: Duration = Duration::from_secs(60);

#[test]
fn a_wired_torso_board_and_a_wireless_arm_board_are_one_link() {
    let (mut master, path, _slave) = pty::pty();
    serialport::SerialPort::set_timeout(&mut master, Duration::from_millis(5)).expect("timeout");
    let arm = UdpSocket::bind("127.0.0.1:0").expect("bind");
    arm.set_nonblocking(true).expect("nonblocking");
    let epoch = Instant::now();
    let conn = MultiConnector::new(
        &[path.clone().into()],
        115_200,
        Some("127.0.0.1:0".parse().expect("addr")),
        AllowList::default(),
        epoch,
    );
    let mut s = AcquisitionSettings::new(PortSpec::Custom(Box::new(conn)));
    s.epoch = epoch;
    s.stats_interval = Duration::from_millis(20);
    let (tx, rx) = channel();
    let acq = acquisition::spawn(s, tx).expect("acquisition");
    // The monitor's UDP port is in its intake report.
    let mut report: Option<BoardsReport> = None;
    let deadline = Instant::now() + WAIT;
    let to: SocketAddrV4 = loop {
        assert!(Instant::now() < deadline, "no intake report");
        if let Ok(Event::Boards(b)) = rx.recv_timeout(WAIT)
            && let Some(i) = &b.intake
        {
            break i.bind.parse().expect("bind address");
        }
    };
    let settings = BoardsSettings {
        groups: vec![vec![0], vec![1, 2]],
        ..BoardsSettings::default()
    };
    let mut boards = SimBoards::new(SimSettings::default(), &settings);
    let mut cue = Vec::new();
    armcap::protocol::frame::encode_cue(Some(armcap::calibration::Cue::TPose), &mut cue);
    let (mut samples, mut cue_sent) = ([0u64; 3], false);
    let (mut serial_cue, mut udp_cue, mut serial_ping) = (false, false, false);
    let mut buf = [0u8; 2048];
    let start = Instant::now();
    std::io::Write::write_all(&mut master, &[0]).expect("the lone delimiter first");
    while !(serial_cue && udp_cue && serial_ping && samples.iter().all(|n| *n > 100)) {
        assert!(
            Instant::now() < deadline,
            "samples {samples:?}, cue {serial_cue}/{udp_cue}, ping {serial_ping}: {report:?}"
        );
        // Real time: the boards send what they have, the torso board down its cable.
        let mut out = Vec::new();
        boards.advance(start.elapsed().as_secs_f64() - boards.time_s(), &mut out);
        for d in out {
            if d.board == 0 {
                std::io::Write::write_all(&mut master, &d.bytes).expect("pty");
            } else {
                let _ = arm.send_to(&d.bytes, to);
            }
        }
        // What the monitor sends each board: the serial board's PING and the cue.
        if let Ok(n) = std::io::Read::read(&mut master, &mut buf) {
            serial_cue |= decode_cues(&buf[..n]).contains(&Some(armcap::calibration::Cue::TPose));
            serial_ping |= buf[..n]
                .split(|b| *b == 0)
                .filter_map(|c| decode_frame(c).ok())
                .any(|f| f.msg_type == msg::PING);
            let mut reply = Vec::new();
            boards.receive(0, &buf[..n], &mut reply);
            for r in reply {
                std::io::Write::write_all(&mut master, &r.bytes).expect("pty");
            }
        }
        while let Ok((n, _)) = arm.recv_from(&mut buf) {
            udp_cue |= decode_cues(&buf[..n]).contains(&Some(armcap::calibration::Cue::TPose));
            let mut reply = Vec::new();
            boards.receive(1, &buf[..n], &mut reply);
            for r in reply {
                let _ = arm.send_to(&r.bytes, to);
            }
        }
        for ev in rx.try_iter() {
            match ev {
                Event::Sample(s) => samples[usize::from(s.sample.sensor_id.min(2))] += 1,
                Event::Boards(b) => report = Some(*b),
                _ => {}
            }
        }
        if !cue_sent && samples.iter().all(|n| *n > 10) {
            acq.send(Command::Send(cue.clone()))
                .expect("acquisition alive");
            cue_sent = true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let r = report.expect("boards");
    let names: Vec<&str> = r.boards.iter().map(|b| b.name.as_str()).collect();
    assert!(names.contains(&"serial port 0"), "{names:?}");
    assert!(
        names.iter().any(|n| n.starts_with("127.0.0.1:")),
        "{names:?}"
    );
    let serial = r
        .boards
        .iter()
        .find(|b| b.name == "serial port 0")
        .expect("serial");
    assert_eq!(serial.sensors, [0]);
    assert!(r.conflicts.is_empty(), "{:?}", r.conflicts);
    acq.shutdown();
}
