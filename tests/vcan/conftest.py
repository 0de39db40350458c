"""Fixtures for the vcan integration tests: real SocketCAN (vcan), servoloop-sim and servoloopd
as separate processes. Run through the harness: `tools/vcan-run --count 2 -- pytest tests/vcan`."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

from servoloop import client
from servoloop.demo import SIM_MOTOR, demo_config, tool_path, wait_for_output

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data"


def _have_vcan(name: str) -> bool:
    return Path(f"/sys/class/net/{name}").exists()


def pytest_collection_modifyitems(config, items):
    if _have_vcan("vcan0"):
        return
    skip = pytest.mark.skip(reason="no vcan0: run through the harness (tools/vcan-run -- pytest tests/vcan)")
    for item in items:
        item.add_marker(skip)




class Rig:
    """One simulator and one daemon on a vcan interface, with a socket client."""

    def __init__(self, workdir: Path, iface: str = "vcan0"):
        self.workdir = workdir
        self.iface = iface
        self.socket = str(Path(os.environ.get("SERVOLOOP_RUNTIME_DIR") or tempfile.mkdtemp()) /
                          f"rig-{os.getpid()}-{id(self)}.sock")
        self.csv = workdir / "telemetry.csv"
        self.sim_state = workdir / "sim-state.json"
        self.sim: subprocess.Popen | None = None
        self.daemon: subprocess.Popen | None = None

    def start_sim(self, motor: str = SIM_MOTOR) -> None:
        self.sim = subprocess.Popen([tool_path("servoloop-sim"), "--bus", self.iface, "--motor", motor,
                                     "--state-file", str(self.sim_state)],
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        wait_for_output(self.sim, "ready", 30)

    def write_config(self, extra_toml: str = "", **overrides) -> Path:
        """The demo's config for joint j1 with overrides; extra_toml is appended (after
        [joints.j1.controller])."""
        values = dict(feedback_timeout_ms=100, iface=self.iface)
        values.update(overrides)
        path = self.workdir / "rig.toml"
        path.write_text(demo_config(self.socket, self.csv, joint="j1", **values) + extra_toml)
        return path

    def start_daemon(self, **overrides) -> None:
        """servoloopd on the demo's config with overrides (see write_config)."""
        self.start_daemon_with(self.write_config(**overrides))

    def start_daemon_with(self, config: Path, env: dict[str, str] | None = None) -> None:
        """servoloopd on the config file `config` (in environment env, default ours); returns
        once its socket answers."""
        self.daemon = subprocess.Popen([tool_path("servoloopd"), "--config", str(config)], env=env,
                                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        wait_for_output(self.daemon, "servoloopd: running", 30)
        client.wait_for_socket(self.socket, timeout=30, proc=self.daemon)

    def client(self) -> client.Client:
        return client.Client(self.socket)

    def status(self) -> dict:
        with self.client() as c:
            return c.status()

    def sim_motors(self) -> list[dict]:
        """Every simulated motor's state now (servoloop-sim writes its state file on SIGUSR1)."""
        self.sim_state.unlink(missing_ok=True)
        self.sim.send_signal(signal.SIGUSR1)
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and not self.sim_state.exists():
            time.sleep(0.02)
        return json.loads(self.sim_state.read_text())["motors"]

    def wait_status(self, predicate, timeout: float, what: str) -> dict:
        deadline = time.monotonic() + timeout
        status = self.status()
        while not predicate(status):
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}; last status:\n"
                                     f"{json.dumps(status, indent=1)}")
            time.sleep(0.05)
            status = self.status()
        return status

    def terminate(self, proc: subprocess.Popen | None, sig=signal.SIGTERM, timeout: float = 20) -> str:
        if proc is None:
            return ""
        if proc.poll() is None:
            proc.send_signal(sig)
        out, _ = proc.communicate(timeout=timeout)
        return out or ""

    def close(self) -> None:
        for p in (self.daemon, self.sim):
            if p is not None and p.poll() is None:
                p.kill()
                p.communicate()


@pytest.fixture
def rig(tmp_path):
    r = Rig(tmp_path)
    yield r
    r.close()


@pytest.fixture
def python_can_bus():
    can = pytest.importorskip("can")
    bus = can.Bus(interface="socketcan", channel="vcan0", fd=True)
    yield bus
    bus.shutdown()


__all__ = ["Rig", "DATA", "REPO"]
