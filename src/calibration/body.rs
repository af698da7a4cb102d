//! The body's calibration: one solve per tracked arm, all from the same captures.
//!
//! Every arm is the chain torso → upper arm → forearm, and each is solved by the arm solves
//! ([`super::solve_tpose`], [`super::solve_tpose_npose`], [`ArmCalibration::heading_reset`])
//! from its own three sensors' window means — the torso's shared by both. With one arm this is
//! exactly the arm's solve, and it is written as the arm's calibration was (the same JSON in
//! `events.jsonl` and the subject profile); with both arms it is written `{"arms": [right,
//! left]}`.
//!
//! Owns how arm solves make up the body's and how their reports combine. Must not solve an arm
//! itself, nor know windows or time.

use serde::{Deserialize, Serialize};

use super::plausibility::SetupFault;
use super::{
    ArmCalibration, CalibrationMethod, CalibrationQuality, HeadingMode, PoseCapture, Settings,
    SolveError, solve_tpose, solve_tpose_npose,
};
use crate::kinematics::{Arms, BodySegment, Segment, Side};

/// The calibration of every tracked arm, right first; never empty.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    arms: Vec<ArmCalibration>,
}

/// How a calibration is written: an arm's alone, or every arm's.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum Written {
    Arms { arms: Vec<ArmCalibration> },
    One(Box<ArmCalibration>),
}

impl Serialize for Calibration {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.arms.as_slice() {
            [one] => one.serialize(s),
            arms => Written::Arms {
                arms: arms.to_vec(),
            }
            .serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Calibration {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let arms = match Written::deserialize(d)? {
            Written::Arms { arms } => arms,
            Written::One(one) => vec![*one],
        };
        Calibration::new(arms).map_err(serde::de::Error::custom)
    }
}

impl Calibration {
    /// One arm's calibration.
    pub fn one(arm: ArmCalibration) -> Calibration {
        Calibration { arms: vec![arm] }
    }

    /// The calibrations of one or two arms on different sides, in any order (kept right
    /// first).
    pub fn new(mut arms: Vec<ArmCalibration>) -> Result<Calibration, String> {
        arms.sort_by_key(|a| a.side);
        if arms.is_empty() {
            return Err("a calibration needs at least one arm".into());
        }
        if arms.windows(2).any(|w| w[0].side == w[1].side) {
            return Err("a calibration holds each arm once".into());
        }
        Ok(Calibration { arms })
    }

    /// Every arm's solve, right first.
    pub fn arms(&self) -> &[ArmCalibration] {
        &self.arms
    }

    /// The solve of the arm on `side`.
    pub fn arm(&self, side: Side) -> Option<&ArmCalibration> {
        self.arms.iter().find(|a| a.side == side)
    }

    /// The solve of the arm on `side`, to add what later checks find.
    pub fn arm_mut(&mut self, side: Side) -> Option<&mut ArmCalibration> {
        self.arms.iter_mut().find(|a| a.side == side)
    }

    /// The first arm's solve (the only one of a one-arm body).
    pub fn primary(&self) -> &ArmCalibration {
        &self.arms[0]
    }

    /// Which arms it calibrates.
    pub fn kind(&self) -> Arms {
        match self.arms.as_slice() {
            [one] => Arms::one(one.side),
            _ => Arms::Both,
        }
    }

    /// The solve that made it (the same for every arm).
    pub fn method(&self) -> CalibrationMethod {
        self.primary().quality.method
    }

    /// Shared or independent headings.
    pub fn heading_mode(&self) -> HeadingMode {
        self.primary().heading_mode
    }

    /// True when some arm's sensors' headings were never seen (a T-pose alone with
    /// independent headings): `c` is needed, a heading reset cannot help.
    pub fn heading_unobservable(&self) -> bool {
        self.arms.iter().any(|a| a.quality.heading_unobservable)
    }

    /// Every arm's quality report with its side.
    pub fn qualities(&self) -> impl Iterator<Item = (Side, &CalibrationQuality)> {
        self.arms.iter().map(|a| (a.side, &a.quality))
    }

    /// Every warning, a suspected set-up mistake first; with both arms each names its arm
    /// (`left arm: …`) unless both arms raised it.
    pub fn warnings(&self) -> Vec<String> {
        if let [one] = self.arms.as_slice() {
            return one.quality.warnings.clone();
        }
        let mut out: Vec<String> = Vec::new();
        for arm in &self.arms {
            for w in &arm.quality.warnings {
                let everywhere = self
                    .arms
                    .iter()
                    .all(|a| a.quality.warnings.iter().any(|o| o == w));
                let text = if everywhere {
                    w.clone()
                } else {
                    format!("{} arm: {w}", arm.side)
                };
                if !out.contains(&text) {
                    out.push(text);
                }
            }
        }
        out
    }

