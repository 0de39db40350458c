#!/usr/bin/env python3
"""Generate tests/data/mit_golden.json: MIT-mode golden frames from an independent implementation.

This re-implements the reference formulas on its own (no servoloop code involved), so the C++
codec and the Python binding are checked against it byte for byte:

* float_to_uint (Ben Katz, motorcontrol math_ops.c): clamp x into [min, max] (as pack_cmd and
  the CubeMars manual's version do), then int((x - min) * ((1 << bits) - 1) / span), truncated.
  Python floats are IEEE doubles and the operation order is the same, so results are exact.
* uint_to_float: x * span / ((1 << bits) - 1) + min.
* Command (8 bytes): p16 | v12 | kp12 | kd12 | t12, big-endian nibble packing (can.c unpack_cmd).
* Reply: id8 | p16 | v12 | t12 [| temperature int8 | error u8] (can.c pack_reply, AK manual 5.3).

Model ranges are typed in from the sources listed in docs/protocols/mit.md, not imported.

Usage: python3 tests/data/gen_mit_golden.py [--check]   (--check: fail if the file is stale)
"""
from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys

OUT = pathlib.Path(__file__).with_name("mit_golden.json")

BITS = {"position": 16, "velocity": 12, "kp": 12, "kd": 12, "torque": 12}
FIELDS = ("position", "velocity", "kp", "kd", "torque")


def ak(v_max: float, t_max: float) -> dict:
    return {"p_min": -12.5, "p_max": 12.5, "v_min": -v_max, "v_max": v_max,
            "kp_min": 0.0, "kp_max": 500.0, "kd_min": 0.0, "kd_max": 5.0,
            "t_min": -t_max, "t_max": t_max}


MODELS = {
    "AK10-9": ak(50.0, 65.0),
    "AK60-6": ak(45.0, 15.0),
    "AK70-10": ak(50.0, 25.0),
    "AK80-6": ak(76.0, 12.0),
    "AK80-9": ak(50.0, 18.0),
    "AK80-64": ak(8.0, 144.0),
    "AK80-6-V1.1": ak(22.5, 12.0),
    "AK80-9-V1.1": ak(22.5, 18.0),
    "MiniCheetah": ak(65.0, 18.0),
}

RANGE_KEYS = {"position": ("p_min", "p_max"), "velocity": ("v_min", "v_max"),
              "kp": ("kp_min", "kp_max"), "kd": ("kd_min", "kd_max"), "torque": ("t_min", "t_max")}


def rng(limits: dict, field: str) -> tuple[float, float]:
    lo_key, hi_key = RANGE_KEYS[field]
    return limits[lo_key], limits[hi_key]


def float_to_uint(x: float, lo: float, hi: float, bits: int) -> int:
    x = min(max(x, lo), hi)
    return int((x - lo) * float((1 << bits) - 1) / (hi - lo))


def uint_to_float(code: int, lo: float, hi: float, bits: int) -> float:
    return code * (hi - lo) / float((1 << bits) - 1) + lo


def pack_command(c: dict) -> bytes:
    p, v, kp, kd, t = (c[f] for f in FIELDS)
    return bytes([p >> 8, p & 0xFF, v >> 4, ((v & 0xF) << 4) | (kp >> 8), kp & 0xFF,
                  kd >> 4, ((kd & 0xF) << 4) | (t >> 8), t & 0xFF])


def pack_reply(motor_id: int, p: int, v: int, t: int, status: tuple[int, int] | None) -> bytes:
    head = bytes([motor_id, p >> 8, p & 0xFF, v >> 4, ((v & 0xF) << 4) | (t >> 8), t & 0xFF])
    if status is None:
        return head
    temperature, error = status
    return head + bytes([temperature & 0xFF, error])


def command_case(model: str, name: str, values: dict) -> dict:
    limits = MODELS[model]
    codes, clamped, decoded = {}, [], {}
    for f in FIELDS:
        lo, hi = rng(limits, f)
        if values[f] < lo or values[f] > hi:
            clamped.append(f)
        codes[f] = float_to_uint(values[f], lo, hi, BITS[f])
        decoded[f] = uint_to_float(codes[f], lo, hi, BITS[f])
    return {"model": model, "name": name, "input": values, "codes": codes,
            "clamped": clamped, "bytes": pack_command(codes).hex(), "decoded": decoded}


def lsb(limits: dict, field: str) -> float:
    lo, hi = rng(limits, field)
    return (hi - lo) / ((1 << BITS[field]) - 1)


