#!/usr/bin/env python3
"""The anti-windup comparison of docs/pid.md: plot (docs/img/pid_antiwindup.png) and table.

Astrom & Wittenmark's scenario: plant 1/(s+1) sampled exactly (zero-order hold) with
h = 0.01 s, actuator limited to +-1.2, PID K = 5, Ti = 0.5, Td = 0.1, N = 10, b = 1, c = 0,
unit setpoint step at t = 0, run through servoloop.control.Pid with each anti_windup option.

    python tools/plot_pid_antiwindup.py [--out docs/img/pid_antiwindup.png]

Needs the built package (servoloop._core) and matplotlib; prints the markdown table.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys

import numpy as np

H = 0.01
DURATION = 8.0
STRATEGIES = ("none", "clamp", "back_calculation")


def simulate(anti_windup: str):
    from servoloop.control import Pid

    pid = Pid.from_standard(5.0, 0.5, 0.1, n_filter=10, dt_s=H, b=1.0, c=0.0, output_min=-1.2,
                            output_max=1.2, anti_windup=anti_windup)
    a, b = math.exp(-H), 1.0 - math.exp(-H)  # exact ZOH of 1/(s+1)
    steps = int(round(DURATION / H)) + 1
    t, y, u = np.arange(steps) * H, np.zeros(steps), np.zeros(steps)
    x = 0.0
    for k in range(steps):
        y[k] = x
        u[k] = pid.update(1.0, x)
        x = a * x + b * u[k]
    return t, y, u, pid.tt_s[0]


def metrics(t, y):
    outside = np.nonzero(np.abs(y - 1.0) > 0.02)[0]
    settling = t[outside[-1]] + H if outside.size else 0.0
    rise = t[np.argmax(y >= 0.9)]
    iae = float(np.sum(np.abs(1.0 - y)) * H)
    return (y.max() - 1.0) * 100.0, settling, rise, iae


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    root = pathlib.Path(__file__).resolve().parent.parent
    ap.add_argument("--out", default=str(root / "docs" / "img" / "pid_antiwindup.png"))
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_y, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(7.5, 5.5))
    print("| anti_windup | Tt [s] | overshoot [%] | 2 % settling [s] | 90 % rise [s] | IAE |")
    print("|---|---:|---:|---:|---:|---:|")
    for name in STRATEGIES:
        t, y, u, tt = simulate(name)
        overshoot, settling, rise, iae = metrics(t, y)
        tt_text = f"{tt:.4f}" if name == "back_calculation" else "-"
        print(f"| {name} | {tt_text} | {overshoot:.2f} | {settling:.2f} | {rise:.2f} | {iae:.3f} |")
        ax_y.plot(t, y, label=f"{name} ({overshoot:.1f} % overshoot)")
        ax_u.step(t, u, where="post", label=name)
    ax_y.axhline(1.0, color="k", lw=0.6)
    ax_y.axhspan(0.98, 1.02, color="0.9", zorder=0)
    ax_y.set_ylabel("y")
    ax_y.set_title("PID on 1/(s+1), |u| <= 1.2: K=5, Ti=0.5, Td=0.1, N=10, h=0.01")
    ax_y.legend(loc="lower right")
    ax_u.set_ylabel("u")
    ax_u.set_xlabel("t [s]")
    ax_u.legend(loc="upper right")
    fig.tight_layout()
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"\nwrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
