"""Trajectory generators, limiters and feedforward through the Python bindings, against
independent references: scipy.interpolate.CubicSpline (clamped), the quintic solved with
numpy from its six boundary conditions, the limits sampled over seeded random cases, and the
feedforward equation. Durations against ruckig: test_trajectory_ruckig.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from servoloop import ConfigError
from servoloop.trajectory import (
    CubicSplineTrajectory, JerkLimitedFilter, MinimumJerkTrajectory, MotionLimits, MotionState,
    PerJointModel, RateLimiter, Saturation, SCurveTrajectory, TrapezoidalTrajectory, feedforward,
)

REL = 1e-9  # allowed excess over a limit, relative


def test_clamped_spline_equals_scipy() -> None:
    rng = np.random.default_rng(5)
    for _ in range(50):
        n = int(rng.integers(2, 30))
        t = np.cumsum(rng.uniform(0.05, 2.0, size=n)) - 1.0
        p = rng.normal(size=n)
        v0, vn = rng.normal(size=2)
        ours = CubicSplineTrajectory(t, p, start_velocity=v0, end_velocity=vn)
        ref = CubicSpline(t, p, bc_type=((1, v0), (1, vn)))
        tt = np.linspace(t[0], t[-1], 997)
        got = ours.sample(tt - t[0])
        for k in range(4):
            np.testing.assert_allclose(got[:, k], ref(tt, k), rtol=0, atol=1e-12 * 10**k,
                                       err_msg=f"derivative {k}")
        np.testing.assert_allclose(ours.knot_velocities, ref(t, 1), atol=1e-12)


def test_quintic_meets_six_boundary_conditions() -> None:
    rng = np.random.default_rng(6)
    for _ in range(100):
        s0 = MotionState(*rng.normal(size=3))
        s1 = MotionState(*rng.normal(size=3))
        T = float(rng.uniform(0.1, 5.0))
        ours = MinimumJerkTrajectory(s0, s1, T)
        # Rows: p, v, a at t = 0 and t = T of sum c_k t^k.
        def rows(t: float) -> np.ndarray:
            k = np.arange(6)
            return np.array([t**k, k * t ** np.maximum(k - 1, 0), k * (k - 1) * t ** np.maximum(k - 2, 0)])
        A = np.vstack([rows(0.0), rows(T)])
        rhs = [s0.position, s0.velocity, s0.acceleration, s1.position, s1.velocity, s1.acceleration]
        np.testing.assert_allclose(ours.coefficients, np.linalg.solve(A, rhs), rtol=1e-9, atol=1e-9)


def test_minimum_jerk_rest_to_rest_is_flash_hogan() -> None:
    m = MinimumJerkTrajectory(MotionState(1.0), MotionState(-2.0), 1.5)
    t = np.linspace(0, 1.5, 301)
    s = t / 1.5
    np.testing.assert_allclose(m.sample(t)[:, 0], 1.0 - 3.0 * (10 * s**3 - 15 * s**4 + 6 * s**5),
                               atol=1e-13)


def random_limits(rng: np.random.Generator) -> MotionLimits:
    return MotionLimits(*(float(10 ** rng.uniform(lo, hi)) for lo, hi in ((-2, 1), (-2, 2), (-1, 4))))


@pytest.mark.parametrize("kind", ["scurve", "trapezoid", "minimum_jerk"])
def test_sampled_limits_hold(kind: str) -> None:
    rng = np.random.default_rng(hash(kind) % 2**32)
    for _ in range(200):
        lim = random_limits(rng)
        p0, p1 = rng.uniform(-5, 5, size=2)
        if kind == "scurve":
            tr = SCurveTrajectory(p0, p1, lim)
        elif kind == "trapezoid":
            tr = TrapezoidalTrajectory(p0, p1, lim.max_velocity, lim.max_acceleration)
        else:
            tr = MinimumJerkTrajectory.from_limits(p0, p1, lim)
        s = tr.sample(np.linspace(0.0, tr.duration, 5001))
        assert np.max(np.abs(s[:, 1])) <= lim.max_velocity * (1 + REL)
        assert np.max(np.abs(s[:, 2])) <= lim.max_acceleration * (1 + REL)
        if kind != "trapezoid":
            assert np.max(np.abs(s[:, 3])) <= lim.max_jerk * (1 + REL)
        assert s[-1, 0] == pytest.approx(p1, abs=1e-12 * (1 + abs(p1)))
        assert s[0, 0] == p0


def test_jerk_limited_filter_keeps_its_limits_on_random_targets() -> None:
    rng = np.random.default_rng(42)
    for _ in range(40):
        lim = random_limits(rng)
        dt = float(10 ** rng.uniform(-4, -2))
        f = JerkLimitedFilter(lim, dt)
        jumps = rng.uniform(size=4000) < 0.01
        targets = np.where(jumps, rng.uniform(-2, 2, size=4000) * lim.max_velocity, np.nan)
        # Forward-fill: hold each target until the next jump (NaN would be rejected).
        idx = np.where(jumps, np.arange(4000), 0)
        targets = targets[np.maximum.accumulate(idx)]
        targets[~np.isfinite(targets)] = 0.0
        out = f.update(targets)
        assert np.max(np.abs(out[:, 1])) <= lim.max_velocity * (1 + REL)
        assert np.max(np.abs(out[:, 2])) <= lim.max_acceleration * (1 + REL)
        a = np.concatenate([[0.0], out[:, 2]])
        assert np.max(np.abs(np.diff(a) / dt)) <= lim.max_jerk * (1 + REL)


def test_jerk_limited_filter_arrives_in_the_scurve_time() -> None:
    lim = MotionLimits(1.0, 3.0, 20.0)
    f = JerkLimitedFilter(lim, 1e-3, initial_position=0.5)
    out = f.update(np.full(4000, 2.0))
    arrived = int(np.argmax(out[:, 0] == 2.0)) + 1
    assert arrived == math.ceil(SCurveTrajectory(0.5, 2.0, lim).duration / 1e-3 - 1e-9)
    assert np.all(out[:, 0] <= 2.0) and f.time_to_target == 0.0


def test_saturation_and_rate_limiter() -> None:
    s = Saturation(-1.0, 1.0)
    np.testing.assert_array_equal(s.update(np.array([-3.0, 0.5, 2.0, np.nan])), [-1, 0.5, 1, 1])
    assert s.rejected_count == 1
    r = RateLimiter(rise_rate=10.0, fall_rate=1.0, dt_s=0.01)
    up = r.update(np.ones(20))
    np.testing.assert_allclose(np.diff(np.concatenate([[0.0], up]))[:10], 0.1)
    down = r.update(np.zeros(5))
    np.testing.assert_allclose(np.diff(np.concatenate([[1.0], down])), -0.01)


def test_feedforward_per_joint_model() -> None:
    m = PerJointModel([2.0, 0.5], [0.1, 0.2], [0.3, 0.0])
    qd, qdd = np.array([-1.0, 0.0]), np.array([1.0, 4.0])
    u = feedforward(m, np.zeros(2), qd, qdd)
    np.testing.assert_allclose(u, [2.0 * 1.0 + 0.1 * -1.0 - 0.3, 0.5 * 4.0])
    np.testing.assert_allclose(m.inverse_dynamics(np.zeros(2), qd, qdd), u)
    with pytest.raises(ValueError, match="dof = 2"):
        feedforward(m, np.zeros(3), qd, qdd)
    with pytest.raises(ConfigError, match="viscous"):
        PerJointModel([1.0], [-1.0], [0.0])
    # A number applies to every joint; the arrays set the number of joints.
    broadcast = PerJointModel([2.0, 0.5], 0.1, 0.0)
    np.testing.assert_array_equal(broadcast.viscous, [0.1, 0.1])
    np.testing.assert_array_equal(broadcast.coulomb, [0.0, 0.0])
    assert PerJointModel(1.0, 0.0, 0.0).dof == 1
    with pytest.raises(ValueError, match="inertia has 2 entries, another coefficient has 3"):
        PerJointModel([1.0, 2.0], 0.0, [0.0, 0.0, 0.0])


def test_bad_arguments_raise_config_error() -> None:
    with pytest.raises(ConfigError, match="max_jerk"):
        SCurveTrajectory(0.0, 1.0, MotionLimits(1.0, 1.0))  # jerk limit needed
    with pytest.raises(ConfigError, match="strictly increasing"):
        CubicSplineTrajectory([0.0, 1.0, 1.0], [0.0, 1.0, 2.0])
    with pytest.raises(ConfigError, match="dt_s"):
        JerkLimitedFilter(MotionLimits(1, 1, 1), 0.0)
    with pytest.raises(ConfigError, match="lower"):
        Saturation(1.0, -1.0)
