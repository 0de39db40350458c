#!/usr/bin/env python3
"""ns per call of rnea, crba, aba and a computed-torque step: servoloop vs Pinocchio's C++.

    python tools/bench/bench_dynamics.py [--build-dir build/dyn] [--json]

Configures BUILD_DIR with -DSERVOLOOP_BUILD_BENCH=ON and the pin wheel's cmeel prefix (so that
bench_dynamics also times Pinocchio, same URDF, same states, same process), builds the target
bench_dynamics (-j2) and prints a table. Models: tests/data/urdf/planar2.urdf (nv = 2) and
mixed6.urdf (nv = 6). Figures are medians over 41 batches of 4096 calls (tools/bench/bench_dynamics.cpp).
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import sysconfig
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
GOAL_RATIO = 1.0  # servoloop's time over the best Pinocchio convention's, at most (issue: ahead of every peer)


def cmeel_prefix() -> str:
    prefix = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
    if (prefix / "include" / "pinocchio").is_dir():
        return str(prefix)
    print("pin wheel not found in this Python: Pinocchio figures are left out", file=sys.stderr)
    return ""


def build(build_dir: Path) -> Path:
    subprocess.run(["cmake", "-S", str(REPO), "-B", str(build_dir), "-G", "Ninja", "-DSERVOLOOP_BUILD_BENCH=ON",
                    f"-DSERVOLOOP_PINOCCHIO_PREFIX={cmeel_prefix()}"], check=True, stdout=subprocess.DEVNULL)
    subprocess.run(["cmake", "--build", str(build_dir), "-j2", "--target", "bench_dynamics"], check=True,
                   stdout=subprocess.DEVNULL)
    return build_dir / "tools" / "bench" / "bench_dynamics"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build-dir", type=Path, default=REPO / "build" / "dyn")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    exe = build(args.build_dir)
    proc = subprocess.run([str(exe)], check=True, capture_output=True, text=True)
    out = proc.stdout
    for line in proc.stderr.splitlines():  # the same-model check, and the checksum
        print(line, file=sys.stderr)
    table: dict = defaultdict(dict)
    for line in out.splitlines():
        model, algo, lib, ns = line.split()
        table[(model, algo)][lib] = float(ns)
    if args.json:
        print(json.dumps({f"{m} {a}": v for (m, a), v in table.items()}, indent=1))
        return
    libs = ["servoloop", "pinocchio", "pinocchio_world"]
    print(f"{platform.processor() or platform.machine()}, {platform.python_implementation()} harness; ns per call (median)")
    print(f"| model | algorithm | {' | '.join(libs)} | servoloop / best Pinocchio | goal |")
    print("|---|---|" + "---:|" * (len(libs) + 2))
    for (model, algo), row in table.items():
        cells = [f"{row[l]:.0f}" if l in row else "-" for l in libs]
        pins = [row[l] for l in libs[1:] if l in row]
        ratio = f"{row['servoloop'] / min(pins):.2f}" if pins else "-"
        print(f"| {model} | {algo} | {' | '.join(cells)} | {ratio} | {GOAL_RATIO:.2f} |")


if __name__ == "__main__":
    main()
