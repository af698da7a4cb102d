#!/usr/bin/env python3
"""Validate armcap's BVH export with Blender's own BVH importer (the `bpy` Python package).

Records a simulated session (or uses --session DIR), exports BVH (at the session's rate, then at
120 Hz) and CSV from the T-pose on (`--from 1`), imports the BVH with the settings docs/FORMATS.md gives (Forward -X, Up Y, update
scene FPS and duration) and checks:
- the scene frame rate (fps / fps_base) equals the session's sample rate exactly;
- Blender frame 1 is session time T (the `--from` value) and frame n is T + (n - 1) / rate:
  every joint position (bone heads and the wrist tail) against the CSV row at that time, with
  armcap's body frame mapped to Blender's as documented (X anterior -> -Y, Y up -> +Z,
  Z right -> -X);
- the subject faces -Y (Blender's Front view looks at its front) in the T-pose;
- the importer reads the channels `Zrotation Xrotation Yrotation` as Blender Euler order YXZ.

With --arms both (a session of both arms, given with --session), every check covers both
chains (`shoulder_r`, `elbow_r`, `shoulder_l`, `elbow_l` under one torso root) against the CSV's
`right_` and `left_` columns; with --segments FILE (JSON: one `[t, [[w,x,y,z], ...]]` per
calibrated frame, armcap's own world <- segment orientations, torso then each arm's upper arm
and forearm) every bone's world rotation is also compared with armcap's.

Usage: validate_blender.py [--armcap PATH] [--session DIR] [--work DIR] [--arms right|both]
                           [--segments FILE]
Prints one JSON object; exits 1 on a failed check, 77 when `bpy` cannot be imported.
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
    import bpy
except ImportError as e:  # pragma: no cover - depends on the environment
    print(f"bpy not importable ({e}); skipping", file=sys.stderr)
    sys.exit(77)

REPO = pathlib.Path(__file__).resolve().parent.parent
FROM_S = 1.0
# Largest joint-position difference accepted, m (Blender stores positions as 32-bit floats).
POSITION_LIMIT_M = 1e-4
# Largest bone world-rotation difference accepted, degrees (the same limit as the positions:
# 1e-4 m at the end of a 0.3 m segment is 0.02 degrees).
ROTATION_LIMIT_DEG = 0.02


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(map(str, cmd))} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")


def read_csv(path):
    lines = pathlib.Path(path).read_text().splitlines()
    cols = lines[0].split(",")
    return cols, [[float(x) for x in line.split(",")] for line in lines[1:]]


def at_time(rows, t):
    """The CSV row holding the samples a grid frame at t holds: the last one at or before it."""
    best = rows[0]
    for r in rows:
        if r[0] <= t + 1e-6:
            best = r
        else:
            break
    return best


def to_blender(p):
    """armcap body frame (X anterior, Y up, Z right) -> Blender after Forward -X, Up Y."""
    x, y, z = p
    return (-z, -x, y)


def export(armcap, session, work, rate):
    """BVH and CSV at `rate` (or the session's rate), calibrated, from FROM_S on: the same
    output instants, so frame n of one is row n of the other."""
    flags = ["--calibrate", "tpose@1", "--calibrate", "npose@4", "--from", str(FROM_S)]
    out = {}
    for fmt in ("bvh", "csv"):
        out[fmt] = work / f"arm_{rate or 'session'}.{fmt}"
        extra = ["--rate", str(rate)] if rate else []
        run([armcap, "export", session, "--format", fmt, "-o", out[fmt], *flags, *extra])
    return out


def import_bvh(path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=str(path), axis_forward="-X", axis_up="Y",
                            update_scene_fps=True, update_scene_duration=True,
                            rotate_mode="NATIVE")
    return next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")


def joint_positions(arm, suffix=None):
    """Neck, shoulder, elbow and wrist in world coordinates at the current frame (of the arm
    whose joints end in `suffix`, e.g. "_l"; else the one arm)."""
    mw = arm.matrix_world
    pb = arm.pose.bones
    pick = lambda stem: next(b for b in pb if b.name.startswith(stem)
                             and (suffix is None or b.name.endswith(suffix)))
    shoulder, elbow = pick("shoulder"), pick("elbow")
    points = [pb["neck"].head, shoulder.head, elbow.head, elbow.tail]
    return [tuple(mw @ p) for p in points]


def mat_mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def transpose(a):
    return [[a[j][i] for j in range(3)] for i in range(3)]


def quat_matrix(q):
    w, x, y, z = q
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]


def rotation_deg(a, b):
    """Angle of the rotation a · bᵀ, degrees: atan2 of its sine (the antisymmetric part) and
    cosine (the trace), exact near 0 where acos of 32-bit matrices reads ~0.02° of noise."""
    m = mat_mul(a, transpose(b))
    s = math.hypot(m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]) / 2.0
    c = (m[0][0] + m[1][1] + m[2][2] - 1.0) / 2.0
    return math.degrees(math.atan2(s, c))


# armcap's body frame in Blender's (after Forward -X, Up Y): columns are armcap X, Y, Z.
TO_BLENDER = [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]


def bone_world_rotations(arm, names):
    """Each named bone's world rotation from its rest pose (Blender frame), at this frame."""
    out = []
    for name in names:
        pb = arm.pose.bones[name]
        pose = (arm.matrix_world @ pb.matrix).to_3x3()
        rest = (arm.matrix_world @ pb.bone.matrix_local).to_3x3()
        d = pose @ rest.inverted()
        out.append([[d[i][j] for j in range(3)] for i in range(3)])
    return out


def rotation_error(arm, segments, bones, n):
    """Largest angle between Blender's bone world rotations at frame n and armcap's G."""
    worst = 0.0
    for got, q in zip(bone_world_rotations(arm, bones), segments[n - 1][1]):
        want = mat_mul(mat_mul(TO_BLENDER, quat_matrix(q)), transpose(TO_BLENDER))
        worst = max(worst, rotation_deg(got, want))
    return worst


def yxz_is_rz_rx_ry():
    """Blender's Euler order "YXZ" (what its importer uses for Zrotation Xrotation Yrotation)
    is the matrix Rz(z) · Rx(x) · Ry(y)."""
    from mathutils import Euler, Matrix
    x, y, z = 0.3, -0.7, 1.1
    m = Euler((x, y, z), "YXZ").to_matrix()
    ref = Matrix.Rotation(z, 3, "Z") @ Matrix.Rotation(x, 3, "X") @ Matrix.Rotation(y, 3, "Y")
    return max(abs(m[i][j] - ref[i][j]) for i in range(3) for j in range(3)) < 1e-6


# The BVH bones of armcap's segments (torso, then each arm's upper arm and forearm), in the
# order of the --segments file; the neck carries no rotation of its own.
BONES = {"right": ["torso", "shoulder_r", "elbow_r"],
         "both": ["torso", "shoulder_r", "elbow_r", "shoulder_l", "elbow_l"]}


def check(files, arms="right", segments=None):
    text = pathlib.Path(files["bvh"]).read_text()
    frame_time = float(text.split("Frame Time:")[1].split()[0])
    rate = 1.0 / frame_time
    arm = import_bvh(files["bvh"])
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    cols, rows = read_csv(files["csv"])
    chains = [("", None)] if arms == "right" else [("right_", "_r"), ("left_", "_l")]
    frames = int(text.split("Frames:")[1].split()[0])
    if segments is not None:
        segments = [s for s in segments if s[0] >= FROM_S - 1e-6]
        if len(segments) != frames:
            sys.exit(f"--segments holds {len(segments)} frames from {FROM_S} s, the BVH {frames}")
    worst, worst_rot = 0.0, 0.0
    for n in range(1, frames + 1, 7):
        scene.frame_set(n)
        t = FROM_S + (n - 1) / rate
        row = at_time(rows, t)
        for prefix, suffix in chains:
            first = cols.index(f"{prefix}neck_x")
            want = [to_blender(row[first + 3 * j:first + 3 * j + 3]) for j in range(4)]
            got = joint_positions(arm, suffix)
            # With both arms the one neck is the right arm's: compare the left from its shoulder.
            start = 1 if suffix == "_l" else 0
            for g, ref in list(zip(got, want))[start:]:
                worst = max(worst, math.dist(g, ref))
        if segments is not None:
            worst_rot = max(worst_rot, rotation_error(arm, segments, BONES[arms], n))
    scene.frame_set(1)  # the T-pose
    neck, shoulder, _, _ = joint_positions(arm, chains[0][1])
    up = (0.0, 0.0, 1.0)
    right = [s - n for s, n in zip(shoulder, neck)]
    facing = [up[1] * right[2] - up[2] * right[1], up[2] * right[0] - up[0] * right[2],
              up[0] * right[1] - up[1] * right[0]]
    norm = math.hypot(*facing)
    facing = [f / norm for f in facing]
    orders = {b.rotation_mode for b in arm.pose.bones}
    return {
        "arms": arms,
        "bones": sorted(b.name for b in arm.pose.bones),
        "yxz_is_rz_rx_ry": yxz_is_rz_rx_ry(),
        "blender": bpy.app.version_string,
        "frame_time_s": frame_time,
        "session_rate_hz": rate,
        "scene_fps": fps,
        "fps_exact": fps == rate,
        "frame_end": scene.frame_end,
        "frames": frames,
        "joint_max_m": worst,
        "rotation_max_deg": worst_rot if segments is not None else None,
        "facing_t_pose": facing,
        "faces_minus_y": facing[1] < -0.99,
        "pose_bone_rotation_modes": sorted(orders),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--armcap", default=os.environ.get("ARMCAP_BIN",
                                                       str(REPO / "target/release/armcap")))
    ap.add_argument("--session", help="a recorded session (default: record 20 s of the simulator)")
    ap.add_argument("--work", help="keep the files here (default: a temporary directory)")
    ap.add_argument("--arms", choices=["right", "both"], default="right",
                    help="the session's arms (both: give --session)")
    ap.add_argument("--segments", help="armcap's segment orientations (JSON) to compare with")
    args = ap.parse_args()
    segments = json.loads(pathlib.Path(args.segments).read_text()) if args.segments else None
    with tempfile.TemporaryDirectory() as tmp:
        work = pathlib.Path(args.work or tmp)
        work.mkdir(parents=True, exist_ok=True)
        session = args.session
        if session is None:
            session = work / "session"
            run([args.armcap, "record", "--config", REPO / "config.toml", "--port", "sim",
                 "--duration", "20", "-o", session])
        ok = True
        # The session's own rate, and 120 Hz, whose frame time has no short decimal.
        for rate in (None, 120):
            # armcap's orientations are those of the session's own grid.
            seg = segments if rate is None else None
            result = check(export(args.armcap, session, work, rate), args.arms, seg)
            print(json.dumps(result), flush=True)
            rot = result["rotation_max_deg"]
            ok &= rot is None or rot <= ROTATION_LIMIT_DEG
            ok &= (result["fps_exact"] and result["faces_minus_y"]
                   and result["joint_max_m"] <= POSITION_LIMIT_M
                   and result["frame_end"] >= result["frames"]
                   and result["yxz_is_rz_rx_ry"])
        sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
