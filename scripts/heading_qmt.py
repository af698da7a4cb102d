#!/usr/bin/env python3
"""Compare armcap's elbow heading correction with qmt.headingCorrection on the study sessions.

The sessions come from the Rust study, which writes one CSV per simulated ten-minute session:

    ARMCAP_HEADING_CSV=DIR cargo test --release --test domain heading_study -- --ignored --nocapture
    python scripts/heading_qmt.py DIR

Every CSV holds, per frame after the calibration poses, the calibrated segment orientations
G_ua and G_fa (world frame, +Y up), both segments' gyro rates in their segment frames, the
true elbow flexion / forearm rotation (armcap's definitions, of the true segments), the true
heading offset, and armcap's offsets per variant. qmt gets the same information as armcap:
the two orientations (turned into a z-up frame, where armcap's world +Y is qmt's +z), the
gyro rates and the nominal joint axes (flexion = upper-arm +Y, pronation = forearm +Z); and,
as the aim beyond, the true joint axes of the simulated elbow. qmt 0.2.4's 2-DOF `gyro` and
`combined` constraints fail on numpy >= 1.24, so its default `euler` constraint is used, with
qmt's default settings and with a 30 s window (tauDelta = tauBias = 15 s).

Scores: RMS and worst error of elbow flexion and forearm rotation after the first minute, as
in docs/VALIDATION.md section 4. armcap's own columns are re-scored here too, which checks
that this script's angle definitions match the Rust ones. Exits 0 with a message when qmt or
numpy is not installed.
"""

import glob
import os
import sys

SCORE_FROM_S = 60.0
# qmt's defaults (8 s window), and a longer window that suits slow drift better.
QMT_SETTINGS = (("defaults", {}), ("30 s window", {"windowTime": 30.0, "tauDelta": 15.0, "tauBias": 15.0}))
# armcap's world (+Y up) -> a z-up frame: body X -> +y, Y -> +z, Z -> +x (w, x, y, z).
WORLD_TO_ZUP = (0.5, 0.5, 0.5, 0.5)


def qmul(a, b):
    """Hamilton product of (N, 4) or (4,) scalar-first quaternion arrays."""
    import numpy as np

    a, b = np.broadcast_arrays(np.atleast_2d(a), np.atleast_2d(b))
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=1,
    )


def qconj(q):
    import numpy as np

    return np.atleast_2d(q) * np.array([1.0, -1.0, -1.0, -1.0])


def rotate(q, v):
    import numpy as np

    vq = np.concatenate([np.zeros((len(np.atleast_2d(v)), 1)), np.atleast_2d(v)], axis=1)
    return qmul(qmul(q, vq), qconj(q))[:, 1:]


def elbow_angles(ua, fa, left):
    """armcap's elbow_flexion and forearm_rotation (degrees) of segment orientations."""
    import numpy as np

    rel = qmul(qconj(ua), fa)
    if left:
        rel = rel * np.array([1.0, -1.0, -1.0, 1.0])
    z = rotate(rel, np.array([0.0, 0.0, 1.0]))
    flexion = np.degrees(np.arctan2(np.linalg.norm(np.cross([0.0, 0.0, 1.0], z), axis=1), z[:, 2]))
    twist = np.degrees(2.0 * np.arctan2(rel[:, 3], rel[:, 0]))
    return flexion, (twist + 540.0) % 360.0 - 180.0


def turn_y(angle):
    import numpy as np

    h = np.asarray(angle) / 2.0
    return np.stack([np.cos(h), np.zeros_like(h), np.sin(h), np.zeros_like(h)], axis=1)


def load(path):
    import numpy as np

    with open(path) as f:
        meta = f.readline().lstrip("# ").split()
        header = f.readline().strip().split(",")
    info = dict(kv.split("=", 1) for kv in meta if "=" in kv)
    data = np.loadtxt(path, delimiter=",", skiprows=2)
    cols = {name: data[:, i] for i, name in enumerate(header)}
    axes = [np.array([float(x) for x in info[k].split(",")]) for k in ("flexion_axis", "pronation_axis")]
    return info, cols, axes


