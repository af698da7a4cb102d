//! Reading raw IMU sample CSVs (`[sensor,]t,gx,gy,gz,ax,ay,az[,mx,my,mz]`, optionally gzipped) and
//! quaternion CSVs (`t,qw,qx,qy,qz`).
//!
//! Owns parsing and its errors; knows nothing about filtering. Reading files is the caller's job:
//! these functions take any `BufRead`.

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

/// Read a raw sample CSV (`[sensor,]t,gx,gy,gz,ax,ay,az[,mx,my,mz]`); with `skip_bad`,
/// unparsable rows are counted instead of failing.
pub fn read_raw<R: BufRead>(reader: R, skip_bad: bool) -> Result<RawSamples, SampleError> {
    let mut lines = reader.lines();
    let header = lines.next().transpose()?.unwrap_or_default();
    let header = header
        .trim()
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
    for (i, line) in lines.enumerate() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        match parse_raw_row(&line, has_sensor, has_mag_columns) {
            Ok(s) => {
                out.samples.push(s);
                out.lines.push(i + 2);
            }
            Err(reason) if skip_bad => {
                out.skipped += 1;
                out.first_skipped.get_or_insert((i + 2, reason));
            }
            Err(reason) => {
                return Err(SampleError::Row {
                    line: i + 2,
                    reason,
                });
            }
        }
    }
    Ok(out)
}

/// A number; only `t` is checked here ([`crate::input::check_sample_time`]). A non-finite or impossible channel value parses, and
/// is then refused as a sample by [`super::validity::check_raw`] (skipped and counted by the
/// caller), the same rule as everywhere else.
fn parse_field(cell: &str, name: &str) -> Result<f64, String> {
    let v: f64 = cell
        .trim()
        .parse()
        .map_err(|_| format!("{name}: not a number: {cell:?}"))?;
    if name == "t" {
        crate::input::check_sample_time(v)?;
    }
    Ok(v)
}

fn parse_raw_row(line: &str, has_sensor: bool, has_mag: bool) -> Result<RawSample, String> {
    let mut cells: Vec<&str> = line.trim_end_matches('\r').split(',').collect();
    let sensor = if has_sensor && !cells.is_empty() {
        Some(cells.remove(0).trim().to_owned())
    } else {
        None
    };
    let want = if has_mag { 10 } else { 7 };
    if cells.len() != want {
        return Err(format!(
            "expected {want} numeric columns, found {}",
            cells.len()
        ));
    }
    let names = ["t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz"];
    let mut v = [0.0; 7];
    for (k, slot) in v.iter_mut().enumerate() {
        *slot = parse_field(cells[k], names[k])?;
    }
    let mag_cells = cells.get(7..10).unwrap_or_default();
    let mag_ut = if mag_cells.iter().all(|c| c.trim().is_empty()) {
        None
    } else {
        let mut m = [0.0; 3];
        for (k, slot) in m.iter_mut().enumerate() {
            *slot = parse_field(mag_cells[k], names[7 + k])?;
        }
        Some(m)
    };
    Ok(RawSample {
        sensor,
        t_s: v[0],
        gyro_radps: [v[1], v[2], v[3]],
        accel_mps2: [v[4], v[5], v[6]],
        mag_ut,
    })
}

/// Read a `t,qw,qx,qy,qz` CSV; `NaN` cells are kept (missing reference data).
pub fn read_quats<R: BufRead>(reader: R) -> Result<Vec<(f64, [f64; 4])>, SampleError> {
    let mut lines = reader.lines();
    let header = lines.next().transpose()?.unwrap_or_default();
    if header.trim() != "t,qw,qx,qy,qz" {
        return Err(SampleError::Header {
            found: header,
            expected: "t,qw,qx,qy,qz",
        });
    }
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        let v: Result<Vec<f64>, _> = line.split(',').map(|c| c.trim().parse::<f64>()).collect();
        match v {
            Ok(v) if v.len() == 5 => out.push((v[0], [v[1], v[2], v[3], v[4]])),
            _ => {
                return Err(SampleError::Row {
                    line: i + 2,
                    reason: format!("bad quaternion row {line:?}"),
                });
            }
        }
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
