"""Trajectory setpoints end to end on real SocketCAN: with a [joints.j1.trajectory] table the
daemon turns a 1 rad position request into a jerk-limited setpoint the joint follows."""

from __future__ import annotations

import csv

import pytest

RATE_HZ = 1000
MAX_VELOCITY = 2.0  # rad/s
TRAJECTORY = f"""
[joints.j1.trajectory]
max_velocity = {MAX_VELOCITY}
max_acceleration = 10.0
max_jerk = 100.0
"""


def test_position_request_becomes_a_gradual_setpoint_and_the_joint_settles(rig):
    rig.start_sim()
    rig.start_daemon(extra_toml=TRAJECTORY, rate_hz=RATE_HZ)
    with rig.client() as c:
        c.set_setpoint("j1", 1.0)
    status = rig.wait_status(lambda s: abs(s["joints"][0]["position"] - 1.0) < 0.01 and
                             abs(s["joints"][0]["velocity"]) < 0.05, timeout=30, what="the joint at 1.0 rad")
    assert status["state"] == "running" and status["fault"] is None
    rig.terminate(rig.daemon)

    running = 1  # rt::LoopState::kRunning in the CSV's state column
    rows = [r for r in csv.DictReader(rig.csv.open()) if int(r["state"]) == running]
    cycles = [int(r["cycle"]) for r in rows]
    setpoints = [float(r["j1.setpoint"]) for r in rows]
    assert setpoints[0] == pytest.approx(0.0, abs=0.01), "the shaped setpoint starts where the joint is"
    assert setpoints[-1] == pytest.approx(1.0)
    # Only rows of consecutive cycles say what one cycle did (a full telemetry ring drops rows).
    steps = [b - a for a, b, ca, cb in zip(setpoints, setpoints[1:], cycles, cycles[1:]) if cb == ca + 1]
    assert len(steps) > 0.9 * (len(rows) - 1)
    limit = MAX_VELOCITY / RATE_HZ * 1.01
    assert max(abs(s) for s in steps) <= limit, "no single-cycle setpoint jump above max_velocity * dt"
    assert min(steps) >= -1e-9, "a rest-to-rest move towards 1 rad never runs backwards"
    moving = sum(1 for s in steps if s > 1e-9)
    # 1 rad at <= 2 rad/s takes at least 500 cycles; the time-optimal S-curve here needs ~0.7 s.
    assert moving >= 1.0 / (MAX_VELOCITY / RATE_HZ), moving
    assert max(abs(s) for s in steps) > 0.9 * MAX_VELOCITY / RATE_HZ, "it reaches max_velocity"
