//! The session engine: the one chain every front-end drives. Source events (serial port,
//! simulator, replay of `raw.bin`) → [`Pipeline`] (fusion, calibration, kinematics, health) →
//! output frames on the session clock → sinks (OSC, LSL, recorder, export collector), with the
//! TUI's view model and the headless JSON report read from it. See `docs/ARCHITECTURE.md`.
//!
//! Owns: which calibration is in force and its recording (solved calibrations are recorded, not
//! re-derived), the output instants, recording start/stop and what a recording carries in
//! (calibration in force, host filter states, output rate), following a replayed session's
//! recorded calibrations, and the cues sent back to the device. Its update steps
//! ([`Engine::on_acquisition_event`], [`Engine::on_command`], [`Engine::on_frame`]) are pure
//! and time-injected (`now_s` on the session clock) and return [`Effects`] — commands for the
//! acquisition thread and a reply for the operator; the only I/O is through the sinks and the
//! recorder's writer thread. Must not touch a terminal, a port or stdin: front-ends do.

pub mod calibration;
pub mod command;
pub mod driver;
mod effects;
mod eventlog;
pub mod export;
pub mod feed;
pub mod harness;
pub mod harness_udp;
pub mod heading;
pub mod live;
pub mod magcal;
pub mod offline;
mod rate;
mod recorder;
pub mod replay;
pub mod sampler;
pub mod setup;
pub mod sink;
pub mod status;

pub use command::EngineCommand;
pub use effects::{AbsentSensor, Effects, EngineError, EngineOptions};
pub use sampler::{Sampler, Sampling};
pub use sink::{ArmFrame, LslSink, LslStamp, OscSink, OutputFrame, Sink};

use crate::acquisition::health::{HealthSettings, HealthTracker};
use crate::acquisition::{Command, Event, LinkSnapshot, LinkState, TimedSample};
use crate::calibration::{Calibration, Cue};
use crate::config::Config;

use crate::pipeline::{CalibrationRequest, Pipeline};
use crate::protocol::{DeviceInfo, Message, SampleFlags};
use crate::recording::session::{CalibrationOrigin, SessionEvent};
use crate::sim::SimProbe;
use calibration::{ActiveCalibration, CalibrationChange, Calibrations, SensorMap};
use magcal::{MagCapture, MagResults};
use recorder::Recordings;

/// Longest time a sensor's last orientation may be held into an output frame, s: beyond it
/// the stream has a gap (a pulled cable, a sensor that stopped) and no frame is made.
pub const MAX_HOLD_S: f64 = 0.25;
/// A mapped sensor that has sent nothing this long after the source connected is reported
/// absent, s (a board that resets on open needs a few seconds before it streams).
pub const ABSENT_AFTER_S: f64 = 5.0;

/// A replayed session's recorded calibrations, followed as the playhead passes them.
#[derive(Clone, Debug)]
struct Follow {
    timeline: crate::calibration::Timeline,
    adopted: Option<usize>,
}

/// The session engine; see the module docs.
pub struct Engine {
    cfg: Config,
    opts: EngineOptions,
    pipeline: Pipeline,
    /// The calibration in force and its lifecycle.
    calibrations: Calibrations,
    /// Every change of the calibration in force so far (a subject's restored one is known by
    /// the change that brought it).
    calibration_changes: u64,
    health: HealthTracker,
    events_log: eventlog::EventLog,
    link: Option<LinkSnapshot>,
    device: Option<DeviceInfo>,
    /// The magnetometer capture in progress.
    mag_capture: Option<MagCapture>,
    sampler: Option<Sampler>,
    rate_samples: Vec<(u8, f64)>,
    sinks: Vec<Box<dyn Sink>>,
    frames: Vec<OutputFrame>,
    due: Vec<f64>,
    recordings: Recordings,
    follow: Option<Follow>,
    /// The operator calibrated during a replay: recorded calibrations no longer apply.
    user_calibrated: bool,
    cue: Option<Cue>,
    probe: Option<SimProbe>,
    last_link: Option<LinkState>,
    /// The source has been connected at least once (a later connection is a reconnection).
    ever_connected: bool,
    /// Session time the first connection was made.
    first_connected_s: Option<f64>,
    last_sample_s: Option<f64>,
    /// The last magnetometer capture's results, until taken.
    mag_results: Option<MagResults>,
    /// The clock of the event being taken (what a frame made now was made at), s.
    event_now_s: f64,
    /// Frames before this session time are not made (a replay fast-forwarding to a seek).
    mute_before_s: f64,
    /// Angular rates, identify mode, the guided assignment, the subject profile.
    setup: setup::SetupState,
    /// The boards of a multi-board link (UDP, a dongle), as last reported.
    boards: Option<Box<crate::acquisition::boards::BoardsReport>>,
    /// Newest sample time applied per sensor id: an older one (a reordered datagram) is
    /// counted, not applied.
    applied_s: std::collections::BTreeMap<u8, f64>,
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("sampling", &self.sampler.as_ref().map(Sampler::sampling))
            .field("sinks", &self.sinks.len())
            .finish_non_exhaustive()
    }
}

