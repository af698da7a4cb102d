//! `armcap fuse`: fuse raw gyro/accel(/mag) samples into orientation quaternions, causally
//! (the real-time filter, as live) or offline (forward + backward). Reads a raw CSV, armcap's
//! own `samples.csv`, or a session directory (decoded as `export` decodes it).
//!
//! Owns the command's flags, its inputs and the one rule for their unusable rows (armcap's own
//! files skip and count them; a user's CSV fails at the row's line unless `--skip-invalid`).
//! All estimation lives in [`crate::fusion`].

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;

use std::io::{BufRead as _, Read as _};

use crate::fusion::samples::{RawSample, RawSamples, open_maybe_gz, read_raw};
use crate::fusion::{Filter, Settings, offline, validity};
use crate::kinematics::quat_to_wxyz;
use crate::recording::session::{
    RowTimes, SAMPLES_HEADER, Session, SkippedRows, check_sample_row, parse_sample_row,
};

/// Fallback sample time when timestamps give none, s.
const FALLBACK_DT_S: f64 = 0.01;

/// Which channels the filter fuses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum FuseMode {
    /// Gyro + accel: z up, arbitrary heading.
    #[value(name = "6d")]
    SixD,
    /// Gyro + accel + magnetometer: ENU (x east, y magnetic north, z up).
    #[default]
    #[value(name = "9d")]
    NineD,
}

/// Flags of `armcap fuse`.
#[derive(Debug, Clone, clap::Args)]
pub struct FuseArgs {
    /// Input: a raw CSV `[sensor,]t,gx,gy,gz,ax,ay,az[,mx,my,mz]` (rad/s, m/s², µT; `.gz`
    /// accepted; the magnetometer columns only for 9d), armcap's own samples.csv, or a session
    /// directory (its samples decoded from raw.bin, as `export` does).
    pub input: PathBuf,
    /// Output CSV `[sensor,]t,qw,qx,qy,qz`, one row per input row with gyro and accel.
    #[arg(short, long)]
    pub output: PathBuf,
    /// 6d (gyro + accel) or 9d (with magnetometer).
    #[arg(long, value_enum, default_value_t = FuseMode::NineD)]
    pub mode: FuseMode,
    /// Non-causal estimation (forward + backward): more accurate, for recorded data.
    #[arg(long)]
    pub offline: bool,
    /// Nominal sample rate, Hz, 0.1..8000 (default: from the median timestamp step).
    #[arg(long, value_parser = crate::cli::values::rate_hz)]
    pub rate: Option<f64>,
    /// Skip unusable rows (malformed, or physically impossible values) and report how many,
    /// instead of failing at the first. armcap's own samples.csv and session directories
    /// always skip and count unusable samples.
    #[arg(long, alias = "skip-bad")]
    pub skip_invalid: bool,
}

/// What `fuse` reads: the samples and where they came from.
struct FuseInput {
    raw: RawSamples,
    /// armcap's own samples (samples.csv or a session): unusable samples are skipped, not errors.
    own: bool,
    /// What reading met, for the operator.
    notes: Vec<String>,
    /// What `raw.lines` counts: file lines, or samples of a session.
    row_word: &'static str,
}

/// Run `armcap fuse`.
pub fn run(args: FuseArgs) -> anyhow::Result<()> {
    super::output::check(&args.output, &inputs_of(&args))?;
    let input = read_input(&args).with_context(|| format!("reading {}", args.input.display()))?;
    let name = args.input.display();
    for n in &input.notes {
        eprintln!("armcap fuse: {name}: {n}");
    }
    let raw = &input.raw;
    if args.mode == FuseMode::NineD && !raw.samples.iter().any(|s| s.mag_ut.is_some()) {
        anyhow::bail!(
            "{name}: no magnetometer samples: --mode 9d fuses mx,my,mz; use --mode 6d (gyro and \
             accel only)"
        );
    }
    if !input.own && !args.skip_invalid {
        refuse_impossible(raw, args.mode).with_context(|| name.to_string())?;
    }
    let fused = fuse_samples(&raw.samples, &args, &Settings::DEFAULT);
    if let Some((i, why)) = fused.first_invalid {
        let line = raw
            .lines
            .get(i)
            .map_or(String::new(), |l| format!("{} {l}: ", input.row_word));
        eprintln!(
            "armcap fuse: skipped {} rows with physically impossible values in {name} (first: \
             {line}{why}); their output rows repeat the previous orientation",
            fused.invalid,
        );
    }
    write_output(&args, raw.has_sensor, &raw.samples, &fused.quats)
        .with_context(|| format!("writing {}", args.output.display()))
}

