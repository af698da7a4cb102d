//! Validating parsers for every numeric command-line value, and the checked conversion from
//! seconds to a [`Duration`].
//!
//! Owns the documented range of each numeric flag: a value outside it (including `nan`, `inf`,
//! `1e20`, `0` where zero means nothing) is refused by clap before anything runs, with a message
//! that names the range. Must not know what the commands do with the values.

use std::time::Duration;

/// Longest `--duration`, s (about 116 days): far beyond any session, small enough that every
/// deadline computed from it is representable.
pub const MAX_DURATION_S: f64 = 1.0e7;
/// Slowest replay `--speed` factor (the TUI's `-` key stops here too).
pub const MIN_SPEED: f64 = 0.125;
/// Fastest replay `--speed` factor (the TUI's `+` key stops here too).
pub const MAX_SPEED: f64 = 64.0;
/// Lowest sample or frame rate a flag accepts, Hz (one frame every 10 s).
pub const MIN_RATE_HZ: f64 = crate::engine::sampler::MIN_RATE_HZ;
/// Highest sample or frame rate a flag accepts, Hz: the MPU6050 gyroscope's fastest output.
pub const MAX_RATE_HZ: f64 = crate::engine::sampler::MAX_RATE_HZ;
/// Highest `simulate --rate`, Hz (the same bound as `simulator.rate_hz` in the config).
pub const MAX_SIM_RATE_HZ: f64 = 2000.0;
/// Largest `--stillness-deg`, degrees: beyond it any motion counts as still.
pub const MAX_STILLNESS_DEG: f64 = 30.0;
/// Longest segment length a flag accepts, m (the same bound as `body.segments_m`).
pub const MAX_SEGMENT_M: f64 = 2.0;
/// Longest calibration time `POSE@T`, s: the same bound as `--duration`.
pub const MAX_POSE_TIME_S: f64 = MAX_DURATION_S;
/// Shortest `--height`, m.
pub const MIN_HEIGHT_M: f64 = 0.5;
/// Tallest `--height`, m.
pub const MAX_HEIGHT_M: f64 = 2.5;

/// Parse a finite number within `lo..=hi` (with `lo` excluded when `open_lo`); the message
/// names the range and the unit.
fn ranged(s: &str, lo: f64, open_lo: bool, hi: f64, unit: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    let above = if open_lo { v > lo } else { v >= lo };
    if v.is_finite() && above && v <= hi {
        return Ok(v);
    }
    let lo_bracket = if open_lo { "(" } else { "[" };
    Err(format!("`{s}` is outside {lo_bracket}{lo}, {hi}] {unit}"))
}

/// `--duration`: seconds in [0, [`MAX_DURATION_S`]].
pub fn duration_s(s: &str) -> Result<f64, String> {
    ranged(s, 0.0, false, MAX_DURATION_S, "s")
}

/// `--speed`: a factor in [[`MIN_SPEED`], [`MAX_SPEED`]].
pub fn speed(s: &str) -> Result<f64, String> {
    ranged(s, MIN_SPEED, false, MAX_SPEED, "× real time")
}

/// A sample or frame rate (`export --rate`, `fuse --rate`): Hz in [[`MIN_RATE_HZ`],
/// [`MAX_RATE_HZ`]].
pub fn rate_hz(s: &str) -> Result<f64, String> {
    ranged(s, MIN_RATE_HZ, false, MAX_RATE_HZ, "Hz")
}

/// `simulate --rate`: Hz in [1, [`MAX_SIM_RATE_HZ`]].
pub fn sim_rate_hz(s: &str) -> Result<f64, String> {
    ranged(s, 1.0, false, MAX_SIM_RATE_HZ, "Hz")
}

/// `--stillness-deg`: degrees in (0, [`MAX_STILLNESS_DEG`]].
pub fn stillness_deg(s: &str) -> Result<f64, String> {
    ranged(s, 0.0, true, MAX_STILLNESS_DEG, "°")
}

/// One segment length: metres in (0, [`MAX_SEGMENT_M`]).
pub fn segment_m(s: &str) -> Result<f64, String> {
    let v = ranged(s, 0.0, true, MAX_SEGMENT_M, "m")?;
    if v < MAX_SEGMENT_M {
        Ok(v)
    } else {
        Err(format!("`{s}` is outside (0, {MAX_SEGMENT_M}) m"))
    }
}

/// `--height`: body height in metres, [`MIN_HEIGHT_M`]..=[`MAX_HEIGHT_M`].
pub fn height_m(s: &str) -> Result<f64, String> {
    ranged(s, MIN_HEIGHT_M, false, MAX_HEIGHT_M, "m")
}

/// `--segments L1,L2,L3,L4` of the live commands and `process`: four comma-separated
/// lengths in metres, any of them left empty to keep its value from elsewhere (`,,0.31,`).
pub fn segment_overrides(s: &str) -> Result<[Option<f64>; 4], String> {
    let fields: Vec<Option<f64>> = s
        .split(',')
        .map(|f| (!f.trim().is_empty()).then(|| segment_m(f)).transpose())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("`{s}`: {e}"))?;
    let fields = <[Option<f64>; 4]>::try_from(fields).map_err(|v| {
        format!(
            "`{s}`: expected four lengths L1,L2,L3,L4 in metres (got {})",
            v.len()
        )
    })?;
    if fields.iter().all(Option::is_none) {
        return Err(format!("`{s}`: no length given"));
    }
    Ok(fields)
}

/// The `T` of `POSE@T`: seconds from the start in [0, [`MAX_POSE_TIME_S`]].
pub fn pose_time_s(s: &str) -> Result<f64, String> {
    ranged(s, 0.0, false, MAX_POSE_TIME_S, "s")
}

