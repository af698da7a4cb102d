//! Range-of-motion summary (`export --format rom`): for each arm and each joint angle of the
//! CSV's contract columns, the least and greatest value and their difference, over the whole
//! session and over each interval the session's markers cut it into; with both arms, the
//! right and left side by side and the difference of their ranges (right − left).
//!
//! Owns the table's layout (`docs/FORMATS.md`: one header, one row per interval and angle) and
//! which frames count (the shoulder plane only where it is valid, `plane_valid`). Must not
//! compute angles: they come from the engine's calibrated frames. Same input, same bytes.

use std::fmt::Write as _;

use crate::kinematics::{JointAngles, Side};

/// The summarised angles, in the CSV's order (its contract columns).
pub const ANGLES: [&str; 5] = [
    "shoulder_plane",
    "shoulder_elevation",
    "shoulder_rotation",
    "elbow_flexion",
    "forearm_rotation",
];

/// Decimals of every angle and time (the CSV's 0.0001° for angles).
const DECIMALS: usize = 4;

/// One calibrated frame: its session time and every arm's angles.
#[derive(Clone, Debug, PartialEq)]
pub struct RomFrame {
    /// Session time, s.
    pub t_s: f64,
    /// Each arm's side and joint angles, body order (right first).
    pub arms: Vec<(Side, JointAngles)>,
}

/// Angle `i` of [`ANGLES`] of `a`, `None` where it means nothing (the plane near 0°/180°
/// elevation).
fn angle(a: &JointAngles, i: usize) -> Option<f64> {
    let v = [
        a.shoulder_plane_deg,
        a.shoulder_elevation_deg,
        a.shoulder_rotation_deg,
        a.elbow_flexion_deg,
        a.forearm_rotation_deg,
    ][i];
    (i != 0 || a.plane_valid)
        .then_some(v)
        .filter(|v| v.is_finite())
}

/// One interval of the table: its name, the marker that opens it, its bounds and its frames.
struct Interval<'a> {
    name: String,
    marker: &'a str,
    from_s: f64,
    to_s: f64,
    frames: &'a [RomFrame],
}

/// The whole session, then (with markers) the stretch before the first marker and one
/// interval from each marker to the next (the last to the end). Frames at a marker's time
/// belong to the interval it opens.
fn intervals<'a>(frames: &'a [RomFrame], markers: &'a [(f64, String)]) -> Vec<Interval<'a>> {
    let (Some(first), Some(last)) = (frames.first(), frames.last()) else {
        return Vec::new();
    };
    let mut v = vec![Interval {
        name: "session".into(),
        marker: "",
        from_s: first.t_s,
        to_s: last.t_s,
        frames,
    }];
    if markers.is_empty() {
        return v;
    }
    let mut bounds = vec![(first.t_s.min(markers[0].0), "")];
    bounds.extend(markers.iter().map(|(t, l)| (*t, l.as_str())));
    for (k, &(from_s, marker)) in bounds.iter().enumerate() {
        let to_s = bounds.get(k + 1).map_or(last.t_s.max(from_s), |b| b.0);
        let a = frames.partition_point(|f| f.t_s < from_s);
        let b = match bounds.get(k + 1) {
            Some(_) => frames.partition_point(|f| f.t_s < to_s),
            None => frames.len(),
        };
        v.push(Interval {
            name: k.to_string(),
            marker,
            from_s,
            to_s,
            frames: &frames[a..b.max(a)],
        });
    }
    v
}

