//! `events.jsonl` and `summary.json`: what happened during a session besides samples (the
//! calibrations in force, markers, link changes, HELLOs) and how it ended.
//!
//! Owns the event schema (serde names are the file's). Must not read or write files.

use crate::protocol::DeviceInfo;

/// A calibration pose captured around a session time.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PoseTime {
    /// The pose.
    pub pose: crate::calibration::Pose,
    /// Centre of its capture window, session seconds.
    pub t: f64,
}

/// How a calibration came to be in force.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationOrigin {
    /// Already in force when the recording started.
    InForce,
    /// Solved from poses captured live (guided T+N, T-pose only, heading reset).
    Solved,
    /// Restored by undo (or none left: uncalibrated).
    Undo,
    /// Taken from elsewhere (a replayed session's recording, a subject profile).
    Adopted,
}

/// What happened during a session, besides samples.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SessionEvent {
    /// Written first: what the engine carried into the recording.
    Start {
        /// Output frame rate of the live engine, Hz (export defaults to it).
        #[serde(default)]
        output_rate_hz: Option<f64>,
        /// Host filter states, so a replay continues them exactly.
        #[serde(default)]
        fusion: Vec<crate::fusion::FilterSeed>,
        /// The elbow heading correction's state (opaque to the recording).
        #[serde(default)]
        heading: Option<serde_json::Value>,
    },
    /// The calibration in force from `t` on: exactly what the live monitor applied.
    Calibrated {
        /// How it came about.
        origin: CalibrationOrigin,
        /// The poses it was solved from, with their times (empty unless `solved`).
        #[serde(default)]
        poses: Vec<PoseTime>,
        /// The solve; `null` = uncalibrated from here on.
        calibration: Option<Box<crate::calibration::Calibration>>,
        /// When this calibration was made (session time, s): before `t` for the one in force
        /// when the recording started or one an undo brought back, so a replay shows its age
        /// as the monitor did live. Absent in sessions written before 0.3 (made at `t`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        made_at_s: Option<f64>,
    },
    /// Written by armcap before 0.2 (and still read): a calibration pose was captured
    /// (`tpose`, `npose`) around `t`; the solve itself was not stored, so readers re-solve it.
    Calibration {
        /// Pose name as `--calibrate` spells it.
        pose: String,
        /// Solve result and quality figures, if the solve ran.
        #[serde(default)]
        result: Option<serde_json::Value>,
    },
    /// The headings were re-solved from a pose captured around `t`, keeping the mountings.
    HeadingReset {
        /// Pose name.
        pose: String,
    },
    /// A user marker (`m` in the monitor).
    Marker {
        /// Free text, may be empty.
        label: String,
    },
    /// The link went down.
    Disconnected {
        /// Why, as the acquisition thread saw it.
        reason: String,
    },
    /// The link came back.
    Reconnected,
    /// A device HELLO arrived during the recording.
    Hello {
        /// The device description.
        device: DeviceInfo,
    },
}

/// An event with its host time, as one line of `events.jsonl`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TimedEvent {
    /// Host time, seconds (same clock as the samples).
    pub t: f64,
    /// The event.
    #[serde(flatten)]
    pub event: SessionEvent,
}

/// Last summary of a cleanly stopped recording (`summary.json`).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SessionSummary {
    /// Records written (chunks + samples + events).
    pub written: u64,
    /// Records lost (queue full or write failure).
    pub dropped: u64,
    /// Bytes written across all files.
    pub bytes: u64,
    /// Wall-clock duration of the recording, seconds.
    pub duration_s: f64,
    /// The last write error, if any.
    pub last_error: Option<String>,
}
