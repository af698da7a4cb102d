//! Guided calibration: the pure, time-injected state machine behind the monitor's `c`, `t`,
//! `h` and `u` keys. Owns the countdown → capture → solve sequence and the undo stack of
//! calibrations; takes samples and the current time from its caller, never reads a clock.

use glam::DQuat;

use crate::calibration::{
    BodyCapture, Calibration, CaptureError, Pose, Settings, capture_body, solve_body_tpose,
    solve_body_tpose_npose,
};
use crate::kinematics::{Arms, BodySegment};

/// Timing of the guided sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuidedSettings {
    /// Countdown before each capture, giving the subject time to get into the pose (s).
    pub countdown_s: f64,
    /// Length of one capture window (s); every sensor must be still for all of it.
    pub capture_s: f64,
    /// Give up on a pose after this long without one still window (s).
    pub timeout_s: f64,
    /// The pose held for a heading reset.
    pub heading_reset_pose: Pose,
}

impl GuidedSettings {
    /// 3 s countdown, 0.5 s window (the ±0.25 s of [`Settings::DEFAULT`]), 15 s timeout,
    /// heading reset from the T-pose.
    pub const DEFAULT: GuidedSettings = GuidedSettings {
        countdown_s: 3.0,
        capture_s: 2.0 * Settings::DEFAULT.window_half_s,
        timeout_s: 15.0,
        heading_reset_pose: Pose::TPose,
    };
}

impl Default for GuidedSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Which guided sequence is running.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GuidedKind {
    /// T-pose then N-pose (`c`).
    Full,
    /// T-pose only (`t`).
    TPoseOnly,
    /// Re-solve headings from one pose, keeping the mountings (`h`).
    HeadingReset,
}

/// What the UI shows.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    /// Nothing running.
    Idle,
    /// "Hold POSE" with a countdown.
    Countdown {
        /// The pose to get into.
        pose: Pose,
        /// Seconds left.
        remaining_s: f64,
    },
    /// Capturing; `rejection` says who moved in the last window (which is being retried).
    Capturing {
        /// The pose being held.
        pose: Pose,
        /// Fraction of the current window done, 0..1.
        progress: f64,
        /// Why the previous window was rejected, if it was.
        rejection: Option<CaptureError>,
    },
    /// Finished; the new calibration is current.
    Done(Box<Calibration>),
    /// Gave up, with the reason.
    Failed(String),
}

impl Phase {
    /// What the subject is asked to do now (`Get into the T-pose: 2 s`), while a capture runs.
    pub fn prompt(&self) -> Option<String> {
        match self {
            Phase::Countdown { pose, remaining_s } => Some(format!(
                "Get into the {}: {remaining_s:.0} s",
                pose_label(*pose)
            )),
            Phase::Capturing { pose, .. } => Some(format!("Hold the {} still", pose_label(*pose))),
            _ => None,
        }
    }
}

/// How a pose is named to the operator.
pub fn pose_label(pose: Pose) -> &'static str {
    match pose {
        Pose::TPose => "T-pose",
        Pose::NPose => "N-pose",
    }
}

/// The result of a finished sequence, returned once by [`GuidedCalibration::tick`].
#[derive(Debug, Clone, PartialEq)]
pub enum GuidedOutcome {
    /// A new calibration is current (with its quality report).
    Calibrated(Box<Calibration>),
    /// The sequence failed; the reason.
    Failed(String),
}

/// Capture in progress: samples since `window_start_s`.
#[derive(Debug, Clone)]
struct Capturing {
    pose: Pose,
    window_start_s: f64,
    first_start_s: f64,
    /// Every segment of the body with its window's samples.
    samples: Vec<(BodySegment, Vec<DQuat>)>,
    rejection: Option<CaptureError>,
    /// Windows in a row in which the same sensor sent nothing.
    silent_windows: u32,
}

/// Windows in a row without one sample of a sensor after which the pose is given up: a sensor
/// that is mapped but never streams will not start within the timeout either.
pub const SILENT_WINDOWS_TO_FAIL: u32 = 3;

#[derive(Debug, Clone)]
enum Step {
    Idle,
    Countdown { pose: Pose, until_s: f64 },
    Capturing(Box<Capturing>),
    Done(Box<Calibration>),
    Failed(String),
}

