#!/usr/bin/env python3
"""Generate tests/data/cia402_golden.json: CANopen / CiA 402 golden frames from an independent peer.

Every frame here is produced by the Python `canopen` library (no servoloop code involved):

* NMT, SYNC, EMCY and SDO frames are captured off a python-can *virtual* bus while a canopen
  RemoteNode (the master) talks to a canopen LocalNode (the slave) built from our EDS
  (share/eds/servoloop-sim-cia402.eds). So the SDO server answers, including the abort codes
  for a missing object / sub-index and a read-only write, are canopen's, not ours.
* PDO payloads are packed by canopen's PdoMap from the EDS mapping.
* The CiA 402 tables (statusword masks, the transition table, the path toward Operation
  Enabled) and the abort codes are canopen's own (canopen.profiles.p402, canopen.sdo.exceptions).

The C++ tests (tests/cpp/drivers/test_canopen_codec.cpp, test_cia402_codec.cpp and
tests/cpp/sim/test_simulated_cia402_sdo.cpp) decode these frames, re-encode them, and replay the
client's SDO requests against our simulated drive, expecting canopen LocalNode's exact answers.

Usage: python tests/data/cia402_gen_golden.py [--check]   (--check: fail if the file is stale)
Needs the venv's canopen and python-can (.venv/bin/python).
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import can
import canopen
from canopen.emcy import EMCY_STRUCT
from canopen.nmt import NMT_COMMANDS, NMT_STATES
from canopen.profiles.p402 import State402
from canopen.sdo.exceptions import SdoAbortedError

HERE = pathlib.Path(__file__).resolve().parent
OUT = HERE / "cia402_golden.json"
EDS = HERE.parents[1] / "share" / "eds" / "servoloop-sim-cia402.eds"
NODE = 5
CHANNEL = "servoloop-cia402-golden"


class Capture:
    """Everything sent on the virtual channel, by anyone, in order."""

    def __init__(self):
        self.bus = can.Bus(interface="virtual", channel=CHANNEL)

    def take(self, quiet_s: float = 0.05) -> list[dict]:
        frames = []
        while (msg := self.bus.recv(timeout=quiet_s)) is not None:
            if msg.arbitration_id == 0x700 + NODE:
                continue  # the LocalNode's own heartbeat (1017h = 100 ms) interleaves at random
            frames.append({"id": msg.arbitration_id, "data": bytes(msg.data).hex()})
        return frames


def sdo_cases(remote, cap: Capture) -> list[dict]:
    cases = []

    def run(name, fn, **info):
        cap.take()
        result, abort = None, None
        try:
            result = fn()
        except SdoAbortedError as e:
            abort = e.code
        case = {"name": name, "frames": cap.take(), **info}
        if isinstance(result, (bytes, bytearray)):
            case["result"] = bytes(result).hex()
        if abort is not None:
            case["abort_code"] = abort
        cases.append(case)

    sdo = remote.sdo
    run("upload_expedited_u32", lambda: sdo.upload(0x1000, 0), index=0x1000, subindex=0)
    run("upload_expedited_u16", lambda: sdo.upload(0x6072, 0), index=0x6072, subindex=0)
    run("upload_expedited_i8", lambda: sdo.upload(0x6060, 0), index=0x6060, subindex=0)
    run("download_expedited_u16", lambda: sdo.download(0x1017, 0, (250).to_bytes(2, "little")),
        index=0x1017, subindex=0)
    run("download_expedited_u32", lambda: sdo.download(0x6065, 0, (1000).to_bytes(4, "little")),
        index=0x6065, subindex=0)
    run("upload_segmented_device_name", lambda: sdo.upload(0x1008, 0), index=0x1008, subindex=0)
    label = b"joint 3, left knee"
    run("download_segmented_label", lambda: sdo.download(0x2001, 0, label), index=0x2001, subindex=0,
        value=label.hex())
    run("upload_segmented_label", lambda: sdo.upload(0x2001, 0), index=0x2001, subindex=0)
    run("abort_no_object", lambda: sdo.upload(0x1234, 0), index=0x1234, subindex=0)
    run("abort_no_subindex", lambda: sdo.upload(0x1018, 9), index=0x1018, subindex=9)
    run("abort_read_only", lambda: sdo.download(0x1000, 0, (1).to_bytes(4, "little")), index=0x1000, subindex=0)
    run("abort_length", lambda: sdo.download(0x6040, 0, (1).to_bytes(4, "little")), index=0x6040, subindex=0)
    return cases


def nmt_cases(master_net, cap: Capture) -> list[dict]:
    cases = []
    for name in ("OPERATIONAL", "STOPPED", "PRE-OPERATIONAL", "RESET", "RESET COMMUNICATION"):
        code = NMT_COMMANDS[name]
        for node in (NODE, 0):
            cap.take(0.01)
            nmt = canopen.nmt.NmtMaster(node)
            nmt.network = master_net
            nmt.send_command(code)
            cases.append({"name": name, "code": code, "node": node, "frames": cap.take(0.02)})
    return cases


def emcy_cases(local, cap: Capture) -> list[dict]:
    cases = []
    for code, register, vendor in ((0x8611, 0x21, b""), (0x8250, 0x11, b"\x01\x02\x03\x04\x05"),
                                   (0xFF00, 0x81, b"\xAA"), (0x0000, 0x00, b"")):
        cap.take(0.01)
        local.emcy.send(code, register, vendor)
        frames = cap.take(0.02)
        cases.append({"code": code, "register": register, "vendor": EMCY_STRUCT.unpack(bytes.fromhex(frames[0]["data"]))[2].hex(),
                      "frames": frames})
    return cases


def sync_cases(master_net, cap: Capture) -> list[dict]:
    cases = []
    for count in (None, 1, 240):
        cap.take(0.01)
        master_net.sync.transmit(count)
        cases.append({"counter": count, "frames": cap.take(0.02)})
    return cases


def pdo_cases(remote) -> list[dict]:
    remote.rpdo.read(from_od=True)
    remote.tpdo.read(from_od=True)
    cases = []

    def pack(kind, pdo_map, values):
        for name, v in values.items():
            pdo_map[name].raw = v
        entries = [{"index": var.index, "subindex": var.subindex, "bits": var.length} for var in pdo_map]
        cases.append({"kind": kind, "cob_id": pdo_map.predefined_cob_id, "entries": entries,
                      "values": list(values.values()), "data": bytes(pdo_map.data).hex()})

    pack("rpdo", remote.rpdo[1], {"Controlword": 0x000F, "Target position": -123456})
    pack("rpdo", remote.rpdo[1], {"Controlword": 0x0080, "Target position": 2**31 - 1})
    pack("tpdo", remote.tpdo[1], {"Statusword": 0x0237, "Position actual value": -1})
    pack("tpdo", remote.tpdo[2], {"Velocity actual value": 65536 * 3, "Torque actual value": -1500})
    return cases


def heartbeats() -> list[dict]:
    # canopen's NMT_STATES keys are the heartbeat byte; servoloop knows the four CiA 301 states.
    return [{"state": code, "name": NMT_STATES[code], "id": 0x700 + NODE, "data": f"{code:02x}"}
            for code in (0, 4, 5, 127)]


def cia402_tables() -> dict:
    return {
        "sw_mask": {name: list(mv) for name, mv in State402.SW_MASK.items()},
        "transitions": [{"from": a, "to": b, "controlword": cw} for (a, b), cw in State402.TRANSITIONTABLE.items()],
        "next_state_toward_enabled": {s: State402.next_state_indirect(s)
                                      for s in ("FAULT", "NOT READY TO SWITCH ON", "QUICK STOP ACTIVE",
                                                "SWITCH ON DISABLED", "READY TO SWITCH ON", "SWITCHED ON",
                                                "FAULT REACTION ACTIVE")},
        "operation_modes": {"csp": canopen.profiles.p402.OperationMode.CYCLIC_SYNCHRONOUS_POSITION,
                            "csv": canopen.profiles.p402.OperationMode.CYCLIC_SYNCHRONOUS_VELOCITY,
                            "cst": canopen.profiles.p402.OperationMode.CYCLIC_SYNCHRONOUS_TORQUE},
    }


def build() -> dict:
    cap = Capture()
    master = canopen.Network()
    master.connect(interface="virtual", channel=CHANNEL)
    slave = canopen.Network()
    slave.connect(interface="virtual", channel=CHANNEL)
    try:
        local = slave.create_node(NODE, str(EDS))
        remote = master.add_node(NODE, str(EDS))
        time.sleep(0.05)
        cap.take()
        doc = {
            "about": "CANopen/CiA 402 golden frames captured from the Python canopen library "
                     f"{canopen.__version__}; generated by tests/data/cia402_gen_golden.py, do not edit",
            "node_id": NODE,
            "sdo": sdo_cases(remote, cap),
            "nmt": nmt_cases(master, cap),
            "sync": sync_cases(master, cap),
            "emcy": emcy_cases(local, cap),
            "heartbeats": heartbeats(),
            "pdo": pdo_cases(remote),
            "abort_codes": sorted(SdoAbortedError.CODES),
            "cia402": cia402_tables(),
            "malformed": {"sdo": ["", "40", "4000100000000000ff", "c000000000000000", "a000000000000000"],
                          "emcy": ["", "1186", "11862100000000"], "heartbeat": ["", "0505", "03", "7e"]},
        }
    finally:
        master.disconnect()
        slave.disconnect()
        cap.bus.shutdown()
    return doc


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the JSON file is stale")
    args = parser.parse_args()
    text = json.dumps(build(), indent=1) + "\n"
    if args.check:
        if OUT.read_text() != text:
            print(f"{OUT} is stale: run {pathlib.Path(__file__).name}", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
