//! Soak: a simulated stream at full speed through decode → fusion → calibration → kinematics
//! (the session engine, `armcap::engine::Engine`) → recording (`armcap::recording::session::SessionWriter`),
//! checking that nothing is lost, no counter drifts and memory does not grow.
//!
//! - `soak_short` (default test set): [`SHORT_S`] simulated seconds, ~2 s in debug.
//! - `soak_long` (ignored): `ARMCAP_SOAK_S` simulated seconds (default 3600). Run with
//!   `cargo test --release --test domain soak -- --ignored --nocapture` (the filter matters:
//!   VmRSS is the whole test process's, so nothing else may run beside it);
//!   `ARMCAP_SOAK_RECORD=0` leaves the recording out (it writes ~150 MB per simulated hour to a
//!   temp dir, removed after).
//!
//! Torso uses the board quaternion, upper arm host 9-axis fusion, forearm host 6-axis fusion,
//! so both fusion paths run. The subject is calibrated (guided T-pose + N-pose, following the
//! engine's cues) early and again every [`RECALIBRATE_S`]. Checks, at the end:
//! decoder counters exact (bytes == fed, frames == messages, no error, no lost frame), health
//! samples == decoded samples per sensor with zero lost and zero invalid, every kinematic output
//! finite, recorded rows == decoded samples, and VmRSS growth after warm-up below
//! [`RSS_GROWTH_LIMIT_KB`].

use std::time::Instant;

use armcap::acquisition::timebase::Timebase;
use armcap::acquisition::{Event, LinkSnapshot, LinkState, TimedSample};
use armcap::config::Config;
use armcap::engine::{Engine, EngineCommand, EngineOptions};
use armcap::fusion::Mode;
use armcap::pipeline::CalibrationRequest;
use armcap::protocol::{Decoder, Message, Protocol, decoder_for};
use armcap::recording::session::{Session, SessionMeta, SessionSummary, SessionWriter};
use armcap::sim::{SimSettings, Simulator};

/// Simulated duration of the short soak, s (~2 s in debug).
const SHORT_S: f64 = 60.0;
/// Simulation step, s (one sample per sensor at 100 Hz).
const STEP_S: f64 = 0.01;
/// Calibrate again this often, simulated s.
const RECALIBRATE_S: f64 = 600.0;
/// First calibration request, simulated s.
const FIRST_CALIBRATION_S: f64 = 2.0;
/// Largest VmRSS growth tolerated after warm-up, kB.
const RSS_GROWTH_LIMIT_KB: i64 = 4096;
/// Warm-up before the RSS baseline is taken, as a fraction of the run.
const WARM_UP_FRACTION: f64 = 0.1;

fn rss_kb() -> i64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// What the run counted, for the checks and the report.
#[derive(Debug, Default)]
struct Tally {
    bytes: u64,
    messages: u64,
    samples: [u64; 3],
    outputs: u64,
    calibrations: u64,
    rss_base_kb: i64,
    rss_max_kb: i64,
    rss_end_kb: i64,
}

struct Rig {
    sim: Simulator,
    decoder: Box<dyn Decoder>,
    engine: Engine,
    timebase: Timebase,
    writer: Option<SessionWriter>,
    tally: Tally,
    buf: Vec<u8>,
    msgs: Vec<Message>,
}

fn config() -> Config {
    let mut cfg = Config::default();
    cfg.sensors[1].fusion = Mode::Host9d;
    cfg.sensors[2].fusion = Mode::Host6d;
    cfg.calibration.countdown_s = 1.0;
    cfg
}

impl Rig {
    fn new(record: Option<&std::path::Path>) -> Rig {
        let cfg = config();
        let writer = record.map(|dir| {
            SessionWriter::create(
                dir,
                &SessionMeta::new("sim", armcap::protocol::Protocol::Frame, 0.0),
            )
            .expect("session")
        });
        Rig {
            sim: Simulator::new(SimSettings::default()),
            decoder: decoder_for(Protocol::Frame),
            engine: Engine::new(&cfg, EngineOptions::default()),
            timebase: Timebase::new(),
            writer,
            tally: Tally::default(),
            buf: Vec::new(),
            msgs: Vec::new(),
        }
    }

    /// One step: simulate, decode, hand every message to the engine and the recorder.
    fn step(&mut self) {
        self.buf.clear();
        self.msgs.clear();
        self.sim.advance(STEP_S, &mut self.buf);
        let now = self.sim.time_s();
        self.tally.bytes += self.buf.len() as u64;
        self.decoder.feed(&self.buf, &mut self.msgs);
        if let Some(w) = &mut self.writer {
            w.write_raw(now, &self.buf).expect("write raw");
        }
        for m in self.msgs.drain(..) {
            self.tally.messages += 1;
            let ev = match m {
                Message::Sample(sample) => {
                    let id = usize::from(sample.sensor_id);
                    self.tally.samples[id] += 1;
                    let host_time_s = sample
                        .device_time_us
                        .map_or(now, |t| self.timebase.map(t, now));
                    if let Some(w) = &mut self.writer {
                        let name = ["torso", "upper_arm", "forearm"][id];
                        w.write_sample(host_time_s, name, &sample).expect("write");
                    }
                    Event::Sample(TimedSample {
                        host_time_s,
                        sample,
                    })
                }
                other => Event::Device(other),
            };
            self.engine.on_acquisition_event(&ev, now);
        }
        self.engine.on_frame(now);
    }

