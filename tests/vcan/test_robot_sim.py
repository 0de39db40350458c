"""servoloop-sim --robot: the planar2 arm integrated as one rigid-body plant (ABA) whose two
joints are separate MIT drives on vcan0, run by a servoloopd group controller (gravity_pd) built
from the same URDF and gravity: both joints settle at their setpoints, which needs the plant's
gravity coupling to match the controller's model (without its g(q) term the arm sags)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin

from servoloop.demo import tool_path, wait_for_output

URDF = Path(__file__).resolve().parents[1] / "data" / "urdf" / "planar2.urdf"
# Gravity along -y in the arm's x-y plane, so the joints carry its weight. AK10-9: its 65 N m
# reach the ~29 N m the shoulder needs to lift the arm through horizontal.
ROBOT = f"urdf={URDF},ids=1:2,gravity=0:-9.81:0,viscous=5,model=AK10-9"
TARGETS = {"shoulder": 1.3, "elbow": 0.2}  # [rad], near upright
KP = [80.0, 40.0]
KD = [15.0, 5.0]


def config_text(socket: str) -> str:
    text = f"""
[loop]
rate_hz = 500
feedback_timeout_ms = 400
[socket]
path = "{socket}"
[buses.can0]
interface = "vcan0"
"""
    for node, name in enumerate(TARGETS, start=1):
        text += f"""
[joints.{name}]
bus = "can0"
protocol = "mit"
node_id = {node}
model = "AK10-9"
position_limits = [-3.14, 3.14]
velocity_limit = 30.0
torque_limit = 40.0
initial_setpoint = 0.0
[joints.{name}.drive]
timeout_ms = 100  # servoloop-sim's MIT command timeout
[joints.{name}.fault]
following_error = 3.5  # the arm starts hanging down: its first setpoint is up to 2.9 rad away
"""
    text += f"""
[groups.arm]
joints = ["shoulder", "elbow"]
[groups.arm.controller]
type = "gravity_pd"
urdf = "{URDF}"
kp = {KP}
kd = {KD}
gravity = [0.0, -9.81, 0.0]
"""
    return text


def test_gravity_pd_daemon_holds_the_simulated_arm(rig):
    sim = os.environ.get("SERVOLOOP_SIM_BIN") or tool_path("servoloop-sim")  # a build under test
    rig.sim = subprocess.Popen([sim, "--bus", "vcan0", "--robot", ROBOT], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    wait_for_output(rig.sim, "ready on vcan0 (motors: 2)", 30)
    config = rig.workdir / "robot.toml"
    config.write_text(config_text(rig.socket))
    rig.start_daemon_with(config)
    with rig.client() as c:
        for name, target in TARGETS.items():
            c.set_setpoint(name, target)

    def settled(s):
        return all(abs(j["position"] - TARGETS[j["name"]]) < 0.02 and abs(j["velocity"]) < 0.1 for j in s["joints"])

    status = rig.wait_status(settled, timeout=60, what="both arm joints at their setpoints")
    assert status["fault"] is None
    # The loop commands gravity_pd's kp e - kd v + g(q) on the state of the same telemetry record,
    # with g from Pinocchio (an independent peer) on the same URDF and gravity: exact to rounding.
    # The drives report the torque they apply, one reply old and quantized to the MIT torque
    # field's 12 bits while the arm still creeps: near the command, not equal to it.
    model = pin.buildModelFromUrdf(str(URDF))
    model.gravity.linear = np.array([0.0, -9.81, 0.0])
    joints = sorted(status["joints"], key=lambda j: list(TARGETS).index(j["name"]))
    q = np.array([j["position"] for j in joints])
    g = pin.computeGeneralizedGravity(model, model.createData(), q)
    for i, j in enumerate(joints):
        expected = KP[i] * (TARGETS[j["name"]] - j["position"]) - KD[i] * j["velocity"] + g[i]
        assert abs(j["command"] - expected) < 1e-6, (j, expected)
        assert abs(j["torque"] - j["command"]) < 1.0, j
    assert abs(g[0]) > 5.0, g  # the shoulder carries both links: a test that gravity is there
    rig.terminate(rig.daemon)
    out = rig.terminate(rig.sim, timeout=20)
    for node in (1, 2):
        assert f'"id":{node},"protocol":"mit"' in out, out
