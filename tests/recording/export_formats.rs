//! Export tests: BVH, STO and MOT parsed back with small independent readers written here, and
//! checked against the CSV export (joint positions and angles), the calibration, the OpenSim
//! model's own joint map and the simulator's ground truth; the same session exports to the same
//! bytes every time.

use armcap::calibration::{HeadingMode, Pose};
use armcap::engine::export::{ExportOptions, Format, export_session};
use armcap::kinematics::{BodyModel, Side, earth_from_body, joint_angles, quat_from_wxyz};
use armcap::recording::osim::{COORDINATES, segments_at};
use armcap::recording::session::{Session, SessionEvent};
use armcap::sim::{SimSettings, Simulator};

use crate::support::synthetic;

/// Seconds recorded: T-pose (0–2 s), N-pose (3–5 s), then movement.
const SECONDS: f64 = 9.0;

pub(crate) type M3 = [[f64; 3]; 3];

fn matmul(a: &M3, b: &M3) -> M3 {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

pub(crate) fn apply(a: &M3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| (0..3).map(|k| a[i][k] * v[k]).sum())
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let dot: f64 = (0..3).map(|i| a[i] * b[i]).sum();
    let n = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    (dot / (n(a) * n(b))).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Rotation matrix of `deg` about a BVH channel axis (`Xrotation`, `Yrotation`, `Zrotation`).
fn axis_rotation(channel: &str, deg: f64) -> M3 {
    let (s, c) = deg.to_radians().sin_cos();
    match channel {
        "Xrotation" => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        "Yrotation" => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        "Zrotation" => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
        other => panic!("not a rotation channel: {other}"),
    }
}

/// One node of a parsed BVH hierarchy.
#[derive(Debug)]
pub(crate) struct Node {
    pub(crate) name: String,
    pub(crate) parent: Option<usize>,
    pub(crate) offset: [f64; 3],
    pub(crate) channels: Vec<String>,
}

/// A minimal BVH reader: hierarchy, frame time and per-frame channel values.
pub(crate) struct Bvh {
    pub(crate) nodes: Vec<Node>,
    pub(crate) frame_time: f64,
    pub(crate) frames: Vec<Vec<f64>>,
}

pub(crate) fn parse_bvh(text: &str) -> Bvh {
    let mut nodes: Vec<Node> = Vec::new();
    let mut stack: Vec<usize> = Vec::new();
    let mut lines = text.lines();
    for line in lines.by_ref() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["HIERARCHY"] => {}
            ["ROOT" | "JOINT", name] | ["End", name @ "Site"] => nodes.push(Node {
                name: (*name).to_string(),
                parent: stack.last().copied(),
                offset: [0.0; 3],
                channels: Vec::new(),
            }),
            ["{"] => stack.push(nodes.len() - 1),
            ["}"] => drop(stack.pop()),
            ["OFFSET", x, y, z] => {
                let n = nodes.len() - 1;
                nodes[n].offset = [x, y, z].map(|v| v.parse().expect("offset"));
            }
            ["CHANNELS", n, rest @ ..] => {
                assert_eq!(n.parse::<usize>().expect("count"), rest.len());
                let last = nodes.len() - 1;
                nodes[last].channels = rest.iter().map(|c| (*c).to_string()).collect();
            }
            ["MOTION"] => break,
            other => panic!("unexpected hierarchy line {other:?}"),
        }
    }
    let n_frames: usize = lines
        .next()
        .and_then(|l| l.strip_prefix("Frames: "))
        .expect("Frames:")
        .parse()
        .expect("frame count");
    let frame_time = lines
        .next()
        .and_then(|l| l.strip_prefix("Frame Time: "))
        .expect("Frame Time:")
        .parse()
        .expect("frame time");
    let frames: Vec<Vec<f64>> = lines
        .map(|l| l.split(' ').map(|v| v.parse().expect("value")).collect())
        .collect();
    assert_eq!(frames.len(), n_frames);
    Bvh {
        nodes,
        frame_time,
        frames,
    }
}