impl Engine {
    /// An engine for `cfg`'s sensors, body and calibration settings.
    pub fn new(cfg: &Config, opts: EngineOptions) -> Engine {
        let pipeline = Pipeline::new(cfg);
        let mut health = HealthTracker::new(HealthSettings::DEFAULT);
        for (id, _) in pipeline.sensors() {
            health.expect(id);
        }
        Engine {
            cfg: cfg.clone(),
            sampler: opts.sampling.map(Sampler::new),
            opts,
            pipeline,
            calibrations: Calibrations::new(cfg),
            calibration_changes: 0,
            health,
            events_log: eventlog::EventLog::default(),
            link: None,
            device: None,
            mag_capture: None,
            rate_samples: Vec::new(),
            sinks: Vec::new(),
            frames: Vec::new(),
            due: Vec::new(),
            recordings: Recordings::default(),
            follow: None,
            user_calibrated: false,
            cue: None,
            probe: None,
            last_link: None,
            ever_connected: false,
            first_connected_s: None,
            last_sample_s: None,
            mute_before_s: f64::NEG_INFINITY,
            event_now_s: 0.0,
            mag_results: None,
            setup: setup::SetupState::new(cfg.body.arms()),
            boards: None,
            applied_s: std::collections::BTreeMap::new(),
        }
    }

    /// The boards of a multi-board link, as last reported (`None` for a single device).
    pub fn boards(&self) -> Option<&crate::acquisition::boards::BoardsReport> {
        self.boards.as_deref()
    }

    /// Results of the magnetometer capture that finished last (once).
    pub fn take_mag_results(&mut self) -> Option<MagResults> {
        self.mag_results.take()
    }

