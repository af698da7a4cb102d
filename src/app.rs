//! The monitor's state model: what the screen shows, and how actions change it.
//!
//! Owns the view model (plain data the UI renders from `&App`), view state (view, orbit,
//! overlays, freeze) and the dispatch of user [`Action`]s. Domain processing happens in the
//! session engine; this module turns the engine's one status ([`crate::engine::status`]) into
//! view structs once per frame. Must not touch the terminal or do I/O.

use std::collections::VecDeque;

use glam::DVec3;

use crate::keymap::Action;

mod boards;
mod refresh;
mod setup;

pub use setup::{AbsentView, IdentifiedView, SETUP_WARNING_SHOWN_S, SetupOverlay, SetupView};

pub use boards::{BoardRow, BoardsView};
pub use refresh::UNMAPPED;

/// How long the joint-angle history chart reaches back, s.
pub const HISTORY_S: f64 = 10.0;

/// The stick-figure projection.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum View {
    /// Looking at the subject's front (screen right = subject's left).
    #[default]
    Front,
    /// Looking at the subject's right side (screen right = anterior).
    Side,
    /// From above (screen up = anterior).
    Top,
    /// Free orbit with the arrow keys.
    Orbit,
}

impl View {
    /// The next view in the `v` cycle.
    pub fn next(self) -> View {
        match self {
            View::Front => View::Side,
            View::Side => View::Top,
            View::Top => View::Orbit,
            View::Orbit => View::Front,
        }
    }

    /// Name shown in the pane title.
    pub fn name(self) -> &'static str {
        match self {
            View::Front => "front",
            View::Side => "side",
            View::Top => "top",
            View::Orbit => "3D",
        }
    }
}

pub use crate::acquisition::health::SensorState;

/// One row of the sensor-health pane.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SensorView {
    /// Segment name (`torso`, `upper_arm`, `forearm`).
    pub segment: String,
    /// Device sensor id.
    pub id: u8,
    /// State.
    pub state: SensorState,
    /// Measured rate, Hz.
    pub rate_hz: f64,
    /// Nominal rate, Hz (from HELLO or config), 0 if unknown.
    pub nominal_rate_hz: f64,
    /// Samples received.
    pub samples: u64,
    /// Samples lost (sequence gaps).
    pub lost: u64,
    /// Invalid samples (NaN, zero, far from unit).
    pub invalid: u64,
    /// | ‖q‖ − 1 | of the latest quaternion.
    pub norm_error: f64,
    /// Age of the latest sample, ms (None if never).
    pub age_ms: Option<f64>,
    /// Latest quaternion w, x, y, z (as used by kinematics); `None` before the first.
    pub quat_wxyz: Option<[f64; 4]>,
    /// Seconds since this sensor was last calibrated.
    pub calibrated_ago_s: Option<f64>,
    /// Where the board is wired (armcap firmware's HELLO), e.g. `Wire ch0`.
    pub slot: Option<String>,
}

/// One row of the filter-status pane.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FilterView {
    /// Segment name.
    pub segment: String,
    /// `board DMP`, `host 6D` or `host 9D`.
    pub source: String,
    /// `initialising`, `converged`, `settling`, …
    pub state: String,
    /// At rest.
    pub at_rest: bool,
    /// Gyro bias estimate, °/s (host fusion only).
    pub gyro_bias_dps: Option<[f64; 3]>,
    /// Accelerometer rejected, with its error in degrees.
    pub accel_rejected: Option<f64>,
    /// Magnetometer: field norm µT and dip ° (host 9D only), and whether disturbed.
    pub mag: Option<(f64, f64, bool)>,
    /// The filter has not accepted a reference field yet (it needs some motion first).
    pub mag_acquiring: bool,
    /// Estimated heading drift since the last heading reset, degrees.
    pub heading_drift_deg: Option<f64>,
}

/// The heading correction, as the filter pane's bottom line and the header show it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HeadingView {
    /// `both`, `elbow`, `shoulder` or `off` (empty before the first refresh).
    pub mode: String,
    /// The elbow filter, while it runs (elbow mode, a calibration in force).
    pub elbow: Option<ElbowView>,
    /// The shoulder's heading (its filter, or the drift bound), while a calibration with
    /// independent headings is in force.
    pub shoulder: Option<ShoulderView>,
}

