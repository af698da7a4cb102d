//! Is the set-up plausible? Checks that catch the mistakes a calibration cannot see by itself
//! and name their likely cause ([`SetupFault`]):
//!
//! - **Upper-arm and forearm boards swapped.** T- and N-pose hold the elbow straight, so both
//!   arm boards rotate alike and the solve succeeds; the angles are then tens of degrees off.
//!   What tells the segments apart is motion: the elbow turns the forearm alone, so whenever
//!   the two arm segments turn at different rates about the elbow axis (the upper arm's Y
//!   axis), the faster one is normally the forearm. [`SwapCheck`] adds up, after a
//!   calibration, how far "the forearm led" and how far "the upper arm led", and gives a
//!   verdict once one clearly dominates. (A push with the forearm kept level — shoulder and
//!   elbow turning against each other — leads with the upper arm; it takes a session of only
//!   that to be misread.)
//! - **`--side` wrong.** With one shared heading the T→N swing shows it at once: the arm
//!   axis points posterior and the torso and arm headings disagree by ≈ 180°
//!   ([`super::solve_tpose_npose`]). With `independent` headings (each board its own, as the
//!   MPU6050 DMP) the swing fixes each arm board's heading *given* the side, so a wrong side
//!   is invisible until the arm moves: then every forward flexion reads as the arm raised
//!   behind the body (plane of elevation ≈ −90° at high elevation), which a shoulder cannot
//!   do. [`SideCheck`] weighs time spent raised in front against time "raised behind".
//! - **Torso board swapped with an arm board**: read from the T→N swing in
//!   [`super::solve_tpose_npose`] (the "torso" turns 90°, an "arm" board does not).
//!
//! Owns the motion check and the fault names; pure and time-injected.

use std::collections::VecDeque;

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::kinematics::Side;

/// A set-up mistake a check points to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SetupFault {
    /// The boards mapped to the upper arm and the forearm are on each other's segment.
    ArmSensorsSwapped,
    /// The arm swung down the way the other arm does: `--side` (or `body.side`) is wrong.
    WrongSide {
        /// The side configured.
        configured: Side,
    },
    /// Both arms tracked, and each swung down as the other does: the left and right arm
    /// boards are on each other's arm.
    ArmsSwapped,
    /// Both arms tracked, and this one swung down as the other does (its boards on the other
    /// arm, or its N-pose held with the arm raised).
    Mirrored,
}

impl SetupFault {
    /// The warning the operator reads, naming the likely cause and the fix.
    pub fn message(&self) -> String {
        match self {
            SetupFault::ArmSensorsSwapped => "upper arm and forearm look swapped: the board \
                mapped to the upper arm moves like a forearm (bending the elbow turns it). \
                Swap them (guided assignment `a`, or the [[sensor]] map) and calibrate again"
                .to_string(),
            SetupFault::WrongSide { configured } => {
                let other = match configured {
                    Side::Right => "left",
                    Side::Left => "right",
                };
                format!(
                    "`--side` looks wrong: the arm swung down as a {other} arm does, but the \
                     side is {} (or the N-pose was held with the arms raised). Restart with \
                     `--side {other}` and calibrate again",
                    configured.name()
                )
            }
            SetupFault::ArmsSwapped => "the left and right arm boards look swapped: each arm \
                swung down as the other does. Swap them (guided assignment `a`, or the \
                [[sensor]] map) and calibrate again"
                .to_string(),
            SetupFault::Mirrored => "this arm swung down as the other arm does: are its boards \
                on the other arm (the [[sensor]] map), or was the N-pose held with it raised? \
                Calibrate again"
                .to_string(),
        }
    }
}

/// Thresholds of the motion check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwapCheckSettings {
    /// Rates are taken over at least this much time, s (orientation noise over one sample
    /// period would look like fast motion).
    pub baseline_s: f64,
    /// Only moments when the two arm segments' rates about the elbow axis differ by at least
    /// this much count, °/s (noise stays far below; an elbow flexion passes it).
    pub min_relative_dps: f64,
    /// A verdict needs this much accumulated lead of one segment, degrees.
    pub evidence_deg: f64,
    /// …and that lead must be this many times the other's.
    pub ratio: f64,
}

impl SwapCheckSettings {
    /// 0.1 s baseline, 30 °/s, 60° of lead, 3×.
    pub const DEFAULT: SwapCheckSettings = SwapCheckSettings {
        baseline_s: 0.1,
        min_relative_dps: 30.0,
        evidence_deg: 60.0,
        ratio: 3.0,
    };
}

impl Default for SwapCheckSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What the motion says about the arm boards.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SwapVerdict {
    /// The forearm leads about the elbow axis, as it should.
    Consistent,
    /// The "upper arm" leads: the boards look swapped.
    Swapped,
}

