#!/usr/bin/env python3
"""Validate armcap's OpenSense path with the real OpenSim (the `opensim` Python package).

For each run (heading mode independent: 6-axis board quaternions, every sensor with its own
heading; shared: host 9-axis fusion, one heading; right or left arm), this records a simulated
session, exports the
orientation file (STO), the OpenSim model (OSIM), the model's coordinates (MOT) and armcap's CSV,
then runs OpenSense as a lab would: IMUPlacer on row 0 (the T-pose) and IMU inverse kinematics
over the whole file. It compares OpenSense's elbow flexion and shoulder elevation with armcap's
CSV, and loads armcap's MOT onto the model to compare the model's wrist marker with the CSV's
wrist position.

With --session DIR --arms both (a recorded session of both arms, T-pose at 1 s and N-pose at
4 s), it exports that session instead of recording one: the five-IMU orientation file, the
two-armed model and both sides' coordinates, and compares each side (the model's `_r` and `_l`
markers) with the CSV's `right_` and `left_` columns.

Usage: validate_opensense.py [--armcap PATH] [--work DIR] [--duration S] [--limit-deg X]
                             [--runs independent:right,shared:right,independent:left]
                             [--session DIR --arms both]
Prints one JSON object per run and exits 1 when an RMS difference exceeds the limit.
Exit code 77 when `opensim` cannot be imported (the caller skips).
"""

import argparse
import json
import math
import os
import pathlib
import subprocess
import sys
import tempfile

try:
    import opensim as osim
except ImportError as e:  # pragma: no cover - depends on the environment
    print(f"opensim not importable ({e}); skipping", file=sys.stderr)
    sys.exit(77)

REPO = pathlib.Path(__file__).resolve().parent.parent
# Times of the simulated subject's script: T-pose held at 0–2 s, N-pose at 3–5 s.
TPOSE_S, NPOSE_S = 1.0, 4.0
# sensor_to_opensim_rotations for armcap's z-up earth frames (docs/FORMATS.md).
SENSOR_TO_OPENSIM = (-math.pi / 2, 0.0, 0.0)
# Largest wrist-marker distance accepted when armcap's MOT drives the model, m: the hinge elbow
# cannot take the small carrying angle a real (or simulated, noisy) calibration measures.
WRIST_LIMIT_M = 0.01


def run(cmd, **kw):
    """Run a command, failing loudly with its output."""
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if r.returncode != 0:
        sys.exit(f"{' '.join(map(str, cmd))} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


def config_for(mode, side, base_text):
    """The repository config with every sensor on host 9-axis fusion for the shared mode, and
    the simulated subject and the body on `side`."""
    if mode == "independent":
        text = base_text.replace('heading = "shared"', 'heading = "independent"')
    else:
        text = base_text.replace('fusion = "board"', 'fusion = "host-9d"')
        text = text.replace('heading = "independent"', 'heading = "shared"')
    if side == "left":
        text = text.replace('side = "right"', 'side = "left"').replace("left = false", "left = true")
    return text


def torso_forward_axis(config_text):
    """The configured torso forward axis (e.g. "+z"), which is OpenSense's base_heading_axis."""
    for line in config_text.splitlines():
        key, _, value = line.partition("=")
        if key.strip() == "torso_forward_axis":
            return value.split("#")[0].strip().strip('"')
    return "+z"


def read_csv(path):
    lines = pathlib.Path(path).read_text().splitlines()
    cols = lines[0].split(",")
    rows = [[float(x) for x in line.split(",")] for line in lines[1:]]
    return cols, rows


def read_mot(path):
    """(columns, rows) of an OpenSim .mot/.sto table of numbers."""
    lines = pathlib.Path(path).read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip() == "endheader")
    cols = lines[end + 1].split("\t")
    rows = [[float(x) for x in line.split("\t")] for line in lines[end + 2:] if line.strip()]
    return cols, rows


def at_time(rows, t):
    """The last row at or before t (the CSV holds every sample instant; the grid holds them)."""
    lo, hi = 0, len(rows)
    while lo < hi:
        mid = (lo + hi) // 2
        if rows[mid][0] <= t + 1e-6:
            lo = mid + 1
        else:
            hi = mid
    return rows[max(lo - 1, 0)]


def record_and_export(armcap, work, run_name, duration, base_config):
    mode, side = run_name.split(":")
    cfg_text = config_for(mode, side, base_config)
    tag = f"{mode}_{side}"
    cfg = work / f"{tag}.toml"
    cfg.write_text(cfg_text)
    session = work / tag
    run([armcap, "record", "--config", cfg, "--port", "sim", "--duration", str(duration),
         "-o", session])
    return export_all(armcap, work, tag, session, mode), torso_forward_axis(cfg_text)


