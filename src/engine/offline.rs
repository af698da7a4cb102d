//! A recorded session (or a quaternion CSV) through the engine at full speed with no clock:
//! what `export` and `process` run. The same decoder chain, fusion, calibration and sampler as
//! the live monitor, so the files say what the operator saw.
//!
//! Owns: reading what a session carried in (its `start` event: host filter states and output
//! rate; its `calibrated` events: the calibrations in force and when), the calibration choice
//! (recorded; or re-solved through the engine from `--calibrate POSE@T`, or from the pose times
//! of a session written before calibrations were recorded), and overriding the fusion
//! (`--fusion`, `--offline`). Must not own file layouts ([`crate::recording`]) or geometry.

use glam::DQuat;

use super::feed::{Fed, SessionFeed};
use super::{Engine, EngineOptions, OutputFrame, Sampling};
use crate::acquisition::{Event, LinkState, TimedSample};
use crate::calibration::Pose;
pub use crate::calibration::Timeline;
use crate::config::Config;
use crate::fusion::{self, FilterSeed, Mode};
use crate::kinematics::{BodySegment, quat_to_wxyz};
use crate::protocol::Sample;
use crate::recording::RecordingError;
use crate::recording::offline as legacy;
use crate::recording::session::{SampleRow, Session, SessionEvent, TimedEvent};

/// Most output frames one offline run may make (about 5.5 h at 100 Hz): every frame is held in
/// memory, and their number comes from input (duration × `--rate`), so it is bounded first.
pub const MAX_FRAMES: f64 = 2.0e6;

/// What a session's events say the engine carried in and did.
#[derive(Clone, Debug, Default)]
pub struct SessionPlan {
    /// Host filter states at the start (from the `start` event).
    pub seeds: Vec<FilterSeed>,
    /// The elbow heading correction's state at the start.
    pub heading_seed: Option<serde_json::Value>,
    /// The live engine's output rate, Hz.
    pub output_rate_hz: Option<f64>,
    /// The recorded calibrations (`calibrated` events), if any were recorded.
    pub timeline: Option<Timeline>,
    /// The session only has pose times (written before calibrations were recorded).
    pub legacy_poses: bool,
    /// Marker times, s.
    pub markers: Vec<f64>,
    /// Times of the T-poses captured during the session (solved or legacy pose events), s.
    pub tpose_times: Vec<f64>,
}

/// Read the plan out of a session's events.
pub fn plan(events: &[TimedEvent]) -> SessionPlan {
    let mut p = SessionPlan::default();
    let mut entries = Vec::new();
    for e in events {
        match &e.event {
            SessionEvent::Start {
                output_rate_hz,
                fusion,
                heading,
            } => {
                p.seeds = fusion.clone();
                // A damaged file's rate (negative, 1e300) never becomes a grid.
                p.output_rate_hz = output_rate_hz.filter(|r| super::sampler::is_grid_rate(*r));
                p.heading_seed = heading.clone();
            }
            SessionEvent::Calibrated {
                calibration,
                poses,
                made_at_s,
                ..
            } => {
                // A damaged file's time (not finite, after the event) is not believed.
                let made = made_at_s.filter(|m| m.is_finite() && *m <= e.t);
                entries.push((e.t, calibration.as_deref().cloned(), made));
                let tposes = poses.iter().filter(|pt| pt.pose == Pose::TPose);
                p.tpose_times.extend(tposes.map(|pt| pt.t));
            }
            SessionEvent::Calibration { pose, .. } => {
                p.legacy_poses = true;
                if pose.parse() == Ok(Pose::TPose) {
                    p.tpose_times.push(e.t);
                }
            }
            SessionEvent::HeadingReset { .. } => p.legacy_poses = true,
            SessionEvent::Marker { .. } => p.markers.push(e.t),
            _ => {}
        }
    }
    entries.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Uncalibrated stretches before the first calibration take it (the opening T-pose, captured
    // before its solve finished, is calibrated too): "before the first entry, the first applies".
    let timeline = Timeline::from_made_entries(entries);
    if !timeline.is_empty() {
        p.timeline = Some(timeline);
        p.legacy_poses = false;
    }
    p
}

/// How to run a session offline.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OfflineOptions {
    /// Re-solve from these poses (session seconds) instead of the recorded calibrations.
    pub calibrate: Vec<(Pose, f64)>,
    /// Output instants; `None` = a grid at the live engine's rate (else the device's, else
    /// estimated from the samples).
    pub sampling: Option<Sampling>,
    /// Use this orientation source for every sensor instead of the recorded one.
    pub fusion: Option<Mode>,
    /// Use the non-causal (forward–backward) fusion estimator for host-fused sensors.
    pub offline_fusion: bool,
    /// The elbow heading correction exactly as the live monitor applied it (causal) instead
    /// of the forward–backward smoothed one.
    pub causal: bool,
    /// The calibration to apply when neither `calibrate` nor the input says one (a subject
    /// profile's, for a CSV).
    pub calibration: Option<crate::calibration::Calibration>,
}

