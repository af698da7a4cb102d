//! The acquisition thread on a real UDP socket on loopback: a simulated board streaming while
//! a neighbour (refused by the allow-list) floods 10 000 datagrams/s, an allowed sender sends
//! junk (random bytes, cut frames, empty and oversized datagrams) and another floods valid
//! frames: every datagram lands in exactly one counter, the queue never holds more than its
//! capacity, the board's frames all arrive or are counted lost, and it still streams after.
//! Host → board frames (the engine's cues, the board layer's PINGs) reach the board's address
//! and nobody else's.

use std::net::{SocketAddrV4, UdpSocket};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use armcap::acquisition::allow::AllowList;
use armcap::acquisition::boards::BoardsReport;
use armcap::acquisition::intake::IntakeStats;
use armcap::acquisition::udp::UdpConnector;
use armcap::acquisition::{
    self, AcquisitionHandle, AcquisitionSettings, Command, Event, LinkState,
};
use armcap::acquisition::{PortSpec, TimedSample};
use armcap::protocol::frame::{self, RawSampleFrame, decode_cues, decode_frame, msg};
use armcap::sim::SimSettings;
use armcap::sim::boards::{BoardsSettings, Datagram, SimBoards};
use armcap::sim::rng::Rng;

/// How long any one wait may take (loaded machine).
const WAIT: Duration = Duration::from_secs(60);
/// The neighbour's flood: datagrams per second, and for how long.
const FLOOD_PER_S: u64 = 10_000;
const FLOOD_S: f64 = 1.5;

struct Monitor {
    acq: Option<AcquisitionHandle>,
    rx: Receiver<Event>,
    port: u16,
    samples: Vec<TimedSample>,
    boards: Option<BoardsReport>,
}

impl Monitor {
    fn start(allow: &[String], queue: usize) -> Monitor {
        let epoch = Instant::now();
        let bind: SocketAddrV4 = "127.0.0.1:0".parse().expect("addr");
        let allow = AllowList::parse(allow).expect("allow-list");
        let conn = UdpConnector::new(bind, allow, epoch).with_queue(queue);
        let mut s = AcquisitionSettings::new(PortSpec::Custom(Box::new(conn)));
        s.epoch = epoch;
        s.stats_interval = Duration::from_millis(20);
        let (tx, rx) = channel();
        let acq = acquisition::spawn(s, tx).expect("acquisition thread");
        let mut m = Monitor {
            acq: Some(acq),
            rx,
            port: 0,
            samples: Vec::new(),
            boards: None,
        };
        let deadline = Instant::now() + WAIT;
        while m.port == 0 {
            assert!(Instant::now() < deadline, "never connected");
            if let Ok(Event::Link(LinkState::Connected { path })) = m.rx.recv_timeout(WAIT) {
                let port = path.rsplit(':').next().and_then(|p| p.parse().ok());
                m.port = port.expect("udp://127.0.0.1:PORT");
            }
        }
        m
    }

    fn addr(&self) -> SocketAddrV4 {
        SocketAddrV4::new(std::net::Ipv4Addr::LOCALHOST, self.port)
    }

    fn take(&mut self, ev: Event) {
        match ev {
            Event::Sample(s) => self.samples.push(s),
            Event::Boards(b) => self.boards = Some(*b),
            _ => {}
        }
    }

    /// Take events until `done` holds: block once, then take what is queued.
    fn until(&mut self, what: &str, done: impl Fn(&Monitor) -> bool) {
        let deadline = Instant::now() + WAIT;
        while !done(self) {
            let left = deadline.saturating_duration_since(Instant::now());
            assert!(
                !left.is_zero(),
                "timed out waiting for {what}: {:?}",
                self.boards
            );
            if let Ok(ev) = self.rx.recv_timeout(left) {
                self.take(ev);
                let queued: Vec<Event> = self.rx.try_iter().collect();
                for ev in queued {
                    self.take(ev);
                }
            }
        }
    }