    /// Set-up mistakes the checks point to, with the arm they were found on.
    pub fn suspected(&self) -> Vec<(Side, SetupFault)> {
        self.arms
            .iter()
            .flat_map(|a| a.quality.suspected.iter().map(move |f| (a.side, *f)))
            .collect()
    }

    /// One line for the status bar and the log: the arm's summary, or with both arms the
    /// method once and each arm's figures.
    pub fn summary(&self) -> String {
        if let [one] = self.arms.as_slice() {
            return one.quality.summary();
        }
        let method = self.method().label();
        let arms: Vec<String> = self
            .arms
            .iter()
            .map(|a| {
                let s = a.quality.summary();
                let figures = s
                    .strip_prefix(method)
                    .unwrap_or(&s)
                    .trim_start_matches(", ");
                format!(
                    "{}: {}",
                    a.side,
                    if figures.is_empty() { "ok" } else { figures }
                )
            })
            .collect();
        format!("{method}; {}", arms.join("; "))
    }

    /// With both arms, a "wrong side" of an arm means something else: both arms mirrored are
    /// the left and right boards swapped, one arm mirrored is that arm's own problem. Rewrites
    /// the suspected mistakes accordingly (nothing to do for one arm). The arms may be found
    /// mirrored one after the other (the motion check decides per arm): an arm already
    /// settled as mirrored counts as mirrored when the other one is found so too.
    pub fn settle_side_faults(&mut self) {
        if self.arms.len() < 2 {
            return;
        }
        let wrong = |a: &ArmCalibration| {
            a.quality
                .suspected
                .iter()
                .find(|f| matches!(f, SetupFault::WrongSide { .. } | SetupFault::Mirrored))
                .copied()
        };
        let found: Vec<Option<SetupFault>> = self.arms.iter().map(wrong).collect();
        let all = found.iter().all(Option::is_some);
        for (arm, f) in self.arms.iter_mut().zip(found) {
            if let Some(f) = f {
                let new = if all {
                    SetupFault::ArmsSwapped
                } else {
                    SetupFault::Mirrored
                };
                arm.quality.replace_suspect(f, new);
            }
        }
    }

    /// Re-solve the headings from `capture`, keeping every mounting.
    pub fn heading_reset(&self, capture: &BodyCapture) -> Result<Calibration, SolveError> {
        let arms = self
            .arms
            .iter()
            .map(|a| {
                let c = capture
                    .arm(a.side)
                    .ok_or(SolveError::MissingArm { side: a.side })?;
                Ok(a.heading_reset(&c))
            })
            .collect::<Result<Vec<_>, SolveError>>()?;
        Ok(Calibration { arms })
    }
}

/// One sensor's part of a captured pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorCapture {
    /// Its segment (resolved: an arm segment carries its side).
    pub segment: BodySegment,
    /// Sign-consistent mean of its quaternions (unit, w ≥ 0).
    pub mean: glam::DQuat,
    /// Largest angle of a short running mean from the window mean, degrees.
    pub spread_deg: f64,
    /// Number of samples averaged.
    pub samples: usize,
}

/// A pose captured from every sensor of the body.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyCapture {
    /// Which pose the subject held.
    pub pose: super::Pose,
    /// One entry per sensor, in the order given.
    pub sensors: Vec<SensorCapture>,
}

impl BodyCapture {
    /// The capture of the arm on `side`: torso, upper arm, forearm.
    pub fn arm(&self, side: Side) -> Option<PoseCapture> {
        let find = |segment: Segment| {
            self.sensors
                .iter()
                .find(|s| s.segment.segment == segment && s.segment.belongs_to(side))
        };
        let [t, ua, fa] = Segment::ALL.map(find);
        let [t, ua, fa] = [t?, ua?, fa?];
        Some(PoseCapture {
            pose: self.pose,
            mean: [t.mean, ua.mean, fa.mean],
            spread_deg: [t.spread_deg, ua.spread_deg, fa.spread_deg],
            samples: [t.samples, ua.samples, fa.samples],
        })
    }
}

/// Solve every arm of `sides` from a T-pose alone (see [`solve_tpose`]).
pub fn solve_body_tpose(
    tpose: &BodyCapture,
    sides: &[Side],
    settings: &Settings,
) -> Result<Calibration, SolveError> {
    per_arm(sides, |side| {
        let t = tpose.arm(side).ok_or(SolveError::MissingArm { side })?;
        solve_tpose(&t, side, settings)
    })
}

/// Solve every arm of `sides` from a T-pose and an N-pose (see [`solve_tpose_npose`]).
pub fn solve_body_tpose_npose(
    tpose: &BodyCapture,
    npose: &BodyCapture,
    sides: &[Side],
    settings: &Settings,
) -> Result<Calibration, SolveError> {
    per_arm(sides, |side| {
        let t = tpose.arm(side).ok_or(SolveError::MissingArm { side })?;
        let n = npose.arm(side).ok_or(SolveError::MissingArm { side })?;
        solve_tpose_npose(&t, &n, side, settings)
    })
}

