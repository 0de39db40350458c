"""One servoloopd per control socket and per CAN interface: a second one, started by mistake
with the same config (or another config on the same bus), exits before it opens a bus, names the
PID of the first, and leaves the first in control of its drives and its socket."""

from __future__ import annotations

import subprocess
import time

import pytest

from servoloop.demo import tool_path

ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
EXIT_MOTOR_MODE = bytes([0xFF] * 7 + [0xFD])


def _second_daemon(config, capture) -> tuple[int, str, list]:
    """Run a second servoloopd on `config` to its exit; its exit code, output, and the frames
    node 1 saw meanwhile."""
    proc = subprocess.run([tool_path("servoloopd"), "--config", str(config)], capture_output=True, text=True,
                          timeout=60)
    ended = time.time()
    frames = []  # the first daemon commands node 1 every cycle: read up to the second's exit
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and (msg := capture.recv(timeout=0.2)) is not None:
        if msg.timestamp > ended:
            break
        frames.append(bytes(msg.data))
    return proc.returncode, proc.stdout + proc.stderr, frames


@pytest.mark.parametrize("what", ["same config", "same interface, other socket"])
def test_a_second_daemon_is_refused_and_the_first_keeps_control(rig, what):
    can = pytest.importorskip("can")
    rig.start_sim()
    rig.start_daemon()
    config = rig.workdir / "rig.toml"
    if what != "same config":
        other = rig.workdir / "second.toml"
        other.write_text(config.read_text().replace(rig.socket, rig.socket + ".second"))
        config = other
    capture = can.Bus(interface="socketcan", channel="vcan0",
                      can_filters=[{"can_id": 1, "can_mask": 0x7FF, "extended": False}])
    try:
        code, out, frames = _second_daemon(config, capture)
    finally:
        capture.shutdown()
    first = rig.daemon.pid
    expected = (f"another servoloopd (pid {first}) serves the socket" if what == "same config"
                else f"another servoloopd (pid {first}) drives CAN interface vcan0")
    assert code == 3, out
    assert expected in out, out
    assert len(frames) > 10, "the capture saw the first daemon's commands meanwhile"
    assert ENTER_MOTOR_MODE not in frames and EXIT_MOTOR_MODE not in frames, \
        "the second daemon neither enabled nor disabled the first's drive"
    time.sleep(0.2)
    st = rig.status()  # the first's socket is still there and still its own
    assert st["state"] == "running" and st["fault"] is None
    assert all(m["enabled"] for m in rig.sim_motors())
    with rig.client() as c:
        c.stop()
    out, _ = rig.daemon.communicate(timeout=20)
    assert rig.daemon.returncode == 0 and "drives disabled" in out
