//! Every export of a body with both arms, on a synthetic five-sensor session whose poses are
//! known (`support::both_arms`: the arms move differently): the CSV follows each arm's truth,
//! the BVH carries both chains under one torso root and composes back to each arm's joint
//! positions, the STO has five IMU columns, the MOT both sides' coordinates of the model
//! (which has both arms), and the ROM table each side's ranges over the session and per marker
//! interval with their difference; `process` takes the session and the five-sensor CSV.

use std::path::Path;
use std::process::{Command, Output};

use armcap::calibration::Pose;
use armcap::engine::export::{ExportOptions, Format, export_session};
use armcap::kinematics::{Arms, BodyModel, SegmentLengths, Side, joint_angles};
use armcap::recording::osim::{coordinate_names, segments_at};
use armcap::recording::session::Session;

use super::export_formats::{angle_deg, apply, nums, parse_bvh, parse_table, pose_of, sub};
use crate::support::both_arms::{self, LEFT_M, MARKERS, NPOSE_S, RIGHT_M, TPOSE_S};

/// Seconds recorded: T-pose, N-pose, then 11 s of movement cut by the markers.
const SECONDS: f64 = 16.0;
/// Columns of one arm in the CSV after `t`.
const ARM_COLUMNS: usize = 24;

struct Fixture {
    tmp: tempfile::TempDir,
    session: Session,
}

impl Fixture {
    fn dir(&self) -> std::path::PathBuf {
        self.tmp.path().join("both")
    }
}

fn fixture() -> Fixture {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("both");
    both_arms::record(&dir, SECONDS);
    let session = Session::open(&dir).expect("open");
    Fixture { tmp, session }
}

fn calibrated() -> ExportOptions {
    ExportOptions {
        calibrate: vec![(Pose::TPose, TPOSE_S), (Pose::NPose, NPOSE_S)],
        ..ExportOptions::default()
    }
}

fn export(s: &Session, f: Format, opts: &ExportOptions) -> String {
    export_session(s, f, opts).expect("export").0
}

/// The CSV's columns and rows as numbers.
fn csv(s: &Session, opts: &ExportOptions) -> (Vec<String>, Vec<Vec<f64>>) {
    let (_, cols, rows) = parse_table(&export(s, Format::Csv, opts), ',');
    (cols, rows.iter().map(|r| nums(r)).collect())
}

/// Index of column `name` of the arm `side` (`right_…`, `left_…`).
fn col(cols: &[String], side: &str, name: &str) -> usize {
    let want = format!("{side}_{name}");
    cols.iter()
        .position(|c| *c == want)
        .unwrap_or_else(|| panic!("no column {want}"))
}

/// The CSV row holding the samples of a grid frame at `t`.
fn csv_at(rows: &[Vec<f64>], t: f64) -> &[f64] {
    let i = rows.partition_point(|r| r[0] <= t + 1e-6);
    &rows[i.checked_sub(1).expect("a row before the frame")]
}

#[test]
fn the_csv_follows_each_arms_own_truth() {
    let fx = fixture();
    let (cols, rows) = csv(&fx.session, &calibrated());
    assert_eq!(cols.len(), 1 + 2 * ARM_COLUMNS, "right_ then left_ columns");
    let mut worst = 0.0_f64;
    let mut widest = 0.0_f64;
    for r in rows.iter().filter(|r| r[0] > 5.0) {
        let (right, left) = both_arms::pose_at(r[0]);
        for (side, truth) in [("right", right), ("left", left)] {
            let e = r[col(&cols, side, "shoulder_elevation")];
            let f = r[col(&cols, side, "elbow_flexion")];
            worst = worst
                .max((e - truth.elevation).abs())
                .max((f - truth.flexion.abs()).abs());
        }
        let gap = r[col(&cols, "right", "shoulder_elevation")]
            - r[col(&cols, "left", "shoulder_elevation")];
        widest = widest.max(gap.abs());
    }
    eprintln!("both arms CSV vs truth: {worst:.3}° worst; arms up to {widest:.1}° apart");
    assert!(worst < 1.0, "off the truth by {worst}°");
    assert!(widest > 30.0, "the arms move differently: {widest}°");
}

