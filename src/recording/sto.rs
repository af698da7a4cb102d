//! OpenSim OpenSense orientation file (`.sto`, `DataType=Quaternion`) writer.
//!
//! Owns the text layout OpenSense's IMU placer and IMU inverse kinematics read, and the one
//! change of frame OpenSense needs: every column in **one** earth frame. OpenSense rotates all
//! columns by the same `sensor_to_opensim_rotations` and one heading correction, so sensors whose
//! earth frames have independent headings (6-axis board fusion) must first be turned about the
//! vertical into a common heading; [`opensense_rows`] turns them into the torso sensor's heading
//! using the calibration's headings `ψ_i`. It also chooses row 0, the frame IMUPlacer calibrates
//! on: the first frame at or after a given time (the T-pose) whose samples are not flagged
//! SETTLING. Must not solve calibrations (it takes the headings) nor resample (it takes frames).
//! Same input, same bytes.

use std::fmt::Write as _;

use glam::DQuat;

use super::RecordingError;
use crate::kinematics::{Side, quat_from_wxyz, quat_to_wxyz};

/// A frame this little before `from_t_s` counts as at it (clocks that tick together differ by
/// float rounding).
const TIME_EPS_S: f64 = 1e-6;

/// One frame of the orientation file as the engine made it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeldFrame {
    /// Session time, s.
    pub t_s: f64,
    /// `[torso, upper_arm, forearm]` sensor orientations, scalar-first, unit, sign-continuous.
    pub quats_wxyz: [[f64; 4]; 3],
    /// True when any of the sensors' latest samples carries the device's SETTLING flag.
    pub settling: bool,
}

/// OpenSim version written into the header (the format is that of OpenSim 4.x).
pub const OPENSIM_VERSION: &str = "4.5";
/// Decimal places of quaternion components.
const QUAT_DECIMALS: usize = 9;
/// Decimal places of the time column.
const TIME_DECIMALS: usize = 6;

/// OpenSense `sensor_to_opensim_rotations` for armcap's z-up earth frames, radians (space X-Y-Z):
/// −90° about X takes earth z (up) to OpenSim's +Y (up).
pub const SENSOR_TO_OPENSIM_ROTATIONS_RAD: [f64; 3] = [-std::f64::consts::FRAC_PI_2, 0.0, 0.0];

/// OpenSense IMU column names for `[torso, upper_arm, forearm]` on `side`; each is the name of
/// the model body it sits on (see [`super::osim`]) plus `_imu`, as IMUPlacer requires.
pub fn imu_names(side: Side) -> [&'static str; 3] {
    match side {
        Side::Right => ["torso_imu", "humerus_r_imu", "radius_r_imu"],
        Side::Left => ["torso_imu", "humerus_l_imu", "radius_l_imu"],
    }
}

/// OpenSense IMU column names of a body with `sides` (right first): the torso's, then each
/// arm's upper arm and forearm ([`imu_names`] of the side).
pub fn body_imu_names(sides: &[Side]) -> Vec<&'static str> {
    let mut v = vec!["torso_imu"];
    for side in sides {
        v.extend_from_slice(&imu_names(*side)[1..]);
    }
    v
}

/// `q` (scalar-first) turned by `angle_rad` about the earth vertical: `Rz(angle) · q`.
pub fn rotate_about_vertical(q_wxyz: [f64; 4], angle_rad: f64) -> [f64; 4] {
    quat_to_wxyz(DQuat::from_rotation_z(angle_rad) * quat_from_wxyz(q_wxyz))
}

/// One row of an orientation file: session time and `[torso, upper_arm, forearm]`, scalar-first.
pub type StoRow = (f64, [[f64; 4]; 3]);

