"""The read-only attributes of a parsed config (PidConfig, TrajectoryConfig, ObserverConfig,
StateFeedbackConfig, GroupConfig, ...) say what to_dict() says, on a file with an observer, an
lqr joint, a PID with every option and a group with a placed-pole controller."""

from __future__ import annotations

import gc
import math
from pathlib import Path

import numpy as np
import pytest

from servoloop import _core

ARM_A = [[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, -1.2, 0.4], [0, 0, 0.6, -1.8]]
ARM_B = [[0, 0], [0, 0], [24, -12], [-12, 60]]

TEXT = f"""
[buses.can0]
interface = "vcan0"
max_load_percent = 110  # four MIT joints at 1 kHz take 108 % of 1 Mbit/s at worst: simulation only

[joints.shoulder]
bus = "can0"
protocol = "mit"
node_id = 1
model = "AK80-6"
torque_limit = 5.0
[joints.shoulder.controller]
type = "lqr"
a = [[0.0, 1.0], [0.0, -4.5]]
b = [[0.0], [90.0]]
q = [400, 1]
r = [[0.5]]
[joints.shoulder.observer]
type = "alpha_beta"
accel_std = 500.0
resolution = 0.0002
[joints.shoulder.trajectory]
max_velocity = 2.0
max_acceleration = 10.0
max_jerk = 100.0

[joints.wrist]
bus = "can0"
protocol = "mit"
node_id = 2
model = "AK80-6"
torque_limit = 2.0
[joints.wrist.controller]
type = "pid"
kp = 8
kd = 0.2
derivative = "moving_average"
derivative_window = 5
torque_rate_limit = 400.0
deadband = 0.001
continuous = true
[joints.wrist.observer]
type = "kalman"
accel_std = 200.0

[joints.elbow]
bus = "can0"
protocol = "mit"
node_id = 3
model = "AK80-6"
torque_limit = 3.0
[joints.hand]
bus = "can0"
protocol = "mit"
node_id = 4
model = "AK80-6"
torque_limit = 1.0

[groups.arm]
joints = ["hand", "elbow"]
[groups.arm.controller]
type = "place"
a = {ARM_A}
b = {ARM_B}
poles = [[-20, 5], [-20, -5], -30, -35]
"""


@pytest.fixture(scope="module")
def config():
    return _core.parse_config(TEXT, "attrs.toml")


@pytest.fixture(scope="module")
def doc(config):
    return config.to_dict()


def joint(config, name):
    found = config.find_joint(name)
    assert found is not None, name
    return found


def test_pid_attributes_are_to_dicts_including_the_new_options(config, doc):
    pid = joint(config, "wrist").controller.pid
    want = doc["joints"]["wrist"]["controller"]
    for key in ("kp", "ki", "kd", "tf", "derivative", "anti_windup", "tt", "b", "c", "derivative_window",
                "deadband", "continuous"):
        assert getattr(pid, key) == want[key], key
    assert (pid.derivative, pid.derivative_window, pid.continuous) == ("moving_average", 5, True)
    assert pid.torque_rate_limit == want["torque_rate_limit"] == 400.0
    assert pid.integral_limit == math.inf and want["integral_limit"] is None  # JSON has no inf
    # A PID joint has no state-feedback law and no group.
    assert joint(config, "wrist").controller.state_feedback is None
    assert joint(config, "wrist").group is None and doc["joints"]["wrist"]["group"] is None


def test_loop_bus_and_drive_attributes(config, doc):
    assert config.loop.tx_blocked_cycles == doc["loop"]["tx_blocked_cycles"]
    assert [b.sync for b in config.buses] == [b["sync"] for b in doc["buses"].values()]
    for j in config.joints:
        want = doc["joints"][j.name]["drive"]
        assert {k: getattr(j.drive, k) for k in want} == want, j.name


