"""`servoloop check FILE` prints each bus's planned load as `servoloopd --check` does, then the
config's warnings on stderr; `--json` carries the plans and warnings. The real CLI and daemon run
as subprocesses on configs written from examples/one_joint.toml; the figures are checked against
the bindings (Config.bus_plans) and against frame lengths computed here from ISO 11898-1
(docs/can.md "Bus load")."""

from __future__ import annotations

import json
import math
import re
import subprocess
from pathlib import Path

import pytest

from servoloop import _core
from servoloop.demo import tool_path

REPO = Path(__file__).resolve().parents[2]
ONE_JOINT = (REPO / "examples" / "one_joint.toml").read_text()

# A second MIT joint on can0 and an ODrive and a CiA 402 joint on a second, slower bus (with its
# SYNC, its heartbeat and per-second frames).
MIXED = ONE_JOINT + """
[buses.can1]
interface = "vcan1"
bitrate = 800000

[joints.elbow]
bus = "can0"
protocol = "mit"
node_id = 2
model = "AK80-6"
torque_limit = 5.0
[joints.elbow.controller]
type = "pid"
kp = 20.0
"""
for _name, _protocol, _node in (("odrive3", "odrive", 3), ("cia5", "cia402", 5)):
    MIXED += f"""
[joints.{_name}]
bus = "can1"
protocol = "{_protocol}"
node_id = {_node}
torque_limit = 6.0
[joints.{_name}.controller]
type = "pid"
kp = 25.0
"""

HEADER = re.compile(r"^bus (\S+) at (\d+) kbit/s, (\S+) Hz: (\d+\.\d) % of the bus \(worst case (\d+\.\d) %\)$")


