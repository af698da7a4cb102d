//! What the engine's update steps hand back to their front-end ([`Effects`], with a typed
//! [`EngineError`]), how a front-end sets the engine up ([`EngineOptions`]), and the absent
//! sensor warning.
//!
//! Owns these plain types. Must not hold engine state.

use std::path::PathBuf;

use super::{MAX_HOLD_S, Sampling, recorder};
use crate::acquisition::Command;
use crate::fusion::magcal::MagCalibration;
use crate::kinematics::BodySegment;

/// What an update step asks of the front-end.
#[derive(Debug, Default)]
pub struct Effects {
    /// Commands for the acquisition thread, in order.
    pub commands: Vec<Command>,
    /// The answer to an operator command: `Ok` a confirmation, `Err` why it was refused or
    /// failed.
    pub reply: Option<Result<String, EngineError>>,
    /// Magnetometer calibrations that just finished (the front-end saves them).
    pub mag_calibrations: Option<std::collections::BTreeMap<u8, MagCalibration>>,
    /// The subject profile changed (a calibration, a confirmed assignment, `subject save`):
    /// the front-end writes it.
    pub profile: Option<crate::config::subjects::SubjectProfile>,
}

impl Effects {
    pub(super) fn reply(r: Result<String, String>) -> Effects {
        Effects {
            reply: Some(r.map_err(EngineError::Refused)),
            ..Effects::default()
        }
    }
}

/// Why an operator command did not do what it asked, or what went wrong doing it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EngineError {
    /// The command cannot be done now; the sentence says why and what to do instead.
    #[error("{0}")]
    Refused(String),
    /// A recording stopped without everything written (a full disk, a removed directory).
    #[error("{}: recording incomplete: {cause}", dir.display())]
    RecordingIncomplete {
        /// The session directory.
        dir: PathBuf,
        /// The last write error.
        cause: String,
    },
}

/// How the engine was set up by its front-end.
#[derive(Clone, Debug)]
pub struct EngineOptions {
    /// Output instants; `None` = a grid at the device's nominal rate once it is known.
    pub sampling: Option<Sampling>,
    /// Longest hold of a sensor's orientation into a frame, s ([`MAX_HOLD_S`]).
    pub max_hold_s: f64,
    /// Keep every output frame (export, tests) instead of only handing them to the sinks.
    pub collect_frames: bool,
    /// Whether `record start` may work (a live source with an acquisition thread).
    pub can_record: bool,
    /// What the source is, for recordings' metadata (`simulator`, a port path).
    pub source_label: String,
    /// Directory `record start` without a directory puts sessions in.
    pub recordings_dir: PathBuf,
}

impl Default for EngineOptions {
    fn default() -> Self {
        EngineOptions {
            sampling: None,
            max_hold_s: MAX_HOLD_S,
            collect_frames: false,
            can_record: false,
            source_label: "unknown".into(),
            recordings_dir: PathBuf::from(recorder::RECORDINGS_DIR),
        }
    }
}

/// A mapped sensor that has sent nothing ([`super::Engine::absent_sensors`]); `Display` is the
/// operator's warning.
#[derive(Clone, Debug, PartialEq)]
pub struct AbsentSensor {
    /// Its id in the config's `[[sensor]]` map.
    pub id: u8,
    /// The segment it is mapped to.
    pub segment: BodySegment,
    /// Time since the source connected, s.
    pub for_s: f64,
    /// Whether the device's HELLO lists it (`None`: no HELLO).
    pub listed: Option<bool>,
    /// The stream is a stock sketch's (teapot, text) carrying one sensor.
    pub stock_stream: Option<crate::protocol::Protocol>,
}

impl std::fmt::Display for AbsentSensor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} (sensor {}) has sent nothing in {:.0} s since connecting",
            self.segment, self.id, self.for_s
        )?;
        match (self.stock_stream, self.listed) {
            // As the TUI's sensors pane says it.
            (Some(p), _) => write!(
                f,
                ": one sensor on this {p} stream: the others need the armcap firmware \
                 (README, \"A real board\")"
            ),
            (None, Some(false)) => f.write_str(": the device's HELLO does not list it"),
            (None, _) => f.write_str(": check its wiring and the [[sensor]] id map"),
        }
    }
}