/// Thresholds of the side check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SideCheckSettings {
    /// Only poses with the arm raised at least this far count, degrees (the plane of
    /// elevation means little near hanging).
    pub min_elevation_deg: f64,
    /// A plane of elevation below this is "raised behind the body", degrees (a shoulder
    /// reaches ≈ −45° of horizontal extension, not −90°).
    pub behind_plane_deg: f64,
    /// A plane above this is "raised in front", degrees.
    pub front_plane_deg: f64,
    /// A verdict needs this much time in one of the two, s…
    pub evidence_s: f64,
    /// …and that many times the time in the other.
    pub ratio: f64,
}

impl SideCheckSettings {
    /// Raised ≥ 45°; behind below −70°, in front above +45°; 1 s of evidence, 3×.
    pub const DEFAULT: SideCheckSettings = SideCheckSettings {
        min_elevation_deg: 45.0,
        behind_plane_deg: -70.0,
        front_plane_deg: 45.0,
        evidence_s: 1.0,
        ratio: 3.0,
    };
}

/// What the arm's elevation says about the configured side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SideVerdict {
    /// The arm is raised in front of the body, as arms are.
    Consistent,
    /// The arm is "raised behind the body": the side is mirrored.
    Mirrored,
}

/// The side check; see the module docs.
#[derive(Clone, Debug)]
pub struct SideCheck {
    settings: SideCheckSettings,
    last_t_s: Option<f64>,
    front_s: f64,
    behind_s: f64,
    verdict: Option<SideVerdict>,
}

impl SideCheck {
    /// A check with no evidence yet.
    pub fn new(settings: SideCheckSettings) -> SideCheck {
        SideCheck {
            settings,
            last_t_s: None,
            front_s: 0.0,
            behind_s: 0.0,
            verdict: None,
        }
    }

    /// Take the shoulder's plane of elevation and elevation (degrees) at `t_s`; returns the
    /// verdict once, when it is reached.
    pub fn push(&mut self, t_s: f64, plane_deg: f64, elevation_deg: f64) -> Option<SideVerdict> {
        if self.verdict.is_some() || !(plane_deg.is_finite() && elevation_deg.is_finite()) {
            return None;
        }
        let dt = self.last_t_s.map_or(0.0, |t| (t_s - t).clamp(0.0, 0.1));
        self.last_t_s = Some(t_s);
        let s = self.settings;
        if elevation_deg >= s.min_elevation_deg {
            if plane_deg <= s.behind_plane_deg {
                self.behind_s += dt;
            } else if plane_deg >= s.front_plane_deg {
                self.front_s += dt;
            }
        }
        let (f, b) = (self.front_s, self.behind_s);
        self.verdict = if b >= s.evidence_s && b >= s.ratio * f {
            Some(SideVerdict::Mirrored)
        } else if f >= s.evidence_s && f >= s.ratio * b {
            Some(SideVerdict::Consistent)
        } else {
            None
        };
        self.verdict
    }

    /// The verdict, once reached.
    pub fn verdict(&self) -> Option<SideVerdict> {
        self.verdict
    }

    /// Time spent raised in front and "behind", s.
    pub fn evidence_s(&self) -> [f64; 2] {
        [self.front_s, self.behind_s]
    }
}

/// The upper-arm/forearm motion check; see the module docs.
#[derive(Clone, Debug)]
pub struct SwapCheck {
    settings: SwapCheckSettings,
    history: VecDeque<(f64, DQuat, DQuat)>,
    last_t_s: Option<f64>,
    forearm_led_deg: f64,
    upper_arm_led_deg: f64,
    verdict: Option<SwapVerdict>,
}

/// World-frame angular velocity taking `a` to `b` in `dt_s`, °/s.
fn world_rate_dps(a: DQuat, b: DQuat, dt_s: f64) -> DVec3 {
    let d = b * a.conjugate();
    let d = if d.w < 0.0 { -d } else { d };
    d.to_scaled_axis() * (180.0 / std::f64::consts::PI) / dt_s
}

impl SwapCheck {
    /// A check with no evidence yet.
    pub fn new(settings: SwapCheckSettings) -> SwapCheck {
        SwapCheck {
            settings,
            history: VecDeque::new(),
            last_t_s: None,
            forearm_led_deg: 0.0,
            upper_arm_led_deg: 0.0,
            verdict: None,
        }
    }

