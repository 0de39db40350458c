#!/usr/bin/env python3
"""Generate tests/data/odrive_golden.json: ODrive CANSimple (firmware 0.6) golden frames.

The bytes are packed here with Python's struct module from the layouts in docs/protocols/odrive.md
(ODrive's can_simple_messages.hpp, generated from their 0.6 DBC); no servoloop code is involved, so
the C++ codec and cantools with share/dbc/odrive-cansimple-0.6.dbc are both checked against it.

* arbitration id = node_id << 5 | cmd_id, 11-bit, classic CAN.
* little-endian: u32 '<I', f32 '<f' (IEEE 754 single, rounded to nearest from the input double).
* Set_Input_Pos: f32 position, then Vel_FF and Torque_FF as int16 = value / 0.001 rounded half
  away from zero and saturated to [-32768, 32767] (the f32-rounded value times 1000 in double).
* Heartbeat (0.6): u32 Axis_Error | u8 Axis_State | u8 Procedure_Result | bit 48 Trajectory_Done.
* Clear_Errors and Reboot carry one byte (Identify, Action), Estop none; requests are RTR, DLC 8.

"values" are the DBC physical values (raw * factor, as cantools decodes them); "input" is what
the encoder is given. "peer_same" marks the messages whose layout 0.5 shares (the peer DBC must
decode them identically).

Usage: python3 tests/data/gen_odrive_golden.py [--check]   (--check: fail if the file is stale)
"""
from __future__ import annotations

import argparse
import json
import math
import pathlib
import struct
import sys

OUT = pathlib.Path(__file__).with_name("odrive_golden.json")

CMD = {
    "Get_Version": 0x00, "Heartbeat": 0x01, "Estop": 0x02, "Get_Error": 0x03, "Set_Axis_State": 0x07,
    "Get_Encoder_Estimates": 0x09, "Set_Controller_Mode": 0x0B, "Set_Input_Pos": 0x0C,
    "Set_Input_Vel": 0x0D, "Set_Input_Torque": 0x0E, "Set_Limits": 0x0F, "Get_Iq": 0x14,
    "Get_Temperature": 0x15, "Reboot": 0x16, "Get_Bus_Voltage_Current": 0x17, "Clear_Errors": 0x18,
    "Set_Absolute_Position": 0x19, "Set_Pos_Gain": 0x1A, "Set_Vel_Gains": 0x1B, "Get_Torques": 0x1C,
    "Get_Powers": 0x1D,
}
# Layouts that firmware 0.5 shares with 0.6 (shared/peers/README.md).
PEER_SAME = {"Set_Input_Pos", "Set_Input_Vel", "Set_Input_Torque", "Set_Axis_State",
             "Set_Controller_Mode", "Set_Limits", "Get_Encoder_Estimates"}