/// A user's CSV with a physically impossible value is an error at its line (the one rule for
/// unusable rows; `--skip-invalid` skips and counts them instead).
fn refuse_impossible(raw: &RawSamples, mode: FuseMode) -> anyhow::Result<()> {
    for (s, line) in raw.samples.iter().zip(&raw.lines) {
        let mag = (mode == FuseMode::NineD).then_some(s.mag_ut).flatten();
        if let Err(why) = validity::check_raw(Some(s.gyro_radps), Some(s.accel_mps2), mag) {
            anyhow::bail!(
                "line {line}: {why} (--skip-invalid skips and counts such rows, holding the \
                 previous orientation)"
            );
        }
    }
    Ok(())
}

/// Read a raw CSV, armcap's own samples.csv, or a session directory.
fn read_input(args: &FuseArgs) -> anyhow::Result<FuseInput> {
    if args.input.is_dir() {
        return read_session(&args.input);
    }
    let mut first = String::new();
    open_maybe_gz(&args.input)?.read_line(&mut first)?;
    if first.trim_end() == SAMPLES_HEADER {
        let mut text = String::new();
        open_maybe_gz(&args.input)?.read_to_string(&mut text)?;
        return own_rows(&text, args.skip_invalid);
    }
    let raw = read_raw(open_maybe_gz(&args.input)?, args.skip_invalid)?;
    let mut notes = Vec::new();
    if let Some((line, why)) = &raw.first_skipped {
        notes.push(format!(
            "skipped {} malformed rows (first: line {line}: {why})",
            raw.skipped
        ));
    }
    Ok(FuseInput {
        raw,
        own: false,
        notes,
        row_word: "line",
    })
}

/// A session directory: its samples, decoded from `raw.bin` (else `samples.csv`) exactly as
/// `export` decodes them.
fn read_session(dir: &std::path::Path) -> anyhow::Result<FuseInput> {
    let session = Session::open(dir)?;
    let (samples, mut notes) = crate::engine::offline::session_samples_with_notes(&session)?;
    let mut raw = own_samples();
    let mut left_out = 0;
    for (i, ts) in samples.iter().enumerate() {
        let name = session.meta.sensor_name(ts.sample.sensor_id);
        match raw_sample(name, ts.host_time_s, &ts.sample) {
            Some(s) => {
                raw.samples.push(s);
                raw.lines.push(i + 1);
            }
            None => left_out += 1,
        }
    }
    notes.extend(own_notes(&SkippedRows::default(), left_out));
    Ok(FuseInput {
        raw,
        own: true,
        notes,
        row_word: "sample",
    })
}

