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
    /// When each entry's calibration was made, when it was not at its time (recorded).
    made_at_s: Vec<Option<f64>>,
}

impl Timeline {
    /// One calibration for the whole session.
    pub fn fixed(c: Calibration) -> Timeline {
        Timeline {
            entries: vec![(f64::NEG_INFINITY, Some(c))],
            made_at_s: vec![None],
        }
    }

    /// The calibrations in force from each time on (`None`: uncalibrated from then), in time
    /// order; leading uncalibrated entries are dropped, so the first calibration also covers
    /// what comes before it.
    pub fn from_entries(entries: Vec<(f64, Option<Calibration>)>) -> Timeline {
        Self::from_made_entries(entries.into_iter().map(|(t, c)| (t, c, None)).collect())
    }

    /// As [`Timeline::from_entries`], each entry with when its calibration was made (`None`:
    /// at its time).
    pub fn from_made_entries(
        mut entries: Vec<(f64, Option<Calibration>, Option<f64>)>,
    ) -> Timeline {
        let first = entries
            .iter()
            .position(|(_, c, _)| c.is_some())
            .unwrap_or(0);
        entries.drain(..first);
        let made_at_s = entries.iter().map(|e| e.2).collect();
        let entries = entries.into_iter().map(|(t, c, _)| (t, c)).collect();
        Timeline { entries, made_at_s }
    }

    /// When entry `index`'s calibration was made, if the recording said (else: at its time).
    pub fn made_at(&self, index: usize) -> Option<f64> {
        self.made_at_s.get(index).copied().flatten()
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
