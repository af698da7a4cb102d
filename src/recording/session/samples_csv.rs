//! `samples.csv` rows: the row type, its text codec (shortest round-trip numbers, so a row read
//! back gives the same `f64`s) and the one rule for unusable rows, with the time rule.
//!
//! Owns the row format and the rules. Must not open files.

use super::MAX_CHUNK_TIME_STEP_S;
use crate::protocol::{Sample, SampleFlags, Seq};

/// One decoded sample with its host time and segment name, as one row of `samples.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleRow {
    /// Host time, seconds.
    pub t_s: f64,
    /// Segment name (from the sensor map).
    pub sensor: String,
    /// The decoded sample.
    pub sample: Sample,
}

fn push_opt3(line: &mut String, v: Option<[f64; 3]>) {
    use std::fmt::Write as _;
    match v {
        // Display prints the shortest text that parses back to the same f64.
        Some([a, b, c]) => {
            let _ = write!(line, ",{a},{b},{c}");
        }
        None => line.push_str(",,,"),
    }
}

/// Append one `samples.csv` row (with its newline) to `line`.
pub fn format_sample_row(line: &mut String, t_s: f64, sensor: &str, s: &Sample) {
    use std::fmt::Write as _;
    let _ = write!(line, "{t_s},{sensor}");
    match s.quat_wxyz {
        Some([w, x, y, z]) => {
            let _ = write!(line, ",{w},{x},{y},{z}");
        }
        None => line.push_str(",,,,"),
    }
    push_opt3(line, s.gyro_radps);
    push_opt3(line, s.accel_mps2);
    push_opt3(line, s.mag_ut);
    let _ = write!(line, ",{}", s.sensor_id);
    match s.seq {
        Some(q) => {
            let _ = write!(line, ",{},{}", q.value, q.modulus);
        }
        None => line.push_str(",,"),
    }
    match s.device_time_us {
        Some(us) => {
            let _ = write!(line, ",{us}");
        }
        None => line.push(','),
    }
    let _ = writeln!(line, ",{}", s.flags.0);
}

fn cell<T: std::str::FromStr>(cells: &[&str], i: usize, name: &str) -> Result<Option<T>, String> {
    match cells.get(i).copied() {
        None | Some("") => Ok(None),
        Some(s) => s.parse().map(Some).map_err(|_| format!("bad {name} `{s}`")),
    }
}

fn cells_n<const N: usize>(cells: &[&str], first: usize) -> Result<Option<[f64; N]>, String> {
    let mut v = [0.0; N];
    let mut present = 0;
    for (k, x) in v.iter_mut().enumerate() {
        if let Some(f) = cell::<f64>(cells, first + k, "number")? {
            *x = f;
            present += 1;
        }
    }
    match present {
        0 => Ok(None),
        p if p == N => Ok(Some(v)),
        _ => Err(format!("columns {}..{} partly empty", first + 1, first + N)),
    }
}

/// Column indices of `samples.csv`.
mod col {
    pub const QUAT: usize = 2;
    pub const GYRO: usize = 6;
    pub const ACCEL: usize = 9;
    pub const MAG: usize = 12;
    pub const SENSOR_ID: usize = 15;
    pub const SEQ: usize = 16;
    pub const SEQ_MOD: usize = 17;
    pub const DEVICE_US: usize = 18;
    pub const FLAGS: usize = 19;
    pub const COUNT: usize = 20;
}

