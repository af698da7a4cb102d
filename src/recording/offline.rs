//! Calibrations re-solved from pose times: `--calibrate POSE@T` flags, or the pose events of a
//! session recorded before solved calibrations were stored. The engine hands these functions
//! the orientations it computed around the pose times (so host fusion is honoured).
//!
//! Owns which solve applies when (a timeline, because a live session may recalibrate or reset
//! headings). Must not own the maths: captures and solves are [`crate::calibration`]'s.

use glam::DQuat;

use super::RecordingError;
use super::session::{SampleRow, SessionEvent, TimedEvent};
use crate::calibration::{
    BodyCapture, Calibration, Pose, Settings, Timeline, capture_body, solve_body_tpose,
    solve_body_tpose_npose,
};
use crate::kinematics::{Arms, BodySegment, unit_quat_from_wxyz};

fn calib_err(pose: Pose, t_s: f64, reason: impl std::fmt::Display) -> RecordingError {
    RecordingError::Calibration {
        pose: pose.name().to_string(),
        t_s,
        reason: reason.to_string(),
        moved: None,
    }
}

/// Every usable quaternion sample of a segment of a body with `arms` as (t, segment, unit q),
/// sorted by time; samples of other segments or without a usable quaternion (the one rule,
/// [`crate::kinematics::unit_quat_from_wxyz`]) are left out.
fn quaternion_tracks(rows: &[SampleRow], arms: Arms) -> Vec<(f64, BodySegment, DQuat)> {
    let mut out: Vec<(f64, BodySegment, DQuat)> = rows
        .iter()
        .filter_map(|r| {
            let seg = r.sensor.parse::<BodySegment>().ok()?.resolve(arms).ok()?;
            let q = unit_quat_from_wxyz(r.sample.quat_wxyz?)?;
            r.t_s.is_finite().then_some((r.t_s, seg, q))
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// Capture `pose` from every sensor of a body with `arms`, from its samples within the window
/// around `t_s`.
pub fn capture_at(
    rows: &[SampleRow],
    pose: Pose,
    t_s: f64,
    arms: Arms,
    settings: &Settings,
) -> Result<BodyCapture, RecordingError> {
    let segments = arms.segments();
    let mut window: Vec<Vec<DQuat>> = vec![Vec::new(); segments.len()];
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); segments.len()];
    for (t, seg, q) in quaternion_tracks(rows, arms) {
        if let Some(i) = segments.iter().position(|s| *s == seg)
            && crate::calibration::in_window(t, t_s, settings.window_half_s)
        {
            window[i].push(q);
            times[i].push(t);
        }
    }
    let samples: Vec<(BodySegment, &[DQuat])> = segments
        .iter()
        .zip(&window)
        .map(|(s, w)| (*s, w.as_slice()))
        .collect();
    capture_body(pose, &samples, settings.stillness_threshold_deg).map_err(|e| {
        let moved = match &e {
            crate::calibration::CaptureError::Moving {
                segment,
                worst_sample,
                ..
            } => segments
                .iter()
                .position(|s| s == segment)
                .and_then(|i| times[i].get(*worst_sample))
                .map(|t| (*segment, *t)),
            _ => None,
        };
        RecordingError::Calibration {
            pose: pose.name().to_string(),
            t_s,
            reason: e.to_string(),
            moved,
        }
    })
}

fn solve(
    tpose: &BodyCapture,
    npose: Option<&BodyCapture>,
    t_s: f64,
    arms: Arms,
    settings: &Settings,
) -> Result<Calibration, RecordingError> {
    let sides = arms.sides();
    match npose {
        Some(n) => solve_body_tpose_npose(tpose, n, sides, settings)
            .map_err(|e| calib_err(Pose::NPose, t_s, e)),
        None => {
            solve_body_tpose(tpose, sides, settings).map_err(|e| calib_err(Pose::TPose, t_s, e))
        }
    }
}

/// One calibration from `--calibrate POSE@T` flags: a T-pose, optionally an N-pose.
pub fn from_flags(
    rows: &[SampleRow],
    poses: &[(Pose, f64)],
    arms: Arms,
    settings: &Settings,
) -> Result<Timeline, RecordingError> {
    let find = |p: Pose| poses.iter().find(|(q, _)| *q == p).copied();
    let Some((_, t_t)) = find(Pose::TPose) else {
        return Err(RecordingError::Unsupported(
            "calibration needs a T-pose: add --calibrate tpose@T".into(),
        ));
    };
    let tpose = capture_at(rows, Pose::TPose, t_t, arms, settings)?;
    let npose = match find(Pose::NPose) {
        Some((p, t)) => Some((capture_at(rows, p, t, arms, settings)?, t)),
        None => None,
    };
    let t = npose.as_ref().map_or(t_t, |n| n.1);
    let cal = solve(&tpose, npose.as_ref().map(|n| &n.0), t, arms, settings)?;
    Ok(Timeline::fixed(cal))
}

/// The calibrations a live session made, replayed from its events: a T-pose (with the N-pose
/// that follows it, if any) starts a calibration; a heading reset re-solves the headings of
/// the one in force. `None` if the session recorded no calibration.
pub fn from_events(
    rows: &[SampleRow],
    events: &[TimedEvent],
    arms: Arms,
    settings: &Settings,
) -> Result<Option<Timeline>, RecordingError> {
    let mut entries: Vec<(f64, Calibration)> = Vec::new();
    let mut pending: Option<(BodyCapture, f64)> = None;
    for ev in events {
        let (pose_name, reset) = match &ev.event {
            SessionEvent::Calibration { pose, .. } => (pose, false),
            SessionEvent::HeadingReset { pose } => (pose, true),
            _ => continue,
        };
        let pose: Pose = pose_name.parse().map_err(|e| RecordingError::Calibration {
            pose: pose_name.clone(),
            t_s: ev.t,
            reason: format!("{e}"),
            moved: None,
        })?;
        let cap = capture_at(rows, pose, ev.t, arms, settings)?;
        if let Some((t, t_at)) = pending.take() {
            let n = (!reset && pose == Pose::NPose).then_some(&cap);
            entries.push((t_at, solve(&t, n, ev.t, arms, settings)?));
            if n.is_some() {
                continue;
            }
        }
        match (reset, pose) {
            (false, Pose::TPose) => pending = Some((cap, ev.t)),
            (false, Pose::NPose) => return Err(calib_err(pose, ev.t, "N-pose without a T-pose")),
            (true, _) => match entries.last() {
                Some((_, cur)) => {
                    let next = cur
                        .heading_reset(&cap)
                        .map_err(|e| calib_err(pose, ev.t, e))?;
                    entries.push((ev.t, next));
                }
                None => return Err(calib_err(pose, ev.t, "heading reset before a calibration")),
            },
        }
    }
    if let Some((t, t_at)) = pending {
        entries.push((t_at, solve(&t, None, t_at, arms, settings)?));
    }
    let entries = entries.into_iter().map(|(t, c)| (t, Some(c))).collect();
    Ok(Some(Timeline::from_entries(entries)).filter(|t| !t.is_empty()))
}
