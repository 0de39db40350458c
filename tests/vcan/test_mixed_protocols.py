"""One servoloopd running joints of different drive protocols on two vcan channels at once, against
one servoloop-sim process that serves a drive of each protocol: every joint reaches its setpoint
under the daemon's PID, and the status reports every bus."""

from __future__ import annotations

import subprocess


from servoloop.demo import tool_path, wait_for_output

PLANT = "load_inertia=0.01,viscous=0.05,coulomb=0.05"

# (joint, bus, protocol, node id, simulator spec, extra joint keys)
JOINTS = [
    ("mit1", "can0", "mit", 1, f"protocol=mit,bus=vcan0,id=1,model=AK80-6,{PLANT}", 'model = "AK80-6"'),
    ("odrive3", "can1", "odrive", 3, f"protocol=odrive,bus=vcan1,id=3,encoder_ms=1,{PLANT}", ""),
    # ODrive node 3 uses ids 0x60..0x7F; CANopen node 5 uses 0x085, 0x185.., 0x205.., 0x585, 0x605,
    # 0x705 and the SYNC 0x080 (= ODrive node 4 cmd 0): no id is shared on vcan1.
    ("cia5", "can1", "cia402", 5, f"protocol=cia402,bus=vcan1,id=5,{PLANT}", ""),
]


def config_text(socket: str, joints) -> str:
    text = f"""
[loop]
rate_hz = 500
feedback_timeout_ms = 400
[socket]
path = "{socket}"
[buses.can0]
interface = "vcan0"
[buses.can1]
interface = "vcan1"
"""
    for name, bus, protocol, node, _, extra in joints:
        text += f"""
[joints.{name}]
bus = "{bus}"
protocol = "{protocol}"
node_id = {node}
{extra}
position_limits = [-3.0, 3.0]
velocity_limit = 30.0
torque_limit = 6.0
initial_setpoint = 0.0
[joints.{name}.controller]
type = "pid"
kp = 25.0
ki = 5.0
kd = 1.2
"""
        if protocol == "mit":  # its own command timeout cannot be read over CAN: servoloop-sim's
            text += f"[joints.{name}.drive]\ntimeout_ms = 100\n"
    return text


def test_one_daemon_runs_every_protocol_on_two_channels(rig):
    specs = [arg for j in JOINTS for arg in ("--motor", j[4])]
    rig.sim = subprocess.Popen([tool_path("servoloop-sim"), *specs], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    wait_for_output(rig.sim, "ready on vcan0,vcan1", 30)
    config = rig.workdir / "mixed.toml"
    config.write_text(config_text(rig.socket, JOINTS))
    rig.start_daemon_with(config)
    targets = {name: 0.4 + 0.2 * i for i, (name, *_rest) in enumerate(JOINTS)}
    with rig.client() as c:
        for name, target in targets.items():
            c.set_setpoint(name, target)

    def settled(s):
        return all(abs(j["position"] - targets[j["name"]]) < 0.02 and abs(j["velocity"]) < 0.1 for j in s["joints"])

    status = rig.wait_status(settled, timeout=30, what="every joint at its setpoint")
    assert status["fault"] is None
    assert [b["name"] for b in status["buses"]] == ["can0", "can1"]
    assert all(b["state"] == "ok" for b in status["buses"])
    assert status["buses"][1]["sync_frames"] > 0, "CiA 402 drives on can1: the loop sends SYNC there"
    assert status["buses"][0]["sync_frames"] == 0
    rig.terminate(rig.daemon)
    out = rig.terminate(rig.sim, timeout=20)
    for _, _, protocol, node, *_ in JOINTS:
        assert f'"id":{node},"protocol":"{protocol}"' in out, out
