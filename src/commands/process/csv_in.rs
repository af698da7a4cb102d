//! Reading `process`'s input: a user's quaternion CSV (through the `csv` crate with serde:
//! quoting, a BOM, CRLF, columns in any order, extra columns ignored) or armcap's own
//! `samples.csv` (its own reader, the session's one row rule), into validated rows.
//!
//! Owns the input format and the one rule for unusable rows (`docs/FORMATS.md`): in armcap's
//! own `samples.csv` an unusable sample is skipped and counted; in any other CSV an unusable or
//! malformed row is an error at its line unless `--skip-invalid`. Must not calibrate or compute
//! anything.

use glam::DQuat;

use super::{ProcessError, SensorAlias};
use crate::kinematics::{BodySegment, MAX_QUAT_NORM_ERROR, quat_from_wxyz, unit_quat_from_wxyz};
use crate::recording::session::{
    RowTimes, SAMPLES_HEADER, SampleRow, SkippedRows, check_sample_row, parse_sample_row,
};

/// Input columns that must be present.
pub const REQUIRED_COLUMNS: [&str; 6] = ["t", "sensor", "qw", "qx", "qy", "qz"];

/// A quaternion shorter than this is "zero" (no orientation); others must pass the one rule,
/// [`crate::kinematics::unit_quat_from_wxyz`].
const MIN_QUAT_NORM: f64 = 1e-6;

/// One row of a user's CSV as serde reads it (by header name; other columns are ignored).
#[derive(Debug, serde::Deserialize)]
struct UserRow {
    t: f64,
    sensor: String,
    qw: f64,
    qx: f64,
    qy: f64,
    qz: f64,
    /// Gyro, rad/s, sensor frame (optional columns; an empty cell is `None`).
    #[serde(default)]
    gx: Option<f64>,
    #[serde(default)]
    gy: Option<f64>,
    #[serde(default)]
    gz: Option<f64>,
    /// Accelerometer, m/s², sensor frame (optional columns).
    #[serde(default)]
    ax: Option<f64>,
    #[serde(default)]
    ay: Option<f64>,
    #[serde(default)]
    az: Option<f64>,
}

/// One validated input sample.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    /// Time, s.
    pub t_s: f64,
    /// The segment its sensor is on, as named (resolved against the body later).
    pub segment: BodySegment,
    /// The quaternion as read, scalar-first (the engine normalises it).
    pub wxyz: [f64; 4],
    /// `gx,gy,gz`, rad/s, sensor frame, when the file has them and the row fills them.
    pub gyro: Option<[f64; 3]>,
    /// `ax,ay,az`, m/s², sensor frame, when the file has them and the row fills them.
    pub accel: Option<[f64; 3]>,
    /// 1-based line in the file.
    pub line: usize,
}

/// Why a row was not taken.
#[derive(Debug, Clone, PartialEq)]
enum RowError {
    /// The row is well-formed but its sample is not usable (NaN, zero or non-unit quaternion).
    Unusable(String),
    /// The row is not a row of this file's format.
    Malformed(String),
}

impl RowError {
    fn reason(self) -> String {
        match self {
            RowError::Unusable(r) | RowError::Malformed(r) => r,
        }
    }
}

/// An input error of `file` at `line`.
pub fn input_error(file: &str, line: Option<usize>, reason: String) -> ProcessError {
    ProcessError::Input {
        file: file.to_owned(),
        line,
        reason,
    }
}

