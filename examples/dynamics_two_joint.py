#!/usr/bin/env python3
"""The control discussion's two-joint robot, feedback-linearized, and what happens at theta = 0.

Its equations of motion are Upsilon = M(theta) theta'' with M(theta) = diag(m th1^2, m th2^2):
theta'' = g(x) u with g = M^-1 and no drift (f = 0). Feedback linearization
u = g(x)^-1 (v - f(x)) = M(theta) v with v = theta_d'' + Kd e' + Kp e makes every joint a double
integrator with error poles s^2 + Kd s + Kp. M is singular where an angle is zero (g = M^-1
blows up): servoloop's guard then returns u = 0 with status "singular" instead of a NaN.

    python examples/dynamics_two_joint.py
"""

from __future__ import annotations

import numpy as np

from servoloop import dynamics as dyn
from servoloop.trajectory import MinimumJerkTrajectory, MotionState

M_KG = 2.0           # the discussion's m [kg] (inertia m theta^2 [kg m^2] with theta in rad)
KP, KD = 100.0, 20.0  # error poles: s^2 + 20 s + 100 = (s + 10)^2
DT = 1e-3


def drift(x):
    return np.zeros(2)


def input_map(x):
    with np.errstate(divide="ignore"):
        return np.diag([1.0 / (M_KG * x[0] ** 2), 1.0 / (M_KG * x[2] ** 2)])


def main() -> None:
    fl = dyn.FeedbackLinearization(4, 2, f=drift, g=input_map)

    # 1. Tracking a minimum-jerk move that stays away from theta = 0.
    start, goal, duration = np.array([1.0, 1.5]), np.array([2.0, 0.5]), 1.0
    legs = [MinimumJerkTrajectory(MotionState(a), MotionState(b), duration) for a, b in zip(start, goal)]
    theta, omega = start + np.array([0.05, -0.05]), np.zeros(2)  # start slightly off the plan
    worst = 0.0
    for k in range(int(1.5 * duration / DT)):
        t = min(k * DT, duration)
        s = np.array([leg.sample(np.array([t]))[0] for leg in legs])  # rows: joints; columns p, v, a, j
        p, v, a = s[:, 0], s[:, 1], s[:, 2]  # t is clamped: at rest after the move
        if k * DT >= 0.5:
            worst = max(worst, float(np.max(np.abs(p - theta))))
        u = fl.update(np.array([theta[0], omega[0], theta[1], omega[1]]), a + KD * (v - omega) + KP * (p - theta))
        assert fl.status == dyn.LinearizationStatus.ok
        acc = u / (M_KG * theta**2)  # the plant, exact for the torque held over one period
        theta, omega = theta + DT * omega + 0.5 * DT**2 * acc, omega + DT * acc
    # Error dynamics e'' + 20 e' + 100 e = 0 from e(0) = 0.05: |e(t)| = 0.05 (1 + 10 t) exp(-10 t).
    print(f"tracking: max |theta_d - theta| from 0.5 s on = {worst:.3e} rad "
          f"(start error 0.05 rad; the error dynamics predict {0.05 * 6 * np.exp(-5):.3e})")

    # 2. Approaching the singularity: theta1 -> 0 with theta2 = 1.
    print("\n theta1 [rad]   sigma_min(g)    cond(g)      status      u1 [N m] for v1 = 1 rad/s^2")
    for th1 in [1.0, 1e-2, 1e-4, 3e-5, 1e-5, 0.0]:
        u = fl.update(np.array([th1, 0.0, 1.0, 0.0]), np.array([1.0, 1.0]))
        print(f" {th1:10.1e}   {fl.smallest_singular_value:12.3e}  {fl.condition:10.3e}  "
              f"{fl.status.name:>10s}   {u[0]:.3e}")
    print("\nAt theta1 = 0 the robot has no inertia on joint 1: any torque gives an unbounded\n"
          "acceleration and g = M^-1 is not finite. The guard (condition > 1e9 or a non-finite g)\n"
          "returns u = 0 and status 'singular'; the caller decides (hold, brake, re-plan).")


if __name__ == "__main__":
    main()