/// The guided calibration state machine, owning the current calibration and its undo stack.
/// Every pose is captured from every sensor of the body at once (both arms out, both down).
#[derive(Debug, Clone)]
pub struct GuidedCalibration {
    arms: Arms,
    settings: Settings,
    timing: GuidedSettings,
    kind: GuidedKind,
    step: Step,
    now_s: f64,
    tpose: Option<BodyCapture>,
    current: Option<Calibration>,
    undo_stack: Vec<Option<Calibration>>,
    /// The sensor that sent nothing, when that failed the last pose.
    silent: Option<BodySegment>,
}

impl GuidedCalibration {
    /// An idle machine with no calibration, for a body with `arms`.
    pub fn new(arms: Arms, settings: Settings, timing: GuidedSettings) -> Self {
        GuidedCalibration {
            arms,
            settings,
            timing,
            kind: GuidedKind::Full,
            step: Step::Idle,
            now_s: 0.0,
            tpose: None,
            current: None,
            undo_stack: Vec::new(),
            silent: None,
        }
    }

    /// Start the T-pose + N-pose sequence (`c`).
    pub fn start(&mut self, now_s: f64) {
        self.begin(GuidedKind::Full, Pose::TPose, now_s);
    }

    /// Start the T-pose-only sequence (`t`).
    pub fn start_tpose_only(&mut self, now_s: f64) {
        self.begin(GuidedKind::TPoseOnly, Pose::TPose, now_s);
    }

    /// Start a heading reset (`h`); fails at once when there is no calibration to reset.
    pub fn start_heading_reset(&mut self, now_s: f64) {
        if self.current.is_none() {
            self.now_s = now_s;
            self.step = Step::Failed("heading reset needs a calibration first (c or t)".into());
            return;
        }
        self.begin(
            GuidedKind::HeadingReset,
            self.timing.heading_reset_pose,
            now_s,
        );
    }

    fn begin(&mut self, kind: GuidedKind, pose: Pose, now_s: f64) {
        self.kind = kind;
        self.now_s = now_s;
        self.tpose = None;
        self.step = Step::Countdown {
            pose,
            until_s: now_s + self.timing.countdown_s,
        };
    }

    /// Abandon any sequence (or dismiss a finished one); the current calibration is kept.
    pub fn cancel(&mut self) {
        self.step = Step::Idle;
        self.tpose = None;
    }

    /// Feed one sensor sample of `segment` (resolved to its arm; every sample may be pushed,
    /// only capture windows keep them, and only of the body's segments).
    pub fn push(&mut self, now_s: f64, segment: BodySegment, q: DQuat) {
        if let Step::Capturing(c) = &mut self.step
            && now_s >= c.window_start_s
            && q.is_finite()
            && let Some((_, v)) = c.samples.iter_mut().find(|(s, _)| *s == segment)
        {
            v.push(q);
        }
    }

    /// An empty window for every segment of the body.
    fn empty_window(&self) -> Vec<(BodySegment, Vec<DQuat>)> {
        self.arms
            .segments()
            .into_iter()
            .map(|s| (s, Vec::new()))
            .collect()
    }

