"""servoloop._core config loader: messages, defaults, the shared files, and docs lockstep.

Python's own TOML parser (tomllib) is the independent peer: it reads the same files, and every
value it finds must come back unchanged (or normalized as documented) from to_dict().
"""
from __future__ import annotations

import math
import os
import pathlib
import re
import sys

import pytest

from servoloop import _core

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.9/3.10
    tomllib = pytest.importorskip("tomli")

REPO = pathlib.Path(__file__).resolve().parents[2]
CONFIGS = REPO / "tests" / "data" / "configs"
EXAMPLES = sorted((REPO / "examples").glob("*.toml"))

MINIMAL = """
[buses.can0]
interface = "vcan0"
[joints.shoulder]
bus = "can0"
protocol = "mit"
node_id = 1
model = "AK80-6"
torque_limit = 5.0
[joints.shoulder.controller]
type = "pid"
kp = 20
"""


def error_of(text: str, source_name: str = "<string>", **kwargs) -> str:
    with pytest.raises(_core.ConfigError) as info:
        _core.parse_config(text, source_name, **kwargs)
    return str(info.value)


def error_lines(text: str, source_name: str = "<string>") -> list[str]:
    return error_of(text, source_name).splitlines()


# --- the files everyone shares ---------------------------------------------------------------


def leaves(tree: dict, prefix: tuple = ()):
    """(path tuple, value) of every non-table value."""
    for key, value in tree.items():
        if isinstance(value, dict):
            yield from leaves(value, prefix + (key,))
        else:
            yield prefix + (key,), value


def expected_normalized(path: tuple, value, base: pathlib.Path):
    """What to_dict() holds for a value tomllib read: the documented normalizations."""
    if path in (("socket", "path"), ("telemetry", "csv")):
        return os.path.normpath(base / value)
    if path == ("socket", "mode"):
        return "%04o" % int(value, 8)
    if path[-1] in ("integral_limit", "torque_rate_limit") and value == math.inf:
        return None  # JSON has no infinity
    if path[-1] in ("q", "r") and value and not isinstance(value[0], list):
        return [[float(v) if i == j else 0.0 for j in range(len(value))] for i, v in enumerate(value)]
    return value


@pytest.mark.parametrize("path", EXAMPLES + sorted(CONFIGS.glob("valid_*.toml")), ids=lambda p: p.name)
def test_valid_files_load_and_agree_with_tomllib(path):
    cfg = _core.load_config(path)
    assert cfg.source_path == path
    assert cfg.joints
    normalized = cfg.to_dict()
    with open(path, "rb") as f:
        peer = tomllib.load(f)
    for key_path, value in leaves(peer):
        got = normalized
        for key in key_path:
            got = got[key]
        assert got == expected_normalized(key_path, value, path.parent), key_path
    # Joint index = file order, which tomllib's dict preserves too.
    assert [j.name for j in cfg.joints] == list(peer["joints"])
    assert [b.name for b in cfg.buses] == list(peer.get("buses", {}))


def test_examples_exist():
    assert REPO / "examples" / "one_joint.toml" in EXAMPLES


def expectations(path: pathlib.Path) -> list[tuple[int, str]]:
    """(line, "COL: text") for every `# expect:` comment: on a line with a key it refers to that
    line, on a line of its own to the next line that is not a comment (as test_config.cpp)."""
    out, pending = [], []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        comment_only = line.lstrip().startswith("#")
        tag = line.find("# expect: ")
        if comment_only:
            if tag >= 0:
                pending.append(line[tag + len("# expect: "):])
            continue
        out += [(number, text) for text in pending]
        pending = []
        if tag >= 0:
            out.append((number, line[tag + len("# expect: "):]))
    return out


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("invalid_*.toml")), ids=lambda p: p.name)
def test_invalid_files_report_exactly_the_expected_errors(path):
    expected = expectations(path)
    assert expected, "no # expect: comments"
    with pytest.raises(_core.ConfigError) as info:
        _core.load_config(str(path))
    lines = str(info.value).splitlines()
    noun = "error" if len(expected) == 1 else "errors"
    assert lines[0] == f"{len(expected)} {noun} in {path}"
    assert len(lines) == len(expected) + 1
    for line, text in expected:
        prefix = f"{path}:{line}:{text}"
        assert any(l.startswith(prefix) for l in lines[1:]), f"missing {prefix!r} in\n" + "\n".join(lines)


