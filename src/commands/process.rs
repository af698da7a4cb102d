//! `armcap process`: joint angles and positions, offline, from a quaternion CSV or a recorded
//! session, through the session engine: the same chain, the same re-solve from `POSE@T` and the
//! same window rule as `export` ([`crate::engine::offline`]); nothing is re-implemented here.
//!
//! INPUT (a CSV): header naming at least `t,sensor,qw,qx,qy,qz` (any order, extra columns
//! ignored; optional `gx,gy,gz` rad/s and `ax,ay,az` m/s², sensor frame); `t` in seconds on one
//! clock; rows of different sensors interleave freely (they are stably sorted by t). Read by
//! `csv_in`. OUTPUT: [`OUTPUT_HEADER`], one row per distinct input t once every sensor has
//! reported, each sensor sample-and-held.
//!
//! The configuration of a CSV run is layered once ([`crate::config::Overrides`]): the session's
//! `meta.json` when the CSV is a session's `samples.csv`, else the configuration files
//! (`--config`, or the user's and `./config.toml`), then the `--subject` profile, then the
//! flags. Unusable rows follow the one rule (`docs/FORMATS.md`).
//!
//! Owns this command's flags, its configuration and writing OUT atomically. Must not own the
//! maths.

mod csv_in;

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::str::FromStr;

use anyhow::Context;

use crate::acquisition::TimedSample;
use crate::calibration::{Calibration, HeadingMode, Pose};
use crate::config::Config;
use crate::engine::Sampling;
use crate::engine::offline::{OfflineInput, OfflineOptions};
use crate::kinematics::{Arms, BodySegment, Side};
use crate::protocol::Sample;
use crate::recording::RecordingError;
use crate::recording::csv::{header, write_body_row};
use crate::recording::session::SkippedRows;
use csv_in::{Row, input_error, parse_rows};

pub use crate::recording::csv::OUTPUT_HEADER;

