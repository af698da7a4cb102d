//! OpenSim 4 model (`.osim`) of armcap's arm, and the model's coordinates of a pose.
//!
//! Owns the model: its bodies (`torso`, `humerus_r`/`humerus_l`, `radius_r`/`radius_l`, named so
//! the orientation file's `<body>_imu` columns of [`super::sto`] find them), joints, coordinate
//! names, signs and default pose, and [`model_coordinates_deg`], the inverse of the model's joints
//! (what [`super::mot`] files carry). Must not compute kinematics: segment orientations come from
//! [`crate::kinematics`]. Same input, same bytes.
//!
//! Frames: ground = armcap's world frame (X anterior, Y up, Z to the subject's right), which is
//! also OpenSim's convention; every body frame equals the segment frame of `crate::kinematics`,
//! so the default pose (all coordinates at their defaults) is the T-pose and the joint centres
//! are armcap's neck, shoulder, elbow and wrist. Joints (`R` = rotation of child in parent,
//! right arm; the left arm is its mirror image through the XY plane, i.e. the Y and X axes are
//! negated):
//! - `ground_torso`: `Rz(torso_tilt) · Rx(torso_list) · Ry(torso_rotation)`, torso origin at the
//!   sternum sensor (ground origin).
//! - `shoulder_r` at `(0, L1, L2)` in the torso: `Ry(shoulder_plane) · Rx(90° −
//!   shoulder_elevation) · Rz(shoulder_axial_rotation)`. Plane and elevation equal armcap's CSV
//!   columns of the same names; the axial rotation is this Euler angle, not the CSV's swing-twist
//!   `shoulder_rotation`.
//! - `elbow_r` at `(0, 0, L3)` in the humerus: `Ry(elbow_flexion) · Rz(forearm_rotation)`, a
//!   signed hinge (positive = the forearm towards anterior from the T-pose; the CSV's elbow
//!   flexion is its magnitude) followed by the forearm twist (positive = supination).

use std::f64::consts::FRAC_PI_2;
use std::fmt::Write as _;

use glam::{DQuat, EulerRot};

use crate::kinematics::{Arms, Body, BodyModel, SegmentOrientations, Side, mirror};

/// Name of the model in the file.
pub const MODEL_NAME: &str = "armcap_arm";
/// Name of the model of both arms.
pub const BOTH_ARMS_MODEL_NAME: &str = "armcap_arms";
/// OpenSim document version written (4.0 layout; read by OpenSim 4.x).
const DOCUMENT_VERSION: u32 = 40000;
/// Standard gravity, m/s², along ground −Y.
use crate::kinematics::GRAVITY_MPS2;

/// The model's coordinates, in the order of [`model_coordinates_deg`] and of the MOT columns.
pub const COORDINATES: [&str; 8] = [
    "torso_tilt",
    "torso_list",
    "torso_rotation",
    "shoulder_plane",
    "shoulder_elevation",
    "shoulder_axial_rotation",
    "elbow_flexion",
    "forearm_rotation",
];

/// The model's coordinates for a body with `arms`: [`COORDINATES`] for one arm; with both, the
/// torso's three, then each arm's five with the side's suffix (`shoulder_plane_r`, …,
/// `forearm_rotation_l`), right first: the MOT columns of [`body_coordinates_deg`].
pub fn coordinate_names(arms: Arms) -> Vec<String> {
    if arms.single().is_some() {
        return COORDINATES.map(String::from).to_vec();
    }
    let mut v: Vec<String> = COORDINATES[..3].iter().map(|c| (*c).to_string()).collect();
    for side in arms.sides() {
        v.extend(
            COORDINATES[3..]
                .iter()
                .map(|c| format!("{c}_{}", suffix(*side))),
        );
    }
    v
}

/// `r` or `l`, OpenSim's side suffix.
fn suffix(side: Side) -> &'static str {
    match side {
        Side::Right => "r",
        Side::Left => "l",
    }
}

/// The coordinates ([`coordinate_names`] order) of a body whose arms (in body order, right
/// first) are at `arms`: the torso's from the first arm, each arm's own from its segments.
pub fn body_coordinates_deg(arms: &[(Side, SegmentOrientations)]) -> Vec<f64> {
    let mut v = Vec::new();
    for (i, (side, g)) in arms.iter().enumerate() {
        let c = model_coordinates_deg(*side, g);
        if i == 0 {
            v.extend_from_slice(&c[..3]);
        }
        v.extend_from_slice(&c[3..]);
    }
    v
}

