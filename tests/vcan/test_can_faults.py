"""Bus faults against a running servoloopd on vcan: python-can sends real CAN error frames
(CAN_ERR_FLAG ids with linux/can/error.h payloads), and the interface is taken down mid-run.
What the daemon then puts on the wire is decoded by cantools from the DBC, not by our codec.
Run through the harness: `tools/vcan-run -- python -m pytest tests/vcan/test_can_faults.py`."""

from __future__ import annotations

import subprocess
import time

import pytest

from conftest import DATA

from servoloop import client

# linux/can/error.h
CAN_ERR_CRTL = 0x004
CAN_ERR_BUSOFF = 0x040
CAN_ERR_RESTARTED = 0x100
CAN_ERR_CNT = 0x200
CAN_ERR_CRTL_TX_PASSIVE = 0x20
ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
SPECIAL = {bytes([0xFF] * 7 + [x]) for x in (0xFC, 0xFD, 0xFE)}


def _error_frame(can, classes: int, data: bytes = bytes(8)):
    return can.Message(arbitration_id=classes, is_error_frame=True, is_extended_id=False, data=data)


def _drain(bus) -> None:
    while bus.recv(timeout=0) is not None:
        pass


def _wire_frames(bus, count: int, timeout: float = 5.0) -> list[bytes]:
    """The next `count` data frames the daemon sends to node 1."""
    out: list[bytes] = []
    deadline = time.monotonic() + timeout
    while len(out) < count and time.monotonic() < deadline:
        msg = bus.recv(timeout=0.5)
        if msg is not None and not msg.is_error_frame and msg.arbitration_id == 1 and msg.dlc == 8:
            out.append(bytes(msg.data))
    return out


def _assert_zero_torque(db, frames: list[bytes]) -> None:
    commands = [f for f in frames if f not in SPECIAL]
    assert commands, frames
    for data in commands:
        d = db.decode_message("MitCommand", data)
        assert abs(d["Torque"]) <= 12.0 * 2 / 4095 + 1e-9, d  # zero within one 12-bit LSB
        assert d["Kp"] == pytest.approx(0.0, abs=1e-9) and d["Kd"] == pytest.approx(0.0, abs=1e-9)


def test_error_frames_latch_bus_off_stop_torque_and_recover_after_restart_and_reset(rig, python_can_bus):
    can = pytest.importorskip("can")
    cantools = pytest.importorskip("cantools")
    db = cantools.database.load_file(str(DATA / "mit_ak80_6.dbc"))
    rig.start_sim()
    rig.start_daemon()
    with rig.client() as c:
        c.set_setpoint("j1", 0.8)
    time.sleep(0.3)
    bus_name = rig.status()["buses"][0]["name"]

    # Error passive (TEC 130): reported, not a fault.
    python_can_bus.send(_error_frame(can, CAN_ERR_CRTL | CAN_ERR_CNT, bytes([0, CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 130, 0])))
    status = rig.wait_status(lambda s: s["buses"][0]["state"] == "passive", timeout=10, what="error passive")
    assert status["buses"][0]["tx_error_count"] == 130
    assert status["fault"] is None and status["state"] == "running"

    # Bus-off: fault latched, zero torque on the wire.
    python_can_bus.set_filters([{"can_id": 1, "can_mask": 0x7FF, "extended": False}])
    python_can_bus.send(_error_frame(can, CAN_ERR_BUSOFF))
    status = rig.wait_status(lambda s: s["fault"] is not None, timeout=10, what="a latched fault")
    assert status["fault"]["reason"] == "bus_off"
    assert status["fault"]["bus"] == bus_name
    assert status["fault"]["joint"] is None
    assert status["state"] == "fault"
    assert status["buses"][0]["state"] == "bus_off"
    assert status["joints"][0]["command"] == 0.0
    _drain(python_can_bus)
    _assert_zero_torque(db, _wire_frames(python_can_bus, 5))

    # A reset fails while the controller is bus-off, and says why (the bus, and before it the
    # joint when the guest's scheduling lets its feedback age a cycle in the reset's window).
    with rig.client() as c, pytest.raises(
            client.DaemonError, match=rf"reset failed: (j1 \(mit node 1\): no feedback for \d+ cycles; )?"
                                      rf"bus {bus_name}: bus_off; the fault stays \(bus_off\)"):
        c.reset()
    assert rig.status()["fault"]["reason"] == "bus_off"

    # The controller restarts: the drive is marked for re-initialisation; the reset then clears
    # the fault and the daemon re-sends the enable frame (MIT: enter motor mode).
    python_can_bus.send(_error_frame(can, CAN_ERR_RESTARTED))
    status = rig.wait_status(lambda s: s["buses"][0]["state"] == "ok", timeout=10, what="restarted")
    assert status["buses"][0]["reinit_pending"] is True
    assert status["buses"][0]["restart_count"] == 1
    _drain(python_can_bus)
    with rig.client() as c:
        c.reset()
    status = rig.wait_status(lambda s: s["fault"] is None, timeout=10, what="the fault reset")
    assert status["state"] == "running"
    frames = _wire_frames(python_can_bus, 50)
    assert ENTER_MOTOR_MODE in frames, "encode_enable re-sent after the reset"
    status = rig.status()
    assert status["buses"][0]["reinits"] == 1 and status["buses"][0]["reinit_pending"] is False
    assert rig.daemon.poll() is None


def test_interface_down_mid_run_is_bus_down_and_the_daemon_survives(rig):
    rig.start_sim()
    rig.start_daemon()
    with rig.client() as c:
        c.set_setpoint("j1", 0.5)
    time.sleep(0.3)
    try:
        subprocess.run(["ip", "link", "set", rig.iface, "down"], check=True)
        status = rig.wait_status(lambda s: s["fault"] is not None, timeout=10, what="a latched fault")
        assert status["fault"]["reason"] == "bus_down"
        assert status["buses"][0]["state"] == "down"
        assert status["joints"][0]["command"] == 0.0
        # The loop keeps cycling (nothing blocks on the dead interface) and keeps serving.
        first = rig.status()["cycle"]
        time.sleep(0.5)
        later = rig.status()
        assert later["cycle"] > first + 100, (first, later["cycle"])
        assert later["fault"]["reason"] == "bus_down"
        assert rig.daemon.poll() is None
    finally:
        subprocess.run(["ip", "link", "set", rig.iface, "up"], check=True)
    assert rig.daemon.poll() is None
    out = rig.terminate(rig.daemon)
    assert rig.daemon.returncode == 0, out
