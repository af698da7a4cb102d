//! A mixed set-up as one link: the torso board wired on a serial port (a pty here) and an arm
//! board on UDP, both the same simulated subject, read by one acquisition thread through the
//! multi-port connector (`--port PTY --port udp://…`): the three sensors stream, the board table
//! has the serial board and the UDP board, both answer PINGs, and a cue reaches both.

use std::net::{SocketAddrV4, UdpSocket};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use armcap::acquisition::allow::AllowList;
use armcap::acquisition::boards::BoardsReport;
use armcap::acquisition::multi::MultiConnector;
use armcap::acquisition::{self, AcquisitionHandle, AcquisitionSettings, Command, Event, PortSpec};
use armcap::calibration::Cue;
use armcap::protocol::frame::{decode_cues, decode_frame, msg};
use armcap::sim::SimSettings;
use armcap::sim::boards::{BoardsSettings, SimBoards};
use serialport::TTYPort;

use crate::support::pty;

/// How long any one wait may take (loaded machine).
const WAIT: Duration = Duration::from_secs(60);

/// One acquisition thread reading the serial port `path` and a UDP socket on loopback.
fn start(path: &str, epoch: Instant) -> (AcquisitionHandle, Receiver<Event>) {
    let conn = MultiConnector::new(
        &[path.to_owned().into()],
        115_200,
        Some("127.0.0.1:0".parse().expect("addr")),
        AllowList::default(),
        epoch,
    );
    let mut s = AcquisitionSettings::new(PortSpec::Custom(Box::new(conn)));
    s.epoch = epoch;
    s.stats_interval = Duration::from_millis(20);
    let (tx, rx) = channel();
    (acquisition::spawn(s, tx).expect("acquisition"), rx)
}

/// The monitor's UDP port, from its intake report.
fn udp_address(rx: &Receiver<Event>, deadline: Instant) -> SocketAddrV4 {
    loop {
        assert!(Instant::now() < deadline, "no intake report");
        if let Ok(Event::Boards(b)) = rx.recv_timeout(WAIT)
            && let Some(i) = &b.intake
        {
            break i.bind.parse().expect("bind address");
        }
    }
}

/// The two simulated boards (torso on the cable, arm on UDP) and their ends of the links.
struct Boards {
    sim: SimBoards,
    master: TTYPort,
    arm: UdpSocket,
    to: SocketAddrV4,
    start: Instant,
}

/// What the test has seen so far.
#[derive(Default)]
struct Seen {
    samples: [u64; 3],
    serial_cue: bool,
    udp_cue: bool,
    serial_ping: bool,
    report: Option<BoardsReport>,
}

impl Seen {
    fn done(&self) -> bool {
        self.serial_cue && self.udp_cue && self.serial_ping && self.samples.iter().all(|n| *n > 100)
    }

    fn take(&mut self, rx: &Receiver<Event>) {
        for ev in rx.try_iter() {
            match ev {
                Event::Sample(s) => self.samples[usize::from(s.sample.sensor_id.min(2))] += 1,
                Event::Boards(b) => self.report = Some(*b),
                _ => {}
            }
        }
    }
}

fn tpose(bytes: &[u8]) -> bool {
    decode_cues(bytes).contains(&Some(Cue::TPose))
}

impl Boards {
    /// Real time: the boards send what they have, the torso board down its cable.
    fn send(&mut self) {
        let mut out = Vec::new();
        let dt = self.start.elapsed().as_secs_f64() - self.sim.time_s();
        self.sim.advance(dt, &mut out);
        for d in out {
            if d.board == 0 {
                std::io::Write::write_all(&mut self.master, &d.bytes).expect("pty");
            } else {
                let _ = self.arm.send_to(&d.bytes, self.to);
            }
        }
    }

    /// What the monitor sends each board (the serial board's PING, the cue), answered.
    fn answer(&mut self, seen: &mut Seen) {
        let mut buf = [0u8; 2048];
        if let Ok(n) = std::io::Read::read(&mut self.master, &mut buf) {
            seen.serial_cue |= tpose(&buf[..n]);
            seen.serial_ping |= buf[..n]
                .split(|b| *b == 0)
                .filter_map(|c| decode_frame(c).ok())
                .any(|f| f.msg_type == msg::PING);
            let mut reply = Vec::new();
            self.sim.receive(0, &buf[..n], &mut reply);
            for r in reply {
                std::io::Write::write_all(&mut self.master, &r.bytes).expect("pty");
            }
        }
        while let Ok((n, _)) = self.arm.recv_from(&mut buf) {
            seen.udp_cue |= tpose(&buf[..n]);
            let mut reply = Vec::new();
            self.sim.receive(1, &buf[..n], &mut reply);
            for r in reply {
                let _ = self.arm.send_to(&r.bytes, self.to);
            }
        }
    }
}

/// The board table has the serial board (owning the torso sensor) and the UDP board.
fn assert_both_boards(r: &BoardsReport) {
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
}

#[test]
fn a_wired_torso_board_and_a_wireless_arm_board_are_one_link() {
    let (mut master, path, _slave) = pty::pty();
    serialport::SerialPort::set_timeout(&mut master, Duration::from_millis(5)).expect("timeout");
    let arm = UdpSocket::bind("127.0.0.1:0").expect("bind");
    arm.set_nonblocking(true).expect("nonblocking");
    let (acq, rx) = start(&path, Instant::now());
    let deadline = Instant::now() + WAIT;
    let to = udp_address(&rx, deadline);
    let settings = BoardsSettings {
        groups: vec![vec![0], vec![1, 2]],
        ..BoardsSettings::default()
    };
    let sim = SimBoards::new(SimSettings::default(), &settings);
    let start = Instant::now();
    let mut b = Boards {
        sim,
        master,
        arm,
        to,
        start,
    };
    let mut cue = Vec::new();
    armcap::protocol::frame::encode_cue(Some(Cue::TPose), &mut cue);
    let (mut seen, mut cue_sent) = (Seen::default(), false);
    std::io::Write::write_all(&mut b.master, &[0]).expect("the lone delimiter first");
    while !seen.done() {
        assert!(
            Instant::now() < deadline,
            "samples {:?}, cue {}/{}, ping {}: {:?}",
            seen.samples,
            seen.serial_cue,
            seen.udp_cue,
            seen.serial_ping,
            seen.report
        );
        b.send();
        b.answer(&mut seen);
        seen.take(&rx);
        if !cue_sent && seen.samples.iter().all(|n| *n > 10) {
            acq.send(Command::Send(cue.clone()))
                .expect("acquisition alive");
            cue_sent = true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert_both_boards(&seen.report.expect("boards"));
    acq.shutdown();
}
