"""The walking skeleton end to end on real SocketCAN: simulator and daemon as separate processes."""

from __future__ import annotations

import csv
import json
import os
import signal
import stat
import time

import pytest

from conftest import DATA


def test_joint_reaches_its_setpoint(rig):
    rig.start_sim()
    rig.start_daemon()
    assert stat.S_IMODE(os.stat(rig.socket).st_mode) == 0o660, "control socket mode (socket.mode default)"
    with rig.client() as c:
        c.set_setpoint("j1", 1.0)
    status = rig.wait_status(lambda s: abs(s["joints"][0]["position"] - 1.0) < 0.01 and
                             abs(s["joints"][0]["velocity"]) < 0.05, timeout=20, what="the joint at 1.0 rad")
    assert status["state"] == "running" and status["fault"] is None
    assert status["counters"]["rx_frames"] > 100 and status["counters"]["tx_frames"] > 100
    assert status["timing"]["wake_latency"]["count"] > 0
    rig.terminate(rig.daemon)
    rows = list(csv.DictReader(rig.csv.open()))
    assert len(rows) > 100, "the daemon wrote its telemetry"
    assert float(rows[-1]["j1.setpoint"]) == pytest.approx(1.0)


def test_killing_the_simulator_trips_the_feedback_timeout_damps_then_disables(rig, python_can_bus):
    cantools = pytest.importorskip("cantools")
    db = cantools.database.load_file(str(DATA / "mit_ak80_6.dbc"))
    rig.start_sim()
    rig.start_daemon(feedback_timeout_ms=50)
    with rig.client() as c:
        c.set_setpoint("j1", 0.8)  # torque is being commanded when the drive goes silent
    time.sleep(0.3)
    rig.sim.send_signal(signal.SIGKILL)
    rig.sim.wait()
    status = rig.wait_status(lambda s: s["fault"] is not None, timeout=10, what="a latched fault")
    fault = status["fault"]
    assert fault["reason"] == "feedback_timeout"
    assert fault["joint"] == "j1"
    assert fault["value"] == 50, "latched after exactly feedback_timeout_ms (50 cycles at 1 kHz) silent cycles"
    assert status["state"] == "fault"
    assert status["joints"][0]["command"] == 0.0, "no host torque: the drive's own kd damps"
    # What goes on the wire now, decoded by cantools from the DBC (not by our codec):
    python_can_bus.set_filters([{"can_id": 1, "can_mask": 0x7FF, "extended": False}])
    while python_can_bus.recv(timeout=0) is not None:  # frames queued before the fault
        pass
    deadline = time.monotonic() + 5
    decoded = []
    while len(decoded) < 5 and time.monotonic() < deadline:
        msg = python_can_bus.recv(timeout=1.0)
        if msg is not None and msg.arbitration_id == 1 and msg.dlc == 8 and bytes(msg.data) not in _special_frames():
            decoded.append(db.decode_message("MitCommand", bytes(msg.data)))
    assert len(decoded) == 5
    # The damp reaction: zero torque and position gain, the drive's own damping at the default
    # 10 torque_limit / velocity_limit = 10 * 6 / 30 = 2 N m s/rad (12-bit field over 0..5).
    for d in decoded:
        assert abs(d["Torque"]) <= 12.0 * 2 / 4095 + 1e-9, d  # zero within one LSB of the 12-bit field
        assert d["Kp"] == pytest.approx(0.0, abs=1e-9) and d["Kd"] == pytest.approx(2.0, abs=5.0 / 4095), d
    # No feedback, so the joint cannot be seen at rest: disabled after fault.disable_ms (500 ms).
    deadline = time.monotonic() + 10
    exit_frame = bytes([0xFF] * 7 + [0xFD])
    while time.monotonic() < deadline:
        msg = python_can_bus.recv(timeout=1.0)
        if msg is not None and msg.arbitration_id == 1 and bytes(msg.data) == exit_frame:
            break
    else:
        pytest.fail("no exit-motor-mode frame after disable_ms")
    status = rig.status()
    assert status["fault"]["reason"] == "feedback_timeout", "the fault stays latched"
    assert status["joints"][0]["drive"]["disabled"] is True


def _special_frames() -> set[bytes]:
    return {bytes([0xFF] * 7 + [x]) for x in (0xFC, 0xFD, 0xFE)}


def test_sigterm_leaves_the_simulated_drive_disabled(rig):
    rig.start_sim()
    rig.start_daemon()
    time.sleep(0.3)
    out = rig.terminate(rig.daemon, signal.SIGTERM)
    assert rig.daemon.returncode == 0, out
    assert "drives disabled" in out
    time.sleep(0.2)
    rig.sim.send_signal(signal.SIGUSR1)  # the simulator writes its state file
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and not rig.sim_state.exists():
        time.sleep(0.05)
    state = json.loads(rig.sim_state.read_text())
    motors = state["motors"] if "motors" in state else state
    assert all(not m["enabled"] for m in motors), state


def test_daemon_fails_clearly_when_no_drive_answers(rig):
    # No simulator on the bus: enabling times out, the daemon names the joint and exits non-zero.
    config = rig.write_config()
    import subprocess

    from servoloop.demo import tool_path

    proc = subprocess.run([tool_path("servoloopd"), "--config", str(config), "--enable-timeout-ms", "500"],
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 3
    assert "j1" in proc.stderr and "node 1" in proc.stderr, proc.stderr
