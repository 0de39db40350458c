#!/usr/bin/env python3
"""A 2-link planar arm under gravity tracks a minimum-jerk trajectory: computed torque vs PID.

The plant is the rigid-body model of tests/data/urdf/planar2.urdf (uniform rods, gravity along
-y), integrated in lockstep with the controllers: each 1 ms control period the controller reads
the state, its torque is held, and the plant advances by one RK4 step of servoloop.dynamics.aba.
Prints the largest tracking error of both and writes docs/img/dynamics_tracking.png.

    python examples/dynamics_planar_arm.py [--plot PATH] [--payload KG]

--payload adds a point mass at the tip that the controllers' model does not know (default 0).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from servoloop import dynamics as dyn
from servoloop.control import Pid
from servoloop.trajectory import MinimumJerkTrajectory, MotionState

REPO = Path(__file__).resolve().parents[1]
DT = 1e-3          # control period and plant step [s]
MOVE_S = 1.5       # duration of the move [s]
HOLD_S = 0.5       # hold at the goal afterwards [s]
Q0, Q1 = np.array([-1.2, 0.4]), np.array([0.9, 1.6])  # [rad]
OMEGA = 20.0       # computed torque: error poles s^2 + 2 w s + w^2 (critically damped) [rad/s]


def load(payload_kg: float) -> dyn.Model:
    model = dyn.Model.from_urdf_file(str(REPO / "tests" / "data" / "urdf" / "planar2.urdf"))
    if payload_kg > 0:
        model.add_link("payload", "tip", "payload_mount", type=dyn.JointType.fixed, mass=payload_kg)
    model.gravity = np.array([0.0, -9.81, 0.0])
    return model


def plan():
    legs = [MinimumJerkTrajectory(MotionState(a), MotionState(b), MOVE_S) for a, b in zip(Q0, Q1)]
    t = np.arange(0.0, MOVE_S + HOLD_S, DT)
    s = np.stack([leg.sample(np.minimum(t, MOVE_S)) for leg in legs], axis=1)  # (time, joint, pvaj)
    hold = t > MOVE_S
    s[hold, :, 1:] = 0.0
    return t, s[:, :, 0], s[:, :, 1], s[:, :, 2]


def rk4(plant: dyn.Model, q, qd, tau):
    def f(q_, qd_):
        return qd_, dyn.aba(plant, q_, qd_, tau)

    k1q, k1v = f(q, qd)
    k2q, k2v = f(q + 0.5 * DT * k1q, qd + 0.5 * DT * k1v)
    k3q, k3v = f(q + 0.5 * DT * k2q, qd + 0.5 * DT * k2v)
    k4q, k4v = f(q + DT * k3q, qd + DT * k3v)
    return (q + DT / 6 * (k1q + 2 * k2q + 2 * k3q + k4q), qd + DT / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))


def simulate(plant: dyn.Model, control, traj) -> np.ndarray:
    """Tracking error q_d - q at every period."""
    _, p, v, a = traj
    q, qd = Q0.copy(), np.zeros(2)
    err = np.zeros_like(p)
    for k in range(len(p)):
        err[k] = p[k] - q
        q, qd = rk4(plant, q, qd, control(q, qd, p[k], v[k], a[k]))
    return err


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plot", type=Path, default=REPO / "docs" / "img" / "dynamics_tracking.png")
    ap.add_argument("--payload", type=float, default=0.0, help="unmodelled tip mass [kg]")
    args = ap.parse_args()
    model, plant = load(0.0), load(args.payload)
    traj = plan()

    ct = dyn.ComputedTorque(model, kp=np.full(2, OMEGA**2), kd=np.full(2, 2 * OMEGA))
    # PID per joint without a model; gains of the same bandwidth on the arm's largest inertia
    # at the start pose (M11 ~ 1.9 kg m^2), integral to remove the gravity offset.
    inertia = dyn.crba(model, Q0)[0, 0]
    pid = Pid(kp=inertia * OMEGA**2, ki=inertia * OMEGA**3 / 4, kd=inertia * 2 * OMEGA, dt_s=DT, size=2)

    results = {
        "computed torque": simulate(plant, lambda q, qd, p, v, a: ct.update(q, qd, p, v, a), traj),
        "PID": simulate(plant, lambda q, qd, p, v, a: np.asarray(pid.update(p, q)), traj),
    }
    for name, err in results.items():
        print(f"{name:16s} max |q_d - q| = {np.max(np.abs(err)):.3e} rad "
              f"(joint 1: {np.max(np.abs(err[:, 0])):.3e}, joint 2: {np.max(np.abs(err[:, 1])):.3e})")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = traj[0]
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for j, ax in enumerate(axes):
        for name, err in results.items():
            ax.plot(t, err[:, j], label=name)
        ax.set_ylabel(f"joint {j + 1} error [rad]")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(f"2-link arm, minimum-jerk move in {MOVE_S} s (payload {args.payload} kg unmodelled)")
    axes[0].legend()
    axes[1].set_xlabel("t [s]")
    fig.tight_layout()
    args.plot.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.plot, dpi=110)
    print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
