//! Biovision hierarchy (BVH) writer for the arm chain, or both arms' chains under one root.
//!
//! Owns the BVH text layout and the Euler decomposition of joint rotations. Must not compute
//! kinematics: it takes calibrated segment orientations (world ← segment, the body frame of
//! [`crate::kinematics`]) frame by frame and writes them; same input, same bytes.
//!
//! Hierarchy: `ROOT torso` (at the sternum, the origin) → `JOINT neck` (offset L1 up, no sensor,
//! rotation always 0) → `JOINT shoulder_r` (offset L2 along +Z, −Z for the left arm) →
//! `JOINT elbow_r` (offset L3) → `End Site` (the wrist, offset L4). Units: metres; axes: the body
//! frame (X anterior, Y up, Z to the subject's right), which is BVH's usual Y-up.
//!
//! Channels: every joint has `Zrotation Xrotation Yrotation` in degrees, meaning the local
//! rotation matrix is `Rz(z) · Rx(x) · Ry(y)` (the BVH reading order; Blender names this Euler
//! order `YXZ`, after the axis applied first). The root also has `Xposition Yposition Zposition`
//! first (always 0). `Frame Time` is the exact `1 / rate` in shortest round-trip form. Local
//! rotations: torso = G_torso, neck = identity, shoulder = G_torso⁻¹ · G_upper_arm,
//! elbow = G_upper_arm⁻¹ · G_forearm, so composing down the chain gives back each G.
//!
//! Both arms ([`write_bvh_body`]): the neck has two children, `shoulder_r` (offset
//! `(0, L1ʳ − L1ʳ, +L2ʳ)`) then `shoulder_l` (offset `(0, L1ˡ − L1ʳ, −L2ˡ)`, the left arm's
//! lengths mirrored to −Z), each with its elbow and End Site; the neck sits at the right arm's
//! L1. Channels in file order: root, neck, shoulder_r, elbow_r, shoulder_l, elbow_l; every
//! shoulder's rotation is relative to the root's torso (the right arm's G_torso).

use std::fmt::Write as _;

use glam::{DQuat, EulerRot};

use crate::kinematics::Side;

/// Decimal places of every number in the file.
const DECIMALS: usize = 6;

/// What the hierarchy needs to know about the body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BvhBody {
    /// L1..L4: sternum→neck, neck→shoulder, shoulder→elbow, elbow→wrist, metres.
    pub segment_lengths_m: [f64; 4],
    /// Which arm.
    pub side: Side,
}

/// Euler angles `[z, x, y]` in degrees with `q = Rz(z) · Rx(x) · Ry(y)`.
pub fn zxy_degrees(q: DQuat) -> [f64; 3] {
    let (z, x, y) = q.normalize().to_euler(EulerRot::ZXY);
    [z.to_degrees(), x.to_degrees(), y.to_degrees()]
}

/// Fewest significant digits of `Frame Time`.
const FRAME_TIME_MIN_DIGITS: usize = 9;

/// `Frame Time` text: the shortest decimal that parses back to the same f64 (1/120 s is
/// `0.008333333333333333`, so a reader's 1 / Frame Time is the rate to the last bit; 6 decimals
/// made it 120.0048), padded with zeros to at least 9 significant digits
/// (`0.0100000000`).
pub fn frame_time_text(dt_s: f64) -> String {
    let mut s = format!("{dt_s}");
    if !s.contains('.') {
        s.push('.');
    }
    let significant = s
        .trim_start_matches(['-', '0', '.'])
        .chars()
        .filter(char::is_ascii_digit)
        .count();
    s.extend(std::iter::repeat_n(
        '0',
        FRAME_TIME_MIN_DIGITS.saturating_sub(significant),
    ));
    s
}

/// The local joint rotations (torso, neck, shoulder, elbow) for segment orientations
/// `[torso, upper_arm, forearm]`.
pub fn local_rotations(g: [DQuat; 3]) -> [DQuat; 4] {
    let [t, ua, fa] = g;
    [t, DQuat::IDENTITY, t.inverse() * ua, ua.inverse() * fa]
}

fn joint_names(side: Side) -> [&'static str; 2] {
    match side {
        Side::Right => ["shoulder_r", "elbow_r"],
        Side::Left => ["shoulder_l", "elbow_l"],
    }
}

fn offset(out: &mut String, depth: usize, v: [f64; 3]) {
    let tabs = "\t".repeat(depth);
    let _ = writeln!(
        out,
        "{tabs}OFFSET {:.p$} {:.p$} {:.p$}",
        v[0],
        v[1],
        v[2],
        p = DECIMALS
    );
}

fn write_hierarchy(out: &mut String, arms: &[BvhBody]) {
    let l1 = arms.first().map_or(0.0, |a| a.segment_lengths_m[0]);
    let rot = "CHANNELS 3 Zrotation Xrotation Yrotation";
    out.push_str("HIERARCHY\nROOT torso\n{\n");
    offset(out, 1, [0.0, 0.0, 0.0]);
    out.push_str("\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n");
    out.push_str("\tJOINT neck\n\t{\n");
    offset(out, 2, [0.0, l1, 0.0]);
    let _ = writeln!(out, "\t\t{rot}");
    for arm in arms {
        write_arm(out, arm, l1);
    }
    out.push_str("\t}\n}\n");
}