    /// Once a simulated second: link report, cue the subject, check the output, flush.
    fn each_second(&mut self, now: f64, next_calibration: &mut f64) {
        let snap = LinkSnapshot {
            state: LinkState::Connected { path: "sim".into() },
            stats: self.decoder.stats(),
            reconnects: 0,
            paused: false,
            protocol: armcap::protocol::Protocol::Frame,
        };
        self.engine.on_acquisition_event(&Event::Stats(snap), now);
        if now >= *next_calibration {
            let cmd = EngineCommand::Calibrate(CalibrationRequest::Guided);
            self.engine.on_command(cmd, now);
            self.tally.calibrations += 1;
            *next_calibration += RECALIBRATE_S;
        }
        self.sim.cue(now, self.engine.cue());
        if let Some(out) = self
            .engine
            .pipeline()
            .arm_output(armcap::kinematics::Side::Right)
        {
            self.tally.outputs += 1;
            let a = out.angles;
            let text = format!("{a:?} {:?}", out.positions);
            assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
        }
        if let Some(w) = &mut self.writer {
            w.flush(false).expect("flush");
        }
    }
}

/// Run `duration_s` simulated seconds; returns the tally after all checks passed.
fn soak(duration_s: f64, record: bool) -> Tally {
    let dir = tempfile::tempdir().expect("tempdir");
    let session = dir.path().join("session");
    let mut rig = Rig::new(record.then_some(session.as_path()));
    let steps = (duration_s / STEP_S).round() as u64;
    let per_second = (1.0 / STEP_S).round() as u64;
    let warm_up = (steps as f64 * WARM_UP_FRACTION) as u64;
    let mut next_calibration = FIRST_CALIBRATION_S;
    for i in 1..=steps {
        rig.step();
        if i % per_second == 0 {
            rig.each_second(rig.sim.time_s(), &mut next_calibration);
            let rss = rss_kb();
            rig.tally.rss_max_kb = rig.tally.rss_max_kb.max(rss);
            if i / per_second == warm_up / per_second {
                rig.tally.rss_base_kb = rss;
            }
        }
    }
    rig.tally.rss_end_kb = rss_kb();
    check_counts(&rig, duration_s);
    if let Some(w) = rig.writer.take() {
        w.finish(&SessionSummary::default()).expect("finish");
        check_recording(&session, &rig.tally);
    }
    rig.tally
}

fn check_counts(rig: &Rig, duration_s: f64) {
    let st = rig.decoder.stats();
    let t = &rig.tally;
    assert_eq!(st.bytes, t.bytes, "bytes == fed");
    assert_eq!(
        st.frames, t.messages,
        "every frame became exactly one message"
    );
    let errors = (
        st.crc_errors,
        st.framing_errors,
        st.parse_errors,
        st.lost_frames,
    );
    assert_eq!(errors, (0, 0, 0, 0), "a clean stream has no fault");
    let expected = (duration_s * 100.0).round() as u64;
    let now = rig.sim.time_s();
    for (id, &n) in t.samples.iter().enumerate() {
        assert!(n.abs_diff(expected) <= 1, "sensor {id}: {n} of ~{expected}");
        let h = rig.engine.health().sensor(id as u8, now).expect("health");
        assert_eq!((h.samples, h.lost, h.invalid), (n, 0, 0), "sensor {id}");
    }
    assert!(
        t.calibrations >= 1 && t.outputs > 0,
        "calibrated output: {t:?}"
    );
}

fn check_recording(dir: &std::path::Path, t: &Tally) {
    let s = Session::open(dir).expect("open session");
    let rows = s.samples().expect("samples").len() as u64;
    assert_eq!(rows, t.samples.iter().sum::<u64>(), "every sample recorded");
    let raw: u64 = s
        .raw_chunks()
        .expect("raw")
        .map(|c| c.expect("chunk").bytes.len() as u64)
        .sum();
    assert_eq!(raw, t.bytes, "every byte recorded");
}

#[test]
fn soak_short() {
    let t0 = Instant::now();
    let t = soak(SHORT_S, true);
    eprintln!("soak_short: {t:?} in {:.2} s", t0.elapsed().as_secs_f64());
}

#[test]
#[ignore = "long: cargo test --release --test domain soak -- --ignored --nocapture"]
fn soak_long() {
    let duration_s = std::env::var("ARMCAP_SOAK_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3600.0);
    let record = std::env::var("ARMCAP_SOAK_RECORD").map_or(true, |v| v != "0");
    let t0 = Instant::now();
    let t = soak(duration_s, record);
    let wall = t0.elapsed().as_secs_f64();
    eprintln!(
        "soak_long: {duration_s} simulated s in {wall:.1} s ({:.0}× real time), {} samples, \
         {} calibrations, {} outputs, VmRSS base {} kB max {} kB end {} kB",
        duration_s / wall,
        t.samples.iter().sum::<u64>(),
        t.calibrations,
        t.outputs,
        t.rss_base_kb,
        t.rss_max_kb,
        t.rss_end_kb
    );
    let growth = t.rss_end_kb - t.rss_base_kb;
    assert!(growth < RSS_GROWTH_LIMIT_KB, "VmRSS grew {growth} kB");
}