/// What an offline run reads: a session's events in order (its samples and device messages,
/// [`super::feed`]), or a CSV's rows as samples; and what the source said about them.
#[derive(Debug, Default)]
pub struct OfflineInput {
    /// The events, in arrival order.
    pub fed: Vec<Fed>,
    /// The session's events (empty for a CSV).
    pub events: Vec<TimedEvent>,
    /// What reading them met, for the operator.
    pub notes: Vec<String>,
    /// The device's nominal rate, Hz, if its HELLO is known.
    pub device_rate_hz: Option<f64>,
}

/// What an offline run produced.
#[derive(Debug, Default)]
pub struct OfflineRun {
    /// What the session's events said (markers, T-pose times, …).
    pub plan: SessionPlan,
    /// Output frames, in time order.
    pub frames: Vec<OutputFrame>,
    /// The calibrations applied (`None`: uncalibrated run).
    pub timeline: Option<Timeline>,
    /// Output rate of a grid run, Hz.
    pub rate_hz: Option<f64>,
    /// What the run had to decide, for the operator (stderr).
    pub notes: Vec<String>,
    /// Samples the session holds that were not usable orientations (counted, skipped).
    pub invalid_samples: u64,
}

/// The session's samples as timed events, decoded from `raw.bin` with the recorded protocol
/// (falling back to `samples.csv` for sessions without raw bytes), as [`super::feed`] reads them.
pub fn session_samples(session: &Session) -> Result<Vec<TimedSample>, RecordingError> {
    Ok(session_samples_with_notes(session)?.0)
}

/// [`session_samples`], and what reading them met, for the operator: corrupt stretches of
/// `raw.bin` skipped, a cut-short tail, rows of `samples.csv` skipped as unusable.
pub fn session_samples_with_notes(
    session: &Session,
) -> Result<(Vec<TimedSample>, Vec<String>), RecordingError> {
    let (feed, notes) = SessionFeed::open(session)?;
    let samples = feed
        .all()
        .into_iter()
        .filter_map(|f| match f.event {
            Event::Sample(ts) => Some(ts),
            _ => None,
        })
        .collect();
    Ok((samples, notes))
}

/// The samples among `fed`.
fn samples(fed: &[Fed]) -> impl Iterator<Item = &TimedSample> {
    fed.iter().filter_map(|f| match &f.event {
        Event::Sample(ts) => Some(ts),
        _ => None,
    })
}

/// Samples of sensor ids the configuration does not map: the engine ignores them; say so.
fn unmapped_note(cfg: &Config, fed: &[Fed]) -> Option<String> {
    let mut ids = std::collections::BTreeSet::new();
    let mut n = 0;
    for ts in samples(fed) {
        let id = ts.sample.sensor_id;
        if !cfg.sensors.iter().any(|s| s.id == id) {
            ids.insert(id);
            n += 1;
        }
    }
    let ids: Vec<String> = ids.iter().map(u8::to_string).collect();
    (n > 0).then(|| {
        format!(
            "{n} sample(s) from sensors the session does not map (ids {}) ignored",
            ids.join(", ")
        )
    })
}

/// Run `fed` (in arrival order) through an engine for `cfg`.
struct Drive<'a> {
    cfg: &'a Config,
    fed: &'a [Fed],
    seeds: &'a [FilterSeed],
    heading_seed: Option<&'a serde_json::Value>,
}

