//! End-to-end acquisition through real pseudo-terminals: fault accounting, no lost intact
//! samples, and reconnect through a re-pointed symlink (as `/dev/serial/by-id/…` behaves).

use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use armcap::acquisition::health::{HealthSettings, HealthTracker};
use armcap::acquisition::{self, AcquisitionSettings, Event, LinkSnapshot, LinkState, PortSpec};

use crate::support::pty::{self, FaultStream, Ledger, Rng, pty, repoint, write_chunked};

/// How long any one wait may take (debug build, loaded machine).
const WAIT: Duration = Duration::from_secs(30);

/// Everything a test saw on the event channel.
#[derive(Default)]
struct Seen {
    samples: Vec<(u8, u16)>,
    links: Vec<LinkState>,
    last_stats: Option<LinkSnapshot>,
    health: HealthTracker,
}

impl Seen {
    fn take(&mut self, ev: Event) {
        self.health.on_event(&ev, 0.0);
        match ev {
            Event::Sample(s) => {
                let seq = s.sample.seq.map_or(u32::MAX, |q| q.value);
                self.samples.push((s.sample.sensor_id, seq as u16));
            }
            Event::Link(l) => self.links.push(l),
            Event::Stats(st) => self.last_stats = Some(st),
            Event::Device(_)
            | Event::CaptureStarted { .. }
            | Event::CaptureStopped
            | Event::Boards(_) => {}
        }
    }

    /// Drain events until `done` holds or the (generous) deadline passes.
    fn until(&mut self, rx: &Receiver<Event>, done: impl Fn(&Seen) -> bool) {
        let deadline = Instant::now() + WAIT;
        while !done(self) {
            let left = deadline.saturating_duration_since(Instant::now());
            assert!(!left.is_zero(), "timed out; links seen: {:?}", self.links);
            if let Ok(ev) = rx.recv_timeout(left) {
                self.take(ev);
            }
        }
    }

    fn connected_to(&self, path: &str) -> bool {
        self.links
            .iter()
            .any(|l| matches!(l, LinkState::Connected { path: p } if p == path))
    }
}

fn settings(port: PortSpec) -> AcquisitionSettings {
    AcquisitionSettings {
        reconnect_interval: Duration::from_millis(50),
        stats_interval: Duration::from_millis(20),
        ..AcquisitionSettings::new(port)
    }
}

fn check_counters(snap: &LinkSnapshot, seen: &Seen, want: &Ledger) {
    let s = snap.stats;
    assert_eq!(s.bytes, want.bytes, "bytes");
    assert_eq!(s.frames, want.frames, "frames");
    assert_eq!(s.crc_errors, want.crc_errors, "crc_errors");
    assert_eq!(s.framing_errors, want.framing_errors, "framing_errors");
    assert_eq!(s.parse_errors, want.parse_errors, "parse_errors");
    assert_eq!(s.lost_frames, want.lost_frames, "lost_frames");
    assert_eq!(
        seen.samples, want.intact,
        "every intact sample exactly once, in order"
    );
    for id in pty::SENSORS {
        let h = seen.health.sensor(id, 0.0).expect("sensor seen");
        assert_eq!(h.samples, want.samples[&id], "samples of {id}");
        assert_eq!(
            h.lost,
            want.lost.get(&id).copied().unwrap_or(0),
            "lost of {id}"
        );
        assert_eq!(
            h.invalid,
            want.invalid.get(&id).copied().unwrap_or(0),
            "invalid of {id}"
        );
    }
}

#[test]
fn faulty_stream_counts_every_fault_and_keeps_every_intact_sample() {
    let (mut master, path, _keep) = pty();
    let (tx, rx) = channel();
    let handle =
        acquisition::spawn(settings(PortSpec::Serial(path.clone().into())), tx).expect("spawn");
    let mut seen = Seen {
        health: HealthTracker::new(HealthSettings::DEFAULT),
        ..Seen::default()
    };
    seen.until(&rx, |s| s.connected_to(&path));

    let mut device = FaultStream::new(7);
    let mut bytes = device.bytes(1500);
    device.unknown_type(&mut bytes);
    for _ in 0..100 {
        device.round(&mut bytes);
    }
    // Loss at the very end is invisible until a later frame arrives: end on a clean round.
    device.clean_round(&mut bytes);
    let want = device.ledger.clone();
    assert!(want.crc_errors > 20 && want.framing_errors > 40 && want.lost_frames > 40);
    assert!(want.invalid.values().sum::<u64>() > 20, "{want:?}");
    write_chunked(&mut master, &bytes, &mut Rng::new(3));

    // Samples are sent before the stats that count their bytes, so this is everything.
    seen.until(&rx, |s| {
        s.last_stats
            .as_ref()
            .is_some_and(|l| l.stats.bytes == want.bytes)
    });
    assert!(handle.shutdown(), "thread ended cleanly");
    for ev in rx.try_iter() {
        seen.take(ev);
    }
    let snap = seen.last_stats.clone().expect("stats");
    assert_eq!(snap.reconnects, 0);
    check_counters(&snap, &seen, &want);
}

