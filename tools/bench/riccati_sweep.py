#!/usr/bin/env python3
"""Worst CARE / DARE residuals of servoloop.lti and SciPy over 40 seeded random systems.

    python tools/bench/riccati_sweep.py [--seed 0] [--json]

The accuracy side of the Riccati speed work (docs/lti/riccati.md): a faster solver must not trade
away residual. Systems: n in (2, 5, 10, 15, 20) x m in (1, 3) x 4 draws, A and B standard normal,
kept only when stabilizable (for the DARE A is scaled to spectral radius 1 / 0.6), Q = I, R = I.
Each solution's residual (Frobenius norm of the equation's left-hand side) is evaluated in long
double by bench_lti.py's formulas, so the check's own rounding does not hide the solver's. Printed:
the worst absolute residual and the worst relative one (residual over the norm of the terms it
cancels) per solver and equation, and on how many systems servoloop's residual was <= SciPy's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import scipy.linalg

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_lti import care_residual, dare_residual  # noqa: E402  (the long-double formulas)

import servoloop.lti as sl  # noqa: E402

SIZES = (2, 5, 10, 15, 20)
INPUTS = (1, 3)
DRAWS = 4


def systems(seed: int, discrete: bool):
    rng = np.random.default_rng(seed)
    for n in SIZES:
        for m in INPUTS:
            for _ in range(DRAWS):
                while True:
                    A = rng.standard_normal((n, n))
                    B = rng.standard_normal((n, m))
                    if discrete:
                        A = A / (0.6 * np.abs(np.linalg.eigvals(A)).max())
                    if sl.is_stabilizable(A, B, discrete):
                        break
                key = "Ad" if discrete else "A"
                yield {key: A, "B": B, "Q": np.eye(n), "R": np.eye(m)}


def terms(p: dict, X: np.ndarray, discrete: bool) -> float:
    """Norm of the terms the residual cancels: its backward-error scale."""
    B, Q, R = p["B"], p["Q"], p["R"]
    if discrete:
        A = p["Ad"]
        AXB = A.T @ X @ B
        return (np.linalg.norm(Q) + np.linalg.norm(X) + np.linalg.norm(A.T @ X @ A)
                + np.linalg.norm(AXB @ np.linalg.solve(B.T @ X @ B + R, AXB.T)))
    A = p["A"]
    XB = X @ B
    return np.linalg.norm(Q) + 2 * np.linalg.norm(A.T @ X) + np.linalg.norm(XB @ np.linalg.solve(R, XB.T))


def sweep(seed: int) -> dict:
    out = {}
    for discrete, name in ((False, "care"), (True, "dare")):
        worst = {"servoloop": [0.0, 0.0], "SciPy": [0.0, 0.0]}
        no_worse = 0
        count = 0
        for p in systems(seed, discrete):
            if discrete:
                ours = sl.dare(p["Ad"], p["B"], p["Q"], p["R"])[0]
                theirs = scipy.linalg.solve_discrete_are(p["Ad"], p["B"], p["Q"], p["R"])
                residual = dare_residual
            else:
                ours = sl.care(p["A"], p["B"], p["Q"], p["R"])[0]
                theirs = scipy.linalg.solve_continuous_are(p["A"], p["B"], p["Q"], p["R"])
                residual = care_residual
            r = {}
            for who, X in (("servoloop", ours), ("SciPy", theirs)):
                r[who] = residual(p, X)
                worst[who][0] = max(worst[who][0], r[who])
                worst[who][1] = max(worst[who][1], r[who] / terms(p, X, discrete))
            no_worse += r["servoloop"] <= r["SciPy"]
            count += 1
        out[name] = {"systems": count, "servoloop <= SciPy": no_worse,
                     **{f"{who} worst": {"absolute": a, "relative": rel} for who, (a, rel) in worst.items()}}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    result = sweep(args.seed)
    if args.json:
        print(json.dumps(result, indent=1))
        return
    print("| equation | systems | servoloop worst abs | servoloop worst rel | SciPy worst abs | SciPy worst rel"
          " | servoloop <= SciPy |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, r in result.items():
        s, c = r["servoloop worst"], r["SciPy worst"]
        print(f"| {name} | {r['systems']} | {s['absolute']:.1e} | {s['relative']:.1e} | {c['absolute']:.1e} "
              f"| {c['relative']:.1e} | {r['servoloop <= SciPy']} |")


if __name__ == "__main__":
    main()