def export_all(armcap, work, tag, session, mode):
    """CSV, STO, OSIM and MOT of `session`, calibrated at the script's pose times."""
    flags = ["--calibrate", f"tpose@{TPOSE_S}", "--calibrate", f"npose@{NPOSE_S}",
             "--heading", mode]
    out = {}
    for fmt in ["csv", "sto", "osim", "mot"]:
        out[fmt] = work / f"{tag}.{fmt}"
        # The model holds the body, not the motion: export refuses motion flags for it.
        extra = [] if fmt == "osim" else flags
        run([armcap, "export", session, "--format", fmt, "-o", out[fmt], *extra])
    return out


def opensense(files, work, mode, heading_axis):
    """IMUPlacer + IMU inverse kinematics, as OpenSense's documentation sets them up."""
    osim.Logger.setLevelString("warn")
    rot = osim.Vec3(*SENSOR_TO_OPENSIM)
    placer = osim.IMUPlacer()
    placer.set_model_file(str(files["osim"]))
    placer.set_orientation_file_for_calibration(str(files["sto"]))
    placer.set_sensor_to_opensim_rotations(rot)
    placer.set_base_imu_label("torso_imu")
    placer.set_base_heading_axis(heading_axis)
    calibrated = work / f"{mode}_calibrated.osim"
    placer.set_output_model_file(str(calibrated))
    placer.run(False)
    table = osim.TimeSeriesTableQuaternion(str(files["sto"]))
    times = table.getIndependentColumn()
    t0, t1 = times[0], times[len(times) - 1]
    ik = osim.IMUInverseKinematicsTool()
    ik.set_model_file(str(calibrated))
    ik.set_orientations_file(str(files["sto"]))
    ik.set_sensor_to_opensim_rotations(rot)
    ik.set_time_range(0, t0)
    ik.set_time_range(1, t1)
    results = work / f"{mode}_ik"
    results.mkdir(exist_ok=True)
    ik.set_results_directory(str(results))
    ik.set_output_motion_file(str(results / "ik.mot"))
    ik.run(False)
    return results / "ik.mot", calibrated, (t0, t1)


def rms(xs):
    return math.sqrt(sum(x * x for x in xs) / len(xs)) if xs else float("nan")


def angle_deg(a, b):
    """Angle between two 3-vectors, degrees (atan2 form, exact near 0 and 180)."""
    cross = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    return math.degrees(math.atan2(math.hypot(*cross), sum(x * y for x, y in zip(a, b))))


def vec(v):
    return [v.get(0), v.get(1), v.get(2)]


def pose_angles(model, state, suffix=""):
    """Shoulder elevation and elbow flexion of the model's current pose, as armcap defines them
    (docs/CONVENTIONS.md): the humerus against the torso's downward axis, and the angle between
    upper arm and forearm, from the joint-centre markers and the torso body's frame."""
    markers = model.getMarkerSet()
    p = {m: vec(markers.get(m + suffix).getLocationInGround(state))
         for m in ("shoulder", "elbow", "wrist")}
    torso = model.getBodySet().get("torso")
    down = vec(torso.expressVectorInGround(state, osim.Vec3(0, -1, 0)))
    upper = [e - s for e, s in zip(p["elbow"], p["shoulder"])]
    fore = [w - e for w, e in zip(p["wrist"], p["elbow"])]
    return angle_deg(upper, down), angle_deg(upper, fore)


def drive(model, state, names, row):
    coords = model.getCoordinateSet()
    for name, v in zip(names, row):
        coords.get(name).setValue(state, math.radians(v), False)
    model.realizePosition(state)


def compare_ik(ik_mot, calibrated, csv_path, side=None):
    """OpenSense's pose against armcap's CSV: elevation and elbow flexion of the IK pose (from
    the model's geometry), and the IK elbow coordinate itself (the hinge). `side` ("right",
    "left") picks one arm of a two-armed model and the CSV's columns of that side."""
    model = osim.Model(str(calibrated))
    state = model.initSystem()
    ccols, crow = read_csv(csv_path)
    icols, irows = read_mot(ik_mot)
    prefix, suffix = (f"{side}_", f"_{side[0]}") if side else ("", "")
    ce, cf = ccols.index(f"{prefix}shoulder_elevation"), ccols.index(f"{prefix}elbow_flexion")
    hinge = icols.index(f"elbow_flexion{suffix}")
    d = {"shoulder_elevation": [], "elbow_flexion": [], "elbow_flexion_coordinate": []}
    for r in irows:
        drive(model, state, icols[1:], r[1:])
        elevation, elbow = pose_angles(model, state, suffix)
        c = at_time(crow, r[0])
        d["shoulder_elevation"].append(elevation - c[ce])
        d["elbow_flexion"].append(elbow - c[cf])
        d["elbow_flexion_coordinate"].append(r[hinge] - c[cf])
    return {k: {"rms_deg": rms(v), "max_deg": max(map(abs, v)), "frames": len(v)}
            for k, v in d.items()}


