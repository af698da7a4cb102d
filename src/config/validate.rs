//! Value checks that the types alone cannot express (ranges, pairs that must be ordered, ids
//! mapped once), each naming the key it is about.
//!
//! Owns those rules. Must not read files.

use super::{Config, Thresholds};
use crate::sim::SimSettings;

pub(super) fn check(ok: bool, key: &str, msg: &str) -> Result<(), (String, String)> {
    if ok {
        Ok(())
    } else {
        Err((key.to_string(), msg.to_string()))
    }
}

/// Value checks that the types alone cannot express. Returns the key path and the reason.
pub fn validate(c: &Config) -> Result<(), (String, String)> {
    validate_source_and_sensors(c)?;
    validate_body_and_calibration(c)?;
    check(
        (1..=120).contains(&c.ui.fps),
        "ui.fps",
        "must be within 1..120",
    )?;
    validate_thresholds(&c.ui.thresholds)?;
    validate_simulator(&c.simulator)?;
    validate_sim_left(&c.simulator, c.body.arms() == crate::kinematics::Arms::Both)
}

/// The port's baud rate, and every sensor id and segment mapped once.
fn validate_source_and_sensors(c: &Config) -> Result<(), (String, String)> {
    check(
        c.source.baud != 1200,
        "source.baud",
        "1200 baud erases an Arduino Due's flash; refused",
    )?;
    check(c.source.baud >= 300, "source.baud", "must be at least 300")?;
    validate_udp(c)?;
    let arms = c.body.arms();
    let mut seen = Vec::with_capacity(c.sensors.len());
    for (i, s) in c.sensors.iter().enumerate() {
        let key = format!("sensor[{i}].segment");
        if c.sensors[..i].iter().any(|o| o.id == s.id) {
            return Err((
                format!("sensor[{i}].id"),
                format!("sensor id {} is mapped twice", s.id),
            ));
        }
        let segment = s.segment.resolve(arms).map_err(|why| (key.clone(), why))?;
        if seen.contains(&segment) {
            return Err((key, format!("segment {} is mapped twice", s.segment)));
        }
        seen.push(segment);
    }
    Ok(())
}

/// Segment lengths and the calibration's timing and stillness.
fn validate_body_and_calibration(c: &Config) -> Result<(), (String, String)> {
    for (i, l) in c.body.segments_m.iter().enumerate() {
        check(
            l.is_finite() && *l > 0.0 && *l < 2.0,
            "body.segments_m",
            &format!("L{} must be in (0, 2) m", i + 1),
        )?;
    }
    if let Some(left) = c.body.segments_left_m {
        let key = "body.segments_left_m";
        check(
            c.body.arms() == crate::kinematics::Arms::Both,
            key,
            "the left arm's lengths need both arms (arms = \"both\"); one arm's are segments_m",
        )?;
        for (i, l) in left.iter().enumerate() {
            check(
                l.is_finite() && *l > 0.0 && *l < 2.0,
                key,
                &format!("L{} must be in (0, 2) m", i + 1),
            )?;
        }
        check(
            left[0] == c.body.segments_m[0],
            key,
            "L1 (sternum to neck) is the torso's, shared by both arms: give it as in segments_m",
        )?;
    }
    check(
        (0.0..=30.0).contains(&c.calibration.countdown_s),
        "calibration.countdown_s",
        "must be within 0..30 s",
    )?;
    check(
        (0.05..=5.0).contains(&c.calibration.window_s),
        "calibration.window_s",
        "must be within 0.05..5 s",
    )?;
    let still = c.calibration.stillness_deg;
    check(
        still > 0.0 && still <= crate::cli::values::MAX_STILLNESS_DEG,
        "calibration.stillness_deg",
        "must be within (0, 30]° (as --stillness-deg)",
    )?;
    let correction = c.heading_correction_mode();
    check(
        !correction.shoulder()
            || c.calibration.heading == crate::calibration::HeadingMode::Independent,
        "calibration.heading_correction",
        &format!(
            "{correction} corrects the shoulder's heading drift, which shared (magnetometer) \
             headings do not have: use elbow or off, or calibration.heading = \"independent\""
        ),
    )
}