impl Drive<'_> {
    /// One pass: every event into the engine at its arrival time, with `follow` as the
    /// calibrations in force.
    fn run(&self, sampling: Option<Sampling>, follow: Option<&Timeline>) -> Engine {
        let opts = EngineOptions {
            sampling,
            collect_frames: true,
            max_hold_s: if sampling == Some(Sampling::EachInstant) {
                f64::INFINITY
            } else {
                super::MAX_HOLD_S
            },
            ..EngineOptions::default()
        };
        let mut e = Engine::new(self.cfg, opts);
        for seed in self.seeds {
            e.pipeline_mut().apply_fusion_seed(seed);
        }
        if let Some(h) = self.heading_seed {
            e.pipeline_mut().apply_heading_seed(h);
        }
        if let Some(t) = follow {
            e.follow_recorded(t.clone());
        }
        let link = Event::Link(LinkState::Connected {
            path: "session".into(),
        });
        e.on_acquisition_event(&link, 0.0);
        for f in self.fed {
            e.on_acquisition_event(&f.event, f.at_s);
        }
        e.finish();
        e
    }

    /// Every usable orientation the engine computed within `±half_s` of any of `times`, as
    /// rows the calibration captures read.
    fn orientations_near(&self, times: &[f64], half_s: f64) -> Vec<SampleRow> {
        let near = |t: f64| {
            times
                .iter()
                .any(|c| crate::calibration::in_window(t, *c, half_s))
        };
        let mut e = Engine::new(self.cfg, EngineOptions::default());
        for seed in self.seeds {
            e.pipeline_mut().apply_fusion_seed(seed);
        }
        let mut rows = Vec::new();
        for f in self.fed {
            e.on_acquisition_event(&f.event, f.at_s);
            let Event::Sample(ts) = &f.event else {
                continue;
            };
            if !near(ts.host_time_s) {
                continue;
            }
            let p = e.pipeline();
            let Some((_, seg)) = p.sensors().find(|(id, _)| *id == ts.sample.sensor_id) else {
                continue;
            };
            let fresh = p.orientation_time_s(seg) == Some(ts.host_time_s);
            if let (true, Some(q)) = (fresh, p.raw_orientation(seg)) {
                rows.push(orientation_row(ts.host_time_s, seg, q));
            }
        }
        rows
    }
}

fn orientation_row(t_s: f64, seg: BodySegment, q: DQuat) -> SampleRow {
    SampleRow {
        t_s,
        sensor: seg.to_string(),
        sample: Sample {
            quat_wxyz: Some(quat_to_wxyz(q)),
            ..Sample::default()
        },
    }
}

/// Run `session` offline with `cfg` (the session's configuration with the caller's overrides).
pub fn run_session(
    session: &Session,
    cfg: &Config,
    opts: &OfflineOptions,
) -> Result<OfflineRun, RecordingError> {
    let (feed, notes) = SessionFeed::open(session)?;
    if feed.is_empty() {
        return Err(RecordingError::Unsupported(SessionFeed::EMPTY.into()));
    }
    let input = OfflineInput {
        fed: feed.all(),
        events: session.events()?,
        notes,
        device_rate_hz: device_rate_hz(session),
    };
    run(cfg, input, opts)
}