    /// The calibration in force, with when it was made.
    pub fn calibration(&self) -> Option<ActiveCalibration<'_>> {
        self.calibrations.current()
    }

    /// How many times the calibration in force has changed (a solve, an undo, an adoption).
    pub fn calibration_changes(&self) -> u64 {
        self.calibration_changes
    }

    /// The calibration lifecycle (guided phase, set-up checks).
    pub fn calibrations(&self) -> &Calibrations {
        &self.calibrations
    }

    /// Health accounting of the link and every sensor.
    pub fn health(&self) -> &HealthTracker {
        &self.health
    }

    /// The latest link report.
    pub fn link(&self) -> Option<&LinkSnapshot> {
        self.link.as_ref()
    }

    /// The device's HELLO, if one arrived.
    pub fn device(&self) -> Option<&DeviceInfo> {
        self.device.as_ref()
    }

    /// Where sensor `id` is wired, from the device's HELLO (armcap firmware).
    pub fn slot(&self, id: u8) -> Option<crate::protocol::BusSlot> {
        self.device
            .as_ref()?
            .sensors
            .iter()
            .find(|s| s.id == id)?
            .slot
    }

    /// Nominal rate of sensor `id` from the device's HELLO, Hz (0 if unknown).
    pub fn nominal_rate_hz(&self, id: u8) -> f64 {
        self.device
            .as_ref()
            .and_then(|d| d.sensors.iter().find(|s| s.id == id))
            .map_or(0.0, |s| f64::from(s.rate_hz))
    }

    /// The magnetometer capture in progress.
    pub fn mag_capture(&self) -> Option<&MagCapture> {
        self.mag_capture.as_ref()
    }

    /// What the engine asks of the subject now (the assignment's or the calibration's cue).
    pub fn cue(&self) -> Option<Cue> {
        self.setup.cue().or(self.calibration_cue())
    }

    /// What the guided calibrations and the magnetometer capture ask of the subject now.
    fn calibration_cue(&self) -> Option<Cue> {
        if self.mag_capture.is_some() {
            return Some(Cue::Rotate);
        }
        match self.calibrations.phase() {
            crate::calibration::Phase::Countdown { pose, .. }
            | crate::calibration::Phase::Capturing { pose, .. } => Some(match pose {
                crate::calibration::Pose::TPose => Cue::TPose,
                crate::calibration::Pose::NPose => Cue::NPose,
            }),
            _ => None,
        }
    }

    /// The sensor map in force, sorted.
    fn sensor_map(&self) -> SensorMap {
        let mut map: SensorMap = self.pipeline.sensors().collect();
        map.sort_unstable();
        map
    }

    /// Make `calibration` current (`None`: uncalibrated) as made at `made_at_s`, e.g. a
    /// recorded one during an export (undo restores the previous).
    pub fn adopt_calibration(&mut self, calibration: Option<Calibration>, made_at_s: f64) {
        let map = self.sensor_map();
        let change = self.calibrations.adopt(calibration, made_at_s, &map);
        self.put_in_force(&change, made_at_s);
    }

    /// Hand the chain the calibration in force after `change`, at `sync_s`.
    fn put_in_force(&mut self, _change: &CalibrationChange, sync_s: f64) {
        self.calibration_changes += 1;
        let current = self.calibrations.current().map(|c| c.calibration.clone());
        self.pipeline.set_calibration(current.as_ref(), sync_s);
    }

    /// A change of the calibration in force at `now_s`: the chain takes it, a recording
    /// records it, the subject profile keeps it.
    fn calibration_changed(&mut self, change: CalibrationChange, now_s: f64, fx: &mut Effects) {
        let sync_s = match change.origin {
            CalibrationOrigin::Adopted => change.made_at_s,
            _ => now_s,
        };
        self.put_in_force(&change, sync_s);
        let calibration = self.current_calibration();
        if let Some(r) = self.recordings.active() {
            // A restored calibration was made before the session: it is in force from now.
            let t = match change.origin {
                CalibrationOrigin::Adopted => {
                    self.last_sample_s.unwrap_or(0.0).max(change.made_at_s)
                }
                _ => now_s,
            };
            r.event(
                t,
                SessionEvent::Calibrated {
                    origin: change.origin,
                    poses: change.poses.clone(),
                    calibration: calibration.map(Box::new),
                    made_at_s: Some(change.made_at_s),
                },
            );
        }
        self.subject_calibration_changed(change.origin, fx);
    }

    /// Make no output frames before session time `t_s` (a replay seeking to `t_s` feeds the
    /// stream up to there silently, then plays on).
    pub fn mute_before(&mut self, t_s: f64) {
        self.mute_before_s = t_s;
    }

    /// Plug in an output.
    pub fn add_sink(&mut self, mut sink: Box<dyn Sink>) {
        log::info!("streaming: {}", sink.describe());
        if let Some(Sampling::Grid { rate_hz }) = self.sampling() {
            sink.rate_known(rate_hz);
        }
        self.sinks.push(sink);
    }

    /// Show the simulator's ground truth beside the measurement (built-in simulator only).
    pub fn set_probe(&mut self, probe: SimProbe) {
        self.probe = Some(probe);
    }

    /// The simulator's ground truth angles now, in [`crate::kinematics::JointAngles::NAMES`]
    /// order, if the source is the built-in simulator.
    pub fn truth(&self) -> Option<(f64, [f64; 5])> {
        let (t, a) = self.probe.as_ref()?.get()?;
        Some((t, a.values()))
    }

    /// The simulator's ground truth angles of the arm on `side` now, if the source is the
    /// built-in simulator and simulates that arm.
    pub fn truth_of(&self, side: crate::kinematics::Side) -> Option<(f64, [f64; 5])> {
        let (t, a) = self.probe.as_ref()?.get_arm(side)?;
        Some((t, a.values()))
    }

    /// Follow a replayed session's recorded calibrations as the playhead passes them (until
    /// the operator calibrates).
    pub fn follow_recorded(&mut self, timeline: crate::calibration::Timeline) {
        self.follow = Some(Follow {
            timeline,
            adopted: None,
        });
    }

    /// The processing chain (for the view model).
    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
    }

    /// Mutable access to the chain, for set-up (magnetometer calibrations, seeds).
    pub fn pipeline_mut(&mut self) -> &mut Pipeline {
        &mut self.pipeline
    }

    /// What the source is (`simulator`, a port path, `replay DIR`).
    pub fn source_label(&self) -> &str {
        &self.opts.source_label
    }

    /// The configuration the engine runs with.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// Use `sampling` from now on if the instants are not known yet (a replay knows its
    /// session's output rate before any sample arrives).
    pub fn set_sampling_if_unknown(&mut self, sampling: Sampling) {
        if self.sampler.is_some() {
            return;
        }
        self.sampler = Some(Sampler::new(sampling));
        if let Sampling::Grid { rate_hz } = sampling {
            for s in &mut self.sinks {
                s.rate_known(rate_hz);
            }
        }
    }

    /// The output instants, once known.
    pub fn sampling(&self) -> Option<Sampling> {
        self.sampler.as_ref().map(Sampler::sampling)
    }

    /// Output frames kept so far (with [`EngineOptions::collect_frames`]); drains them.
    pub fn take_frames(&mut self) -> Vec<OutputFrame> {
        std::mem::take(&mut self.frames)
    }

    /// The running recording's directory and writer status.
    pub fn recording(
        &self,
    ) -> Option<(&std::path::Path, crate::recording::writer::RecorderStatus)> {
        self.recordings.newest().map(|r| (r.dir(), r.status()))
    }

    /// Take one acquisition event received at `now_s`.
    pub fn on_acquisition_event(&mut self, ev: &Event, now_s: f64) -> Effects {
        self.event_now_s = now_s;
        let mut fx = Effects::default();
        match ev {
            Event::Sample(ts) if self.is_late(ts) => {
                // Reordered on the way (UDP): its sequence fills the hole it left, so it is
                // no loss; its orientation is older than the one in use and is not applied.
                self.health.on_event(ev, now_s);
                return fx;
            }
            Event::Sample(ts) => {
                self.applied_s.insert(ts.sample.sensor_id, ts.host_time_s);
                self.before_sample(ts.host_time_s);
                self.setup.on_sample(ts.host_time_s, &ts.sample);
                self.health.on_event(ev, now_s);
                self.sample(ts);
                self.after_sample(ts.sample.sensor_id, ts.host_time_s);
                return fx;
            }
            Event::CaptureStarted { t_s } => self.capture_started(*t_s),
            Event::CaptureStopped => fx.reply = self.finish_recording(),
            Event::Link(state) => self.link_changed(state, now_s),
            Event::Stats(s) => self.link = Some(s.clone()),
            Event::Boards(b) => self.boards = Some(b.clone()),
            Event::Device(Message::Hello(info)) => self.device = Some(info.clone()),
            Event::Device(_) => {}
        }
        self.health.on_event(ev, now_s);
        self.events_log.on_event(ev, now_s);
        fx
    }

    /// A sample older than the newest one applied for its sensor (a device clock that went
    /// back far is a reboot, not a late sample: it is applied).
    fn is_late(&self, ts: &TimedSample) -> bool {
        self.applied_s
            .get(&ts.sample.sensor_id)
            .is_some_and(|t| ts.host_time_s < *t && *t - ts.host_time_s < MAX_HOLD_S)
    }

    /// One sample through the chain; its orientation feeds the captures and the set-up checks.
    fn sample(&mut self, ts: &TimedSample) {
        if let (Some(cap), Some(m)) = (self.mag_capture.as_mut(), ts.sample.mag_ut)
            && !ts.sample.flags.has(SampleFlags::MAG_STALE)
            && self
                .pipeline
                .sensors()
                .any(|(id, _)| id == ts.sample.sensor_id)
        {
            cap.push(ts.sample.sensor_id, m);
        }
        // A followed recording's calibration applies from the sample at its time on.
        self.follow_timeline(ts.host_time_s);
        if let Some((segment, q)) = self.pipeline.on_sample(ts) {
            self.calibrations.push(ts.host_time_s, segment, q);
            if !segment.is_torso() {
                self.calibrations
                    .check_arm_motion(ts.host_time_s, segment, &self.pipeline);
            }
        }
    }

    /// Emit the output frames that are complete before a sample at `t_s` is applied.
    fn before_sample(&mut self, t_s: f64) {
        let Some(sampler) = self.sampler.as_mut() else {
            return;
        };
        let mut due = std::mem::take(&mut self.due);
        sampler.due_before(t_s, self.opts.max_hold_s, &mut due);
        for g in due.drain(..) {
            self.emit_frame(g);
        }
        self.due = due;
    }

    fn after_sample(&mut self, sensor_id: u8, t_s: f64) {
        self.last_sample_s = Some(self.last_sample_s.map_or(t_s, |l| l.max(t_s)));
        if self.sampler.is_none() {
            self.estimate_rate(sensor_id, t_s);
        }
    }

    /// One output frame at `t_s` from the current (held) state, if every sensor of the body is
    /// fresh.
    fn emit_frame(&mut self, t_s: f64) {
        let arms = self.pipeline.body().kind();
        let fresh = arms.segments().into_iter().all(|s| {
            self.pipeline
                .orientation_time_s(s)
                .is_some_and(|t| t_s - t <= self.opts.max_hold_s)
        });
        if !fresh {
            return;
        }
        let Some(raw) = arms
            .sides()
            .iter()
            .map(|&side| self.pipeline.raw_orientations(side))
            .collect::<Option<Vec<_>>>()
        else {
            return;
        };
        self.follow_timeline(t_s);
        if t_s < self.mute_before_s - sampler::INSTANT_EPS_S {
            return;
        }
        let frame = OutputFrame {
            t_s,
            arms: arms
                .sides()
                .iter()
                .zip(raw)
                .map(|(&side, raw)| ArmFrame {
                    side,
                    raw,
                    gyro_radps: self.pipeline.latest_gyro(side),
                    accel_mps2: self.pipeline.latest_accel(side),
                    output: self.pipeline.arm_output(side),
                })
                .collect(),
            settling: self.pipeline.any_settling(),
        };
        for s in &mut self.sinks {
            s.frame(&frame, self.event_now_s);
        }
        if self.opts.collect_frames {
            self.frames.push(frame);
        }
    }

    /// Adopt the recorded calibration for session time `t_s` when it changes.
    fn follow_timeline(&mut self, t_s: f64) {
        if self.user_calibrated {
            return;
        }
        let Some(f) = self.follow.as_mut() else {
            return;
        };
        let index = f.timeline.index_at(t_s);
        if f.adopted != Some(index) {
            f.adopted = Some(index);
            let cal = f.timeline.at(t_s).cloned();
            // Made when the recording says (its age as seen live), never after it took effect.
            let made_at_s = f.timeline.made_at(index).map_or(t_s, |m| m.min(t_s));
            // Following the recording: the chain takes it, nothing is recorded or saved.
            self.adopt_calibration(cal, made_at_s);
        }
    }

    /// End of a finite source (replay, export): emit what is still due.
    pub fn finish(&mut self) {
        let (Some(sampler), Some(last)) = (self.sampler.as_mut(), self.last_sample_s) else {
            return;
        };
        let mut due = Vec::new();
        sampler.flush(last, &mut due);
        for g in due {
            self.emit_frame(g);
        }
    }

    /// A replay seeks: the stream starts over at the new position (the caller feeds it from
    /// the session's start again, or from the position on).
    pub fn restart_stream(&mut self) {
        self.pipeline.restart_stream();
        self.health = HealthTracker::new(HealthSettings::DEFAULT);
        for (id, _) in self.pipeline.sensors() {
            self.health.expect(id);
        }
        self.link = None;
        if let Some(s) = self.sampler.as_mut() {
            s.reset();
        }
        if let Some(f) = self.follow.as_mut() {
            f.adopted = None;
        }
        self.last_sample_s = None;
        self.applied_s.clear();
        self.setup.restart_stream();
    }

    /// Handle an operator command at `now_s`.
    pub fn on_command(&mut self, cmd: EngineCommand, now_s: f64) -> Effects {
        match cmd {
            EngineCommand::Calibrate(req) => self.calibrate(req, now_s),
            EngineCommand::RecordStart { dir } => self.start_recording(dir),
            EngineCommand::RecordStop => self.stop_recording(),
            EngineCommand::RecordToggle if self.recordings.active().is_some() => {
                self.stop_recording()
            }
            EngineCommand::RecordToggle => self.start_recording(None),
            EngineCommand::Marker { label } => Effects::reply(self.marker(label, now_s)),
            EngineCommand::Identify(switch) => self.identify(switch),
            EngineCommand::Assign(step) => self.assign(step, now_s),
            EngineCommand::SaveSubject => self.save_subject(),
        }
    }

    fn calibrate(&mut self, req: CalibrationRequest, now_s: f64) -> Effects {
        if matches!(
            req,
            CalibrationRequest::Guided | CalibrationRequest::TPoseOnly
        ) && self.follow.is_some()
        {
            self.user_calibrated = true;
        }
        let solves = matches!(
            req,
            CalibrationRequest::Guided
                | CalibrationRequest::TPoseOnly
                | CalibrationRequest::HeadingReset
        );
        let missing = self.pipeline.unmapped_segments();
        if solves && !missing.is_empty() {
            let names: Vec<String> = missing.iter().map(ToString::to_string).collect();
            return Effects::reply(Err(format!(
                "not calibrating: nothing mapped to {} (see [[sensor]] in the config)",
                names.join(", ")
            )));
        }
        if req == CalibrationRequest::HeadingReset {
            let Some(current) = self.calibrations.current() else {
                return Effects::reply(Err("heading reset needs a calibration first".into()));
            };
            if current.calibration.heading_unobservable() {
                return Effects::reply(Err(
                    "a heading reset re-solves the headings from a T-pose, which cannot see the \
                     arm sensors' headings with independent headings: calibrate with c (T-pose \
                     then N-pose)"
                        .into(),
                ));
            }
        }
        if req == CalibrationRequest::Cancel
            && let Some(fx) = self.cancel_setup()
        {
            return fx;
        }
        if self.setup.cue().is_some() && req != CalibrationRequest::Undo {
            return Effects::reply(Err(
                "the sensor assignment is running: let it finish or cancel it (Esc)".into(),
            ));
        }
        match req {
            CalibrationRequest::Magnetometer => self.start_mag_capture(now_s),
            CalibrationRequest::Cancel if self.mag_capture.take().is_some() => {
                log::info!("magnetometer calibration cancelled");
            }
            CalibrationRequest::Undo => {
                let map = self.sensor_map();
                if let Err(why) = self.calibrations.can_undo(&map) {
                    log::info!("calibration: {why}");
                    return Effects::reply(Err(why));
                }
                let mut fx = Effects::default();
                if let Some(change) = self.calibrations.request(req, now_s, &map) {
                    self.calibration_changed(change, now_s, &mut fx);
                }
                fx.reply = Some(Ok(request_name(req).into()));
                return fx;
            }
            _ => {
                let map = self.sensor_map();
                self.calibrations.request(req, now_s, &map);
            }
        }
        Effects::reply(Ok(request_name(req).into()))
    }

    /// Advance time-driven state once per front-end frame at `now_s`.
    pub fn on_frame(&mut self, now_s: f64) -> Effects {
        let mut fx = Effects::default();
        self.tick_mag_capture(now_s, &mut fx);
        let map = self.sensor_map();
        if let Some(change) = self.calibrations.tick(now_s, &map) {
            self.calibration_changed(change, now_s, &mut fx);
        }
        self.tick_setup(now_s);
        let cue = self.setup.cue().or(self.calibration_cue());
        if cue != self.cue {
            self.cue = cue;
            let mut bytes = Vec::new();
            crate::protocol::frame::encode_cue(self.cue, &mut bytes);
            fx.commands.push(Command::Send(bytes));
        }
        let mut wanted: Vec<usize> = Vec::new();
        for (i, s) in self.sinks.iter_mut().enumerate() {
            if s.wants_status(now_s) {
                wanted.push(i);
            }
        }
        if !wanted.is_empty() {
            let status = self.status(now_s);
            for i in wanted {
                self.sinks[i].status(&status);
            }
        }
        fx
    }

    fn current_calibration(&self) -> Option<Calibration> {
        self.calibrations.current().map(|c| c.calibration.clone())
    }

    fn link_changed(&mut self, state: &LinkState, now_s: f64) {
        let was_connected = matches!(self.last_link, Some(LinkState::Connected { .. }));
        let reconnect =
            matches!(state, LinkState::Connected { .. }) && !was_connected && self.ever_connected;
        if let Some(r) = self.recordings.active() {
            match state {
                LinkState::Disconnected { reason } if was_connected => r.event(
                    now_s,
                    SessionEvent::Disconnected {
                        reason: reason.clone(),
                    },
                ),
                LinkState::Connected { .. } if reconnect => {
                    r.event(now_s, SessionEvent::Reconnected)
                }
                _ => {}
            }
        }
        if matches!(state, LinkState::Connected { .. }) {
            self.ever_connected = true;
            self.first_connected_s.get_or_insert(now_s);
        }
        self.last_link = Some(state.clone());
    }

    /// Mapped sensors that have not sent one sample although the source has been connected
    /// for [`ABSENT_AFTER_S`] (a sensor that is not wired, not powered, or mapped to the wrong
    /// id); empty before that.
    pub fn absent_sensors(&self, now_s: f64) -> Vec<AbsentSensor> {
        let Some(since) = self
            .first_connected_s
            .filter(|t| now_s - t >= ABSENT_AFTER_S)
        else {
            return Vec::new();
        };
        let stock = self.one_sensor_stock_stream(now_s);
        self.pipeline
            .sensors()
            .filter(|(id, _)| {
                self.health
                    .sensor(*id, now_s)
                    .is_none_or(|h| h.samples == 0)
            })
            .map(|(id, segment)| AbsentSensor {
                id,
                segment,
                for_s: now_s - since,
                listed: self
                    .device
                    .as_ref()
                    .map(|d| d.sensors.iter().any(|s| s.id == id)),
                stock_stream: stock,
            })
            .collect()
    }

    /// The protocol of a stock i2cdevlib sketch's stream (teapot, text) carrying one sensor:
    /// the other sensors need the armcap firmware, whatever the wiring.
    fn one_sensor_stock_stream(&self, now_s: f64) -> Option<crate::protocol::Protocol> {
        use crate::protocol::Protocol;
        let protocol = self.link()?.protocol;
        let snapshot = self.health.snapshot(now_s);
        let streaming = snapshot.sensors.iter().filter(|s| s.samples > 0).count();
        (matches!(protocol, Protocol::Teapot | Protocol::Text) && streaming == 1)
            .then_some(protocol)
    }

    fn marker(&mut self, label: Option<String>, now_s: f64) -> Result<String, String> {
        let Some(r) = self.active_recording_mut() else {
            return Err("a marker goes into a recording: start one first (r)".into());
        };
        let label = r.next_marker_label(label);
        r.event(
            now_s,
            SessionEvent::Marker {
                label: label.clone(),
            },
        );
        log::info!("{label} at {now_s:.2} s");
        Ok(format!("{label} at {now_s:.2} s"))
    }
}

/// Operator-facing name of a calibration request.
fn request_name(r: CalibrationRequest) -> &'static str {
    match r {
        CalibrationRequest::Guided => "guided calibration started",
        CalibrationRequest::TPoseOnly => "T-pose calibration started",
        CalibrationRequest::HeadingReset => "heading reset started",
        CalibrationRequest::Cancel => "cancelled",
        CalibrationRequest::Undo => "undo",
        CalibrationRequest::Magnetometer => "magnetometer calibration started",
    }
}
