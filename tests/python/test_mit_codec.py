"""MIT codec checked by independent peers.

* cantools decodes frames with tests/data/mit_ak80_6.dbc (big-endian signals, factor = span /
  (2^bits - 1), offset = min): the golden frames of gen_mit_golden.py, and frames our binding
  encodes. Values must agree to within one LSB.
* The golden JSON (an independent Python implementation of the reference formulas) is replayed
  through the binding byte for byte.
"""
from __future__ import annotations

import json
import math
import pathlib
import random
import subprocess
import sys

import pytest

cantools = pytest.importorskip("cantools")

DATA = pathlib.Path(__file__).resolve().parents[1] / "data"
GOLDEN = json.loads((DATA / "mit_golden.json").read_text())
DB = cantools.database.load_file(str(DATA / "mit_ak80_6.dbc"))
COMMAND = DB.get_message_by_name("MitCommand")
REPLY = DB.get_message_by_name("MitReply")
AK80_6 = GOLDEN["models"]["AK80-6"]
BITS = {"Position": 16, "Velocity": 12, "Kp": 12, "Kd": 12, "Torque": 12}
RANGES = {"Position": ("p_min", "p_max"), "Velocity": ("v_min", "v_max"), "Kp": ("kp_min", "kp_max"),
          "Kd": ("kd_min", "kd_max"), "Torque": ("t_min", "t_max")}
GOLDEN_KEY = {"Position": "position", "Velocity": "velocity", "Kp": "kp", "Kd": "kd", "Torque": "torque"}


def lsb(signal: str) -> float:
    lo, hi = (AK80_6[k] for k in RANGES[signal])
    return (hi - lo) / ((1 << BITS[signal]) - 1)


@pytest.fixture(scope="module")
def core():
    return pytest.importorskip("servoloop._core", reason="servoloop._core not built")


def ak80_6_cases(section: str) -> list[dict]:
    return [c for c in GOLDEN[section] if c["model"] == "AK80-6"]