    /// Take the events that arrive within `d` (block once, then what is queued, repeatedly).
    fn take_for(&mut self, d: Duration) {
        let until = Instant::now() + d;
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            match self.rx.recv_timeout(left) {
                Ok(ev) => {
                    self.take(ev);
                    let queued: Vec<Event> = self.rx.try_iter().collect();
                    for ev in queued {
                        self.take(ev);
                    }
                }
                Err(_) => break,
            }
        }
    }

    fn intake(&self) -> IntakeStats {
        self.boards
            .as_ref()
            .and_then(|b| b.intake.clone())
            .unwrap_or_default()
    }

    fn send(&self, c: Command) {
        if let Some(a) = &self.acq {
            a.send(c).expect("acquisition alive");
        }
    }
}

impl Drop for Monitor {
    fn drop(&mut self) {
        if let Some(a) = self.acq.take() {
            a.shutdown();
        }
    }
}

fn socket() -> (UdpSocket, SocketAddrV4) {
    let s = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let a = match s.local_addr().expect("addr") {
        std::net::SocketAddr::V4(a) => a,
        other => panic!("{other}"),
    };
    (s, a)
}

/// `seconds` of one simulated board carrying sensor `id`.
fn board_datagrams(id: u8, seconds: f64) -> Vec<Datagram> {
    let settings = BoardsSettings {
        groups: vec![vec![id]],
        ..BoardsSettings::default()
    };
    let mut b = SimBoards::new(SimSettings::default(), &settings);
    let mut out = Vec::new();
    while b.time_s() < seconds {
        b.advance(0.01, &mut out);
    }
    out.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
    out
}

fn frames_in(d: &[u8]) -> u64 {
    d.split(|b| *b == 0)
        .filter(|c| !c.is_empty())
        .filter(|c| decode_frame(c).is_ok())
        .count() as u64
}

/// One valid SAMPLE frame of sensor `id` numbered `k`.
fn sample_frame(id: u8, k: u16) -> Vec<u8> {
    let s = RawSampleFrame {
        sensor_id: id,
        sample_seq: k,
        t_us: 1000 * u32::from(k),
        quat: Some([16384, 0, 0, 0]),
        ..RawSampleFrame::default()
    };
    let mut w = Vec::new();
    frame::encode_sample(k, &s, &mut w);
    w
}

/// What the junk sender sent, by the counter it must land in.
#[derive(Default, Debug)]
struct Junk {
    malformed: u64,
    empty: u64,
    oversized: u64,
    accepted_truncated: u64,
}

fn send_junk(s: &UdpSocket, to: SocketAddrV4, n: u64) -> Junk {
    let mut rng = Rng::new(5);
    let mut j = Junk::default();
    for k in 0..n {
        let len = 1 + (rng.next_u64() % 200) as usize;
        let d: Vec<u8> = match k % 6 {
            0 => (0..len).map(|_| 1 + (rng.next_u64() % 255) as u8).collect(),
            1 => (0..len).map(|_| (rng.next_u64() % 4) as u8).collect(),
            2 => {
                let f = sample_frame(3, k as u16);
                f[..f.len() / 2].to_vec()
            }
            3 => Vec::new(),
            4 => vec![0x55; 2000],
            _ => {
                let mut f = sample_frame(4, k as u16);
                f.extend_from_slice(&[7, 1, 2]);
                f
            }
        };
        match k % 6 {
            0..=2 => j.malformed += 1,
            3 => j.empty += 1,
            4 => j.oversized += 1,
            _ => j.accepted_truncated += 1,
        }
        let _ = s.send_to(&d, to);
    }
    j
}

/// The four senders of the flood test: the board, the junk sender, the valid flood (all three
/// allowed) and the refused neighbour.
struct Senders {
    good: (UdpSocket, SocketAddrV4),
    junk: (UdpSocket, SocketAddrV4),
    valid: (UdpSocket, SocketAddrV4),
    neighbour: (UdpSocket, SocketAddrV4),
}