/// The simulator's rates, noise, ids, facing and faults.
fn validate_simulator(sim: &SimSettings) -> Result<(), (String, String)> {
    check(
        sim.rate_hz >= 1.0 && sim.rate_hz <= 2000.0,
        "simulator.rate_hz",
        "must be within 1..2000 Hz",
    )?;
    check(
        sim.noise_deg >= 0.0 && sim.noise_deg <= 20.0,
        "simulator.noise_deg",
        "must be within 0..20°",
    )?;
    check(
        (0.0..=1.0).contains(&sim.mag_distortion),
        "simulator.mag_distortion",
        "must be within 0..1",
    )?;
    validate_sim_drift(sim)?;
    let ids = sim.sensor_ids;
    check(
        ids[0] != ids[1] && ids[1] != ids[2] && ids[0] != ids[2],
        "simulator.sensor_ids",
        "three different wire ids (torso, upper arm, forearm)",
    )?;
    check(
        sim.facing_deg.is_finite(),
        "simulator.facing_deg",
        "facing_deg must be a finite angle",
    )?;
    check(
        sim.faults.crash_after_s.is_finite() && sim.faults.crash_after_s >= 0.0,
        "simulator.faults.crash_after_s",
        "crash_after_s must be ≥ 0 (0 = never)",
    )?;
    let f = &sim.faults;
    for (name, p) in [
        ("garbage", f.garbage),
        ("drop", f.drop),
        ("corrupt", f.corrupt),
        ("zero_quat", f.zero_quat),
    ] {
        check(
            (0.0..=1.0).contains(&p),
            &format!("simulator.faults.{name}"),
            "a probability in 0..1",
        )?;
    }
    Ok(())
}

/// With both arms, the simulator's five wire ids must differ (the left arm's ids mean nothing
/// to a one-arm subject and are not checked then).
fn validate_sim_left(sim: &SimSettings, both_arms: bool) -> Result<(), (String, String)> {
    let mut ids: Vec<u8> = sim.sensor_ids.to_vec();
    ids.extend(sim.left_sensor_ids);
    ids.sort_unstable();
    ids.dedup();
    check(
        !both_arms || ids.len() == 5,
        "simulator.left_sensor_ids",
        "with both arms, two wire ids (left upper arm, left forearm) unlike each other and \
         the three of sensor_ids",
    )
}

/// `kind = "udp"` needs a `udp://` port; a `udp://` port needs `kind = "udp"`; allow-list
/// entries must parse.
fn validate_udp(c: &Config) -> Result<(), (String, String)> {
    use crate::acquisition::udp::{UDP_SCHEME, parse_udp_port};
    let is_udp = c.source.port.starts_with(UDP_SCHEME);
    match c.source.kind {
        super::SourceKind::Udp => match parse_udp_port(&c.source.port) {
            Some(Ok(_)) => {}
            Some(Err(e)) => return Err(("source.port".into(), e)),
            None => {
                return Err((
                    "source.port".into(),
                    "kind = \"udp\" needs a UDP port, e.g. port = \"udp://0.0.0.0:47800\"".into(),
                ));
            }
        },
        super::SourceKind::Serial if is_udp => {
            return Err((
                "source.kind".into(),
                "a udp:// port needs kind = \"udp\" (kind = \"serial\" opens a serial device)"
                    .into(),
            ));
        }
        _ => {}
    }
    crate::acquisition::allow::AllowList::parse(&c.source.allow)
        .map_err(|e| ("source.allow".to_string(), e))?;
    validate_also(c)
}

/// `also`: serial paths and at most one UDP port (with `port`), all speaking the frame protocol.
fn validate_also(c: &Config) -> Result<(), (String, String)> {
    use crate::acquisition::udp::{UDP_SCHEME, parse_udp_port};
    if c.source.also.is_empty() {
        return Ok(());
    }
    let mut udp = usize::from(c.source.kind == super::SourceKind::Udp);
    for p in &c.source.also {
        match parse_udp_port(p) {
            Some(Ok(_)) => udp += 1,
            Some(Err(e)) => return Err(("source.also".into(), e)),
            None if p.starts_with(UDP_SCHEME) || p == "sim" => {
                return Err(("source.also".into(), format!("`{p}` is not a port")));
            }
            None => {}
        }
    }
    check(
        udp <= 1,
        "source.also",
        "one UDP port at most (it takes every board's datagrams)",
    )?;
    check(
        matches!(
            c.source.protocol,
            crate::protocol::Protocol::Auto | crate::protocol::Protocol::Frame
        ),
        "source.protocol",
        "several ports are read as one link of frames: frame (or auto)",
    )
}