def test_trajectory_and_observer_attributes(config, doc):
    shoulder, wrist = joint(config, "shoulder"), joint(config, "wrist")
    traj = doc["joints"]["shoulder"]["trajectory"]
    assert {k: getattr(shoulder.trajectory, k) for k in traj} == traj
    assert wrist.trajectory is None and doc["joints"]["wrist"]["trajectory"] is None
    for j in (shoulder, wrist):
        want = doc["joints"][j.name]["observer"]
        assert {k: getattr(j.observer, k) for k in want} == want
    assert (shoulder.observer.type, wrist.observer.type) == ("alpha_beta", "kalman")
    assert shoulder.observer.resolution == 0.0002
    assert joint(config, "elbow").observer is None


def test_lqr_joint_exposes_its_model_weights_and_designed_gain(config, doc):
    sf = joint(config, "shoulder").controller.state_feedback
    want = doc["joints"]["shoulder"]["controller"]
    assert joint(config, "shoulder").controller.type == want["type"] == "lqr"
    for key in ("gain", "a", "b", "q", "r"):
        value = getattr(sf, key)
        assert isinstance(value, np.ndarray) and value.dtype == np.float64, key
        np.testing.assert_array_equal(value, np.array(want[key]), err_msg=key)
        assert not value.flags.writeable, key
    np.testing.assert_array_equal(sf.q, np.diag([400.0, 1.0]))  # the diagonal form, expanded
    assert sf.poles is None and "poles" not in want


def test_lqr_gain_attribute_is_python_controls_design_of_the_model_attributes(config):
    control = pytest.importorskip("control")
    sf = joint(config, "shoulder").controller.state_feedback
    k_peer, _, _ = control.lqr(sf.a, sf.b, sf.q, sf.r)
    np.testing.assert_allclose(sf.gain, k_peer, rtol=1e-10)


def test_group_attributes_and_complex_poles(config, doc):
    assert [g.name for g in config.groups] == list(doc["groups"]) == ["arm"]
    arm = config.groups[0]
    want = doc["groups"]["arm"]
    assert arm.joints == want["joints"] == ["hand", "elbow"]
    assert arm.indices == [[j.name for j in config.joints].index(n) for n in arm.joints] == [3, 2]
    for name in arm.joints:
        assert joint(config, name).group == doc["joints"][name]["group"] == "arm"
        assert doc["joints"][name]["controller"] is None
    assert arm.controller.type == want["controller"]["type"] == "place"
    sf = arm.controller.state_feedback
    np.testing.assert_array_equal(sf.gain, np.array(want["controller"]["gain"]))
    np.testing.assert_array_equal(sf.a, np.array(ARM_A, dtype=float))
    np.testing.assert_array_equal(sf.b, np.array(ARM_B, dtype=float))
    assert sf.q is None and sf.r is None
    assert sf.poles == [complex(-20, 5), complex(-20, -5), -30 + 0j, -35 + 0j]
    as_dict = [complex(*p) if isinstance(p, list) else complex(p) for p in want["controller"]["poles"]]
    assert sf.poles == as_dict
    # The designed gain places exactly those poles (numpy's eigenvalues as the check).
    closed = np.linalg.eigvals(sf.a - sf.b @ sf.gain)
    np.testing.assert_allclose(np.sort_complex(closed), np.sort_complex(np.array(sf.poles)), rtol=1e-9)


def test_given_gain_has_no_model():
    text = TEXT.replace('type = "place"', 'type = "state_feedback"\ngain = [[1, 2, 3, 4], [5, 6, 7, 8]]')
    text = text[:text.index("a = [[0, 0, 1")]  # drop a, b, poles of the group
    sf = _core.parse_config(text).groups[0].controller.state_feedback
    np.testing.assert_array_equal(sf.gain, [[1, 2, 3, 4], [5, 6, 7, 8]])
    assert (sf.a, sf.b, sf.q, sf.r, sf.poles) == (None, None, None, None, None)


def test_arrays_outlive_the_config_they_came_from():
    gain = _core.parse_config(TEXT).groups[0].controller.state_feedback.gain
    gc.collect()
    expected = _core.parse_config(TEXT).to_dict()["groups"]["arm"]["controller"]["gain"]
    np.testing.assert_array_equal(gain, np.array(expected))


