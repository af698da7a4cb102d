//! `armcap export` and `armcap process DIR`: a session through the engine offline
//! ([`super::offline`]), its output frames handed to the file writers of
//! [`crate::recording`].
//!
//! Owns the choice of configuration for an export (the session's, with the caller's overrides)
//! and which frames each format takes. Must not own file layouts or geometry.

use std::fmt::Write as _;

use super::offline::{OfflineOptions, OfflineRun, run_session};
use super::{OutputFrame, Sampling};
use crate::calibration::{HeadingMode, Pose};
use crate::config::Config;
use crate::fusion::Mode;
use crate::kinematics::{Side, quat_to_wxyz};
use crate::recording::RecordingError;
use crate::recording::bvh::{BvhBody, write_bvh_body};
use crate::recording::mot::write_mot;
use crate::recording::session::{Session, SessionMeta};
use crate::recording::sto::{BodyStoRow, body_imu_names, write_sto_body};

/// Frame rate written into BVH/STO headers when a run had no grid (too few samples), Hz.
pub const FALLBACK_RATE_HZ: f64 = 100.0;

/// Output formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// The joint-angle CSV (`armcap process`'s columns), on the grid.
    Csv,
    /// Biovision hierarchy, on the grid.
    Bvh,
    /// OpenSense orientations.
    Sto,
    /// OpenSim motion of the model's coordinates ([`crate::recording::osim::COORDINATES`]).
    Mot,
    /// OpenSim model of the subject's arm ([`crate::recording::osim`]).
    Osim,
    /// Range-of-motion summary of every angle, per side, over the session and per marker
    /// interval ([`crate::recording::rom`]), from every sample instant.
    Rom,
}

impl Format {
    /// True for the formats computed from calibrated joint angles.
    pub fn needs_calibration(self) -> bool {
        matches!(self, Format::Csv | Format::Bvh | Format::Mot | Format::Rom)
    }
}

/// Name line of the MOT export.
pub const MOT_NAME: &str = "armcap_coordinates";

/// What the STO export says when it cannot put the columns in one earth frame.
const STO_NEEDS_CALIBRATION: &str = "OpenSense reads every column of an orientation file in one \
     earth frame, but these sensors have independent headings and no calibration says how they \
     differ; pass --calibrate tpose@T --calibrate npose@T (T in session seconds), or \
     --heading shared if the orientations already share one heading (9-axis fusion)";

/// Why `--segments` is refused for the ROM summary.
const ROM_SEGMENTS: &str = "--segments has no effect on --format rom: joint angles do not \
     depend on segment lengths (joint positions do, and the summary holds none)";

/// What the STO export says when it does not know where the T-pose is.
const STO_NEEDS_TPOSE: &str = "IMUPlacer calibrates on the first row, which must show the \
     T-pose, and this session does not hold the calibration's T-pose: pass --from T (session \
     seconds) at a moment the subject holds the T-pose, or --calibrate tpose@T";

impl ExportOptions {
    /// The flags that override the session's configuration.
    pub fn overrides(&self) -> crate::config::Overrides {
        crate::config::Overrides {
            side: self.side,
            heading: self.heading,
            heading_correction: self.heading_correction,
            segments_m: self.segments_m.map(|l| l.map(Some)),
            torso_forward: self.torso_forward,
            stillness_deg: self.stillness_deg,
            ..crate::config::Overrides::default()
        }
    }
}

