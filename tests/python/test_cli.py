"""The installed executables and the `servoloop` CLI reject bad configs clearly, with a non-zero exit."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from servoloop.demo import tool_path

CONFIGS = Path(__file__).resolve().parents[1] / "data" / "configs"
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def run(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(list(argv), capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("name, needles", [
    ("invalid_unknown_keys.toml", ["loop.rate: unknown key", 'did you mean "rate_hz"']),
    ("invalid_types.toml", ["expected"]),
    ("invalid_ranges.toml", ["rate_hz"]),
])
def test_bad_config_gives_clear_error_and_nonzero_exit(name, needles):
    path = CONFIGS / name
    for argv in ([tool_path("servoloop"), "check", str(path)], [tool_path("servoloopd"), "--config", str(path)]):
        proc = run(*argv)
        assert proc.returncode == 2, (argv, proc.stdout, proc.stderr)
        assert str(path) in proc.stderr or path.name in proc.stderr, proc.stderr  # names the file
        assert ":" in proc.stderr.splitlines()[-1]  # file:line:col on each error line
        for needle in needles:
            assert needle in proc.stderr, (needle, proc.stderr)


def test_check_accepts_the_examples_and_prints_a_summary():
    for path in EXAMPLES.glob("*.toml"):
        proc = run(tool_path("servoloop"), "check", str(path))
        assert proc.returncode == 0, proc.stderr
        assert "valid" in proc.stdout


def test_daemon_check_mode_and_usage_errors():
    assert run(tool_path("servoloopd"), "--config", str(EXAMPLES / "one_joint.toml"), "--check").returncode == 0
    proc = run(tool_path("servoloopd"), "--frobnicate")
    assert proc.returncode == 2 and "unknown option '--frobnicate'" in proc.stderr
    proc = run(tool_path("servoloopd"), "--config", "/nonexistent/servoloop.toml")
    assert proc.returncode == 2 and "/nonexistent/servoloop.toml" in proc.stderr


def test_simulator_rejects_bad_options():
    proc = run(tool_path("servoloop-sim"), "--bus", "vcan0", "--motor", "id=1,model=NOPE-1")
    assert proc.returncode == 2 and "NOPE-1" in proc.stderr, proc.stderr


@pytest.mark.parametrize("command", ["status", "reset", "stop"])
def test_commands_without_daemon_fail_cleanly(tmp_path, command):
    proc = run(tool_path("servoloop"), command, "--socket", str(tmp_path / "none.sock"))
    assert proc.returncode == 3 and "cannot reach servoloopd" in proc.stderr, proc.stderr  # docs/cli.md