    /// Take the calibrated upper-arm and forearm orientations at `t_s`; returns the verdict
    /// once, when it is reached.
    pub fn push(&mut self, t_s: f64, upper_arm: DQuat, forearm: DQuat) -> Option<SwapVerdict> {
        if self.verdict.is_some() || !(upper_arm.is_finite() && forearm.is_finite()) {
            return None;
        }
        let step_s = self.last_t_s.map_or(0.0, |t| (t_s - t).max(0.0));
        self.last_t_s = Some(t_s);
        self.history.push_back((t_s, upper_arm, forearm));
        let s = self.settings;
        while self.history.len() > 2 && self.history[1].0 <= t_s - s.baseline_s {
            self.history.pop_front();
        }
        let (t0, ua0, fa0) = self.history[0];
        let dt = t_s - t0;
        if dt < s.baseline_s / 2.0 {
            return None;
        }
        let elbow_axis = upper_arm * DVec3::Y;
        let ua = world_rate_dps(ua0, upper_arm, dt).dot(elbow_axis);
        let fa = world_rate_dps(fa0, forearm, dt).dot(elbow_axis);
        if (fa - ua).abs() >= s.min_relative_dps {
            let lead = (fa.abs() - ua.abs()) * step_s;
            if lead > 0.0 {
                self.forearm_led_deg += lead;
            } else {
                self.upper_arm_led_deg -= lead;
            }
        }
        let (f, u) = (self.forearm_led_deg, self.upper_arm_led_deg);
        self.verdict = if u >= s.evidence_deg && u >= s.ratio * f {
            Some(SwapVerdict::Swapped)
        } else if f >= s.evidence_deg && f >= s.ratio * u {
            Some(SwapVerdict::Consistent)
        } else {
            None
        };
        self.verdict
    }

    /// The verdict, once reached.
    pub fn verdict(&self) -> Option<SwapVerdict> {
        self.verdict
    }

    /// Accumulated lead of the forearm and of the upper arm about the elbow axis, degrees.
    pub fn evidence_deg(&self) -> [f64; 2] {
        [self.forearm_led_deg, self.upper_arm_led_deg]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Upper arm orientation and forearm = upper · Ry(elbow), sampled at 100 Hz.
    fn run(check: &mut SwapCheck, swapped: bool, motion: impl Fn(f64) -> (f64, f64)) {
        for i in 0..3000 {
            let t = f64::from(i) * 0.01;
            let (shoulder, elbow) = motion(t);
            let ua = DQuat::from_rotation_z(shoulder.to_radians());
            let fa = ua * DQuat::from_rotation_y(elbow.to_radians());
            let (a, b) = if swapped { (fa, ua) } else { (ua, fa) };
            if check.push(t, a, b).is_some() {
                return;
            }
        }
    }

    fn elbow_flexion(t: f64) -> (f64, f64) {
        (0.0, 60.0 + 50.0 * (t * 2.0).sin())
    }

    #[test]
    fn elbow_motion_tells_the_arm_boards_apart() {
        let mut ok = SwapCheck::new(SwapCheckSettings::DEFAULT);
        run(&mut ok, false, elbow_flexion);
        assert_eq!(
            ok.verdict(),
            Some(SwapVerdict::Consistent),
            "{:?}",
            ok.evidence_deg()
        );
        let mut bad = SwapCheck::new(SwapCheckSettings::DEFAULT);
        run(&mut bad, true, elbow_flexion);
        assert_eq!(
            bad.verdict(),
            Some(SwapVerdict::Swapped),
            "{:?}",
            bad.evidence_deg()
        );
    }

    #[test]
    fn a_rigid_arm_gives_no_verdict() {
        let mut c = SwapCheck::new(SwapCheckSettings::DEFAULT);
        run(&mut c, true, |t| (40.0 * (t * 2.0).sin(), 30.0));
        assert_eq!(c.verdict(), None, "{:?}", c.evidence_deg());
        assert!(c.evidence_deg().iter().all(|e| *e < 1e-6));
    }

    #[test]
    fn an_arm_raised_behind_the_body_means_the_side_is_mirrored() {
        let run = |plane: f64| {
            let mut c = SideCheck::new(SideCheckSettings::DEFAULT);
            for i in 0..500 {
                let t = f64::from(i) * 0.01;
                let elevation = 75.0 + 60.0 * (t * 1.5).sin();
                c.push(t, plane, elevation);
            }
            c.verdict()
        };
        assert_eq!(run(90.0), Some(SideVerdict::Consistent));
        assert_eq!(run(-92.0), Some(SideVerdict::Mirrored));
        assert_eq!(run(0.0), None, "abduction says nothing");
    }

    #[test]
    fn faults_name_the_cause_and_the_fix() {
        let m = SetupFault::ArmSensorsSwapped.message();
        assert!(m.contains("upper arm and forearm look swapped"), "{m}");
        let m = SetupFault::WrongSide {
            configured: Side::Left,
        }
        .message();
        assert!(
            m.contains("`--side` looks wrong") && m.contains("--side right"),
            "{m}"
        );
    }
}
