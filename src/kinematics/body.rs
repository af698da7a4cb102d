//! The body: which arms are tracked and the segments they are made of.
//!
//! One torso (the sternum sensor) and one or two arms, each a chain torso → upper arm →
//! forearm ([`BodyModel`]: its side and lengths). Every arm is the same chain: a second arm is
//! a second entry in [`Body::arms`], never a second code path. A segment of the body is a
//! [`BodySegment`]: the torso, or an arm segment with its side.
//!
//! Names: a one-arm body keeps the names it always had (`torso`, `upper_arm`, `forearm`; in
//! JSON keys, file columns and the `[[sensor]]` map); a body with both arms names every arm
//! segment with its side (`upper_arm_right`, `forearm_left`). A [`BodySegment`] is kept in
//! that canonical form for its body ([`BodySegment::resolve`], [`BodySegment::of`]): a
//! one-arm body's arm segments carry no side (the body has one arm), a two-arm body's carry
//! theirs, so a segment prints as its body names it.
//!
//! Owns these names and the order of the body's segments. Must not know sensors or ids.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::{BodyModel, ParseNameError, Segment, SegmentLengths, Side};

/// Which arms carry sensors (`[body] arms`, `--arms`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Arms {
    /// The right arm only (three sensors).
    #[default]
    Right,
    /// The left arm only (three sensors).
    Left,
    /// Both arms (five sensors: one torso, two per arm).
    Both,
}

impl Arms {
    /// The tracked sides, right first.
    pub fn sides(self) -> &'static [Side] {
        match self {
            Arms::Right => &[Side::Right],
            Arms::Left => &[Side::Left],
            Arms::Both => &[Side::Right, Side::Left],
        }
    }

    /// One arm on `side`.
    pub fn one(side: Side) -> Arms {
        match side {
            Side::Right => Arms::Right,
            Side::Left => Arms::Left,
        }
    }

    /// The side of a one-arm body, `None` for both arms.
    pub fn single(self) -> Option<Side> {
        match self {
            Arms::Right => Some(Side::Right),
            Arms::Left => Some(Side::Left),
            Arms::Both => None,
        }
    }

    /// `right`, `left`, `both`.
    pub fn name(self) -> &'static str {
        match self {
            Arms::Right => "right",
            Arms::Left => "left",
            Arms::Both => "both",
        }
    }

    /// Every segment of this body in order, in its canonical form: torso, then each arm's
    /// upper arm and forearm (right first). Also the order of the default sensor ids (0–2, or
    /// 0–4).
    pub fn segments(self) -> Vec<BodySegment> {
        let mut v = vec![BodySegment::TORSO];
        for &side in self.sides() {
            v.push(BodySegment::of(Segment::UpperArm, side, self));
            v.push(BodySegment::of(Segment::Forearm, side, self));
        }
        v
    }

    /// The segments of the arm on `side` (torso, upper arm, forearm), canonical.
    pub fn arm_segments(self, side: Side) -> [BodySegment; 3] {
        Segment::ALL.map(|s| BodySegment::of(s, side, self))
    }
}

impl fmt::Display for Arms {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A segment of the body: the torso, or an arm segment and its side.
///
/// Parsed from `torso`, `upper_arm`, `forearm` (the one arm's) and `upper_arm_right`,
/// `upper_arm_left`, `forearm_right`, `forearm_left`; printed the same way. Canonical for a
/// body ([`BodySegment::resolve`]): no side on a one-arm body, the side on a two-arm one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct BodySegment {
    /// Which segment of an arm's chain (the torso is every arm's root).
    pub segment: Segment,
    /// The arm's side; `None` for the torso, and for an arm segment named without a side.
    pub side: Option<Side>,
}

impl BodySegment {
    /// The torso.
    pub const TORSO: BodySegment = BodySegment {
        segment: Segment::Torso,
        side: None,
    };

    /// `segment` of the arm on `side`, with its side (the torso has none).
    pub fn arm(segment: Segment, side: Side) -> BodySegment {
        BodySegment {
            segment,
            side: (segment != Segment::Torso).then_some(side),
        }
    }

    /// `segment` of the arm on `side` in the canonical form of a body with `arms`.
    pub fn of(segment: Segment, side: Side, arms: Arms) -> BodySegment {
        match arms {
            Arms::Both => BodySegment::arm(segment, side),
            _ => BodySegment::unsided(segment),
        }
    }

    /// True when this (canonical) segment is part of the arm on `side`: the torso is part of
    /// every arm, an unsided arm segment of the one arm there is.
    pub fn belongs_to(self, side: Side) -> bool {
        self.side.is_none_or(|s| s == side)
    }

    /// An arm segment named without a side (`upper_arm`): the one arm's.
    pub fn unsided(segment: Segment) -> BodySegment {
        BodySegment {
            segment,
            side: None,
        }
    }

    /// True for the torso.
    pub fn is_torso(self) -> bool {
        self.segment == Segment::Torso
    }

    /// This segment in the canonical form of a body with `arms`: a one-arm body's without a
    /// side (a sided name must be of its arm), a two-arm body's with one (an unsided name is
    /// ambiguous). The error says what to write instead.
    pub fn resolve(self, arms: Arms) -> Result<BodySegment, String> {
        if self.is_torso() {
            return Ok(BodySegment::TORSO);
        }
        match (self.side, arms.single()) {
            (None, Some(_)) => Ok(self),
            (None, None) => Err(format!(
                "with both arms, say which arm: {0}_right or {0}_left",
                self.segment
            )),
            (Some(side), Some(one)) if side == one => Ok(BodySegment::unsided(self.segment)),
            (Some(side), None) if arms.sides().contains(&side) => Ok(self),
            (Some(side), _) => Err(format!(
                "{self} is on the {side} arm, but [body] arms = {arms} (set arms = \"both\", \
                 or map {} instead)",
                self.segment
            )),
        }
    }

