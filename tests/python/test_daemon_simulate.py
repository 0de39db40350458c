"""`servoloopd --simulate` on the host, with no CAN anywhere: the real daemon (RT thread,
supervisor, socket, telemetry, CLI) against in-process simulated drives of every protocol over
a simulated wire. Every joint reaches its setpoint through the unchanged client; every way the
daemon stops leaves the simulated drives disabled, as their own final state says."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import pytest

from servoloop import client
from servoloop.demo import demo_config, tool_path, wait_for_output

JOINT_KEYS = """position_limits = [-3.0, 3.0]
velocity_limit = 30.0
torque_limit = 6.0
initial_setpoint = 0.0
"""
PID = """type = "pid"
kp = 25.0
ki = 5.0
kd = 1.2
"""


def mixed_config(socket: Path) -> str:
    """One joint of each protocol on two buses (the vcan test_mixed_protocols layout)."""
    return f"""
[loop]
rate_hz = 500
feedback_timeout_ms = 400
[socket]
path = "{socket}"
[buses.can0]
interface = "vcan0"
[buses.can1]
interface = "vcan1"
[joints.mit1]
bus = "can0"
protocol = "mit"
node_id = 1
model = "AK80-6"
{JOINT_KEYS}[joints.mit1.drive]
timeout_ms = 100
[joints.mit1.controller]
{PID}
[joints.odrive3]
bus = "can1"
protocol = "odrive"
node_id = 3
{JOINT_KEYS}[joints.odrive3.controller]
{PID}
[joints.cia5]
bus = "can1"
protocol = "cia402"
node_id = 5
{JOINT_KEYS}[joints.cia5.controller]
{PID}
"""


class SimDaemon:
    def __init__(self, config: Path, socket: Path):
        self.socket = str(socket)
        self.proc = subprocess.Popen([tool_path("servoloopd"), "--config", str(config), "--simulate"],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.started = wait_for_output(self.proc, "servoloopd: running", 30)
        client.wait_for_socket(self.socket, timeout=30, proc=self.proc)

    def status(self) -> dict:
        with client.Client(self.socket) as c:
            return c.status()

    def wait_positions(self, targets: dict[str, float], tol: float, timeout: float) -> dict:
        deadline = time.monotonic() + timeout
        while True:
            s = self.status()
            pos = {j["name"]: j["position"] for j in s["joints"]}
            if all(abs(pos[n] - t) < tol for n, t in targets.items()):
                return s
            if time.monotonic() > deadline:
                raise AssertionError(f"positions {pos} did not reach {targets}; status: {json.dumps(s)[:2000]}")
            time.sleep(0.05)

    def finish(self, timeout: float = 30) -> tuple[int, str, dict]:
        out, _ = self.proc.communicate(timeout=timeout)
        lines = [l for l in out.splitlines() if l.startswith("servoloopd: simulation: ")]
        assert len(lines) == 1, out
        return self.proc.returncode, out, json.loads(lines[0].removeprefix("servoloopd: simulation: "))

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()


@pytest.fixture
def sim_daemon(tmp_path):
    made = []

    def start(text: str) -> SimDaemon:
        config = tmp_path / "sim.toml"
        config.write_text(text)
        d = SimDaemon(config, tmp_path / "sim.sock")
        made.append(d)
        return d

    yield start
    for d in made:
        d.kill()


def test_one_joint_follows_the_cli_and_a_stop_request_disables_it(sim_daemon, tmp_path):
    csv = tmp_path / "run.csv"
    d = sim_daemon(demo_config(tmp_path / "sim.sock", csv, joint="j1"))
    assert "servoloopd: simulating 1 drive(s) in-process; no CAN interface is opened" in d.started
    assert "bit rate not verified" not in d.started  # no interface is looked at
    run = subprocess.run([tool_path("servoloop"), "set", "--socket", d.socket, "j1", "0.5"],
                         capture_output=True, text=True, timeout=30)
    assert run.returncode == 0, run.stderr
    d.wait_positions({"j1": 0.5}, 0.02, 15)
    while (s := d.status())["cycle"] < 1100:  # the load is measured per second of cycles
        time.sleep(0.05)
    assert s["state"] == "running" and s["fault"] is None
    bus = s["buses"][0]
    assert bus["bitrate"] == 1_000_000
    # A command and a reply of 8 bytes per 1 ms cycle: 222-270 bits per ms.
    assert 20 < bus["load_percent"] < 28, bus
    with client.Client(d.socket) as c:
        c.stop()
    rc, out, state = d.finish()
    assert rc == 0, out
    assert "drives disabled" in out
    (motor,) = state["motors"]
    assert motor["enabled"] is False and motor["counters"]["exits"] >= 1, motor
    assert abs(motor["position"] - 0.5) < 0.03
    wire = state["buses"][0]["wire"]
    assert wire["host_queue_overflows"] == 0 and wire["replaced"] == 0, wire
    header = csv.read_text().splitlines()[0]
    assert header.endswith(",j1.feedback_age,can0.load_percent"), header


def test_every_protocol_on_two_buses_reaches_its_setpoint_and_sigterm_disables_all(sim_daemon, tmp_path):
    d = sim_daemon(mixed_config(tmp_path / "sim.sock"))
    targets = {"mit1": 0.4, "odrive3": -0.3, "cia5": 0.6}
    with client.Client(d.socket) as c:
        for name, position in targets.items():
            c.set_setpoint(name, position)
    s = d.wait_positions(targets, 0.03, 30)
    assert s["state"] == "running", s
    assert [b["name"] for b in s["buses"]] == ["can0", "can1"]
    d.proc.send_signal(signal.SIGTERM)
    rc, out, state = d.finish()
    assert rc == 0, out
    by_protocol = {m["protocol"]: m for m in state["motors"]}
    assert set(by_protocol) == {"mit", "odrive", "cia402"}
    for m in state["motors"]:
        assert m["enabled"] is False, m


def test_a_bus_over_its_load_limit_is_refused_before_simulating(tmp_path):
    text = demo_config(tmp_path / "sim.sock", tmp_path / "x.csv").replace(
        '[buses.can0]\ninterface = "vcan0"', '[buses.can0]\ninterface = "vcan0"\nbitrate = 125000')
    config = tmp_path / "slow.toml"
    config.write_text(text)
    run = subprocess.run([tool_path("servoloopd"), "--config", str(config), "--simulate"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stdout + run.stderr
    assert "over max_load_percent = 90" in run.stderr
    assert "simulating" not in run.stdout