def mot_onto_model(files, csv_path, step=25, side=None):
    """Drive the uncalibrated model with armcap's MOT: wrist marker vs the CSV's wrist."""
    model = osim.Model(str(files["osim"]))
    state = model.initSystem()
    cols, rows = read_mot(files["mot"])
    coords = model.getCoordinateSet()
    names = [coords.get(i).getName() for i in range(coords.getSize())]
    missing = [c for c in cols[1:] if c not in names]
    if missing:
        sys.exit(f"MOT columns not in the model: {missing}")
    ccols, crow = read_csv(csv_path)
    prefix, suffix = (f"{side}_", f"_{side[0]}") if side else ("", "")
    worst = {"elbow": 0.0, "wrist": 0.0}
    for r in rows[::step]:
        drive(model, state, cols[1:], r[1:])
        for joint in worst:
            p = model.getMarkerSet().get(joint + suffix).getLocationInGround(state)
            c = ccols.index(f"{prefix}{joint}_x")
            ref = at_time(crow, r[0])[c:c + 3]
            worst[joint] = max(worst[joint], math.dist([p.get(0), p.get(1), p.get(2)], ref))
    return {"elbow_max_m": worst["elbow"], "wrist_max_m": worst["wrist"],
            "frames": len(rows[::step])}


def verdict(result, limit_deg):
    """True when a result passes (see main)."""
    cmp = result["opensense_vs_csv"]
    worst = max(cmp[k]["rms_deg"] for k in ("shoulder_elevation", "elbow_flexion"))
    # The elbow marker depends on the shoulder only (exact); the wrist also on the hinge,
    # which drops the measured carrying angle (≈1° × L4 ≈ 4 mm).
    return (worst <= limit_deg and result["mot_on_model"]["elbow_max_m"] <= 1e-5
            and result["mot_on_model"]["wrist_max_m"] <= WRIST_LIMIT_M)


def both_arms(args, work):
    """Export the given two-armed session; one result per side. True when both pass."""
    files = export_all(args.armcap, work, "both", args.session, "independent")
    ik_mot, calibrated, span = opensense(files, work, "both", "+z")
    ok = True
    for side in ("right", "left"):
        result = {"mode": "independent", "side": side, "arms": "both", "time_range_s": span,
                  "base_heading_axis": "+z",
                  "opensense_vs_csv": compare_ik(ik_mot, calibrated, files["csv"], side),
                  "mot_on_model": mot_onto_model(files, files["csv"], side=side)}
        print(json.dumps(result), flush=True)
        ok &= verdict(result, args.limit_deg)
    return ok


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--armcap", default=os.environ.get("ARMCAP_BIN",
                                                       str(REPO / "target/release/armcap")))
    ap.add_argument("--work", help="keep the files here (default: a temporary directory)")
    ap.add_argument("--duration", type=float, default=40.0, help="seconds to record")
    ap.add_argument("--limit-deg", type=float, default=2.0, help="largest RMS accepted")
    ap.add_argument("--runs", default="independent:right,shared:right,independent:left",
                    help="heading mode:side pairs")
    ap.add_argument("--session", help="a recorded session to export instead of recording")
    ap.add_argument("--arms", choices=["both"], help="the --session's arms")
    args = ap.parse_args()
    base_config = (REPO / "config.toml").read_text()
    with tempfile.TemporaryDirectory() as tmp:
        work = pathlib.Path(args.work or tmp)
        work.mkdir(parents=True, exist_ok=True)
        if args.session:
            if args.arms != "both":
                sys.exit("--session is for a session of both arms: give --arms both")
            sys.exit(0 if both_arms(args, work) else 1)
        failed = False
        for run_name in args.runs.split(","):
            files, axis = record_and_export(args.armcap, work, run_name, args.duration,
                                            base_config)
            tag = run_name.replace(":", "_")
            ik_mot, calibrated, span = opensense(files, work, tag, axis)
            mode, side = run_name.split(":")
            result = {"mode": mode, "side": side, "time_range_s": span, "base_heading_axis": axis,
                      "opensense_vs_csv": compare_ik(ik_mot, calibrated, files["csv"]),
                      "mot_on_model": mot_onto_model(files, files["csv"])}
            print(json.dumps(result), flush=True)
            failed |= not verdict(result, args.limit_deg)
        sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