#[test]
fn the_bvh_has_both_chains_under_one_root_and_composes_to_each_arms_joints() {
    let fx = fixture();
    let opts = calibrated();
    let (cols, rows) = csv(&fx.session, &opts);
    let bvh = parse_bvh(&export(&fx.session, Format::Bvh, &opts));
    let names: Vec<&str> = bvh.nodes.iter().map(|n| n.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "torso",
            "neck",
            "shoulder_r",
            "elbow_r",
            "Site",
            "shoulder_l",
            "elbow_l",
            "Site"
        ]
    );
    assert_eq!(
        bvh.nodes[5].parent,
        Some(1),
        "the left shoulder hangs off the neck"
    );
    assert_eq!(bvh.nodes[2].offset, [0.0, 0.0, RIGHT_M[1]]);
    assert_eq!(
        bvh.nodes[5].offset,
        [0.0, LEFT_M[0] - RIGHT_M[0], -LEFT_M[1]]
    );
    assert_eq!(bvh.nodes[6].offset, [0.0, 0.0, -LEFT_M[2]]);
    assert_eq!(bvh.nodes[7].offset, [0.0, 0.0, -LEFT_M[3]]);
    let t_first = rows[0][0];
    let (mut worst_m, mut worst_deg) = (0.0_f64, 0.0_f64);
    for (k, values) in bvh.frames.iter().enumerate() {
        let row = csv_at(&rows, t_first + k as f64 * bvh.frame_time);
        let p = pose_of(&bvh, values);
        for (side, nodes) in [("right", [2, 3, 4]), ("left", [5, 6, 7])] {
            let first = col(&cols, side, "shoulder_x");
            let joints = nodes.map(|n| p[n].1);
            for (j, pos) in joints.iter().enumerate() {
                for (a, b) in pos.iter().zip(&row[first + 3 * j..first + 3 * j + 3]) {
                    worst_m = worst_m.max((a - b).abs());
                }
            }
            let down = apply(&p[0].0, [0.0, -1.0, 0.0]);
            let elevation = angle_deg(sub(joints[1], joints[0]), down);
            let elbow = angle_deg(sub(joints[1], joints[0]), sub(joints[2], joints[1]));
            worst_deg = worst_deg
                .max((elevation - row[col(&cols, side, "shoulder_elevation")]).abs())
                .max((elbow - row[col(&cols, side, "elbow_flexion")]).abs());
        }
    }
    eprintln!("both arms BVH vs CSV: {worst_m:e} m, {worst_deg:e}°");
    assert!(worst_m < 5e-6, "BVH joints off the CSV by {worst_m} m");
    assert!(worst_deg < 1e-3, "BVH angles off the CSV by {worst_deg}°");
}

#[test]
fn the_mot_carries_both_sides_coordinates_of_the_two_armed_model() {
    let fx = fixture();
    let opts = calibrated();
    let (cols, rows) = csv(&fx.session, &opts);
    let (_, mot_cols, mot) = parse_table(&export(&fx.session, Format::Mot, &opts), '\t');
    let names = coordinate_names(Arms::Both);
    assert_eq!(mot_cols[1..], names[..]);
    assert_eq!(names.len(), 13);
    assert!(names.contains(&"shoulder_elevation_l".to_string()));
    let lengths = |l: [f64; 4]| SegmentLengths::from_array(l);
    let (mut worst, mut worst_elbow) = (0.0_f64, 0.0_f64);
    for r in &mot {
        let v = nums(r);
        let row = csv_at(&rows, v[0]);
        for (k, (side, name, l)) in [
            (Side::Right, "right", lengths(RIGHT_M)),
            (Side::Left, "left", lengths(LEFT_M)),
        ]
        .into_iter()
        .enumerate()
        {
            let mut c = [0.0; 8];
            c[..3].copy_from_slice(&v[1..4]);
            c[3..].copy_from_slice(&v[4 + 5 * k..9 + 5 * k]);
            let model = BodyModel { side, lengths: l };
            let a = joint_angles(&model, &segments_at(side, &c));
            let elevation = row[col(&cols, name, "shoulder_elevation")];
            worst = worst.max((a.shoulder_elevation_deg - elevation).abs());
            let elbow = row[col(&cols, name, "elbow_flexion")];
            worst_elbow = worst_elbow.max((a.elbow_flexion_deg - elbow).abs());
        }
    }
    assert!(worst < 1e-3, "MOT elevation off the CSV by {worst}°");
    // The hinge drops the small carrying angle the calibration measures.
    assert!(
        worst_elbow < 0.05,
        "MOT elbow off the CSV by {worst_elbow}°"
    );
    let osim = export(&fx.session, Format::Osim, &ExportOptions::default());
    for needle in [
        "<Model name=\"armcap_arms\">",
        "<Body name=\"humerus_r\">",
        "<Body name=\"radius_l\">",
        "<CustomJoint name=\"shoulder_l\">",
        "<CustomJoint name=\"elbow_r\">",
        "<translation>0 0.2 -0.19</translation>",
        "<Marker name=\"wrist_l\">",
    ] {
        assert!(osim.contains(needle), "osim lacks {needle}");
    }
    for name in &names {
        assert!(
            osim.contains(&format!("<Coordinate name=\"{name}\">")),
            "{name}"
        );
    }
}