/// Default value of each coordinate, degrees: the T-pose.
pub const DEFAULT_COORDINATES_DEG: [f64; 8] = [0.0, 0.0, 0.0, 0.0, 90.0, 0.0, 0.0, 0.0];

/// Body names `[torso, upper arm, forearm]` for `side` (the `.sto` columns minus `_imu`).
pub fn body_names(side: Side) -> [&'static str; 3] {
    match side {
        Side::Right => ["torso", "humerus_r", "radius_r"],
        Side::Left => ["torso", "humerus_l", "radius_l"],
    }
}

/// The model's coordinates (degrees, [`COORDINATES`] order) that put its bodies at the segment
/// orientations `g`: the exact inverse of the joints for the torso and the shoulder; for the
/// elbow the hinge and twist that best match (a carrying-angle component, which the hinge
/// cannot take, is dropped). Left-arm rotations are mirrored first, as the model mirrors its
/// axes, so both arms give the same numbers for mirror-image poses.
pub fn model_coordinates_deg(side: Side, g: &SegmentOrientations) -> [f64; 8] {
    let (tilt, list, rot) = g.torso.normalize().to_euler(EulerRot::ZXY);
    let shoulder = g.torso.conjugate() * g.upper_arm;
    let elbow = g.upper_arm.conjugate() * g.forearm;
    let (shoulder, elbow) = match side {
        Side::Right => (shoulder, elbow),
        Side::Left => (mirror(shoulder), mirror(elbow)),
    };
    let (plane, x, axial) = shoulder.normalize().to_euler(EulerRot::YXZ);
    let (flexion, _carrying, twist) = elbow.normalize().to_euler(EulerRot::YXZ);
    [tilt, list, rot, plane, FRAC_PI_2 - x, axial, flexion, twist].map(f64::to_degrees)
}

/// Segment orientations of the model at `coordinates_deg` ([`COORDINATES`] order): the forward
/// map of the joints, the inverse of [`model_coordinates_deg`].
pub fn segments_at(side: Side, coordinates_deg: &[f64; 8]) -> SegmentOrientations {
    let [tilt, list, rot, plane, elev, axial, flex, twist] = coordinates_deg.map(f64::to_radians);
    let torso = DQuat::from_euler(EulerRot::ZXY, tilt, list, rot);
    let shoulder = DQuat::from_euler(EulerRot::YXZ, plane, FRAC_PI_2 - elev, axial);
    let elbow = DQuat::from_rotation_y(flex) * DQuat::from_rotation_z(twist);
    let (shoulder, elbow) = match side {
        Side::Right => (shoulder, elbow),
        Side::Left => (mirror(shoulder), mirror(elbow)),
    };
    let upper_arm = torso * shoulder;
    SegmentOrientations {
        torso,
        upper_arm,
        forearm: upper_arm * elbow,
    }
}

/// One `TransformAxis` of a `CustomJoint`: its axis, and the coordinate driving it with
/// `angle = slope · q + intercept` (radians), or none (fixed at 0).
struct Axis<'a> {
    name: &'a str,
    axis: [f64; 3],
    coordinate: Option<(&'a str, f64, f64)>,
}

/// One coordinate of a joint: name, default (rad), range (rad; never clamped).
struct Coord<'a> {
    name: &'a str,
    default_rad: f64,
    range_rad: [f64; 2],
}

/// A `CustomJoint` between a parent frame (offset `at` in the parent body) and a child body.
struct Joint<'a> {
    name: &'a str,
    parent: &'a str,
    child: &'a str,
    at: [f64; 3],
    coordinates: Vec<Coord<'a>>,
    axes: [Axis<'a>; 3],
}

fn vec3(v: [f64; 3]) -> String {
    format!("{} {} {}", v[0], v[1], v[2])
}

/// Indentation of a given depth.
fn tabs(depth: usize) -> String {
    "\t".repeat(depth)
}