/// Flags of `armcap process`.
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    /// Input CSV with header t,sensor,qw,qx,qy,qz (t in seconds).
    #[arg(value_name = "INPUT.csv")]
    pub input: PathBuf,
    /// Output CSV (written to a temporary file, renamed into place when complete).
    #[arg(short = 'o', long = "output", value_name = "OUT.csv")]
    pub output: PathBuf,
    /// Sensor headings: shared (magnetometer fusion) or independent (6-axis, e.g. DMP).
    /// Default: the session's (a session directory, or a CSV in one), else the configuration's
    /// (independent: board quaternions).
    #[arg(long, value_name = "shared|independent")]
    pub heading: Option<HeadingMode>,
    /// POSE@T: the subject held POSE (tpose or npose) around time T s (window ±0.25 s).
    /// Give tpose@T, optionally also npose@T. Required for a CSV; for a session directory
    /// (from `armcap record` or `r`), the calibrations it recorded are used without it.
    #[arg(long = "calibrate", value_name = "POSE@T", value_parser = crate::commands::export::parse_pose_at)]
    pub calibrate: Vec<(Pose, f64)>,
    /// Segment lengths L1,L2,L3,L4 in metres (sternum→neck, neck→shoulder, upper arm, forearm);
    /// leave one empty to keep it (from --height, the subject, the session or the default).
    #[arg(long, value_name = "L1,L2,L3,L4", value_parser = crate::cli::values::segment_overrides)]
    pub segments: Option<[Option<f64>; 4]>,
    /// Body height, 0.5..2.5 m: segment lengths from anthropometric proportions (Winter; see
    /// docs/CONVENTIONS.md); --segments overrides single ones.
    #[arg(long, value_name = "METRES", value_parser = crate::cli::values::height_m)]
    pub height: Option<f64>,
    /// Subject profile (from the monitor's --subject): its side and segment lengths, and for a
    /// CSV without --calibrate its saved calibration.
    #[arg(long, value_name = "NAME")]
    pub subject: Option<String>,
    /// Which arm carries the sensors.
    /// Default: the session's (a session directory, or a CSV in one), else the configuration's.
    #[arg(long, value_name = "right|left", conflicts_with = "arms")]
    pub side: Option<Side>,
    /// Instrumented arms of a CSV input: right, left or both (sensor names `upper_arm_right`,
    /// …, or the ids of a five-entry `[[sensor]]` map). A session directory says its own (take one
    /// arm of it with --side).
    #[arg(long, value_enum)]
    pub arms: Option<Arms>,
    /// Torso sensor axis pointing anterior when worn: +x, -x, +y, -y, +z or -z (default +z,
    /// or the session's).
    #[arg(long, value_name = "AXIS", allow_hyphen_values = true)]
    pub torso_forward: Option<crate::kinematics::Axis>,
    /// Stillness threshold for calibration windows (degrees, 0..30; default 5, or the
    /// session's).
    #[arg(long, value_name = "DEG", value_parser = crate::cli::values::stillness_deg)]
    pub stillness_deg: Option<f64>,
    /// Extra sensor name for a segment, e.g. --sensor imu2=upper_arm (repeatable; CSV input).
    #[arg(long = "sensor", value_name = "NAME=SEGMENT")]
    pub sensor: Vec<SensorAlias>,
    /// Skip rows that are not usable (a quaternion that is NaN, zero or | ‖q‖ − 1 | > 0.1, a
    /// malformed row) and count them, instead of failing on the first. armcap's own
    /// samples.csv always skips and counts unusable samples.
    #[arg(long)]
    pub skip_invalid: bool,
    /// CSV input: configuration file instead of ~/.config/armcap/config.toml and
    /// ./config.toml; its `[body]`, `[calibration]` and `[[sensor]]` settings apply where no flag is
    /// given. A session directory carries its own configuration (override it with flags).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Session directory: every sensor's orientation source (board, host-6d, host-9d) instead
    /// of the recorded one.
    #[arg(long, value_enum)]
    pub fusion: Option<crate::fusion::Mode>,
    /// Session directory: non-causal (forward–backward) host fusion.
    #[arg(long)]
    pub offline: bool,
    /// Session directory: output frame rate, Hz (default: the rate the live monitor ran at).
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Heading corrections: both, elbow, shoulder or off (default: the session's, else the
    /// configuration's: both with independent headings). A CSV may carry `gx,gy,gz` (rad/s,
    /// sensor frame) for them, and `ax,ay,az` (m/s², the shoulder's joint-centre constraint).
    #[arg(long, value_enum)]
    pub heading_correction: Option<crate::heading::HeadingCorrection>,
    /// With a heading correction: as the live monitor applies it (causal), not the
    /// forward–backward smoothed one.
    #[arg(long)]
    pub causal: bool,
}

/// `NAME=SEGMENT` of `--sensor`.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorAlias {
    /// Sensor name as it appears in the `sensor` column.
    pub name: String,
    /// The segment it is on.
    pub segment: BodySegment,
}

impl FromStr for SensorAlias {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (name, segment) = s
            .split_once('=')
            .ok_or_else(|| format!("'{s}' is not NAME=SEGMENT"))?;
        let segment = segment.parse::<BodySegment>().map_err(|e| e.to_string())?;
        Ok(SensorAlias {
            name: name.to_owned(),
            segment,
        })
    }
}

/// Everything `process` needs besides the data.
#[derive(Debug, Clone)]
pub struct ProcessOptions {
    /// The configuration of the run: body, calibration settings, sensor map, heading
    /// correction (layered: see the module docs).
    pub cfg: Config,
    /// The `--calibrate` windows, (pose, centre s).
    pub calibrate: Vec<(Pose, f64)>,
    /// Sensor name → segment (the segment names are always accepted).
    pub aliases: Vec<SensorAlias>,
    /// Skip and count unusable rows instead of failing on the first.
    pub skip_invalid: bool,
    /// With the heading correction on: as the live monitor would have applied it, not smoothed.
    pub causal: bool,
    /// A calibration to use when no `--calibrate` window is given (a subject's saved one).
    pub calibration: Option<Calibration>,
}

