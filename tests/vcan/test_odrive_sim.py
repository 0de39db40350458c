"""servoloop-sim's ODrive axis on real SocketCAN (vcan), driven by python-can with frames that
cantools encodes and decodes with share/dbc/odrive-cansimple-0.6.dbc; candump (can-utils)
records the session, and the host frames it saw must be the golden bytes of
tests/data/odrive_golden.json (re-addressed to our node).

Run: tools/vcan-run -- .venv/bin/python -m pytest tests/vcan/test_odrive_sim.py
($SERVOLOOP_SIM picks a servoloop-sim other than the installed one.)
"""
from __future__ import annotations

import json
import os
import subprocess
import time

import pytest

from servoloop.demo import tool_path, wait_for_output

from conftest import DATA, REPO

can = pytest.importorskip("can")
cantools = pytest.importorskip("cantools")

NODE = 3
DB = cantools.database.load_file(str(REPO / "share" / "dbc" / "odrive-cansimple-0.6.dbc"))
GOLDEN = {f["name"]: f for f in json.loads((DATA / "odrive_golden.json").read_text())["frames"]}
MOTOR = (f"protocol=odrive,id={NODE},gear=2,inertia=1e-4,load_inertia=1e-3,viscous=0,coulomb=0,"
         "encoder_ms=5,heartbeat_ms=50,watchdog_ms=200,current_limit=50,vel_limit=20")
WATCHDOG = 0x01000000


def sim_path() -> str:
    return os.environ.get("SERVOLOOP_SIM") or tool_path("servoloop-sim")


def golden_to_node(name: str) -> can.Message:
    g = GOLDEN[name]
    return can.Message(arbitration_id=NODE << 5 | (g["id"] & 0x1F), data=bytes.fromhex(g["bytes"]),
                       is_extended_id=False, is_remote_frame=g["rtr"], dlc=g["len"])


def decode(msg: can.Message) -> tuple[str, dict] | None:
    if msg.is_extended_id or msg.arbitration_id >> 5 != NODE or msg.is_remote_frame:
        return None
    m = DB.get_message_by_frame_id(msg.arbitration_id & 0x1F)
    return m.name, m.decode(bytes(msg.data), decode_choices=False)


@pytest.fixture
def odrive_sim():
    sim = sim_path()
    if "odrive:" not in subprocess.run([sim, "--help"], capture_output=True, text=True).stdout:
        pytest.skip(f"{sim} does not simulate protocol=odrive yet")
    proc = subprocess.Popen([sim, "--bus", "vcan0", "--motor", MOTOR], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        wait_for_output(proc, "ready", 30)
        yield proc
    finally:
        proc.terminate()
        proc.communicate(timeout=20)


@pytest.fixture
def candump(tmp_path):
    log = tmp_path / "candump.log"
    with log.open("w") as out:
        proc = subprocess.Popen(["candump", "-L", "vcan0"], stdout=out, stderr=subprocess.STDOUT)
    time.sleep(0.3)
    yield log
    if proc.poll() is None:
        proc.terminate()
        proc.wait(timeout=10)


def pump(bus, seconds: float, command: can.Message | None, period: float = 0.01) -> list[tuple[str, dict]]:
    """Send command every period (if any) for seconds; return every decoded frame from our node."""
    seen = []
    end = time.monotonic() + seconds
    next_send = 0.0
    while time.monotonic() < end:
        now = time.monotonic()
        if command is not None and now >= next_send:
            bus.send(command)
            next_send = now + period
        msg = bus.recv(timeout=period / 2)
        if msg is not None and (d := decode(msg)) is not None:
            seen.append(d)
    return seen


def heartbeats(seen):
    return [v for name, v in seen if name == "Heartbeat"]


def estimates(seen):
    return [v for name, v in seen if name == "Get_Encoder_Estimates"]


def test_closed_loop_torque_cyclic_feedback_watchdog_and_candump(odrive_sim, candump):
    torque = golden_to_node("input_torque")  # -0.75 N m at the motor
    with can.Bus(interface="socketcan", channel="vcan0") as bus:
        idle = pump(bus, 0.3, None)
        assert heartbeats(idle) and heartbeats(idle)[-1]["Axis_State"] == 1  # IDLE
        for name in ("clear_errors", "controller_mode_torque", "axis_state_closed_loop"):
            bus.send(golden_to_node(name))
        armed = pump(bus, 1.0, torque)
        hb = heartbeats(armed)
        assert hb and hb[-1]["Axis_State"] == 8 and hb[-1]["Axis_Error"] == 0, hb[-3:]
        est = estimates(armed)
        # encoder_ms=5 and heartbeat_ms=50 over 1 s; generous bounds (the guest's clock is slow).
        assert len(est) > 50, len(est)
        assert 5 <= len(hb) <= 30, len(hb)
        vel = [e["Vel_Estimate"] for e in est]
        assert vel[-1] < -1.0, vel[-5:]  # negative torque: spinning backwards
        assert all(b <= a + 1e-6 for a, b in zip(vel[len(vel) // 2:], vel[len(vel) // 2 + 1:]))

        bus.send(golden_to_node("request_torques"))
        answered = pump(bus, 0.3, None)
        torques = [v for name, v in answered if name == "Get_Torques"]
        assert torques, "no reply to the Get_Torques request"

        stopped = pump(bus, 1.0, None)  # commands stop: the 200 ms watchdog trips
        last = heartbeats(stopped)[-1]
        assert last["Axis_State"] == 1 and last["Axis_Error"] & WATCHDOG, last
    time.sleep(0.2)

    lines = candump.read_text().split("\n")
    frames = []
    for line in lines:
        parts = line.split()
        if len(parts) == 3 and "#" in parts[2]:
            ident, data = parts[2].split("#", 1)
            frames.append((int(ident, 16), data.lower()))
    for name in ("clear_errors", "controller_mode_torque", "axis_state_closed_loop", "input_torque"):
        want = golden_to_node(name)
        assert (want.arbitration_id, bytes(want.data).hex()) in frames, name
    # the remote request: candump -L writes "R" and, with newer can-utils, the DLC
    assert any(i == NODE << 5 | 0x1C and d.startswith("r") for i, d in frames)
    # The closed-loop heartbeat on the wire is byte for byte the golden one.
    assert (NODE << 5 | 0x01, GOLDEN["heartbeat_closed_loop"]["bytes"]) in frames