fn write_body(out: &mut String, name: &str, mass_kg: f64, centre: [f64; 3], inertia: f64) {
    let t = tabs(4);
    let _ = writeln!(out, "{t}<Body name=\"{name}\">");
    let _ = writeln!(out, "{t}\t<mass>{mass_kg}</mass>");
    let _ = writeln!(out, "{t}\t<mass_center>{}</mass_center>", vec3(centre));
    let _ = writeln!(
        out,
        "{t}\t<inertia>{inertia} {inertia} {inertia} 0 0 0</inertia>"
    );
    let _ = writeln!(out, "{t}</Body>");
}

fn write_offset_frame(out: &mut String, name: &str, parent: &str, at: [f64; 3]) {
    let t = tabs(6);
    let _ = writeln!(out, "{t}<PhysicalOffsetFrame name=\"{name}\">");
    let _ = writeln!(out, "{t}\t<socket_parent>{parent}</socket_parent>");
    let _ = writeln!(out, "{t}\t<translation>{}</translation>", vec3(at));
    let _ = writeln!(out, "{t}\t<orientation>0 0 0</orientation>");
    let _ = writeln!(out, "{t}</PhysicalOffsetFrame>");
}

fn write_coordinate(out: &mut String, c: &Coord<'_>) {
    let t = tabs(6);
    let _ = writeln!(out, "{t}<Coordinate name=\"{}\">", c.name);
    let _ = writeln!(out, "{t}\t<default_value>{}</default_value>", c.default_rad);
    let _ = writeln!(
        out,
        "{t}\t<range>{} {}</range>",
        c.range_rad[0], c.range_rad[1]
    );
    let _ = writeln!(out, "{t}\t<clamped>false</clamped>");
    let _ = writeln!(out, "{t}\t<locked>false</locked>");
    let _ = writeln!(out, "{t}</Coordinate>");
}

fn write_axis(out: &mut String, a: &Axis<'_>) {
    let t = tabs(6);
    let _ = writeln!(out, "{t}<TransformAxis name=\"{}\">", a.name);
    let coordinate = a.coordinate.map_or("", |c| c.0);
    let _ = writeln!(out, "{t}\t<coordinates>{coordinate}</coordinates>");
    let _ = writeln!(out, "{t}\t<axis>{}</axis>", vec3(a.axis));
    match a.coordinate {
        Some((_, slope, intercept)) => {
            let _ = writeln!(
                out,
                "{t}\t<LinearFunction name=\"function\">\n{t}\t\t<coefficients>{slope} \
                 {intercept}</coefficients>\n{t}\t</LinearFunction>"
            );
        }
        None => {
            let _ = writeln!(
                out,
                "{t}\t<Constant name=\"function\">\n{t}\t\t<value>0</value>\n{t}\t</Constant>"
            );
        }
    }
    let _ = writeln!(out, "{t}</TransformAxis>");
}

fn write_joint(out: &mut String, j: &Joint<'_>) {
    let t = tabs(4);
    let (parent_frame, child_frame) = (
        format!("{}_offset", j.parent),
        format!("{}_offset", j.child),
    );
    let _ = writeln!(out, "{t}<CustomJoint name=\"{}\">", j.name);
    let _ = writeln!(
        out,
        "{t}\t<socket_parent_frame>{parent_frame}</socket_parent_frame>"
    );
    let _ = writeln!(
        out,
        "{t}\t<socket_child_frame>{child_frame}</socket_child_frame>"
    );
    let _ = writeln!(out, "{t}\t<coordinates>");
    j.coordinates.iter().for_each(|c| write_coordinate(out, c));
    let _ = writeln!(out, "{t}\t</coordinates>\n{t}\t<frames>");
    let parent_path = match j.parent {
        "ground" => "/ground".to_string(),
        p => format!("/bodyset/{p}"),
    };
    write_offset_frame(out, &parent_frame, &parent_path, j.at);
    write_offset_frame(
        out,
        &child_frame,
        &format!("/bodyset/{}", j.child),
        [0.0; 3],
    );
    let _ = writeln!(out, "{t}\t</frames>\n{t}\t<SpatialTransform>");
    j.axes.iter().for_each(|a| write_axis(out, a));
    for (k, axis) in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        .into_iter()
        .enumerate()
    {
        let name = format!("translation{}", k + 1);
        let fixed = Axis {
            name: &name,
            axis,
            coordinate: None,
        };
        write_axis(out, &fixed);
    }
    let _ = writeln!(out, "{t}\t</SpatialTransform>\n{t}</CustomJoint>");
}

