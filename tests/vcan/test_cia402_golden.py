"""tests/data/cia402_golden.json from Python: the file is what the canopen library produces today
(the generator's --check), and the real servoloop-sim process, asked canopen's SDO requests over
vcan, answers exactly as canopen's LocalNode did (the C++ tests check our codecs against the same file).

Uses the installed servoloop-sim, or $SERVOLOOP_SIM_BIN (skipped while it lacks protocol=cia402).
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from test_cia402_canopen import sim_binary

can = pytest.importorskip("can")
from servoloop.demo import wait_for_output  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "data"
GOLDEN = json.loads((DATA / "cia402_golden.json").read_text())


def test_golden_file_is_what_canopen_produces():
    run = subprocess.run([sys.executable, str(DATA / "cia402_gen_golden.py"), "--check"], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr


def test_servoloop_sim_answers_canopens_sdo_requests_like_canopens_local_node():
    node = GOLDEN["node_id"]
    proc = subprocess.Popen([sim_binary(), "--bus", "vcan0", "--motor", f"protocol=cia402,id={node},timeout_ms=0"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    bus = can.Bus(interface="socketcan", channel="vcan0",
                  can_filters=[{"can_id": 0x580 + node, "can_mask": 0x7FF, "extended": False}])
    try:
        wait_for_output(proc, "ready", 30)
        compared = 0
        for case in GOLDEN["sdo"]:
            ours, theirs = [], []
            for frame in case["frames"]:
                if frame["id"] == 0x580 + node:
                    theirs.append(frame["data"])
                    continue
                bus.send(can.Message(arbitration_id=frame["id"], data=bytes.fromhex(frame["data"]), is_extended_id=False))
                reply = bus.recv(timeout=2.0)
                assert reply is not None, f"{case['name']}: no answer to {frame['data']}"
                ours.append(bytes(reply.data).hex())
            assert ours == theirs, case["name"]
            compared += len(theirs)
        assert compared >= 20
    finally:
        bus.shutdown()
        proc.terminate()
        proc.communicate(timeout=20)
