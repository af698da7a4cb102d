//! What command-line flags put over a configuration: one struct and one function for every
//! command, live or offline (`monitor`, `record`, `export`, `process` of a session or a CSV),
//! so the same flag means the same thing everywhere.
//!
//! Owns the order flags are applied in and how `--height` and `--segments` combine. Must not
//! read files or parse flags (clap does; the subject profile is the caller's).

use super::Config;
use crate::calibration::HeadingMode;
use crate::heading::HeadingCorrection;
use crate::kinematics::{Arms, Axis, SegmentLengths, Side};

/// Flags over a configuration; `None` leaves its field as it is.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    /// `--side`: one arm, that one.
    pub side: Option<Side>,
    /// `--arms`.
    pub arms: Option<Arms>,
    /// `--heading`.
    pub heading: Option<HeadingMode>,
    /// `--heading-correction`.
    pub heading_correction: Option<HeadingCorrection>,
    /// `--height`, m: every length from the subject's height.
    pub height_m: Option<f64>,
    /// `--segments`: the lengths given (an empty one keeps the one in force), m.
    pub segments_m: Option<[Option<f64>; 4]>,
    /// `--segments-left`: the left arm's lengths given, with both arms, m.
    pub segments_left_m: Option<[Option<f64>; 4]>,
    /// `--torso-forward`.
    pub torso_forward: Option<Axis>,
    /// `--stillness-deg`.
    pub stillness_deg: Option<f64>,
}

impl Overrides {
    /// Put these flags over `cfg`.
    pub fn apply(&self, cfg: &mut Config) {
        if let Some(s) = self.side {
            cfg.set_arms(Arms::one(s));
        }
        if let Some(a) = self.arms {
            cfg.set_arms(a);
        }
        if let Some(h) = self.heading {
            cfg.calibration.heading = h;
        }
        if self.heading_correction.is_some() {
            cfg.calibration.heading_correction = self.heading_correction;
        }
        cfg.body.segments_m = resolve_lengths(cfg.body.segments_m, self.height_m, self.segments_m);
        if self.segments_left_m.is_some()
            || (self.height_m.is_some() && cfg.body.segments_left_m.is_some())
        {
            let base = cfg.body.segments_left_m.unwrap_or(cfg.body.segments_m);
            cfg.body.segments_left_m =
                Some(resolve_lengths(base, self.height_m, self.segments_left_m));
        }
        if let Some(a) = self.torso_forward {
            cfg.calibration.torso_forward_axis = a;
        }
        if let Some(d) = self.stillness_deg {
            cfg.calibration.stillness_deg = d;
        }
    }

    /// True when the flags change the segment lengths.
    pub fn sets_lengths(&self) -> bool {
        self.height_m.is_some() || self.segments_m.is_some() || self.segments_left_m.is_some()
    }
}

/// The segment lengths in force: `base` (configuration, profile or session), replaced by those
/// of `height_m` (`--height`), then by each length `segments` gives (`--segments`).
pub fn resolve_lengths(
    base: [f64; 4],
    height_m: Option<f64>,
    segments: Option<[Option<f64>; 4]>,
) -> [f64; 4] {
    let from_height = height_m.map_or(base, |h| SegmentLengths::from_height(h).as_array());
    let over = segments.unwrap_or_default();
    std::array::from_fn(|i| over[i].unwrap_or(from_height[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn height_then_single_segments_then_nothing_else() {
        let mut cfg = Config::default();
        let o = Overrides {
            side: Some(Side::Left),
            height_m: Some(1.8),
            segments_m: Some([None, None, Some(0.33), None]),
            ..Overrides::default()
        };
        o.apply(&mut cfg);
        let h = SegmentLengths::from_height(1.8).as_array();
        assert_eq!(cfg.body.segments_m, [h[0], h[1], 0.33, h[3]]);
        assert_eq!(cfg.body.side, Side::Left);
        let before = cfg.clone();
        Overrides::default().apply(&mut cfg);
        assert_eq!(cfg, before, "no flag changes nothing");
    }

    #[test]
    fn arms_take_the_map_with_them_and_height_gives_both_arms() {
        use crate::kinematics::Arms;
        let mut cfg = Config::default();
        let both = Overrides {
            arms: Some(Arms::Both),
            height_m: Some(1.6),
            segments_left_m: Some([None, None, Some(0.27), None]),
            ..Overrides::default()
        };
        both.apply(&mut cfg);
        assert_eq!(cfg.sensors, Config::default_sensors(Arms::Both));
        let h = SegmentLengths::from_height(1.6).as_array();
        assert_eq!(cfg.body.segments_m, h);
        assert_eq!(cfg.body.left_lengths_m(), [h[0], h[1], 0.27, h[3]]);
        crate::config::validate(&cfg).expect("valid");
        // One arm of the two: its sensors, named as one arm's, the other arm's dropped.
        let left = Overrides {
            side: Some(Side::Left),
            ..Overrides::default()
        };
        let mut one = cfg.clone();
        left.apply(&mut one);
        let map: Vec<(u8, String)> = one
            .sensors
            .iter()
            .map(|s| (s.id, s.segment.to_string()))
            .collect();
        assert_eq!(
            map,
            [
                (0, "torso".into()),
                (3, "upper_arm".into()),
                (4, "forearm".into())
            ]
        );
        assert_eq!(one.body.arms(), Arms::Left);
    }
}