/// The elbow heading filter's figures.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ElbowView {
    /// Forearm heading offset δ applied, degrees.
    pub offset_deg: f64,
    /// Its standard deviation, degrees.
    pub sigma_deg: f64,
    /// Relative drift rate of the two sensors, °/min.
    pub drift_rate_deg_per_min: f64,
    /// The uncertainty is high: the arm should move (bend the elbow, turn the forearm).
    pub needs_motion: bool,
}

/// The shoulder's heading figures.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ShoulderView {
    /// How far the torso/upper-arm heading may have drifted by now, degrees (plane and
    /// rotation).
    pub bound_deg: f64,
    /// A heading reset (`h`) is due.
    pub reset_due: bool,
    /// The shoulder filter, when its correction is on.
    pub filter: Option<ShoulderFilterView>,
}

/// The shoulder heading filter's figures.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ShoulderFilterView {
    /// Upper-arm heading offset δ applied, degrees.
    pub offset_deg: f64,
    /// Its standard deviation, degrees.
    pub sigma_deg: f64,
    /// `tracking`, `needs motion` or `cannot see`.
    pub state: &'static str,
    /// The filter sees the heading (σ within its needs-motion threshold).
    pub tracking: bool,
    /// Updates by the rigid, joint-centre and range-of-motion measurements.
    pub updates: [u64; 3],
    /// The measurement that last moved δ (`rigid`, `centre`, `range_of_motion`).
    pub last: Option<&'static str>,
}

/// One joint angle with its validity and range of motion.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AngleReading {
    /// Current value, degrees.
    pub value_deg: f64,
    /// False where the angle is undefined (e.g. plane at elevation ≈ 0).
    pub valid: bool,
    /// Minimum since the last range-of-motion reset.
    pub min_deg: f64,
    /// Maximum since the last range-of-motion reset.
    pub max_deg: f64,
}

/// Names of the five clinical angles, in [`AnglesView::readings`] order.
pub const ANGLE_NAMES: [&str; 5] = [
    "shoulder plane",
    "shoulder elevation",
    "shoulder rotation",
    "elbow flexion",
    "forearm rotation",
];

/// The joint-angle pane.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AnglesView {
    /// Readings in [`ANGLE_NAMES`] order.
    pub readings: [AngleReading; 5],
    /// ISB Y-X'-Y'' shoulder angles (plane, elevation, rotation) and their validity.
    pub isb_deg: Option<([f64; 3], bool)>,
    /// Upper arm's and forearm's inclination from the vertical (drift-free), degrees.
    pub inclination_deg: Option<[f64; 2]>,
}

impl AnglesView {
    /// Fold new values into the readings, extending the range of motion.
    pub fn update(&mut self, values: [(f64, bool); 5], reset_rom: bool) {
        for (r, (v, valid)) in self.readings.iter_mut().zip(values) {
            let fresh = reset_rom || (r.min_deg == 0.0 && r.max_deg == 0.0 && !r.valid);
            r.value_deg = v;
            r.valid = valid;
            if valid && v.is_finite() {
                r.min_deg = if fresh { v } else { r.min_deg.min(v) };
                r.max_deg = if fresh { v } else { r.max_deg.max(v) };
            }
        }
    }
}

/// Joint positions for the stick figure, metres, world frame (X anterior, Y up, Z right).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FigureView {
    /// Sternum (origin), neck base, shoulder, elbow, wrist.
    pub joints: [DVec3; 5],
}

/// What the screen shows of one tracked arm (a body with both arms has two, right first).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ArmView {
    /// Which arm.
    pub side: crate::kinematics::Side,
    /// Its heading correction.
    pub heading: HeadingView,
    /// Its joint angles, once calibrated.
    pub angles: Option<AnglesView>,
    /// Its elbow flexion history.
    pub elbow_history: History,
    /// Its shoulder elevation history.
    pub elevation_history: History,
    /// Its figure, once calibrated (before: the raw, uncalibrated chain is not drawn).
    pub figure: Option<FigureView>,
    /// Its T-pose reference, drawn as a ghost.
    pub ghost: FigureView,
    /// The simulator's true angles of this arm (simulated source only), in [`ANGLE_NAMES`]
    /// order.
    pub truth: Option<[f64; 5]>,
}

