//! `armcap process`: calibrate and compute joint angles/positions from a quaternion CSV, offline.
//!
//! Owns the CSV formats of this command, its flags, and writing OUT atomically (temp file +
//! rename, so a failed run never leaves an OUT that looks complete). The maths is the same code
//! the live monitor uses: [`crate::calibration`] and [`crate::kinematics`]; nothing is
//! re-implemented here.
//!
//! INPUT: header naming at least `t,sensor,qw,qx,qy,qz` (any order, extra columns ignored); `t`
//! in seconds; rows of different sensors interleave freely (they are stably sorted by t).
//! OUTPUT: [`OUTPUT_HEADER`], one row per distinct input t once every sensor has reported, each
//! sensor sample-and-held.
//!
//! Settings of a CSV run: flags, else what the configuration files set (`--config`, or the
//! user's file and `./config.toml`: `[body]`, `[calibration]`, `[[sensor]]` ids), else this
//! command's defaults. Unusable rows follow the one rule (`docs/FORMATS.md`): armcap's own
//! `samples.csv` skips and counts them, a user's CSV fails at `file:line` unless
//! `--skip-invalid`.

use std::fmt;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::str::FromStr;

use anyhow::Context;
use glam::DQuat;

use crate::acquisition::{Event, TimedSample};
use crate::calibration::{
    Calibration, CaptureError, HeadingMode, Pose, Settings, capture_pose, solve_tpose,
    solve_tpose_npose,
};
use crate::engine::{Engine, EngineOptions, Sampling};
use crate::kinematics::{
    BodyModel, MAX_QUAT_NORM_ERROR, Segment, SegmentLengths, Side, quat_from_wxyz,
    unit_quat_from_wxyz,
};
use crate::protocol::Sample;
use crate::recording::csv::write_row;
use crate::recording::session::{
    RowTimes, SAMPLES_HEADER, SampleRow, SkippedRows, check_sample_row, parse_sample_row,
};

pub use crate::recording::csv::OUTPUT_HEADER;

/// Input columns that must be present.
const REQUIRED_COLUMNS: [&str; 6] = ["t", "sensor", "qw", "qx", "qy", "qz"];

/// A quaternion shorter than this is "zero" (no orientation); others must pass the one rule,
/// [`crate::kinematics::unit_quat_from_wxyz`].
const MIN_QUAT_NORM: f64 = 1e-6;

/// Slack on calibration-window edges so `T ± 0.25` includes samples printed as exactly that.
const WINDOW_EDGE_S: f64 = 1e-9;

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
    /// Default: shared for a CSV, the session's recorded mode for a session directory.
    #[arg(long, value_name = "shared|independent")]
    pub heading: Option<HeadingMode>,
    /// POSE@T: the subject held POSE (tpose or npose) around time T s (window ±0.25 s).
    /// Give tpose@T, optionally also npose@T. Required for a CSV; for a session directory
    /// (from `armcap record` or `r`), the calibrations it recorded are used without it.
    #[arg(long = "calibrate", value_name = "POSE@T")]
    pub calibrate: Vec<CalibrateSpec>,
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
    /// Default: right for a CSV, the session's recorded side for a session directory.
    #[arg(long, value_name = "right|left")]
    pub side: Option<Side>,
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
    /// ./config.toml; its [body], [calibration] and [[sensor]] settings apply where no flag is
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
    /// Elbow heading correction, elbow or off (a CSV: off unless asked, its orientations are
    /// taken as given; a session: its own, elbow with independent headings). A CSV may carry
    /// `gx,gy,gz` (rad/s, sensor frame) for it.
    #[arg(long, value_enum)]
    pub heading_correction: Option<crate::heading::HeadingCorrection>,
    /// With the elbow heading correction: as the live monitor applies it (causal), not the
    /// forward–backward smoothed one.
    #[arg(long)]
    pub causal: bool,
}

/// `POSE@T` of `--calibrate`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrateSpec {
    /// The pose held.
    pub pose: Pose,
    /// Centre of the window (s).
    pub t_s: f64,
}