/// Parse and validate every data row of `text` (named `file` in errors) by the one rule for
/// unusable rows; `aliases` name sensors besides the segment names.
pub fn parse_rows(
    text: &str,
    file: &str,
    aliases: &[SensorAlias],
    skip_invalid: bool,
) -> Result<(Vec<Row>, SkippedRows), ProcessError> {
    let first = text
        .lines()
        .map(|l| l.trim_end_matches('\r').trim_start_matches('\u{feff}'))
        .find(|l| !l.trim().is_empty());
    let Some(header) = first else {
        return Err(input_error(file, None, "empty file (no header)".into()));
    };
    let (rows, skipped) = if header == SAMPLES_HEADER {
        parse_own_rows(text, file, aliases, skip_invalid)?
    } else {
        parse_user_rows(text, file, aliases, skip_invalid)?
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

/// A user's CSV, through the `csv` crate.
fn parse_user_rows(
    text: &str,
    file: &str,
    aliases: &[SensorAlias],
    skip_invalid: bool,
) -> Result<(Vec<Row>, SkippedRows), ProcessError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| input_error(file, Some(1), e.to_string()))?
        .clone();
    let header_line = headers.position().map_or(1, |p| p.line() as usize);
    for wanted in REQUIRED_COLUMNS {
        if !headers.iter().any(|h| h == wanted) {
            let reason = format!(
                "missing column '{wanted}' (header must contain {})",
                REQUIRED_COLUMNS.join(",")
            );
            return Err(input_error(file, Some(header_line), reason));
        }
    }
    let mut rows = Vec::with_capacity(text.len() / 40);
    let mut skipped = SkippedRows::default();
    let mut record = csv::StringRecord::new();
    let mut lines = crate::input::LineCounter::new(text.as_bytes());
    loop {
        let at = reader.position().byte();
        match reader.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => return Err(input_error(file, Some(lines.line_at(at)), e.to_string())),
        }
        if record.iter().all(str::is_empty) {
            continue;
        }
        let line = lines.line_at(record.position().map_or(at, csv::Position::byte));
        match user_row(&record, &headers, aliases) {
            Ok(row) => rows.push(Row { line, ..row }),
            Err(e) if skip_invalid => skipped.note(line, e.reason()),
            Err(e) => return Err(input_error(file, Some(line), e.reason())),
        }
    }
    Ok((rows, skipped))
}

/// One record of a user's CSV as a row, or why it is not one.
fn user_row(
    record: &csv::StringRecord,
    headers: &csv::StringRecord,
    aliases: &[SensorAlias],
) -> Result<Row, RowError> {
    if record.len() < headers.len() {
        return Err(RowError::Malformed(format!(
            "expected {} fields, found {}",
            headers.len(),
            record.len()
        )));
    }
    let r: UserRow = record
        .deserialize(Some(headers))
        .map_err(|e| field_error(&e, record, headers))?;
    crate::input::check_sample_time(r.t).map_err(RowError::Malformed)?;
    let segment = segment_of(&r.sensor, aliases).ok_or_else(|| {
        RowError::Malformed(format!(
            "unknown sensor '{}' (expected torso, upper_arm, forearm or a --sensor alias)",
            r.sensor
        ))
    })?;
    let wxyz = [r.qw, r.qx, r.qy, r.qz];
    for (v, name) in wxyz.iter().zip(&REQUIRED_COLUMNS[2..]) {
        if !v.is_finite() {
            return Err(RowError::Unusable(format!("{name} is not finite ('{v}')")));
        }
    }
    let finite3 = |v: [Option<f64>; 3]| match v {
        [Some(x), Some(y), Some(z)] if [x, y, z].iter().all(|c| c.is_finite()) => Some([x, y, z]),
        _ => None,
    };
    let row = rotation_row(r.t, segment, wxyz)?;
    Ok(Row {
        gyro: finite3([r.gx, r.gy, r.gz]),
        accel: finite3([r.ax, r.ay, r.az]),
        ..row
    })
}

/// A serde error of `record` as the operator reads it: which column, and what it held.
fn field_error(
    e: &csv::Error,
    record: &csv::StringRecord,
    headers: &csv::StringRecord,
) -> RowError {
    let field = match e.kind() {
        csv::ErrorKind::Deserialize { err, .. } => err.field(),
        _ => None,
    };
    match field.and_then(|i| usize::try_from(i).ok()) {
        Some(i) => {
            let name = headers.get(i).unwrap_or("?");
            let text = record.get(i).unwrap_or("");
            RowError::Malformed(format!("{name} is not a number ('{text}')"))
        }
        None => RowError::Malformed(e.to_string()),
    }
}

/// The rows of armcap's own `samples.csv`, read as the session reader reads them: a last line
/// without its newline was cut short and is not a row; a row that does not parse is an error
/// (unless `skip_invalid`); a sample that fails [`check_sample_row`], has no usable quaternion,
/// or comes from an unmapped sensor is skipped and counted.
fn parse_own_rows(
    text: &str,
    file: &str,
    aliases: &[SensorAlias],
    skip_invalid: bool,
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
            Err(reason) if skip_invalid => {
                skipped.note(line, reason);
                continue;
            }
            Err(reason) => return Err(input_error(file, Some(line), reason)),
        };
        match times
            .check(parsed.t_s)
            .and_then(|()| own_row(&parsed, aliases))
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
    let finite = |v: Option<[f64; 3]>| v.filter(|g| g.iter().all(|c| c.is_finite()));
    rotation_row(row.t_s, segment, wxyz)
        .map(|r| Row {
            gyro: finite(row.sample.gyro_radps),
            accel: finite(row.sample.accel_mps2),
            ..r
        })
        .map_err(RowError::reason)
}

