//! Reading raw IMU sample CSVs (`[sensor,]t,gx,gy,gz,ax,ay,az[,mx,my,mz]`, optionally gzipped) and
//! quaternion CSVs (`t,qw,qx,qy,qz`).
//!
//! Owns parsing (through the `csv` crate with serde) and its errors; knows nothing about
//! filtering. Reading files is the caller's job: these functions take any `BufRead`.

use std::io::BufRead;

/// Errors while reading sample files.
///
/// Every variant that carries a cause prints it in its own message and returns no `source()`,
/// so a chain printer shows it once.
#[derive(Debug, thiserror::Error)]
pub enum SampleError {
    /// The underlying reader failed.
    #[error("read error: {0}")]
    Io(std::io::Error),
    /// The header is not one of the accepted layouts.
    #[error("line 1: unexpected header {found:?} (expected {expected:?})")]
    Header {
        /// What was found.
        found: String,
        /// What was expected.
        expected: &'static str,
    },
    /// A data row could not be parsed.
    #[error("line {line}: {reason}")]
    Row {
        /// 1-based line number in the file.
        line: usize,
        /// What was wrong.
        reason: String,
    },
}

/// Not `#[from]`: the message already includes the cause, and `#[from]` would also return it
/// as `source()`, which chain printers (anyhow's `{:#}`) print a second time.
impl From<std::io::Error> for SampleError {
    fn from(e: std::io::Error) -> Self {
        SampleError::Io(e)
    }
}

/// One raw IMU sample.
#[derive(Debug, Clone, PartialEq)]
pub struct RawSample {
    /// Sensor id, when the file has a leading `sensor` column.
    pub sensor: Option<String>,
    /// Time, s.
    pub t_s: f64,
    /// Angular rate, rad/s.
    pub gyro_radps: [f64; 3],
    /// Specific force, m/s².
    pub accel_mps2: [f64; 3],
    /// Magnetic field, µT; `None` when the row has no magnetometer sample.
    pub mag_ut: Option<[f64; 3]>,
}

/// Raw samples read from a file, plus how many bad rows were skipped.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RawSamples {
    /// Whether the file had a leading `sensor` column.
    pub has_sensor: bool,
    /// Whether the file has magnetometer columns.
    pub has_mag_columns: bool,
    /// The samples, in file order.
    pub samples: Vec<RawSample>,
    /// The 1-based file line of each sample.
    pub lines: Vec<usize>,
    /// Bad rows skipped (only with `skip_bad`).
    pub skipped: usize,
    /// The first skipped row's line and why.
    pub first_skipped: Option<(usize, String)>,
}

/// The raw header without the optional sensor column.
pub const RAW_HEADER: &str = "t,gx,gy,gz,ax,ay,az,mx,my,mz";
/// The raw header of a 6-axis file (no magnetometer), without the optional sensor column.
pub const RAW_HEADER_6D: &str = "t,gx,gy,gz,ax,ay,az";

/// Whether a header (spaces and a BOM removed) is a raw one: (sensor column, mag columns).
fn raw_layout(header: &str) -> Option<(bool, bool)> {
    let (has_sensor, rest) = match header.strip_prefix("sensor,") {
        Some(rest) => (true, rest),
        None => (false, header),
    };
    match rest {
        RAW_HEADER => Some((has_sensor, true)),
        RAW_HEADER_6D => Some((has_sensor, false)),
        _ => None,
    }
}

/// One raw row as serde reads it by header name.
#[derive(Debug, serde::Deserialize)]
struct RawRow {
    #[serde(default)]
    sensor: Option<String>,
    t: f64,
    gx: f64,
    gy: f64,
    gz: f64,
    ax: f64,
    ay: f64,
    az: f64,
    #[serde(default)]
    mx: Option<f64>,
    #[serde(default)]
    my: Option<f64>,
    #[serde(default)]
    mz: Option<f64>,
}

/// A reader of a user's CSV: the `csv` crate (quoting, CRLF, a BOM), fields trimmed, rows of
/// any length (the caller checks the count against the header).
fn csv_reader(text: &str) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes())
}