/// The guided calibration as the operator sees it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GuidedView {
    /// Big instruction, e.g. "Hold the T-pose".
    pub title: String,
    /// Detail, e.g. "capturing… keep still" or "upper_arm moving (5.2°)".
    pub detail: String,
    /// Progress 0..1 of the current step.
    pub progress: f64,
}

/// Calibration state for the header and the overlay.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CalibrationView {
    /// When the current calibration was made (monitor time, s), if any.
    pub calibrated_at_s: Option<f64>,
    /// Kind of the current calibration, e.g. "T+N".
    pub kind: String,
    /// One-line quality report of the current calibration.
    pub quality: String,
    /// Warnings the current calibration's solve raised.
    pub warnings: usize,
    /// The calibration in force never saw the arm sensors' headings: `c` is needed, not `h`.
    pub needs_full: bool,
    /// Heading mode (`shared` / `independent`).
    pub heading_mode: String,
    /// A guided calibration in progress.
    pub guided: Option<GuidedView>,
}

/// Link summary for the header.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LinkView {
    /// `connected`, `disconnected`, `connecting`, …
    pub state: String,
    /// Why the link is down (the last disconnect reason), while it is.
    pub reason: Option<String>,
    /// Protocol in use.
    pub protocol: String,
    /// Bytes received.
    pub bytes: u64,
    /// Frames decoded.
    pub frames: u64,
    /// CRC errors.
    pub crc_errors: u64,
    /// Framing errors.
    pub framing_errors: u64,
    /// Parse errors.
    pub parse_errors: u64,
    /// Frames lost on the link.
    pub lost_frames: u64,
    /// Reconnects.
    pub reconnects: u64,
    /// Samples per second over all sensors.
    pub total_rate_hz: f64,
}

/// Recording indicator.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordingView {
    /// Session directory.
    pub dir: String,
    /// Seconds since recording started.
    pub elapsed_s: f64,
    /// Samples dropped because the disk could not keep up.
    pub dropped: u64,
    /// Last write error, shown at once.
    pub error: Option<String>,
}

/// Where a replay's playhead is: what the header shows beside the session's path.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlaybackView {
    /// Playhead, session seconds.
    pub position_s: f64,
    /// Last session time of the recording, s.
    pub end_s: f64,
    /// Speed factor (1 = real time).
    pub speed: f64,
    /// Paused by the operator.
    pub paused: bool,
    /// The playhead has reached the end.
    pub at_end: bool,
}

impl PlaybackView {
    /// The playhead of `clock` at wall time `wall_s`.
    pub fn of(clock: &crate::engine::replay::ReplayClock, wall_s: f64) -> PlaybackView {
        PlaybackView {
            position_s: clock.position(wall_s),
            end_s: clock.span().1,
            speed: clock.speed(),
            paused: clock.is_paused(),
            at_end: clock.at_end(wall_s),
        }
    }
}

/// Time-stamped history of one angle for the chart.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct History {
    /// (monitor time s, degrees), oldest first, at most [`HISTORY_S`] long.
    pub points: VecDeque<(f64, f64)>,
}

impl History {
    /// Append a point and drop those older than [`HISTORY_S`].
    pub fn push(&mut self, t_s: f64, v: f64) {
        if self.points.back().is_some_and(|&(t, _)| t_s - t < 0.02) {
            return; // 50 points/s is plenty for a 10 s chart
        }
        self.points.push_back((t_s, v));
        while self
            .points
            .front()
            .is_some_and(|&(t, _)| t_s - t > HISTORY_S)
        {
            self.points.pop_front();
        }
    }
}