/// armcap's own `samples.csv`, read as the session reader reads it: a last line without its
/// newline was cut short; a row that does not parse is an error at its line (unless
/// `skip_invalid`); a row failing [`check_sample_row`] or [`RowTimes`] is skipped and counted;
/// rows without gyro and accel are left out.
fn own_rows(text: &str, skip_invalid: bool) -> anyhow::Result<FuseInput> {
    let complete = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    let mut raw = own_samples();
    let (mut skipped, mut times, mut left_out) = (SkippedRows::default(), RowTimes::default(), 0);
    for (i, content) in complete.lines().enumerate().skip(1) {
        let (line, content) = (i + 1, content.trim_end_matches('\r'));
        if content.trim().is_empty() {
            continue;
        }
        let row = match parse_sample_row(content) {
            Ok(r) => r,
            Err(why) if skip_invalid => {
                skipped.note(line, why);
                continue;
            }
            Err(why) => anyhow::bail!("line {line}: {why}"),
        };
        if let Err(why) = check_sample_row(&row).and_then(|()| times.check(row.t_s)) {
            skipped.note(line, why);
            continue;
        }
        match raw_sample(row.sensor.clone(), row.t_s, &row.sample) {
            Some(s) => {
                raw.samples.push(s);
                raw.lines.push(line);
            }
            None => left_out += 1,
        }
    }
    Ok(FuseInput {
        raw,
        own: true,
        notes: own_notes(&skipped, left_out),
        row_word: "line",
    })
}

/// An empty sample set of armcap's own layout (sensor names, magnetometer columns).
fn own_samples() -> RawSamples {
    RawSamples {
        has_sensor: true,
        has_mag_columns: true,
        ..RawSamples::default()
    }
}

/// A decoded sample as a raw sample of `sensor`; `None` without gyro and accel.
fn raw_sample(sensor: String, t_s: f64, s: &crate::protocol::Sample) -> Option<RawSample> {
    Some(RawSample {
        sensor: Some(sensor),
        t_s,
        gyro_radps: s.gyro_radps?,
        accel_mps2: s.accel_mps2?,
        mag_ut: s.mag_ut,
    })
}

/// What reading armcap's own samples met, for the operator.
fn own_notes(skipped: &SkippedRows, left_out: usize) -> Vec<String> {
    let mut notes = Vec::new();
    if let Some((line, why)) = &skipped.first {
        notes.push(format!(
            "skipped {} unusable rows (first: line {line}: {why})",
            skipped.count
        ));
    }
    if left_out > 0 {
        notes.push(format!(
            "{left_out} samples without gyro and accel (board-fused sensors) left out"
        ));
    }
    notes
}

/// Median positive timestamp step, s.
fn median_dt(samples: &[&RawSample]) -> Option<f64> {
    let mut d: Vec<f64> = samples
        .windows(2)
        .map(|w| w[1].t_s - w[0].t_s)
        .filter(|d| *d > 0.0 && d.is_finite())
        .collect();
    d.sort_by(f64::total_cmp);
    d.get(d.len() / 2).copied()
}

/// What [`fuse_samples`] produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Fused {
    /// Orientation `[w,x,y,z]` for every input row (an invalid row repeats the previous one).
    pub quats: Vec<[f64; 4]>,
    /// Rows not fused: a physically impossible value ([`validity::check_raw`]).
    pub invalid: usize,
    /// The first such row (index among the data rows) and why.
    pub first_invalid: Option<(usize, validity::InvalidRaw)>,
}

/// Orientation for every sample, each sensor fused on its own; rows with impossible values are
/// left out of the filter and counted.
pub fn fuse_samples(samples: &[RawSample], args: &FuseArgs, settings: &Settings) -> Fused {
    let mut by_sensor: BTreeMap<Option<&str>, Vec<usize>> = BTreeMap::new();
    let mut invalid: Vec<usize> = Vec::new();
    let mut first_invalid = None;
    for (i, s) in samples.iter().enumerate() {
        let mag = (args.mode == FuseMode::NineD).then_some(s.mag_ut).flatten();
        match validity::check_raw(Some(s.gyro_radps), Some(s.accel_mps2), mag) {
            Ok(()) => by_sensor.entry(s.sensor.as_deref()).or_default().push(i),
            Err(why) => {
                first_invalid = first_invalid.or(Some((i, why)));
                invalid.push(i);
            }
        }
    }
    let mut quats = fuse_valid(samples, &by_sensor, args, settings);
    hold_previous(samples, &mut quats, &invalid);
    Fused {
        quats,
        invalid: invalid.len(),
        first_invalid,
    }
}

