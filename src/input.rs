//! Rules every reader of outside input (a user's CSV, a damaged session, a flag) applies the
//! same way: how far from zero a sample time can be, and how a number is shown in a message —
//! a value such input carries (`1e300`, `-4e-320`) is shown in exponent form, never as hundreds
//! of digits.
//!
//! Owns those two rules. Must not know the formats or where the numbers come from.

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

#[cfg(test)]
mod tests {
    use super::*;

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