    /// How the operator reads it: `torso`, `upper arm`, `left forearm`.
    pub fn label(self) -> String {
        let plain = self.segment.name().replace('_', " ");
        match self.side {
            Some(side) => format!("{side} {plain}"),
            None => plain,
        }
    }
}

impl FromStr for BodySegment {
    type Err = ParseNameError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        const EXPECTED: &str = "torso, upper_arm, forearm, upper_arm_right, upper_arm_left, \
                                forearm_right or forearm_left";
        let bad = || ParseNameError::new("segment", s, EXPECTED);
        let (name, side) = match s.rsplit_once('_') {
            Some((n, "right")) => (n, Some(Side::Right)),
            Some((n, "left")) => (n, Some(Side::Left)),
            _ => (s, None),
        };
        let segment: Segment = name.parse().map_err(|_| bad())?;
        if segment == Segment::Torso && side.is_some() {
            return Err(bad());
        }
        Ok(BodySegment { segment, side })
    }
}

impl TryFrom<String> for BodySegment {
    type Error = ParseNameError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<BodySegment> for String {
    fn from(s: BodySegment) -> String {
        s.to_string()
    }
}

impl From<Segment> for BodySegment {
    fn from(segment: Segment) -> BodySegment {
        BodySegment::unsided(segment)
    }
}

impl fmt::Display for BodySegment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.side {
            Some(side) => write!(f, "{}_{side}", self.segment),
            None => f.write_str(self.segment.name()),
        }
    }
}

/// The tracked body: its arms, each with its side and lengths, right first.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// One entry per tracked arm.
    pub arms: Vec<BodyModel>,
}

impl Body {
    /// A body with `arms`, the right arm's lengths `right` and the left's `left`.
    pub fn new(arms: Arms, right: SegmentLengths, left: SegmentLengths) -> Body {
        Body {
            arms: arms
                .sides()
                .iter()
                .map(|&side| BodyModel {
                    side,
                    lengths: match side {
                        Side::Right => right,
                        Side::Left => left,
                    },
                })
                .collect(),
        }
    }

    /// One arm.
    pub fn one(model: BodyModel) -> Body {
        Body { arms: vec![model] }
    }

    /// Which arms these are.
    pub fn kind(&self) -> Arms {
        match self.arms.as_slice() {
            [one] => Arms::one(one.side),
            _ => Arms::Both,
        }
    }

    /// The model of the arm on `side`.
    pub fn arm(&self, side: Side) -> Option<&BodyModel> {
        self.arms.iter().find(|a| a.side == side)
    }

    /// The first arm (the only one of a one-arm body; the right one of both).
    pub fn primary(&self) -> &BodyModel {
        &self.arms[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_print_back_as_given() {
        for name in [
            "torso",
            "upper_arm",
            "forearm",
            "upper_arm_right",
            "upper_arm_left",
            "forearm_right",
            "forearm_left",
        ] {
            let s: BodySegment = name.parse().expect(name);
            assert_eq!(s.to_string(), name);
        }
        for bad in ["torso_left", "elbow", "upper_arm_middle", "", "_left"] {
            assert!(bad.parse::<BodySegment>().is_err(), "{bad}");
        }
    }

    #[test]
    fn resolving_gives_the_bodys_names_or_says_what_to_write() {
        let ua: BodySegment = "upper_arm".parse().expect("ua");
        assert_eq!(ua.resolve(Arms::Left), Ok(ua));
        let both = ua.resolve(Arms::Both).expect_err("ambiguous");
        assert!(both.contains("upper_arm_right or upper_arm_left"), "{both}");
        let left: BodySegment = "forearm_left".parse().expect("fl");
        assert_eq!(left.resolve(Arms::Both), Ok(left));
        assert_eq!(
            left.resolve(Arms::Left),
            Ok(BodySegment::unsided(Segment::Forearm))
        );
        let wrong = left.resolve(Arms::Right).expect_err("not tracked");
        assert!(wrong.contains("arms = right"), "{wrong}");
        assert_eq!(
            BodySegment::TORSO.resolve(Arms::Both),
            Ok(BodySegment::TORSO)
        );
    }

    #[test]
    fn one_arm_names_stay_plain_and_both_arms_names_carry_the_side() {
        let fl = BodySegment::of(Segment::Forearm, Side::Left, Arms::Left);
        assert_eq!(fl.to_string(), "forearm");
        assert!(fl.belongs_to(Side::Left) && fl.belongs_to(Side::Right));
        let fl = BodySegment::of(Segment::Forearm, Side::Left, Arms::Both);
        assert_eq!(fl.to_string(), "forearm_left");
        assert!(fl.belongs_to(Side::Left) && !fl.belongs_to(Side::Right));
        assert_eq!(fl.label(), "left forearm");
        let names: Vec<String> = Arms::Both
            .segments()
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(
            names,
            [
                "torso",
                "upper_arm_right",
                "forearm_right",
                "upper_arm_left",
                "forearm_left"
            ]
        );
        let one: Vec<String> = Arms::Left
            .segments()
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(one, ["torso", "upper_arm", "forearm"]);
    }
}