/// Run `input` offline with `cfg`: the one path every offline command takes (`export`,
/// `process` of a session or of a CSV), the same engine and the same re-solve.
pub fn run(
    cfg: &Config,
    input: OfflineInput,
    opts: &OfflineOptions,
) -> Result<OfflineRun, RecordingError> {
    let OfflineInput {
        mut fed,
        events,
        mut notes,
        device_rate_hz,
    } = input;
    let plan = plan(&events);
    let mut cfg = cfg.clone();
    let mut seeds = plan.seeds.clone();
    if let Some(mode) = opts.fusion {
        for s in &mut cfg.sensors {
            s.fusion = mode;
        }
    }
    if opts.offline_fusion {
        precompute_offline_fusion(&mut cfg, &mut fed, &mut notes);
        seeds.clear();
    }
    if opts.fusion.is_some() && !seeds.is_empty() {
        seeds.retain(|s| {
            cfg.sensors
                .iter()
                .any(|c| c.id == s.sensor_id && c.fusion != Mode::Board)
        });
    }
    let drive = Drive {
        cfg: &cfg,
        fed: &fed,
        seeds: &seeds,
        heading_seed: plan.heading_seed.as_ref().filter(|_| !opts.offline_fusion),
    };
    let timeline = choose_timeline(&drive, &events, &plan, opts, &mut notes)?;
    let sampling = opts
        .sampling
        .or(plan
            .output_rate_hz
            .map(|rate_hz| Sampling::Grid { rate_hz }))
        .or(device_rate_hz.map(|rate_hz| Sampling::Grid { rate_hz }))
        .or(estimate_rate_hz(samples(&fed)).map(|rate_hz| Sampling::Grid { rate_hz }));
    if let Some(Sampling::Grid { rate_hz }) = sampling {
        check_frame_count(&fed, rate_hz)?;
    }
    let mut engine = drive.run(sampling, timeline.as_ref());
    let mut frames = engine.take_frames();
    let correction = cfg.heading_correction_mode();
    let on = correction != crate::heading::HeadingCorrection::Off;
    if let (true, false, Some(t)) = (on, opts.causal, &timeline) {
        super::heading::smooth_headings(&mut frames, t, &cfg.body(), correction);
        notes.push(format!(
            "{correction} heading correction: forward–backward smoothed (--causal: as live)"
        ));
    }
    let rate_hz = match engine.sampling() {
        Some(Sampling::Grid { rate_hz }) => Some(rate_hz),
        _ => None,
    };
    let invalid_samples = engine
        .health()
        .snapshot(f64::INFINITY)
        .sensors
        .iter()
        .map(|s| s.invalid)
        .sum();
    if invalid_samples > 0 {
        notes.push(format!(
            "{invalid_samples} sample(s) not usable as orientations (invalid quaternion or \
             impossible raw values): skipped and counted"
        ));
    }
    if let Some(note) = unmapped_note(&cfg, &fed) {
        notes.push(note);
    }
    Ok(OfflineRun {
        plan,
        frames,
        timeline,
        rate_hz,
        notes,
        invalid_samples,
    })
}

/// The calibrations a replay of `session` follows: the recorded ones, or for a session written
/// before they were stored, re-solved from its pose times through the engine. With the notes
/// for the operator.
pub fn recorded_timeline(
    session: &Session,
    cfg: &Config,
) -> Result<(Option<Timeline>, Vec<String>), RecordingError> {
    let events = session.events()?;
    let plan = plan(&events);
    let mut notes = Vec::new();
    if plan.timeline.is_some() || !plan.legacy_poses {
        return Ok((plan.timeline, notes));
    }
    let fed = SessionFeed::open(session)?.0.all();
    let drive = Drive {
        cfg,
        fed: &fed,
        seeds: &plan.seeds,
        heading_seed: plan.heading_seed.as_ref(),
    };
    let t = choose_timeline(
        &drive,
        &events,
        &plan,
        &OfflineOptions::default(),
        &mut notes,
    )?;
    Ok((t, notes))
}

/// The fastest sensor's nominal rate from the device's HELLO in the session's metadata, Hz.
fn device_rate_hz(session: &Session) -> Option<f64> {
    let d = session.meta.device.as_ref()?;
    let r = d
        .sensors
        .iter()
        .map(|s| f64::from(s.rate_hz))
        .fold(0.0, f64::max);
    (r > 0.0).then_some(r.clamp(super::sampler::MIN_RATE_HZ, super::sampler::MAX_RATE_HZ))
}

/// The reciprocal of the median interval between one sensor's consecutive samples, rounded to
/// 0.1 Hz.
pub fn estimate_rate_hz<'a>(samples: impl Iterator<Item = &'a TimedSample>) -> Option<f64> {
    let pairs: Vec<(u8, f64)> = samples
        .map(|s| (s.sample.sensor_id, s.host_time_s))
        .collect();
    super::rate::median_rate_hz(&pairs)
        .map(|r| r.clamp(super::sampler::MIN_RATE_HZ, super::sampler::MAX_RATE_HZ))
}