/// Each arm's solve; with two arms an arm's failure names the arm.
fn per_arm(
    sides: &[Side],
    solve: impl Fn(Side) -> Result<ArmCalibration, SolveError>,
) -> Result<Calibration, SolveError> {
    let both = sides.len() > 1;
    let arms = sides
        .iter()
        .map(|&side| {
            solve(side).map_err(|e| match e {
                e if both && !matches!(e, SolveError::MissingArm { .. }) => SolveError::OnArm {
                    side,
                    cause: Box::new(e),
                },
                e => e,
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut cal =
        Calibration::new(arms).map_err(|_| SolveError::MissingArm { side: Side::Right })?;
    cal.settle_side_faults();
    Ok(cal)
}

#[cfg(test)]
mod tests {
    use glam::DQuat;

    use super::*;
    use crate::calibration::{Pose, capture_body};
    use crate::kinematics::earth_from_body;

    /// Every sensor of a both-arms body in `pose`, facing heading `psi`, sensor `i` mounted
    /// with a turn of `0.2·i` rad about its own y.
    fn capture(pose: Pose, psi: f64) -> BodyCapture {
        let segments = Arms::Both.segments();
        let samples: Vec<(BodySegment, Vec<DQuat>)> = segments
            .iter()
            .enumerate()
            .map(|(i, &seg)| {
                let side = seg.side.unwrap_or(Side::Right);
                let g = pose.orientations(side).get(seg.segment);
                let m = DQuat::from_rotation_y(0.2 * i as f64);
                (seg, vec![earth_from_body(psi) * g * m; 20])
            })
            .collect();
        let refs: Vec<(BodySegment, &[DQuat])> =
            samples.iter().map(|(s, v)| (*s, v.as_slice())).collect();
        capture_body(pose, &refs, 5.0).expect("still")
    }

    #[test]
    fn both_arms_solve_each_arm_and_write_back_as_they_were_read() {
        let (t, n) = (capture(Pose::TPose, 0.4), capture(Pose::NPose, 0.4));
        let sides = Arms::Both.sides();
        let cal = solve_body_tpose_npose(&t, &n, sides, &Settings::DEFAULT).expect("solve");
        assert_eq!(cal.kind(), Arms::Both);
        for arm in cal.arms() {
            // The arm sensors' headings come from the T→N swing (the torso's from its
            // forward axis, which these made-up mountings do not point anterior).
            for h in &arm.heading_rad[1..] {
                assert!((h - 0.4).abs() < 1e-9, "{:?}: {h}", arm.side);
            }
        }
        let json = serde_json::to_value(&cal).expect("json");
        assert_eq!(json["arms"].as_array().map(Vec::len), Some(2));
        let back: Calibration = serde_json::from_value(json).expect("back");
        assert_eq!(back, cal);
        assert!(
            cal.summary().starts_with("T+N; right: "),
            "{}",
            cal.summary()
        );
    }

    #[test]
    fn one_arm_is_written_as_the_arm_alone() {
        let t = capture(Pose::TPose, 0.0);
        let cal = solve_body_tpose(&t, &[Side::Left], &Settings::DEFAULT).expect("solve");
        let json = serde_json::to_value(&cal).expect("json");
        assert_eq!(json["side"], "left", "{json}");
        assert!(json.get("arms").is_none());
        let arm: ArmCalibration = serde_json::from_value(json.clone()).expect("arm");
        assert_eq!(Calibration::one(arm), cal);
        assert_eq!(cal.warnings(), cal.primary().quality.warnings);
    }

    #[test]
    fn an_arm_without_its_sensors_is_named() {
        let t = capture(Pose::TPose, 0.0);
        let only_right = BodyCapture {
            sensors: t
                .sensors
                .iter()
                .copied()
                .filter(|s| s.segment.side != Some(Side::Left))
                .collect(),
            ..t
        };
        let err = solve_body_tpose(&only_right, Arms::Both.sides(), &Settings::DEFAULT)
            .expect_err("no left arm");
        assert_eq!(err, SolveError::MissingArm { side: Side::Left });
    }

    #[test]
    fn warnings_of_one_arm_name_it_and_shared_ones_do_not() {
        let (t, n) = (capture(Pose::TPose, 0.0), capture(Pose::NPose, 0.0));
        let mut cal =
            solve_body_tpose_npose(&t, &n, Arms::Both.sides(), &Settings::DEFAULT).expect("ok");
        for side in [Side::Right, Side::Left] {
            cal.arm_mut(side)
                .expect("arm")
                .quality
                .warnings
                .push("both".into());
        }
        cal.arm_mut(Side::Left)
            .expect("left")
            .quality
            .warnings
            .push("only here".into());
        assert_eq!(cal.warnings(), ["both", "left arm: only here"]);
    }
}