fn axis<'a>(name: &'a str, axis: [f64; 3], coordinate: Option<(&'a str, f64, f64)>) -> Axis<'a> {
    Axis {
        name,
        axis,
        coordinate,
    }
}

/// Coordinate `i` of [`COORDINATES`] (its default and range), named `name` in the file.
fn coord(name: &str, i: usize) -> Coord<'_> {
    let range_deg = match COORDINATES[i] {
        "shoulder_elevation" => ELEVATION_RANGE_DEG,
        _ => FULL_RANGE_DEG,
    };
    Coord {
        name,
        default_rad: DEFAULT_COORDINATES_DEG[i].to_radians(),
        range_rad: range_deg.map(f64::to_radians),
    }
}

/// Range of most coordinates, degrees. No coordinate is clamped: the model must follow
/// whatever the sensors measured, and a clamp makes inverse kinematics stick at the bound
/// (tried: shoulder elevation clamped at 0° with the arm hanging).
const FULL_RANGE_DEG: [f64; 2] = [-180.0, 180.0];
/// Shoulder elevation's geometric range, degrees (what [`model_coordinates_deg`] gives; inverse
/// kinematics may pass through the hanging arm into the mirror branch, plane + 180° with a
/// negative elevation, which is the same pose).
const ELEVATION_RANGE_DEG: [f64; 2] = [0.0, 180.0];

/// The torso's joint to the ground; `names` are its three coordinates.
fn torso_joint(names: &[String]) -> Joint<'_> {
    let [tilt, list, rot] = [0, 1, 2].map(|i| names[i].as_str());
    Joint {
        name: "ground_torso",
        parent: "ground",
        child: "torso",
        at: [0.0; 3],
        coordinates: vec![coord(tilt, 0), coord(list, 1), coord(rot, 2)],
        axes: [
            axis("rotation1", [0.0, 0.0, 1.0], Some((tilt, 1.0, 0.0))),
            axis("rotation2", [1.0, 0.0, 0.0], Some((list, 1.0, 0.0))),
            axis("rotation3", [0.0, 1.0, 0.0], Some((rot, 1.0, 0.0))),
        ],
    }
}

/// The shoulder and elbow of the arm `model` (see the module docs); `names` are its five
/// coordinates ([`COORDINATES`]`[3..]` order).
fn arm_joints<'a>(model: &BodyModel, names: &'a [String]) -> [Joint<'a>; 2] {
    let [torso, humerus, radius] = body_names(model.side);
    let s = model.side.z_sign();
    let [l1, l2, l3, _] = model.lengths.as_array();
    let [plane, elev, axial, flex, twist] = [0, 1, 2, 3, 4].map(|i| names[i].as_str());
    let (shoulder, elbow) = match model.side {
        Side::Right => ("shoulder_r", "elbow_r"),
        Side::Left => ("shoulder_l", "elbow_l"),
    };
    [
        Joint {
            name: shoulder,
            parent: torso,
            child: humerus,
            at: [0.0, l1, s * l2],
            coordinates: vec![coord(plane, 3), coord(elev, 4), coord(axial, 5)],
            axes: [
                axis("rotation1", [0.0, s, 0.0], Some((plane, 1.0, 0.0))),
                axis("rotation2", [s, 0.0, 0.0], Some((elev, -1.0, FRAC_PI_2))),
                axis("rotation3", [0.0, 0.0, 1.0], Some((axial, 1.0, 0.0))),
            ],
        },
        Joint {
            name: elbow,
            parent: humerus,
            child: radius,
            at: [0.0, 0.0, s * l3],
            coordinates: vec![coord(flex, 6), coord(twist, 7)],
            axes: [
                axis("rotation1", [0.0, s, 0.0], Some((flex, 1.0, 0.0))),
                axis("rotation2", [s, 0.0, 0.0], None),
                axis("rotation3", [0.0, 0.0, 1.0], Some((twist, 1.0, 0.0))),
            ],
        },
    ]
}

/// Masses (kg) and the isotropic inertia (kg·m²) of `[torso, upper arm, forearm]`: plausible
/// adult values. Orientation tracking ignores them; OpenSim needs a valid mass distribution.
const MASSES_KG: [f64; 3] = [15.0, 2.0, 1.5];
/// See [`MASSES_KG`].
const INERTIAS_KGM2: [f64; 3] = [0.2, 0.015, 0.01];