# --- messages --------------------------------------------------------------------------------


def test_unknown_key_names_position_and_suggests_the_right_key():
    lines = error_lines(MINIMAL + "kpp = 3.0\n", "robot.toml")
    assert lines == [
        "1 error in robot.toml",
        'robot.toml:13:1: joints.shoulder.controller.kpp: unknown key; did you mean "kp"? '
        "accepted keys: type, kp, ki, kd, tf, derivative, derivative_window, anti_windup, tt, integral_limit, b, c, "
        "torque_rate_limit, deadband, continuous",
    ]


def test_unknown_top_level_table_is_rejected_with_suggestion():
    message = error_of("[joint.x]\nbus = 1\n" + MINIMAL)
    assert '<string>:1:2: joint: unknown key; did you mean "joints"?' in message


def test_wrong_type_says_what_was_found_and_accepted():
    message = error_of(MINIMAL + "[loop]\npriority = 80.0\nrate_hz = \"1 kHz\"\n")
    assert "<string>:14:12: loop.priority: expected an integer in 0 .. 99, found float 80.0" in message
    assert '<string>:15:11: loop.rate_hz: expected a number in 1 .. 20000 [Hz], found string "1 kHz"' in message
    assert message.startswith("2 errors in <string>\n")


def test_out_of_range_says_the_range():
    message = error_of(MINIMAL.replace("torque_limit = 5.0", "torque_limit = -5.0"))
    assert "<string>:9:16: joints.shoulder.torque_limit: expected a number > 0 [N m], found float -5.0" in message
    message = error_of(MINIMAL.replace("node_id = 1", "node_id = 0"))
    assert ("joints.shoulder.node_id: expected an integer in 0 .. 127, unique per bus; mit and cia402: 1..127, "
            "odrive: 0..62, found integer 0; mit node ids are 1..127") in message


def test_duplicate_node_id_points_at_the_first_use():
    second = MINIMAL.split("[joints.shoulder]")[1].replace("shoulder", "elbow")
    message = error_of(MINIMAL + "[joints.elbow]" + second)
    assert (
        '<string>:16:11: joints.elbow.node_id: expected an integer in 0 .. 127, unique per bus; mit and cia402: '
        '1..127, odrive: 0..62, found integer 1; '
        'already used on bus "can0" by joint "shoulder" (line 7)'
    ) in message


def test_unknown_bus_lists_the_defined_buses():
    message = error_of(MINIMAL.replace('bus = "can0"', 'bus = "can1"'))
    assert (
        '<string>:5:7: joints.shoulder.bus: expected a string: the name of a [buses.<name>] table, '
        'found string "can1"; did you mean "can0"? defined buses: can0'
    ) in message


def test_syntax_error_line_matches_tomllib():
    text = '[loop]\nrate_hz = 1000\n\npriority = [1, 2\n[socket]\n'
    message = error_of(text, "broken.toml")
    lines = message.splitlines()
    assert lines[0] == "1 error in broken.toml"
    match = re.match(r"broken\.toml:(\d+):(\d+): TOML syntax error: ", lines[1])
    assert match, lines[1]
    with pytest.raises(tomllib.TOMLDecodeError) as peer:
        tomllib.loads(text)
    peer_line = int(re.search(r"line (\d+)", str(peer.value)).group(1))
    assert int(match.group(1)) == peer_line


def test_missing_file_is_named():
    missing = CONFIGS / "does_not_exist.toml"
    with pytest.raises(_core.ConfigError, match=re.escape(f"{missing}: cannot read config file: No such file")):
        _core.load_config(missing)


def test_config_error_is_part_of_the_exception_tree():
    assert issubclass(_core.ConfigError, _core.Error)
    assert issubclass(_core.ConfigError, RuntimeError)