def command_inputs(limits: dict) -> list[tuple[str, dict]]:
    def at(key_index: int) -> dict:
        return {f: rng(limits, f)[key_index] for f in FIELDS}

    one_lsb_up = {f: rng(limits, f)[0] + lsb(limits, f) for f in FIELDS}
    just_below_max = {f: rng(limits, f)[1] - 0.5 * lsb(limits, f) for f in FIELDS}
    return [
        ("zero", dict.fromkeys(FIELDS, 0.0)),
        ("typical", {"position": 1.0, "velocity": -2.5, "kp": 50.0, "kd": 1.2, "torque": 0.8}),
        ("negative", {"position": -3.14159, "velocity": 4.75, "kp": 0.5, "kd": 0.05, "torque": -1.7}),
        ("all_min", at(0)),
        ("all_max", at(1)),
        ("one_lsb_above_min", one_lsb_up),
        ("half_lsb_below_max", just_below_max),
        ("clamped_high", {"position": 100.0, "velocity": 1000.0, "kp": 1e4, "kd": 99.0, "torque": 1e6}),
        ("clamped_low", {"position": -100.0, "velocity": -1000.0, "kp": -5.0, "kd": -0.1, "torque": -1e6}),
        ("mixed_clamp", {"position": 0.25, "velocity": 0.0, "kp": 600.0, "kd": 2.0, "torque": -1e3}),
    ]


def reply_cases(model: str, limits: dict) -> list[dict]:
    raw = [
        ("centre_short", 7, 0x7FFF, 0x7FF, 0x7FF, None),
        ("extremes_long", 1, 0xFFFF, 0x000, 0xFFF, (25, 0)),
        ("zeros_long", 2, 0x0000, 0xFFF, 0x000, (-10, 3)),
        ("pattern_long", 0x7F, 0x1234, 0xABC, 0x5DE, (127, 7)),
        ("pattern_short", 0xFF, 0xFEDC, 0x135, 0x9A8, None),
        ("hot_error", 3, 0x8000, 0x800, 0x801, (-128, 200)),
    ]
    cases = []
    for name, motor_id, p, v, t, status in raw:
        data = pack_reply(motor_id, p, v, t, status)
        case = {"model": model, "name": name, "bytes": data.hex(), "motor_id": motor_id,
                "codes": {"position": p, "velocity": v, "torque": t},
                "position": uint_to_float(p, *rng(limits, "position"), 16),
                "velocity": uint_to_float(v, *rng(limits, "velocity"), 12),
                "torque": uint_to_float(t, *rng(limits, "torque"), 12),
                "has_status": status is not None}
        if status is not None:
            case["temperature"], case["error_code"] = status
        cases.append(case)
    return cases


def encode_reply_cases(model: str, limits: dict) -> list[dict]:
    """Replies encoded from physical values, as the simulator sends them."""
    values = [
        ("rest", 5, 0.0, 0.0, 0.0, 30, 0, 8),
        ("moving", 1, 2.5, -7.25, 3.3, 41, 0, 8),
        ("clamped", 9, 40.0, -500.0, 1e4, 60, 1, 8),
        ("short", 4, -1.0, 1.0, -0.5, 0, 0, 6),
    ]
    cases = []
    for name, motor_id, pos, vel, tor, temperature, error, length in values:
        p = float_to_uint(pos, *rng(limits, "position"), 16)
        v = float_to_uint(vel, *rng(limits, "velocity"), 12)
        t = float_to_uint(tor, *rng(limits, "torque"), 12)
        data = pack_reply(motor_id, p, v, t, (temperature, error) if length == 8 else None)
        cases.append({"model": model, "name": name, "motor_id": motor_id, "position": pos,
                      "velocity": vel, "torque": tor, "temperature": temperature,
                      "error_code": error, "length": length, "bytes": data.hex()})
    return cases


def build() -> dict:
    commands, replies, encoded_replies = [], [], []
    for model, limits in MODELS.items():
        for name, values in command_inputs(limits):
            commands.append(command_case(model, name, values))
        replies.extend(reply_cases(model, limits))
        encoded_replies.extend(encode_reply_cases(model, limits))
    for case in commands:
        assert all(math.isfinite(x) for x in case["input"].values())
    return {
        "about": "MIT-mode golden frames; generated by tests/data/gen_mit_golden.py, do not edit",
        "models": MODELS,
        "special": {"enter_motor_mode": "fffffffffffffffc", "exit_motor_mode": "fffffffffffffffd",
                    "set_zero": "fffffffffffffffe"},
        "commands": commands,
        "replies": replies,
        "encoded_replies": encoded_replies,
        "malformed_replies": ["", "01", "0102030405", "01020304050607", "010203040506070809"],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the JSON file is stale")
    args = parser.parse_args()
    text = json.dumps(build(), indent=1, sort_keys=False) + "\n"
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