def run(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(list(argv), capture_output=True, text=True, timeout=60)


def check(*args: str) -> subprocess.CompletedProcess:
    return run(tool_path("servoloop"), "check", *args)


def variant(text: str, rate_hz: float | None = None, bitrate: int | None = None, max_load: float | None = None) -> str:
    """one_joint.toml-based text with [loop] rate_hz, [buses.can0] bitrate / max_load_percent set."""
    for key, value in (("rate_hz", rate_hz), ("bitrate", bitrate), ("max_load_percent", max_load)):
        if value is not None:
            text, n = re.subn(rf"^{key} = \S+", f"{key} = {value}", text, count=1, flags=re.M)
            assert n == 1, key
    return text


def write(tmp_path: Path, text: str, name: str = "servoloop.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def classic_bits(n: int, extended: bool = False) -> tuple[int, int]:
    """(nominal, worst) bits of a classic data frame with n bytes, interframe space included:
    the stuffed region SOF..CRC is 34 + 8n (54 + 8n extended); at worst one stuff bit per four
    bits after the first; then CRC delimiter, ACK slot and delimiter, EOF and IFS (1 + 12)."""
    stuffed = (54 if extended else 34) + 8 * n
    return stuffed + 13, stuffed + (stuffed - 1) // 4 + 13


def table_of(proc: subprocess.CompletedProcess) -> list[str]:
    """The lines after the first ('... valid ...') line of a check's stdout."""
    return proc.stdout.splitlines()[1:]


def warnings_of(stderr: str, prefix: str) -> list[str]:
    return [line[len(prefix):] for line in stderr.splitlines() if line.startswith(prefix)]


CONFIGS = {
    "one_joint": ONE_JOINT,
    "state_feedback": (REPO / "examples" / "state_feedback.toml").read_text(),
    "mixed": MIXED,
    "fast": variant(ONE_JOINT, rate_hz=2500, bitrate=500000, max_load=150),
}


@pytest.fixture(params=sorted(CONFIGS))
def config_path(request, tmp_path) -> Path:
    return write(tmp_path, CONFIGS[request.param], f"{request.param}.toml")


def test_table_lists_every_bus_and_joint_with_the_bindings_figures(config_path):
    proc = check(str(config_path))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[0].startswith(f"{config_path}: valid; ")
    cfg = _core.load_config(config_path)
    plans = cfg.bus_plans()
    assert [p["bus"] for p in plans] == [b.name for b in cfg.buses]
    assert sorted(j for p in plans for j in p["joints"]) == sorted(j.name for j in cfg.joints)
    lines = table_of(proc)
    assert lines == cfg.bus_plan_table().splitlines()
    headers = [m.groups() for m in map(HEADER.match, lines) if m]
    assert len(headers) == len(plans), lines
    for (bus, kbit, rate, nominal, worst), plan in zip(headers, plans):
        assert bus == plan["bus"] and int(kbit) == plan["bitrate"] // 1000
        assert float(rate) == cfg.loop.rate_hz
        assert nominal == f"{100 * plan['load_nominal']:.1f}" and worst == f"{100 * plan['load_worst']:.1f}"
    body = "\n".join(lines)
    for plan in plans:
        for joint in plan["joints"]:
            assert f"\n  {joint}: " in body, (joint, body)
        for frame in plan["frames"]:
            assert f"  {frame['what']} " in body


@pytest.mark.parametrize("rate_hz, bitrate", [(1000, 1000000), (2000, 500000), (250, 125000)])
def test_mit_joint_load_matches_the_frame_bits_computed_by_hand(tmp_path, rate_hz, bitrate):
    # MIT: an 8-byte command and, per cycle, the drive's reply; the daemon accepts the 6-byte
    # (Mini Cheetah) and 8-byte (CubeMars AK) replies and plans the longer (docs/protocols/mit.md).
    command, reply = classic_bits(8), classic_bits(8)
    assert command == (111, 135) and classic_bits(6) == (95, 115)  # docs/can.md's table
    nominal_s = (command[0] + reply[0]) / bitrate
    worst_s = (command[1] + reply[1]) / bitrate
    path = write(tmp_path, variant(ONE_JOINT, rate_hz=rate_hz, bitrate=bitrate, max_load=1000))

    (plan,) = _core.load_config(path).bus_plans()
    assert plan["bitrate"] == plan["data_bitrate"] == bitrate and plan["max_load_percent"] == 1000
    assert plan["joints"] == ["shoulder"]
    assert [(f["what"], f["len"], f["extended"], f["fd"]) for f in plan["frames"]] == [
        ("shoulder: MIT command", 8, False, False), ("shoulder: MIT reply", 8, False, False)]
    for f, bits in zip(plan["frames"], (command, reply)):
        assert (f["per_cycle"], f["per_second"]) == (1.0, 0.0)
        assert f["bits_nominal"] == {"nominal": bits[0], "data": 0}
        assert f["bits_worst"] == {"nominal": bits[1], "data": 0}
    assert plan["cycle_time_nominal_s"] == pytest.approx(nominal_s, rel=1e-12)
    assert plan["cycle_time_worst_s"] == pytest.approx(worst_s, rel=1e-12)
    assert plan["load_nominal"] == pytest.approx(nominal_s * rate_hz, rel=1e-12)
    assert plan["load_worst"] == pytest.approx(worst_s * rate_hz, rel=1e-12)

    proc = check(str(path))
    assert proc.returncode == 0, proc.stderr
    assert table_of(proc) == [
        f"bus can0 at {bitrate // 1000} kbit/s, {rate_hz} Hz: {100 * nominal_s * rate_hz:.1f} % of the bus "
        f"(worst case {100 * worst_s * rate_hz:.1f} %)",
        f"  {'shoulder: MIT command':<40}  8 bytes    1.000 per cycle  {1e6 * command[1] / bitrate:6.1f} us worst",
        f"  {'shoulder: MIT reply':<40}  8 bytes    1.000 per cycle  {1e6 * reply[1] / bitrate:6.1f} us worst",
    ]


def test_table_and_warnings_are_the_daemons(config_path):
    cli = check(str(config_path))
    daemon = run(tool_path("servoloopd"), "--config", str(config_path), "--check")
    assert cli.returncode == daemon.returncode == 0, (cli.stderr, daemon.stderr)
    joints = len(_core.load_config(config_path).joints)
    assert daemon.stdout.splitlines()[0] == f"servoloopd: {config_path} is valid ({joints} joints)"
    assert table_of(cli) == table_of(daemon)
    assert warnings_of(cli.stderr, "warning: ") == warnings_of(daemon.stderr, "servoloopd: warning: ")


@pytest.mark.parametrize("settings, needle", [
    # 1 Mbit/s at 3300 Hz: 3300 * 270 bits = 89.1 % worst case, over the 85 % that is warned about
    ({"rate_hz": 3300},
     "buses.can0: the traffic of joint(s) shoulder takes 89.1 % of the bus's time in the worst case"),
    ({"max_load_percent": 150}, "buses.can0.max_load_percent: 150 plans more traffic than the bus can carry"),
])
def test_a_warning_goes_to_stderr_and_the_check_still_passes(tmp_path, settings, needle):
    text = variant(ONE_JOINT, rate_hz=settings.get("rate_hz"), max_load=settings.get("max_load_percent"))
    path = write(tmp_path, text)
    proc = check(str(path))
    assert proc.returncode == 0, proc.stderr
    warnings = warnings_of(proc.stderr, "warning: ")
    assert warnings == _core.load_config(path).warnings and len(warnings) == len(proc.stderr.splitlines())
    assert any(needle in w and w.startswith(f"{path}:") for w in warnings), proc.stderr
    assert needle not in proc.stdout and table_of(proc)[0].startswith("bus can0 at 1000 kbit/s")


def test_json_carries_the_plans_and_warnings(tmp_path):
    path = write(tmp_path, MIXED)
    proc = check("--json", str(path))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    cfg = _core.load_config(path)
    assert out["path"] == str(path)
    assert {k: v for k, v in out.items() if k not in ("path", "bus_plans", "warnings")} == cfg.to_dict()
    assert out["bus_plans"] == cfg.bus_plans() and out["warnings"] == cfg.warnings
    assert [(p["bus"], p["joints"]) for p in out["bus_plans"]] == [
        ("can0", ["shoulder", "elbow"]), ("can1", ["odrive3", "cia5"])]
    can1 = out["bus_plans"][1]
    assert can1["bitrate"] == 800000 and can1["max_load_percent"] == 90
    whats = [f["what"] for f in can1["frames"]]
    assert whats[0].startswith("odrive3: ") and "bus: SYNC" in whats and "bus: servoloopd heartbeat" in whats
    assert warnings_of(proc.stderr, "warning: ") == cfg.warnings


def test_a_config_over_the_load_limit_exits_2_with_the_loaders_message(tmp_path):
    # 1 Mbit/s at 4000 Hz: 4000 * 270 bits = 108 % worst case (4000 * 222 = 88.8 % without stuffing)
    path = write(tmp_path, variant(ONE_JOINT, rate_hz=4000))
    with pytest.raises(_core.ConfigError) as info:
        _core.load_config(path)
    worst_bits = 2 * classic_bits(8)[1]
    fits_hz = math.floor(0.90 / (worst_bits / 1e6))
    as_json = check("--json", str(path))  # the same message as JSON on stdout (docs/cli.md)
    assert as_json.returncode == 2 and json.loads(as_json.stdout) == {"path": str(path), "error": str(info.value),
                                                                       "code": 2}, as_json
    proc = check(str(path))
    assert proc.returncode == 2 and proc.stdout == "", (proc.stdout, proc.stderr)
    assert proc.stderr.strip() == str(info.value)
    assert (f"buses.can0: the traffic of joint(s) shoulder takes 108 % of the bus's time in the worst case "
            f"(88.8 % without stuff bits) at 4000 Hz and 1000000 bit/s, over max_load_percent = 90. "
            f"It fits at {fits_hz} Hz or less") in proc.stderr