#[test]
fn the_sto_has_five_imu_columns_from_the_t_pose() {
    let fx = fixture();
    let text = export(&fx.session, Format::Sto, &calibrated());
    let (header, cols, rows) = parse_table(&text, '\t');
    assert_eq!(header[1], "DataType=Quaternion");
    assert_eq!(
        cols,
        [
            "time",
            "torso_imu",
            "humerus_r_imu",
            "radius_r_imu",
            "humerus_l_imu",
            "radius_l_imu"
        ]
    );
    let t0: f64 = rows[0][0].parse().expect("time");
    assert!((t0 - TPOSE_S).abs() < 0.02, "row 0 at the T-pose: {t0}");
    for r in &rows {
        for cell in &r[1..] {
            let q: Vec<f64> = cell.split(',').map(|c| c.parse().expect("q")).collect();
            let n: f64 = q.iter().map(|c| c * c).sum();
            assert!((n - 1.0).abs() < 1e-6, "{cell}");
        }
    }
}

/// The ROM table's rows as (interval, angle) → cells.
fn rom(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let (_, cols, rows) = parse_table(text, ',');
    (cols, rows)
}

/// Least and greatest of a CSV column over rows with `from <= t < to`.
fn extremes(rows: &[Vec<f64>], c: usize, from: f64, to: f64) -> (f64, f64) {
    rows.iter()
        .filter(|r| r[0] >= from - 1e-9 && r[0] < to)
        .map(|r| r[c])
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
}

#[test]
fn rom_ranges_per_side_and_marker_interval_agree_with_the_csv_and_differ_by_side() {
    let fx = fixture();
    let opts = calibrated();
    let (cols, rows) = csv(&fx.session, &opts);
    let (rcols, table) = rom(&export(&fx.session, Format::Rom, &opts));
    assert_eq!(rcols.len(), 13, "{rcols:?}");
    assert_eq!(rcols[12], "range_diff_right_minus_left_deg");
    assert_eq!(
        table.len(),
        5 * (2 + MARKERS.len()),
        "session + 3 intervals"
    );
    let end = f64::INFINITY;
    let bounds = [
        (0.0, end),
        (0.0, MARKERS[0].0),
        (MARKERS[0].0, MARKERS[1].0),
        (MARKERS[1].0, end),
    ];
    let mut checked = 0;
    for r in &table {
        let angle = r[5].as_str();
        if angle == "shoulder_plane" {
            continue; // only where valid: not a plain column extreme
        }
        let k = match r[0].as_str() {
            "session" => 0,
            i => 1 + i.parse::<usize>().expect("interval"),
        };
        let (from, to) = bounds[k];
        let mut ranges = Vec::new();
        for (s, side) in ["right", "left"].into_iter().enumerate() {
            let (lo, hi) = extremes(&rows, col(&cols, side, angle), from, to);
            let cells: Vec<f64> = r[6 + 3 * s..9 + 3 * s]
                .iter()
                .map(|c| c.parse().expect("n"))
                .collect();
            assert!(
                (cells[0] - lo).abs() < 2e-4 && (cells[1] - hi).abs() < 2e-4,
                "{r:?}"
            );
            assert!((cells[2] - (hi - lo)).abs() < 4e-4, "{r:?}");
            ranges.push(hi - lo);
        }
        let diff: f64 = r[12].parse().expect("diff");
        assert!((diff - (ranges[0] - ranges[1])).abs() < 1e-3, "{r:?}");
        checked += 1;
    }
    assert_eq!(checked, 4 * 4);
    let lift = table
        .iter()
        .find(|r| r[1] == MARKERS[0].1 && r[5] == "shoulder_elevation")
        .expect("the lift interval");
    let diff: f64 = lift[12].parse().expect("diff");
    assert!(
        diff > 20.0,
        "the right arm lifts higher than the left: {lift:?}"
    );
}

