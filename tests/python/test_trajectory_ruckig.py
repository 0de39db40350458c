"""Time-optimal durations against the ruckig package (the peer), over seeded random cases:
the jerk-limited S-curve and the trapezoid (ruckig with max_jerk = inf) rest to rest, and the
planner behind the online jerk-limited filter from moving states. Run with -s to print the
table that docs/limits_and_trajectories.md shows."""

from __future__ import annotations

import math
from typing import Callable, Iterator, Tuple

import numpy as np
import pytest

ruckig = pytest.importorskip("ruckig")

from servoloop.trajectory import (  # noqa: E402
    MotionLimits, MotionState, SCurveTrajectory, TrapezoidalTrajectory, plan_time_optimal,
)

N_CASES = 2000
TOL = 1e-9  # on |T - T_ruckig| / max(1, T_ruckig)


def log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(lo * (hi / lo) ** rng.uniform())


def ruckig_trajectory(p0: float, v0: float, a0: float, p1: float, lim: MotionLimits):
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [p0], [v0], [a0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [p1], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration = [lim.max_velocity], [lim.max_acceleration]
    inp.max_jerk = [lim.max_jerk]
    traj = ruckig.Trajectory(1)
    result = ruckig.Ruckig(1).calculate(inp, traj)
    assert result in (ruckig.Result.Working, ruckig.Result.Finished), result
    return traj


def rest_cases(seed: int, jerk: bool) -> Iterator[Tuple[float, float, MotionLimits]]:
    rng = np.random.default_rng(seed)
    for _ in range(N_CASES):
        lim = MotionLimits(log_uniform(rng, 0.01, 10.0), log_uniform(rng, 0.01, 100.0),
                           log_uniform(rng, 0.1, 1e4) if jerk else math.inf)
        p0 = rng.uniform(-5, 5)
        yield p0, p0 + rng.choice([-1, 1]) * log_uniform(rng, 1e-4, 10.0), lim


def moving_cases(seed: int) -> Iterator[Tuple[MotionState, float, MotionLimits]]:
    rng = np.random.default_rng(seed)
    while True:
        lim = MotionLimits(log_uniform(rng, 0.05, 5.0), log_uniform(rng, 0.05, 50.0),
                           log_uniform(rng, 0.5, 1e3))
        a0 = rng.uniform(-1, 1) * lim.max_acceleration
        v0 = rng.uniform(-1, 1) * lim.max_velocity
        # Only states from which the limits can be kept (what the filter's state always is).
        if abs(v0 + a0 * abs(a0) / (2 * lim.max_jerk)) >= lim.max_velocity:
            continue
        yield MotionState(0.0, v0, a0), rng.uniform(-3, 3), lim


def worst_difference(durations: Iterator[Tuple[float, float]]) -> Tuple[float, float]:
    worst_abs = worst_rel = 0.0
    for ours, theirs in durations:
        worst_abs = max(worst_abs, abs(ours - theirs))
        worst_rel = max(worst_rel, abs(ours - theirs) / max(1.0, theirs))
    return worst_abs, worst_rel


def scurve_durations(seed: int = 1) -> Iterator[Tuple[float, float]]:
    for p0, p1, lim in rest_cases(seed, jerk=True):
        yield SCurveTrajectory(p0, p1, lim).duration, ruckig_trajectory(p0, 0, 0, p1, lim).duration


def trapezoid_durations(seed: int = 2) -> Iterator[Tuple[float, float]]:
    for p0, p1, lim in rest_cases(seed, jerk=False):
        ours = TrapezoidalTrajectory(p0, p1, lim.max_velocity, lim.max_acceleration).duration
        yield ours, ruckig_trajectory(p0, 0, 0, p1, lim).duration


def planner_durations(seed: int = 3) -> Iterator[Tuple[float, float]]:
    cases = moving_cases(seed)
    for _ in range(N_CASES):
        s, target, lim = next(cases)
        ours = plan_time_optimal(s, target, lim).duration
        yield ours, ruckig_trajectory(0.0, s.velocity, s.acceleration, target, lim).duration


COMPARISONS: dict = {
    "S-curve, rest to rest (SCurveTrajectory)": scurve_durations,
    "trapezoid, rest to rest (TrapezoidalTrajectory; ruckig max_jerk = inf)": trapezoid_durations,
    "from moving states (plan_time_optimal, JerkLimitedFilter)": planner_durations,
}


@pytest.mark.parametrize("name", list(COMPARISONS))
def test_durations_equal_ruckig(name: str) -> None:
    worst_abs, worst_rel = worst_difference(COMPARISONS[name]())
    assert worst_rel <= TOL, (name, worst_abs, worst_rel)


def test_scurve_motion_equals_ruckig_along_the_way() -> None:
    # Rest to rest the time-optimal motion is unique: position, velocity and acceleration agree
    # at every instant, not just the durations.
    for i, (p0, p1, lim) in enumerate(rest_cases(4, jerk=True)):
        if i == 300:
            break
        ours, theirs = SCurveTrajectory(p0, p1, lim), ruckig_trajectory(p0, 0, 0, p1, lim)
        scale = 1.0 + abs(p1 - p0)
        for t in np.linspace(0.0, ours.duration, 23):
            s = ours.sample(float(t))
            p, v, a = (x[0] for x in theirs.at_time(float(t)))
            assert s.position == pytest.approx(p, abs=1e-9 * scale)
            assert s.velocity == pytest.approx(v, abs=1e-9 * lim.max_velocity)
            assert s.acceleration == pytest.approx(a, abs=1e-9 * lim.max_acceleration)


def test_print_table(capsys: pytest.CaptureFixture) -> None:
    rows = [(name, *worst_difference(fn())) for name, fn in COMPARISONS.items()]
    with capsys.disabled():
        print(f"\n\nruckig {getattr(ruckig, '__version__', '')} comparison, {N_CASES} seeded cases each\n")
        print("| case | max abs(T - T_ruckig) [s] | max relative |")
        print("|---|---|---|")
        for name, worst_abs, worst_rel in rows:
            print(f"| {name} | {worst_abs:.2e} | {worst_rel:.2e} |")
    assert all(r[2] <= TOL for r in rows)