/// What a successful run did.
#[derive(Debug, Clone)]
pub struct ProcessSummary {
    /// Data rows read.
    pub rows_in: usize,
    /// Rows written.
    pub rows_out: usize,
    /// Rows skipped as unusable, and the first one's line and reason.
    pub skipped: SkippedRows,
    /// The calibration used.
    pub calibration: Calibration,
    /// What the run had to decide, for the operator.
    pub notes: Vec<String>,
}

/// Why processing failed; `Display` is `file:line: reason` where a line is known.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// Bad input data or an unusable calibration window.
    #[error("{}", located(file, *line, reason))]
    Input {
        /// Input file name.
        file: String,
        /// 1-based line, when one line is to blame.
        line: Option<usize>,
        /// What is wrong.
        reason: String,
    },
    /// Inconsistent options.
    #[error("{0}")]
    Options(String),
    /// Writing the output failed.
    #[error("writing output: {0}")]
    Write(io::Error),
}

/// Not `#[from]`: the message already includes the cause, and `#[from]` would also return it
/// as `source()`, which chain printers (anyhow's `{:#}`) print a second time.
impl From<io::Error> for ProcessError {
    fn from(e: io::Error) -> Self {
        ProcessError::Write(e)
    }
}

fn located(file: &str, line: Option<usize>, reason: &str) -> String {
    match line {
        Some(line) => format!("{file}:{line}: {reason}"),
        None => format!("{file}: {reason}"),
    }
}

/// Run `armcap process`.
pub fn run(args: ProcessArgs) -> anyhow::Result<()> {
    if args.input.is_dir() {
        return run_session(&args);
    }
    let inputs = super::output::Protected::none().file(&args.input);
    super::output::check(&args.output, &inputs)?;
    let session_only = [
        (args.fusion.is_some(), "--fusion"),
        (args.offline, "--offline"),
        (args.rate.is_some(), "--rate"),
    ];
    if let Some((_, flag)) = session_only.iter().find(|(set, _)| *set) {
        anyhow::bail!(
            "{flag} needs a session directory (a CSV of quaternions has no raw channels to fuse \
             and is written at its own sample times)"
        );
    }
    let options = csv_options(&args)?;
    let text = fs::read_to_string(&args.input)
        .with_context(|| format!("reading {}", args.input.display()))?;
    let name = args.input.display().to_string();
    let summary = write_atomically(&args.output, &inputs, |out| {
        process_text(&text, &name, &options, out)
    })?;
    report(&summary, &args.output);
    Ok(())
}

/// The options of a CSV run, its configuration layered once (see the module docs).
fn csv_options(args: &ProcessArgs) -> anyhow::Result<ProcessOptions> {
    let mut cfg = csv_base_config(args)?;
    let subject = process_subject(args)?;
    if let Some(name) = &args.subject {
        super::args::apply_subject(&mut cfg, name)?;
    }
    crate::config::Overrides {
        side: args.side,
        arms: args.arms,
        heading: args.heading,
        heading_correction: args.heading_correction,
        height_m: args.height,
        segments_m: args.segments,
        torso_forward: args.torso_forward,
        stillness_deg: args.stillness_deg,
        ..crate::config::Overrides::default()
    }
    .apply(&mut cfg);
    crate::config::validate(&cfg)
        .map_err(|(key, msg)| anyhow::anyhow!("command line: {key}: {msg}"))?;
    if let Some(why) =
        crate::engine::export::causal_without_correction(&cfg).filter(|_| args.causal)
    {
        anyhow::bail!("{why}");
    }
    let mut aliases = args.sensor.clone();
    // The config's sensor ids name sensors too (a CSV whose sensor column holds ids).
    for s in &cfg.sensors {
        aliases.push(SensorAlias {
            name: s.id.to_string(),
            segment: s.segment,
        });
    }
    let calibration = subject_calibration(args, subject.as_ref(), cfg.body.arms())?;
    Ok(ProcessOptions {
        cfg,
        calibrate: args.calibrate.clone(),
        aliases,
        skip_invalid: args.skip_invalid,
        causal: args.causal,
        calibration,
    })
}