#[test]
fn unplug_and_replug_at_the_same_symlink_resumes_counting() {
    let dir = tempfile::tempdir().expect("tempdir");
    let link = dir.path().join("usb-Arduino_Due-if00");
    let (mut master_a, path_a, keep_a) = pty();
    repoint(&link, &path_a);
    let (tx, rx) = channel();
    let handle = acquisition::spawn(settings(PortSpec::Serial(link.clone())), tx).expect("spawn");
    let mut seen = Seen::default();
    seen.until(&rx, |s| s.connected_to(&path_a));

    let mut device = FaultStream::new(11);
    let part1 = device.bytes(400);
    write_chunked(&mut master_a, &part1, &mut Rng::new(5));
    let (n1, bytes1) = (device.ledger.intact.len(), device.ledger.bytes);
    // Unplug only once every byte is counted: bytes still in the pty die with it.
    seen.until(&rx, |s| {
        s.samples.len() == n1
            && s.last_stats
                .as_ref()
                .is_some_and(|l| l.stats.bytes == bytes1)
    });

    // Unplug: the device side closes; the port node disappears.
    drop(master_a);
    drop(keep_a);
    seen.until(&rx, |s| {
        s.links
            .iter()
            .any(|l| matches!(l, LinkState::Disconnected { .. }))
    });

    // Replug as a new device node behind the same symlink; the device kept counting.
    let (mut master_b, path_b, _keep_b) = pty();
    repoint(&link, &path_b);
    seen.until(&rx, |s| {
        s.links
            .iter()
            .filter(|l| matches!(l, LinkState::Connected { .. }))
            .count()
            == 2
    });
    assert!(seen.connected_to(&path_b), "{:?}", seen.links);
    for _ in 0..10 {
        device.unplugged_round();
    }
    let lost_while_unplugged = 30;
    // The firmware's leading zero, then a clean first round: the new decoder's link-sequence
    // baseline is an intact frame, so the expected link loss is exact.
    let mut part2 = vec![0];
    device.ledger.bytes += 1;
    device.clean_round(&mut part2);
    for _ in 0..400 {
        device.round(&mut part2);
    }
    device.clean_round(&mut part2);
    write_chunked(&mut master_b, &part2, &mut Rng::new(6));
    let want = device.ledger.clone();
    seen.until(&rx, |s| s.samples.len() == want.intact.len());
    seen.until(&rx, |s| {
        s.last_stats
            .as_ref()
            .is_some_and(|l| l.stats.bytes == want.bytes)
    });
    assert!(handle.shutdown());
    let snap = seen.last_stats.clone().expect("stats");
    assert_eq!(snap.reconnects, 1);
    assert_eq!(seen.samples, want.intact);
    // Counters are cumulative across the reconnect. The new connection starts a new link
    // sequence baseline, so link-level loss covers only gaps seen within a connection.
    assert_eq!(snap.stats.bytes, want.bytes);
    assert_eq!(snap.stats.frames, want.frames);
    assert_eq!(snap.stats.crc_errors, want.crc_errors);
    assert_eq!(snap.stats.framing_errors, want.framing_errors);
    assert_eq!(
        snap.stats.lost_frames,
        want.lost_frames - lost_while_unplugged
    );
    // Per-sensor sequences persist, so samples missed while unplugged count as lost.
    let lost: u64 = (0..3)
        .map(|id| seen.health.sensor(id, 0.0).expect("s").lost)
        .sum();
    let per: Vec<u64> = (0..3)
        .map(|id| seen.health.sensor(id, 0.0).expect("s").lost)
        .collect();
    assert_eq!(
        lost,
        want.lost.values().sum::<u64>(),
        "{per:?} {:?}",
        want.lost
    );
}

/// Throughput of the whole path (pty → thread → decoder → channel). Run with:
/// `cargo test --release --test pty throughput -- --ignored --nocapture`
#[test]
#[ignore = "measurement; run in --release"]
fn throughput_through_a_pty() {
    const ROUNDS: usize = 70_000;
    let (mut master, path, _keep) = pty();
    let (tx, rx) = channel();
    let handle =
        acquisition::spawn(settings(PortSpec::Serial(path.clone().into())), tx).expect("spawn");
    let mut seen = Seen::default();
    seen.until(&rx, |s| s.connected_to(&path));
    let mut device = FaultStream::clean(1);
    let bytes = device.bytes(ROUNDS);
    let n = device.ledger.intact.len();
    let t0 = Instant::now();
    // The writer hands the master back: closing it would hang up the pty and the kernel
    // discards whatever the reader has not taken yet.
    let writer = std::thread::spawn(move || {
        write_chunked(&mut master, &bytes, &mut Rng::new(1));
        master
    });
    let mut got = 0usize;
    while got < n {
        match rx.recv_timeout(Duration::from_secs(20)).expect("events") {
            Event::Sample(_) => got += 1,
            Event::Stats(s) => {
                assert!(t0.elapsed() < Duration::from_secs(60), "{got}/{n}: {s:?}");
                seen.last_stats = Some(s);
            }
            _ => {}
        }
    }
    let dt = t0.elapsed().as_secs_f64();
    let _master = writer.join().expect("writer");
    let mb = device.ledger.bytes as f64 / 1e6;
    println!(
        "{n} samples, {mb:.2} MB in {dt:.3} s: {:.1} MB/s, {:.0} samples/s",
        mb / dt,
        n as f64 / dt
    );
    assert!(handle.shutdown());
}