def test_known_models_checks_the_model_name():
    catalog = {"mit": ["AK10-9", "AK80-6", "AK80-9"]}
    assert _core.parse_config(MINIMAL, known_models=catalog).joints[0].model == "AK80-6"
    message = error_of(MINIMAL.replace("AK80-6", "AK80-8"), known_models=catalog)
    assert 'unknown model for protocol mit; did you mean "AK80-6"? known models: AK10-9, AK80-6, AK80-9' in message
    # Without a catalogue the protocol's own models decide (the same table the daemon uses).
    assert "known models: AK10-9, AK60-6, AK70-10, AK80-6" in error_of(MINIMAL.replace("AK80-6", "AK80-8"))
    assert _core.protocol_models("mit")[:2] == ["AK10-9", "AK60-6"] and _core.protocol_models("odrive") == []
    assert _core.protocol_names() == ["mit", "odrive", "cia402"] and _core.protocol_models("can9") is None


# --- values ----------------------------------------------------------------------------------


def test_defaults_are_the_documented_ones(monkeypatch):
    monkeypatch.delenv("SERVOLOOP_RUNTIME_DIR", raising=False)
    cfg = _core.parse_config(MINIMAL)
    assert cfg.to_dict() == {
        "loop": {"rate_hz": 1000.0, "priority": 80, "cpu": -1, "lock_memory": True,
                 "feedback_timeout_ms": 20, "overrun_limit": 10, "tx_blocked_cycles": 10, "stop_cycles": 3,
                 "stall_ms": 100, "require_drive_watchdog": True, "reset_timeout_ms": 1000},
        "socket": {"path": "/run/servoloop/servoloopd.sock", "mode": "0660", "max_clients": 16,
                   "idle_timeout_ms": 60000, "max_unread_bytes": 262144, "group": None,
                   "read_only_group": None, "max_requests_per_s": 2000},
        "telemetry": {"csv": None, "ring_capacity": 16384, "decimation": 1},
        "buses": {"can0": {"interface": "vcan0", "fd": False, "sync": False, "heartbeat_node_id": 127,
                            "bitrate": 1000000, "data_bitrate": 0, "max_load_percent": 90.0}},
        "joints": {"shoulder": {
            "bus": "can0", "protocol": "mit", "node_id": 1, "model": "AK80-6",
            "drive": {"gear_ratio": 1.0, "increments_per_rev": 65536.0, "rated_torque": 1.0, "heartbeat_ms": 100,
                      "timeout_ms": 50, "firmware": "0.6.10", "hardware": "6.2.0",
                      "watchdog_timeout_endpoint": 200, "enable_watchdog_endpoint": 201,
                      "pos_gain_endpoint": 384, "vel_gain_endpoint": 385, "vel_integrator_gain_endpoint": 386},
            "position_limits": [-12.5, 12.5], "velocity_limit": 50.0, "torque_limit": 5.0,
            "initial_setpoint": "hold",
            "controller": {"type": "pid", "kp": 20.0, "ki": 0.0, "kd": 0.0, "tf": 0.0,
                           "derivative": "measured", "anti_windup": "clamp", "tt": 0.0,
                           "integral_limit": None, "b": 1.0, "c": 0.0, "derivative_window": 3,
                           "torque_rate_limit": None, "deadband": 0.0, "continuous": False},
            "trajectory": None, "observer": None,
            "fault": {"reaction": "damp", "damping": 0.0, "hold_kp": 0.0, "hold_kd": 0.0, "disable_ms": 500,
                      "rest_velocity": 0.05, "brake_decel": 100.0, "following_error": 1.0,
                      "following_error_ms": 500, "temperature_limit": 100.0},
            "sim": {"inertia": None, "load_inertia": None, "viscous": None, "coulomb": None,
                    "torque_limit": None, "position": None, "latency": None},
            "group": None}},
        "groups": {},
    }
    joint = cfg.joints[0]
    assert joint.initial_setpoint_rad is None
    assert joint.sim.inertia is None and joint.sim.position is None  # the protocol's default plant
    assert joint.controller.pid.integral_limit == math.inf
    assert cfg.telemetry.csv is None
    assert cfg.socket.mode == 0o660
    assert cfg.source_path == pathlib.Path("<string>")
    assert cfg.warnings == []


