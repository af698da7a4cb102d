//! The engine's side of sensor set-up: the angular rates of every streaming sensor, identify
//! mode, the guided assignment (its cues, and applying a confirmed one to the sensor map) and
//! the subject profile (restoring its calibration, keeping it up to date, handing it to the
//! front-end to save).
//!
//! Owns when these run and what they change in the engine; the detectors themselves are
//! [`crate::setup`]'s, the file format [`crate::config::subjects`]'s. Must not do I/O: a
//! profile to be written goes out in [`Effects::profile`].

use super::{Effects, Engine};
use crate::calibration::Cue;
use crate::config::subjects::{AssignedSensor, SavedCalibration, SubjectProfile};
use crate::kinematics::BodySegment;
use crate::recording::session::{CalibrationOrigin, rfc3339_utc};
use crate::setup::{
    AngularRates, Assignment, AssignmentPhase, AssignmentSettings, Identified, Identify,
    IdentifySettings,
};

/// Switching a mode on, off, or to the other state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Switch {
    /// On.
    On,
    /// Off.
    Off,
    /// On if off, off if on.
    Toggle,
}

/// What the operator asks of the guided assignment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AssignStep {
    /// Run it (again) from the first step.
    Start,
    /// Keep the proposal: apply it and write it to the subject profile.
    Confirm,
    /// Abandon it, or discard the proposal.
    Cancel,
}

/// The subject the engine runs for.
#[derive(Clone, Debug)]
struct Subject {
    profile: SubjectProfile,
    /// Unix time minus session time, s (to date calibrations).
    unix_offset_s: f64,
    /// The change of the calibration in force that restored the profile's, while it is the
    /// one in force ([`Engine::calibration_changes`]).
    restored_change: Option<u64>,
}

/// Set-up state the engine carries; see the module docs.
#[derive(Clone, Debug)]
pub(super) struct SetupState {
    rates: AngularRates,
    identify: Option<Identify>,
    assignment: Assignment,
    subject: Option<Subject>,
}

impl SetupState {
    /// Nothing running, for a body with `arms`.
    pub(super) fn new(arms: crate::kinematics::Arms) -> Self {
        SetupState {
            rates: AngularRates::new(),
            identify: None,
            assignment: Assignment::new(AssignmentSettings::DEFAULT, arms),
            subject: None,
        }
    }

    /// Take one sample's rate.
    pub(super) fn on_sample(&mut self, t_s: f64, sample: &crate::protocol::Sample) {
        self.rates.push(t_s, sample);
    }

    /// What the assignment asks of the subject now.
    pub(super) fn cue(&self) -> Option<Cue> {
        self.assignment.cue()
    }

    /// The stream starts over (a replay seeking): rates and what identify saw are forgotten,
    /// a running assignment is abandoned; the subject stays.
    pub(super) fn restart_stream(&mut self) {
        self.rates.clear();
        if let Some(i) = self.identify.as_mut() {
            i.reset();
        }
        self.assignment.cancel();
    }
}

impl Engine {
    /// Identify mode is on.
    pub fn identify_active(&self) -> bool {
        self.setup.identify.is_some()
    }

    /// The sensor identify mode names now (moving, or just stopped).
    pub fn identified(&self) -> Option<Identified> {
        self.setup.identify.as_ref()?.named()
    }

    /// The guided assignment as the operator sees it.
    pub fn assignment(&self) -> AssignmentPhase {
        self.setup.assignment.phase()
    }

    /// Every streaming sensor's angular rate now, (id, °/s), in id order.
    pub fn angular_rates(&self, now_s: f64) -> Vec<(u8, f64)> {
        self.setup.rates.fresh(now_s)
    }

    /// The subject profile the engine runs for.
    pub fn subject(&self) -> Option<&SubjectProfile> {
        self.setup.subject.as_ref().map(|s| &s.profile)
    }

    /// True while the calibration in force is the one restored from the subject profile.
    pub fn calibration_restored(&self) -> bool {
        let changes = self.calibration_changes;
        self.setup
            .subject
            .as_ref()
            .is_some_and(|s| s.restored_change == Some(changes))
    }