/// The rows of an OpenSense orientation file from held frames.
///
/// Row 0 is the first frame at or after `from_t_s` none of whose samples is flagged SETTLING.
/// `headings_at(t)` gives each sensor's heading ψ_i (radians, the calibration's `heading_rad`
/// in force at `t`; all zeros for orientations that already share one earth frame). Every cell
/// is turned about the vertical by `ψ_torso(row 0) − ψ_i(t)`, so all columns, at all times, are
/// in the torso sensor's earth frame of row 0 (`q' = K_torso · G_s · M_i`): heading resets and
/// independent headings alike disappear. Fails when no frame qualifies.
pub fn opensense_rows(
    frames: &[HeldFrame],
    headings_at: &dyn Fn(f64) -> [f64; 3],
    from_t_s: f64,
) -> Result<Vec<StoRow>, RecordingError> {
    let start = frames
        .iter()
        .position(|f| f.t_s + TIME_EPS_S >= from_t_s && !f.settling)
        .ok_or_else(|| {
            RecordingError::Unsupported(format!(
                "no frame at or after {from_t_s:.3} s without the SETTLING flag to start the \
                 orientation file on"
            ))
        })?;
    let reference = headings_at(frames[start].t_s)[0];
    Ok(frames[start..]
        .iter()
        .map(|f| {
            let psi = headings_at(f.t_s);
            let q =
                std::array::from_fn(|i| rotate_about_vertical(f.quats_wxyz[i], reference - psi[i]));
            (f.t_s, q)
        })
        .collect())
}

/// Write a whole orientation file. `rows` are `(t_s, [torso, upper_arm, forearm])` with each
/// quaternion scalar-first `[w, x, y, z]`; `rate_hz` goes into `DataRate=`.
pub fn write_sto(out: &mut String, rate_hz: f64, side: Side, rows: &[StoRow]) {
    let rows: Vec<BodyStoRow> = rows.iter().map(|(t, q)| (*t, q.to_vec())).collect();
    write_sto_body(out, rate_hz, &imu_names(side), &rows);
}

/// One row of a body's orientation file: session time and one scalar-first quaternion per
/// column of [`body_imu_names`].
pub type BodyStoRow = (f64, Vec<[f64; 4]>);

/// Write a whole orientation file with the columns `names` (each row one quaternion per
/// column, scalar-first); `rate_hz` goes into `DataRate=`.
pub fn write_sto_body(out: &mut String, rate_hz: f64, names: &[&str], rows: &[BodyStoRow]) {
    let _ = writeln!(out, "DataRate={rate_hz:.6}");
    out.push_str("DataType=Quaternion\nversion=3\n");
    let _ = writeln!(out, "OpenSimVersion={OPENSIM_VERSION}\nendheader");
    out.push_str("time");
    for name in names {
        let _ = write!(out, "\t{name}");
    }
    out.push('\n');
    for (t, quats) in rows {
        let _ = write!(out, "{t:.p$}", p = TIME_DECIMALS);
        for q in quats {
            // Normalise −0 (and values that print as −0.000000000) so equal rotations give
            // equal bytes.
            let [w, x, y, z] = q.map(|c| if c.abs() < 0.5e-9 { 0.0 } else { c });
            let _ = write!(out, "\t{w:.p$},{x:.p$},{y:.p$},{z:.p$}", p = QUAT_DECIMALS);
        }
        out.push('\n');
    }
}

/// First and last time of an orientation file written by [`write_sto`] (`None` without rows).
pub fn time_span(text: &str) -> Option<(f64, f64)> {
    let mut rows = text
        .lines()
        .skip_while(|l| *l != "endheader")
        .skip(2)
        .filter_map(|l| l.split('\t').next()?.parse::<f64>().ok());
    let first = rows.next()?;
    Some((first, rows.last().unwrap_or(first)))
}