/// Forward kinematics of one BVH frame: each node's global rotation and position.
pub(crate) fn pose_of(bvh: &Bvh, values: &[f64]) -> Vec<(M3, [f64; 3])> {
    let mut out: Vec<(M3, [f64; 3])> = Vec::new();
    let mut k = 0;
    for node in &bvh.nodes {
        let mut local: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let mut translation = [0.0; 3];
        for ch in &node.channels {
            match ch.as_str() {
                "Xposition" => translation[0] = values[k],
                "Yposition" => translation[1] = values[k],
                "Zposition" => translation[2] = values[k],
                rot => local = matmul(&local, &axis_rotation(rot, values[k])),
            }
            k += 1;
        }
        let (rot, pos) = match node.parent {
            None => (local, add(translation, node.offset)),
            Some(p) => {
                let (prot, ppos) = out[p];
                (matmul(&prot, &local), add(ppos, apply(&prot, node.offset)))
            }
        };
        out.push((rot, pos));
    }
    assert_eq!(k, values.len(), "every channel consumed");
    out
}

/// Parse a tab- or comma-separated table after its header lines: (header lines, columns, rows).
pub(crate) fn parse_table(text: &str, sep: char) -> (Vec<String>, Vec<String>, Vec<Vec<String>>) {
    let mut lines = text.lines();
    let mut header = Vec::new();
    if sep == '\t' {
        for l in lines.by_ref() {
            header.push(l.to_string());
            if l == "endheader" {
                break;
            }
        }
    }
    let cols = lines
        .next()
        .expect("column line")
        .split(sep)
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(sep).map(str::to_string).collect())
        .collect();
    (header, cols, rows)
}

pub(crate) fn nums(row: &[String]) -> Vec<f64> {
    row.iter().map(|c| c.parse().expect("number")).collect()
}

struct Fixture {
    _tmp: tempfile::TempDir,
    session: Session,
}

fn fixture() -> Fixture {
    let tmp = tempfile::tempdir().expect("tmp");
    let cal = |pose: &str| SessionEvent::Calibration {
        pose: pose.into(),
        result: None,
    };
    synthetic::record_sim(
        tmp.path(),
        SECONDS,
        &[(1.0, cal("tpose")), (4.0, cal("npose"))],
    );
    let session = Session::open(tmp.path()).expect("open");
    Fixture { _tmp: tmp, session }
}

fn export(s: &Session, f: Format) -> String {
    export_session(s, f, &ExportOptions::default())
        .expect("export")
        .0
}

/// CSV rows as numbers: t, five angles, twelve position coordinates, then the extra columns.
fn csv_rows(s: &Session) -> Vec<Vec<f64>> {
    let (_, cols, rows) = parse_table(&export(s, Format::Csv), ',');
    assert_eq!(
        cols.len(),
        25,
        "the process CSV: contract columns, then the extras"
    );
    assert_eq!(
        &cols[..6],
        &[
            "t",
            "shoulder_plane",
            "shoulder_elevation",
            "shoulder_rotation",
            "elbow_flexion",
            "forearm_rotation"
        ]
    );
    rows.iter().map(|r| nums(r)).collect()
}

/// The CSV row holding the same samples as a grid frame at `t`: the last one at or before it.
fn csv_at(csv: &[Vec<f64>], t: f64) -> &[f64] {
    let i = csv.partition_point(|r| r[0] <= t + 1e-6);
    &csv[i.checked_sub(1).expect("a CSV row before the frame")]
}

