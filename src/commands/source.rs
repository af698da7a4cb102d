//! Building what a live command runs from the configuration and flags: the acquisition thread
//! on the serial port or the built-in simulator, or a recorded session to replay, each driving
//! one session engine with its sinks. The one place every live command (TUI, headless, record)
//! gets its source from.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;

use super::args::{MonitorArgs, SourceArgs, StartCalibration, describe_source};
use crate::acquisition::allow::AllowList;
use crate::acquisition::boards::BoardSettings;
use crate::acquisition::multi::MultiConnector;
use crate::acquisition::udp::{UdpConnector, parse_udp_port};
use crate::acquisition::{self, AcquisitionSettings, Connector, PortSpec, SerialConnector};
use crate::config::{Config, SourceKind};
use crate::engine::driver::{Driver, ReplayDrive};
use crate::engine::live::LiveSession;
use crate::engine::replay::Replayer;
use crate::engine::{Engine, EngineCommand, EngineOptions, LslSink, LslStamp, OscSink};
use crate::pipeline::CalibrationRequest;
use crate::protocol::decoder_for;
use crate::recording::osc::OscSender;
use crate::recording::session::Session;
use crate::sim::SimConnector;

/// The configuration a replay runs with: the session's own (sensors, body, calibration),
/// with this invocation's UI settings and its `--side`, `--heading`, `--height` and
/// `--segments` (as `export` takes them).
pub fn replay_config(dir: &Path, live: &Config, args: &SourceArgs) -> anyhow::Result<Config> {
    let session =
        Session::open(dir).with_context(|| format!("cannot open session {}", dir.display()))?;
    let recorded = session.meta.segment_lengths_m;
    let opts = crate::engine::export::ExportOptions {
        side: args.side,
        heading: args.heading,
        segments_m: (args.height.is_some() || args.segments.is_some())
            .then(|| crate::config::resolve_lengths(recorded, args.height, args.segments)),
        ..crate::engine::export::ExportOptions::default()
    };
    let (mut cfg, notes) = crate::engine::export::session_config(&session.meta, &opts)
        .with_context(|| format!("cannot replay session {}", dir.display()))?;
    for n in notes {
        log::warn!("{}: {n}", dir.display());
    }
    cfg.ui = live.ui.clone();
    Ok(cfg)
}

/// Start what `cfg` and `args` describe: a live source (acquisition thread) or a replay.
pub fn start(cfg: &Config, args: &MonitorArgs) -> anyhow::Result<Driver> {
    let label = describe_source(cfg, args.replay.as_deref());
    let mut engine = Engine::new(
        cfg,
        EngineOptions {
            can_record: args.replay.is_none(),
            source_label: label,
            ..EngineOptions::default()
        },
    );
    if let Some(target) = &args.source.osc {
        let sender = OscSender::new(target).with_context(|| format!("--osc {target}"))?;
        engine.add_sink(Box::new(OscSink::new(sender)));
    }
    load_mag_calibrations(&mut engine);
    if let Some(name) = &args.source.subject {
        let (profile, new) = super::args::subject_profile(cfg, name)?;
        if new {
            save_subject_profile(&profile);
        }
        engine.set_subject(profile, 0.0, unix_now_s());
    }
    let lsl = args.source.lsl || cfg.lsl.enabled;
    let mut driver = match &args.replay {
        Some(dir) => {
            if lsl {
                let sink = LslSink::new(
                    &cfg.lsl,
                    engine.source_label(),
                    LslStamp::Playback,
                    cfg.body.arms().sides(),
                );
                engine.add_sink(Box::new(sink));
            }
            start_replay(dir, cfg, engine, args.speed)?
        }
        None => start_live(cfg, engine, args.speed.unwrap_or(1.0), lsl)?,
    };
    if let Some(c) = args.source.calibrate {
        let req = match c {
            StartCalibration::Guided => CalibrationRequest::Guided,
            StartCalibration::Tpose => CalibrationRequest::TPoseOnly,
        };
        match driver.command(EngineCommand::Calibrate(req)).reply {
            Some(Ok(m)) => log::info!("{m}"),
            Some(Err(e)) => anyhow::bail!("--calibrate: {e}"),
            None => {}
        }
    }
    Ok(driver)
}

fn start_live(cfg: &Config, mut engine: Engine, speed: f64, lsl: bool) -> anyhow::Result<Driver> {
    let epoch = Instant::now();
    if lsl {
        let source = match cfg.source.kind {
            SourceKind::Sim => "sim",
            SourceKind::Serial | SourceKind::Udp => cfg.source.port.as_str(),
        };
        let clock = LslStamp::Session(crate::lsl::LslClock::for_epoch(epoch));
        engine.add_sink(Box::new(LslSink::new(
            &cfg.lsl,
            source,
            clock,
            cfg.body.arms().sides(),
        )));
    }
    let connector: Box<dyn Connector> = match cfg.source.kind {
        _ if !cfg.source.also.is_empty() => Box::new(multi_connector(cfg, epoch)?),
        SourceKind::Sim => {
            let sim = SimConnector::new(cfg.simulator_settings(), speed);
            engine.set_probe(sim.probe());
            Box::new(sim)
        }
        SourceKind::Serial => Box::new(SerialConnector {
            path: PathBuf::from(&cfg.source.port),
            baud: cfg.source.baud,
            read_timeout: acquisition::DEFAULT_READ_TIMEOUT,
        }),
        SourceKind::Udp => Box::new(udp_connector(cfg, epoch)?),
    };
    let allow =
        AllowList::parse(&cfg.source.allow).map_err(|e| anyhow::anyhow!("source.allow: {e}"))?;
    let mut settings = AcquisitionSettings::new(PortSpec::Custom(connector));
    settings.baud = cfg.source.baud;
    settings.epoch = epoch;
    settings.boards = BoardSettings { allow };
    // Wireless boards speak the frame protocol; the UDP socket (and a multi-port link) wraps
    // their frames in it.
    let protocol = match cfg.source.kind {
        _ if !cfg.source.also.is_empty() => crate::protocol::Protocol::Frame,
        SourceKind::Udp => crate::protocol::Protocol::Frame,
        _ => cfg.source.protocol,
    };
    settings.decoder = Box::new(move || decoder_for(protocol));
    let (tx, rx) = std::sync::mpsc::channel();
    let what = describe_source(cfg, None);
    let acq = acquisition::spawn(settings, tx).with_context(|| what.clone())?;
    Ok(Driver::Live(Box::new(LiveSession::new(
        engine, acq, rx, epoch,
    ))))
}