def test_socket_default_follows_servoloop_runtime_dir(monkeypatch):
    monkeypatch.setenv("SERVOLOOP_RUNTIME_DIR", "/tmp/sl-runtime")
    assert _core.parse_config(MINIMAL).socket.path == pathlib.Path("/tmp/sl-runtime/servoloopd.sock")
    assert _core.default_socket_path() == pathlib.Path("/tmp/sl-runtime/servoloopd.sock")


def test_attributes_are_typed_and_read_only():
    cfg = _core.load_config(CONFIGS / "valid_full.toml")
    zeta = cfg.find_joint("zeta")
    assert zeta is not None and cfg.find_joint("nope") is None
    assert zeta.protocol == "mit"
    assert zeta.initial_setpoint_rad == 0.25
    assert zeta.position_min_rad == -1.0 and zeta.position_max_rad == 2.5
    assert zeta.velocity_limit_rad_s == 7.0 and zeta.torque_limit_nm == 12.5
    pid = zeta.controller.pid
    assert (zeta.controller.type, pid.derivative, pid.anti_windup) == ("pid", "filtered", "back_calculation")
    assert isinstance(cfg.telemetry.csv, pathlib.Path)
    assert cfg.socket.path == (CONFIGS / "run" / "test.sock")
    assert cfg.find_bus("right").fd is True
    with pytest.raises(AttributeError):
        cfg.loop.rate_hz = 5.0
    with pytest.raises(AttributeError):
        zeta.controller.pid.kp = 1.0


def test_warnings_are_returned_not_raised():
    cfg = _core.parse_config(MINIMAL + "tt = 0.5\n[buses.spare]\ninterface = \"vcan7\"\n", "w.toml")
    assert cfg.warnings == [
        'w.toml:13:6: joints.shoulder.controller.tt: has no effect unless anti_windup = "back_calculation"',
        "w.toml:14:8: buses.spare: no joint uses this bus",
    ]


# --- schema, docs and to_dict agree -------------------------------------------------------------


def schema_leaf_paths() -> set[str]:
    tables = {"loop", "socket", "telemetry", "buses", "joints", "groups", "joints.<name>.controller",
              "joints.<name>.trajectory", "joints.<name>.observer", "joints.<name>.drive", "joints.<name>.fault",
              "joints.<name>.sim", "groups.<name>.controller"}
    return {k["path"] for k in _core.config_schema() if k["path"] not in tables}


# Keys a PID-only file cannot show in to_dict(): other controller types, observers and groups.
NOT_IN_A_PID_FILE = ("<controller>.", "<dynamics controller>.", "<drive controller>.", "joints.<name>.observer.",
                     "groups.")


def test_to_dict_keys_are_the_schema_keys():
    cfg = _core.load_config(CONFIGS / "valid_full.toml")
    got = set()
    for path, _ in leaves(cfg.to_dict()):
        if path[0] in ("buses", "joints"):
            path = (path[0], "<name>") + path[2:]
        if path in (("joints", "<name>", "trajectory"), ("joints", "<name>", "observer"), ("joints", "<name>", "group")):
            continue  # an absent optional table is null
        got.add(".".join(path))
    assert got == {p for p in schema_leaf_paths() if not p.startswith(NOT_IN_A_PID_FILE)}


def test_docs_mention_every_schema_key():
    doc = (REPO / "docs" / "config.md").read_text()
    missing = [k["path"] for k in _core.config_schema() if f"`{k['path']}`" not in doc]
    assert not missing, f"docs/config.md lacks {missing}"
    begin = doc.index("<!-- BEGIN GENERATED REFERENCE -->\n") + len("<!-- BEGIN GENERATED REFERENCE -->\n")
    end = doc.index("<!-- END GENERATED REFERENCE -->")
    assert doc[begin:end] == _core.config_reference_markdown()


def test_example_documents_every_key():
    # The example is the file users copy: it should show every key at least in a comment.
    text = (REPO / "examples" / "one_joint.toml").read_text()
    for path in schema_leaf_paths():
        key = path.rsplit(".", 1)[-1]
        assert re.search(rf"^#?\s*{re.escape(key)} =", text, re.M), key