def score(cols, offset, left):
    import numpy as np

    ua = np.stack([cols[f"ua_{c}"] for c in "wxyz"], axis=1)
    fa = np.stack([cols[f"fa_{c}"] for c in "wxyz"], axis=1)
    fa = qmul(turn_y(offset), fa)
    flexion, forearm = elbow_angles(ua, fa, left)
    keep = cols["t"] >= SCORE_FROM_S
    e1 = (flexion - cols["true_flexion"])[keep]
    e2 = ((forearm - cols["true_forearm"] + 540.0) % 360.0 - 180.0)[keep]
    rms = lambda e: float(np.sqrt(np.mean(e * e)))
    return rms(e1), float(np.max(np.abs(e1))), rms(e2), float(np.max(np.abs(e2)))


def qmt_offset(qmt, cols, axes, settings):
    """qmt's filtered heading offset (about armcap's world +Y), rad."""
    import numpy as np

    k = np.array(WORLD_TO_ZUP)
    ua = qmul(k, np.stack([cols[f"ua_{c}"] for c in "wxyz"], axis=1))
    fa = qmul(k, np.stack([cols[f"fa_{c}"] for c in "wxyz"], axis=1))
    g1 = np.stack([cols[f"gua_{c}"] for c in "xyz"], axis=1)
    g2 = np.stack([cols[f"gfa_{c}"] for c in "xyz"], axis=1)
    t = cols["t"] - cols["t"][0]
    t = np.round(t * 100.0) / 100.0  # the frames are at exactly 100 Hz
    joint = np.array([axes[0] / np.linalg.norm(axes[0]), axes[1] / np.linalg.norm(axes[1])])
    out = qmt.headingCorrection(g1, g2, ua, fa, t, joint, None, dict(settings, constraint="euler"))
    return np.asarray(out[2]).ravel()


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    try:
        import numpy as np  # noqa: F401
        import qmt
    except ImportError as e:
        print(f"skipped: {e.name} is not installed in {sys.executable}")
        return
    files = sorted(glob.glob(os.path.join(sys.argv[1], "session_*.csv")))
    if not files:
        sys.exit(f"no session_*.csv in {sys.argv[1]}")
    variants = ["uncorrected", "offline", "causal", "causal__quaternions_only", "offline__quaternions_only"]
    print("| session | method | flexion RMS / worst | forearm rotation RMS / worst |")
    print("|---|---|---|---|")
    worst = {}
    for path in files:
        info, cols, axes = load(path)
        left = info.get("left") == "true"
        runs = [(f"armcap {v.replace('__', ', ').replace('_', ' ')}", cols[f"offset_{v}"]) for v in variants]
        nominal = [np.array([0, 1.0, 0]), np.array([0, 0, 1.0])]
        for label, joint in (("nominal axes", nominal), ("true axes", axes)):
            for window, settings in QMT_SETTINGS:
                runs.append((f"qmt, {label}, {window}", qmt_offset(qmt, cols, joint, settings)))
        for name, offset in runs:
            s = score(cols, offset, left)
            w = worst.setdefault(name, [0.0, 0.0])
            w[0], w[1] = max(w[0], s[0]), max(w[1], s[2])
            tag = f"{info['seed']}{' (left)' if left else ''}"
            print(f"| {tag} | {name} | {s[0]:.2f} / {s[1]:.1f} | {s[2]:.2f} / {s[3]:.1f} |")
        sys.stdout.flush()
    print("\n| method | worst session flexion RMS | worst session forearm rotation RMS |")
    print("|---|---|---|")
    for name, (f, r) in worst.items():
        print(f"| {name} | {f:.2f}° | {r:.2f}° |")


if __name__ == "__main__":
    main()