def test_attributes_are_read_only(config):
    with pytest.raises(AttributeError):
        joint(config, "wrist").controller.pid.deadband = 1.0
    with pytest.raises(AttributeError):
        config.groups[0].joints = []
    with pytest.raises(AttributeError):
        joint(config, "shoulder").observer.alpha = 0.5


REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "state_feedback.toml"


def test_example_gains_are_the_closed_form_and_python_controls():
    control = pytest.importorskip("control")
    config = _core.load_config(EXAMPLE)
    assert not config.warnings
    shoulder = config.find_joint("shoulder").controller.state_feedback
    # For x' = [[0, 1], [0, -c/J]] x + [0, 1/J] tau the LQR position gain is sqrt(q_1 / r).
    assert shoulder.gain[0, 0] == pytest.approx(math.sqrt(400.0 / 1.0), rel=1e-12)
    arm = config.groups[0].controller.state_feedback
    k_peer, _, _ = control.lqr(arm.a, arm.b, arm.q, arm.r)
    np.testing.assert_allclose(arm.gain, k_peer, rtol=1e-9, atol=1e-12)
    # The model is the one its comment derives from M and D.
    m, d = np.array([[0.03, 0.01], [0.01, 0.02]]), np.diag([0.05, 0.03])
    np.testing.assert_allclose(arm.a[2:, 2:], -np.linalg.solve(m, d), rtol=1e-12)
    np.testing.assert_allclose(arm.b[2:, :], np.linalg.inv(m), rtol=1e-12)


def test_the_snippet_in_docs_config_md_is_part_of_the_example():
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    doc = (REPO / "docs" / "config.md").read_text()
    section = doc[doc.index("## Observers and state feedback"):]
    snippet = section[section.index("```toml\n") + len("```toml\n"):section.index("```\n", section.index("```toml"))]

    def contains(whole, part):
        if isinstance(part, dict):
            return isinstance(whole, dict) and all(k in whole and contains(whole[k], v) for k, v in part.items())
        return whole == part

    assert contains(tomllib.loads(EXAMPLE.read_text()), tomllib.loads(snippet))


def public_attributes(obj) -> set[str]:
    return {n for n in dir(obj) if not n.startswith("_") and not callable(getattr(obj, n))}


def test_described_classes_have_exactly_the_schema_keys_as_attributes(config, doc):
    # Each of these classes is bound from its struct's describe() (bindings/bind_daemon.cpp):
    # its attributes are the table's keys, no more, no fewer, with to_dict()'s values.
    keys: dict[str, list[str]] = {}
    for k in _core.config_schema():
        table, _, key = k["path"].rpartition(".")
        keys.setdefault(table, []).append(key)
    shoulder, wrist = joint(config, "shoulder"), joint(config, "wrist")
    cases = [
        (config.loop, "loop", doc["loop"], set()),
        (config.telemetry, "telemetry", doc["telemetry"], set()),
        (config.buses[0], "buses.<name>", doc["buses"]["can0"], {"name"}),
        (wrist.controller.pid, "joints.<name>.controller", doc["joints"]["wrist"]["controller"], set()),
        (wrist.drive, "joints.<name>.drive", doc["joints"]["wrist"]["drive"], set()),
        (wrist.observer, "joints.<name>.observer", doc["joints"]["wrist"]["observer"], set()),
        (shoulder.trajectory, "joints.<name>.trajectory", doc["joints"]["shoulder"]["trajectory"], set()),
    ]
    for obj, table, want, extra in cases:
        schema = set(keys[table]) - {"type"} if table.endswith("controller") else set(keys[table])
        assert public_attributes(obj) - extra == schema, table
        for key in schema:
            value = getattr(obj, key)
            expected = want[key]
            if expected is None:  # JSON has no inf; an unset path is None in both
                assert value is None or value == math.inf, (table, key)
            else:
                assert value == expected, (table, key)
