#!/usr/bin/env python3
"""Resource use of the release TUI in a real pseudo-terminal.

Runs `target/release/armcap` on the built-in simulator in a 120x40 pty at 30 fps, presses `c`
(guided calibration, the subject follows the cues), waits for the figure, then measures over a
window: CPU % of one core (utime + stime from /proc/PID/stat), resident memory (VmRSS, VmHWM)
and the bytes the app writes to the terminal per second (read from the pty master). Then presses
Space (freeze) and measures the frozen screen. Every case is run for a baseline configuration
(3 sensors x 100 Hz, board quaternions) and the target one (3 x 200 Hz, raw 9-axis host
fusion) in the same run, so their ratio survives a noisy shared machine; and for both arms (five
boards x 100 Hz, board quaternions, both elbow heading estimators).

The simulator runs inside the measured process (on the acquisition thread), so the CPU figure
includes generating the stream: an upper bound for a real serial port.

Usage: scripts/resources.py [--moving S] [--frozen S] [--size 120x40] [--fps 30]
"""

import argparse
import fcntl
import os
import pty
import select
import signal
import struct
import subprocess
import sys
import tempfile
import termios
import time

BIN = "target/release/armcap"
CLK_TCK = os.sysconf("SC_CLK_TCK")
CALIBRATION_WAIT_S = 11.5  # countdown 1 s + capture 0.5 s, twice; the result box stays 5 s
STARTUP_S = 1.5

CONFIGS = {
    "baseline 3x100Hz board": ("board", 100.0, "right"),
    "target 3x200Hz host-9d": ("host-9d", 200.0, "right"),
    "both arms 5x100Hz board": ("board", 100.0, "both"),
}

SEGMENTS = {
    "right": ["torso", "upper_arm", "forearm"],
    "both": ["torso", "upper_arm_right", "forearm_right", "upper_arm_left", "forearm_left"],
}


def config_text(fusion, rate_hz, arms):
    """A config file: the sensors of `arms` with `fusion`, the simulator at `rate_hz`."""
    sensors = "".join(
        f'[[sensor]]\nid = {i}\nsegment = "{seg}"\nfusion = "{fusion}"\n\n'
        for i, seg in enumerate(SEGMENTS[arms])
    )
    return (
        sensors
        + f'[body]\narms = "{arms}"\n\n'
        + "[calibration]\ncountdown_s = 1.0\n\n"
        + f"[simulator]\nrate_hz = {rate_hz}\nraw = true\n"
    )


def cpu_ticks(pid):
    """utime + stime of `pid`, clock ticks."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])


def memory_kb(pid):
    """(VmRSS, VmHWM) of `pid`, kB."""
    out = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            key, _, rest = line.partition(":")
            if key in ("VmRSS", "VmHWM"):
                out[key] = int(rest.split()[0])
    return out.get("VmRSS", 0), out.get("VmHWM", 0)


class Tui:
    """The release binary in a pty of the given size; counts what it writes."""

    def __init__(self, cfg_path, cols, rows, fps, duration_s):
        self.master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        env = dict(os.environ, TERM="xterm-256color")
        env.pop("NO_COLOR", None)
        self.proc = subprocess.Popen(
            [BIN, "--config", cfg_path, "--fps", str(fps), "--duration", str(duration_s)],
            stdin=slave, stdout=slave, stderr=slave, env=env, start_new_session=True,
        )
        os.close(slave)
        self.bytes = 0

    def pump(self, seconds):
        """Read the terminal output for `seconds`; returns the bytes read."""
        end = time.monotonic() + seconds
        got = 0
        while (left := end - time.monotonic()) > 0:
            ready, _, _ = select.select([self.master], [], [], left)
            if ready:
                try:
                    chunk = os.read(self.master, 65536)
                except OSError:
                    break
                if not chunk:
                    break
                got += len(chunk)
        self.bytes += got
        return got

    def key(self, k):
        os.write(self.master, k)

    def window(self, seconds):
        """Measure one window: (CPU % of a core, bytes/s, VmRSS kB, VmHWM kB)."""
        pid = self.proc.pid
        t0, c0 = time.monotonic(), cpu_ticks(pid)
        got = self.pump(seconds)
        t1, c1 = time.monotonic(), cpu_ticks(pid)
        rss, hwm = memory_kb(pid)
        cpu = 100.0 * (c1 - c0) / CLK_TCK / (t1 - t0)
        return cpu, got / (t1 - t0), rss, hwm

    def close(self):
        try:
            self.key(b"q")
            self.pump(0.5)
            self.proc.wait(timeout=5)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.send_signal(signal.SIGTERM)
            self.proc.wait(timeout=5)
        os.close(self.master)
        return self.proc.returncode


def measure(name, fusion, rate_hz, arms, args):
    cols, rows = (int(v) for v in args.size.split("x"))
    total = STARTUP_S + CALIBRATION_WAIT_S + args.moving + args.frozen + 5
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(config_text(fusion, rate_hz, arms))
        cfg = f.name
    try:
        tui = Tui(cfg, cols, rows, args.fps, total)
        tui.pump(STARTUP_S)
        tui.key(b"c")
        tui.pump(CALIBRATION_WAIT_S)
        moving = tui.window(args.moving)
        tui.key(b" ")
        tui.pump(0.5)
        frozen = tui.window(args.frozen)
        code = tui.close()
    finally:
        os.unlink(cfg)
    for case, (cpu, bps, rss, hwm) in (("moving", moving), ("frozen", frozen)):
        print(
            f"{name:<24} {case:<7} cpu {cpu:5.2f} %  term {bps / 1000:6.2f} kB/s  "
            f"rss {rss / 1024:5.1f} MB  hwm {hwm / 1024:5.1f} MB"
        )
    if code not in (0, None):
        print(f"{name}: exit code {code}", file=sys.stderr)
    return moving, frozen


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moving", type=float, default=12.0, help="moving window, s")
    ap.add_argument("--frozen", type=float, default=6.0, help="frozen window, s")
    ap.add_argument("--size", default="120x40", help="terminal COLSxROWS")
    ap.add_argument("--fps", type=int, default=30)
    args = ap.parse_args()
    if not os.access(BIN, os.X_OK):
        sys.exit(f"{BIN} missing: run `cargo build --release` first")
    print(f"resources: {args.size} at {args.fps} fps, moving {args.moving} s, frozen {args.frozen} s")
    results = {name: measure(name, *spec, args) for name, spec in CONFIGS.items()}
    (base_m, _), (tgt_m, _), (both_m, _) = results.values()
    if base_m[0] > 0:
        print(f"ratio target/baseline (moving): cpu {tgt_m[0] / base_m[0]:.2f}x, "
              f"term {tgt_m[1] / max(base_m[1], 1):.2f}x, rss {tgt_m[2] / max(base_m[2], 1):.2f}x")
        print(f"ratio both arms/baseline (moving): cpu {both_m[0] / base_m[0]:.2f}x, "
              f"term {both_m[1] / max(base_m[1], 1):.2f}x")


if __name__ == "__main__":
    main()
