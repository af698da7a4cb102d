//! Guided sensor assignment: "move the upper arm… now the forearm… now lean the torso" (with
//! both arms: the right arm's two steps, the left arm's, then the torso). Each step cues the
//! subject (a [`Cue`] the simulated subject obeys), waits
//! [`AssignmentSettings::get_ready_s`], then adds up how far every streaming sensor turned over
//! [`AssignmentSettings::measure_s`]. The proposal follows from which boards moved:
//!
//! - the forearm is the one board that turns while the elbow bends and the upper arm is still;
//! - the upper arm is, of the others, the one that turns when the arm swings at the shoulder
//!   (the forearm turns with it, which is why it is known first);
//! - the torso is, of the rest, the one that turns when the trunk leans (the arm rides along).
//!
//! Every choice must be clear — at least [`AssignmentSettings::min_motion_deg`] and
//! [`AssignmentSettings::dominance`] times the next candidate — or the run fails and says
//! which step to repeat. Owns the sequence and the decision only; pure and time-injected. The
//! engine applies a confirmed proposal.

use std::collections::BTreeMap;

use crate::calibration::Cue;
use crate::kinematics::{Arms, BodySegment, Segment, Side};

/// The segments of a body with `arms` in the order the subject is asked to move them: each
/// arm's upper arm then forearm (right first), then the torso.
pub fn order(arms: Arms) -> Vec<BodySegment> {
    let mut v: Vec<BodySegment> = arms
        .sides()
        .iter()
        .flat_map(|&side| {
            [Segment::UpperArm, Segment::Forearm].map(|s| BodySegment::of(s, side, arms))
        })
        .collect();
    v.push(BodySegment::TORSO);
    v
}

/// Timing and decision thresholds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AssignmentSettings {
    /// Time the subject gets to start each movement before it is measured, s.
    pub get_ready_s: f64,
    /// Length of each measured movement, s.
    pub measure_s: f64,
    /// The chosen board must have turned at least this far during its step, degrees.
    pub min_motion_deg: f64,
    /// …and this many times further than the next candidate.
    pub dominance: f64,
}

impl AssignmentSettings {
    /// 1.5 s to get going, 3 s measured, ≥ 45° and ≥ 2× the next board. A swing of ±15° at
    /// 0.8 Hz turns a board ≈ 140° in 3 s; a board lying still turns < 1° (gyroscope) or
    /// ≈ 15° (orientation noise of 0.2° per sample through the quaternion-derived rate).
    pub const DEFAULT: AssignmentSettings = AssignmentSettings {
        get_ready_s: 1.5,
        measure_s: 3.0,
        min_motion_deg: 45.0,
        dominance: 2.0,
    };
}

impl Default for AssignmentSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Which sensor id is on which segment, as learnt.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Proposal {
    /// Sensor id per segment of the body, in body order (torso, then each arm's upper arm and
    /// forearm).
    pub ids: Vec<(BodySegment, u8)>,
}

impl Proposal {
    /// The sensor map: (id, segment) in body order.
    pub fn map(&self) -> Vec<(u8, BodySegment)> {
        self.ids.iter().map(|&(s, id)| (id, s)).collect()
    }

