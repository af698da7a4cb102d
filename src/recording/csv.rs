//! The joint-angle CSV that `armcap process` and `armcap export --format csv` write: one
//! header whatever the input, the stable contract columns first, extra columns after (new
//! columns are added at the end: the drift-free inclinations last). With both
//! arms tracked every column after `t` appears once per arm, prefixed `right_` and `left_`
//! (right first): `t,right_shoulder_plane,…,right_isb_valid,left_shoulder_plane,…`.
//!
//! Owns the column list and the number formatting (fixed point via integer formatting, never
//! `-0`). Must not compute anything: rows come from the engine's output frames.

use std::io::{self, Write};

use crate::kinematics::{ArmState, JointAngles, JointPositions, Side};

/// The output header: the stable contract columns, then the extra columns.
pub const OUTPUT_HEADER: &str = "t,shoulder_plane,shoulder_elevation,shoulder_rotation,\
elbow_flexion,forearm_rotation,neck_x,neck_y,neck_z,shoulder_x,shoulder_y,shoulder_z,elbow_x,\
elbow_y,elbow_z,wrist_x,wrist_y,wrist_z,plane_valid,isb_plane_of_elevation,isb_elevation,\
isb_axial_rotation,isb_valid,humeral_inclination,forearm_inclination";

/// The header of a body with arms `sides` (one arm: [`OUTPUT_HEADER`]).
pub fn header(sides: &[Side]) -> String {
    if sides.len() < 2 {
        return OUTPUT_HEADER.to_string();
    }
    let columns: Vec<&str> = OUTPUT_HEADER.split(',').skip(1).collect();
    let mut h = String::from("t");
    for side in sides {
        for c in &columns {
            h.push(',');
            h.push_str(side.name());
            h.push('_');
            h.push_str(c);
        }
    }
    h
}

/// Decimals written for angles (degrees): 0.0001° is far below any sensor's resolution.
const ANGLE_DECIMALS: usize = 4;

/// Decimals written for positions (metres): 1 µm.
const POSITION_DECIMALS: usize = 6;

/// Beyond this scaled magnitude fixed-point integer formatting could overflow: plain `{}`.
const MAX_FIXED_POINT: f64 = 9.0e15;

/// Write `,v` in fixed point with `decimals` places (`scale` = 10^decimals), via integer
/// formatting (several times faster than `{:.N}` on floats); −0 prints as 0.
fn write_fixed(out: &mut impl Write, v: f64, decimals: usize, scale: u64) -> io::Result<()> {
    let scaled = (v * scale as f64).round();
    if !scaled.is_finite() || scaled.abs() >= MAX_FIXED_POINT {
        return write!(out, ",{v}");
    }
    let n = scaled as i64;
    let sign = if n < 0 { "-" } else { "" };
    let n = n.unsigned_abs();
    write!(out, ",{sign}{}.{:0decimals$}", n / scale, n % scale)
}

/// One row: `t`, the contract columns, the extra columns, newline.
pub fn write_row(
    out: &mut impl Write,
    t_s: f64,
    a: &JointAngles,
    p: &JointPositions,
) -> io::Result<()> {
    write!(out, "{t_s}")?;
    write_cells(out, a, p)?;
    writeln!(out)
}

/// One row of a body: `t`, then every arm's columns in order ([`header`]), newline.
pub fn write_body_row(out: &mut impl Write, t_s: f64, arms: &[ArmState]) -> io::Result<()> {
    write!(out, "{t_s}")?;
    for arm in arms {
        write_cells(out, &arm.angles, &arm.positions)?;
    }
    writeln!(out)
}

/// One arm's columns, each `,value`.
fn write_cells(out: &mut impl Write, a: &JointAngles, p: &JointPositions) -> io::Result<()> {
    let (ad, pd) = (ANGLE_DECIMALS, POSITION_DECIMALS);
    let (sa, sp) = (10u64.pow(ad as u32), 10u64.pow(pd as u32));
    let angles = [
        a.shoulder_plane_deg,
        a.shoulder_elevation_deg,
        a.shoulder_rotation_deg,
        a.elbow_flexion_deg,
        a.forearm_rotation_deg,
    ];
    for v in angles {
        write_fixed(out, v, ad, sa)?;
    }
    for v in [p.neck, p.shoulder, p.elbow, p.wrist] {
        for c in v.to_array() {
            write_fixed(out, c, pd, sp)?;
        }
    }
    write!(out, ",{}", u8::from(a.plane_valid))?;
    let isb = [
        a.isb.plane_of_elevation_deg,
        a.isb.elevation_deg,
        a.isb.axial_rotation_deg,
    ];
    for v in isb {
        write_fixed(out, v, ad, sa)?;
    }
    write!(out, ",{}", u8::from(a.isb.valid))?;
    for v in [a.humeral_inclination_deg, a.forearm_inclination_deg] {
        write_fixed(out, v, ad, sa)?;
    }
    Ok(())
}
