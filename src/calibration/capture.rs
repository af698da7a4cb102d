//! Pose capture: sign-consistent window averages and the stillness check.
//!
//! Owns turning a window of raw sensor quaternions into one orientation per sensor, or a typed
//! reason why the window is unusable. Knows nothing about where samples come from.

use glam::{DQuat, DVec4};

use super::body::{BodyCapture, SensorCapture};
use crate::calibration::Pose;
use crate::kinematics::{BodySegment, Segment, rotation_angle};

/// Re-alignment passes of the average: each pass flips samples to the hemisphere of the
/// current mean, so one sample of the "wrong" sign at the start cannot bias the result.
const AVERAGE_PASSES: usize = 3;

/// Below this length a quaternion sum has no direction (samples cancel): no average.
const MIN_SUM_NORM: f64 = 1e-9;

/// One captured pose: the mean raw quaternion of each sensor, in [`Segment::ALL`] order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseCapture {
    /// Which pose the subject held.
    pub pose: Pose,
    /// Sign-consistent mean of each sensor's quaternions (unit, w ≥ 0).
    pub mean: [DQuat; 3],
    /// Largest angle of a short running mean from its sensor's window mean (degrees); see
    /// [`SPREAD_SMOOTHING_SAMPLES`].
    pub spread_deg: [f64; 3],
    /// Number of samples averaged per sensor.
    pub samples: [usize; 3],
}

/// Why a window could not be used as a pose capture.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CaptureError {
    /// A sensor has no samples in the window.
    #[error("no {segment} samples in the window")]
    Empty {
        /// The silent sensor.
        segment: BodySegment,
    },
    /// A sensor's samples are not finite unit-able quaternions, or cancel out.
    #[error("{segment} samples have no average (invalid or opposed quaternions)")]
    Invalid {
        /// The sensor with bad data.
        segment: BodySegment,
    },
    /// A sensor moved during the window.
    #[error("{segment} moving: orientation spread {spread_deg:.1}° > {threshold_deg:.1}°")]
    Moving {
        /// The sensor that moved most.
        segment: BodySegment,
        /// Its spread: the largest angle of a short running mean from the window mean (degrees).
        spread_deg: f64,
        /// The threshold it exceeded (degrees).
        threshold_deg: f64,
        /// Index (within that sensor's samples) of the middle of the run furthest from the mean.
        worst_sample: usize,
    },
}

/// Sign-consistent average of unit quaternions (chordal L2 mean, re-aligned to the mean each
/// pass). `None` for an empty slice, non-finite input, or samples that cancel out.
pub fn average_orientation(samples: &[DQuat]) -> Option<DQuat> {
    let mut mean = *samples.first()?;
    for _ in 0..AVERAGE_PASSES {
        let sum = samples.iter().fold(DVec4::ZERO, |acc, q| {
            let v = DVec4::from(*q);
            if q.dot(mean) < 0.0 { acc - v } else { acc + v }
        });
        let norm = sum.length();
        if !norm.is_finite() || norm < MIN_SUM_NORM {
            return None;
        }
        mean = DQuat::from_vec4(sum / norm);
    }
    Some(if mean.w < 0.0 { -mean } else { mean })
}

/// Samples in the running mean whose distance from the window mean is the spread: 5 samples
/// (50 ms at 100 Hz) cut white noise by √5 while a real movement passes through unchanged.
pub const SPREAD_SMOOTHING_SAMPLES: usize = 5;

/// A window holds at least this many running-mean lengths, so sparse data (e.g. 10 Hz) is
/// judged on (nearly) raw samples rather than on one all-window mean.
const RUNS_PER_WINDOW: usize = 8;

/// Spread (degrees): the largest angle between `mean` and a running mean of
/// [`SPREAD_SMOOTHING_SAMPLES`] consecutive samples (fewer in windows shorter than
/// [`RUNS_PER_WINDOW`] runs), and the index of the middle sample of the worst run.
fn spread_from(mean: DQuat, samples: &[DQuat]) -> (f64, usize) {
    let aligned: Vec<DVec4> = samples
        .iter()
        .map(|q| {
            if q.dot(mean) < 0.0 {
                -DVec4::from(*q)
            } else {
                DVec4::from(*q)
            }
        })
        .collect();
    // Short windows get a shorter run (down to raw samples), so motion stays visible.
    let k = (aligned.len() / RUNS_PER_WINDOW).clamp(1, SPREAD_SMOOTHING_SAMPLES);
    let mut sum: DVec4 = aligned[..k.min(aligned.len())].iter().sum();
    let mut worst = (0.0, k / 2);
    for start in 0..=aligned.len().saturating_sub(k) {
        if start > 0 {
            sum += aligned[start + k - 1] - aligned[start - 1];
        }
        let run = DQuat::from_vec4(sum.normalize_or_zero());
        let angle = rotation_angle(mean, run).to_degrees();
        if angle > worst.0 || angle.is_nan() {
            worst = (angle, start + k / 2);
        }
    }
    worst
}

impl CaptureError {
    /// The sensor it is about.
    pub fn segment(&self) -> BodySegment {
        match self {
            CaptureError::Empty { segment }
            | CaptureError::Invalid { segment }
            | CaptureError::Moving { segment, .. } => *segment,
        }
    }
}