/// The configuration a CSV run starts from: the session's when the CSV is a session's
/// `samples.csv` (it says how it was recorded: heading mode, side, lengths, sensor map), else
/// the configuration files.
fn csv_base_config(args: &ProcessArgs) -> anyhow::Result<Config> {
    let dir = args.input.parent().filter(|d| {
        args.input.file_name() == Some(std::ffi::OsStr::new("samples.csv"))
            && d.join(crate::recording::session::META_FILE).is_file()
    });
    if let Some(dir) = dir {
        if let Some(c) = &args.config {
            anyhow::bail!(
                "--config {}: {} is a session's samples.csv, which carries the configuration it \
                 was recorded with; override it with flags",
                c.display(),
                args.input.display()
            );
        }
        let session = crate::recording::session::Session::open(dir)?;
        let (cfg, notes) = crate::engine::export::session_config(
            &session.meta,
            &crate::engine::export::ExportOptions::default(),
        )?;
        eprintln!(
            "armcap process: configuration from the session's meta.json ({})",
            dir.display()
        );
        for n in notes {
            eprintln!("armcap process: {n}");
        }
        return Ok(cfg);
    }
    let files = crate::config::config_files(args.config.as_deref());
    let cfg = crate::config::load_layered(&files)?;
    if !files.is_empty() {
        let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
        eprintln!("armcap process: configuration from {}", names.join(", "));
    }
    Ok(cfg)
}

/// `armcap process DIR`: a recorded session, through the engine exactly as `export csv`.
fn run_session(args: &ProcessArgs) -> anyhow::Result<()> {
    use crate::engine::export::{ExportOptions, Format, export_session};
    if !args.sensor.is_empty() {
        anyhow::bail!("--sensor renames a CSV's sensors; a session directory maps its own");
    }
    if args.arms.is_some() {
        anyhow::bail!(
            "--arms says which arms a CSV holds; a session directory says its own (take one arm \
             of a two-arm session with --side right or --side left)"
        );
    }
    if let Some(c) = &args.config {
        anyhow::bail!(
            "--config {}: a session directory carries the configuration it was recorded with; \
             override it with --side, --heading, --segments, --torso-forward or --stillness-deg",
            c.display()
        );
    }
    if let Some(r) = args.rate.filter(|r| !(r.is_finite() && *r > 0.0)) {
        anyhow::bail!("--rate {r}: expected a positive number of Hz");
    }
    let inputs = crate::commands::export::session_inputs(&args.input);
    super::output::check(&args.output, &inputs)?;
    let session = crate::recording::session::Session::open(&args.input)?;
    let subject = process_subject(args)?;
    if let Some(p) = &subject {
        eprintln!(
            "armcap process: subject {}: its side and segment lengths apply; the session's \
             recorded calibrations are used",
            p.name
        );
    }
    let base = subject
        .as_ref()
        .map_or(session.meta.segment_lengths_m, |p| p.segments_m);
    let lengths_given = subject.is_some() || args.height.is_some() || args.segments.is_some();
    let opts = ExportOptions {
        calibrate: args.calibrate.clone(),
        heading: args.heading,
        side: args.side.or(subject.as_ref().map(|p| p.side)),
        segments_m: lengths_given
            .then(|| crate::config::resolve_lengths(base, args.height, args.segments)),
        rate_hz: args.rate,
        fusion: args.fusion,
        offline_fusion: args.offline,
        torso_forward: args.torso_forward,
        stillness_deg: args.stillness_deg,
        from_t_s: None,
        heading_correction: args.heading_correction,
        causal: args.causal,
    };
    let (text, notes) = export_session(&session, Format::Csv, &opts)
        .with_context(|| format!("processing {}", args.input.display()))?;
    for n in notes {
        eprintln!("armcap process: {n}");
    }
    let rows = text.lines().count().saturating_sub(1);
    crate::commands::export::write_atomically(&args.output, &inputs, &text)?;
    eprintln!(
        "armcap process: {rows} rows from session {} → {}",
        args.input.display(),
        args.output.display()
    );
    Ok(())
}

/// The subject profile `--subject` names; it must exist (the monitor creates profiles).
fn process_subject(
    args: &ProcessArgs,
) -> anyhow::Result<Option<crate::config::subjects::SubjectProfile>> {
    let Some(name) = &args.subject else {
        return Ok(None);
    };
    match super::args::load_subject(name)? {
        Some(p) => Ok(Some(p)),
        None => anyhow::bail!(
            "--subject {name}: no profile yet (the monitor makes one: `armcap --subject {name}`)"
        ),
    }
}

