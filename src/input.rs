//! Rules every reader of outside input (a user's CSV, a damaged session, a flag) applies the
//! same way: how far from zero a sample time can be, and how a number is shown in a message —
//! a value such input carries (`1e300`, `-4e-320`) is shown in exponent form, never as hundreds
//! of digits.
//!
//! Owns those two rules, and how a line of a user's CSV is named ([`LineCounter`]). Must not
//! know the formats or where the numbers come from.

/// Largest |t| of a sample, s (about 116 days, as `--duration` and `POSE@T`): times are seconds
/// on the session clock, so anything beyond is a damaged value (`1e300`) or a different clock
/// (Unix time), never a sample to run.
pub const MAX_SAMPLE_TIME_S: f64 = 1.0e7;

/// Why `t_s` cannot be a sample time, if it cannot.
pub fn check_sample_time(t_s: f64) -> Result<(), String> {
    if !t_s.is_finite() {
        return Err(format!("t is not finite ({})", shown(t_s)));
    }
    if t_s.abs() > MAX_SAMPLE_TIME_S {
        return Err(format!(
            "t = {} s is beyond ±{} s (a damaged time, or not seconds on the session clock: \
             subtract the first row's time from Unix times)",
            shown(t_s),
            shown(MAX_SAMPLE_TIME_S)
        ));
    }
    Ok(())
}

/// Largest magnitude shown in plain decimal form.
const PLAIN_MAX: f64 = 1.0e6;
/// Smallest non-zero magnitude shown in plain decimal form.
const PLAIN_MIN: f64 = 1.0e-3;

/// `x` for a message: plain (`0.25`, `-12.5`) in a readable range, else `{:e}` (`1e300`).
pub fn shown(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (PLAIN_MIN..PLAIN_MAX).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// 1-based line numbers of a CSV record's byte offset (`csv::Position::byte`), counted as the
/// reader moves on: every reader of a user's CSV names lines with it. (The `csv` crate's own
/// line numbers are short after CRLF line endings, and its byte offset of a record may point
/// into the line endings before it.)
pub struct LineCounter<'a> {
    bytes: &'a [u8],
    /// Offset counted up to (exclusive), and the newlines before it.
    done: usize,
    newlines: usize,
}

impl<'a> LineCounter<'a> {
    /// Lines of `bytes`, from the start.
    pub fn new(bytes: &'a [u8]) -> Self {
        LineCounter {
            bytes,
            done: 0,
            newlines: 0,
        }
    }

    /// The line of the record starting at byte `at` (offsets never decrease): the line of the
    /// first byte from `at` on that is not a line ending.
    pub fn line_at(&mut self, at: u64) -> usize {
        let mut first = usize::try_from(at).map_or(self.bytes.len(), |a| a.min(self.bytes.len()));
        while matches!(self.bytes.get(first), Some(b'\r' | b'\n')) {
            first += 1;
        }
        if first > self.done {
            self.newlines += self.bytes[self.done..first]
                .iter()
                .filter(|b| **b == b'\n')
                .count();
            self.done = first;
        }
        self.newlines + 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_lines_are_counted_the_same_after_lf_and_crlf() {
        for text in ["a,b\nx,y\n\nz,w\n", "a,b\r\nx,y\r\n\r\nz,w\r\n"] {
            let mut r = csv::Reader::from_reader(text.as_bytes());
            let mut lines = LineCounter::new(text.as_bytes());
            let got: Vec<usize> = r
                .records()
                .map(|rec| lines.line_at(rec.expect("record").position().expect("pos").byte()))
                .collect();
            assert_eq!(got, [2, 4], "{text:?}");
        }
    }

    #[test]
    fn a_sample_time_is_finite_and_within_the_bound() {
        for ok in [0.0, -5.0, 1234.5, MAX_SAMPLE_TIME_S, -MAX_SAMPLE_TIME_S] {
            assert!(check_sample_time(ok).is_ok(), "{ok}");
        }
        for bad in [1e300, -1e300, 1.7e9, f64::NAN, f64::NEG_INFINITY] {
            let why = check_sample_time(bad).expect_err("refused");
            assert!(why.len() < 160 && !why.contains("000000"), "{why}");
        }
    }

    #[test]
    fn absurd_values_are_short_and_ordinary_ones_plain() {
        assert_eq!(shown(1e300), "1e300");
        assert_eq!(shown(-1e300), "-1e300");
        assert_eq!(shown(2.5e-7), "2.5e-7");
        assert_eq!(shown(0.25), "0.25");
        assert_eq!(shown(-12.5), "-12.5");
        assert_eq!(shown(0.0), "0");
        assert_eq!(shown(f64::NAN), "NaN");
        assert_eq!(shown(f64::INFINITY), "inf");
        assert_eq!(shown(999_999.0), "999999");
        assert_eq!(shown(1e6), "1e6");
        for x in [1e300, -1e300, f64::MAX, f64::MIN_POSITIVE, 5e-324] {
            assert!(shown(x).len() <= 24, "{x:e} → {}", shown(x));
        }
    }
}