#[test]
fn rom_of_one_arm_of_the_session_is_that_sides_columns() {
    let fx = fixture();
    let both = export(&fx.session, Format::Rom, &calibrated());
    let left = export(
        &fx.session,
        Format::Rom,
        &ExportOptions {
            side: Some(Side::Left),
            ..calibrated()
        },
    );
    let segments = ExportOptions {
        segments_m: Some([0.2, 0.2, 0.3, 0.3]),
        ..calibrated()
    };
    let err = export_session(&fx.session, Format::Rom, &segments).expect_err("refused");
    assert!(
        err.to_string().contains("--segments has no effect"),
        "{err}"
    );
    let ((_, b), (lc, l)) = (rom(&both), rom(&left));
    assert_eq!(lc[6..], ["left_min_deg", "left_max_deg", "left_range_deg"]);
    assert_eq!(b.len(), l.len());
    for (rb, rl) in b.iter().zip(&l) {
        assert_eq!(rb[..6], rl[..6]);
        assert_eq!(rb[9..12], rl[6..9], "the left arm alone reads as in both");
    }
}

fn armcap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_armcap"))
        .args(args)
        .output()
        .expect("run armcap")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

const CAL: [&str; 4] = ["--calibrate", "tpose@1", "--calibrate", "npose@4"];

#[test]
fn export_rom_writes_through_the_safe_writer_and_refuses_the_sessions_own_files() {
    let fx = fixture();
    let dir = fx.dir();
    let out = fx.tmp.path().join("rom.csv");
    let mut a = vec!["export", s(&dir), "--format", "rom", "-o", s(&out)];
    a.extend(CAL);
    let o = armcap(&a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out).expect("rom");
    assert_eq!(text, export(&fx.session, Format::Rom, &calibrated()));
    let link = fx.tmp.path().join("link.csv");
    std::os::unix::fs::symlink(dir.join("meta.json"), &link).expect("symlink");
    let before = std::fs::read(dir.join("meta.json")).expect("meta");
    let mut a = vec!["export", s(&dir), "--format", "rom", "-o", s(&link)];
    a.extend(CAL);
    let o = armcap(&a);
    assert!(
        !o.status.success(),
        "a link onto the session's meta.json is refused"
    );
    assert_eq!(std::fs::read(dir.join("meta.json")).expect("meta"), before);
}

