"""Our C++ CANopen master (SdoClient, setup_cia402_node, Cia402Drive on SocketCanBus) against an
independent slave: the Python canopen library's LocalNode with CiA 402 glue
(tests/vcan/cia402_local_drive.py), on vcan. The C++ side is the gtest
Cia402SocketCan.* in the drivers test binary (tests/cpp/drivers/test_cia402_socketcan.cpp);
found at $SERVOLOOP_TEST_DRIVERS, else build/py/tests/cpp/test_drivers.

Run: tools/vcan-run -- .venv/bin/python -m pytest tests/vcan/test_cia402_local_node.py
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from cia402_local_drive import Cia402LocalDrive

REPO = Path(__file__).resolve().parents[2]
EDS = REPO / "share" / "eds" / "servoloop-sim-cia402.eds"
NODE = 7
TARGET_ENTRY = {"csp": 0x607A0020, "csv": 0x60FF0020, "cst": 0x60710010}
MODE_NUMBER = {"csp": 8, "csv": 9, "cst": 10}


def drivers_binary() -> Path:
    path = Path(os.environ.get("SERVOLOOP_TEST_DRIVERS", REPO / "build" / "py" / "tests" / "cpp" / "test_drivers"))
    if not path.exists():
        pytest.skip(f"{path} not built (set SERVOLOOP_TEST_DRIVERS to a test_drivers binary)")
    return path


@pytest.mark.parametrize("mode", ["csp", "csv", "cst"])
def test_our_master_configures_canopen_local_node_and_enables_it(mode):
    binary = drivers_binary()
    drive = Cia402LocalDrive("vcan0", NODE, str(EDS))
    try:
        env = dict(os.environ, SERVOLOOP_CIA402_PEER=f"vcan0:{NODE}:{mode}")
        run = subprocess.run([str(binary), "--gtest_filter=Cia402SocketCan.*"], env=env, capture_output=True,
                             text=True, timeout=120)
        assert run.returncode == 0, run.stdout + run.stderr
        assert "[  PASSED  ] 1 test" in run.stdout and "SKIPPED" not in run.stdout, run.stdout
        # What canopen's LocalNode holds is what our master configured over SDO.
        assert drive.get(0x1017) == 100
        assert drive.get(0x1400, 1) == 0x200 + NODE and drive.get(0x1400, 2) == 1
        assert [drive.get(0x1600, k) for k in range(3)] == [2, 0x60400010, TARGET_ENTRY[mode]]
        assert drive.get(0x1800, 1) == 0x180 + NODE and drive.get(0x1800, 2) == 1
        assert [drive.get(0x1A00, k) for k in range(3)] == [2, 0x60410010, 0x60640020]
        assert [drive.get(0x1A01, k) for k in range(3)] == [2, 0x606C0020, 0x60770010]
        assert drive.get(0x6060) == MODE_NUMBER[mode]
        assert drive.node.nmt.state == "OPERATIONAL"
        # It went the whole way, by the profile's steps, and back to disabled.
        seen = drive.states_seen
        assert seen[:4] == ["SWITCH ON DISABLED", "READY TO SWITCH ON", "SWITCHED ON", "OPERATION ENABLED"], seen
        assert drive.state == "SWITCH ON DISABLED", seen
        assert drive.syncs > 40 and drive.rpdos > 40
    finally:
        drive.close()
