//! The acquisition thread against a scripted source: pause/resume, host→device writes, user
//! reconnects, finite sources, and a partial frame cut by an unplug not gluing onto the next.

use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use armcap::acquisition::source::Connection;
use armcap::acquisition::{
    self, AcquisitionSettings, Command, Connector, Event, LinkError, LinkSnapshot, LinkState,
    OpenError, PortSpec, Source,
};
use armcap::protocol::frame::{self, RawSampleFrame};

/// How long any one wait may take (loaded machine).
const WAIT: Duration = Duration::from_secs(30);

/// What a scripted source does next.
enum Chunk {
    Bytes(Vec<u8>),
    Lose,
    End,
}

/// Each `connect` takes the next session; none queued = not plugged in; channel closed = gone.
struct Scripted {
    sessions: Receiver<Receiver<Chunk>>,
    writes: Arc<Mutex<Vec<u8>>>,
}

struct ScriptedSource {
    chunks: Receiver<Chunk>,
    writes: Arc<Mutex<Vec<u8>>>,
}

impl Connector for Scripted {
    fn connect(&mut self) -> Result<Connection, OpenError> {
        match self.sessions.try_recv() {
            Ok(chunks) => Ok(Connection {
                source: Box::new(ScriptedSource {
                    chunks,
                    writes: Arc::clone(&self.writes),
                }),
                path: "scripted".into(),
            }),
            Err(TryRecvError::Empty) => Err(OpenError::NotFound {
                path: "scripted".into(),
            }),
            Err(TryRecvError::Disconnected) => Err(OpenError::Ended),
        }
    }
    fn describe(&self) -> String {
        "scripted".into()
    }
}

impl Source for ScriptedSource {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        match self.chunks.recv_timeout(Duration::from_millis(5)) {
            Ok(Chunk::Bytes(b)) => {
                buf[..b.len()].copy_from_slice(&b);
                Ok(b.len())
            }
            Ok(Chunk::Lose) => Err(LinkError::Disconnected("pulled".into())),
            Ok(Chunk::End) => Err(LinkError::Ended),
            Err(_) => Ok(0),
        }
    }
    fn write(&mut self, bytes: &[u8]) -> Result<(), LinkError> {
        self.writes.lock().expect("lock").extend_from_slice(bytes);
        Ok(())
    }
}

struct Rig {
    sessions: Sender<Receiver<Chunk>>,
    writes: Arc<Mutex<Vec<u8>>>,
    events: Receiver<Event>,
    handle: acquisition::AcquisitionHandle,
    samples: Vec<u16>,
    links: Vec<LinkState>,
    stats: Option<LinkSnapshot>,
}

impl Rig {
    fn new() -> Rig {
        let (sessions, rx_sessions) = channel();
        let writes = Arc::new(Mutex::new(Vec::new()));
        let connector = Scripted {
            sessions: rx_sessions,
            writes: Arc::clone(&writes),
        };
        let mut settings = AcquisitionSettings::new(PortSpec::Custom(Box::new(connector)));
        settings.reconnect_interval = Duration::from_millis(10);
        settings.stats_interval = Duration::from_millis(10);
        let (tx, events) = channel();
        let handle = acquisition::spawn(settings, tx).expect("spawn");
        Rig {
            sessions,
            writes,
            events,
            handle,
            samples: vec![],
            links: vec![],
            stats: None,
        }
    }

    /// Plug in a new session; returns its chunk sender.
    fn plug(&mut self) -> Sender<Chunk> {
        let (tx, rx) = channel();
        self.sessions.send(rx).expect("connector alive");
        tx
    }

    fn until(&mut self, what: &str, done: impl Fn(&Rig) -> bool) {
        let deadline = Instant::now() + WAIT;
        while !done(self) {
            assert!(
                Instant::now() < deadline,
                "timed out waiting for {what}: {:?}",
                self.links
            );
            match self.events.recv_timeout(Duration::from_millis(50)) {
                Ok(Event::Sample(s)) => self
                    .samples
                    .push(s.sample.seq.map_or(0, |q| q.value) as u16),
                Ok(Event::Link(l)) => self.links.push(l),
                Ok(Event::Stats(s)) => self.stats = Some(s),
                Ok(
                    Event::Device(_)
                    | Event::CaptureStarted { .. }
                    | Event::CaptureStopped
                    | Event::Boards(_),
                )
                | Err(_) => {}
            }
        }
    }

    fn connections(&self) -> usize {
        self.links
            .iter()
            .filter(|l| matches!(l, LinkState::Connected { .. }))
            .count()
    }

    fn stat(&self, f: impl Fn(&LinkSnapshot) -> bool) -> bool {
        self.stats.as_ref().is_some_and(f)
    }
}

fn samples(seqs: std::ops::Range<u16>) -> Vec<u8> {
    let mut out = Vec::new();
    for s in seqs {
        let f = RawSampleFrame {
            sensor_id: 0,
            sample_seq: s,
            t_us: u32::from(s) * 10_000,
            quat: Some([16384, 0, 0, 0]),
            ..RawSampleFrame::default()
        };
        frame::encode_sample(s, &f, &mut out);
    }
    out
}