/// One arm's chain under the neck at height `neck_l1_m`: its shoulder sits at its own L1 and
/// L2 (mirrored to −Z for the left arm), so both arms' joints are where each arm's lengths put
/// them.
fn write_arm(out: &mut String, body: &BvhBody, neck_l1_m: f64) {
    let [l1, l2, l3, l4] = body.segment_lengths_m;
    let zs = body.side.z_sign();
    let [shoulder, elbow] = joint_names(body.side);
    let rot = "CHANNELS 3 Zrotation Xrotation Yrotation";
    let _ = writeln!(out, "\t\tJOINT {shoulder}\n\t\t{{");
    offset(out, 3, [0.0, l1 - neck_l1_m, zs * l2]);
    let _ = writeln!(out, "\t\t\t{rot}\n\t\t\tJOINT {elbow}\n\t\t\t{{");
    offset(out, 4, [0.0, 0.0, zs * l3]);
    let _ = writeln!(out, "\t\t\t\t{rot}\n\t\t\t\tEnd Site\n\t\t\t\t{{");
    offset(out, 5, [0.0, 0.0, zs * l4]);
    out.push_str("\t\t\t\t}\n\t\t\t}\n\t\t}\n");
}

/// Write a whole BVH file of one arm: `frames` are segment orientations `[torso, upper_arm,
/// forearm]` sampled every `frame_time_s`.
pub fn write_bvh(out: &mut String, body: &BvhBody, frame_time_s: f64, frames: &[[DQuat; 3]]) {
    let frames: Vec<Vec<[DQuat; 3]>> = frames.iter().map(|g| vec![*g]).collect();
    write_bvh_body(out, std::slice::from_ref(body), frame_time_s, &frames);
}

/// Write a whole BVH file of a body with `arms` (one or both, right first) under one torso
/// root: each frame holds every arm's `[torso, upper_arm, forearm]` in the order of `arms`; the
/// root and the neck take the first arm's torso, every shoulder is relative to it.
pub fn write_bvh_body(
    out: &mut String,
    arms: &[BvhBody],
    frame_time_s: f64,
    frames: &[Vec<[DQuat; 3]>],
) {
    write_hierarchy(out, arms);
    let _ = writeln!(
        out,
        "MOTION\nFrames: {}\nFrame Time: {}",
        frames.len(),
        frame_time_text(frame_time_s)
    );
    for g in frames {
        let zero = 0.0_f64;
        let _ = write!(out, "{zero:.p$} {zero:.p$} {zero:.p$}", p = DECIMALS);
        for q in body_rotations(g) {
            for a in zxy_degrees(q) {
                // Normalise −0.000000 to 0.000000 so equal rotations give equal bytes.
                let a = if a.abs() < 0.5e-6 { 0.0 } else { a };
                let _ = write!(out, " {a:.p$}", p = DECIMALS);
            }
        }
        out.push('\n');
    }
}

/// The local rotations of every joint in file order: torso, neck, then each arm's shoulder
/// and elbow, for the arms' `[torso, upper_arm, forearm]` (the first arm's torso is the root).
fn body_rotations(arms: &[[DQuat; 3]]) -> Vec<DQuat> {
    let Some(first) = arms.first() else {
        return Vec::new();
    };
    let torso = first[0];
    let mut r = vec![torso, DQuat::IDENTITY];
    for [_, ua, fa] in arms {
        r.push(torso.inverse() * *ua);
        r.push(ua.inverse() * *fa);
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zxy_means_rz_rx_ry() {
        let (z, x, y) = (0.3_f64, -0.7_f64, 1.1_f64);
        let q = DQuat::from_rotation_z(z) * DQuat::from_rotation_x(x) * DQuat::from_rotation_y(y);
        let a = zxy_degrees(q);
        assert!((a[0] - z.to_degrees()).abs() < 1e-9);
        assert!((a[1] - x.to_degrees()).abs() < 1e-9);
        assert!((a[2] - y.to_degrees()).abs() < 1e-9);
    }

    #[test]
    fn frame_time_reads_back_as_the_exact_rate() {
        let body = BvhBody {
            segment_lengths_m: [0.2, 0.18, 0.3, 0.25],
            side: Side::Right,
        };
        for (rate, text) in [
            (120.0, "0.008333333333333333"),
            (100.0, "0.0100000000"),
            (200.0 / 3.0, "0.0150000000"),
            (0.5, "2.00000000"),
            (1.0 / 3.0, "3.00000000"),
            (1.0 / 7.0, "7.00000000"),
            (7.0, "0.14285714285714285"),
        ] {
            assert_eq!(frame_time_text(1.0 / rate), text);
            assert_eq!(text.parse::<f64>(), Ok(1.0 / rate));
        }
        // The writer prints it so (it once printed `{dt}`: `0.01` at 100 Hz).
        for (rate, text) in [(120.0, "0.008333333333333333"), (100.0, "0.0100000000")] {
            let mut out = String::new();
            write_bvh(&mut out, &body, 1.0 / rate, &[]);
            assert!(
                out.contains(&format!("Frames: 0\nFrame Time: {text}\n")),
                "{out}"
            );
        }
    }

    #[test]
    fn local_rotations_compose_back_to_segments() {
        let t = DQuat::from_euler(EulerRot::XYZ, 0.1, 0.2, 0.3);
        let ua = DQuat::from_euler(EulerRot::XYZ, -1.0, 0.4, 2.0);
        let fa = DQuat::from_euler(EulerRot::XYZ, 0.5, -1.3, 0.2);
        let [r0, r1, r2, r3] = local_rotations([t, ua, fa]);
        assert!((r0 * r1 * r2).angle_between(ua) < 1e-6);
        assert!((r0 * r1 * r2 * r3).angle_between(fa) < 1e-6);
    }
}