impl Senders {
    fn new() -> Senders {
        Senders {
            good: socket(),
            junk: socket(),
            valid: socket(),
            neighbour: socket(),
        }
    }

    /// The allow-list: everyone but the neighbour.
    fn allowed(&self) -> Vec<String> {
        [self.good.1, self.junk.1, self.valid.1]
            .iter()
            .map(ToString::to_string)
            .collect()
    }
}

/// Send `stream` from `from` to `to` in real time on its own thread; gives the socket back.
fn stream_in_real_time(
    from: UdpSocket,
    stream: Vec<Datagram>,
    to: SocketAddrV4,
) -> std::thread::JoinHandle<UdpSocket> {
    std::thread::spawn(move || {
        let start = Instant::now();
        for d in &stream {
            let due = Duration::from_secs_f64(d.at_s);
            std::thread::sleep(due.saturating_sub(start.elapsed()));
            let _ = from.send_to(&d.bytes, to);
        }
        from
    })
}

/// The neighbour: [`FLOOD_PER_S`] datagrams/s of valid frames for [`FLOOD_S`], paced in 10 ms
/// batches on its own thread; gives how many it sent and how long that took.
fn flood(neighbour: UdpSocket, to: SocketAddrV4) -> std::thread::JoinHandle<(u64, Duration)> {
    std::thread::spawn(move || {
        let (start, mut sent) = (Instant::now(), 0u64);
        let total = (FLOOD_PER_S as f64 * FLOOD_S) as u64;
        let frame = sample_frame(0, 1);
        while sent < total {
            let due = (start.elapsed().as_secs_f64() * FLOOD_PER_S as f64) as u64;
            while sent < due.min(total) {
                let _ = neighbour.send_to(&frame, to);
                sent += 1;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        (sent, start.elapsed())
    })
}

/// An allowed sender flooding valid frames at 20 000/s for 1 s: over its frame budget.
fn flood_valid_frames(valid: &UdpSocket, to: SocketAddrV4) {
    let start = Instant::now();
    for k in 0..20_000u16 {
        let _ = valid.send_to(&sample_frame(9, k), to);
        if k % 20 == 19 {
            let due = Duration::from_micros(50 * u64::from(k));
            std::thread::sleep(due.saturating_sub(start.elapsed()));
        }
    }
}

/// One more datagram of the board once all is quiet, sent until the board's frames plus its
/// lost ones are every frame it numbered: the board is not stalled, and any loss shows.
fn send_last_until_accounted(m: &mut Monitor, good: &UdpSocket, name: &str) {
    let to = m.addr();
    let last = board_datagrams(0, 3.2).pop().expect("datagram");
    // Every frame the board numbered up to its last one (the same simulated board, run on).
    let numbered = last
        .bytes
        .split(|b| *b == 0)
        .filter_map(|c| decode_frame(c).ok())
        .map(|f| u64::from(f.link_seq) + 1)
        .max()
        .expect("frames");
    let arrived = |m: &Monitor| {
        m.boards
            .as_ref()
            .and_then(|r| r.boards.iter().find(|b| b.name == name))
            .is_some_and(|b| b.frames + b.lost_frames == numbered)
    };
    // Sent until it is in (a full queue may drop one; again, it is a duplicate, not a frame).
    let deadline = Instant::now() + WAIT;
    while !arrived(m) {
        assert!(
            Instant::now() < deadline,
            "the board's last datagram: {:?}",
            m.boards
        );
        let _ = good.send_to(&last.bytes, to);
        m.take_for(Duration::from_millis(100));
    }
}

/// Every datagram the intake received is in exactly one of its outcome counters.
fn all_counted(i: &IntakeStats) -> bool {
    let counted = i.accepted
        + i.not_allowed
        + i.oversized
        + i.empty
        + i.malformed
        + i.rate_limited
        + i.queue_full
        + i.too_many_senders;
    counted == i.datagrams
}

/// The neighbour, the junk and the valid flood each landed in their counters; the queue held
/// no more than `queue`.
fn assert_intake(i: &IntakeStats, flood_sent: u64, junk: &Junk, neighbour: &str, queue: usize) {
    assert!(i.not_allowed > flood_sent * 8 / 10, "the neighbour: {i:?}");
    assert!(
        i.rejected.iter().any(|r| r == neighbour),
        "named: {:?}",
        i.rejected
    );
    assert_eq!(i.empty, junk.empty, "{i:?}");
    assert_eq!(i.oversized, junk.oversized, "{i:?}");
    assert!(i.malformed >= junk.malformed, "{i:?} {junk:?}");
    assert!(i.truncated >= junk.accepted_truncated, "{i:?}");
    assert!(
        i.rate_limited > 0,
        "the valid flood went over its budget: {i:?}"
    );
    // The queue is a bounded channel of the configured size (its high-water mark is capped at
    // that bound, so comparing the two proves nothing): the configured size is the one in use,
    // and the queue carried the stream.
    assert_eq!(i.queue_capacity, queue as u64, "bounded queue: {i:?}");
    assert!(i.queue_max >= 1, "the queue carried the stream: {i:?}");
}

/// The board `name` streamed through the flood (more than half of its `good_frames`), and only
/// its sensor 0 and the allowed senders' ids came through.
fn assert_the_board_streamed_on(m: &Monitor, name: &str, good_frames: u64) {
    let report = m.boards.clone().expect("boards");
    assert!(report.boards.len() <= 3, "{:?}", report.boards);
    let b = report
        .boards
        .iter()
        .find(|b| b.name == name)
        .expect("the board");
    println!("the board: {b:?}");
    assert!(
        b.frames > good_frames / 2,
        "it streamed through the flood: {b:?}"
    );
    // The neighbour's sensor-0 frames never did (the board's sequence is the only one).
    assert!(
        m.samples
            .iter()
            .all(|s| [0, 4, 9].contains(&s.sample.sensor_id))
    );
}

#[test]
fn a_flood_and_junk_are_counted_and_dropped_and_the_board_streams_on() {
    let senders = Senders::new();
    let queue = 32;
    let mut m = Monitor::start(&senders.allowed(), queue);
    let to = m.addr();
    let Senders {
        good: (good, good_at),
        junk: (junk, _),
        valid: (valid, _),
        neighbour: (neighbour, neighbour_at),
    } = senders;
    // The board streams for 3 s in real time on its own thread.
    let stream = board_datagrams(0, 3.0);
    let good_frames: u64 = stream.iter().map(|d| frames_in(&d.bytes)).sum();
    let board = stream_in_real_time(good, stream, to);
    // The floods start once the board is in (a board's first frames give the baseline its
    // loss is counted from).
    m.until("the board's first frames", |m| {
        m.samples.iter().any(|s| s.sample.sensor_id == 0)
    });
    let flood = flood(neighbour, to);
    let junk_sent = send_junk(&junk, to, 3000);
    flood_valid_frames(&valid, to);
    let (flood_sent, flood_took) = flood.join().expect("flood");
    let good = board.join().expect("board");
    send_last_until_accounted(&mut m, &good, &good_at.to_string());
    m.until("every datagram counted", |m| all_counted(&m.intake()));
    let i = m.intake();
    println!(
        "flood: neighbour {flood_sent} datagrams in {:.2} s; kernel drops on the socket: {:?}; \
         intake {i:?}",
        flood_took.as_secs_f64(),
        kernel_drops(m.port)
    );
    assert_intake(&i, flood_sent, &junk_sent, &neighbour_at.to_string(), queue);
    assert_the_board_streamed_on(&m, &good_at.to_string(), good_frames);
}

/// The kernel's drop count of the UDP socket on `port` (`/proc/net/udp`), for the report.
fn kernel_drops(port: u16) -> Option<u64> {
    let t = std::fs::read_to_string("/proc/net/udp").ok()?;
    let want = format!(":{port:04X}");
    t.lines()
        .skip(1)
        .map(|l| l.split_whitespace().collect::<Vec<_>>())
        .find(|f| f.get(1).is_some_and(|a| a.ends_with(&want)))
        .and_then(|f| f.last()?.parse().ok())
}

#[test]
fn host_frames_reach_the_board_that_sent_and_nobody_else() {
    let (board, board_at) = socket();
    let (neighbour, neighbour_at) = socket();
    board
        .set_read_timeout(Some(Duration::from_millis(100)))
        .expect("timeout");
    neighbour
        .set_read_timeout(Some(Duration::from_millis(10)))
        .expect("timeout");
    let mut m = Monitor::start(&[board_at.to_string()], 64);
    let to = m.addr();
    let mut stream = board_datagrams(1, 60.0).into_iter();
    for d in stream.by_ref().take(30) {
        board.send_to(&d.bytes, to).expect("send");
    }
    for k in 0..20 {
        neighbour.send_to(&sample_frame(2, k), to).expect("send");
    }
    m.until("the board's samples", |m| m.samples.len() >= 20);
    assert!(
        m.samples.iter().all(|s| s.sample.sensor_id == 1),
        "only the board's"
    );
    let mut cue = Vec::new();
    frame::encode_cue(Some(armcap::calibration::Cue::TPose), &mut cue);
    m.send(Command::Send(cue));
    let (mut got_cue, mut got_ping) = (false, false);
    let deadline = Instant::now() + WAIT;
    let mut buf = [0u8; 2048];
    while !(got_cue && got_ping) {
        assert!(Instant::now() < deadline, "cue {got_cue}, ping {got_ping}");
        if let Ok((n, from)) = board.recv_from(&mut buf) {
            assert_eq!(from.port(), m.port, "from the monitor's own port");
            got_cue |= decode_cues(&buf[..n]).contains(&Some(armcap::calibration::Cue::TPose));
            got_ping |= buf[..n]
                .split(|b| *b == 0)
                .filter_map(|c| decode_frame(c).ok())
                .any(|f| f.msg_type == msg::PING);
        }
        // The board keeps streaming (and so keeps being pinged).
        if let Some(d) = stream.next() {
            let _ = board.send_to(&d.bytes, to);
        }
    }
    assert!(
        neighbour.recv_from(&mut buf).is_err(),
        "the refused sender gets nothing"
    );
    let _ = neighbour_at;
}

/// Percentile `p` (0..1) of sorted `v`.
fn percentile(v: &[Duration], p: f64) -> Duration {
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// When each (sensor, sample number) was sent.
type SentAt = std::sync::Arc<std::sync::Mutex<std::collections::HashMap<(u8, u16), Instant>>>;

/// An acquisition thread on a UDP socket that takes everyone; its address.
fn start_open(epoch: Instant) -> (AcquisitionHandle, Receiver<Event>, SocketAddrV4) {
    let conn = UdpConnector::new(
        "127.0.0.1:0".parse().expect("addr"),
        AllowList::default(),
        epoch,
    );
    let mut s = AcquisitionSettings::new(PortSpec::Custom(Box::new(conn)));
    s.epoch = epoch;
    let (tx, rx) = channel();
    let acq = acquisition::spawn(s, tx).expect("acquisition");
    let deadline = Instant::now() + WAIT;
    let port = loop {
        assert!(Instant::now() < deadline, "never connected");
        if let Ok(Event::Link(LinkState::Connected { path })) = rx.recv_timeout(WAIT) {
            break path
                .rsplit(':')
                .next()
                .and_then(|p| p.parse::<u16>().ok())
                .expect("port");
        }
    };
    (
        acq,
        rx,
        SocketAddrV4::new(std::net::Ipv4Addr::LOCALHOST, port),
    )
}

/// Five boards at 200 Hz for `seconds`, one SAMPLE per datagram stamped on the session clock,
/// sent from their own sockets on one thread; records when each was sent in `sent`.
fn send_five_boards(
    epoch: Instant,
    to: SocketAddrV4,
    seconds: f64,
    sent: &SentAt,
) -> std::thread::JoinHandle<()> {
    let sent = std::sync::Arc::clone(sent);
    std::thread::spawn(move || {
        let socks: Vec<UdpSocket> = (0..5).map(|_| socket().0).collect();
        let mut k = 0u32;
        while k < (seconds * 200.0) as u32 {
            let due = Duration::from_secs_f64(f64::from(k) / 200.0);
            std::thread::sleep(due.saturating_sub(epoch.elapsed()));
            for (b, s) in socks.iter().enumerate() {
                let f = RawSampleFrame {
                    sensor_id: b as u8,
                    sample_seq: k as u16,
                    t_us: epoch.elapsed().as_micros() as u32,
                    quat: Some([16384, 0, 0, 0]),
                    ..RawSampleFrame::default()
                };
                let mut d = Vec::new();
                frame::encode_sample(k as u16, &f, &mut d);
                let at = Instant::now();
                if s.send_to(&d, to).is_ok() {
                    sent.lock().expect("lock").insert((b as u8, k as u16), at);
                }
            }
            k += 1;
        }
    })
}

/// Feed an engine the events until `until` as the monitor does (block once, take what is
/// queued, then a frame); the time from each sample's send to its having been applied.
fn measure(rx: &Receiver<Event>, epoch: Instant, until: Instant, sent: &SentAt) -> Vec<Duration> {
    use armcap::config::Config;
    use armcap::engine::{Engine, EngineOptions};
    let mut engine = Engine::new(&Config::default(), EngineOptions::default());
    let mut lat = Vec::new();
    while Instant::now() < until {
        let Ok(first) = rx.recv_timeout(Duration::from_millis(50)) else {
            continue;
        };
        let queued: Vec<Event> = std::iter::once(first).chain(rx.try_iter()).collect();
        for ev in queued {
            let now = epoch.elapsed().as_secs_f64();
            let key = match &ev {
                Event::Sample(s) => s.sample.seq.map(|q| (s.sample.sensor_id, q.value as u16)),
                _ => None,
            };
            let _ = engine.on_acquisition_event(&ev, now);
            let applied = Instant::now();
            if let Some(at) = key.and_then(|k| sent.lock().expect("lock").get(&k).copied()) {
                lat.push(applied.duration_since(at));
            }
        }
        let _ = engine.on_frame(epoch.elapsed().as_secs_f64());
    }
    lat
}

/// Latency from a datagram's arrival to the output frame it completes, on loopback: five boards
/// at 200 Hz (one SAMPLE per datagram, its `t_us` on the session clock) sent by this process,
/// taken in by the real socket, queue, acquisition thread and decoder chain, then by the engine
/// as the monitor takes events (block once, take what is queued). A frame for instant `t_k` is
/// made just before the first sample later than `t_k` is applied, so "applied" is when the
/// frame it completes exists. Prints median, p90, p99 and max. Not part of the default suite (a
/// timing, on a shared machine):
/// `cargo test --release --test pty udp_latency -- --ignored --nocapture`.
#[test]
#[ignore]
fn udp_latency_from_datagram_to_output_frame() {
    const SECONDS: f64 = 8.0;
    let epoch = Instant::now();
    let (acq, rx, to) = start_open(epoch);
    let sent = SentAt::default();
    let sender = send_five_boards(epoch, to, SECONDS, &sent);
    let until = epoch + Duration::from_secs_f64(SECONDS + 0.5);
    let mut lat = measure(&rx, epoch, until, &sent);
    sender.join().expect("sender");
    acq.shutdown();
    lat.sort_unstable();
    assert!(lat.len() > 5000, "{} samples measured", lat.len());
    let (p50, p90, p99) = (
        percentile(&lat, 0.5),
        percentile(&lat, 0.9),
        percentile(&lat, 0.99),
    );
    println!(
        "datagram → output frame over {} samples: median {p50:?}, p90 {p90:?}, p99 {p99:?}, max {:?}",
        lat.len(),
        lat[lat.len() - 1]
    );
    assert!(p99 < Duration::from_millis(5), "p99 {p99:?}");
}
