//! `armcap export`: a recorded session as CSV, BVH, OpenSense STO, OpenSim MOT, an OpenSim
//! model of the subject's arms or a range-of-motion summary.
//!
//! Owns the command's flags and the output file: written to a temporary name beside the target
//! and renamed into place, so a failed export never leaves a file that looks complete. Must not
//! know the formats (that is [`crate::engine::export`]).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context as _;

use super::output::Protected;
use crate::calibration::{HeadingMode, Pose};
use crate::engine::export::{ExportOptions, Format, export_session};
use crate::fusion::Mode;
use crate::kinematics::Side;
use crate::recording::session::{SESSION_FILES, Session};
use crate::recording::sto;

/// `--format` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatArg {
    /// Joint angles and positions, as `armcap process` writes them.
    Csv,
    /// Biovision hierarchy (Blender, MotionBuilder, most BVH readers).
    Bvh,
    /// OpenSim OpenSense orientations (IMU placer, IMU inverse kinematics).
    Sto,
    /// OpenSim motion file of the model's coordinates (load it onto the `osim` model).
    Mot,
    /// OpenSim model of the subject's arm (bodies named as the STO columns, T-pose default).
    Osim,
    /// Range of motion: each angle's min, max and range per side, over the session and per
    /// marker interval (CSV; docs/FORMATS.md).
    Rom,
}

/// Flags of `armcap export`.
#[derive(Debug, Clone, clap::Args)]
pub struct ExportArgs {
    /// Session directory (as written by `armcap record` or `r` in the monitor).
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
    /// Output format.
    #[arg(long, short = 'f', value_enum)]
    pub format: FormatArg,
    /// Output file.
    #[arg(long, short = 'o', value_name = "FILE")]
    pub output: PathBuf,
    /// The subject held POSE (tpose, npose) around T seconds from the start of the recording;
    /// repeatable. Without it, the session's recorded calibrations are used.
    #[arg(long, value_name = "POSE@T", value_parser = parse_pose_at)]
    pub calibrate: Vec<(Pose, f64)>,
    /// Heading mode (shared, independent) instead of the recorded one.
    #[arg(long, value_enum)]
    pub heading: Option<HeadingMode>,
    /// Instrumented arm (right, left) instead of the recorded one.
    #[arg(long, value_enum)]
    pub side: Option<Side>,
    /// Segment lengths L1,L2,L3,L4 in metres instead of the recorded ones.
    #[arg(long, value_name = "L1,L2,L3,L4", value_parser = parse_segments)]
    pub segments: Option<[f64; 4]>,
    /// Output frame rate, Hz, 0.1..8000 (default: the rate the live monitor ran at).
    #[arg(long, value_name = "HZ", value_parser = crate::cli::values::rate_hz)]
    pub rate: Option<f64>,
    /// Orientation source of every sensor (board, host-6d, host-9d) instead of the recorded one.
    #[arg(long, value_enum)]
    pub fusion: Option<Mode>,
    /// Non-causal (forward–backward) host fusion: better offline, not what was seen live.
    #[arg(long)]
    pub offline: bool,
    /// Start the file at the first frame at or after T (session seconds; STO default: the
    /// calibration's T-pose, where OpenSense's IMUPlacer calibrates).
    #[arg(long, value_name = "T", value_parser = crate::cli::values::pose_time_s)]
    pub from: Option<f64>,
    /// Heading corrections (remove 6-axis heading drift): both, elbow, shoulder or off
    /// (default: the session's; both with independent headings).
    #[arg(long, value_enum)]
    pub heading_correction: Option<crate::heading::HeadingCorrection>,
    /// The heading corrections exactly as the live monitor applied it, instead of the
    /// forward–backward smoothed one.
    #[arg(long)]
    pub causal: bool,
}

/// Parse `POSE@T`, e.g. `tpose@1.5`.
pub fn parse_pose_at(s: &str) -> Result<(Pose, f64), String> {
    let (pose, t) = s
        .split_once('@')
        .ok_or_else(|| format!("`{s}`: expected POSE@T, e.g. tpose@1.5"))?;
    let pose: Pose = pose.parse().map_err(|e| format!("`{s}`: {e}"))?;
    let t = crate::cli::values::pose_time_s(t)
        .map_err(|e| format!("`{s}`: T must be seconds from the start, e.g. 1.5: {e}"))?;
    Ok((pose, t))
}

/// Parse `L1,L2,L3,L4` in metres.
pub fn parse_segments(s: &str) -> Result<[f64; 4], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(crate::cli::values::segment_m)
        .collect::<Result<_, _>>()
        .map_err(|e| format!("`{s}`: {e}"))?;
    <[f64; 4]>::try_from(v).map_err(|_| format!("`{s}`: expected four lengths in metres"))
}

/// Write `text` to `path` by [`super::output::write_output`]'s rules (`-` = stdout; links
/// resolved; a FIFO or a device in place; else a temporary file renamed into place; never over
/// what `protected` holds).
pub fn write_atomically(path: &Path, protected: &Protected, text: &str) -> anyhow::Result<()> {
    super::output::write_output(path, protected, |w| Ok(w.write_all(text.as_bytes())?))
}

/// What an export of the session in `dir` must not write over.
pub fn session_inputs(dir: &Path) -> Protected {
    Protected::none().session(dir, SESSION_FILES)
}

/// Run `armcap export`.
pub fn run(args: ExportArgs) -> anyhow::Result<()> {
    let inputs = session_inputs(&args.dir);
    super::output::check(&args.output, &inputs)?;
    let session = Session::open(&args.dir)?;
    let format = match args.format {
        FormatArg::Csv => Format::Csv,
        FormatArg::Bvh => Format::Bvh,
        FormatArg::Sto => Format::Sto,
        FormatArg::Mot => Format::Mot,
        FormatArg::Osim => Format::Osim,
        FormatArg::Rom => Format::Rom,
    };
    if let Some(r) = args.rate.filter(|r| !(r.is_finite() && *r > 0.0)) {
        anyhow::bail!("--rate {r}: expected a positive number of Hz");
    }
    let opts = ExportOptions {
        calibrate: args.calibrate,
        heading: args.heading,
        side: args.side,
        segments_m: args.segments,
        rate_hz: args.rate,
        fusion: args.fusion,
        offline_fusion: args.offline,
        from_t_s: args.from,
        heading_correction: args.heading_correction,
        causal: args.causal,
        ..ExportOptions::default()
    };
    let (text, notes) = export_session(&session, format, &opts)
        .with_context(|| format!("exporting {}", args.dir.display()))?;
    for n in notes {
        eprintln!("armcap export: {n}");
    }
    write_atomically(&args.output, &inputs, &text)?;
    if format == Format::Sto {
        let (cfg, _) = crate::engine::export::session_config(&session.meta, &opts)?;
        let hint = sto::opensense_hint(&text, cfg.calibration.torso_forward_axis);
        eprintln!("armcap export: {hint}");
    }
    Ok(())
}