/// Read a raw sample CSV (`[sensor,]t,gx,gy,gz,ax,ay,az[,mx,my,mz]`, through the `csv` crate);
/// with `skip_bad`, unparsable rows are counted instead of failing.
pub fn read_raw<R: BufRead>(mut reader: R, skip_bad: bool) -> Result<RawSamples, SampleError> {
    let mut text = String::new();
    reader.read_to_string(&mut text)?;
    let mut csv = csv_reader(&text);
    let headers = csv
        .headers()
        .map_err(|e| SampleError::Row {
            line: 1,
            reason: e.to_string(),
        })?
        .clone();
    let header: Vec<&str> = headers.iter().collect();
    let header = header
        .join(",")
        .trim_start_matches('\u{feff}')
        .replace(' ', "");
    let Some((has_sensor, has_mag_columns)) = raw_layout(&header) else {
        return Err(SampleError::Header {
            found: header,
            expected: RAW_HEADER,
        });
    };
    let mut out = RawSamples {
        has_sensor,
        has_mag_columns,
        ..RawSamples::default()
    };
    let mut lines = crate::input::LineCounter::new(text.as_bytes());
    let mut record = csv::StringRecord::new();
    loop {
        let at = csv.position().byte();
        let more = csv.read_record(&mut record).map_err(|e| SampleError::Row {
            line: lines.line_at(at),
            reason: e.to_string(),
        })?;
        if !more {
            break;
        }
        if record.iter().all(str::is_empty) {
            continue;
        }
        let line = lines.line_at(record.position().map_or(at, csv::Position::byte));
        match raw_row(&record, &headers, has_sensor) {
            Ok(s) => {
                out.samples.push(s);
                out.lines.push(line);
            }
            Err(reason) if skip_bad => {
                out.skipped += 1;
                out.first_skipped.get_or_insert((line, reason));
            }
            Err(reason) => return Err(SampleError::Row { line, reason }),
        }
    }
    Ok(out)
}

/// One record as a sample. Only `t` is checked here ([`crate::input::check_sample_time`]); a
/// non-finite or impossible channel value is refused as a sample by
/// [`super::validity::check_raw`] (skipped and counted by the caller), the same rule as
/// everywhere else.
fn raw_row(
    record: &csv::StringRecord,
    headers: &csv::StringRecord,
    has_sensor: bool,
) -> Result<RawSample, String> {
    let numeric = headers.len() - usize::from(has_sensor);
    let found = record.len().saturating_sub(usize::from(has_sensor));
    if record.len() != headers.len() {
        return Err(format!("expected {numeric} numeric columns, found {found}"));
    }
    let r: RawRow = record.deserialize(Some(headers)).map_err(|e| {
        let field = match e.kind() {
            csv::ErrorKind::Deserialize { err, .. } => err.field(),
            _ => None,
        };
        match field.and_then(|i| usize::try_from(i).ok()) {
            Some(i) => format!(
                "{}: not a number: {:?}",
                headers.get(i).unwrap_or("?"),
                record.get(i).unwrap_or("")
            ),
            None => e.to_string(),
        }
    })?;
    crate::input::check_sample_time(r.t)?;
    let mag_ut = match (r.mx, r.my, r.mz) {
        (Some(x), Some(y), Some(z)) => Some([x, y, z]),
        (None, None, None) => None,
        _ => return Err("mx,my,mz: give all three or leave all three empty".into()),
    };
    Ok(RawSample {
        sensor: r.sensor.filter(|_| has_sensor),
        t_s: r.t,
        gyro_radps: [r.gx, r.gy, r.gz],
        accel_mps2: [r.ax, r.ay, r.az],
        mag_ut,
    })
}

/// One row of a quaternion CSV.
#[derive(Debug, serde::Deserialize)]
struct QuatRow {
    t: f64,
    qw: f64,
    qx: f64,
    qy: f64,
    qz: f64,
}

