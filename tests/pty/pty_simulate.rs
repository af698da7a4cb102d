//! `armcap simulate --pty` serves the simulator on a real pseudo-terminal that the acquisition
//! thread reads like a board: clean frames, three sensors at the requested rate.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc::channel;
use std::time::{Duration, Instant};

use armcap::acquisition::health::HealthTracker;
use armcap::acquisition::{self, AcquisitionSettings, Event, PortSpec};

use crate::support::pty;

/// Samples each sensor must deliver (1.5 s at the requested 50 Hz).
const SAMPLES: u64 = 75;
/// How long they may take (debug build, loaded machine); the simulator runs longer.
const WAIT: Duration = Duration::from_secs(60);

#[test]
fn simulate_pty_streams_clean_frames_at_the_requested_rate() {
    let mut child = pty::spawn(
        Command::new(env!("CARGO_BIN_EXE_armcap"))
            .args(["simulate", "--pty", "--rate", "50", "--duration", "120"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null()),
    )
    .expect("start armcap simulate");
    let mut first = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut first)
        .expect("path line");
    let path = first.trim().to_string();
    assert!(path.starts_with("/dev/"), "{path:?}");

    let (tx, rx) = channel();
    let settings = AcquisitionSettings::new(PortSpec::Serial(path.into()));
    let epoch = settings.epoch;
    let handle = acquisition::spawn(settings, tx).expect("spawn");
    let mut health = HealthTracker::default();
    // Until every sensor has delivered its share, however long a loaded machine takes.
    let enough = |h: &HealthTracker| {
        (0..3).all(|id| {
            h.sensor(id, epoch.elapsed().as_secs_f64())
                .is_some_and(|s| s.samples >= SAMPLES)
        })
    };
    let deadline = Instant::now() + WAIT;
    while !enough(&health) {
        let ev = rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .expect("samples from every sensor before the deadline");
        health.on_event(&ev, epoch.elapsed().as_secs_f64());
        if matches!(ev, Event::Link(acquisition::LinkState::Disconnected { .. })) {
            panic!("lost the simulator's pty: {ev:?}");
        }
    }
    assert!(handle.shutdown());
    let pid = child.id().to_string();
    let _ = pty::status(Command::new("kill").args(["-TERM", &pid]));
    assert!(
        child.wait().expect("wait").success(),
        "SIGTERM is a clean exit"
    );

    let link = health.link().expect("stats").stats;
    assert_eq!(
        (link.crc_errors, link.framing_errors, link.parse_errors),
        (0, 0, 0)
    );
    assert_eq!(link.lost_frames, 0);
    for id in 0..3 {
        let s = health
            .sensor(id, epoch.elapsed().as_secs_f64())
            .expect("sensor");
        let r = s.device_rate_hz.expect("device rate");
        assert!((45.0..=55.0).contains(&r), "sensor {id}: {r} Hz");
        assert_eq!((s.lost, s.invalid), (0, 0));
    }
}