impl FromStr for CalibrateSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (pose, t) = s
            .split_once('@')
            .ok_or_else(|| format!("'{s}' is not POSE@T (e.g. tpose@2.5)"))?;
        let pose = pose.parse::<Pose>().map_err(|e| e.to_string())?;
        let t_s = t
            .parse::<f64>()
            .ok()
            .filter(|t| t.is_finite() && t.abs() <= crate::cli::values::MAX_POSE_TIME_S)
            .ok_or_else(|| format!("'{t}' is not a time in seconds"))?;
        Ok(CalibrateSpec { pose, t_s })
    }
}

impl fmt::Display for CalibrateSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}@{}", self.pose, self.t_s)
    }
}

/// `NAME=SEGMENT` of `--sensor`.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorAlias {
    /// Sensor name as it appears in the `sensor` column.
    pub name: String,
    /// The segment it is on.
    pub segment: Segment,
}

impl FromStr for SensorAlias {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (name, segment) = s
            .split_once('=')
            .ok_or_else(|| format!("'{s}' is not NAME=SEGMENT"))?;
        let segment = segment.parse::<Segment>().map_err(|e| e.to_string())?;
        Ok(SensorAlias {
            name: name.to_owned(),
            segment,
        })
    }
}

/// Everything `process` needs besides the data.
#[derive(Debug, Clone)]
pub struct ProcessOptions {
    /// Arm side and segment lengths.
    pub model: BodyModel,
    /// Calibration settings.
    pub settings: Settings,
    /// The `--calibrate` windows.
    pub calibrate: Vec<CalibrateSpec>,
    /// Sensor name → segment (the default names are always accepted).
    pub aliases: Vec<SensorAlias>,
    /// Skip and count unusable rows instead of failing on the first.
    pub skip_invalid: bool,
    /// The elbow heading correction (default off for a CSV: its orientations are taken as
    /// they are).
    pub heading_correction: crate::heading::HeadingCorrection,
    /// With the correction on: as the live monitor would have applied it, not smoothed.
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

/// One validated input sample.
#[derive(Debug, Clone, Copy)]
struct Row {
    t_s: f64,
    segment: Segment,
    /// The quaternion as read, scalar-first (the engine normalises it).
    wxyz: [f64; 4],
    /// `gx,gy,gz`, rad/s, sensor frame, when the file has them and the row fills them.
    gyro: Option<[f64; 3]>,
    /// Unit quaternion.
    q: DQuat,
    line: usize,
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

/// The options of a CSV run: flags, else what the configuration files set (`--config`, or the
/// user's and `./config.toml`), else this command's defaults (right arm, shared heading).
fn csv_options(args: &ProcessArgs) -> anyhow::Result<ProcessOptions> {
    let files = crate::config::config_files(args.config.as_deref());
    let (cfg, set) = crate::config::load_layered_explicit(&files)?;
    if !files.is_empty() {
        let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
        eprintln!("armcap process: configuration from {}", names.join(", "));
    }
    let mut aliases = args.sensor.clone();
    // The config's sensor ids name sensors too (a CSV whose sensor column holds ids).
    for s in &cfg.sensors {
        aliases.push(SensorAlias {
            name: s.id.to_string(),
            segment: s.segment,
        });
    }
    let subject = process_subject(args)?;
    let model = csv_model(args, &cfg, &set, subject.as_ref());
    let calibration = subject_calibration(args, subject.as_ref(), model.side)?;
    let file_correction = set
        .contains("calibration.heading_correction")
        .then(|| cfg.calibration.heading_correction_mode());
    Ok(ProcessOptions {
        model,
        settings: csv_settings(args, &cfg, &set),
        calibrate: args.calibrate.clone(),
        aliases,
        skip_invalid: args.skip_invalid,
        // Off unless asked for: a CSV's angles are the calibration's, row by row (the
        // kinematics contract); `--heading-correction elbow` or the file turns it on.
        heading_correction: args
            .heading_correction
            .or(file_correction)
            .unwrap_or(crate::heading::HeadingCorrection::Off),
        causal: args.causal,
        calibration,
    })
}

/// Keys the configuration files set (dotted), see [`crate::config::load_layered_explicit`].
type SetKeys = std::collections::BTreeSet<String>;

/// Side and lengths: flag (`--side`; `--height`, then `--segments`), else the `--subject`
/// profile, else file, else right arm and the default lengths.
fn csv_model(
    args: &ProcessArgs,
    cfg: &crate::config::Config,
    set: &SetKeys,
    subject: Option<&crate::config::subjects::SubjectProfile>,
) -> BodyModel {
    let file = cfg.body_model();
    let base = subject
        .map(|p| p.segments_m)
        .or(set
            .contains("body.segments_m")
            .then_some(file.lengths.as_array()))
        .unwrap_or(SegmentLengths::DEFAULT.as_array());
    BodyModel {
        side: args
            .side
            .or(subject.map(|p| p.side))
            .or(set.contains("body.side").then_some(file.side))
            .unwrap_or(Side::Right),
        lengths: SegmentLengths::from_array(super::args::resolve_lengths(
            base,
            args.height,
            args.segments,
        )),
    }
}

/// Calibration settings: flag, else file, else [`Settings::DEFAULT`] (shared heading).
fn csv_settings(args: &ProcessArgs, cfg: &crate::config::Config, set: &SetKeys) -> Settings {
    let file = cfg.calibration_settings();
    let from_file = |key: &str| set.contains(&format!("calibration.{key}"));
    let d = Settings::DEFAULT;
    Settings {
        torso_forward_axis: args
            .torso_forward
            .map(crate::kinematics::Axis::vector)
            .or(from_file("torso_forward_axis").then_some(file.torso_forward_axis))
            .unwrap_or(d.torso_forward_axis),
        heading_mode: args
            .heading
            .or(from_file("heading").then_some(file.heading_mode))
            .unwrap_or(d.heading_mode),
        stillness_threshold_deg: args
            .stillness_deg
            .or(from_file("stillness_deg").then_some(file.stillness_threshold_deg))
            .unwrap_or(d.stillness_threshold_deg),
        window_half_s: if from_file("window_s") {
            file.window_half_s
        } else {
            d.window_half_s
        },
    }
}

/// `armcap process DIR`: a recorded session, through the engine exactly as `export csv`.
fn run_session(args: &ProcessArgs) -> anyhow::Result<()> {
    use crate::engine::export::{ExportOptions, Format, export_session};
    if !args.sensor.is_empty() {
        anyhow::bail!("--sensor renames a CSV's sensors; a session directory maps its own");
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
        calibrate: args.calibrate.iter().map(|c| (c.pose, c.t_s)).collect(),
        heading: args.heading,
        side: args.side.or(subject.as_ref().map(|p| p.side)),
        segments_m: lengths_given
            .then(|| super::args::resolve_lengths(base, args.height, args.segments)),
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
    side: Side,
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
    if saved.calibration.side != side {
        anyhow::bail!(
            "--subject {}: the saved calibration is for the {} arm, not the {}",
            p.name,
            saved.calibration.side.name(),
            side.name()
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
    let q = &summary.calibration.quality;
    eprintln!(
        "armcap process: {} rows in, {} rows out → {}; calibration: {}",
        summary.rows_in,
        summary.rows_out,
        output.display(),
        q.summary()
    );
    if let Some((line, why)) = &summary.skipped.first {
        eprintln!(
            "armcap process: {} unusable row(s) skipped (first at line {line}: {why})",
            summary.skipped.count
        );
    }
    for warning in &q.warnings {
        eprintln!("armcap process: warning: {warning}");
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

/// Process CSV `text` (named `file` in errors) into `out`. The same path as the live monitor:
/// capture → solve → apply → forward kinematics and joint angles.
pub fn process_text(
    text: &str,
    file: &str,
    options: &ProcessOptions,
    out: &mut impl Write,
) -> Result<ProcessSummary, ProcessError> {
    let (mut rows, skipped) = parse_rows(text, file, options)?;
    if !rows.is_sorted_by(|a, b| a.t_s <= b.t_s) {
        rows.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    }
    let calibration = calibrate(&rows, file, options)?;
    let rows_out = write_rows(&rows, &calibration, options, out)?;
    Ok(ProcessSummary {
        rows_in: rows.len(),
        rows_out,
        skipped,
        calibration,
    })
}

/// Column positions of the required columns in the header.
fn header_columns(header: &str, file: &str, line: usize) -> Result<[usize; 6], ProcessError> {
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut columns = [0; 6];
    for (slot, wanted) in columns.iter_mut().zip(REQUIRED_COLUMNS) {
        *slot = names
            .iter()
            .position(|n| *n == wanted)
            .ok_or_else(|| ProcessError::Input {
                file: file.to_owned(),
                line: Some(line),
                reason: format!(
                    "missing column '{wanted}' (header must contain {})",
                    REQUIRED_COLUMNS.join(",")
                ),
            })?;
    }
    Ok(columns)
}

/// Parse and validate every data row, by the one rule for unusable rows: in armcap's own
/// `samples.csv` (its header) an unusable sample is skipped and counted; in any other CSV an
/// unusable or malformed row is an error at its line unless `skip_invalid`.
fn parse_rows(
    text: &str,
    file: &str,
    options: &ProcessOptions,
) -> Result<(Vec<Row>, SkippedRows), ProcessError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((header_line, header)) = lines.next() else {
        return Err(input_error(file, None, "empty file (no header)".into()));
    };
    let (rows, skipped) = if header == SAMPLES_HEADER {
        parse_own_rows(text, file, options)?
    } else {
        let columns = header_columns(header, file, header_line)?;
        let gyro_cols = gyro_columns(header);
        let width = columns.iter().max().map_or(0, |m| m + 1);
        let mut rows = Vec::with_capacity(text.len() / 40);
        let mut skipped = SkippedRows::default();
        for (line, content) in lines {
            match parse_row(content, &columns, width, &options.aliases) {
                Ok(row) => rows.push(Row {
                    line,
                    gyro: gyro_cols.and_then(|c| gyro_of(content, c)),
                    ..row
                }),
                Err(RowError::Unusable(reason) | RowError::Malformed(reason))
                    if options.skip_invalid =>
                {
                    skipped.note(line, reason);
                }
                Err(RowError::Unusable(reason) | RowError::Malformed(reason)) => {
                    return Err(input_error(file, Some(line), reason));
                }
            }
        }
        (rows, skipped)
    };
    if rows.is_empty() {
        let why = match &skipped.first {
            Some((line, why)) => format!(
                "no usable data rows ({} skipped, first at line {line}: {why})",
                skipped.count
            ),
            None => "no data rows".into(),
        };
        return Err(input_error(file, None, why));
    }
    Ok((rows, skipped))
}

/// Positions of `gx,gy,gz` in the header, if it has all three.
fn gyro_columns(header: &str) -> Option<[usize; 3]> {
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let at = |n: &str| names.iter().position(|h| *h == n);
    Some([at("gx")?, at("gy")?, at("gz")?])
}

/// The row's gyro reading, when all three cells hold finite numbers.
fn gyro_of(content: &str, cols: [usize; 3]) -> Option<[f64; 3]> {
    let fields: Vec<&str> = content.split(',').map(str::trim).collect();
    let v = cols.map(|c| fields.get(c).and_then(|f| f.parse::<f64>().ok()));
    let [Some(x), Some(y), Some(z)] = v else {
        return None;
    };
    [x, y, z].iter().all(|c| c.is_finite()).then_some([x, y, z])
}

/// The rows of armcap's own `samples.csv`, read as the session reader reads them: a last line
/// without its newline was cut short and is not a row; a row that does not parse is an error
/// (unless `skip_invalid`); a sample that fails [`check_sample_row`], has no usable quaternion,
/// or comes from an unmapped sensor is skipped and counted.
fn parse_own_rows(
    text: &str,
    file: &str,
    options: &ProcessOptions,
) -> Result<(Vec<Row>, SkippedRows), ProcessError> {
    let complete = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    let mut rows = Vec::with_capacity(text.len() / 80);
    let mut skipped = SkippedRows::default();
    let mut times = RowTimes::default();
    for (i, content) in complete.lines().enumerate().skip(1) {
        let line = i + 1;
        let content = content.trim_end_matches('\r');
        if content.trim().is_empty() {
            continue;
        }
        let parsed = match parse_sample_row(content) {
            Ok(r) => r,
            Err(reason) if options.skip_invalid => {
                skipped.note(line, reason);
                continue;
            }
            Err(reason) => return Err(input_error(file, Some(line), reason)),
        };
        match times
            .check(parsed.t_s)
            .and_then(|()| own_row(&parsed, &options.aliases))
        {
            Ok(row) => rows.push(Row { line, ..row }),
            Err(why) => skipped.note(line, why),
        }
    }
    Ok((rows, skipped))
}

/// One `samples.csv` row as a process row, or why it is not usable.
fn own_row(row: &SampleRow, aliases: &[SensorAlias]) -> Result<Row, String> {
    check_sample_row(row)?;
    let segment = segment_of(&row.sensor, aliases)
        .ok_or_else(|| format!("sensor '{}' is not mapped to a segment", row.sensor))?;
    let wxyz = row.sample.quat_wxyz.ok_or(
        "no quaternion (a host-fused sensor: process the session directory, which fuses it)",
    )?;
    let gyro = row
        .sample
        .gyro_radps
        .filter(|g| g.iter().all(|c| c.is_finite()));
    rotation_row(row.t_s, segment, wxyz)
        .map(|r| Row { gyro, ..r })
        .map_err(|e| match e {
            RowError::Unusable(r) | RowError::Malformed(r) => r,
        })
}

/// A segment name or an alias.
fn segment_of(name: &str, aliases: &[SensorAlias]) -> Option<Segment> {
    name.parse::<Segment>()
        .ok()
        .or_else(|| aliases.iter().find(|a| a.name == name).map(|a| a.segment))
}

/// Why a row was not taken.
#[derive(Debug, Clone, PartialEq)]
enum RowError {
    /// The row is well-formed but its sample is not usable (NaN, zero or non-unit quaternion).
    Unusable(String),
    /// The row is not a row of this file's format.
    Malformed(String),
}

#[cfg(test)]
impl RowError {
    fn reason(self) -> String {
        match self {
            RowError::Unusable(r) | RowError::Malformed(r) => r,
        }
    }
}

fn input_error(file: &str, line: Option<usize>, reason: String) -> ProcessError {
    ProcessError::Input {
        file: file.to_owned(),
        line,
        reason,
    }
}

/// The required fields of a line in [`REQUIRED_COLUMNS`] order, picked without allocating,
/// and the line's field count.
fn pick_fields<'a>(content: &'a str, columns: &[usize; 6]) -> ([&'a str; 6], usize) {
    let mut fields = [""; REQUIRED_COLUMNS.len()];
    let mut count = 0;
    for (j, field) in content.split(',').enumerate() {
        count = j + 1;
        for (slot, column) in fields.iter_mut().zip(columns) {
            if *column == j {
                *slot = field.trim();
            }
        }
    }
    (fields, count)
}

/// Parse one data line (without its line number).
fn parse_row(
    content: &str,
    columns: &[usize; 6],
    width: usize,
    aliases: &[SensorAlias],
) -> Result<Row, RowError> {
    let (fields, count) = pick_fields(content, columns);
    if count < width {
        return Err(RowError::Malformed(format!(
            "expected at least {width} fields, found {count}"
        )));
    }
    let t_s = number(fields[0], "t").map_err(RowError::Malformed)?;
    crate::input::check_sample_time(t_s).map_err(RowError::Malformed)?;
    let name = fields[1];
    let segment = segment_of(name, aliases).ok_or_else(|| {
        RowError::Malformed(format!(
            "unknown sensor '{name}' (expected torso, upper_arm, forearm or a --sensor alias)"
        ))
    })?;
    let mut wxyz = [0.0; 4];
    for (k, value) in wxyz.iter_mut().enumerate() {
        *value = number(fields[2 + k], REQUIRED_COLUMNS[2 + k]).map_err(RowError::Unusable)?;
    }
    rotation_row(t_s, segment, wxyz)
}

/// A row of `segment` at `t_s` if `wxyz` is a usable rotation (the one rule,
/// [`crate::kinematics::unit_quat_from_wxyz`]).
fn rotation_row(t_s: f64, segment: Segment, wxyz: [f64; 4]) -> Result<Row, RowError> {
    let norm = quat_from_wxyz(wxyz).length();
    if norm < MIN_QUAT_NORM {
        return Err(RowError::Unusable(
            "zero quaternion (no orientation)".into(),
        ));
    }
    let q = unit_quat_from_wxyz(wxyz).ok_or_else(|| {
        RowError::Unusable(format!(
            "quaternion norm {norm:.4} is not a rotation (| ‖q‖ − 1 | > {MAX_QUAT_NORM_ERROR})"
        ))
    })?;
    Ok(Row {
        t_s,
        segment,
        wxyz,
        gyro: None,
        q,
        line: 0,
    })
}

/// A finite number, or a reason naming the column.
fn number(text: &str, column: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("{column} is not finite ('{text}')")),
        Err(_) => Err(format!("{column} is not a number ('{text}')")),
    }
}

/// The `--calibrate` windows → a solved calibration.
fn calibrate(
    rows: &[Row],
    file: &str,
    options: &ProcessOptions,
) -> Result<Calibration, ProcessError> {
    let find = |pose: Pose| -> Result<Option<CalibrateSpec>, ProcessError> {
        let mut specs = options.calibrate.iter().filter(|s| s.pose == pose);
        let first = specs.next().copied();
        match specs.next() {
            Some(_) => Err(ProcessError::Options(format!(
                "--calibrate {pose}@T given more than once"
            ))),
            None => Ok(first),
        }
    };
    let tpose = match (find(Pose::TPose)?, &options.calibration) {
        (Some(t), _) => t,
        (None, Some(preset)) if options.calibrate.is_empty() => return Ok(preset.clone()),
        (None, _) => {
            return Err(ProcessError::Options(
                "--calibrate tpose@T is required (optionally with npose@T)".into(),
            ));
        }
    };
    let npose = find(Pose::NPose)?;
    let side = options.model.side;
    let settings = &options.settings;
    let t = capture_window(rows, file, tpose, settings)?;
    let solved = match npose {
        None => solve_tpose(&t, side, settings),
        Some(n) => solve_tpose_npose(
            &t,
            &capture_window(rows, file, n, settings)?,
            side,
            settings,
        ),
    };
    solved.map_err(|e| input_error(file, None, format!("calibration failed: {e}")))
}

/// Capture one `--calibrate` window from the (sorted) rows.
fn capture_window(
    rows: &[Row],
    file: &str,
    spec: CalibrateSpec,
    settings: &Settings,
) -> Result<crate::calibration::PoseCapture, ProcessError> {
    let half = settings.window_half_s + WINDOW_EDGE_S;
    let start = rows.partition_point(|r| r.t_s < spec.t_s - half);
    let end = rows.partition_point(|r| r.t_s <= spec.t_s + half);
    let mut quats: [Vec<DQuat>; 3] = Default::default();
    let mut lines: [Vec<usize>; 3] = Default::default();
    for row in &rows[start..end] {
        quats[row.segment.index()].push(row.q);
        lines[row.segment.index()].push(row.line);
    }
    let (lo, hi) = (
        spec.t_s - settings.window_half_s,
        spec.t_s + settings.window_half_s,
    );
    let samples = [&quats[0][..], &quats[1][..], &quats[2][..]];
    capture_pose(spec.pose, samples, settings.stillness_threshold_deg).map_err(|e| {
        let (line, what) = match &e {
            CaptureError::Moving {
                segment,
                worst_sample,
                ..
            } => (
                lines[segment.index()].get(*worst_sample).copied(),
                format!("subject not still: {e}"),
            ),
            _ => (None, e.to_string()),
        };
        input_error(
            file,
            line,
            format!("--calibrate {spec}: {what} (window {lo}..{hi} s)"),
        )
    })
}

/// One output row per distinct t once every sensor has reported, each sensor sample-and-held:
/// the rows go through the session engine (board orientations, the solved calibration, the
/// heading correction if asked for), its frames through the shared CSV writer.
fn write_rows(
    rows: &[Row],
    calibration: &Calibration,
    options: &ProcessOptions,
    out: &mut impl Write,
) -> Result<usize, ProcessError> {
    use crate::heading::HeadingCorrection;
    writeln!(out, "{OUTPUT_HEADER}")?;
    let model = &options.model;
    let mut cfg = crate::config::Config::default();
    cfg.body.side = model.side;
    cfg.body.segments_m = model.lengths.as_array();
    cfg.calibration.heading = options.settings.heading_mode;
    cfg.calibration.heading_correction = Some(options.heading_correction);
    for s in &mut cfg.sensors {
        s.fusion = crate::fusion::Mode::Board;
    }
    let mut engine = Engine::new(
        &cfg,
        EngineOptions {
            sampling: Some(Sampling::EachInstant),
            max_hold_s: f64::INFINITY,
            collect_frames: true,
            ..EngineOptions::default()
        },
    );
    engine.adopt_calibration(Some(calibration.clone()), 0.0);
    let id_of = |seg: Segment| {
        cfg.sensors
            .iter()
            .find(|s| s.segment == seg)
            .map_or(0, |s| s.id)
    };
    // Smoothing needs the whole run first; otherwise frames are written as they come.
    let smooth = options.heading_correction == HeadingCorrection::Elbow && !options.causal;
    let mut written = 0;
    let mut kept = Vec::new();
    for row in rows {
        let sample = Sample {
            sensor_id: id_of(row.segment),
            quat_wxyz: Some(row.wxyz),
            gyro_radps: row.gyro,
            ..Sample::default()
        };
        let ev = Event::Sample(TimedSample {
            host_time_s: row.t_s,
            sample,
        });
        engine.on_acquisition_event(&ev, row.t_s);
        if smooth {
            kept.extend(engine.take_frames());
        } else {
            written += write_frames(&mut engine.take_frames(), out)?;
        }
    }
    engine.finish();
    kept.extend(engine.take_frames());
    if smooth {
        let timeline = crate::calibration::Timeline::fixed(calibration.clone());
        crate::engine::heading::smooth_elbow(&mut kept, &timeline, model);
    }
    written += write_frames(&mut kept, out)?;
    out.flush()?;
    Ok(written)
}

/// Write the calibrated frames in `frames`, draining it.
fn write_frames(
    frames: &mut Vec<crate::engine::OutputFrame>,
    out: &mut impl Write,
) -> Result<usize, ProcessError> {
    let mut n = 0;
    for f in frames.drain(..) {
        if let Some(o) = &f.output {
            write_row(out, f.t_s, &o.angles, &o.positions)?;
            n += 1;
        }
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flag_values_parse_and_reject() {
        let spec: CalibrateSpec = "npose@2.5".parse().expect("spec");
        assert_eq!(spec.pose, Pose::NPose);
        assert!((spec.t_s - 2.5).abs() < 1e-12);
        assert!("tpose".parse::<CalibrateSpec>().is_err());
        assert!("xpose@1".parse::<CalibrateSpec>().is_err());
        assert!("tpose@nan".parse::<CalibrateSpec>().is_err());
        assert_eq!(
            "-y".parse::<crate::kinematics::Axis>(),
            Ok(crate::kinematics::Axis::NegY)
        );
        let alias: SensorAlias = "imu7=forearm".parse().expect("alias");
        assert_eq!(alias.segment, Segment::Forearm);
    }

    #[test]
    fn row_errors_name_the_reason() {
        let cols = [0, 1, 2, 3, 4, 5];
        let err = |s: &str| {
            parse_row(s, &cols, 6, &[])
                .err()
                .map(RowError::reason)
                .unwrap_or_default()
        };
        assert!(err("0.1,elbow,1,0,0,0").contains("unknown sensor 'elbow'"));
        assert!(err("0.1,torso,NaN,0,0,0").contains("qw is not finite"));
        assert!(err("0.1,torso,0,0,0,0").contains("zero quaternion"));
        assert!(err("0.1,torso,1,0,0").contains("expected at least 6 fields"));
        assert!(err("x,torso,1,0,0,0").contains("t is not a number"));
        assert!(err("0.1,torso,2,0,0,0").contains("norm 2.0000 is not a rotation"));
        let ok = parse_row("0.1,torso,1.05,0,0,0", &cols, 6, &[]).expect("row");
        assert!((ok.q.w - 1.0).abs() < 1e-12, "normalised");
    }
}