/// Capture `pose` from each sensor's window samples. Fails on an empty window, invalid data,
/// or when any sensor's spread exceeds `threshold_deg` (the sensor that moved most is named).
pub fn capture_body(
    pose: Pose,
    samples: &[(BodySegment, &[DQuat])],
    threshold_deg: f64,
) -> Result<BodyCapture, CaptureError> {
    let mut sensors = Vec::with_capacity(samples.len());
    let mut worst = Vec::with_capacity(samples.len());
    for &(segment, window) in samples {
        if window.is_empty() {
            return Err(CaptureError::Empty { segment });
        }
        let mean = average_orientation(window).ok_or(CaptureError::Invalid { segment })?;
        let (spread_deg, worst_sample) = spread_from(mean, window);
        worst.push(worst_sample);
        sensors.push(SensorCapture {
            segment,
            mean,
            spread_deg,
            samples: window.len(),
        });
    }
    let moving = sensors
        .iter()
        .zip(&worst)
        .filter(|(s, _)| s.spread_deg.is_nan() || s.spread_deg > threshold_deg)
        .max_by(|a, b| a.0.spread_deg.total_cmp(&b.0.spread_deg));
    if let Some((s, &worst_sample)) = moving {
        return Err(CaptureError::Moving {
            segment: s.segment,
            spread_deg: s.spread_deg,
            threshold_deg,
            worst_sample,
        });
    }
    Ok(BodyCapture { pose, sensors })
}

/// Capture `pose` from one arm's three sensors' window samples (in [`Segment::ALL`] order;
/// see [`capture_body`]); errors name the segments without a side.
pub fn capture_pose(
    pose: Pose,
    samples: [&[DQuat]; 3],
    threshold_deg: f64,
) -> Result<PoseCapture, CaptureError> {
    let named: Vec<(BodySegment, &[DQuat])> = Segment::ALL
        .into_iter()
        .map(|s| (BodySegment::unsided(s), samples[s.index()]))
        .collect();
    let body = capture_body(pose, &named, threshold_deg)?;
    let at = |i: usize| body.sensors[i];
    Ok(PoseCapture {
        pose,
        mean: [0, 1, 2].map(|i| at(i).mean),
        spread_deg: [0, 1, 2].map(|i| at(i).spread_deg),
        samples: [0, 1, 2].map(|i| at(i).samples),
    })
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;

    fn jitter(base: DQuat, n: usize, amp_deg: f64) -> Vec<DQuat> {
        (0..n)
            .map(|i| {
                // Pairs of opposite rotations about varying axes: zero-mean jitter.
                let phase = (i / 2) as f64 * 2.399;
                let axis = DVec3::new(phase.cos(), phase.sin(), (phase * 0.7).cos()).normalize();
                let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                let q = base * DQuat::from_axis_angle(axis, sign * amp_deg.to_radians());
                if i % 3 == 0 { -q } else { q }
            })
            .collect()
    }

    #[test]
    fn average_ignores_sign_flips() {
        let base = DQuat::from_axis_angle(DVec3::new(1.0, -2.0, 0.5).normalize(), 2.0);
        let samples = jitter(base, 40, 0.5);
        let mean = average_orientation(&samples).expect("mean");
        assert!(rotation_angle(mean, base).to_degrees() < 0.01);
    }

    #[test]
    fn still_window_is_accepted_and_moving_sensor_is_named() {
        let still = jitter(DQuat::IDENTITY, 50, 0.5);
        let moving: Vec<DQuat> = (0..50)
            .map(|i| DQuat::from_rotation_y((i as f64 * 0.4).to_radians()))
            .collect();
        let ok = capture_pose(Pose::TPose, [&still, &still, &still], 5.0).expect("still");
        assert!(ok.spread_deg.iter().all(|s| *s < 1.0));
        assert_eq!(ok.samples, [50, 50, 50]);
        let err = capture_pose(Pose::TPose, [&still, &still, &moving], 5.0);
        match err {
            Err(CaptureError::Moving {
                segment,
                spread_deg,
                ..
            }) => {
                assert_eq!(segment, BodySegment::unsided(Segment::Forearm));
                assert!(spread_deg > 9.0 && spread_deg < 11.0, "{spread_deg}");
            }
            other => panic!("expected Moving, got {other:?}"),
        }
    }

    #[test]
    fn sparse_windows_still_detect_motion() {
        let still = jitter(DQuat::IDENTITY, 6, 0.1);
        let moving: Vec<DQuat> = (0..6)
            .map(|i| DQuat::from_rotation_y((i as f64 * 3.0).to_radians()))
            .collect();
        let err = capture_pose(Pose::TPose, [&still, &moving, &still], 5.0);
        assert!(matches!(
            err,
            Err(CaptureError::Moving { segment, .. }) if segment.segment == Segment::UpperArm
        ));
    }

    #[test]
    fn empty_and_invalid_windows_are_typed_errors() {
        let still = jitter(DQuat::IDENTITY, 5, 0.1);
        let err = capture_pose(Pose::NPose, [&still, &[], &still], 5.0);
        assert_eq!(
            err,
            Err(CaptureError::Empty {
                segment: BodySegment::unsided(Segment::UpperArm)
            })
        );
        let nan = [DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0)];
        let err = capture_pose(Pose::TPose, [&nan, &still, &still], 5.0);
        assert_eq!(
            err,
            Err(CaptureError::Invalid {
                segment: BodySegment::TORSO
            })
        );
    }
}