/// Everything the screen shows, plus view state. Rendered from `&App`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct App {
    /// Monitor time (s since start), injected.
    pub now_s: f64,
    /// Where data comes from: `simulator`, a port path, or `replay DIR`.
    pub source: String,
    /// Link summary.
    pub link: LinkView,
    /// One row per configured sensor.
    pub sensors: Vec<SensorView>,
    /// Sensors the device streams that no `[[sensor]]` entry maps (segment `unmapped`), by id.
    pub unmapped: Vec<SensorView>,
    /// Segments no `[[sensor]]` entry maps: no joint angles until all three are.
    pub missing_segments: Vec<String>,
    /// One row per configured sensor.
    pub filters: Vec<FilterView>,
    /// Calibration state.
    pub calibration: CalibrationView,
    /// Every tracked arm (one, or right then left), never empty once made by [`App::new`].
    pub arms: Vec<ArmView>,
    /// Recording, if on.
    pub recording: Option<RecordingView>,
    /// Current projection.
    pub view: View,
    /// Orbit azimuth, degrees (0 = front).
    pub orbit_azimuth_deg: f64,
    /// Orbit elevation, degrees.
    pub orbit_elevation_deg: f64,
    /// Log pane visible below the other panes (screens of at least [`crate::ui::LOG_MIN_ROWS`]).
    pub show_log: bool,
    /// Smaller screens: the log is shown in place of the figure (or of the angles when no
    /// figure fits). `l` flips this and [`App::show_log`] together, so it always does something.
    pub log_swapped: bool,
    /// Replaying a recording (the footer offers the replay keys).
    pub replay: bool,
    /// A replay's playhead (position, speed, paused, end), once it has begun.
    pub playback: Option<PlaybackView>,
    /// `t` was pressed with independent headings: a second `t` calibrates, anything else not.
    pub confirm_tpose: bool,
    /// Help overlay visible.
    pub show_help: bool,
    /// Display frozen (data still flows and is recorded).
    pub frozen: bool,
    /// A transient status message for the footer.
    pub message: Option<String>,
    /// Set when the user asked to quit.
    pub quit: bool,
    /// Reset the range of motion at the next refresh.
    pub reset_rom: bool,
    /// Use colours (false when `NO_COLOR` is set).
    pub color: bool,
    /// Health colour thresholds.
    pub thresholds: crate::config::Thresholds,
    /// Sensor set-up: identify, the guided assignment, the subject profile.
    pub setup: SetupView,
    /// The wireless boards of a multi-board link (empty for a single device).
    pub boards: BoardsView,
}

/// What an action asks the rest of the program to do, beyond changing view state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Request {
    /// Nothing further.
    None,
    /// Pass the action to the processing pipeline (calibration, recording, …).
    Pipeline(Action),
}

impl App {
    /// The first arm (the only one of a one-arm body).
    pub fn arm(&self) -> &ArmView {
        static NONE: std::sync::OnceLock<ArmView> = std::sync::OnceLock::new();
        self.arms
            .first()
            .unwrap_or_else(|| NONE.get_or_init(ArmView::default))
    }

    /// True when both arms are tracked.
    pub fn both_arms(&self) -> bool {
        self.arms.len() > 1
    }

    /// True if drawing `self` would show what drawing `other` showed (the clock aside: whatever
    /// depends on it shows whole seconds and is refreshed by the idle redraw).
    pub fn same_view(&self, other: &App) -> bool {
        let mut o = other.clone();
        o.now_s = self.now_s;
        *self == o
    }

    /// True when a T-pose alone cannot solve this calibration's headings (independent mode).
    pub fn tpose_needs_confirmation(&self) -> bool {
        self.calibration.heading_mode == crate::calibration::HeadingMode::Independent.to_string()
    }

    /// Mapped sensors that are not delivering data (absent, stale or in error).
    pub fn silent_segments(&self) -> Vec<&str> {
        self.sensors
            .iter()
            .filter(|s| !s.state.is_live())
            .map(|s| s.segment.as_str())
            .collect()
    }

    /// True when no mapped sensor delivers data: there is nothing to draw.
    pub fn no_data(&self) -> bool {
        !self.sensors.iter().any(|s| s.state.is_live())
    }