#[test]
fn pause_stops_forwarding_but_keeps_counting() {
    let mut rig = Rig::new();
    let dev = rig.plug();
    rig.until("connect", |r| r.connections() == 1);
    dev.send(Chunk::Bytes(samples(0..10))).expect("send");
    rig.until("10 samples", |r| r.samples.len() == 10);
    rig.handle.send(Command::Pause).expect("cmd");
    rig.until("paused", |r| r.stat(|s| s.paused));
    let b = samples(10..20);
    let total = (samples(0..10).len() + b.len()) as u64;
    dev.send(Chunk::Bytes(b)).expect("send");
    rig.until("bytes while paused", |r| r.stat(|s| s.stats.bytes == total));
    assert_eq!(rig.samples.len(), 10, "nothing forwarded while paused");
    assert_eq!(rig.stats.as_ref().map(|s| s.stats.frames), Some(20));
    rig.handle.send(Command::Resume).expect("cmd");
    rig.until("resumed", |r| r.stat(|s| !s.paused));
    dev.send(Chunk::Bytes(samples(20..25))).expect("send");
    rig.until("15 samples", |r| r.samples.len() == 15);
    assert_eq!(rig.samples[10..], [20, 21, 22, 23, 24]);
    assert!(rig.handle.shutdown());
}

#[test]
fn send_writes_to_the_device_and_reconnect_reopens() {
    let mut rig = Rig::new();
    let _dev1 = rig.plug();
    rig.until("connect", |r| r.connections() == 1);
    let mut ping = Vec::new();
    frame::encode_frame(frame::msg::PING, 0, &7u32.to_le_bytes(), &mut ping);
    rig.handle.send(Command::Send(ping.clone())).expect("cmd");
    let writes = Arc::clone(&rig.writes);
    // Before any sample the thread wakes the device with lone delimiters (stock sketches wait
    // for a byte; our firmware ignores empty frames), before or after the ping; nothing else
    // is written.
    let split = |w: &[u8]| {
        let at = w.windows(ping.len()).position(|x| x == ping.as_slice())?;
        Some(
            w[..at]
                .iter()
                .chain(&w[at + ping.len()..])
                .copied()
                .collect::<Vec<u8>>(),
        )
    };
    rig.until("ping and a wake byte", |_| {
        split(&writes.lock().expect("lock")).is_some_and(|rest| !rest.is_empty())
    });
    let w = writes.lock().expect("lock").clone();
    let rest = split(&w).expect("ping written");
    assert!(rest.iter().all(|&b| b == 0), "{w:?}");
    let _dev2 = rig.plug();
    rig.handle.send(Command::Reconnect).expect("cmd");
    rig.until("reconnect", |r| {
        r.connections() == 2 && r.stat(|s| s.reconnects == 1)
    });
    assert!(rig.links.contains(&LinkState::Disconnected {
        reason: "reconnect requested".into()
    }));
    assert!(rig.handle.shutdown());
}

#[test]
fn a_frame_cut_by_an_unplug_does_not_glue_onto_the_next_connection() {
    let mut rig = Rig::new();
    let dev1 = rig.plug();
    rig.until("connect", |r| r.connections() == 1);
    let whole = samples(0..2);
    let half = whole.len() / 2 + 3; // sample 0 whole, sample 1 cut in the middle
    dev1.send(Chunk::Bytes(whole[..half].to_vec()))
        .expect("send");
    dev1.send(Chunk::Lose).expect("send");
    rig.until("disconnect", |r| {
        r.links
            .iter()
            .any(|l| matches!(l, LinkState::Disconnected { .. }))
    });
    let dev2 = rig.plug();
    rig.until("reconnect", |r| r.connections() == 2);
    let next = samples(5..8);
    let total = (half + next.len()) as u64;
    dev2.send(Chunk::Bytes(next)).expect("send");
    rig.until("all bytes", |r| r.stat(|s| s.stats.bytes == total));
    assert_eq!(rig.samples, [0, 5, 6, 7]);
    let s = rig.stats.as_ref().expect("stats");
    assert_eq!(
        (s.stats.frames, s.stats.crc_errors, s.stats.framing_errors),
        (4, 0, 0)
    );
    assert_eq!(s.reconnects, 1);
    assert!(rig.handle.shutdown());
}

#[test]
fn a_finite_source_stops_and_reconnect_replays() {
    let mut rig = Rig::new();
    let dev1 = rig.plug();
    rig.until("connect", |r| r.connections() == 1);
    dev1.send(Chunk::Bytes(samples(0..3))).expect("send");
    dev1.send(Chunk::End).expect("send");
    rig.until("stopped", |r| r.links.last() == Some(&LinkState::Stopped));
    assert_eq!(rig.samples.len(), 3);
    let dev2 = rig.plug();
    rig.handle.send(Command::Reconnect).expect("cmd");
    rig.until("second run", |r| r.connections() == 2);
    dev2.send(Chunk::Bytes(samples(0..3))).expect("send");
    rig.until("replayed", |r| r.samples.len() == 6);
    drop(rig.events); // the app going away ends the thread too
    assert!(rig.handle.join.join().is_ok());
}

#[test]
fn erasing_baud_and_zero_timeout_are_refused() {
    let (tx, _rx) = channel();
    let mut s = AcquisitionSettings::new(PortSpec::Serial("/dev/ttyACM0".into()));
    s.baud = acquisition::ERASING_BAUD;
    let e = acquisition::spawn(s, tx.clone()).expect_err("1200 refused");
    assert!(e.to_string().contains("erases"), "{e}");
    let mut s = AcquisitionSettings::new(PortSpec::Serial("/dev/ttyACM0".into()));
    s.read_timeout = Duration::ZERO;
    assert!(acquisition::spawn(s, tx).is_err());
}
