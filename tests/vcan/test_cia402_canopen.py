"""The Python canopen library as an independent CANopen master against servoloop-sim serving a
CiA 402 drive (--motor protocol=cia402,...) on vcan: our EDS loads in canopen and matches the
drive's dictionary, SDO reads and writes round-trip (expedited and segmented), aborts carry the
standard codes, BaseNode402 reaches OPERATION ENABLED, and PDOs carry targets and actual values.

Uses the installed servoloop-sim, or $SERVOLOOP_SIM_BIN; skipped while that servoloop-sim does not
know protocol=cia402. Run: tools/vcan-run -- .venv/bin/python -m pytest tests/vcan/test_cia402_canopen.py
"""
from __future__ import annotations

import math
import os
import subprocess
import time
import types
from pathlib import Path

import pytest

can = pytest.importorskip("can")
canopen = pytest.importorskip("canopen")
from canopen.profiles.p402 import BaseNode402  # noqa: E402
from canopen.sdo.exceptions import SdoAbortedError  # noqa: E402

from servoloop.demo import tool_path, wait_for_output  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
EDS = str(REPO / "share" / "eds" / "servoloop-sim-cia402.eds")
NODE = 3
# No command timeout: canopen's BaseNode402 sends RPDOs only when a value changes.
SPEC = f"protocol=cia402,id={NODE},timeout_ms=0"
INCREMENTS_PER_RAD = 65536 / (2 * math.pi)  # the EDS's 608Fh with gear 6091h = 1/1


def sim_binary() -> str:
    path = os.environ.get("SERVOLOOP_SIM_BIN") or tool_path("servoloop-sim")
    usage = subprocess.run([path, "--help"], capture_output=True, text=True, timeout=30)
    if "cia402" not in usage.stdout + usage.stderr:
        pytest.skip(f"{path} does not simulate protocol=cia402 yet")
    return path


@pytest.fixture
def sim():
    proc = subprocess.Popen([sim_binary(), "--bus", "vcan0", "--motor", SPEC], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        wait_for_output(proc, "ready", 30)
        yield proc
    finally:
        proc.terminate()
        proc.communicate(timeout=20)


@pytest.fixture
def network():
    bus = can.Bus(interface="socketcan", channel="vcan0")
    # The harness's guest has no CAN_BCM module: periodic sends (SYNC) run in a thread instead.
    bus._send_periodic_internal = types.MethodType(can.BusABC._send_periodic_internal, bus)
    net = canopen.Network(bus)
    net.connect()
    yield net
    net.disconnect()


def test_eds_loads_and_describes_the_drive(sim, network):
    node = network.add_node(NODE, EDS)
    checked = 0
    for obj in node.object_dictionary.values():
        variables = [obj] if isinstance(obj, canopen.objectdictionary.ODVariable) else list(obj.values())
        for var in variables:
            data = node.sdo.upload(var.index, var.subindex)
            if var.data_type == canopen.objectdictionary.VISIBLE_STRING:
                if var.access_type == "const":
                    assert data.decode() == var.default, var.name
            else:
                assert len(data) * 8 == len(var), f"{var.index:04X}:{var.subindex:02X} length"
                if var.access_type != "ro":
                    assert var.decode_raw(data) == var.default, f"{var.index:04X}:{var.subindex:02X} {var.name}"
            checked += 1
    assert checked > 100


def test_sdo_round_trips_and_standard_aborts(sim, network):
    node = network.add_node(NODE, EDS)
    assert node.sdo[0x1000].raw == 0x00020192
    assert node.sdo[0x1008].raw == "servoloop simulated CiA 402 servo drive"  # segmented upload
    node.sdo[0x2001].raw = "left knee, joint 3 of 12"  # segmented download
    assert node.sdo[0x2001].raw == "left knee, joint 3 of 12"
    node.sdo[0x6072].raw = 1500
    assert node.sdo[0x6072].raw == 1500
    node.sdo[0x6060].raw = 9
    assert node.sdo[0x6061].raw == 9
    for call, code in ((lambda: node.sdo.upload(0x1234, 0), 0x06020000),
                       (lambda: node.sdo.upload(0x1018, 9), 0x06090011),
                       (lambda: node.sdo.download(0x6041, 0, b"\x00\x00"), 0x06010002),
                       (lambda: node.sdo.download(0x1000, 0, b"\x00\x00\x00\x00"), 0x06010002),
                       (lambda: node.sdo.download(0x6060, 0, b"\x03"), 0x06090030)):
        with pytest.raises(SdoAbortedError) as err:
            call()
        assert err.value.code == code


def test_base_node_402_reaches_operation_enabled_and_pdos_move_the_joint(sim, network):
    node = BaseNode402(NODE, EDS)
    network.add_node(node)
    node.nmt.wait_for_heartbeat(timeout=5)
    assert node.nmt.state == "PRE-OPERATIONAL"
    node.setup_402_state_machine()  # reads the PDO configuration over SDO
    node.op_mode = "CYCLIC SYNCHRONOUS POSITION"
    assert node.op_mode == "CYCLIC SYNCHRONOUS POSITION"
    network.sync.start(0.01)
    try:
        node.nmt.state = "OPERATIONAL"
        node.tpdo[1].wait_for_reception(2)
        node.state = "OPERATION ENABLED"
        assert node.state == "OPERATION ENABLED"

        target = round(0.5 * INCREMENTS_PER_RAD)
        node.rpdo[1]["Target position"].raw = target
        node.rpdo[1].transmit()
        deadline = time.monotonic() + 10
        while abs(node.tpdo_values[0x6064] - target) > 50 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert abs(node.tpdo_values[0x6064] - target) <= 50, node.tpdo_values
        assert 0x606C in node.tpdo_values and 0x6077 in node.tpdo_values  # TPDO2 arrives too

        node.state = "SWITCH ON DISABLED"
        assert node.state == "SWITCH ON DISABLED"
    finally:
        network.sync.stop()