/// Read a `t,qw,qx,qy,qz` CSV (through the `csv` crate); `NaN` cells are kept (missing
/// reference data).
pub fn read_quats<R: BufRead>(mut reader: R) -> Result<Vec<(f64, [f64; 4])>, SampleError> {
    const HEADER: &str = "t,qw,qx,qy,qz";
    let mut text = String::new();
    reader.read_to_string(&mut text)?;
    let mut csv = csv_reader(&text);
    let headers = csv
        .headers()
        .map_err(|e| SampleError::Row {
            line: 1,
            reason: e.to_string(),
        })?
        .clone();
    let found: Vec<&str> = headers.iter().collect();
    if found.join(",").trim_start_matches('\u{feff}') != HEADER {
        return Err(SampleError::Header {
            found: found.join(","),
            expected: HEADER,
        });
    }
    let mut lines = crate::input::LineCounter::new(text.as_bytes());
    let mut out = Vec::new();
    for record in csv.records() {
        let bad = |line: usize, what: String| SampleError::Row {
            line,
            reason: format!("bad quaternion row: {what}"),
        };
        let record = record.map_err(|e| bad(0, e.to_string()))?;
        if record.iter().all(str::is_empty) {
            continue;
        }
        let line = lines.line_at(record.position().map_or(0, csv::Position::byte));
        if record.len() != headers.len() {
            return Err(bad(line, format!("{} fields", record.len())));
        }
        let r: QuatRow = record
            .deserialize(Some(&headers))
            .map_err(|e| bad(line, e.to_string()))?;
        out.push((r.t, [r.qw, r.qx, r.qy, r.qz]));
    }
    Ok(out)
}

/// Open a file for reading, transparently gunzipping `*.gz`.
pub fn open_maybe_gz(path: &std::path::Path) -> std::io::Result<Box<dyn BufRead>> {
    let file = std::fs::File::open(path)?;
    let is_gz = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gz"));
    Ok(if is_gz {
        Box::new(std::io::BufReader::new(flate2::read::MultiGzDecoder::new(
            file,
        )))
    } else {
        Box::new(std::io::BufReader::new(file))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_rows_with_and_without_mag() {
        let text = "t,gx,gy,gz,ax,ay,az,mx,my,mz\n0,0,0,0,0,0,9.8,1,2,3\n0.01,0,0,0,0,0,9.8,,,\n";
        let r = read_raw(text.as_bytes(), false).expect("parses");
        assert_eq!(r.samples.len(), 2);
        assert_eq!(r.samples[0].mag_ut, Some([1.0, 2.0, 3.0]));
        assert_eq!(r.samples[1].mag_ut, None);
    }

    #[test]
    fn a_six_axis_file_needs_no_magnetometer_columns() {
        let text = "sensor,t,gx,gy,gz,ax,ay,az\na,0,0,0,0,0,0,9.8\na,0.01,0,0,0,0,0,9.8\n";
        let r = read_raw(text.as_bytes(), false).expect("parses");
        assert_eq!((r.has_sensor, r.has_mag_columns), (true, false));
        assert_eq!(r.samples.len(), 2);
        assert_eq!(r.lines, [2, 3]);
        assert!(r.samples.iter().all(|s| s.mag_ut.is_none()));
        let err = read_raw(
            "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8,1,2,3\n".as_bytes(),
            false,
        )
        .expect_err("ten columns under a six-axis header");
        assert!(err.to_string().contains("expected 7"), "{err}");
    }

    #[test]
    fn bad_row_names_its_line_or_is_skipped() {
        let text =
            "sensor,t,gx,gy,gz,ax,ay,az,mx,my,mz\na,0,0,0,0,0,0,9.8,,,\na,x,0,0,0,0,0,9.8,,,\n";
        let err = read_raw(text.as_bytes(), false).expect_err("fails");
        assert!(err.to_string().starts_with("line 3:"), "{err}");
        let r = read_raw(text.as_bytes(), true).expect("skips");
        assert_eq!((r.samples.len(), r.skipped, r.has_sensor), (1, 1, true));
    }
}