/// A probability in [0, 1] (`simulate --loss`, `--duplicate`, `--reorder`).
pub fn probability(s: &str) -> Result<f64, String> {
    ranged(s, 0.0, false, 1.0, "(a probability)")
}

/// Longest `simulate --jitter-ms`, ms.
pub const MAX_JITTER_MS: f64 = 1000.0;

/// `simulate --jitter-ms`: milliseconds in [0, [`MAX_JITTER_MS`]].
pub fn jitter_ms(s: &str) -> Result<f64, String> {
    ranged(s, 0.0, false, MAX_JITTER_MS, "ms")
}

/// Largest clock skew `simulate --skew-ppm` takes, ppm (crystals are within ±50).
pub const MAX_SKEW_PPM: f64 = 1000.0;

/// Clock skews, ppm, one per board (one value for clap, not a list of values).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Skews(pub Vec<f64>);

/// `simulate --skew-ppm A,B,…`: one skew per board, each in [−[`MAX_SKEW_PPM`],
/// [`MAX_SKEW_PPM`]] ppm.
pub fn skews_ppm(s: &str) -> Result<Skews, String> {
    s.split(',')
        .map(|v| {
            ranged(v, -MAX_SKEW_PPM, false, MAX_SKEW_PPM, "ppm").map_err(|e| format!("`{s}`: {e}"))
        })
        .collect::<Result<Vec<f64>, String>>()
        .map(Skews)
}

/// `simulate --reboot BOARD@T`: a board index and a time in seconds.
pub fn reboot_at(s: &str) -> Result<(usize, f64), String> {
    let (b, t) = s
        .split_once('@')
        .ok_or_else(|| format!("`{s}`: expected BOARD@SECONDS, e.g. 1@20"))?;
    let board = b
        .trim()
        .parse::<usize>()
        .map_err(|_| format!("`{s}`: `{b}` is not a board index (0, 1, …)"))?;
    Ok((board, duration_s(t).map_err(|e| format!("`{s}`: {e}"))?))
}

/// `secs` as a [`Duration`], or `None` if it is negative, NaN or too large to represent (where
/// [`Duration::from_secs_f64`] would panic).
pub fn checked_duration(secs: f64) -> Option<Duration> {
    Duration::try_from_secs_f64(secs).ok()
}

/// `secs` as a [`Duration`] clamped to `0..=max` (NaN and negative → zero, +∞ → `max`): for
/// waits computed from recorded or derived times.
pub fn clamped_duration(secs: f64, max: Duration) -> Duration {
    if secs.is_nan() || secs <= 0.0 {
        return Duration::ZERO;
    }
    checked_duration(secs).map_or(max, |d| d.min(max))
}

/// `start + secs`, for a deadline: never panics (a time past what `Instant` holds is taken as
/// [`MAX_DURATION_S`] from `start`, which every caller's range check already implies).
pub fn deadline(start: std::time::Instant, secs: f64) -> std::time::Instant {
    let max = Duration::from_secs(MAX_DURATION_S as u64);
    let d = clamped_duration(secs, max);
    start
        .checked_add(d)
        .or_else(|| start.checked_add(max))
        .unwrap_or(start)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parser_refuses_non_finite_and_out_of_range_values() {
        type P = fn(&str) -> Result<f64, String>;
        let parsers: [(&str, P); 8] = [
            ("duration", duration_s),
            ("speed", speed),
            ("rate", rate_hz),
            ("sim rate", sim_rate_hz),
            ("stillness", stillness_deg),
            ("segment", segment_m),
            ("pose time", pose_time_s),
            ("height", height_m),
        ];
        for (name, p) in parsers {
            for bad in ["nan", "NaN", "inf", "-inf", "1e20", "1e309", "-1", "x", ""] {
                let e = p(bad).expect_err(name);
                assert!(e.contains(bad), "{name} {bad}: {e}");
            }
        }
        assert_eq!(duration_s("0"), Ok(0.0));
        assert_eq!(duration_s("2.5"), Ok(2.5));
        assert!(speed("0").is_err() && speed("64").is_ok() && speed("65").is_err());
        assert!(rate_hz("0").is_err() && rate_hz("1e9").is_err() && rate_hz("100").is_ok());
        assert!(stillness_deg("0").is_err() && stillness_deg("2").is_ok());
        assert!(segment_m("2").is_err() && segment_m("0.3").is_ok());
        assert!(height_m("0.4").is_err() && height_m("1.75").is_ok() && height_m("2.6").is_err());
    }

    #[test]
    fn segment_overrides_keep_what_is_left_empty() {
        assert_eq!(
            segment_overrides("0.2,0.18,0.3,0.25"),
            Ok([Some(0.2), Some(0.18), Some(0.3), Some(0.25)])
        );
        assert_eq!(
            segment_overrides(",,0.31,"),
            Ok([None, None, Some(0.31), None])
        );
        for bad in ["0.2,0.18,0.3", ",,,", "0.2,0.18,nan,0.2", "1,2,3,4,5", ""] {
            assert!(segment_overrides(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn conversions_never_panic() {
        let max = Duration::from_millis(50);
        for s in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1.0, 0.0] {
            assert!(clamped_duration(s, max) <= max);
        }
        assert_eq!(clamped_duration(f64::INFINITY, max), max);
        assert_eq!(clamped_duration(0.01, max), Duration::from_millis(10));
        assert_eq!(checked_duration(1e20), None);
        assert_eq!(checked_duration(f64::NAN), None);
        assert_eq!(checked_duration(1.5), Some(Duration::from_millis(1500)));
    }
}