/// Parse one `samples.csv` row (without its newline).
pub fn parse_sample_row(line: &str) -> Result<SampleRow, String> {
    // The cells on the stack: no allocation per row (measured against the csv crate with
    // serde in benches/samples_csv.rs).
    let mut c = [""; col::COUNT];
    let mut n = 0;
    for (i, cell) in line.split(',').enumerate() {
        if let Some(slot) = c.get_mut(i) {
            *slot = cell;
        }
        n = i + 1;
    }
    if n != col::COUNT {
        return Err(format!("{n} columns, expected {}", col::COUNT));
    }
    let t_s = cell::<f64>(&c, 0, "t")?.ok_or("empty t")?;
    let seq = match (
        cell::<u32>(&c, col::SEQ, "seq")?,
        cell::<u32>(&c, col::SEQ_MOD, "seq_mod")?,
    ) {
        (Some(value), Some(modulus)) => Some(Seq { value, modulus }),
        _ => None,
    };
    let sample = Sample {
        sensor_id: cell(&c, col::SENSOR_ID, "sensor_id")?.ok_or("empty sensor_id")?,
        seq,
        device_time_us: cell(&c, col::DEVICE_US, "device_us")?,
        quat_wxyz: cells_n::<4>(&c, col::QUAT)?,
        accel_mps2: cells_n::<3>(&c, col::ACCEL)?,
        gyro_radps: cells_n::<3>(&c, col::GYRO)?,
        mag_ut: cells_n::<3>(&c, col::MAG)?,
        flags: SampleFlags(cell(&c, col::FLAGS, "flags")?.unwrap_or(0)),
    };
    Ok(SampleRow {
        t_s,
        sensor: c[1].to_string(),
        sample,
    })
}

/// Rows skipped by [`check_sample_row`]: how many, and the first with its line and reason.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SkippedRows {
    /// Rows skipped.
    pub count: usize,
    /// 1-based line of the first one, and why.
    pub first: Option<(usize, String)>,
}

impl SkippedRows {
    /// Count one skipped row at `line`.
    pub fn note(&mut self, line: usize, why: String) {
        self.count += 1;
        if self.first.is_none() {
            self.first = Some((line, why));
        }
    }
}

/// The one rule for a usable `samples.csv` row, wherever one is read (session reader,
/// `process`, `export`): a finite time, a finite quaternion if there is one, and raw channels
/// that are physically possible ([`crate::fusion::validity::check_raw`]). armcap writes rows
/// with NaN itself (a damaged frame's values, as received); they are skipped and counted, never
/// an error and never fed on.
pub fn check_sample_row(row: &SampleRow) -> Result<(), String> {
    crate::input::check_sample_time(row.t_s)?;
    let s = &row.sample;
    if let Some(q) = s.quat_wxyz
        && !q.iter().all(|x| x.is_finite())
    {
        return Err(format!("quaternion {q:?} is not finite"));
    }
    crate::fusion::validity::check_raw(s.gyro_radps, s.accel_mps2, s.mag_ut)
        .map_err(|e| e.to_string())
}

/// Longest step back in time between consecutive `samples.csv` rows, s: samples of different
/// sensors interleave within the device clock's reordering tolerance; a row further back than
/// this is damaged.
pub const MAX_ROW_STEP_BACK_S: f64 = 1.0;

/// The time part of the one rule for `samples.csv` rows: a row's time may go back from the
/// previous usable row's by at most [`MAX_ROW_STEP_BACK_S`] and forward by at most
/// [`MAX_CHUNK_TIME_STEP_S`] (as `raw.bin`'s chunk times); otherwise the row is damaged (a
/// `t` of `1e12` in the middle of a recording) and is skipped, so one bad time cannot move
/// every later frame off the clock.
#[derive(Clone, Debug, Default)]
pub struct RowTimes {
    prev: Option<f64>,
}

impl RowTimes {
    /// Check the next row's time; a usable one becomes the reference.
    pub fn check(&mut self, t_s: f64) -> Result<(), String> {
        crate::input::check_sample_time(t_s)?;
        if let Some(p) = self.prev {
            if t_s < p - MAX_ROW_STEP_BACK_S || t_s > p + MAX_CHUNK_TIME_STEP_S {
                let show = crate::input::shown;
                return Err(format!(
                    "t {} jumps from {} (a damaged time)",
                    show(t_s),
                    show(p)
                ));
            }
        }
        if t_s.is_finite() {
            self.prev = Some(self.prev.map_or(t_s, |p| p.max(t_s)));
        }
        Ok(())
    }
}