/// For a CSV without `--calibrate`: the subject's saved calibration, which must exist and be
/// for the arm processed.
fn subject_calibration(
    args: &ProcessArgs,
    subject: Option<&crate::config::subjects::SubjectProfile>,
    arms: Arms,
) -> anyhow::Result<Option<Calibration>> {
    if !args.calibrate.is_empty() {
        return Ok(None);
    }
    let Some(p) = subject else {
        anyhow::bail!(
            "{}: --calibrate tpose@T is required for a CSV input (or --subject NAME with a saved \
             calibration; a session directory uses its recorded calibrations)",
            args.input.display()
        );
    };
    let Some(saved) = &p.calibration else {
        anyhow::bail!(
            "--subject {}: no calibration saved; give --calibrate tpose@T",
            p.name
        );
    };
    if saved.calibration.kind() != arms {
        anyhow::bail!(
            "--subject {}: the saved calibration is for arms {}, not {arms}",
            p.name,
            saved.calibration.kind()
        );
    }
    eprintln!(
        "armcap process: calibration of {} from subject {} ({})",
        saved.made_utc, p.name, saved.quality
    );
    Ok(Some(saved.calibration.clone()))
}

/// Print what was done and how good the calibration is (stderr: stdout stays clean).
fn report(summary: &ProcessSummary, output: &Path) {
    let cal = &summary.calibration;
    eprintln!(
        "armcap process: {} rows in, {} rows out → {}; calibration: {}",
        summary.rows_in,
        summary.rows_out,
        output.display(),
        cal.summary()
    );
    if let Some((line, why)) = &summary.skipped.first {
        eprintln!(
            "armcap process: {} unusable row(s) skipped (first at line {line}: {why})",
            summary.skipped.count
        );
    }
    for warning in &cal.warnings() {
        eprintln!("armcap process: warning: {warning}");
    }
    for n in &summary.notes {
        eprintln!("armcap process: {n}");
    }
}

/// Write through `produce` to `path` by [`super::output::write_output`]'s rules.
fn write_atomically<T>(
    path: &Path,
    protected: &super::output::Protected,
    produce: impl FnOnce(&mut super::output::Sink) -> Result<T, ProcessError>,
) -> anyhow::Result<T> {
    super::output::write_output(path, protected, |w| produce(w).map_err(anyhow::Error::from))
}

/// Process CSV `text` (named `file` in errors) into `out`, through the session engine offline
/// (the same run as a session's: [`crate::engine::offline::run`]).
pub fn process_text(
    text: &str,
    file: &str,
    options: &ProcessOptions,
    out: &mut impl Write,
) -> Result<ProcessSummary, ProcessError> {
    let (mut rows, skipped) = parse_rows(text, file, &options.aliases, options.skip_invalid)?;
    if !rows.is_sorted_by(|a, b| a.t_s <= b.t_s) {
        rows.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    }
    check_calibrate(&options.calibrate, options.calibration.is_some())?;
    let mut cfg = options.cfg.clone();
    for s in &mut cfg.sensors {
        s.fusion = crate::fusion::Mode::Board; // a CSV holds orientations
    }
    let samples = timed_samples(&rows, &cfg, file)?;
    let opts = OfflineOptions {
        calibrate: options.calibrate.clone(),
        sampling: Some(Sampling::EachInstant),
        causal: options.causal,
        calibration: options.calibration.clone(),
        ..OfflineOptions::default()
    };
    let input = OfflineInput {
        fed: samples
            .into_iter()
            .map(|ts| crate::engine::feed::Fed {
                at_s: ts.host_time_s,
                event: crate::acquisition::Event::Sample(ts),
            })
            .collect(),
        ..OfflineInput::default()
    };
    let run = crate::engine::offline::run(&cfg, input, &opts)
        .map_err(|e| run_error(e, &rows, cfg.body.arms(), file))?;
    let calibration = run
        .timeline
        .as_ref()
        .and_then(|t| t.entries().iter().find_map(|(_, c)| c.clone()))
        .ok_or_else(|| input_error(file, None, "no calibration".into()))?;
    writeln!(out, "{}", header(cfg.body.arms().sides()))?;
    let mut rows_out = 0;
    for f in &run.frames {
        let arms: Option<Vec<_>> = f.arms.iter().map(|a| a.output).collect();
        if let Some(arms) = arms {
            write_body_row(out, f.t_s, &arms)?;
            rows_out += 1;
        }
    }
    out.flush()?;
    Ok(ProcessSummary {
        rows_in: rows.len(),
        rows_out,
        skipped,
        calibration,
        notes: run.notes,
    })
}