#[test]
fn process_takes_the_session_and_the_five_sensor_csv_alike() {
    let fx = fixture();
    let dir = fx.dir();
    let from_session = fx.tmp.path().join("session.csv");
    let mut a = vec!["process", s(&dir), "-o", s(&from_session)];
    a.extend(CAL);
    let o = armcap(&a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let input = fx.tmp.path().join("quats.csv");
    std::fs::write(&input, quaternion_csv()).expect("input");
    let empty = fx.tmp.path().join("empty.toml");
    std::fs::write(&empty, "").expect("config");
    let from_csv = fx.tmp.path().join("csv.csv");
    let mut a = vec!["process", s(&input), "-o", s(&from_csv), "--arms", "both"];
    a.extend(["--config", s(&empty), "--segments", "0.2,0.18,0.3,0.25"]);
    a.extend(["--heading-correction", "off"]);
    a.extend(CAL);
    let o = armcap(&a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |p: &Path| {
        let (_, c, r) = parse_table(&std::fs::read_to_string(p).expect("out"), ',');
        (c, r.iter().map(|r| nums(r)).collect::<Vec<_>>())
    };
    let ((sc, sr), (cc, cr)) = (read(&from_session), read(&from_csv));
    assert_eq!(sc, cc, "one header");
    let mut worst = 0.0_f64;
    for r in cr.iter().filter(|r| r[0] > 5.0) {
        let (right, left) = both_arms::pose_at(r[0]);
        for (side, truth) in [("right", right), ("left", left)] {
            worst = worst.max((r[col(&cc, side, "shoulder_elevation")] - truth.elevation).abs());
        }
    }
    assert!(worst < 1.0, "the CSV run off the truth by {worst}°");
    assert!(sr.len() > 1000, "{} rows from the session", sr.len());
}

/// The session's sensors as a quaternion CSV (`t,sensor,qw,qx,qy,qz`, segment names).
fn quaternion_csv() -> String {
    use std::fmt::Write as _;
    let mut out = String::from("t,sensor,qw,qx,qy,qz\n");
    let names = Arms::Both.segments();
    for k in 0..(SECONDS * both_arms::RATE_HZ) as u32 {
        let t = f64::from(k) / both_arms::RATE_HZ;
        for (name, q) in names.iter().zip(both_arms::sensors_at(t)) {
            let _ = writeln!(out, "{t},{name},{},{},{},{}", q.w, q.x, q.y, q.z);
        }
    }
    out
}

/// The session's five sensors as raw rows for `fuse` (`sensor,t,gx,gy,gz,ax,ay,az`): the
/// gyro from successive orientations, the accelerometer the specific force of a subject
/// moving slowly (gravity only), both in the sensor frame.
fn raw_csv() -> String {
    use std::fmt::Write as _;
    let mut out = String::from("sensor,t,gx,gy,gz,ax,ay,az\n");
    let names = Arms::Both.segments();
    let dt = 1.0 / both_arms::RATE_HZ;
    for k in 0..(SECONDS * both_arms::RATE_HZ) as u32 {
        let t = f64::from(k) * dt;
        let (now, next) = (both_arms::sensors_at(t), both_arms::sensors_at(t + dt));
        for (i, name) in names.iter().enumerate() {
            let d = now[i].inverse() * next[i];
            let d = if d.w < 0.0 { -d } else { d };
            let w = d.to_scaled_axis() / dt;
            let a = now[i].inverse() * glam::DVec3::new(0.0, 0.0, 9.81);
            let _ = writeln!(
                out,
                "{name},{t},{},{},{},{},{},{}",
                w.x, w.y, w.z, a.x, a.y, a.z
            );
        }
    }
    out
}

#[test]
fn fuse_takes_five_sensor_raw_rows_and_process_reads_both_arms_from_its_output() {
    let tmp = tempfile::tempdir().expect("tmp");
    let raw = tmp.path().join("raw.csv");
    std::fs::write(&raw, raw_csv()).expect("raw");
    let fused = tmp.path().join("fused.csv");
    let o = armcap(&[
        "fuse",
        s(&raw),
        "-o",
        s(&fused),
        "--mode",
        "6d",
        "--offline",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&fused).expect("fused");
    for name in Arms::Both.segments() {
        assert!(text.contains(&format!("\n{name},")), "{name} fused");
    }
    let empty = tmp.path().join("empty.toml");
    std::fs::write(&empty, "").expect("config");
    let out = tmp.path().join("angles.csv");
    let mut a = vec!["process", s(&fused), "-o", s(&out), "--arms", "both"];
    a.extend(["--config", s(&empty), "--heading-correction", "off"]);
    a.extend(CAL);
    let o = armcap(&a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, cols, rows) = parse_table(&std::fs::read_to_string(&out).expect("out"), ',');
    let mut worst = 0.0_f64;
    for r in rows.iter().map(|r| nums(r)).filter(|r| r[0] > 5.5) {
        let (right, left) = both_arms::pose_at(r[0]);
        for (side, truth) in [("right", right), ("left", left)] {
            let e = r[col(&cols, side, "shoulder_elevation")];
            let f = r[col(&cols, side, "elbow_flexion")];
            worst = worst
                .max((e - truth.elevation).abs())
                .max((f - truth.flexion.abs()).abs());
        }
    }
    eprintln!("both arms fuse 6d --offline → process: {worst:.2}° worst vs truth");
    assert!(
        worst < 3.0,
        "fused and processed: off the truth by {worst}°"
    );
}
