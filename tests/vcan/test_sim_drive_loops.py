"""servoloop-sim's drive loops against published clients, with every drive key at its default:
python canopen's BaseNode402 runs the simulated CiA 402 drive in cyclic synchronous velocity and
reads back the commanded velocity (its velocity loop is PI, so no steady-state error), and an
ODrive CANSimple client built from ODrive's DBC (cantools + python-can) sets closed loop control,
velocity and position mode, and reads the commanded velocity and position in its encoder estimates
(the firmware's cascade at the firmware's defaults).

Asserts steady-state averages, not timing (the harness's guest has slow syscalls).
Run: tools/vcan-run --count 2 --timeout 800 -- .venv/bin/python -m pytest -q tests/vcan/test_sim_drive_loops.py
"""
from __future__ import annotations

import contextlib
import math
import subprocess
import time

import pytest

from servoloop.demo import wait_for_output

can = pytest.importorskip("can")
canopen = pytest.importorskip("canopen")
cantools = pytest.importorskip("cantools")
from canopen.profiles.p402 import BaseNode402  # noqa: E402

from test_cia402_canopen import EDS, network, sim_binary  # noqa: E402,F401  (network: a fixture)
from test_odrive_sim import DB, estimates, heartbeats, pump, sim_path  # noqa: E402

NODE = 3  # the node id both imported helpers address
INCREMENTS_PER_REV = 65536  # the EDS's 608Fh with gear 6091h = 1/1


@contextlib.contextmanager
def running_sim(binary: str, motor: str):
    """servoloop-sim on vcan0 with one --motor, until the block ends."""
    proc = subprocess.Popen([binary, "--bus", "vcan0", "--motor", motor], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        wait_for_output(proc, "ready", 30)
        yield proc
    finally:
        proc.terminate()
        proc.communicate(timeout=20)


def mean_of(read, seconds: float, period: float = 0.02) -> float:
    """Mean of read() sampled every period for seconds."""
    samples = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        samples.append(read())
        time.sleep(period)
    return sum(samples) / len(samples)


def test_canopen_base_node_402_holds_one_rev_per_second_in_csv(network):  # noqa: F811
    # No command timeout: BaseNode402 sends an RPDO only when a value changes.
    with running_sim(sim_binary(), f"protocol=cia402,id={NODE},timeout_ms=0"):
        node = BaseNode402(NODE, EDS)
        network.add_node(node)
        node.nmt.wait_for_heartbeat(timeout=5)
        # RPDO2 carries the target velocity 60FFh, latched at each SYNC (configured by canopen).
        node.rpdo.read()
        node.rpdo[2].clear()
        node.rpdo[2].add_variable(0x60FF)
        node.rpdo[2].trans_type = 1
        node.rpdo[2].enabled = True
        node.rpdo[2].save()
        node.setup_402_state_machine()
        node.op_mode = "CYCLIC SYNCHRONOUS VELOCITY"
        assert node.op_mode == "CYCLIC SYNCHRONOUS VELOCITY"
        network.sync.start(0.01)
        try:
            node.nmt.state = "OPERATIONAL"
            node.tpdo[2].wait_for_reception(5)
            node.state = "OPERATION ENABLED"
            assert node.state == "OPERATION ENABLED"
            node.rpdo[2]["Target velocity"].raw = INCREMENTS_PER_REV  # 1 rev/s
            node.rpdo[2].transmit()
            time.sleep(3.0)  # the loop settles in about 0.2 s of simulated time
            via_tpdo = mean_of(lambda: node.tpdo_values[0x606C], 2.0)
            via_sdo = mean_of(lambda: node.sdo[0x606C].raw, 1.0, period=0.05)
            assert via_tpdo == pytest.approx(INCREMENTS_PER_REV, rel=0.005), via_tpdo
            assert via_sdo == pytest.approx(INCREMENTS_PER_REV, rel=0.005), via_sdo
            node.state = "SWITCH ON DISABLED"
        finally:
            network.sync.stop()


def odrive_frame(name: str, **signals) -> can.Message:
    """A CANSimple frame for our node, encoded by ODrive's DBC."""
    m = DB.get_message_by_name(name)
    return can.Message(arbitration_id=NODE << 5 | m.frame_id, data=m.encode(signals), is_extended_id=False)


def mean_estimate(bus, signal: str, seconds: float) -> float:
    values = [e[signal] for e in estimates(pump(bus, seconds, None))]
    assert values, f"no Get_Encoder_Estimates in {seconds} s"
    return sum(values) / len(values)


def test_odrive_client_from_the_dbc_reaches_velocity_and_position_commands():
    # Every ODrive key at its default (firmware controller and motor defaults, watchdog off),
    # estimates every 10 ms.
    with running_sim(sim_path(), f"protocol=odrive,id={NODE}"), can.Bus(interface="socketcan", channel="vcan0") as bus:
        bus.send(odrive_frame("Clear_Errors", Identify=0))
        bus.send(odrive_frame("Set_Controller_Mode", Control_Mode=2, Input_Mode=1))  # velocity, passthrough
        bus.send(odrive_frame("Set_Axis_State", Axis_Requested_State=8))  # CLOSED_LOOP_CONTROL
        bus.send(odrive_frame("Set_Input_Vel", Input_Vel=1.5, Input_Torque_FF=0.0))
        settled = pump(bus, 3.0, None)
        hb = heartbeats(settled)
        assert hb and hb[-1]["Axis_State"] == 8 and hb[-1]["Axis_Error"] == 0, hb[-3:]
        vel = mean_estimate(bus, "Vel_Estimate", 2.0)
        assert vel == pytest.approx(1.5, rel=0.01), vel

        # vel_limit (2 turn/s) holds a 3 turn/s command, below the overspeed tolerance (2.4).
        bus.send(odrive_frame("Set_Input_Vel", Input_Vel=3.0, Input_Torque_FF=0.0))
        pump(bus, 3.0, None)
        vel = mean_estimate(bus, "Vel_Estimate", 2.0)
        assert vel == pytest.approx(2.0, rel=0.01), vel

        # Position mode: 5 turns beyond where the axis stands now.
        bus.send(odrive_frame("Set_Input_Vel", Input_Vel=0.0, Input_Torque_FF=0.0))
        pump(bus, 2.0, None)
        here = mean_estimate(bus, "Pos_Estimate", 0.3)
        target = math.floor(here) + 5.0
        bus.send(odrive_frame("Set_Controller_Mode", Control_Mode=3, Input_Mode=1))
        bus.send(odrive_frame("Set_Input_Pos", Input_Pos=target, Vel_FF=0.0, Torque_FF=0.0))
        pump(bus, 6.0, None)
        pos = mean_estimate(bus, "Pos_Estimate", 1.0)
        assert pos == pytest.approx(target, abs=2e-3), (pos, target)
        last = heartbeats(pump(bus, 0.3, None))[-1]
        assert last["Axis_State"] == 8 and last["Axis_Error"] == 0, last
