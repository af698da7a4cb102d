//! Text-line protocols: i2cdevlib readable quaternions (`quat\tw\tx\ty\tz`, optionally
//! `quat1\t…` or `<id>\t…`), plain CSV `id,w,x,y,z` and raw 9-axis CSV
//! `id,gx,gy,gz,ax,ay,az,mx,my,mz` (rad/s, m/s², µT).
//!
//! Owns line splitting (`\n`, `\r\n`, bare `\r`; at most [`MAX_LINE`] bytes), telling data from
//! start-up chatter, and number parsing (`nan`, `inf`, Arduino's `ovf` become non-finite values
//! in a delivered sample, so the health layer counts it invalid). Must not touch I/O or clocks.
//! See `docs/PROTOCOLS.md`.

use super::{Decoder, GarbageRun, LinkStats, Message, Problem, Sample, is_text_byte};

/// Longest accepted line, bytes (without its end).
pub const MAX_LINE: usize = 256;
/// The text of the DMP failure line the stock sketches print.
const DMP_FAILED: &str = "DMP Initialization failed";
/// Calibration progress characters printed without a newline.
const PROGRESS: [char; 3] = ['>', '*', '.'];
/// Values in a quaternion line.
const QUAT_VALUES: usize = 4;
/// Values in a raw 9-axis line.
const RAW_VALUES: usize = 9;
/// Said once, on the first readable `quat` line.
const RESOLUTION_NOTICE: &str = "text quaternions carry 2 decimals (resolution 0.01): \
    expect norm errors up to ~0.02; renormalise before use";

/// What one line body turned out to be.
enum Verdict {
    /// A data line.
    Data(Sample),
    /// Shaped like data, but a field is wrong.
    Bad(String),
    /// Not data (chatter).
    NotData,
}

/// Parse a number as Arduino prints it: decimal, `nan`, `inf`, `ovf` (overflow), any case.
fn number(tok: &str) -> Option<f64> {
    let unsigned = tok.strip_prefix(['+', '-']).unwrap_or(tok);
    if unsigned.starts_with(|c: char| c.is_ascii_digit() || c == '.') {
        return tok.parse().ok();
    }
    let sign = if tok.starts_with('-') { -1.0 } else { 1.0 };
    let is = |word: &str| unsigned.eq_ignore_ascii_case(word);
    if is("nan") {
        Some(f64::NAN)
    } else if is("inf") || is("ovf") || is("infinity") {
        Some(sign * f64::INFINITY)
    } else {
        None
    }
}

/// A sensor id: 1–3 ASCII digits. `Some(Err)` if digits but over 255.
fn sensor_id(tok: &str) -> Option<Result<u8, String>> {
    let digits = !tok.is_empty() && tok.len() <= 3 && tok.bytes().all(|b| b.is_ascii_digit());
    digits.then(|| {
        tok.parse::<u8>()
            .map_err(|_| format!("sensor id {tok} out of range"))
    })
}

/// All of `toks` as numbers, or the first that is not one.
fn numbers(toks: &[&str]) -> Result<Vec<f64>, String> {
    toks.iter()
        .map(|t| number(t).ok_or_else(|| format!("not a number: {t:?}")))
        .collect()
}

fn quat_sample(id: u8, v: &[f64]) -> Sample {
    Sample {
        sensor_id: id,
        quat_wxyz: Some([v[0], v[1], v[2], v[3]]),
        ..Sample::default()
    }
}

fn raw_sample(id: u8, v: &[f64]) -> Sample {
    Sample {
        sensor_id: id,
        gyro_radps: Some([v[0], v[1], v[2]]),
        accel_mps2: Some([v[3], v[4], v[5]]),
        mag_ut: Some([v[6], v[7], v[8]]),
        ..Sample::default()
    }
}

/// `quat` or `quatN` → `Some(Ok(N or None))`; another word → `None`.
fn quat_label(tok: &str) -> Option<Result<Option<u8>, String>> {
    let rest = tok.strip_prefix("quat")?;
    if rest.is_empty() {
        return Some(Ok(None));
    }
    sensor_id(rest).map(|r| r.map(Some))
}

