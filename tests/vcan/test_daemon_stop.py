"""Every way servoloopd stops ends with the drive disabled, measured from a python-can capture of
the real bus: the daemon and the simulator are separate processes on vcan.

A stop first brakes the moving joint (its fault reaction, for MIT the drive's own kd) and then
disables it; a fatal signal disables at once. Cycle counts here are an upper bound that the
User-Mode Linux guest can meet (signal delivery to another process and the guest's wake-ups take
milliseconds there); the exact count, one cycle from the request to the first brake-or-disable
frame, is proven in lockstep (tests/cpp/daemon/test_control_server.cpp,
tests/cpp/rt/test_control_loop_bus.cpp)."""

from __future__ import annotations

import signal
import subprocess
import threading
import time

import pytest

from servoloop.demo import tool_path

from conftest import DATA

EXIT_MOTOR_MODE = bytes([0xFF] * 7 + [0xFD])
ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
# Command frames the daemon may send after the request before its first brake or disable frame.
# The lockstep tests prove 1. In the guest it is 1-2 in most runs, but its scheduling spikes
# (signal delivery to the sigwait thread, the socket thread's wake-up, with four flooding clients
# and the simulator on the guest's one CPU) have given 13, 18, 22 and 45 (2026-12-17/18): the
# bound is 100 cycles, 0.1 s at 1 kHz.
MAX_COMMANDS_AFTER_REQUEST = 100


def _capture():
    """A fresh python-can socket on node 1's id only: no backlog to read through (the bus carries
    a command and a reply every millisecond) and nothing from before the request."""
    can = pytest.importorskip("can")
    return can.Bus(interface="socketcan", channel="vcan0",
                   can_filters=[{"can_id": 1, "can_mask": 0x7FF, "extended": False}])


def _capture_until_exit(bus, proc, timeout: float = 20) -> list:
    """Frames of node 1 from now until the daemon has exited and the bus is quiet."""
    frames = []
    deadline = time.monotonic() + timeout
    quiet_since = None
    while time.monotonic() < deadline:
        msg = bus.recv(timeout=0.05)
        if msg is not None:
            frames.append(msg)
            quiet_since = None
            continue
        if proc.poll() is not None:
            quiet_since = quiet_since or time.monotonic()
            if time.monotonic() - quiet_since > 0.3:
                break
    return frames


def _is_brake(data: bytes) -> bool:
    """An MIT command with the drive's own damping and no position gain (the damp reaction), decoded
    with cantools from the DBC, not by our codec. The PID's commands are torque only (kd = 0)."""
    cantools = pytest.importorskip("cantools")
    db = cantools.database.load_file(str(DATA / "mit_ak80_6.dbc"))
    d = db.decode_message("MitCommand", data)
    return d["Kd"] > 0.1 and d["Kp"] == pytest.approx(0.0, abs=1e-9)


def _commands_before_stop(frames, t_request: float) -> tuple[int, bool]:
    """(command frames after t_request before the first brake or exit-motor-mode frame, whether
    one came)."""
    commands = 0
    for msg in frames:
        data = bytes(msg.data)
        if msg.timestamp < t_request or data == ENTER_MOTOR_MODE:
            continue
        if data == EXIT_MOTOR_MODE or (msg.dlc == 8 and _is_brake(data)):
            return commands, True
        if msg.dlc == 8:
            commands += 1
    return commands, False


def _flood(socket_path: str, stop: threading.Event) -> None:
    # A client that asks for status as fast as it can: it must not delay the stop.
    from servoloop import client

    try:
        with client.Client(socket_path) as c:
            while not stop.is_set():
                c.status()
    except Exception:  # the daemon going away ends the flood
        pass


def _moving(rig) -> None:
    with rig.client() as c:
        c.set_setpoint("j1", 1.0)
    time.sleep(0.15)  # mid-step: the loop commands torque


@pytest.mark.parametrize("how", ["SIGTERM", "SIGHUP", "SIGQUIT", "stop"])
def test_every_stop_request_disables_the_drive_within_a_few_cycles_while_clients_flood(rig, how):
    rig.start_sim()
    rig.start_daemon()
    stop_flood = threading.Event()
    flooders = [threading.Thread(target=_flood, args=(rig.socket, stop_flood), daemon=True) for _ in range(4)]
    for t in flooders:
        t.start()
    _moving(rig)
    bus = _capture()
    if how == "stop":
        # Connected before the clock starts: the bound is on the request, not on the guest's
        # connect() to a server that four flooders keep busy.
        with rig.client() as c:
            t_request = time.time()
            c.stop()
    else:
        t_request = time.time()
        rig.daemon.send_signal(getattr(signal, how))
    frames = _capture_until_exit(bus, rig.daemon)
    bus.shutdown()
    stop_flood.set()
    out, _ = rig.daemon.communicate(timeout=20)
    assert rig.daemon.returncode == 0, out
    assert "drives disabled" in out
    commands, stopping = _commands_before_stop(frames, t_request)
    assert stopping, f"no brake or exit-motor-mode frame after {how}"
    assert commands <= MAX_COMMANDS_AFTER_REQUEST, f"{commands} command frames after {how} before the brake"
    print(f"{how}: {commands} command frame(s) between the request and the first brake frame")
    assert sum(bytes(m.data) == EXIT_MOTOR_MODE for m in frames) >= 3, "loop.stop_cycles = 3 cycles of disable"
    assert not any(m["enabled"] for m in rig.sim_motors())


@pytest.mark.parametrize("sig", ["SIGSEGV", "SIGABRT", "SIGBUS"])
def test_a_fatal_signal_sends_the_disable_frames_before_the_daemon_dies(rig, sig):
    rig.start_sim()
    rig.start_daemon()
    _moving(rig)
    bus = _capture()
    t_request = time.time()
    rig.daemon.send_signal(getattr(signal, sig))
    frames = _capture_until_exit(bus, rig.daemon)
    bus.shutdown()
    rig.daemon.communicate(timeout=20)
    assert rig.daemon.returncode == -getattr(signal, sig), "it dies of the signal it got"
    commands, disabled = _commands_before_stop(frames, t_request)
    assert disabled, f"no exit-motor-mode frame after {sig}"
    assert not any(_is_brake(bytes(m.data)) for m in frames if m.dlc == 8 and bytes(m.data) != EXIT_MOTOR_MODE
                   and m.timestamp >= t_request), "a dying daemon cannot brake: it disables at once"
    assert commands <= MAX_COMMANDS_AFTER_REQUEST
    assert not any(m["enabled"] for m in rig.sim_motors())


def test_a_start_up_failure_after_enable_disables_the_drive(rig):
    # --socket bypasses the config's path check: binding fails after the drive was enabled.
    rig.start_sim()
    config = rig.write_config()
    too_long = "/tmp/" + "s" * 200 + ".sock"
    bus = _capture()
    proc = subprocess.run([tool_path("servoloopd"), "--config", str(config), "--socket", too_long],
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 3, proc.stdout + proc.stderr
    frames = []
    while (msg := bus.recv(timeout=0.2)) is not None:
        frames.append(bytes(msg.data))
    bus.shutdown()
    assert ENTER_MOTOR_MODE in frames, "the drive was enabled"
    assert EXIT_MOTOR_MODE in frames[frames.index(ENTER_MOTOR_MODE):], "and disabled before the daemon exited"
    assert not any(m["enabled"] for m in rig.sim_motors())