def test_golden_file_is_up_to_date():
    result = subprocess.run([sys.executable, str(DATA / "gen_mit_golden.py"), "--check"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_dbc_matches_the_golden_table():
    for signal, (lo_key, hi_key) in RANGES.items():
        sig = COMMAND.get_signal_by_name(signal)
        assert sig.offset == pytest.approx(AK80_6[lo_key], abs=1e-12)
        assert sig.scale == pytest.approx(lsb(signal), rel=1e-12)


@pytest.mark.parametrize("case", ak80_6_cases("commands"), ids=lambda c: c["name"])
def test_cantools_decodes_golden_commands(case):
    decoded = COMMAND.decode(bytes.fromhex(case["bytes"]), decode_choices=False)
    for signal, key in GOLDEN_KEY.items():
        assert decoded[signal] == pytest.approx(case["decoded"][key], abs=1e-9), signal
        lo, hi = (AK80_6[k] for k in RANGES[signal])
        clamped = min(max(case["input"][key], lo), hi)
        assert clamped - lsb(signal) * (1 + 1e-9) < decoded[signal] <= clamped + 1e-9, signal


@pytest.mark.parametrize("case", [c for c in ak80_6_cases("replies") if c["has_status"]], ids=lambda c: c["name"])
def test_cantools_decodes_golden_replies(case):
    decoded = REPLY.decode(bytes.fromhex(case["bytes"]), decode_choices=False)
    assert decoded["MotorId"] == case["motor_id"]
    assert decoded["Position"] == pytest.approx(case["position"], abs=1e-9)
    assert decoded["Velocity"] == pytest.approx(case["velocity"], abs=1e-9)
    assert decoded["Torque"] == pytest.approx(case["torque"], abs=1e-9)
    assert decoded["Temperature"] == case["temperature"]
    assert decoded["ErrorCode"] == case["error_code"]


def test_binding_commands_decode_with_cantools_to_within_one_lsb(core):
    rng = random.Random(7)
    for _ in range(2000):
        values = {s: rng.uniform(*(AK80_6[k] for k in RANGES[s])) for s in RANGES}
        data = core.mit_encode_command("AK80-6", 1, values["Position"], values["Velocity"], values["Kp"],
                                       values["Kd"], values["Torque"])
        decoded = COMMAND.decode(data, decode_choices=False)
        for signal, value in values.items():
            # Truncation: the wire value is at most one LSB below the command, never above.
            assert value - lsb(signal) * (1 + 1e-9) < decoded[signal] <= value + 1e-9, signal


def test_cantools_encoded_commands_decode_through_the_binding(core):
    rng = random.Random(11)
    for _ in range(500):
        values = {s: rng.uniform(*(AK80_6[k] for k in RANGES[s])) for s in RANGES}
        data = COMMAND.encode(values)  # cantools rounds to the nearest code
        decoded = core.mit_decode_command("AK80-6", data)
        for signal, value in values.items():
            assert decoded[GOLDEN_KEY[signal]] == pytest.approx(value, abs=lsb(signal) * 0.5 + 1e-9), signal


def test_binding_replies_decode_like_cantools(core):
    rng = random.Random(3)
    for _ in range(500):
        raw = bytes([rng.randrange(256) for _ in range(8)])
        ours = core.mit_decode_reply("AK80-6", raw)
        theirs = REPLY.decode(raw, decode_choices=False)
        assert ours["motor_id"] == theirs["MotorId"]
        for key, signal in (("position", "Position"), ("velocity", "Velocity"), ("torque", "Torque")):
            assert ours[key] == pytest.approx(theirs[signal], abs=1e-9)
        assert ours["temperature"] == theirs["Temperature"]
        assert ours["error_code"] == theirs["ErrorCode"]


def test_non_finite_commands_are_zero_torque_on_the_wire(core):
    for args in ((math.nan, 0, 100, 1, 5), (0, 0, 100, 1, math.inf), (0, 0, math.nan, 1, 5)):
        decoded = COMMAND.decode(core.mit_encode_command("AK80-6", 1, *args), decode_choices=False)
        assert decoded["Kp"] == 0 and decoded["Kd"] == 0
        assert abs(decoded["Torque"]) <= lsb("Torque") / 2 + 1e-12


def test_golden_commands_through_the_binding(core):
    for c in GOLDEN["commands"]:
        i = c["input"]
        data = core.mit_encode_command(c["model"], 1, i["position"], i["velocity"], i["kp"], i["kd"], i["torque"])
        assert data.hex() == c["bytes"], (c["model"], c["name"])
        decoded = core.mit_decode_command(c["model"], data)
        for key, value in c["decoded"].items():
            assert decoded[key] == pytest.approx(value, abs=1e-12), (c["model"], c["name"], key)


def test_golden_replies_through_the_binding(core):
    for c in GOLDEN["replies"]:
        r = core.mit_decode_reply(c["model"], bytes.fromhex(c["bytes"]))
        assert r["motor_id"] == c["motor_id"]
        for key in ("position", "velocity", "torque"):
            assert r[key] == pytest.approx(c[key], abs=1e-12), (c["model"], c["name"], key)
        assert r["has_status"] == c["has_status"]
        assert r["temperature"] == c.get("temperature")
        assert r["error_code"] == c.get("error_code")
    for c in GOLDEN["encoded_replies"]:
        data = core.mit_encode_reply(c["model"], c["motor_id"], c["position"], c["velocity"], c["torque"],
                                     temperature=c["temperature"], error_code=c["error_code"], length=c["length"])
        assert data.hex() == c["bytes"], (c["model"], c["name"])
    for hex_data in GOLDEN["malformed_replies"]:
        assert core.mit_decode_reply("AK80-6", bytes.fromhex(hex_data)) is None


def test_special_frames_and_models(core):
    assert core.mit_enter_frame().hex() == GOLDEN["special"]["enter_motor_mode"]
    assert core.mit_exit_frame().hex() == GOLDEN["special"]["exit_motor_mode"]
    assert core.mit_zero_frame().hex() == GOLDEN["special"]["set_zero"]
    assert core.mit_decode_command("AK80-6", core.mit_zero_frame()) is None
    assert core.mit_known_models() == list(GOLDEN["models"])
    for name, limits in GOLDEN["models"].items():
        assert core.mit_model_limits(name) == limits
    with pytest.raises(core.ConfigError, match="AK80-64"):
        core.mit_model_limits("AK99")
    with pytest.raises(core.ConfigError, match="node id"):
        core.mit_encode_command("AK80-6", 0, 0, 0, 0, 0, 0)