/// An invalid row takes the orientation of the previous row of the same sensor (identity
/// before any).
fn hold_previous(samples: &[RawSample], quats: &mut [[f64; 4]], invalid: &[usize]) {
    for &i in invalid {
        let sensor = samples[i].sensor.as_deref();
        let prev = (0..i)
            .rev()
            .find(|&j| samples[j].sensor.as_deref() == sensor);
        if let Some(j) = prev {
            quats[i] = quats[j];
        }
    }
}

fn fuse_valid(
    samples: &[RawSample],
    by_sensor: &BTreeMap<Option<&str>, Vec<usize>>,
    args: &FuseArgs,
    settings: &Settings,
) -> Vec<[f64; 4]> {
    let mut out = vec![[1.0, 0.0, 0.0, 0.0]; samples.len()];
    for rows in by_sensor.values() {
        let mut mine: Vec<RawSample> = rows.iter().map(|&i| samples[i].clone()).collect();
        if args.mode == FuseMode::SixD {
            mine.iter_mut().for_each(|s| s.mag_ut = None);
        }
        let refs: Vec<&RawSample> = mine.iter().collect();
        let dt_s = args
            .rate
            .map(|r| 1.0 / r)
            .or_else(|| median_dt(&refs))
            .unwrap_or(FALLBACK_DT_S);
        let quats = if args.offline {
            fuse_offline(&mine, dt_s, settings, args.mode)
        } else {
            fuse_causal(&mine, dt_s, settings)
        };
        for (&i, q) in rows.iter().zip(quats) {
            out[i] = q;
        }
    }
    out
}

fn fuse_causal(samples: &[RawSample], dt_s: f64, settings: &Settings) -> Vec<[f64; 4]> {
    let mut filter = Filter::new(*settings, dt_s);
    let mut last_t: Option<f64> = None;
    samples
        .iter()
        .map(|s| {
            let dt = match last_t {
                Some(t) if s.t_s > t => s.t_s - t,
                _ => dt_s,
            };
            last_t = Some(s.t_s);
            filter.update_dt(dt, s.gyro_radps, s.accel_mps2, s.mag_ut);
            filter.quat_wxyz()
        })
        .collect()
}

fn fuse_offline(
    samples: &[RawSample],
    dt_s: f64,
    settings: &Settings,
    mode: FuseMode,
) -> Vec<[f64; 4]> {
    let estimate = offline::estimate(samples, dt_s, settings);
    let has_mag = samples.iter().any(|s| s.mag_ut.is_some());
    if mode == FuseMode::NineD && has_mag {
        estimate.quat_9d
    } else {
        estimate.quat_6d
    }
}

/// What `fuse` must not write over: its input file or session.
fn inputs_of(args: &FuseArgs) -> super::output::Protected {
    if args.input.is_dir() {
        crate::commands::export::session_inputs(&args.input)
    } else {
        super::output::Protected::none().file(&args.input)
    }
}

fn write_output(
    args: &FuseArgs,
    has_sensor: bool,
    samples: &[RawSample],
    quats: &[[f64; 4]],
) -> anyhow::Result<()> {
    super::output::write_output(&args.output, &inputs_of(args), |w| {
        write_rows(w, has_sensor, samples, quats)
    })
}

fn write_rows(
    w: &mut super::output::Sink,
    has_sensor: bool,
    samples: &[RawSample],
    quats: &[[f64; 4]],
) -> anyhow::Result<()> {
    writeln!(
        w,
        "{}t,qw,qx,qy,qz",
        if has_sensor { "sensor," } else { "" }
    )?;
    for (s, q) in samples.iter().zip(quats) {
        if has_sensor {
            write!(w, "{},", s.sensor.as_deref().unwrap_or(""))?;
        }
        let q = quat_to_wxyz(crate::kinematics::quat_from_wxyz(*q).normalize());
        writeln!(
            w,
            "{},{:.9},{:.9},{:.9},{:.9}",
            s.t_s, q[0], q[1], q[2], q[3]
        )?;
    }
    w.flush()?;
    Ok(())
}