/// Tab-separated forms: `[id\t]quat[N]\tw\tx\ty\tz` and `id\tw\tx\ty\tz`.
fn tab_line(body: &str) -> Verdict {
    if body.contains(',') {
        return Verdict::NotData; // the offsets line: six floats joined by ",\t"
    }
    let toks: Vec<&str> = body
        .split('\t')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .collect();
    let (prefix_id, rest) = match toks
        .split_first()
        .and_then(|(f, r)| Some((sensor_id(f)?, r)))
    {
        Some((Ok(id), r)) if !r.is_empty() => (Some(id), r),
        Some((Err(e), r)) if !r.is_empty() => return Verdict::Bad(e),
        _ => (None, &toks[..]),
    };
    let Some((label, values)) = rest.split_first() else {
        return Verdict::NotData;
    };
    let (id, values) = match quat_label(label) {
        Some(Err(e)) => return Verdict::Bad(e),
        Some(Ok(Some(_))) if prefix_id.is_some() => {
            return Verdict::Bad("two sensor ids on one line".into());
        }
        Some(Ok(suffix)) => (suffix.or(prefix_id).unwrap_or(0), values),
        None if prefix_id.is_some() && number(label).is_some() => (prefix_id.unwrap_or(0), rest),
        None => return Verdict::NotData, // ypr, euler, areal, aworld, a/g:, mag:, words
    };
    match numbers(values) {
        Ok(v) if v.len() == QUAT_VALUES => Verdict::Data(quat_sample(id, &v)),
        Ok(v) => Verdict::Bad(format!("quaternion line with {} values", v.len())),
        Err(e) => Verdict::Bad(e),
    }
}

/// Comma-separated forms: `id,w,x,y,z` and `id,gx,gy,gz,ax,ay,az,mx,my,mz`.
fn csv_line(body: &str) -> Verdict {
    let toks: Vec<&str> = body.split(',').map(str::trim).collect();
    let id = match sensor_id(toks[0]) {
        None => return Verdict::NotData,
        Some(Err(e)) => return Verdict::Bad(e),
        Some(Ok(id)) => id,
    };
    let vals = numbers(&toks[1..]);
    match (toks.len() - 1, vals) {
        (QUAT_VALUES, Ok(v)) => Verdict::Data(quat_sample(id, &v)),
        (RAW_VALUES, Ok(v)) => Verdict::Data(raw_sample(id, &v)),
        (n, Ok(_)) => Verdict::Bad(format!("CSV line with {n} values (want 4 or 9)")),
        (QUAT_VALUES | RAW_VALUES, Err(e)) => Verdict::Bad(e),
        (_, Err(_)) => Verdict::NotData,
    }
}

/// Classify a trimmed line body (progress characters already stripped).
fn data_line(body: &str) -> Verdict {
    if body.contains('\t') {
        tab_line(body)
    } else if body.contains(',') {
        csv_line(body)
    } else {
        Verdict::NotData
    }
}

/// The `N` in `DMP Initialization failed (code N)`.
fn dmp_code(line: &str) -> Option<u8> {
    let after = &line[line.find("code")? + "code".len()..];
    let digits: String = after
        .trim_start()
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    digits.parse().ok()
}

/// True if `b` cannot appear in a text line (control bytes, DEL, non-ASCII).
fn is_binary(b: u8) -> bool {
    !is_text_byte(b)
}

/// Incremental line decoder.
#[derive(Debug, Default)]
pub struct TextDecoder {
    line: Vec<u8>,
    line_len: usize,
    after_cr: bool,
    run: GarbageRun,
    warned_resolution: bool,
    stats: LinkStats,
}

impl TextDecoder {
    /// A decoder with no history.
    pub fn new() -> Self {
        Self::default()
    }