# message -> ordered (signal, kind); kinds: f32, u32, u8, i16ms (int16 x 0.001), bit
LAYOUT = {
    "Get_Version": [(s, "u8") for s in ("Protocol_Version", "Hw_Version_Major", "Hw_Version_Minor",
                                        "Hw_Version_Variant", "Fw_Version_Major", "Fw_Version_Minor",
                                        "Fw_Version_Revision", "Fw_Version_Unreleased")],
    "Heartbeat": [("Axis_Error", "u32"), ("Axis_State", "u8"), ("Procedure_Result", "u8"),
                  ("Trajectory_Done_Flag", "bit")],
    "Estop": [],
    "Get_Error": [("Active_Errors", "u32"), ("Disarm_Reason", "u32")],
    "Set_Axis_State": [("Axis_Requested_State", "u32")],
    "Get_Encoder_Estimates": [("Pos_Estimate", "f32"), ("Vel_Estimate", "f32")],
    "Set_Controller_Mode": [("Control_Mode", "u32"), ("Input_Mode", "u32")],
    "Set_Input_Pos": [("Input_Pos", "f32"), ("Vel_FF", "i16ms"), ("Torque_FF", "i16ms")],
    "Set_Input_Vel": [("Input_Vel", "f32"), ("Input_Torque_FF", "f32")],
    "Set_Input_Torque": [("Input_Torque", "f32")],
    "Set_Limits": [("Velocity_Limit", "f32"), ("Current_Limit", "f32")],
    "Get_Iq": [("Iq_Setpoint", "f32"), ("Iq_Measured", "f32")],
    "Get_Temperature": [("FET_Temperature", "f32"), ("Motor_Temperature", "f32")],
    "Reboot": [("Action", "u8")],
    "Get_Bus_Voltage_Current": [("Bus_Voltage", "f32"), ("Bus_Current", "f32")],
    "Clear_Errors": [("Identify", "u8")],
    "Set_Absolute_Position": [("Position", "f32")],
    "Set_Pos_Gain": [("Pos_Gain", "f32")],
    "Set_Vel_Gains": [("Vel_Gain", "f32"), ("Vel_Integrator_Gain", "f32")],
    "Get_Torques": [("Torque_Target", "f32"), ("Torque_Estimate", "f32")],
    "Get_Powers": [("Electrical_Power", "f32"), ("Mechanical_Power", "f32")],
}
# Messages shorter than 8 bytes on the wire.
LENGTH = {"Estop": 0, "Reboot": 1, "Clear_Errors": 1}


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def i16_code(x: float) -> int:
    v = f32(x) * 1000.0
    if math.isnan(v):
        return 0
    if v >= 32767.0:
        return 32767
    if v <= -32768.0:
        return -32768
    return int(math.floor(abs(v) + 0.5)) * (1 if v >= 0 else -1)


def pack(message: str, inputs: dict) -> tuple[bytes, dict]:
    """Bytes and DBC physical values of one message."""
    out = bytearray()
    values = {}
    for signal, kind in LAYOUT[message]:
        x = inputs[signal]
        if kind == "f32":
            out += struct.pack("<f", x)
            values[signal] = f32(x)
        elif kind == "u32":
            out += struct.pack("<I", x)
            values[signal] = x
        elif kind == "u8":
            out += struct.pack("<B", x)
            values[signal] = x
        elif kind == "bit":
            out += struct.pack("<B", 1 if x else 0)
            values[signal] = 1 if x else 0
        elif kind == "i16ms":
            code = i16_code(x)
            out += struct.pack("<h", code)
            values[signal] = code * 0.001
    length = LENGTH.get(message, 8)
    out = bytes(out).ljust(8, b"\0")[:length]
    return out, values


def case(name: str, message: str, node: int, inputs: dict) -> dict:
    data, values = pack(message, inputs)
    return {"name": name, "message": message, "node_id": node, "id": node << 5 | CMD[message],
            "rtr": False, "len": len(data), "bytes": data.hex(), "input": inputs, "values": values,
            "peer_same": message in PEER_SAME}


def request(name: str, message: str, node: int) -> dict:
    return {"name": name, "message": message, "node_id": node, "id": node << 5 | CMD[message],
            "rtr": True, "len": 8, "bytes": "", "input": {}, "values": {}, "peer_same": False}


