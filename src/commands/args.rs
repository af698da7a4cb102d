//! The flags of the live commands (`armcap`, `monitor`, `record`) and the resolution of the
//! configuration they override: files (see [`config::config_files`]) < flags, one place.
//!
//! Owns which flag combinations make sense (a flag is honoured or refused, never ignored). Must
//! not start anything: [`super::source`] builds the source from what this resolves.

use std::path::{Path, PathBuf};

use crate::config::subjects::{self, SubjectProfile};
use crate::config::{self, Config, SourceKind};

/// Where data comes from and how to read it: flags shared by every live command.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct SourceArgs {
    /// Configuration file to use instead of ~/.config/armcap/config.toml and ./config.toml.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Serial port path, `udp://ADDR:PORT` for wireless boards on UDP (e.g.
    /// `udp://0.0.0.0:47800`), or `sim` for the built-in simulated subject. Given more than
    /// once, every port is read as one link (a wired board and wireless boards; frame protocol).
    #[arg(long, short = 'p', value_name = "PATH|udp://ADDR:PORT|sim")]
    pub port: Vec<String>,
    /// Baud rate, 300..4000000 (1200 is refused: it erases an Arduino Due).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(300..=4_000_000))]
    pub baud: Option<u32>,
    /// Wire protocol: auto, frame, teapot or text.
    #[arg(long, value_name = "NAME", value_enum)]
    pub protocol: Option<crate::protocol::Protocol>,
    /// Stop after this many seconds (0..1e7).
    #[arg(long, value_name = "SECONDS", value_parser = crate::cli::values::duration_s)]
    pub duration: Option<f64>,
    /// Heading mode: shared or independent.
    #[arg(long, value_enum)]
    pub heading: Option<crate::calibration::HeadingMode>,
    /// Instrumented arm: right or left (one arm; the same as --arms right|left).
    #[arg(long, value_enum, conflicts_with = "arms")]
    pub side: Option<crate::kinematics::Side>,
    /// Instrumented arms: right, left or both (five sensors: torso, then each arm's upper arm
    /// and forearm).
    #[arg(long, value_enum)]
    pub arms: Option<crate::kinematics::Arms>,
    /// Stream every output frame (angles, positions, segment quaternions) and health as OSC
    /// over UDP.
    #[arg(long, value_name = "HOST:PORT")]
    pub osc: Option<String>,
    /// Magnetometer-free heading corrections (remove 6-axis heading drift): both (the
    /// shoulder's filter and the elbow's 2-DOF constraint), elbow, shoulder or off (default:
    /// elbow with independent headings, off with shared headings).
    #[arg(long, value_enum)]
    pub heading_correction: Option<crate::heading::HeadingCorrection>,
    /// Serve the Lab Streaming Layer stream (name and scope from the `[lsl]` config table).
    #[arg(long)]
    pub lsl: bool,
    /// Start a calibration at once: `guided` (T-pose then N-pose) or `tpose`.
    #[arg(long, value_name = "guided|tpose", value_enum)]
    pub calibrate: Option<StartCalibration>,
    /// Subject profile to run for ($XDG_DATA_HOME/armcap/subjects/NAME.toml, created if new):
    /// its side, segment lengths and sensor map apply, its last calibration is restored, and
    /// new calibrations and assignments are saved into it.
    #[arg(long, value_name = "NAME")]
    pub subject: Option<String>,
    /// Segment lengths L1,L2,L3,L4 in metres (sternum→neck, neck→shoulder, upper arm,
    /// forearm); leave one empty to keep it, e.g. `,,0.31,`.
    #[arg(long, value_name = "L1,L2,L3,L4", value_parser = crate::cli::values::segment_overrides)]
    pub segments: Option<[Option<f64>; 4]>,
    /// With --arms both: the left arm's lengths (default: as the right's, --segments).
    #[arg(long, value_name = "L1,L2,L3,L4", value_parser = crate::cli::values::segment_overrides)]
    pub segments_left: Option<[Option<f64>; 4]>,
    /// Body height, 0.5..2.5 m: segment lengths from anthropometric proportions (Winter; see
    /// docs/CONVENTIONS.md), both arms; `--segments` overrides single ones.
    #[arg(long, value_name = "METRES", value_parser = crate::cli::values::height_m)]
    pub height: Option<f64>,
}

/// `--calibrate` of the live commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StartCalibration {
    /// The guided T-pose then N-pose sequence (the subject is cued).
    Guided,
    /// T-pose only.
    Tpose,
}

impl SourceArgs {
    /// The body and calibration flags, as every command applies them.
    pub fn overrides(&self) -> config::Overrides {
        config::Overrides {
            side: self.side,
            arms: self.arms,
            heading: self.heading,
            heading_correction: self.heading_correction,
            height_m: self.height,
            segments_m: self.segments,
            segments_left_m: self.segments_left,
            ..config::Overrides::default()
        }
    }