/// `--calibrate` must name a T-pose (unless a saved calibration is used) and each pose once.
fn check_calibrate(specs: &[(Pose, f64)], saved: bool) -> Result<(), ProcessError> {
    for pose in [Pose::TPose, Pose::NPose] {
        if specs.iter().filter(|(p, _)| *p == pose).count() > 1 {
            return Err(ProcessError::Options(format!(
                "--calibrate {pose}@T given more than once"
            )));
        }
    }
    let tpose = specs.iter().any(|(p, _)| *p == Pose::TPose);
    if !(tpose || saved && specs.is_empty()) {
        return Err(ProcessError::Options(
            "--calibrate tpose@T is required (optionally with npose@T)".into(),
        ));
    }
    Ok(())
}

/// The rows as the board samples of the configured sensor ids.
fn timed_samples(rows: &[Row], cfg: &Config, file: &str) -> Result<Vec<TimedSample>, ProcessError> {
    let arms = cfg.body.arms();
    let map = cfg.sensor_map();
    let id_of = |seg: BodySegment| map.iter().find(|s| s.1 == seg).map(|s| s.0);
    rows.iter()
        .map(|row| {
            let seg = row.segment.resolve(arms).map_err(|why| {
                input_error(file, Some(row.line), format!("{}: {why}", row.segment))
            })?;
            let id = id_of(seg).ok_or_else(|| {
                input_error(
                    file,
                    Some(row.line),
                    format!(
                        "{} rows, but the configuration maps no sensor to it ([[sensor]])",
                        row.segment
                    ),
                )
            })?;
            Ok(TimedSample {
                host_time_s: row.t_s,
                sample: Sample {
                    sensor_id: id,
                    quat_wxyz: Some(row.wxyz),
                    gyro_radps: row.gyro,
                    accel_mps2: row.accel,
                    ..Sample::default()
                },
            })
        })
        .collect()
}

/// An offline run's error as the CSV's: a subject who moved is named at the row that moved.
fn run_error(e: RecordingError, rows: &[Row], cfg_arms: Arms, file: &str) -> ProcessError {
    match e {
        RecordingError::Calibration {
            pose,
            t_s,
            reason,
            moved,
        } => {
            let line = moved.and_then(|(seg, t)| {
                rows.iter()
                    .find(|r| r.segment.resolve(cfg_arms) == Ok(seg) && r.t_s == t)
                    .map(|r| r.line)
            });
            let what = if moved.is_some() {
                format!("subject not still: {reason}")
            } else {
                reason
            };
            input_error(file, line, format!("--calibrate {pose}@{t_s}: {what}"))
        }
        other => input_error(file, None, other.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flag_values_parse_and_reject() {
        let alias: SensorAlias = "imu7=forearm".parse().expect("alias");
        assert_eq!(alias.segment.to_string(), "forearm");
        assert!("imu7".parse::<SensorAlias>().is_err());
        assert!("imu7=elbow".parse::<SensorAlias>().is_err());
        assert!(check_calibrate(&[(Pose::NPose, 1.0)], false).is_err());
        assert!(check_calibrate(&[(Pose::TPose, 1.0), (Pose::TPose, 2.0)], false).is_err());
        assert!(check_calibrate(&[], true).is_ok(), "a saved calibration");
        assert!(check_calibrate(&[], false).is_err());
        assert!(check_calibrate(&[(Pose::TPose, 1.0), (Pose::NPose, 3.0)], false).is_ok());
    }
}