/// The OpenSense settings that read a file of [`write_sto`] (see `docs/FORMATS.md`), for
/// the export's closing message. `torso_forward_axis` is the config's (e.g. `+z`).
pub fn opensense_hint(text: &str, torso_forward_axis: crate::kinematics::Axis) -> String {
    let [x, y, z] = SENSOR_TO_OPENSIM_ROTATIONS_RAD;
    let span = time_span(text).map_or(String::new(), |(a, b)| {
        format!("; IMUPlacer calibrates on row 0 (t = {a:.6} s, which must show the T-pose); IK time range {a:.6} {b:.6}")
    });
    format!(
        "OpenSense: sensor_to_opensim_rotations = {x:.7} {y} {z} (IMUPlacer and IK), \
         base_imu_label = torso_imu, base_heading_axis = {torso_forward_axis}{span}"
    )
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_2;

    use super::*;
    use crate::kinematics::earth_from_body;

    fn frame(t_s: f64, q: [[f64; 4]; 3], settling: bool) -> HeldFrame {
        HeldFrame {
            t_s,
            quats_wxyz: q,
            settling,
        }
    }

    #[test]
    fn writes_the_exact_layout() {
        let mut out = String::new();
        let r = [1.0, 0.0, 0.0, 0.0];
        let h = [0.5, -0.5, 0.5, -0.5];
        write_sto(
            &mut out,
            100.0,
            Side::Left,
            &[(0.01, [r, h, [-0.0, 1.0, 0.0, 0.0]])],
        );
        assert_eq!(
            out,
            "DataRate=100.000000\nDataType=Quaternion\nversion=3\nOpenSimVersion=4.5\n\
             endheader\ntime\ttorso_imu\thumerus_l_imu\tradius_l_imu\n\
             0.010000\t1.000000000,0.000000000,0.000000000,0.000000000\t\
             0.500000000,-0.500000000,0.500000000,-0.500000000\t\
             0.000000000,1.000000000,0.000000000,0.000000000\n"
        );
    }

    #[test]
    fn hint_names_the_settings_and_the_time_range() {
        let mut out = String::new();
        let i = [1.0, 0.0, 0.0, 0.0];
        write_sto(
            &mut out,
            100.0,
            Side::Right,
            &[(1.02, [i; 3]), (1.03, [i; 3]), (9.5, [i; 3])],
        );
        assert_eq!(time_span(&out), Some((1.02, 9.5)));
        assert_eq!(
            opensense_hint(&out, crate::kinematics::Axis::PosZ),
            "OpenSense: sensor_to_opensim_rotations = -1.5707963 0 0 (IMUPlacer and IK), \
             base_imu_label = torso_imu, base_heading_axis = +z; IMUPlacer calibrates on row 0 \
             (t = 1.020000 s, which must show the T-pose); IK time range 1.020000 9.500000"
        );
        assert_eq!(time_span("endheader\ntime\n"), None);
    }

    #[test]
    fn row_zero_skips_settling_and_earlier_frames() {
        let i = [1.0, 0.0, 0.0, 0.0];
        let frames = [
            frame(0.99, [i; 3], false),
            frame(1.0, [i; 3], true),
            frame(1.01, [i; 3], false),
            frame(1.02, [i; 3], true),
        ];
        let rows = opensense_rows(&frames, &|_| [0.0; 3], 1.0).expect("rows");
        let t: Vec<f64> = rows.iter().map(|r| r.0).collect();
        assert_eq!(
            t,
            [1.01, 1.02],
            "later SETTLING frames stay; row 0 is clean"
        );
        assert!(opensense_rows(&frames[..2], &|_| [0.0; 3], 1.0).is_err());
    }

    #[test]
    fn independent_headings_end_up_in_the_torso_heading() {
        // q_i = K(ψ_i)·G·M_i: the same segment pose seen by sensors with different headings.
        let g = DQuat::from_rotation_y(0.4) * DQuat::from_rotation_x(-0.3);
        let m = DQuat::from_rotation_z(0.7) * DQuat::from_rotation_x(1.1);
        let psi = [0.3, -0.96, 1.76];
        let q = psi.map(|p| quat_to_wxyz(earth_from_body(p) * g * m));
        let rows = opensense_rows(&[frame(2.0, q, false)], &|_| psi, 0.0).expect("rows");
        let want = earth_from_body(psi[0]) * g * m;
        for cell in rows[0].1 {
            let got = quat_from_wxyz(cell);
            assert!(got.dot(want).abs() > 1.0 - 1e-12, "{got:?} vs {want:?}");
        }
    }

    #[test]
    fn a_torso_heading_reset_later_does_not_turn_the_reference() {
        let q = [[1.0, 0.0, 0.0, 0.0]; 3];
        let frames = [frame(0.0, q, false), frame(1.0, q, false)];
        let headings = |t: f64| if t < 0.5 { [0.0; 3] } else { [FRAC_PI_2; 3] };
        let rows = opensense_rows(&frames, &headings, 0.0).expect("rows");
        let turned = quat_from_wxyz(rows[1].1[0]);
        let want = DQuat::from_rotation_z(-FRAC_PI_2);
        assert!(turned.dot(want).abs() > 1.0 - 1e-12, "{turned:?}");
    }
}