    /// These flags, with any left unset taken from `fallback` (flags given before the
    /// subcommand, as in `armcap --config F monitor`).
    pub fn or(self, fallback: SourceArgs) -> SourceArgs {
        SourceArgs {
            config: self.config.or(fallback.config),
            port: if self.port.is_empty() {
                fallback.port
            } else {
                self.port
            },
            baud: self.baud.or(fallback.baud),
            protocol: self.protocol.or(fallback.protocol),
            duration: self.duration.or(fallback.duration),
            heading: self.heading.or(fallback.heading),
            side: self.side.or(fallback.side),
            arms: self.arms.or(fallback.arms),
            osc: self.osc.or(fallback.osc),
            lsl: self.lsl || fallback.lsl,
            heading_correction: self.heading_correction.or(fallback.heading_correction),
            calibrate: self.calibrate.or(fallback.calibrate),
            subject: self.subject.or(fallback.subject),
            segments: self.segments.or(fallback.segments),
            segments_left: self.segments_left.or(fallback.segments_left),
            height: self.height.or(fallback.height),
        }
    }

    /// True if any flag was given.
    pub fn is_set(&self) -> bool {
        let a = self.config.is_some() || !self.port.is_empty() || self.baud.is_some();
        let b = self.protocol.is_some() || self.duration.is_some() || self.heading.is_some();
        let c = self.side.is_some() || self.osc.is_some() || self.calibrate.is_some() || self.lsl;
        let c = c || self.heading_correction.is_some();
        let d = self.subject.is_some() || self.segments.is_some() || self.height.is_some();
        let d = d || self.arms.is_some() || self.segments_left.is_some();
        a || b || c || d
    }
}

/// Flags of the live monitor (also accepted by `armcap` without a subcommand).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct MonitorArgs {
    /// Source and configuration.
    #[command(flatten)]
    pub source: SourceArgs,
    /// No TUI: print one JSON object per line, once a second and at exit.
    #[arg(long)]
    pub headless: bool,
    /// Redraw rate, frames per second (1..120).
    #[arg(long, value_name = "FPS", value_parser = clap::value_parser!(u32).range(1..=120))]
    pub fps: Option<u32>,
    /// Replay a recorded session directory instead of a live source.
    #[arg(long, value_name = "DIR")]
    pub replay: Option<PathBuf>,
    /// Replay (or built-in simulator) speed factor (0.125..64).
    #[arg(long, value_name = "X", value_parser = crate::cli::values::speed)]
    pub speed: Option<f64>,
}

impl MonitorArgs {
    /// These flags, with any left unset taken from `fallback` (the flags before `monitor`).
    pub fn or(self, fallback: MonitorArgs) -> MonitorArgs {
        MonitorArgs {
            source: self.source.or(fallback.source),
            headless: self.headless || fallback.headless,
            fps: self.fps.or(fallback.fps),
            replay: self.replay.or(fallback.replay),
            speed: self.speed.or(fallback.speed),
        }
    }

    /// True if any flag was given.
    pub fn is_set(&self) -> bool {
        self.source.is_set() || self.is_set_beyond_source()
    }

    /// True if a flag only the monitor has was given (not `record`'s).
    pub fn is_set_beyond_source(&self) -> bool {
        self.headless || self.fps.is_some() || self.replay.is_some() || self.speed.is_some()
    }

    /// Refuse combinations in which a flag would do nothing.
    pub fn check(&self) -> anyhow::Result<()> {
        if self.headless && self.fps.is_some() {
            anyhow::bail!(
                "--fps sets the TUI's redraw rate; the headless monitor draws nothing (its report \
                 comes once a second)"
            );
        }
        if self.replay.is_some() {
            let s = &self.source;
            let live = [
                (!s.port.is_empty(), "--port"),
                (s.baud.is_some(), "--baud"),
                (s.protocol.is_some(), "--protocol"),
            ];
            if let Some((_, flag)) = live.iter().find(|(set, _)| *set) {
                anyhow::bail!("{flag} has no effect with --replay (a replay reads its recording)");
            }
            if s.subject.is_some() {
                anyhow::bail!(
                    "--subject has no effect with --replay (a replay runs with the sensor map \
                     and calibrations it recorded; --side, --segments and --height do apply)"
                );
            }
        }
        Ok(())
    }
}

/// Resolve the configuration: files (see [`config::config_files`]) then these flags.
pub fn resolve_config(args: &MonitorArgs) -> anyhow::Result<Config> {
    let mut cfg = resolve_source_config(&args.source)?;
    if let Some(f) = args.fps {
        cfg.ui.fps = f;
    }
    config::validate(&cfg).map_err(|(key, msg)| anyhow::anyhow!("command line: {key}: {msg}"))?;
    if args.replay.is_none() && cfg.source.kind == SourceKind::Serial {
        // A directory or a regular file can never become a port: refuse now, not retry.
        crate::acquisition::source::check_port_path(Path::new(&cfg.source.port))?;
    }
    Ok(cfg)
}