    /// Run for the subject of `profile` (its side, lengths and sensor map are already in the
    /// configuration), at session time `now_s` = Unix time `now_unix_s`. Its calibration is
    /// restored if it fits the configuration (same side and sensor map); the answer says
    /// what happened.
    pub fn set_subject(&mut self, profile: SubjectProfile, now_s: f64, now_unix_s: f64) -> String {
        let mut subject = Subject {
            profile,
            unix_offset_s: now_unix_s - now_s,
            restored_change: None,
        };
        let name = subject.profile.name.clone();
        let message = match self.restorable(&subject.profile) {
            Ok(saved) => {
                let at_s = saved.made_unix_s - subject.unix_offset_s;
                let age_h = (now_s - at_s) / 3600.0;
                let map = self.sensor_map();
                let change = self
                    .calibrations
                    .adopt(Some(saved.calibration.clone()), at_s, &map);
                let mut fx = Effects::default();
                self.calibration_changed(change, now_s, &mut fx);
                subject.restored_change = Some(self.calibration_changes);
                format!(
                    "subject {name}: calibration of {} restored ({age_h:.1} h old, {}); \
                     press h for a heading reset",
                    saved.made_utc, saved.quality
                )
            }
            Err(why) => format!("subject {name}: {why}"),
        };
        log::info!("{message}");
        self.setup.subject = Some(subject);
        message
    }