/// Largest simulated heading drift rate accepted, °/min.
const MAX_SIM_DRIFT_DEG_PER_MIN: f64 = 100.0;
/// Largest simulated heading random walk accepted, °/√min.
const MAX_SIM_WALK_DEG_PER_SQRT_MIN: f64 = 30.0;
/// Largest simulated elbow axis tilt accepted, degrees.
const MAX_SIM_AXIS_TILT_DEG: f64 = 30.0;

/// The simulator's drift and elbow-axis options must be finite and within their ranges.
fn validate_sim_drift(s: &SimSettings) -> Result<(), (String, String)> {
    check(
        s.heading_drift_deg_per_min
            .iter()
            .all(|r| r.is_finite() && r.abs() <= MAX_SIM_DRIFT_DEG_PER_MIN),
        "simulator.heading_drift_deg_per_min",
        "each rate must be within ±100 °/min",
    )?;
    check(
        s.heading_drift_left_deg_per_min
            .iter()
            .all(|r| r.is_finite() && r.abs() <= MAX_SIM_DRIFT_DEG_PER_MIN),
        "simulator.heading_drift_left_deg_per_min",
        "each rate must be within ±100 °/min",
    )?;
    check(
        (0.0..=MAX_SIM_WALK_DEG_PER_SQRT_MIN).contains(&s.heading_walk_deg_per_sqrt_min),
        "simulator.heading_walk_deg_per_sqrt_min",
        "must be within 0..30 °/√min",
    )?;
    let tilt_ok = |t: &[f64; 2]| {
        t.iter()
            .all(|d| d.is_finite() && d.abs() <= MAX_SIM_AXIS_TILT_DEG)
    };
    check(
        tilt_ok(&s.elbow_flexion_axis_tilt_deg),
        "simulator.elbow_flexion_axis_tilt_deg",
        "each tilt must be within ±30°",
    )?;
    check(
        tilt_ok(&s.elbow_pronation_axis_tilt_deg),
        "simulator.elbow_pronation_axis_tilt_deg",
        "each tilt must be within ±30°",
    )
}

/// Each threshold pair must be finite and ordered (warn before bad).
fn validate_thresholds(t: &Thresholds) -> Result<(), (String, String)> {
    let key = |k: &str| format!("ui.thresholds.{k}");
    let fraction = [
        ("rate_warn_fraction", t.rate_warn_fraction),
        ("rate_bad_fraction", t.rate_bad_fraction),
    ];
    for (k, v) in fraction {
        check((0.0..=1.0).contains(&v), &key(k), "a fraction in 0..1")?;
    }
    check(
        t.rate_bad_fraction <= t.rate_warn_fraction,
        &key("rate_bad_fraction"),
        "rate_bad_fraction must not exceed rate_warn_fraction",
    )?;
    let pairs = [
        ("age_warn_ms", t.age_warn_ms, "age_bad_ms", t.age_bad_ms),
        ("norm_warn", t.norm_warn, "norm_bad", t.norm_bad),
        (
            "lost_warn_percent",
            t.lost_warn_percent,
            "lost_bad_percent",
            t.lost_bad_percent,
        ),
    ];
    for (wk, w, bk, b) in pairs {
        let finite = |v: f64, k: &str| {
            check(
                v.is_finite() && v >= 0.0,
                &key(k),
                &format!("{k} must be a finite number ≥ 0"),
            )
        };
        finite(w, wk)?;
        finite(b, bk)?;
        check(
            w <= b,
            &key(wk),
            &format!("{wk} must not exceed {bk} (warn before bad)"),
        )?;
    }
    Ok(())
}