    /// Append line bytes; once over [`MAX_LINE`] only the tail is kept (for salvage).
    fn push_bytes(&mut self, bytes: &[u8]) {
        self.line_len += bytes.len();
        self.line.extend_from_slice(bytes);
        if self.line.len() > 2 * MAX_LINE {
            let cut = self.line.len() - MAX_LINE;
            self.line.drain(..cut);
        }
    }

    fn end_line(&mut self, out: &mut Vec<Message>) {
        let line = std::mem::take(&mut self.line);
        let len = std::mem::take(&mut self.line_len);
        match std::str::from_utf8(&line) {
            Ok(s) if len <= MAX_LINE && is_utf8_text(s) => self.text_line(s, out),
            _ => self.salvage(&line, out),
        }
        self.line = line;
        self.line.clear();
    }

    /// A line with binary bytes (or too long): one framing error, but a data line after the
    /// last binary byte is still delivered (garbage glued onto the start of a line).
    fn salvage(&mut self, line: &[u8], out: &mut Vec<Message>) {
        self.garbage(out);
        let start = line
            .iter()
            .rposition(|&b| is_binary(b))
            .map_or(0, |i| i + 1);
        if start == 0 || line.len() - start > MAX_LINE {
            return;
        }
        let Ok(tail) = std::str::from_utf8(&line[start..]) else {
            return;
        };
        if let Verdict::Data(s) = data_line(tail.trim()) {
            self.data(s, false, out);
        }
    }

    fn garbage(&mut self, out: &mut Vec<Message>) {
        if self.run.hit() {
            self.stats.framing_errors += 1;
            out.push(Message::Problem(Problem::Framing));
        }
    }

    fn data(&mut self, s: Sample, readable: bool, out: &mut Vec<Message>) {
        self.run.close();
        if readable && !std::mem::replace(&mut self.warned_resolution, true) {
            out.push(Message::Notice(RESOLUTION_NOTICE.into()));
        }
        self.stats.frames += 1;
        out.push(Message::Sample(s));
    }

    /// A printable line: data, a malformed data line, the DMP failure, or chatter.
    fn text_line(&mut self, line: &str, out: &mut Vec<Message>) {
        let trimmed = line.trim();
        let body = trimmed.trim_start_matches(PROGRESS);
        let progress = &trimmed[..trimmed.len() - body.len()];
        let body = body.trim();
        if body.contains(DMP_FAILED) {
            out.push(Message::DmpInitFailed {
                code: dmp_code(body),
                text: body.to_owned(),
            });
            return;
        }
        match data_line(body) {
            Verdict::Data(s) => {
                if !progress.is_empty() {
                    out.push(Message::Chatter(progress.to_owned()));
                }
                self.data(s, body.contains("quat"), out);
            }
            Verdict::Bad(why) => {
                self.run.close();
                self.stats.parse_errors += 1;
                out.push(Message::Problem(Problem::Parse(why)));
            }
            Verdict::NotData if !trimmed.is_empty() => {
                out.push(Message::Chatter(trimmed.to_owned()))
            }
            Verdict::NotData => {}
        }
    }
}

/// Valid UTF-8 text whose only control character is tab (e.g. `µT` in a banner).
fn is_utf8_text(s: &str) -> bool {
    s.chars().all(|c| c == '\t' || !c.is_control())
}

impl Decoder for TextDecoder {
    fn feed(&mut self, bytes: &[u8], out: &mut Vec<Message>) {
        self.stats.bytes += bytes.len() as u64;
        let mut rest = bytes;
        while let Some(i) = rest.iter().position(|&b| b == b'\n' || b == b'\r') {
            let eol = rest[i];
            let lf_after_cr = i == 0 && eol == b'\n' && self.after_cr;
            self.push_bytes(&rest[..i]);
            if !lf_after_cr {
                self.end_line(out);
            }
            self.after_cr = eol == b'\r';
            rest = &rest[i + 1..];
        }
        if !rest.is_empty() {
            self.after_cr = false;
            self.push_bytes(rest);
        }
    }

    fn stats(&self) -> LinkStats {
        self.stats
    }

    fn protocol(&self) -> crate::protocol::Protocol {
        crate::protocol::Protocol::Text
    }
}