    /// The profile's calibration, if it fits the engine's side and sensor map.
    fn restorable<'p>(&self, profile: &'p SubjectProfile) -> Result<&'p SavedCalibration, String> {
        let saved = profile
            .calibration
            .as_ref()
            .ok_or("no calibration saved yet (press c)")?;
        let arms = self.pipeline.body().kind();
        let saved_arms = saved.calibration.kind();
        if saved_arms != arms {
            let name = |a: crate::kinematics::Arms| match a {
                crate::kinematics::Arms::Both => "both arms".to_string(),
                a => format!("the {a} arm"),
            };
            return Err(format!(
                "the saved calibration is for {}, the session for {}: calibrate again (c)",
                name(saved_arms),
                name(arms)
            ));
        }
        let mut map: Vec<(u8, BodySegment)> = self.pipeline.sensors().collect();
        let mut saved_map = profile.map();
        map.sort_unstable();
        saved_map.sort_unstable();
        if !saved_map.is_empty() && saved_map != map {
            return Err("the sensor map differs from the saved one: calibrate again (c)".into());
        }
        Ok(saved)
    }

    /// Turn identify mode on or off.
    pub(super) fn identify(&mut self, switch: Switch) -> Effects {
        let on = match switch {
            Switch::On => true,
            Switch::Off => false,
            Switch::Toggle => self.setup.identify.is_none(),
        };
        self.setup.identify = on.then(|| Identify::new(IdentifySettings::DEFAULT));
        Effects::reply(Ok(if on {
            "identify: shake or tap a board, its row lights up".into()
        } else {
            "identify off".into()
        }))
    }

    /// Esc: a running assignment or its result goes first, then (when no calibration runs)
    /// identify mode. `None`: nothing of the set-up's to cancel.
    pub(super) fn cancel_setup(&mut self) -> Option<Effects> {
        if self.setup.assignment.phase() != AssignmentPhase::Idle {
            self.setup.assignment.cancel();
            return Some(Effects::reply(Ok("sensor assignment cancelled".into())));
        }
        let calibrating = self.calibration_cue().is_some();
        if self.setup.identify.is_some() && !calibrating {
            return Some(self.identify(Switch::Off));
        }
        None
    }

    /// Start, confirm or cancel the guided assignment.
    pub(super) fn assign(&mut self, step: AssignStep, now_s: f64) -> Effects {
        match step {
            AssignStep::Start => Effects::reply(self.start_assignment(now_s)),
            AssignStep::Cancel => {
                self.setup.assignment.cancel();
                Effects::reply(Ok("sensor assignment cancelled".into()))
            }
            AssignStep::Confirm => self.confirm_assignment(now_s),
        }
    }

    fn start_assignment(&mut self, now_s: f64) -> Result<String, String> {
        let busy = self.calibration_cue().is_some();
        if busy {
            return Err("a calibration is running: finish it or cancel it (Esc) first".into());
        }
        self.setup.assignment.start(now_s);
        log::info!("sensor assignment: move the upper arm, then the forearm, then the torso");
        Ok("sensor assignment started: move the upper arm…".into())
    }

    fn confirm_assignment(&mut self, now_s: f64) -> Effects {
        if let Some(r) = self.recordings.active() {
            return Effects::reply(Err(format!(
                "recording to {}: stop it before changing the sensor map",
                r.dir().display()
            )));
        }
        let Some(proposal) = self.setup.assignment.confirm() else {
            return Effects::reply(Err("no sensor assignment to confirm (a starts one)".into()));
        };
        let map = proposal.map();
        self.pipeline.remap(&map);
        for &(id, _) in &map {
            self.health.expect(id);
        }
        self.apply_map_to_config(&map);
        let sorted = self.sensor_map();
        let kept = match self.calibrations.remapped(now_s, &sorted) {
            Some(change) => {
                let mut fx = Effects::default();
                self.calibration_changed(change, now_s, &mut fx);
                false
            }
            None => self.calibrations.current().is_some(),
        };
        let mut line = format!("sensor assignment: {}", proposal.describe());
        let mut fx = Effects::default();
        match self.setup.subject.as_mut() {
            Some(s) => {
                s.profile.sensors = map
                    .iter()
                    .map(|&(id, segment)| AssignedSensor { id, segment })
                    .collect();
                if !kept {
                    s.profile.calibration = None;
                }
                s.restored_change = None;
                fx.profile = Some(s.profile.clone());
                line.push_str(&format!(" (saved for subject {})", s.profile.name));
            }
            None => line.push_str(" (not saved: start with --subject NAME to keep it)"),
        }
        line.push_str(if kept {
            "; the map did not change: the calibration is kept"
        } else {
            "; calibrate again (c)"
        });
        log::info!("{line}");
        fx.reply = Some(Ok(line));
        fx
    }

    /// Rewrite the configuration's sensor entries for `map`, each segment keeping its fusion.
    fn apply_map_to_config(&mut self, map: &[(u8, BodySegment)]) {
        let old = std::mem::take(&mut self.cfg.sensors);
        self.cfg.sensors = map
            .iter()
            .map(|&(id, segment)| {
                let fusion = old
                    .iter()
                    .find(|s| s.segment == segment)
                    .map_or_else(Default::default, |s| s.fusion);
                crate::config::SensorConfig {
                    id,
                    segment,
                    fusion,
                }
            })
            .collect();
    }

    /// Write the subject profile now (with the calibration in force, if any).
    pub(super) fn save_subject(&mut self) -> Effects {
        let current = self
            .calibrations
            .current()
            .map(|c| (c.calibration.clone(), c.at_s));
        let Some(s) = self.setup.subject.as_mut() else {
            return Effects::reply(Err("no subject profile: start with --subject NAME".into()));
        };
        if let Some((cal, at_s)) = current {
            s.profile.calibration = Some(saved_calibration(cal, at_s + s.unix_offset_s));
        }
        Effects {
            profile: Some(s.profile.clone()),
            reply: Some(Ok(format!("subject {}: profile saved", s.profile.name))),
            ..Effects::default()
        }
    }

    /// A new calibration is in force (`origin`): a solved one, or the one an undo went back
    /// to, goes into the subject profile (an undo to no calibration leaves the profile's).
    pub(super) fn subject_calibration_changed(
        &mut self,
        origin: CalibrationOrigin,
        fx: &mut Effects,
    ) {
        let current = self
            .calibrations
            .current()
            .map(|c| (c.calibration.clone(), c.at_s));
        let Some(s) = self.setup.subject.as_mut() else {
            return;
        };
        if !matches!(origin, CalibrationOrigin::Solved | CalibrationOrigin::Undo) {
            return;
        }
        if let Some((cal, at_s)) = current {
            s.profile.calibration = Some(saved_calibration(cal, at_s + s.unix_offset_s));
            fx.profile = Some(s.profile.clone());
        }
    }

    /// Once per frame: identify and the assignment take the current rates.
    pub(super) fn tick_setup(&mut self, now_s: f64) {
        let rates = self.setup.rates.fresh(now_s);
        if let Some(identify) = self.setup.identify.as_mut() {
            identify.update(now_s, &rates);
        }
        match self.setup.assignment.update(now_s, &rates) {
            Some(Ok(p)) => log::info!(
                "sensor assignment learnt: {} (Enter keeps it, Esc discards it)",
                p.describe()
            ),
            Some(Err(why)) => log::warn!("sensor assignment failed: {why}"),
            None => {}
        }
    }
}

/// A calibration as the profile keeps it, made at Unix time `made_unix_s`.
fn saved_calibration(
    calibration: crate::calibration::Calibration,
    made_unix_s: f64,
) -> SavedCalibration {
    SavedCalibration {
        made_utc: rfc3339_utc(made_unix_s),
        made_unix_s,
        quality: calibration.summary(),
        calibration,
    }
}