    /// Advance time; returns the outcome once, when a sequence finishes.
    pub fn tick(&mut self, now_s: f64) -> Option<GuidedOutcome> {
        self.now_s = now_s;
        match &mut self.step {
            Step::Countdown { pose, until_s } if now_s >= *until_s => {
                let pose = *pose;
                let samples = self.empty_window();
                self.step = Step::Capturing(Box::new(Capturing {
                    pose,
                    window_start_s: now_s,
                    first_start_s: now_s,
                    samples,
                    rejection: None,
                    silent_windows: 0,
                }));
                None
            }
            Step::Capturing(c) if now_s - c.window_start_s >= self.timing.capture_s => {
                let samples: Vec<(BodySegment, &[DQuat])> =
                    c.samples.iter().map(|(s, v)| (*s, v.as_slice())).collect();
                match capture_body(c.pose, &samples, self.settings.stillness_threshold_deg) {
                    Ok(capture) => self.captured(capture, now_s),
                    Err(e) if now_s - c.first_start_s >= self.timing.timeout_s => {
                        let reason = format!(
                            "no still {} within {:.0} s: {e}",
                            c.pose, self.timing.timeout_s
                        );
                        self.fail(reason)
                    }
                    Err(CaptureError::Empty { segment })
                        if silent_again(c, segment) >= SILENT_WINDOWS_TO_FAIL =>
                    {
                        self.silent = Some(segment);
                        let reason = format!(
                            "the {segment} sensor sends nothing (no sample in {SILENT_WINDOWS_TO_FAIL} \
                             windows of the {}): check that it is connected and that the sensor map \
                             gives its id",
                            c.pose
                        );
                        self.fail(reason)
                    }
                    Err(e) => {
                        if !matches!(e, CaptureError::Empty { .. }) {
                            c.silent_windows = 0;
                        }
                        c.rejection = Some(e);
                        c.window_start_s = now_s;
                        for (_, v) in &mut c.samples {
                            v.clear();
                        }
                        None
                    }
                }
            }
            _ => None,
        }
    }

    /// A pose was captured: move on to the next pose, or solve.
    fn captured(&mut self, capture: BodyCapture, now_s: f64) -> Option<GuidedOutcome> {
        let sides = self.arms.sides();
        let solved = match (self.kind, capture.pose, self.tpose.take()) {
            (GuidedKind::Full, Pose::TPose, _) => {
                self.tpose = Some(capture);
                self.step = Step::Countdown {
                    pose: Pose::NPose,
                    until_s: now_s + self.timing.countdown_s,
                };
                return None;
            }
            (GuidedKind::Full, _, Some(t)) => {
                solve_body_tpose_npose(&t, &capture, sides, &self.settings)
            }
            (GuidedKind::TPoseOnly, _, _) => solve_body_tpose(&capture, sides, &self.settings),
            (GuidedKind::HeadingReset, _, _) => match &self.current {
                Some(current) => current.heading_reset(&capture),
                None => return self.fail("heading reset needs a calibration first".into()),
            },
            (GuidedKind::Full, _, None) => {
                return self.fail("N-pose captured before T-pose".into());
            }
        };
        match solved {
            Ok(calibration) => {
                let done = Box::new(calibration.clone());
                self.adopt(Some(calibration));
                self.step = Step::Done(done.clone());
                Some(GuidedOutcome::Calibrated(done))
            }
            Err(e) => self.fail(e.to_string()),
        }
    }

    /// The sensor whose silence failed the last pose (once: it is taken).
    pub fn take_silent_sensor(&mut self) -> Option<BodySegment> {
        self.silent.take()
    }

    /// Name the silent sensor's id in the failure shown (the machine knows segments, not ids).
    pub fn name_silent_sensor(&mut self, segment: BodySegment, id: u8) {
        if let Step::Failed(reason) = &mut self.step {
            *reason = reason.replacen(
                &format!("the {segment} sensor "),
                &format!("the {segment} sensor (id {id}) "),
                1,
            );
        }
    }

    fn fail(&mut self, reason: String) -> Option<GuidedOutcome> {
        self.step = Step::Failed(reason.clone());
        self.tpose = None;
        Some(GuidedOutcome::Failed(reason))
    }

    /// Make `calibration` current (e.g. one loaded from a session); the previous one can be
    /// restored with [`GuidedCalibration::undo`].
    pub fn adopt(&mut self, calibration: Option<Calibration>) {
        self.undo_stack
            .push(std::mem::replace(&mut self.current, calibration));
    }

    /// Restore the calibration before the current one (`u`). False when there is nothing to undo.
    pub fn undo(&mut self) -> bool {
        match self.undo_stack.pop() {
            Some(previous) => {
                self.current = previous;
                true
            }
            None => false,
        }
    }

    /// Number of calibrations that [`GuidedCalibration::undo`] can step back through.
    pub fn undo_depth(&self) -> usize {
        self.undo_stack.len()
    }

    /// The calibration in force, if any.
    pub fn current(&self) -> Option<&Calibration> {
        self.current.as_ref()
    }

