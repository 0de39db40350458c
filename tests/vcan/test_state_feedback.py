"""A state-feedback (LQR) controller with an alpha-beta velocity observer in front of it, designed
by servoloopd from the config at load time, holding the simulated motor over real vcan."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

control = pytest.importorskip("control")

# The simulated joint (SIM_MOTOR): rotor 1e-3 + load 1e-2 kg m^2, viscous 0.05 N m s/rad.
INERTIA, DAMPING = 0.011, 0.05


def lqr_config(base: str, observer: str) -> str:
    """The demo config with its PID table replaced by an LQR design and an observer."""
    controller = f"""[joints.j1.controller]
type = "lqr"
a = [[0.0, 1.0], [0.0, {-DAMPING / INERTIA!r}]]
b = [[0.0], [{1.0 / INERTIA!r}]]
q = [400.0, 1.0]
r = [1.0]

[joints.j1.observer]
{observer}
"""
    return re.sub(r"\[joints\.j1\.controller\].*", controller, base, flags=re.S)


@pytest.mark.parametrize("observer", ['type = "alpha_beta"\naccel_std = 500.0', 'type = "kalman"\naccel_std = 500.0'])
def test_lqr_with_an_observer_reaches_the_setpoint(rig, observer):
    rig.start_sim()
    config = rig.write_config()
    config.write_text(lqr_config(config.read_text(), observer))
    rig.start_daemon_with(config)
    with rig.client() as c:
        c.set_setpoint("j1", 0.5)
    status = rig.wait_status(lambda s: abs(s["joints"][0]["position"] - 0.5) < 0.02 and
                             abs(s["joints"][0]["velocity"]) < 0.1, timeout=20, what="the joint at 0.5 rad")
    # Slow near the setpoint is not yet at rest (a loaded guest stretches the approach): the band
    # below is the one the joint comes to rest in, so look again once it has had time to settle.
    time.sleep(1.0)
    status = rig.status()
    assert status["fault"] is None
    # The torque the loop commands at rest is K (x_ref - x) with the gain python-control designs:
    # Coulomb friction (0.05 N m) holds the joint off the setpoint by at most 0.05 / K[0].
    k, _, _ = control.lqr(np.array([[0, 1], [0, -DAMPING / INERTIA]]), np.array([[0], [1 / INERTIA]]),
                          np.diag([400.0, 1.0]), np.array([[1.0]]))
    assert abs(status["joints"][0]["position"] - 0.5) <= 0.05 / k[0, 0] + 0.01
    rig.terminate(rig.daemon)
