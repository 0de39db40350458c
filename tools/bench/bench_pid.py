#!/usr/bin/env python3
"""ns per PID step, in one run: C++ (scalar, 12 axes), servoloop.control.Pid through Python
(scalar, 12 axes) and the simple-pid package (1 controller, 12 controllers).

    python tools/bench/bench_pid.py --cpp build/<dir>/bench_pid [--repeats 21] [--json]

The C++ figures come from the bench_pid executable (tools/bench/bench_pid.cpp); without --cpp
they are left out. Every case uses the same controller: K = 5, Ti = 0.5, Td = 0.1, N = 10,
back-calculation, output limits +-1.2, h = 1 ms (simple-pid: the same parallel gains and
limits; it has no filter or back-calculation). Figures are medians over the repeats.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

H = 0.001
AXES = 12


def timed(step, steps: int, repeats: int) -> list:
    """ns per call of step(k) for each repeat."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for k in range(steps):
            step(k)
        out.append((time.perf_counter_ns() - t0) / steps)
    return out


def python_cases(steps: int, repeats: int) -> list:
    from servoloop.control import Pid

    options = dict(n_filter=10, dt_s=H, anti_windup="back_calculation", output_min=-1.2,
                   output_max=1.2)
    ys = [0.8 * math.sin(0.01 * k) for k in range(4096)]
    yv = [np.full(AXES, v) for v in ys]
    r1, rv = 1.0, np.ones(AXES)
    results = []

    scalar = Pid.from_standard(5.0, 0.5, 0.1, **options)
    results.append(("python_scalar", 1, timed(lambda k: scalar.update(r1, ys[k & 4095]),
                                              steps, repeats)))
    vector = Pid.from_standard(5.0, 0.5, 0.1, size=AXES, **options)
    results.append(("python_12_axis", AXES, timed(lambda k: vector.update(rv, yv[k & 4095]),
                                                  steps, repeats)))
    try:
        import simple_pid
    except ImportError:
        print("simple-pid not installed: its figures are left out", file=sys.stderr)
        return results
    kp, ki, kd = 5.0, 5.0 / 0.5, 5.0 * 0.1

    def make():
        pid = simple_pid.PID(kp, ki, kd, setpoint=1.0, sample_time=None,
                             output_limits=(-1.2, 1.2))
        return pid

    one = make()
    results.append(("simple_pid_scalar", 1, timed(lambda k: one(ys[k & 4095], dt=H),
                                                  steps, repeats)))
    many = [make() for _ in range(AXES)]

    def step_many(k):
        y = ys[k & 4095]
        for pid in many:
            pid(y, dt=H)

    results.append(("simple_pid_12_axis", AXES, timed(step_many, steps // AXES, repeats)))
    return results


def cpp_cases(exe: str, repeats: int) -> list:
    out = subprocess.run([exe, "--repeats", str(repeats)], check=True, capture_output=True,
                         text=True).stdout
    cases = []
    for line in out.splitlines():
        rec = json.loads(line)
        cases.append((rec["case"], rec["axes"], [rec["ns_per_step_median"]]))
    return cases


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cpp", help="path of the bench_pid executable (C++ figures)")
    ap.add_argument("--repeats", type=int, default=21, help="timed repeats per case (median)")
    ap.add_argument("--steps", type=int, default=20000, help="steps per Python repeat")
    ap.add_argument("--json", action="store_true", help="one JSON object per case instead")
    args = ap.parse_args(argv)

    cases = cpp_cases(args.cpp, args.repeats) if args.cpp else []
    cases += python_cases(args.steps, args.repeats)
    if args.json:
        for name, axes, ns in cases:
            print(json.dumps({"case": name, "axes": axes, "ns_per_step_median": statistics.median(ns)}))
        return 0
    print(f"PID step cost, median of {args.repeats} repeats ({platform.processor() or platform.machine()},"
          f" Python {platform.python_version()}, numpy {np.__version__})\n")
    print("| case | axes | ns per step | ns per axis |")
    print("|---|---:|---:|---:|")
    for name, axes, ns in cases:
        med = statistics.median(ns)
        print(f"| {name} | {axes} | {med:.0f} | {med / axes:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