def cases() -> list[dict]:
    return [
        case("axis_state_closed_loop", "Set_Axis_State", 0, {"Axis_Requested_State": 8}),
        case("axis_state_idle_node5", "Set_Axis_State", 5, {"Axis_Requested_State": 1}),
        case("controller_mode_torque", "Set_Controller_Mode", 1, {"Control_Mode": 1, "Input_Mode": 1}),
        case("controller_mode_position_node62", "Set_Controller_Mode", 62, {"Control_Mode": 3, "Input_Mode": 1}),
        case("input_pos", "Set_Input_Pos", 3, {"Input_Pos": 1.25, "Vel_FF": 0.5, "Torque_FF": -0.125}),
        case("input_pos_rounding", "Set_Input_Pos", 3, {"Input_Pos": -0.1, "Vel_FF": 1.2344, "Torque_FF": -0.0026}),
        case("input_pos_saturated", "Set_Input_Pos", 3, {"Input_Pos": 100.0, "Vel_FF": 40.0, "Torque_FF": -50.0}),
        case("input_vel", "Set_Input_Vel", 2, {"Input_Vel": 3.5, "Input_Torque_FF": 0.25}),
        case("input_torque", "Set_Input_Torque", 2, {"Input_Torque": -0.75}),
        case("input_torque_inexact", "Set_Input_Torque", 7, {"Input_Torque": 0.1}),
        case("limits", "Set_Limits", 4, {"Velocity_Limit": 10.0, "Current_Limit": 20.0}),
        case("encoder_estimates", "Get_Encoder_Estimates", 3, {"Pos_Estimate": 12.345, "Vel_Estimate": -0.5}),
        case("encoder_estimates_node0", "Get_Encoder_Estimates", 0, {"Pos_Estimate": -3.0, "Vel_Estimate": 7.25}),
        case("heartbeat_closed_loop", "Heartbeat", 3,
             {"Axis_Error": 0, "Axis_State": 8, "Procedure_Result": 0, "Trajectory_Done_Flag": True}),
        case("heartbeat_watchdog", "Heartbeat", 3,
             {"Axis_Error": 0x01000000, "Axis_State": 1, "Procedure_Result": 0, "Trajectory_Done_Flag": False}),
        case("heartbeat_estop_disarmed", "Heartbeat", 9,
             {"Axis_Error": 0x02001000, "Axis_State": 1, "Procedure_Result": 3, "Trajectory_Done_Flag": True}),
        case("get_error", "Get_Error", 3, {"Active_Errors": 0x00001000, "Disarm_Reason": 0x02000000}),
        case("clear_errors", "Clear_Errors", 3, {"Identify": 0}),
        case("clear_errors_identify", "Clear_Errors", 3, {"Identify": 1}),
        case("estop", "Estop", 3, {}),
        case("reboot", "Reboot", 3, {"Action": 0}),
        case("torques", "Get_Torques", 3, {"Torque_Target": 0.5, "Torque_Estimate": 0.48}),
        case("temperature", "Get_Temperature", 3, {"FET_Temperature": 45.5, "Motor_Temperature": 30.25}),
        case("bus_voltage_current", "Get_Bus_Voltage_Current", 3, {"Bus_Voltage": 24.0, "Bus_Current": 1.5}),
        case("iq", "Get_Iq", 3, {"Iq_Setpoint": 2.0, "Iq_Measured": 1.9}),
        case("pos_gain", "Set_Pos_Gain", 3, {"Pos_Gain": 20.0}),
        case("vel_gains", "Set_Vel_Gains", 3, {"Vel_Gain": 0.1667, "Vel_Integrator_Gain": 0.3333}),
        case("absolute_position", "Set_Absolute_Position", 3, {"Position": 0.0}),
        case("powers", "Get_Powers", 3, {"Electrical_Power": 12.0, "Mechanical_Power": 11.5}),
        case("version", "Get_Version", 3,
             {"Protocol_Version": 2, "Hw_Version_Major": 4, "Hw_Version_Minor": 4, "Hw_Version_Variant": 58,
              "Fw_Version_Major": 0, "Fw_Version_Minor": 6, "Fw_Version_Revision": 10,
              "Fw_Version_Unreleased": 0}),
        request("request_encoder_estimates", "Get_Encoder_Estimates", 3),
        request("request_heartbeat", "Heartbeat", 3),
        request("request_error", "Get_Error", 3),
        request("request_torques", "Get_Torques", 3),
        request("request_bus_voltage_current", "Get_Bus_Voltage_Current", 63),
    ]


def document() -> str:
    doc = {"about": "ODrive CANSimple 0.6 golden frames; generated by tests/data/gen_odrive_golden.py, do not edit",
           "frames": cases()}
    return json.dumps(doc, indent=1) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="fail if the file on disk differs")
    args = ap.parse_args()
    text = document()
    if args.check:
        if not OUT.exists() or OUT.read_text() != text:
            print(f"{OUT} is stale: run {pathlib.Path(__file__).name}", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text)
    print(f"wrote {OUT} ({len(cases())} frames)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