/// What `export`/`process DIR` flags override.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExportOptions {
    /// `--calibrate POSE@T` (session seconds); empty = the recorded calibrations.
    pub calibrate: Vec<(Pose, f64)>,
    /// `--heading`.
    pub heading: Option<HeadingMode>,
    /// `--side`.
    pub side: Option<Side>,
    /// `--segments L1,L2,L3,L4`, metres.
    pub segments_m: Option<[f64; 4]>,
    /// `--rate`, Hz (default: the live engine's output rate).
    pub rate_hz: Option<f64>,
    /// `--fusion`: every sensor's orientation source instead of the recorded one.
    pub fusion: Option<Mode>,
    /// `--offline`: the non-causal fusion estimator for host-fused sensors.
    pub offline_fusion: bool,
    /// `--torso-forward` (`+z`, …) for re-solved calibrations.
    pub torso_forward: Option<crate::kinematics::Axis>,
    /// `--stillness-deg` for re-solved calibrations.
    pub stillness_deg: Option<f64>,
    /// `--from T`: the file starts at the first frame at or after this session time, s (STO
    /// default: the calibration's T-pose).
    pub from_t_s: Option<f64>,
    /// `--heading-correction`: instead of the session's.
    pub heading_correction: Option<crate::heading::HeadingCorrection>,
    /// `--causal`: the elbow heading correction as the live monitor applied it.
    pub causal: bool,
}

/// The configuration a session was recorded with, checked, with `opts` applied on top, and
/// what the operator should know about where it came from.
///
/// `meta.json` is input, never trusted: its side, heading and sensor map are typed (a damaged
/// value is refused when the session is opened, with the field and line named), its segment
/// lengths must be lengths a body can have, and its configuration snapshot (`config_toml`)
/// must parse, validate and agree with them. What fails is refused with the field named; a
/// flag that overrides the field (`--side`, `--heading`, `--segments`) is the way past it. A
/// session without a snapshot runs on the built-in defaults with its own body fields, and
/// says so.
pub fn session_config(
    meta: &SessionMeta,
    opts: &ExportOptions,
) -> Result<(Config, Vec<String>), RecordingError> {
    let lengths = opts.segments_m.unwrap_or(meta.segment_lengths_m);
    checked_lengths(lengths).map_err(|why| RecordingError::BadMeta {
        reason: format!("segment_lengths_m: {why} (pass --segments L1,L2,L3,L4 to give them)"),
    })?;
    let mut notes = Vec::new();
    let mut cfg = if meta.config_toml.trim().is_empty() {
        notes.push(
            "meta.json holds no configuration snapshot: the built-in defaults apply, with the \
             session's side, heading, segment lengths and sensor map"
                .to_string(),
        );
        let mut c = Config::default();
        c.set_arms(meta.arms());
        c.sensors = sensors_of(meta, &c);
        c
    } else {
        let path = std::path::Path::new("meta.json:config_toml");
        let c =
            crate::config::parse(path, &meta.config_toml).map_err(|e| RecordingError::BadMeta {
                reason: format!(
                    "the configuration it was recorded with is damaged: {e}; repair meta.json \
                     or record the session again"
                ),
            })?;
        agree(meta, &c, opts)?;
        c
    };
    cfg.body.side = meta.side;
    cfg.body.arms = meta.arms;
    cfg.calibration.heading = meta.heading;
    cfg.body.segments_m = meta.segment_lengths_m;
    cfg.body.segments_left_m = meta.segment_lengths_left_m;
    opts.overrides().apply(&mut cfg);
    Ok((cfg, notes))
}

/// Longest segment a body can have, m (the configuration's bound on `body.segments_m`).
const MAX_SEGMENT_M: f64 = 2.0;

/// Segment lengths a body can have: finite, in (0, [`MAX_SEGMENT_M`]).
fn checked_lengths(l: [f64; 4]) -> Result<(), String> {
    match l
        .iter()
        .position(|v| !(v.is_finite() && *v > 0.0 && *v < MAX_SEGMENT_M))
    {
        None => Ok(()),
        Some(i) => Err(format!(
            "L{} = {} m is not a length in (0, {MAX_SEGMENT_M}) m",
            i + 1,
            crate::input::shown(l[i])
        )),
    }
}

