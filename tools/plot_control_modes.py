#!/usr/bin/env python3
"""Writes docs/img/control_modes_planar2.png: the planar2 arm's jerk-limited lift under host torque
PID and under drive_position with no, gravity and inverse-dynamics feedforward, from the lockstep
test that checks them (DriveModes.ArmTracksAJerkLimitedLiftBetterWithInverseDynamicsFeedforward
in test_daemon, which writes each run's samples when SERVOLOOP_TRACE_DIR is set). With --vcan,
also docs/img/control_modes_planar2_vcan.png: the same lift on vcan (servoloopd and
servoloop-sim --robot in the vcan harness, tests/vcan/test_drive_modes.py's arm test, whose
telemetry it keeps under SERVOLOOP_TRACE_DIR).

    python tools/plot_control_modes.py [--test-binary build/dev/tests/cpp/test_daemon] [--vcan]
                                       [--out docs/img/control_modes_planar2.png]
"""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parent.parent
TEST = "DriveModes.ArmTracksAJerkLimitedLiftBetterWithInverseDynamicsFeedforward"
RUNS = [("host_pid", "host torque PID"), ("none", "drive_position, feedforward none"),
        ("gravity", "drive_position, gravity"), ("inverse_dynamics", "drive_position, inverse_dynamics")]


def default_binary() -> pathlib.Path:
    for build in ("build/dev", "build/py"):
        p = REPO / build / "tests" / "cpp" / "test_daemon"
        if p.exists():
            return p
    return REPO / "build/dev/tests/cpp/test_daemon"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--test-binary", type=pathlib.Path, default=default_binary())
    ap.add_argument("--out", type=pathlib.Path, default=REPO / "docs" / "img" / "control_modes_planar2.png")
    ap.add_argument("--vcan", action="store_true", help="also run the vcan arm test and plot it")
    args = ap.parse_args()
    if args.vcan and (code := plot_vcan(args.out.with_name(args.out.stem + "_vcan.png"))) != 0:
        return code
    if not args.test_binary.exists():
        print(f"no test binary at {args.test_binary}: build the C++ tests first (README)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        run = subprocess.run([str(args.test_binary), f"--gtest_filter={TEST}"], env={**os.environ, "SERVOLOOP_TRACE_DIR": tmp},
                             capture_output=True, text=True)
        print("\n".join(line for line in run.stdout.splitlines() if line.startswith("planar2")))
        if run.returncode != 0:
            print(run.stdout[-2000:], run.stderr[-2000:], file=sys.stderr)
            return 1
        data = {name: np.genfromtxt(pathlib.Path(tmp) / f"planar2-{name}.csv", delimiter=",", names=True)
                for name, _ in RUNS}
    draw([(label, data[name]["t_s"], data[name]) for name, label in RUNS], args.out, "t [s]",
         "planar2 arm on AK10-9 actuators: the same kp = 200, kd = 4 in every run (lockstep)")
    return 0


def draw(runs: list, out: pathlib.Path, xlabel: str, title: str) -> None:
    """Both joints' position against the setpoint (the last run's), and the worse joint's
    tracking error, of each (label, t, samples) run."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    for joint, ax in zip(("shoulder", "elbow"), axes[:2]):
        _, t_ref, ref = runs[-1]
        ax.plot(t_ref, ref[f"{joint}_setpoint"], "k--", lw=1, label="setpoint")
        for label, t, d in runs:
            ax.plot(t, d[f"{joint}_position"], lw=1, label=label)
        ax.set_ylabel(f"{joint} [rad]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right")
    for label, t, d in runs:
        err = np.maximum(np.abs(d["shoulder_setpoint"] - d["shoulder_position"]),
                         np.abs(d["elbow_setpoint"] - d["elbow_position"]))
        axes[2].semilogy(t, np.maximum(err, 1e-5), lw=1, label=f"{label} (max {err.max():.3f} rad)")
    axes[2].set_ylabel("|setpoint - position| [rad]\n(worse joint)")
    axes[2].set_xlabel(xlabel)
    axes[2].legend(fontsize=8)
    axes[2].grid(alpha=0.3, which="both")
    fig.suptitle(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


def plot_vcan(out: pathlib.Path) -> int:
    """The vcan arm test's two lifts (no feedforward, inverse dynamics), from the move's start."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [str(REPO / "tools" / "vcan-run"), "--count", "1", "--timeout", "600", "--",
               sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider",
               str(REPO / "tests" / "vcan" / "test_drive_modes.py"), "-k", "arm"]
        run = subprocess.run(cmd, env={**os.environ, "SERVOLOOP_TRACE_DIR": tmp}, capture_output=True, text=True)
        print("\n".join(line for line in run.stdout.splitlines() if "planar2 lift on vcan" in line))
        if run.returncode != 0:
            print(run.stdout[-3000:], run.stderr[-2000:], file=sys.stderr)
            return 1
        data = {ff: np.genfromtxt(pathlib.Path(tmp) / f"vcan-{ff}.csv", delimiter=",", names=True)
                for ff in ("none", "inverse_dynamics")}
    runs = []
    for ff, d in data.items():
        moving = np.flatnonzero(np.abs(d["shoulder_setpoint"] - d["shoulder_setpoint"][0]) > 1e-6)
        start = d["t_s"][moving[0]] - 0.2 if moving.size else 0.0
        keep = d["t_s"] >= start
        runs.append((f"drive_position, {ff}", d["t_s"][keep] - start, d[keep]))
    draw(runs, out, "t from the move's start [s]",
         "planar2 arm on vcan: servoloopd + servoloop-sim --robot, 500 Hz in the UML guest")
    return 0


if __name__ == "__main__":
    sys.exit(main())
