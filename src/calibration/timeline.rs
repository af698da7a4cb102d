//! Which calibration is in force when, over a session: recorded `calibrated` events, a
//! re-solve from `--calibrate POSE@T`, or a live session's solves replayed.
//!
//! Owns the one timeline type every offline path and the replay use. Must not solve anything
//! (that is [`super::solve`]) nor know files.

use super::Calibration;

/// The calibrations in force over a session: each from its time on; before the first entry,
/// the first applies (so an export's opening T-pose is calibrated too). `None` = uncalibrated.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timeline {
    entries: Vec<(f64, Option<Calibration>)>,
}

impl Timeline {
    /// One calibration for the whole session.
    pub fn fixed(c: Calibration) -> Timeline {
        Timeline {
            entries: vec![(f64::NEG_INFINITY, Some(c))],
        }
    }

    /// The calibrations in force from each time on (`None`: uncalibrated from then), in time
    /// order; leading uncalibrated entries are dropped, so the first calibration also covers
    /// what comes before it.
    pub fn from_entries(mut entries: Vec<(f64, Option<Calibration>)>) -> Timeline {
        let first = entries.iter().position(|(_, c)| c.is_some()).unwrap_or(0);
        entries.drain(..first);
        Timeline { entries }
    }

    /// Index of the entry in force at `t_s`.
    pub fn index_at(&self, t_s: f64) -> usize {
        self.entries
            .partition_point(|(from, _)| *from <= t_s)
            .saturating_sub(1)
    }

    /// The calibration in force at `t_s`.
    pub fn at(&self, t_s: f64) -> Option<&Calibration> {
        self.entries.get(self.index_at(t_s))?.1.as_ref()
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when no calibration is ever in force.
    pub fn is_empty(&self) -> bool {
        self.entries.iter().all(|(_, c)| c.is_none())
    }

    /// Every calibration with the time it takes effect.
    pub fn entries(&self) -> &[(f64, Option<Calibration>)] {
        &self.entries
    }
}