/// Refuse a grid so dense it could not be held in memory.
fn check_frame_count(fed: &[Fed], rate_hz: f64) -> Result<(), RecordingError> {
    let (Some(a), Some(b)) = (samples(fed).next(), samples(fed).last()) else {
        return Ok(());
    };
    let frames = (b.host_time_s - a.host_time_s).abs() * rate_hz;
    if !frames.is_finite() || frames > MAX_FRAMES {
        return Err(RecordingError::Unsupported(format!(
            "{rate_hz} Hz over {:.1} s would be {frames:.0} frames (at most {MAX_FRAMES:.0}); \
             choose a lower --rate",
            b.host_time_s - a.host_time_s
        )));
    }
    Ok(())
}

/// The calibrations to apply: `--calibrate` re-solved through the engine, else the recorded
/// ones, else (older sessions) re-solved from the recorded pose times.
fn choose_timeline(
    drive: &Drive,
    events: &[TimedEvent],
    plan: &SessionPlan,
    opts: &OfflineOptions,
    notes: &mut Vec<String>,
) -> Result<Option<Timeline>, RecordingError> {
    let settings = drive.cfg.calibration_settings();
    let arms = drive.cfg.body.arms();
    if !opts.calibrate.is_empty() {
        let times: Vec<f64> = opts.calibrate.iter().map(|(_, t)| *t).collect();
        let rows = drive.orientations_near(&times, settings.window_half_s);
        let t = legacy::from_flags(&rows, &opts.calibrate, arms, &settings)?;
        return Ok(Some(t));
    }
    if let Some(t) = &plan.timeline {
        return Ok(Some(t.clone()));
    }
    if !plan.legacy_poses {
        return Ok(opts.calibration.clone().map(Timeline::fixed));
    }
    notes.push(
        "this session was recorded before calibrations were stored: re-solving them from \
         the recorded pose times"
            .into(),
    );
    let times: Vec<f64> = events
        .iter()
        .filter(|e| {
            matches!(
                e.event,
                SessionEvent::Calibration { .. } | SessionEvent::HeadingReset { .. }
            )
        })
        .map(|e| e.t)
        .collect();
    let rows = drive.orientations_near(&times, settings.window_half_s);
    legacy::from_events(&rows, events, arms, &settings)
}

/// Replace host-fused sensors' samples by the non-causal estimator's orientations (then used as
/// board quaternions).
fn precompute_offline_fusion(cfg: &mut Config, fed: &mut [Fed], notes: &mut Vec<String>) {
    let mut samples: Vec<&mut TimedSample> = fed
        .iter_mut()
        .filter_map(|f| match &mut f.event {
            Event::Sample(ts) => Some(ts),
            _ => None,
        })
        .collect();
    for sc in &mut cfg.sensors {
        if sc.fusion == Mode::Board {
            continue;
        }
        let idx: Vec<usize> = (0..samples.len())
            .filter(|&i| {
                let s = &samples[i].sample;
                s.sensor_id == sc.id && s.gyro_radps.is_some() && s.accel_mps2.is_some()
            })
            .collect();
        let raw: Vec<fusion::samples::RawSample> = idx
            .iter()
            .map(|&i| {
                let s = &samples[i].sample;
                fusion::samples::RawSample {
                    sensor: None,
                    t_s: samples[i].host_time_s,
                    gyro_radps: s.gyro_radps.unwrap_or_default(),
                    accel_mps2: s.accel_mps2.unwrap_or_default(),
                    mag_ut: s.mag_ut,
                }
            })
            .collect();
        let dt = median_dt(&raw).unwrap_or(0.01);
        let est = fusion::offline::estimate(&raw, dt, &fusion::Settings::DEFAULT);
        let quats = if sc.fusion == Mode::Host9d {
            &est.quat_9d
        } else {
            &est.quat_6d
        };
        for (k, &i) in idx.iter().enumerate() {
            samples[i].sample.quat_wxyz = quats.get(k).copied();
        }
        notes.push(format!(
            "sensor {}: non-causal {} fusion over {} samples",
            sc.id,
            sc.fusion,
            idx.len()
        ));
        sc.fusion = Mode::Board;
    }
}

fn median_dt(raw: &[fusion::samples::RawSample]) -> Option<f64> {
    let mut d: Vec<f64> = raw
        .windows(2)
        .map(|w| w[1].t_s - w[0].t_s)
        .filter(|d| *d > 0.0 && d.is_finite())
        .collect();
    d.sort_by(f64::total_cmp);
    d.get(d.len() / 2).copied()
}