/// The UDP socket of `[source] port = "udp://ADDR:PORT"`, with the allow-list.
fn udp_connector(cfg: &Config, epoch: Instant) -> anyhow::Result<UdpConnector> {
    let bind = match parse_udp_port(&cfg.source.port) {
        Some(Ok(a)) => a,
        Some(Err(e)) => anyhow::bail!("{e}"),
        None => anyhow::bail!("{}: not a udp:// port", cfg.source.port),
    };
    let allow =
        AllowList::parse(&cfg.source.allow).map_err(|e| anyhow::anyhow!("source.allow: {e}"))?;
    Ok(UdpConnector::new(bind, allow, epoch))
}

/// `port` and `also` as one link: the serial paths and the UDP port.
fn multi_connector(cfg: &Config, epoch: Instant) -> anyhow::Result<MultiConnector> {
    let mut serial = Vec::new();
    let mut udp = None;
    for p in std::iter::once(&cfg.source.port).chain(&cfg.source.also) {
        match parse_udp_port(p) {
            Some(Ok(a)) => udp = Some(a),
            Some(Err(e)) => anyhow::bail!("{e}"),
            None => {
                crate::acquisition::source::check_port_path(std::path::Path::new(p))?;
                serial.push(PathBuf::from(p));
            }
        }
    }
    let allow =
        AllowList::parse(&cfg.source.allow).map_err(|e| anyhow::anyhow!("source.allow: {e}"))?;
    Ok(MultiConnector::new(
        &serial,
        cfg.source.baud,
        udp,
        allow,
        epoch,
    ))
}

fn start_replay(
    dir: &Path,
    cfg: &Config,
    engine: Engine,
    speed: Option<f64>,
) -> anyhow::Result<Driver> {
    let session =
        Session::open(dir).with_context(|| format!("cannot open session {}", dir.display()))?;
    let (timeline, notes) = crate::engine::offline::recorded_timeline(&session, cfg)
        .with_context(|| format!("reading the calibrations of {}", dir.display()))?;
    let calibrated = timeline.is_some();
    let replayer = Replayer::open(&session, timeline)
        .with_context(|| format!("cannot replay {}", dir.display()))?;
    if replayer.is_empty() {
        anyhow::bail!(
            "{}: {}: nothing to replay",
            dir.display(),
            crate::engine::feed::SessionFeed::EMPTY
        );
    }
    for n in notes {
        log::warn!("replay: {n}");
    }
    if !calibrated {
        log::info!("replay: the session recorded no calibration (press c to calibrate)");
    }
    let mut drive = ReplayDrive::new(engine, replayer);
    if let Some(s) = speed {
        let wall = drive.wall_s();
        drive.replayer.set_speed(s, wall);
    }
    Ok(Driver::Replay(Box::new(drive)))
}

/// Apply the saved magnetometer calibrations, if any.
fn load_mag_calibrations(engine: &mut Engine) {
    let Some(path) = crate::config::magstore::magcal_path() else {
        return;
    };
    match crate::config::magstore::load(&path) {
        Ok(cals) if !cals.is_empty() => {
            log::info!("magnetometer calibrations loaded from {}", path.display());
            engine.pipeline_mut().set_mag_calibrations(&cals);
        }
        Ok(_) => {}
        Err(e) => log::warn!("magnetometer calibrations not loaded: {e}"),
    }
}

/// Seconds since the Unix epoch now.
fn unix_now_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Write a subject profile the engine handed out (a calibration, an assignment, a save).
pub fn save_subject_profile(profile: &crate::config::subjects::SubjectProfile) {
    let dir = match super::args::subjects_dir() {
        Ok(d) => d,
        Err(e) => return log::error!("subject {} not saved: {e}", profile.name),
    };
    match crate::config::subjects::save(&dir, profile) {
        Ok(path) => log::info!("subject {} saved to {}", profile.name, path.display()),
        Err(e) => log::error!("subject {} not saved: {e}", profile.name),
    }
}

/// Save magnetometer calibrations that just finished.
pub fn save_mag_calibrations(
    cals: &std::collections::BTreeMap<u8, crate::fusion::magcal::MagCalibration>,
) {
    let Some(path) = crate::config::magstore::magcal_path() else {
        log::warn!("magnetometer calibrations not saved: no HOME or XDG_DATA_HOME");
        return;
    };
    match crate::config::magstore::save(&path, cals) {
        Ok(()) => log::info!("magnetometer calibrations saved to {}", path.display()),
        Err(e) => log::error!("magnetometer calibrations not saved: {e}"),
    }
}