/// The sensor map of `meta` as configuration entries (every other field from `base`'s).
fn sensors_of(meta: &SessionMeta, base: &Config) -> Vec<crate::config::SensorConfig> {
    let fusion = base.sensors.first().map(|s| s.fusion).unwrap_or_default();
    meta.sensors
        .iter()
        .map(|(id, segment)| crate::config::SensorConfig {
            id: *id,
            segment: *segment,
            fusion,
        })
        .collect()
}

/// `meta.json`'s own fields must say what its snapshot says (one recorder writes both; a
/// difference is damage or a hand edit, and neither can be preferred silently).
fn agree(meta: &SessionMeta, c: &Config, opts: &ExportOptions) -> Result<(), RecordingError> {
    let differ = |field: &str, own: String, snap: String, flag: &str| RecordingError::BadMeta {
        reason: format!(
            "{field} is {own} but the configuration it was recorded with says {snap} (a \
             damaged or edited file; pass {flag} to choose)"
        ),
    };
    if opts.side.is_none() && meta.side != c.body.side {
        let (own, snap) = (meta.side.to_string(), c.body.side.to_string());
        return Err(differ("side", own, snap, "--side"));
    }
    if opts.heading.is_none() && meta.heading != c.calibration.heading {
        let (own, snap) = (meta.heading.to_string(), c.calibration.heading.to_string());
        return Err(differ("heading", own, snap, "--heading"));
    }
    if opts.segments_m.is_none() && meta.segment_lengths_m != c.body.segments_m {
        let show = |l: [f64; 4]| l.map(crate::input::shown).join(",");
        let (own, snap) = (show(meta.segment_lengths_m), show(c.body.segments_m));
        return Err(differ("segment_lengths_m", own, snap, "--segments"));
    }
    if opts.side.is_none() && meta.arms() != c.body.arms() {
        let (own, snap) = (meta.arms().to_string(), c.body.arms().to_string());
        return Err(differ("arms", own, snap, "--arms"));
    }
    let snap: std::collections::BTreeMap<u8, crate::kinematics::BodySegment> = c
        .sensor_map()
        .into_iter()
        .map(|(id, s, _)| (id, s))
        .collect();
    if meta.sensors != snap {
        let show = |m: &std::collections::BTreeMap<u8, crate::kinematics::BodySegment>| {
            m.iter()
                .map(|(id, s)| format!("{id} {s}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        return Err(RecordingError::BadMeta {
            reason: format!(
                "sensors ({}) differ from the configuration it was recorded with ({}): a \
                 damaged or edited file",
                show(&meta.sensors),
                show(&snap)
            ),
        });
    }
    Ok(())
}

/// Run `session` through the engine for `opts`.
pub fn run(
    session: &Session,
    opts: &ExportOptions,
) -> Result<(Config, OfflineRun), RecordingError> {
    let (cfg, notes) = session_config(&session.meta, opts)?;
    refuse_idle_flags(&cfg, opts)?;
    let offline = OfflineOptions {
        calibrate: opts.calibrate.clone(),
        sampling: opts.rate_hz.map(|rate_hz| Sampling::Grid { rate_hz }),
        fusion: opts.fusion,
        offline_fusion: opts.offline_fusion,
        causal: opts.causal,
        calibration: None,
    };
    let mut run = run_session(session, &cfg, &offline)?;
    run.notes.splice(0..0, notes);
    Ok((cfg, run))
}

/// Export `session` as `format`: the whole file as text (same input, same bytes), and the
/// notes for the operator.
pub fn export_session(
    session: &Session,
    format: Format,
    opts: &ExportOptions,
) -> Result<(String, Vec<String>), RecordingError> {
    let mut out = String::new();
    if format == Format::Osim {
        refuse_motion_flags(opts)?;
        let (cfg, notes) = session_config(&session.meta, opts)?;
        crate::recording::osim::write_osim_body(&mut out, &cfg.body());
        return Ok((out, notes));
    }
    if format == Format::Rom && opts.segments_m.is_some() {
        return Err(RecordingError::Unsupported(ROM_SEGMENTS.into()));
    }
    let (cfg, run) = run(session, opts)?;
    if format.needs_calibration() && run.timeline.is_none() {
        return Err(RecordingError::Unsupported(
            "no calibration recorded in this session; pass --calibrate tpose@T (and \
             optionally --calibrate npose@T), T in seconds on the session clock (the t column \
             of samples.csv)"
                .to_string(),
        ));
    }
    if let Some(t) = opts.from_t_s {
        check_from(t, &run.frames)?;
    }
    let body = cfg.body();
    let rate = run.rate_hz.unwrap_or(FALLBACK_RATE_HZ);
    if format == Format::Sto {
        let rows = sto_rows(&run, &cfg, opts)?;
        let names = body_imu_names(body.kind().sides());
        write_sto_body(&mut out, rate, &names, &rows);
        return Ok((out, run.notes));
    }
    let from = opts.from_t_s.unwrap_or(f64::NEG_INFINITY) - super::sampler::INSTANT_EPS_S;
    let calibrated: Vec<&OutputFrame> = run
        .frames
        .iter()
        .filter(|f| f.calibrated() && f.t_s >= from)
        .collect();
    if let (Some(t), true) = (opts.from_t_s, calibrated.is_empty()) {
        return Err(RecordingError::Unsupported(format!(
            "--from {} s: no frame at or after it has a calibration in force",
            crate::input::shown(t)
        )));
    }
    if format == Format::Rom {
        let markers = session_markers(session)?;
        crate::recording::rom::write_rom(&mut out, &rom_rows(&calibrated), &markers);
        return Ok((out, run.notes));
    }
    write_frames(&mut out, format, &calibrated, &body, rate)?;
    Ok((out, run.notes))
}

/// The session's markers, (session time, label), in time order.
fn session_markers(session: &Session) -> Result<Vec<(f64, String)>, RecordingError> {
    use crate::recording::session::SessionEvent;
    let mut m: Vec<(f64, String)> = session
        .events()?
        .into_iter()
        .filter_map(|e| match e.event {
            SessionEvent::Marker { label } => Some((e.t, label)),
            _ => None,
        })
        .collect();
    m.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(m)
}

/// Every calibrated frame's joint angles, per arm, for the ROM summary.
fn rom_rows(frames: &[&OutputFrame]) -> Vec<crate::recording::rom::RomFrame> {
    frames
        .iter()
        .map(|f| crate::recording::rom::RomFrame {
            t_s: f.t_s,
            arms: f
                .arms
                .iter()
                .filter_map(|a| Some((a.side, a.output?.angles)))
                .collect(),
        })
        .collect()
}

/// `--from T` past the last frame writes nothing: refused, saying where the session ends.
fn check_from(t: f64, frames: &[OutputFrame]) -> Result<(), RecordingError> {
    let end = match frames.last() {
        Some(f) if f.t_s + super::sampler::INSTANT_EPS_S >= t => return Ok(()),
        Some(f) => format!("the session ends at {:.3} s", f.t_s),
        None => "the session has no frames".to_string(),
    };
    Err(RecordingError::Unsupported(format!(
        "--from {} s: nothing to write: {end}",
        crate::input::shown(t)
    )))
}

/// The OpenSim model holds the body (side, segment lengths), nothing of the motion: a flag
/// about the motion would be ignored, so it is refused.
fn refuse_motion_flags(opts: &ExportOptions) -> Result<(), RecordingError> {
    let flags = [
        (!opts.calibrate.is_empty(), "--calibrate"),
        (opts.heading.is_some(), "--heading"),
        (opts.rate_hz.is_some(), "--rate"),
        (opts.fusion.is_some(), "--fusion"),
        (opts.offline_fusion, "--offline"),
        (opts.from_t_s.is_some(), "--from"),
        (opts.heading_correction.is_some(), "--heading-correction"),
        (opts.causal, "--causal"),
        (opts.torso_forward.is_some(), "--torso-forward"),
        (opts.stillness_deg.is_some(), "--stillness-deg"),
    ];
    match flags.iter().find(|(set, _)| *set) {
        Some((_, flag)) => Err(RecordingError::Unsupported(format!(
            "{flag} has no effect on --format osim: the model holds the subject's body (--side \
             and --segments apply), not the motion"
        ))),
        None => Ok(()),
    }
}

/// Why `--causal` would do nothing with `cfg`: it says how the elbow heading correction runs,
/// and the correction is off.
pub fn causal_without_correction(cfg: &Config) -> Option<String> {
    (cfg.heading_correction_mode() == crate::heading::HeadingCorrection::Off).then(|| {
        "--causal says how the elbow heading correction is applied, and it is off here \
             (shared headings or --heading-correction off): drop --causal, or turn the \
             correction on with --heading-correction elbow"
            .to_string()
    })
}

/// `--causal` and `--offline` where they would change nothing are refused.
fn refuse_idle_flags(cfg: &Config, opts: &ExportOptions) -> Result<(), RecordingError> {
    if let Some(why) = causal_without_correction(cfg).filter(|_| opts.causal) {
        return Err(RecordingError::Unsupported(why));
    }
    let host_fused = match opts.fusion {
        Some(mode) => mode != Mode::Board,
        None => cfg.sensors.iter().any(|s| s.fusion != Mode::Board),
    };
    if opts.offline_fusion && !host_fused {
        return Err(RecordingError::Unsupported(
            "--offline smooths the host fusion, and every sensor of this session uses the \
             board's own orientation (fusion = board): add --fusion host-6d or host-9d to fuse \
             its raw channels on the host"
                .to_string(),
        ));
    }
    Ok(())
}

/// Write the joint-angle formats (CSV, BVH at `rate`, MOT) of calibrated frames.
fn write_frames(
    out: &mut String,
    format: Format,
    frames: &[&OutputFrame],
    body: &crate::kinematics::Body,
    rate: f64,
) -> Result<(), RecordingError> {
    let outputs = frames.iter().filter_map(|f| {
        let arms: Option<Vec<_>> = f
            .arms
            .iter()
            .map(|a| Some((a.side, a.output?.segments)))
            .collect();
        Some((f.t_s, arms?))
    });
    match format {
        Format::Bvh => {
            let arms: Vec<BvhBody> = body
                .arms
                .iter()
                .map(|m| BvhBody {
                    segment_lengths_m: m.lengths.as_array(),
                    side: m.side,
                })
                .collect();
            let g: Vec<Vec<_>> = outputs
                .map(|(_, a)| a.iter().map(|(_, s)| s.as_array()).collect())
                .collect();
            write_bvh_body(out, &arms, 1.0 / rate, &g);
        }
        Format::Mot => {
            use crate::recording::osim::{body_coordinates_deg, coordinate_names};
            let rows: Vec<_> = outputs
                .map(|(t, a)| (t, body_coordinates_deg(&a)))
                .collect();
            let names = coordinate_names(body.kind());
            let columns: Vec<&str> = names.iter().map(String::as_str).collect();
            write_mot(out, MOT_NAME, &columns, &rows);
        }
        _ => {
            let mut bytes = Vec::new();
            write_csv(&mut bytes, frames)
                .map_err(|e| RecordingError::Unsupported(e.to_string()))?;
            out.push_str(&String::from_utf8_lossy(&bytes));
        }
    }
    Ok(())
}

/// The STO rows: every column in the torso sensor's heading (from the calibration in force),
/// from the T-pose (or `--from`), never starting on a SETTLING frame. With both arms, each
/// arm's columns are turned with its own calibration's headings (each relative to the one
/// torso sensor), the torso column is the first arm's.
fn sto_rows(
    run: &OfflineRun,
    cfg: &Config,
    opts: &ExportOptions,
) -> Result<Vec<BodyStoRow>, RecordingError> {
    let tpose = opts
        .calibrate
        .iter()
        .find(|(p, _)| *p == Pose::TPose)
        .map(|(_, t)| *t)
        .or(run.plan.tpose_times.first().copied());
    let from = opts.from_t_s.or(tpose);
    if run.timeline.is_none() && cfg.calibration.heading != HeadingMode::Shared {
        return Err(RecordingError::Unsupported(STO_NEEDS_CALIBRATION.into()));
    }
    let from = from.ok_or_else(|| RecordingError::Unsupported(STO_NEEDS_TPOSE.into()))?;
    let mut rows: Vec<BodyStoRow> = Vec::new();
    for (k, &side) in cfg.body.arms().sides().iter().enumerate() {
        let arm = arm_sto_rows(run, side, from)?;
        if k == 0 {
            rows = arm.into_iter().map(|(t, q)| (t, q.to_vec())).collect();
        } else {
            for (row, (_, q)) in rows.iter_mut().zip(arm) {
                row.1.extend_from_slice(&q[1..]);
            }
        }
    }
    Ok(rows)
}

/// One arm's STO rows `[torso, upper_arm, forearm]` (see [`sto_rows`]).
fn arm_sto_rows(
    run: &OfflineRun,
    side: Side,
    from: f64,
) -> Result<Vec<crate::recording::sto::StoRow>, RecordingError> {
    use crate::recording::sto::{HeldFrame, opensense_rows};
    let frames: Vec<HeldFrame> = sign_continuous(&run.frames, side)
        .into_iter()
        .zip(&run.frames)
        .map(|((t_s, quats_wxyz), f)| HeldFrame {
            t_s,
            quats_wxyz,
            settling: f.settling,
        })
        .collect();
    let Some(timeline) = &run.timeline else {
        return opensense_rows(&frames, &|_| [0.0; 3], from);
    };
    let headings = |t: f64| {
        timeline
            .at(t)
            .and_then(|c| c.arm(side))
            .map_or([0.0; 3], |c| c.heading_rad)
    };
    opensense_rows(&frames, &headings, from)
}

/// The CSV of `armcap process`: its header, one row per calibrated frame.
pub fn write_csv(out: &mut impl std::io::Write, frames: &[&OutputFrame]) -> std::io::Result<()> {
    use crate::recording::csv::{header, write_body_row};
    let sides: Vec<Side> = frames
        .first()
        .map(|f| f.arms.iter().map(|a| a.side).collect())
        .unwrap_or_default();
    writeln!(out, "{}", header(&sides))?;
    for f in frames {
        let arms: Option<Vec<_>> = f.arms.iter().map(|a| a.output).collect();
        if let Some(arms) = arms {
            write_body_row(out, f.t_s, &arms)?;
        }
    }
    Ok(())
}

/// The arm on `side`'s raw orientations per frame, scalar-first, each sensor kept on one
/// hemisphere.
fn sign_continuous(frames: &[OutputFrame], side: Side) -> Vec<(f64, [[f64; 4]; 3])> {
    let mut prev: Option<[[f64; 4]; 3]> = None;
    frames
        .iter()
        .map(|f| {
            let raw = f.arm(side).unwrap_or(f.primary()).raw;
            let mut q = raw.map(quat_to_wxyz);
            if let Some(p) = prev {
                for (qi, pi) in q.iter_mut().zip(p) {
                    let dot: f64 = qi.iter().zip(pi).map(|(a, b)| a * b).sum();
                    if dot < 0.0 {
                        *qi = qi.map(|c| -c);
                    }
                }
            }
            prev = Some(q);
            (f.t_s, q)
        })
        .collect()
}

/// One line summarising a run for stderr.
pub fn summary(run: &OfflineRun) -> String {
    let mut s = String::new();
    let _ = write!(s, "{} frames", run.frames.len());
    if let Some(r) = run.rate_hz {
        let _ = write!(s, " at {r} Hz");
    }
    if run.invalid_samples > 0 {
        let _ = write!(s, ", {} invalid samples skipped", run.invalid_samples);
    }
    s
}
