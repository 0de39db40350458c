#!/usr/bin/env python3
"""Writes docs/img/scurve.png: a time-optimal S-curve (servoloop.trajectory.SCurveTrajectory)
with its 7 phases and limits, ruckig's trajectory for the same limits on top when the ruckig
package is installed, and the online JerkLimitedFilter following a target that jumps.

    python tools/plot_scurve.py [--out docs/img/scurve.png]
"""

from __future__ import annotations

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from servoloop.trajectory import JerkLimitedFilter, MotionLimits, SCurveTrajectory  # noqa: E402

LIMITS = MotionLimits(max_velocity=1.0, max_acceleration=2.0, max_jerk=10.0)
START, END = 0.0, 2.0


def ruckig_samples(t: np.ndarray):
    try:
        import ruckig
    except ImportError:
        return None
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.target_position = [START], [END]
    inp.max_velocity, inp.max_acceleration = [LIMITS.max_velocity], [LIMITS.max_acceleration]
    inp.max_jerk = [LIMITS.max_jerk]
    traj = ruckig.Trajectory(1)
    ruckig.Ruckig(1).calculate(inp, traj)
    return traj.duration, np.array([[x[0] for x in traj.at_time(float(ti))] for ti in t])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(pathlib.Path(__file__).resolve().parents[1] / "docs/img/scurve.png"))
    args = parser.parse_args()

    s = SCurveTrajectory(START, END, LIMITS)
    t = np.linspace(0.0, s.duration, 2001)
    ours = s.sample(t)
    peer = ruckig_samples(t[::40])
    edges = np.cumsum(np.concatenate([[0.0], s.phase_durations]))

    # The online filter: target 2 at t = 0, moved to 0.5 at t = 1.2 s (mid-motion re-plan).
    dt = 1e-3
    targets = np.where(np.arange(int(4.0 / dt)) * dt < 1.2, END, 0.5)
    filt = JerkLimitedFilter(LIMITS, dt).update(targets)
    t_f = (np.arange(len(targets)) + 1) * dt

    fig, axes = plt.subplots(4, 2, figsize=(11, 8.5), sharex="col")
    names = ["position [u]", "velocity [u/s]", "acceleration [u/s²]", "jerk [u/s³]"]
    limits = [None, LIMITS.max_velocity, LIMITS.max_acceleration, LIMITS.max_jerk]
    for k, ax in enumerate(axes[:, 0]):
        ax.plot(t, ours[:, k], lw=1.8, label="SCurveTrajectory")
        if peer is not None and k < 3:
            ax.plot(t[::40], peer[1][:, k], "o", ms=3.5, mfc="none", label=f"ruckig (T = {peer[0]:.6f} s)")
        if limits[k] is not None:
            for sign in (1, -1):
                ax.axhline(sign * limits[k], color="grey", ls="--", lw=0.8)
        for e in edges:
            ax.axvline(e, color="grey", lw=0.4, alpha=0.6)
        ax.set_ylabel(names[k])
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(f"S-curve {START} → {END}, vmax={LIMITS.max_velocity}, amax={LIMITS.max_acceleration}, "
                         f"jmax={LIMITS.max_jerk}: T = {s.duration:.6f} s", fontsize=9)
    axes[0, 0].legend(fontsize=8, loc="lower right")
    axes[-1, 0].set_xlabel("t [s] (thin lines: the 7 phases)")

    jerk_fd = np.diff(np.concatenate([[0.0], filt[:, 2]])) / dt
    for k, ax in enumerate(axes[:, 1]):
        if k == 0:
            ax.plot(t_f, targets, color="C1", lw=1, label="target")
        ax.plot(t_f, filt[:, k] if k < 3 else jerk_fd, color="C2", lw=1.5, label="JerkLimitedFilter")
        if limits[k] is not None:
            for sign in (1, -1):
                ax.axhline(sign * limits[k], color="grey", ls="--", lw=0.8)
        ax.grid(alpha=0.3)
    axes[0, 1].set_title("online filter, dt = 1 ms: the target moves at t = 1.2 s", fontsize=9)
    axes[0, 1].legend(fontsize=8, loc="lower right")
    axes[-1, 1].set_xlabel("t [s] (jerk: (a[k+1] - a[k]) / dt)")
    fig.tight_layout()
    pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
