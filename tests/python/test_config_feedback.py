"""State-feedback controllers in the daemon config: the gains servoloopd designs when it loads a
file (lqr, place) against python-control computing them from the same model, on a joint and on
a coupled group of two joints."""

from __future__ import annotations

import numpy as np
import pytest

from servoloop import _core

control = pytest.importorskip("control")

HEAD = """
[buses.can0]
interface = "vcan0"
[joints.shoulder]
bus = "can0"
protocol = "mit"
node_id = 1
model = "AK80-6"
torque_limit = 5.0
[joints.elbow]
bus = "can0"
protocol = "mit"
node_id = 2
model = "AK80-6"
torque_limit = 3.0
"""


def toml_matrix(m) -> str:
    return "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in np.atleast_2d(m)) + "]"


def joint_model(inertia: float, damping: float):
    return np.array([[0.0, 1.0], [0.0, -damping / inertia]]), np.array([[0.0], [1.0 / inertia]])


def coupled_arm():
    """Two joints with a coupled inertia matrix (a planar arm linearized at rest): x = [q1 q2 qd1 qd2]."""
    m = np.array([[0.05, 0.01], [0.01, 0.02]])
    d = np.diag([0.05, 0.03])
    minv = np.linalg.inv(m)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 2)), -minv @ d]])
    b = np.vstack([np.zeros((2, 2)), minv])
    return a, b


def gain_of(text: str, where: str) -> np.ndarray:
    config = _core.parse_config(HEAD + text).to_dict()
    node = config
    for key in where.split("."):
        node = node[key]
    return np.array(node["controller"]["gain"])


def test_joint_lqr_gain_is_python_controls():
    a, b = joint_model(0.011, 0.05)
    q, r = np.diag([400.0, 1.0]), np.array([[0.5]])
    text = f"""
[joints.elbow.controller]
type = "pid"
kp = 1
[joints.shoulder.controller]
type = "lqr"
a = {toml_matrix(a)}
b = {toml_matrix(b)}
q = [400, 1]
r = [[0.5]]
"""
    k_ours = gain_of(text, "joints.shoulder")
    k_peer, _, _ = control.lqr(a, b, q, r)
    np.testing.assert_allclose(k_ours, k_peer, rtol=1e-10)


def test_group_lqr_gain_is_python_controls_and_stabilizes_the_coupled_arm():
    a, b = coupled_arm()
    q = np.diag([100.0, 100.0, 1.0, 1.0])
    r = np.diag([1.0, 2.0])
    text = f"""
[groups.arm]
joints = ["shoulder", "elbow"]
[groups.arm.controller]
type = "lqr"
a = {toml_matrix(a)}
b = {toml_matrix(b)}
q = {toml_matrix(q)}
r = [1, 2]
"""
    k_ours = gain_of(text, "groups.arm")
    k_peer, _, e_peer = control.lqr(a, b, q, r)
    np.testing.assert_allclose(k_ours, k_peer, rtol=1e-9, atol=1e-12)
    assert np.all(np.linalg.eigvals(a - b @ k_ours).real < 0)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(a - b @ k_ours)), np.sort_complex(e_peer),
                               rtol=1e-8)


def test_group_place_puts_the_poles_where_asked():
    a, b = coupled_arm()
    poles = [-20.0, -25.0, -30.0, -35.0]
    text = f"""
[groups.arm]
joints = ["shoulder", "elbow"]
[groups.arm.controller]
type = "place"
a = {toml_matrix(a)}
b = {toml_matrix(b)}
poles = {poles}
"""
    k_ours = gain_of(text, "groups.arm")
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(a - b @ k_ours).real), sorted(poles), rtol=1e-8)
    # python-control's place (SciPy's KNV0 / YT) finds a gain with the same closed-loop poles.
    k_peer = control.place(a, b, poles)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(a - b @ k_peer).real), sorted(poles), rtol=1e-8)


def test_an_unstabilizable_model_is_a_config_error_naming_the_mode():
    text = """
[joints.elbow.controller]
type = "pid"
kp = 1
[joints.shoulder.controller]
type = "lqr"
a = [[2, 0], [0, -1]]
b = [[0], [1]]
q = [1, 1]
r = [1]
"""
    with pytest.raises(_core.ConfigError, match=r"lqr design failed.*2"):
        _core.parse_config(HEAD + text)