/// The joint-centre markers: `neck` (the first arm's), then each arm's `shoulder`, `elbow`,
/// `wrist` (with both arms suffixed `_r` / `_l`).
fn write_markers(out: &mut String, body: &Body) {
    let both = body.arms.len() > 1;
    let t = tabs(4);
    out.push_str("\t\t<MarkerSet name=\"markerset\">\n\t\t\t<objects>\n");
    let l1 = body.primary().lengths.l1_m;
    let mut markers = vec![("neck".to_string(), "torso", [0.0, l1, 0.0])];
    for model in &body.arms {
        let [torso, humerus, radius] = body_names(model.side);
        let s = model.side.z_sign();
        let [l1, l2, l3, l4] = model.lengths.as_array();
        let name = |n: &str| match both {
            true => format!("{n}_{}", suffix(model.side)),
            false => n.to_string(),
        };
        markers.push((name("shoulder"), torso, [0.0, l1, s * l2]));
        markers.push((name("elbow"), humerus, [0.0, 0.0, s * l3]));
        markers.push((name("wrist"), radius, [0.0, 0.0, s * l4]));
    }
    for (name, body, at) in markers {
        let _ = writeln!(out, "{t}<Marker name=\"{name}\">");
        let _ = writeln!(
            out,
            "{t}\t<socket_parent_frame>/bodyset/{body}</socket_parent_frame>"
        );
        let _ = writeln!(out, "{t}\t<location>{}</location>", vec3(at));
        let _ = writeln!(out, "{t}\t<fixed>true</fixed>\n{t}</Marker>");
    }
    out.push_str("\t\t\t</objects>\n\t\t\t<groups />\n\t\t</MarkerSet>\n");
}

/// Write the whole model of `model` (side and segment lengths).
pub fn write_osim(out: &mut String, model: &BodyModel) {
    write_osim_body(out, &Body::one(*model));
}