#[test]
fn bvh_motion_composes_back_to_the_csv_positions_and_angles() {
    let fx = fixture();
    let csv = csv_rows(&fx.session);
    let bvh = parse_bvh(&export(&fx.session, Format::Bvh));
    let names: Vec<&str> = bvh.nodes.iter().map(|n| n.name.as_str()).collect();
    assert_eq!(names, ["torso", "neck", "shoulder_r", "elbow_r", "Site"]);
    assert_eq!(bvh.nodes[2].offset, [0.0, 0.0, 0.18]);
    assert!((bvh.frame_time - 0.01).abs() < 1e-9);
    let t_first = csv[0][0];
    let mut worst = (0.0_f64, 0.0_f64);
    for (k, values) in bvh.frames.iter().enumerate() {
        let t = t_first + k as f64 * bvh.frame_time;
        let row = csv_at(&csv, t);
        let p = pose_of(&bvh, values);
        let joints = [p[1].1, p[2].1, p[3].1, p[4].1];
        for (j, pos) in joints.iter().enumerate() {
            for (a, b) in pos.iter().zip(&row[6 + 3 * j..9 + 3 * j]) {
                worst.0 = worst.0.max((a - b).abs());
            }
        }
        let up = apply(&p[0].0, [0.0, 1.0, 0.0]);
        let elevation = angle_deg(sub(joints[2], joints[1]), up.map(|x| -x));
        let elbow = angle_deg(sub(joints[2], joints[1]), sub(joints[3], joints[2]));
        worst.1 = worst
            .1
            .max((elevation - row[2]).abs())
            .max((elbow - row[4]).abs());
    }
    assert!(
        worst.0 < 5e-6,
        "BVH joint positions off the CSV by {} m",
        worst.0
    );
    assert!(
        worst.1 < 1e-3,
        "BVH joint angles off the CSV by {}°",
        worst.1
    );
}

#[test]
fn mot_rows_are_model_coordinates_that_reproduce_the_csv_and_follow_the_truth() {
    let fx = fixture();
    let csv = csv_rows(&fx.session);
    let (header, cols, rows) = parse_table(&export(&fx.session, Format::Mot), '\t');
    assert_eq!(
        header[1..],
        [
            "version=1",
            &format!("nRows={}", rows.len()),
            "nColumns=9",
            "inDegrees=yes",
            "endheader"
        ]
    );
    assert_eq!(cols[0], "time");
    assert_eq!(cols[1..], COORDINATES.map(String::from));
    let truth = Simulator::new(SimSettings::default());
    let mut worst_truth = 0.0_f64;
    for r in &rows {
        let v = nums(r);
        let row = csv_at(&csv, v[0]);
        let c: [f64; 8] = v[1..].try_into().expect("eight coordinates");
        // The model's forward map of the coordinates gives back the CSV's shoulder angles, and
        // the plane and elevation columns are the CSV's own (the plane where it is defined).
        let a = joint_angles(&BodyModel::default(), &segments_at(Side::Right, &c));
        assert!(
            (a.shoulder_elevation_deg - row[2]).abs() < 1e-4,
            "{v:?} vs {row:?}"
        );
        assert!((c[4] - row[2]).abs() < 1e-4, "{v:?} vs {row:?}");
        if row[2] > 10.0 && row[2] < 170.0 {
            assert!(
                (a.shoulder_plane_deg - row[1]).abs() < 1e-4,
                "{v:?} vs {row:?}"
            );
            assert!((c[3] - row[1]).abs() < 1e-4, "{v:?} vs {row:?}");
        }
        let t = truth.truth_at(v[0]).angles;
        // The hinge is signed; the simulated subject's elbow only flexes.
        worst_truth = worst_truth
            .max((c[4] - t.elevation_deg).abs())
            .max((c[6] - t.elbow_deg).abs());
    }
    assert!(
        worst_truth < 3.0,
        "coordinates off the simulated truth by {worst_truth}°"
    );
}

