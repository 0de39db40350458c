"""What the drives do when servoloopd dies or misbehaves, with real processes on vcan: kill -9 of the
daemon stops the simulated drives through their own timeouts (the ones set up at enable), a
foreign disable frame is a named fault, and a drive power cycle followed by `reset` ends enabled
and holding. Timing inside the User-Mode Linux guest is loose: deadlines are generous."""

from __future__ import annotations

import signal
import subprocess
import time

import pytest

from servoloop import client
from servoloop.demo import tool_path, wait_for_output

EXIT_MOTOR_MODE = bytes([0xFF] * 7 + [0xFD])
PLANT = "load_inertia=0.01,viscous=0.05,coulomb=0.05"


def _moving(rig, target: float = 1.0) -> None:
    with rig.client() as c:
        c.set_setpoint("j1", target)
    time.sleep(0.1)


def test_kill_9_leaves_the_mit_drive_to_its_own_stated_timeout(rig):
    # The demo's config states the simulated drive's 100 ms timeout (drive.timeout_ms = 100).
    rig.start_sim()
    rig.start_daemon()
    _moving(rig)
    rig.daemon.send_signal(signal.SIGKILL)
    rig.daemon.wait()
    time.sleep(0.4)  # the 100 ms timeout, and slack for the guest
    (motor,) = rig.sim_motors()
    assert motor["timed_out"] is True, motor
    assert motor["counters"]["timeouts"] >= 1, motor


def _mixed_config(rig, timeout_ms: int) -> str:
    text = f"""
[loop]
rate_hz = 500
priority = 0
lock_memory = false
feedback_timeout_ms = 400
[socket]
path = "{rig.socket}"
[buses.can0]
interface = "vcan0"
[buses.can1]
interface = "vcan1"
"""
    for name, protocol, node in (("odrive3", "odrive", 3), ("cia5", "cia402", 5)):
        text += f"""
[joints.{name}]
bus = "can1"
protocol = "{protocol}"
node_id = {node}
torque_limit = 6.0
position_limits = [-3.0, 3.0]
[joints.{name}.drive]
timeout_ms = {timeout_ms}
[joints.{name}.controller]
type = "pid"
kp = 25.0
kd = 1.2
"""
    return text


def test_kill_9_stops_odrive_and_cia402_drives_through_the_timeouts_set_at_enable(rig):
    # The simulated drives come up as their firmware does: watchdog and heartbeat consumer off.
    # Only what servoloopd set up over CAN at enable can stop them once it is killed.
    rig.sim = subprocess.Popen([tool_path("servoloop-sim"),
                                "--motor", f"protocol=odrive,bus=vcan1,id=3,encoder_ms=2,{PLANT}",
                                "--motor", f"protocol=cia402,bus=vcan1,id=5,{PLANT}",
                                "--state-file", str(rig.sim_state)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wait_for_output(rig.sim, "ready", 30)
    config = rig.workdir / "mixed.toml"
    config.write_text(_mixed_config(rig, timeout_ms=200))
    rig.daemon = subprocess.Popen([tool_path("servoloopd"), "--config", str(config)],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    started = wait_for_output(rig.daemon, "servoloopd: running", 30)
    assert "odrive3 (odrive node 3 on bus can1): drive timeout axis watchdog 0.2 s enabled, read back" in started
    assert "cia5 (cia402 node 5 on bus can1): drive timeout 1016h:01 = 0x007F00C8 (node 127, 200 ms)" in started
    client.wait_for_socket(rig.socket, timeout=30, proc=rig.daemon)
    with rig.client() as c:
        c.set_setpoint("odrive3", 0.8)
        c.set_setpoint("cia5", 0.8)
    time.sleep(0.1)
    assert all(m["enabled"] for m in rig.sim_motors())
    rig.daemon.send_signal(signal.SIGKILL)
    rig.daemon.wait()
    time.sleep(1.0)  # 200 ms timeouts, generous slack for the guest
    motors = {m["protocol"]: m for m in rig.sim_motors()}
    assert motors["odrive"]["enabled"] is False, motors["odrive"]
    assert motors["odrive"]["counters"]["watchdog_trips"] == 1, motors["odrive"]
    assert motors["cia402"]["enabled"] is False, motors["cia402"]
    assert abs(motors["cia402"]["velocity"]) < 0.1, "the quick stop brought it to rest"


def test_a_foreign_disable_frame_is_a_named_fault(rig, python_can_bus):
    can = pytest.importorskip("can")
    rig.start_sim()
    rig.start_daemon()
    python_can_bus.send(can.Message(arbitration_id=1, data=EXIT_MOTOR_MODE, is_extended_id=False))
    status = rig.wait_status(lambda s: s["fault"] is not None, timeout=10, what="a latched fault")
    assert status["fault"]["reason"] == "foreign_command"
    assert status["fault"]["joint"] == "j1"
    assert status["joints"][0]["drive"]["foreign_frames"] == 1


def test_a_drive_power_cycle_then_reset_ends_enabled_and_holding(rig):
    rig.start_sim()
    rig.start_daemon()
    _moving(rig)
    # Power lost: the simulator (the drive) dies; the daemon faults and disables.
    rig.sim.send_signal(signal.SIGKILL)
    rig.sim.wait()
    rig.wait_status(lambda s: s["fault"] is not None and s["joints"][0]["drive"]["disabled"], timeout=10,
                    what="the feedback timeout and the disable after it")
    # No drive to answer: the reset fails and says which and why (the CLI, as a user types it).
    failed = subprocess.run([tool_path("servoloop"), "reset", "--socket", rig.socket], capture_output=True,
                            text=True, timeout=30)
    assert failed.returncode == 1
    assert "servoloop reset: reset failed: j1 (mit node 1): no feedback for" in failed.stderr, failed.stderr
    # Power back: a fresh drive, out of motor mode, wherever its joint is.
    rig.start_sim()
    done = subprocess.run([tool_path("servoloop"), "reset", "--socket", rig.socket], capture_output=True,
                          text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    assert "cleared feedback_timeout (j1); every drive enabled, holding where it is" in done.stdout
    time.sleep(0.5)
    status = rig.status()
    assert status["state"] == "running" and status["fault"] is None
    joint = status["joints"][0]
    assert joint["setpoint"] == pytest.approx(joint["position"], abs=0.02), "holding where it is"
    (motor,) = rig.sim_motors()
    assert motor["enabled"] is True
    assert motor["position"] == pytest.approx(joint["setpoint"], abs=0.02)