    /// The calibration in force, to add what later checks find to its quality reports.
    pub fn current_mut(&mut self) -> Option<&mut Calibration> {
        self.current.as_mut()
    }

    /// The running sequence's kind (meaningful when not idle).
    pub fn kind(&self) -> GuidedKind {
        self.kind
    }

    /// What to show, as of the last `tick`/`start`.
    pub fn phase(&self) -> Phase {
        match &self.step {
            Step::Idle => Phase::Idle,
            Step::Countdown { pose, until_s } => Phase::Countdown {
                pose: *pose,
                remaining_s: (until_s - self.now_s).max(0.0),
            },
            Step::Capturing(c) => Phase::Capturing {
                pose: c.pose,
                progress: ((self.now_s - c.window_start_s) / self.timing.capture_s).clamp(0.0, 1.0),
                rejection: c.rejection.clone(),
            },
            Step::Done(q) => Phase::Done(q.clone()),
            Step::Failed(reason) => Phase::Failed(reason.clone()),
        }
    }
}

/// Count one more window in which `segment` sent nothing (a different silent sensor starts the
/// count again); the windows in a row so far.
fn silent_again(c: &mut Capturing, segment: BodySegment) -> u32 {
    let same = matches!(&c.rejection, Some(CaptureError::Empty { segment: s }) if *s == segment);
    c.silent_windows = if same { c.silent_windows + 1 } else { 1 };
    c.silent_windows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{Segment, Side, earth_from_body};

    const DT_S: f64 = 0.01;

    /// Raw quaternions of a subject facing heading 0 with identity mountings, in `pose`.
    fn raw(pose: Pose, wobble_rad: f64) -> [DQuat; 3] {
        let g = pose.orientations(Side::Right).as_array();
        g.map(|g| earth_from_body(0.3) * g * DQuat::from_rotation_y(wobble_rad))
    }

    /// Run the machine from `t0` to `t1`, feeding `pose` (moving `moving` if given).
    fn run(
        m: &mut GuidedCalibration,
        t0: f64,
        t1: f64,
        pose: Pose,
        moving: Option<Segment>,
    ) -> Option<GuidedOutcome> {
        let mut t = t0;
        while t < t1 {
            for s in Segment::ALL {
                let wobble = if moving == Some(s) {
                    (t * 20.0).sin() * 0.3
                } else {
                    0.0
                };
                let seg = BodySegment::unsided(s);
                m.push(t, seg, raw(pose, wobble)[s.index()]);
            }
            if let Some(outcome) = m.tick(t) {
                return Some(outcome);
            }
            t += DT_S;
        }
        None
    }

    fn machine() -> GuidedCalibration {
        GuidedCalibration::new(Arms::Right, Settings::DEFAULT, GuidedSettings::DEFAULT)
    }

    #[test]
    fn countdown_counts_down_then_captures() {
        let mut m = machine();
        assert_eq!(m.phase(), Phase::Idle);
        m.start(10.0);
        m.tick(11.0);
        match m.phase() {
            Phase::Countdown { pose, remaining_s } => {
                assert_eq!(pose, Pose::TPose);
                assert!((remaining_s - 2.0).abs() < 1e-9);
            }
            other => panic!("{other:?}"),
        }
        m.tick(13.0);
        assert!(matches!(
            m.phase(),
            Phase::Capturing {
                pose: Pose::TPose,
                rejection: None,
                ..
            }
        ));
        m.tick(13.25);
        match m.phase() {
            Phase::Capturing { progress, .. } => assert!((progress - 0.5).abs() < 1e-9),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn full_sequence_calibrates_and_undo_restores() {
        let mut m = machine();
        m.start(0.0);
        assert_eq!(run(&mut m, 0.0, 3.6, Pose::TPose, None), None);
        assert!(matches!(
            m.phase(),
            Phase::Countdown {
                pose: Pose::NPose,
                ..
            }
        ));
        let outcome = run(&mut m, 3.6, 8.0, Pose::NPose, None);
        assert!(
            matches!(outcome, Some(GuidedOutcome::Calibrated(_))),
            "{outcome:?}"
        );
        assert!(matches!(m.phase(), Phase::Done(_)));
        let cal = m.current().expect("calibrated").clone();
        assert!((cal.primary().heading_rad[1] - 0.3).abs() < 1e-6);
        assert_eq!(m.undo_depth(), 1);
        assert!(m.undo());
        assert!(m.current().is_none());
        assert!(!m.undo());
    }

    #[test]
    fn moving_sensor_is_named_and_retried_until_still() {
        let mut m = machine();
        m.start_tpose_only(0.0);
        run(&mut m, 0.0, 3.8, Pose::TPose, Some(Segment::Forearm));
        match m.phase() {
            Phase::Capturing {
                rejection: Some(CaptureError::Moving { segment, .. }),
                ..
            } => assert_eq!(segment, BodySegment::unsided(Segment::Forearm)),
            other => panic!("{other:?}"),
        }
        assert!(m.current().is_none());
        let outcome = run(&mut m, 3.8, 5.0, Pose::TPose, None);
        assert!(
            matches!(outcome, Some(GuidedOutcome::Calibrated(_))),
            "{outcome:?}"
        );
    }

    #[test]
    fn keeps_failing_while_moving_then_times_out() {
        let mut m = machine();
        m.start(0.0);
        let outcome = run(&mut m, 0.0, 30.0, Pose::TPose, Some(Segment::UpperArm));
        match outcome {
            Some(GuidedOutcome::Failed(reason)) => {
                assert!(reason.contains("upper_arm"), "{reason}")
            }
            other => panic!("{other:?}"),
        }
    }

    /// A mapped sensor that never streams: the pose is given up after a few windows (not after
    /// the whole timeout, nor never), naming the silent sensor.
    #[test]
    fn a_sensor_that_sends_nothing_fails_the_pose_after_a_few_windows_naming_it() {
        let mut m = machine();
        m.start(0.0);
        let mut t = 0.0;
        let outcome = loop {
            assert!(t < GuidedSettings::DEFAULT.timeout_s, "never gave up");
            for s in [Segment::Torso, Segment::UpperArm] {
                m.push(t, BodySegment::unsided(s), raw(Pose::TPose, 0.0)[s.index()]);
            }
            if let Some(o) = m.tick(t) {
                break o;
            }
            t += DT_S;
        };
        let GuidedOutcome::Failed(reason) = outcome else {
            panic!("{outcome:?}")
        };
        assert!(reason.contains("forearm sensor sends nothing"), "{reason}");
        let windows = f64::from(SILENT_WINDOWS_TO_FAIL) * GuidedSettings::DEFAULT.capture_s;
        let countdown = GuidedSettings::DEFAULT.countdown_s;
        assert!(t < countdown + windows + 0.1, "gave up at {t} s");
        assert!(t >= countdown + windows - 0.1, "gave up early at {t} s");
    }

    #[test]
    fn cancel_returns_to_idle_and_keeps_calibration() {
        let mut m = machine();
        m.start_tpose_only(0.0);
        run(&mut m, 0.0, 4.0, Pose::TPose, None);
        assert!(m.current().is_some());
        m.start(5.0);
        run(&mut m, 5.0, 8.2, Pose::TPose, None);
        m.cancel();
        assert_eq!(m.phase(), Phase::Idle);
        assert_eq!(run(&mut m, 8.2, 20.0, Pose::NPose, None), None);
        assert!(m.current().is_some());
        assert_eq!(m.undo_depth(), 1);
    }

    #[test]
    fn heading_reset_needs_a_calibration_and_keeps_mountings() {
        let mut m = machine();
        m.start_heading_reset(0.0);
        assert!(matches!(m.phase(), Phase::Failed(_)));
        m.start_tpose_only(1.0);
        run(&mut m, 1.0, 5.0, Pose::TPose, None);
        let before = m.current().expect("calibrated").clone();
        m.start_heading_reset(6.0);
        let outcome = run(&mut m, 6.0, 10.0, Pose::TPose, None);
        assert!(
            matches!(outcome, Some(GuidedOutcome::Calibrated(_))),
            "{outcome:?}"
        );
        let after = m.current().expect("reset");
        assert_eq!(after.primary().mounting, before.primary().mounting);
        assert_eq!(m.undo_depth(), 2);
    }
}