/// Resolve the configuration files, then the source flags.
pub fn resolve_source_config(args: &SourceArgs) -> anyhow::Result<Config> {
    let files = config::config_files(args.config.as_deref());
    let mut cfg = config::load_layered(&files)?;
    if let Some((p, more)) = args.port.split_first() {
        if more.iter().chain([p]).any(|x| x == "sim") && !more.is_empty() {
            anyhow::bail!("--port sim is the built-in simulator: it does not mix with other ports");
        }
        cfg.source.also = more.to_vec();
        if p == "sim" {
            cfg.source.kind = SourceKind::Sim;
        } else if p.starts_with(crate::acquisition::udp::UDP_SCHEME) {
            cfg.source.kind = SourceKind::Udp;
            cfg.source.port = p.clone();
        } else {
            cfg.source.kind = SourceKind::Serial;
            cfg.source.port = p.clone();
        }
    }
    if let Some(b) = args.baud {
        cfg.source.baud = b;
    }
    if let Some(p) = args.protocol {
        cfg.source.protocol = p;
    }
    if let Some(name) = &args.subject {
        apply_subject(&mut cfg, name)?;
    }
    args.overrides().apply(&mut cfg);
    if args.subject.is_some() {
        // The run uses the lengths its profile stores, so the next run's are the same.
        cfg.body.segments_m = subjects::rounded_lengths(cfg.body.segments_m);
    }
    config::validate(&cfg).map_err(|(key, msg)| anyhow::anyhow!("command line: {key}: {msg}"))?;
    if cfg.source.kind == SourceKind::Udp && cfg.source.also.is_empty() {
        refuse_serial_flags_on_udp(args)?;
    }
    if !cfg.source.also.is_empty() && cfg.source.kind == SourceKind::Sim {
        anyhow::bail!(
            "source.also adds ports beside a serial or UDP source.port, not the simulator"
        );
    }
    Ok(cfg)
}

/// `--baud` and a protocol other than the frame protocol mean nothing on UDP: refused.
fn refuse_serial_flags_on_udp(args: &SourceArgs) -> anyhow::Result<()> {
    if args.baud.is_some() {
        anyhow::bail!("--baud sets a serial port's rate; a UDP port has none");
    }
    match args.protocol {
        Some(p @ (crate::protocol::Protocol::Teapot | crate::protocol::Protocol::Text)) => {
            anyhow::bail!(
                "--protocol {p}: wireless boards send the frame protocol (frame or auto on UDP)"
            )
        }
        _ => Ok(()),
    }
}

/// Where subject profiles live, or why there is no such place.
pub fn subjects_dir() -> anyhow::Result<PathBuf> {
    subjects::subjects_dir()
        .ok_or_else(|| anyhow::anyhow!("--subject: no HOME or XDG_DATA_HOME to keep profiles in"))
}

/// Read subject `name`'s profile; `None` if it has none yet.
pub fn load_subject(name: &str) -> anyhow::Result<Option<SubjectProfile>> {
    subjects::check_name(name).map_err(|e| anyhow::anyhow!("--subject: {e}"))?;
    subjects::load(&subjects_dir()?, name).map_err(|e| anyhow::anyhow!("--subject: {e}"))
}

/// Put subject `name`'s side, segment lengths and sensor map (if it has a profile) into
/// `cfg`; each segment keeps the fusion configured for it.
pub fn apply_subject(cfg: &mut Config, name: &str) -> anyhow::Result<()> {
    let Some(p) = load_subject(name)? else {
        return Ok(());
    };
    cfg.set_arms(p.arms());
    cfg.body.segments_m = p.segments_m;
    cfg.body.segments_left_m = p.segments_left_m;
    if !p.sensors.is_empty() {
        let old = std::mem::take(&mut cfg.sensors);
        cfg.sensors = p
            .sensors
            .iter()
            .map(|a| config::SensorConfig {
                id: a.id,
                segment: a.segment,
                fusion: old
                    .iter()
                    .find(|s| s.segment == a.segment)
                    .map_or_else(Default::default, |s| s.fusion),
            })
            .collect();
    }
    Ok(())
}

/// The profile the engine runs with for subject `name`: what `cfg` now says (side, lengths,
/// sensor map, after the flags) and the saved calibration, if any. `true` if the subject had
/// no profile yet.
pub fn subject_profile(cfg: &Config, name: &str) -> anyhow::Result<(SubjectProfile, bool)> {
    let saved = load_subject(name)?;
    let map: Vec<(u8, crate::kinematics::BodySegment)> = cfg
        .sensor_map()
        .into_iter()
        .map(|(id, s, _)| (id, s))
        .collect();
    let mut p = SubjectProfile::for_body(name, &cfg.body, &map);
    let new = saved.is_none();
    p.calibration = saved.and_then(|s| s.calibration);
    Ok((p, new))
}

/// Human-readable description of the source, for the header and messages.
pub fn describe_source(cfg: &Config, replay: Option<&Path>) -> String {
    match (replay, cfg.source.kind) {
        (Some(dir), _) => format!("replay {}", dir.display()),
        (None, SourceKind::Sim) => "simulator".into(),
        (None, SourceKind::Serial | SourceKind::Udp) => std::iter::once(&cfg.source.port)
            .chain(&cfg.source.also)
            .cloned()
            .collect::<Vec<_>>()
            .join(" + "),
    }
}