#[test]
fn sto_starts_at_the_t_pose_with_every_column_in_the_torso_heading() {
    let fx = fixture();
    // The simulated boards' quaternions have independent headings.
    let opts = ExportOptions {
        heading: Some(HeadingMode::Independent),
        ..ExportOptions::default()
    };
    let text = export_session(&fx.session, Format::Sto, &opts)
        .expect("export")
        .0;
    let (header, cols, rows) = parse_table(&text, '\t');
    assert_eq!(
        header,
        [
            "DataRate=100.000000",
            "DataType=Quaternion",
            "version=3",
            "OpenSimVersion=4.5",
            "endheader"
        ]
    );
    assert_eq!(cols, ["time", "torso_imu", "humerus_r_imu", "radius_r_imu"]);
    let t0: f64 = rows[0][0].parse().expect("time");
    // The T-pose is at 1 s; the simulated board flags SETTLING before 1 s.
    assert!((1.0..1.02).contains(&t0), "row 0 at {t0}");
    assert!(rows.len() as f64 >= (SECONDS - 1.1) * 100.0);
    let samples = fx.session.samples().expect("samples");
    let cfg = armcap::config::Config {
        calibration: armcap::config::CalibrationConfig {
            heading: HeadingMode::Independent,
            ..Default::default()
        },
        ..Default::default()
    };
    let settings = cfg.calibration_settings();
    let poses = [(Pose::TPose, 1.0), (Pose::NPose, 4.0)];
    let timeline = armcap::recording::offline::from_flags(
        &samples,
        &poses,
        armcap::kinematics::Arms::Right,
        &settings,
    )
    .expect("calibration");
    let cal = timeline.at(t0).expect("in force").primary();
    let k_torso = earth_from_body(cal.heading_rad[0]);
    let truth = Simulator::new(SimSettings::default());
    let mut worst = 0.0_f64;
    for r in rows.iter().step_by(23) {
        let t: f64 = r[0].parse().expect("time");
        let g = truth.truth_at(t).segments;
        for (i, cell) in r[1..].iter().enumerate() {
            let q: Vec<f64> = cell.split(',').map(|c| c.parse().expect("q")).collect();
            let q = quat_from_wxyz(q.try_into().expect("four components"));
            // In the torso's earth frame every sensor reads K_torso · G_s · M_i.
            let segment = k_torso.conjugate() * q * cal.mounting[i].conjugate();
            worst = worst.max(segment.angle_between(g[i]).to_degrees());
        }
    }
    assert!(
        worst < 3.0,
        "STO cells off the truth in the torso frame by {worst}°"
    );
}

#[test]
fn exports_are_byte_identical_across_runs_and_flags_match_recorded_calibration() {
    let fx = fixture();
    let again = Session::open(&fx.session.dir).expect("reopen");
    let flags = ExportOptions {
        calibrate: vec![(Pose::TPose, 1.0), (Pose::NPose, 4.0)],
        ..ExportOptions::default()
    };
    for f in [
        Format::Csv,
        Format::Bvh,
        Format::Sto,
        Format::Mot,
        Format::Osim,
    ] {
        let a = export(&fx.session, f);
        assert_eq!(a, export(&again, f), "{f:?} differs between runs");
        if f == Format::Osim {
            // The model holds the body, not the motion: a calibration flag is refused there.
            let e = export_session(&again, f, &flags).expect_err("--calibrate on osim");
            assert!(e.to_string().contains("no effect on --format osim"), "{e}");
            continue;
        }
        let b = export_session(&again, f, &flags)
            .expect("export with flags")
            .0;
        assert_eq!(a, b, "{f:?}: flags vs recorded calibration");
    }
}

#[test]
fn joint_angle_formats_without_calibration_fail_clearly() {
    let tmp = tempfile::tempdir().expect("tmp");
    synthetic::record_sim(tmp.path(), 1.0, &[]);
    let s = Session::open(tmp.path()).expect("open");
    for f in [Format::Csv, Format::Bvh, Format::Mot] {
        let e = export_session(&s, f, &ExportOptions::default()).expect_err("no calibration");
        assert!(e.to_string().contains("--calibrate tpose@T"), "{e}");
    }
    let independent = ExportOptions {
        heading: Some(HeadingMode::Independent),
        ..ExportOptions::default()
    };
    let e = export_session(&s, Format::Sto, &independent).expect_err("independent headings");
    assert!(e.to_string().contains("independent headings"), "{e}");
    let shared = ExportOptions {
        heading: Some(HeadingMode::Shared),
        ..ExportOptions::default()
    };
    let e = export_session(&s, Format::Sto, &shared).expect_err("no T-pose time");
    assert!(e.to_string().contains("--from T"), "{e}");
    let from = ExportOptions {
        from_t_s: Some(0.5),
        ..shared
    };
    // Before 1 s the simulated board flags SETTLING, so no frame qualifies in this 1 s session.
    let e = export_session(&s, Format::Sto, &from).expect_err("only settling frames");
    assert!(e.to_string().contains("SETTLING"), "{e}");
}