    /// `torso 2, upper_arm 0, forearm 1`.
    pub fn describe(&self) -> String {
        self.ids
            .iter()
            .map(|(s, id)| format!("{s} {id}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// What the operator sees.
#[derive(Clone, Debug, PartialEq)]
pub enum AssignmentPhase {
    /// Nothing running.
    Idle,
    /// Step `step` of [`order`]: the subject moves `segment`.
    Step {
        /// Index into [`order`].
        step: usize,
        /// How many steps there are.
        steps: usize,
        /// The segment to move.
        segment: BodySegment,
        /// True once the movement is being measured (after the get-ready time).
        measuring: bool,
        /// Fraction of the step done, 0..1.
        progress: f64,
        /// Every board's rate now (id, °/s), fastest first.
        rates: Vec<(u8, f64)>,
    },
    /// Learnt; waiting for the operator to keep it or discard it.
    Proposed {
        /// The assignment.
        proposal: Proposal,
        /// How far each board turned in each step (degrees), in [`order`] order.
        motion_deg: Vec<Vec<(u8, f64)>>,
    },
    /// Gave up, with what to do about it.
    Failed(String),
}

#[derive(Clone, Debug)]
enum State {
    Idle,
    Step { step: usize, started_s: f64 },
    Proposed(Proposal),
    Failed(String),
}

/// The guided assignment; see the module docs.
#[derive(Clone, Debug)]
pub struct Assignment {
    settings: AssignmentSettings,
    arms: Arms,
    order: Vec<BodySegment>,
    state: State,
    now_s: f64,
    last_update_s: Option<f64>,
    motion: Vec<BTreeMap<u8, f64>>,
    rates: Vec<(u8, f64)>,
}

impl Assignment {
    /// An idle assignment for a body with `arms`.
    pub fn new(settings: AssignmentSettings, arms: Arms) -> Assignment {
        let order = order(arms);
        Assignment {
            settings,
            arms,
            motion: vec![BTreeMap::new(); order.len()],
            order,
            state: State::Idle,
            now_s: 0.0,
            last_update_s: None,
            rates: Vec::new(),
        }
    }

    /// Start from the first step at `now_s` (a running one starts over).
    pub fn start(&mut self, now_s: f64) {
        self.state = State::Step {
            step: 0,
            started_s: now_s,
        };
        self.now_s = now_s;
        self.last_update_s = None;
        self.motion = vec![BTreeMap::new(); self.order.len()];
    }

    /// Abandon the run or discard the proposal.
    pub fn cancel(&mut self) {
        self.state = State::Idle;
    }

    /// True while a step runs (the subject is being cued).
    pub fn running(&self) -> bool {
        matches!(self.state, State::Step { .. })
    }

    /// The proposal, taken on the operator's confirmation (then idle).
    pub fn confirm(&mut self) -> Option<Proposal> {
        match std::mem::replace(&mut self.state, State::Idle) {
            State::Proposed(p) => Some(p),
            other => {
                self.state = other;
                None
            }
        }
    }

    /// Take the rates (id, °/s) at `now_s`; returns the outcome once, when the last step ends.
    pub fn update(&mut self, now_s: f64, rates: &[(u8, f64)]) -> Option<Result<Proposal, String>> {
        let dt = self.last_update_s.map_or(0.0, |t| (now_s - t).max(0.0));
        self.last_update_s = Some(now_s);
        self.now_s = now_s;
        self.rates = rates.to_vec();
        self.rates.sort_by(|a, b| b.1.total_cmp(&a.1));
        let State::Step { step, started_s } = self.state else {
            return None;
        };
        let s = self.settings;
        let elapsed = now_s - started_s;
        if elapsed > s.get_ready_s {
            let measured = dt.min(elapsed - s.get_ready_s);
            for (id, rate) in rates {
                *self.motion[step].entry(*id).or_insert(0.0) += rate * measured;
            }
        }
        if elapsed < s.get_ready_s + s.measure_s {
            return None;
        }
        if step + 1 < self.order.len() {
            self.state = State::Step {
                step: step + 1,
                started_s: now_s,
            };
            return None;
        }
        let outcome = decide(&self.order, self.arms, &self.motion, &s);
        self.state = match &outcome {
            Ok(p) => State::Proposed(p.clone()),
            Err(why) => State::Failed(why.clone()),
        };
        Some(outcome)
    }

    /// What the subject is asked to do now, if anything.
    pub fn cue(&self) -> Option<Cue> {
        match self.state {
            State::Step { step, .. } => Some(cue_for(self.order[step])),
            _ => None,
        }
    }

    /// What to show, as of the last update.
    pub fn phase(&self) -> AssignmentPhase {
        let s = self.settings;
        match &self.state {
            State::Idle => AssignmentPhase::Idle,
            State::Step { step, started_s } => {
                let elapsed = self.now_s - started_s;
                AssignmentPhase::Step {
                    step: *step,
                    steps: self.order.len(),
                    segment: self.order[*step],
                    measuring: elapsed >= s.get_ready_s,
                    progress: (elapsed / (s.get_ready_s + s.measure_s)).clamp(0.0, 1.0),
                    rates: self.rates.clone(),
                }
            }
            State::Proposed(p) => AssignmentPhase::Proposed {
                proposal: p.clone(),
                motion_deg: self
                    .motion
                    .iter()
                    .map(|m| m.iter().map(|(k, v)| (*k, *v)).collect())
                    .collect(),
            },
            State::Failed(why) => AssignmentPhase::Failed(why.clone()),
        }
    }
}

/// The cue that asks the subject to move `segment` (the right arm's, or the one arm's, cues
/// have no side).
pub fn cue_for(segment: BodySegment) -> Cue {
    let left = segment.side == Some(Side::Left);
    match (segment.segment, left) {
        (Segment::UpperArm, false) => Cue::MoveUpperArm,
        (Segment::UpperArm, true) => Cue::MoveLeftUpperArm,
        (Segment::Forearm, false) => Cue::MoveForearm,
        (Segment::Forearm, true) => Cue::MoveLeftForearm,
        (Segment::Torso, _) => Cue::LeanTorso,
    }
}

/// What the subject is told for each segment.
pub fn instruction(segment: BodySegment) -> String {
    let arm = match segment.side {
        Some(side) => format!("the {side} arm"),
        None => "the arm".to_string(),
    };
    match segment.segment {
        Segment::UpperArm => format!("swing {arm} at the shoulder, elbow kept still"),
        Segment::Forearm => match segment.side {
            Some(side) => format!("bend and straighten the {side} elbow, upper arm kept still"),
            None => "bend and straighten the elbow, upper arm kept still".to_string(),
        },
        Segment::Torso => "lean the trunk forward and back, arms relaxed".to_string(),
    }
}

/// The board that moved clearly most in one step, among `candidates`.
fn clear_winner(
    motion: &BTreeMap<u8, f64>,
    candidates: &[u8],
    segment: BodySegment,
    s: &AssignmentSettings,
) -> Result<u8, String> {
    let mut ranked: Vec<(u8, f64)> = candidates
        .iter()
        .map(|id| (*id, motion.get(id).copied().unwrap_or(0.0)))
        .collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
    let listing = || {
        ranked
            .iter()
            .map(|(id, deg)| format!("sensor {id} {deg:.0}°"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let (best, moved) = ranked[0];
    let next = ranked.get(1).map_or(0.0, |r| r.1);
    if moved >= s.min_motion_deg && moved >= s.dominance * next {
        return Ok(best);
    }
    Err(format!(
        "no board moved clearly when the {} was to move ({}): {} and run it again",
        segment.label(),
        listing(),
        instruction(segment)
    ))
}

/// The proposal from each step's motion (steps in `order`), or why none is clear. Each arm's
/// forearm is decided first (it turns alone when the elbow bends), then its upper arm (the
/// forearm turns with it when the arm swings), and the torso last, of what is left.
fn decide(
    order: &[BodySegment],
    arms: Arms,
    motion: &[BTreeMap<u8, f64>],
    s: &AssignmentSettings,
) -> Result<Proposal, String> {
    let mut ids: Vec<u8> = motion.iter().flat_map(|m| m.keys().copied()).collect();
    ids.sort_unstable();
    ids.dedup();
    if ids.len() < order.len() {
        return Err(format!(
            "only {} sensor(s) streamed during the assignment; {} are needed",
            ids.len(),
            order.len()
        ));
    }
    let step = |seg: BodySegment| order.iter().position(|s| *s == seg).unwrap_or(0);
    let mut decisions: Vec<BodySegment> = arms
        .sides()
        .iter()
        .flat_map(|&side| {
            [Segment::Forearm, Segment::UpperArm].map(|s| BodySegment::of(s, side, arms))
        })
        .collect();
    decisions.push(BodySegment::TORSO);
    let mut found = Vec::with_capacity(decisions.len());
    for seg in decisions {
        let id = clear_winner(&motion[step(seg)], &ids, seg, s)?;
        ids.retain(|i| *i != id);
        found.push((seg, id));
    }
    let ids = arms
        .segments()
        .into_iter()
        .filter_map(|seg| found.iter().find(|(s, _)| *s == seg).copied())
        .collect();
    Ok(Proposal { ids })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Run the whole sequence with `rates_for(segment moved) -> rates`.
    fn run(a: &mut Assignment, rates_for: impl Fn(BodySegment) -> Vec<(u8, f64)>) -> Vec<Cue> {
        a.start(0.0);
        let mut cues = Vec::new();
        let mut t = 0.0;
        while a.running() && t < 60.0 {
            let cue = a.cue().expect("cued while running");
            if cues.last() != Some(&cue) {
                cues.push(cue);
            }
            let AssignmentPhase::Step { segment, .. } = a.phase() else {
                panic!("running without a step");
            };
            a.update(t, &rates_for(segment));
            t += 0.02;
        }
        cues
    }

    /// Boards 5 (torso), 3 (upper arm), 9 (forearm), 7 (on the table), as the body moves them.
    fn body(moved: BodySegment) -> Vec<(u8, f64)> {
        let r = |on: bool| if on { 100.0 } else { 2.0 };
        vec![
            (5, r(moved.is_torso())),
            (3, r(moved.segment != Segment::Forearm)),
            (9, 100.0),
            (7, 1.0),
        ]
    }

    /// Both arms: 4 torso, 0/1 right upper arm/forearm, 2/3 left, 8 on the table. Moving an
    /// upper arm turns its forearm; leaning turns everything.
    fn two_arms(moved: BodySegment) -> Vec<(u8, f64)> {
        let on = |id: u8| {
            let (seg, side) = match id {
                0 => (Segment::UpperArm, Side::Right),
                1 => (Segment::Forearm, Side::Right),
                2 => (Segment::UpperArm, Side::Left),
                3 => (Segment::Forearm, Side::Left),
                _ => (Segment::Torso, Side::Right),
            };
            moved.is_torso()
                || (moved.side == Some(side)
                    && (moved.segment == seg
                        || (moved.segment, seg) == (Segment::UpperArm, Segment::Forearm)))
        };
        [4u8, 0, 1, 2, 3]
            .into_iter()
            .map(|id| (id, if on(id) { 100.0 } else { 2.0 }))
            .chain([(8, 1.0)])
            .collect()
    }

    #[test]
    fn learns_which_board_is_where_from_what_moves() {
        let mut a = Assignment::new(AssignmentSettings::DEFAULT, Arms::Right);
        let cues = run(&mut a, body);
        assert_eq!(
            cues,
            [Cue::MoveUpperArm, Cue::MoveForearm, Cue::LeanTorso],
            "cued in order"
        );
        let AssignmentPhase::Proposed { proposal, .. } = a.phase() else {
            panic!("{:?}", a.phase());
        };
        assert_eq!(proposal.describe(), "torso 5, upper_arm 3, forearm 9");
        assert_eq!(a.cue(), None, "no cue once done");
        assert_eq!(a.confirm(), Some(proposal));
        assert_eq!(a.phase(), AssignmentPhase::Idle);
        assert_eq!(a.confirm(), None);
    }

    #[test]
    fn learns_five_boards_of_both_arms() {
        let mut a = Assignment::new(AssignmentSettings::DEFAULT, Arms::Both);
        let cues = run(&mut a, two_arms);
        assert_eq!(
            cues,
            [
                Cue::MoveUpperArm,
                Cue::MoveForearm,
                Cue::MoveLeftUpperArm,
                Cue::MoveLeftForearm,
                Cue::LeanTorso
            ]
        );
        let AssignmentPhase::Proposed { proposal, .. } = a.phase() else {
            panic!("{:?}", a.phase());
        };
        assert_eq!(
            proposal.describe(),
            "torso 4, upper_arm_right 0, forearm_right 1, upper_arm_left 2, forearm_left 3"
        );
    }

    #[test]
    fn an_unclear_step_fails_and_names_it() {
        let mut a = Assignment::new(AssignmentSettings::DEFAULT, Arms::Right);
        // The subject swung the whole arm when asked to bend the elbow: two boards tie.
        run(&mut a, |moved| {
            let mut r = body(moved);
            if moved.segment == Segment::Forearm {
                r[1].1 = 100.0;
            }
            r
        });
        match a.phase() {
            AssignmentPhase::Failed(why) => {
                assert!(why.contains("forearm was to move"), "{why}");
                assert!(why.contains("bend and straighten the elbow"), "{why}");
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(a.confirm(), None);
        let mut a = Assignment::new(AssignmentSettings::DEFAULT, Arms::Right);
        run(&mut a, |_| vec![(1, 100.0), (2, 100.0)]);
        assert!(matches!(a.phase(), AssignmentPhase::Failed(w) if w.contains("3 are needed")));
    }
}