/// A segment name or an alias.
fn segment_of(name: &str, aliases: &[SensorAlias]) -> Option<BodySegment> {
    name.parse::<BodySegment>()
        .ok()
        .or_else(|| aliases.iter().find(|a| a.name == name).map(|a| a.segment))
}

/// A row of `segment` at `t_s` if `wxyz` is a usable rotation (the one rule,
/// [`crate::kinematics::unit_quat_from_wxyz`]).
fn rotation_row(t_s: f64, segment: BodySegment, wxyz: [f64; 4]) -> Result<Row, RowError> {
    let norm = quat_from_wxyz(wxyz).length();
    if norm < MIN_QUAT_NORM {
        return Err(RowError::Unusable(
            "zero quaternion (no orientation)".into(),
        ));
    }
    let _q: DQuat = unit_quat_from_wxyz(wxyz).ok_or_else(|| {
        RowError::Unusable(format!(
            "quaternion norm {norm:.4} is not a rotation (| ‖q‖ − 1 | > {MAX_QUAT_NORM_ERROR})"
        ))
    })?;
    Ok(Row {
        t_s,
        segment,
        wxyz,
        gyro: None,
        accel: None,
        line: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(text: &str, skip: bool) -> Result<(Vec<Row>, SkippedRows), String> {
        parse_rows(text, "in.csv", &[], skip).map_err(|e| e.to_string())
    }

    #[test]
    fn columns_in_any_order_quoted_with_crlf_and_a_bom() {
        let text = "\u{feff}qz,\"qy\",qx,qw,sensor,t,extra\r\n0,0,0,1,torso,0.5,x\r\n\
                    0,0,0,1,\"upper_arm\",0.5,y\r\n";
        let (r, skipped) = rows(text, false).expect("rows");
        assert_eq!(r.len(), 2);
        assert_eq!(skipped.count, 0);
        assert_eq!(
            (r[1].segment.to_string(), r[1].line),
            ("upper_arm".to_string(), 3)
        );
        assert_eq!(r[0].wxyz, [1.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn gyro_and_accelerometer_columns_are_read_when_filled() {
        let text = "t,sensor,qw,qx,qy,qz,gx,gy,gz,ax,ay,az\n\
                    0,torso,1,0,0,0,0.1,0.2,0.3,0,0,9.8\n\
                    0.01,torso,1,0,0,0,,,,,,\n";
        let (r, _) = rows(text, false).expect("rows");
        assert_eq!(r[0].gyro, Some([0.1, 0.2, 0.3]));
        assert_eq!(r[0].accel, Some([0.0, 0.0, 9.8]));
        assert_eq!((r[1].gyro, r[1].accel), (None, None));
    }

    #[test]
    fn every_bad_row_is_named_at_its_line_or_skipped_and_counted() {
        let good = "0,torso,1,0,0,0\n";
        for (bad, why) in [
            ("0.01,elbow,1,0,0,0", "unknown sensor 'elbow'"),
            ("0.01,torso,1,NaN,0,0", "qx is not finite"),
            ("0.01,torso,0,0,0,0", "zero quaternion"),
            ("0.01,torso,2,0,0,0", "is not a rotation"),
            ("abc,torso,1,0,0,0", "t is not a number ('abc')"),
            ("0.01,torso,1,0,x,0", "qy is not a number ('x')"),
            ("0.01,torso,1", "expected 6 fields, found 3"),
            ("1e300,torso,1,0,0,0", "t = 1e300 s is beyond"),
        ] {
            let text = format!("t,sensor,qw,qx,qy,qz\n{good}{bad}\n{good}");
            let err = rows(&text, false).expect_err(bad);
            assert!(
                err.starts_with("in.csv:3: ") && err.contains(why),
                "{bad}: {err}"
            );
            let (r, skipped) = rows(&text, true).expect("skipping");
            assert_eq!((r.len(), skipped.count), (2, 1), "{bad}");
        }
        let err = rows("t,sensor,qw,qx,q_z\n", false).expect_err("header");
        assert!(err.contains("in.csv:1: missing column 'qy'"), "{err}");
        assert!(rows("", false).expect_err("empty").contains("empty file"));
    }
}