/// `(min, max)` of angle `i` of the arm on `side` over `frames`, `None` without a value.
fn extremes(frames: &[RomFrame], side: Side, i: usize) -> Option<(f64, f64)> {
    frames
        .iter()
        .filter_map(|f| f.arms.iter().find(|(s, _)| *s == side))
        .filter_map(|(_, a)| angle(a, i))
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// `,v` with [`DECIMALS`] places (never `-0`), or `,` for no value.
fn cell(out: &mut String, v: Option<f64>) {
    match v {
        Some(v) => {
            let v = if v.abs() < 0.5e-4 { 0.0 } else { v };
            let _ = write!(out, ",{v:.p$}", p = DECIMALS);
        }
        None => out.push(','),
    }
}

/// A CSV field: quoted (quotes doubled) when it holds a comma, a quote or a line break.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The sides of `frames` (the first frame's arms).
fn sides(frames: &[RomFrame]) -> Vec<Side> {
    frames
        .first()
        .map(|f| f.arms.iter().map(|a| a.0).collect())
        .unwrap_or_default()
}

/// The header for arms `sides`.
pub fn header(sides: &[Side]) -> String {
    let mut h = String::from("interval,marker,from_s,to_s,frames,angle");
    for side in sides {
        for c in ["min_deg", "max_deg", "range_deg"] {
            let _ = write!(h, ",{side}_{c}");
        }
    }
    if sides.len() > 1 {
        h.push_str(",range_diff_right_minus_left_deg");
    }
    h
}

/// Write the whole table of `frames` (calibrated, time order) cut at `markers` ((session
/// time, label), time order).
pub fn write_rom(out: &mut String, frames: &[RomFrame], markers: &[(f64, String)]) {
    let sides = sides(frames);
    let _ = writeln!(out, "{}", header(&sides));
    for iv in intervals(frames, markers) {
        for (i, name) in ANGLES.iter().enumerate() {
            let _ = write!(out, "{},{}", iv.name, field(iv.marker));
            cell(out, Some(iv.from_s));
            cell(out, Some(iv.to_s));
            let _ = write!(out, ",{},{name}", iv.frames.len());
            let mut ranges = Vec::new();
            for &side in &sides {
                let e = extremes(iv.frames, side, i);
                cell(out, e.map(|e| e.0));
                cell(out, e.map(|e| e.1));
                cell(out, e.map(|e| e.1 - e.0));
                ranges.push(e.map(|e| e.1 - e.0));
            }
            if let [Some(r), Some(l)] = ranges[..] {
                cell(out, Some(r - l));
            } else if ranges.len() > 1 {
                cell(out, None);
            }
            out.push('\n');
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn angles(elevation: f64, plane_valid: bool) -> JointAngles {
        JointAngles {
            shoulder_plane_deg: 10.0 + elevation,
            shoulder_elevation_deg: elevation,
            shoulder_rotation_deg: 0.0,
            elbow_flexion_deg: 0.0,
            forearm_rotation_deg: 0.0,
            plane_valid,
            isb: crate::kinematics::IsbShoulder {
                plane_of_elevation_deg: 0.0,
                elevation_deg: 0.0,
                axial_rotation_deg: 0.0,
                valid: false,
            },
            humeral_inclination_deg: elevation,
            forearm_inclination_deg: elevation,
        }
    }

    fn frames() -> Vec<RomFrame> {
        (0..10)
            .map(|k| {
                let t = f64::from(k);
                RomFrame {
                    t_s: t,
                    arms: vec![
                        (Side::Right, angles(10.0 * t, k > 0)),
                        (Side::Left, angles(5.0 * t, true)),
                    ],
                }
            })
            .collect()
    }

    #[test]
    fn ranges_per_side_interval_and_their_difference() {
        let mut out = String::new();
        write_rom(&mut out, &frames(), &[(4.0, "lift, then hold".into())]);
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(
            lines[0],
            "interval,marker,from_s,to_s,frames,angle,right_min_deg,right_max_deg,\
             right_range_deg,left_min_deg,left_max_deg,left_range_deg,\
             range_diff_right_minus_left_deg"
        );
        assert_eq!(lines.len(), 1 + 3 * ANGLES.len(), "{out}");
        assert_eq!(
            lines[2],
            "session,,0.0000,9.0000,10,shoulder_elevation,0.0000,90.0000,90.0000,0.0000,\
             45.0000,45.0000,45.0000"
        );
        // The right plane is invalid at t = 0: its minimum is t = 1's.
        assert!(lines[1].starts_with("session,,0.0000,9.0000,10,shoulder_plane,20.0000,"));
        assert_eq!(
            lines[7],
            "0,,0.0000,4.0000,4,shoulder_elevation,0.0000,30.0000,30.0000,0.0000,15.0000,\
             15.0000,15.0000"
        );
        assert!(
            lines[12].starts_with(
                "1,\"lift, then hold\",4.0000,9.0000,6,shoulder_elevation,40.0000,90.0000,"
            ),
            "{}",
            lines[12]
        );
    }

    #[test]
    fn one_arm_has_its_own_columns_and_no_difference() {
        let one: Vec<RomFrame> = frames()
            .into_iter()
            .map(|mut f| {
                f.arms.remove(0);
                f
            })
            .collect();
        let mut out = String::new();
        write_rom(&mut out, &one, &[]);
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(
            lines[0],
            "interval,marker,from_s,to_s,frames,angle,left_min_deg,left_max_deg,left_range_deg"
        );
        assert_eq!(
            lines.len(),
            1 + ANGLES.len(),
            "no markers: the session only"
        );
        let mut empty = String::new();
        write_rom(&mut empty, &[], &[]);
        assert_eq!(empty.lines().count(), 1, "a header, no rows");
    }
}