/// Write the whole model of `body`: one arm as [`write_osim`], or both arms on one torso
/// (model [`BOTH_ARMS_MODEL_NAME`], bodies `humerus_r`, `radius_r`, `humerus_l`, `radius_l`,
/// the coordinates of [`coordinate_names`], markers suffixed `_r` / `_l`).
pub fn write_osim_body(out: &mut String, body: &Body) {
    let (name, what) = match body.arms.len() > 1 {
        false => (MODEL_NAME, "torso, upper arm and forearm"),
        true => (
            BOTH_ARMS_MODEL_NAME,
            "torso and both arms' upper arm and forearm",
        ),
    };
    let _ = writeln!(
        out,
        "<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n<OpenSimDocument \
         Version=\"{DOCUMENT_VERSION}\">\n\t<Model name=\"{name}\">"
    );
    let _ = writeln!(
        out,
        "\t\t<credits>armcap {}: {what} of the recorded subject; default \
         pose = T-pose</credits>",
        env!("CARGO_PKG_VERSION")
    );
    out.push_str("\t\t<length_units>meters</length_units>\n\t\t<force_units>N</force_units>\n");
    let _ = writeln!(out, "\t\t<gravity>0 {} 0</gravity>", -GRAVITY_MPS2);
    out.push_str(
        "\t\t<Ground name=\"ground\" />\n\t\t<BodySet name=\"bodyset\">\n\t\t\t<objects>\n",
    );
    write_body(out, "torso", MASSES_KG[0], [0.0; 3], INERTIAS_KGM2[0]);
    for model in &body.arms {
        let [l3, l4] = [model.lengths.l3_m, model.lengths.l4_m];
        let s = model.side.z_sign();
        let centres = [[0.0, 0.0, s * l3 / 2.0], [0.0, 0.0, s * l4 / 2.0]];
        let [_, humerus, radius] = body_names(model.side);
        for (i, name) in [humerus, radius].into_iter().enumerate() {
            write_body(
                out,
                name,
                MASSES_KG[i + 1],
                centres[i],
                INERTIAS_KGM2[i + 1],
            );
        }
    }
    out.push_str("\t\t\t</objects>\n\t\t\t<groups />\n\t\t</BodySet>\n");
    out.push_str("\t\t<JointSet name=\"jointset\">\n\t\t\t<objects>\n");
    let names = coordinate_names(body.kind());
    write_joint(out, &torso_joint(&names));
    for (k, model) in body.arms.iter().enumerate() {
        let arm_names = &names[3 + 5 * k..8 + 5 * k];
        arm_joints(model, arm_names)
            .iter()
            .for_each(|j| write_joint(out, j));
    }
    out.push_str("\t\t\t</objects>\n\t\t\t<groups />\n\t\t</JointSet>\n");
    write_markers(out, body);
    out.push_str("\t</Model>\n</OpenSimDocument>\n");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{JointAngles, joint_angles, rotation_angle};

    fn pose() -> SegmentOrientations {
        let torso = DQuat::from_euler(EulerRot::XYZ, 0.1, -0.2, 0.05);
        let upper_arm = torso * DQuat::from_euler(EulerRot::YXZ, 0.7, 0.4, -0.5);
        SegmentOrientations {
            torso,
            upper_arm,
            forearm: upper_arm * DQuat::from_rotation_y(1.2) * DQuat::from_rotation_z(0.3),
        }
    }

    fn same(a: &SegmentOrientations, b: &SegmentOrientations) -> f64 {
        let pairs = [
            (a.torso, b.torso),
            (a.upper_arm, b.upper_arm),
            (a.forearm, b.forearm),
        ];
        pairs
            .iter()
            .map(|(x, y)| rotation_angle(*x, *y))
            .fold(0.0, f64::max)
    }

    #[test]
    fn coordinates_invert_the_joints_on_both_sides() {
        for side in [Side::Right, Side::Left] {
            let mut g = pose();
            if side == Side::Left {
                let r = pose();
                g.upper_arm = g.torso * mirror(r.torso.conjugate() * r.upper_arm);
                g.forearm = g.upper_arm * mirror(r.upper_arm.conjugate() * r.forearm);
            }
            let c = model_coordinates_deg(side, &g);
            assert!(same(&segments_at(side, &c), &g) < 1e-9, "{side:?} {c:?}");
        }
    }

    #[test]
    fn plane_elevation_and_elbow_are_the_csv_angles() {
        let g = pose();
        let c = model_coordinates_deg(Side::Right, &g);
        let a: JointAngles = joint_angles(&BodyModel::default(), &g);
        assert!((c[3] - a.shoulder_plane_deg).abs() < 1e-9);
        assert!((c[4] - a.shoulder_elevation_deg).abs() < 1e-9);
        assert!((c[6] - a.elbow_flexion_deg).abs() < 1e-9);
        assert!((c[7] - a.forearm_rotation_deg).abs() < 1e-9);
    }

    #[test]
    fn default_pose_is_the_t_pose() {
        let g = segments_at(Side::Right, &DEFAULT_COORDINATES_DEG);
        assert!(same(&g, &SegmentOrientations::IDENTITY) < 1e-12);
        let c = model_coordinates_deg(Side::Left, &SegmentOrientations::IDENTITY);
        for (a, b) in c.iter().zip(DEFAULT_COORDINATES_DEG) {
            assert!((a - b).abs() < 1e-9, "{c:?}");
        }
    }

    #[test]
    fn the_file_names_bodies_joints_and_coordinates() {
        let mut out = String::new();
        write_osim(&mut out, &BodyModel::default());
        for needle in [
            "<Body name=\"torso\">",
            "<Body name=\"humerus_r\">",
            "<Body name=\"radius_r\">",
            "<CustomJoint name=\"shoulder_r\">",
            "<translation>0 0.2 0.18</translation>",
            "<translation>0 0 0.3</translation>",
            "<coordinates>shoulder_elevation</coordinates>",
            "<coefficients>-1 1.5707963267948966</coefficients>",
            "<default_value>1.5707963267948966</default_value>",
            "<location>0 0 0.25</location>",
        ] {
            assert!(out.contains(needle), "missing {needle}");
        }
        for name in COORDINATES {
            assert!(
                out.contains(&format!("<Coordinate name=\"{name}\">")),
                "{name}"
            );
        }
        let mut left = String::new();
        let model = BodyModel {
            side: Side::Left,
            ..BodyModel::default()
        };
        write_osim(&mut left, &model);
        assert!(left.contains("<translation>0 0.2 -0.18</translation>"));
        assert!(left.contains("<axis>0 -1 0</axis>") && left.contains("humerus_l"));
    }
}