    /// Apply a user action to the view state; returns what else must happen.
    pub fn apply(&mut self, action: Action) -> Request {
        let confirming = std::mem::take(&mut self.confirm_tpose);
        match action {
            Action::StartTPoseCalibration if !confirming && self.tpose_needs_confirmation() => {
                self.confirm_tpose = true;
            }
            Action::Cancel if confirming => {}
            Action::Quit => self.quit = true,
            Action::CycleView => self.view = self.view.next(),
            Action::Orbit {
                azimuth_deg,
                elevation_deg,
            } => {
                self.view = View::Orbit;
                self.orbit_azimuth_deg =
                    (self.orbit_azimuth_deg + f64::from(azimuth_deg)).rem_euclid(360.0);
                self.orbit_elevation_deg =
                    (self.orbit_elevation_deg + f64::from(elevation_deg)).clamp(-90.0, 90.0);
            }
            Action::ToggleLog => {
                self.show_log = !self.show_log;
                self.log_swapped = !self.log_swapped;
            }
            Action::ToggleHelp => self.show_help = !self.show_help,
            Action::ToggleFreeze => self.frozen = !self.frozen,
            Action::Cancel if self.show_help => self.show_help = false,
            Action::ResetRangeOfMotion => self.reset_rom = true,
            other => return Request::Pipeline(other),
        }
        Request::None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_cycle_and_orbit() {
        let mut app = App::default();
        for want in [View::Side, View::Top, View::Orbit, View::Front] {
            app.apply(Action::CycleView);
            assert_eq!(app.view, want);
        }
        app.apply(Action::Orbit {
            azimuth_deg: -15,
            elevation_deg: 0,
        });
        assert_eq!((app.view, app.orbit_azimuth_deg), (View::Orbit, 345.0));
        for _ in 0..10 {
            app.apply(Action::Orbit {
                azimuth_deg: 0,
                elevation_deg: 15,
            });
        }
        assert_eq!(app.orbit_elevation_deg, 90.0);
    }

    #[test]
    fn esc_closes_help_before_it_cancels_calibration() {
        let mut app = App {
            show_help: true,
            ..App::default()
        };
        assert_eq!(app.apply(Action::Cancel), Request::None);
        assert!(!app.show_help);
        assert_eq!(app.apply(Action::Cancel), Request::Pipeline(Action::Cancel));
    }

    #[test]
    fn t_with_independent_headings_asks_first_and_only_a_second_t_calibrates() {
        let mut app = App::default();
        app.calibration.heading_mode = "independent".into();
        assert_eq!(app.apply(Action::StartTPoseCalibration), Request::None);
        assert!(app.confirm_tpose);
        assert_eq!(
            app.apply(Action::StartTPoseCalibration),
            Request::Pipeline(Action::StartTPoseCalibration)
        );
        assert!(!app.confirm_tpose);
        app.apply(Action::StartTPoseCalibration);
        assert_eq!(app.apply(Action::Cancel), Request::None, "Esc only closes");
        assert!(!app.confirm_tpose);
        app.apply(Action::StartTPoseCalibration);
        assert_eq!(
            app.apply(Action::StartGuidedCalibration),
            Request::Pipeline(Action::StartGuidedCalibration),
            "another key does its own thing and drops the question"
        );
        assert!(!app.confirm_tpose);
        app.calibration.heading_mode = "shared".into();
        assert_eq!(
            app.apply(Action::StartTPoseCalibration),
            Request::Pipeline(Action::StartTPoseCalibration)
        );
    }

    #[test]
    fn l_always_changes_what_the_log_does() {
        let mut app = App {
            show_log: true,
            ..App::default()
        };
        app.apply(Action::ToggleLog);
        assert_eq!((app.show_log, app.log_swapped), (false, true));
        app.apply(Action::ToggleLog);
        assert_eq!((app.show_log, app.log_swapped), (true, false));
    }

    #[test]
    fn range_of_motion_tracks_valid_values_only() {
        let mut a = AnglesView::default();
        a.update([(10.0, true); 5], false);
        a.update([(30.0, true); 5], false);
        a.update([(-5.0, false); 5], false);
        assert_eq!((a.readings[0].min_deg, a.readings[0].max_deg), (10.0, 30.0));
        a.update([(20.0, true); 5], true);
        assert_eq!((a.readings[0].min_deg, a.readings[0].max_deg), (20.0, 20.0));
    }
}
