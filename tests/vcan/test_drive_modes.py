"""Drive-side control end to end: servoloopd runs an MIT, an ODrive and a CiA 402 joint under
controller type drive_position (then drive_velocity) against one servoloop-sim process serving a
drive of each protocol. Every joint follows its setpoint with its drive's own loop, and the frames
on the wire are each mode's, decoded by peers, not by our code: cantools with the MIT DBC
(p_des, kp, kd as configured), cantools with ODrive's DBC (Set_Input_Pos / Set_Input_Vel, the
gains of Set_Pos_Gain / Set_Vel_Gains), canopen's PDO decoding of the CiA 402 RPDOs with 6061h
read over SDO (8 = CSP, 9 = CSV).

Asserts settled values and frame contents, not timing (the harness's guest has slow syscalls).
Run: tools/vcan-run --count 2 --timeout 900 -- .venv/bin/python -m pytest -q tests/vcan/test_drive_modes.py
"""

from __future__ import annotations

import csv as csvlib
import math
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from servoloop.demo import tool_path, wait_for_output
from conftest import DATA, REPO

can = pytest.importorskip("can")
cantools = pytest.importorskip("cantools")
canopen = pytest.importorskip("canopen")
pin = pytest.importorskip("pinocchio")

ODRIVE_DB = cantools.database.load_file(str(REPO / "share" / "dbc" / "odrive-cansimple-0.6.dbc"))
MIT_DB = cantools.database.load_file(str(DATA / "mit_ak80_6.dbc"))
EDS = str(REPO / "share" / "eds" / "servoloop-sim-cia402.eds")
PLANT = "load_inertia=0.01,viscous=0.05,coulomb=0.05"
SIM_MOTORS = [f"protocol=mit,bus=vcan0,id=1,model=AK80-6,{PLANT}",
              f"protocol=odrive,bus=vcan1,id=3,encoder_ms=1,{PLANT}",
              f"protocol=cia402,bus=vcan1,id=5,{PLANT}"]
TARGETS = {"mit1": 0.6, "odrive3": 0.8, "cia5": 1.0}  # [rad]
# MIT's velocity mode is a damper about v_des: it droops by (viscous v + coulomb) / kd, and the
# supervised position (the velocity's integral) drifts from the joint by as much; kd = 2 keeps
# that at 0.05 rad/s for this load.
MIT_GAINS = {"drive_position": "kp = [20.0]\nkd = [0.6]", "drive_velocity": "kd = [2.0]"}
ODRIVE_GAINS = "kp = [8.0]\nkd = [0.1]\nki = [0.5]"


def joint_table(name: str, bus: str, protocol: str, node: int, model: str | None, position_limit: float,
                velocity_limit: float, torque_limit: float, timeout_ms: int) -> str:
    """[joints.<name>] held where it is at enable, and its [drive] table."""
    return f"""
[joints.{name}]
bus = "{bus}"
protocol = "{protocol}"
node_id = {node}
{f'model = "{model}"' if model else ""}
position_limits = [{-position_limit}, {position_limit}]
velocity_limit = {velocity_limit}
torque_limit = {torque_limit}
initial_setpoint = "hold"
[joints.{name}.drive]
timeout_ms = {timeout_ms}
"""


def config_text(socket: str, controller: str) -> str:
    # Command timeouts of 200 ms: the guest's scheduling stalls of tens of ms would otherwise trip
    # the simulated ODrive's watchdog (as tests/vcan/test_daemon_faults.py's mixed config).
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
    joints = [("mit1", "can0", "mit", 1), ("odrive3", "can1", "odrive", 3), ("cia5", "can1", "cia402", 5)]
    for name, bus, protocol, node in joints:
        gains = {"mit": MIT_GAINS[controller], "odrive": ODRIVE_GAINS if controller == "drive_position" else "kd = [0.1]\nki = [0.5]",
                 "cia402": ""}[protocol]
        text += joint_table(name, bus, protocol, node, "AK80-6" if protocol == "mit" else None, 3.0, 30.0, 3.0, 200)
        text += f"""[joints.{name}.controller]
type = "{controller}"
{gains}
"""
        if controller == "drive_position":
            text += f"[joints.{name}.trajectory]\nmax_velocity = 2.0\nmax_acceleration = 10.0\nmax_jerk = 100.0\n"
    return text


class Capture:
    """Every frame on a vcan interface while it runs (python-can's own socket)."""

    def __init__(self, channel: str):
        self.bus = can.Bus(interface="socketcan", channel=channel)
        self.reader = can.BufferedReader()
        self.notifier = can.Notifier(self.bus, [self.reader])

    def frames(self) -> list:
        out = []
        while (m := self.reader.get_message(0)) is not None:
            out.append(m)
        return out

    def frames_in(self, t0: float, t1: float, timeout: float = 20.0) -> list:
        """The frames received between t0 and t1 (time.time()), waiting for the reader to catch up:
        in a loaded guest python-can's thread can lag the bus by seconds."""
        out, deadline = [], time.monotonic() + timeout
        while time.monotonic() < deadline:
            while (m := self.reader.get_message(0.05)) is not None:
                if m.timestamp >= t1:
                    return out
                if m.timestamp >= t0:
                    out.append(m)
        return out

    def close(self) -> None:
        self.notifier.stop()
        self.bus.shutdown()


def odrive_decoded(frames, name: str, node: int = 3) -> list[dict]:
    msg = ODRIVE_DB.get_message_by_name(name)
    return [ODRIVE_DB.decode_message(msg.frame_id, bytes(f.data))
            for f in frames if not f.is_remote_frame and f.arbitration_id == (node << 5) | msg.frame_id]


def run(rig, controller: str, setpoints: dict[str, tuple[float, float]], settled):
    rig.sim = subprocess.Popen([tool_path("servoloop-sim"), *[a for m in SIM_MOTORS for a in ("--motor", m)]],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wait_for_output(rig.sim, "ready on vcan0,vcan1", 30)
    config = rig.workdir / "modes.toml"
    config.write_text(config_text(rig.socket, controller))
    can0, can1 = Capture("vcan0"), Capture("vcan1")
    try:
        rig.start_daemon_with(config)
        enable_frames = can1.frames()
        with rig.client() as c:
            for name, (position, velocity) in setpoints.items():
                c.request("set", joint=name, position=position, velocity=velocity)
        status = rig.wait_status(settled, timeout=30, what=f"every joint settled under {controller}")
        t0 = time.time()  # the 0.3 s of frames after settling, however late the reader gets them
        return status, enable_frames, can0.frames_in(t0, t0 + 0.3), can1.frames_in(t0, t0 + 0.3)
    finally:
        can0.close()
        can1.close()


def rpdos_by_canopen(rig, frames):
    """The CiA 402 node's RPDOs as canopen decodes them with the mapping it reads from the node
    over SDO, and its mode of operation display (6061h). The daemon is stopped first: beside its
    running loop canopen's SDO uploads got no answer within 3 s in the guest (not pinned down;
    without it they answer at once). Stopping disables the drive but leaves its mode and PDO
    mapping as the daemon's set-up wrote them."""
    rig.terminate(rig.daemon)
    bus = can.Bus(interface="socketcan", channel="vcan1")
    network = canopen.Network(bus)
    network.connect()
    try:
        node = canopen.RemoteNode(5, EDS)
        node.sdo.RESPONSE_TIMEOUT = 3.0  # the guest answers late while the daemon's loop runs
        network.add_node(node)
        mode = node.sdo[0x6061].raw
        node.rpdo.read()  # the mapping the daemon configured at set-up
        decoded = []
        for f in frames:
            for pdo in node.rpdo.map.values():
                if pdo.enabled and f.arbitration_id == pdo.cob_id:
                    pdo.on_message(f.arbitration_id, bytes(f.data), f.timestamp)
                    decoded.append({v.od.name: v.raw for v in pdo.map})
        return mode, decoded
    finally:
        network.disconnect()


def test_drive_position_on_every_protocol(rig):
    def settled(s):
        return all(abs(j["position"] - TARGETS[j["name"]]) < 0.03 and abs(j["velocity"]) < 0.1 for j in s["joints"])

    status, enable, can0, can1 = run(rig, "drive_position", {n: (p, 0.0) for n, p in TARGETS.items()}, settled)
    assert status["fault"] is None
    # MIT: p_des = the setpoint with the configured kp, kd in every frame (cantools, the model's DBC).
    mit = [MIT_DB.decode_message("MitCommand", bytes(f.data)) for f in can0 if f.arbitration_id == 1 and f.dlc == 8
           and bytes(f.data[:7]) != b"\xff" * 7]
    assert mit, "MIT commands on vcan0"
    assert all(abs(m["Kp"] - 20.0) < 0.13 and abs(m["Kd"] - 0.6) < 0.002 for m in mit)
    assert abs(mit[-1]["Position"] - TARGETS["mit1"]) < 0.001
    # ODrive: the gains went out at enable (pos_gain = kp / kd, vel_gain = kd * 2 pi), then
    # Set_Input_Pos in every cycle, no Set_Input_Torque.
    pos_gain = odrive_decoded(enable, "Set_Pos_Gain")
    vel_gains = odrive_decoded(enable, "Set_Vel_Gains")
    assert pos_gain and abs(pos_gain[-1]["Pos_Gain"] - 80.0) < 1e-4
    assert vel_gains and abs(vel_gains[-1]["Vel_Gain"] - 0.1 * 2 * math.pi) < 1e-5
    assert abs(vel_gains[-1]["Vel_Integrator_Gain"] - 0.5 * 2 * math.pi) < 1e-5
    inputs = odrive_decoded(can1, "Set_Input_Pos")
    assert len(inputs) > 10  # 0.3 s of cycles, as many as the guest lets python-can read
    assert abs(inputs[-1]["Input_Pos"] * 2 * math.pi - TARGETS["odrive3"]) < 1e-5
    assert not odrive_decoded(can1, "Set_Input_Torque")
    # CiA 402: cyclic synchronous position, target 607Ah in RPDO1, offsets 60B1h/60B2h in RPDO2.
    mode, rpdos = rpdos_by_canopen(rig, can1)
    assert mode == 8
    targets = [r["Target position"] for r in rpdos if "Target position" in r]
    assert targets and abs(targets[-1] / 65536 * 2 * math.pi - TARGETS["cia5"]) < 1e-3
    assert any("Velocity offset" in r and "Torque offset" in r for r in rpdos)


def test_drive_velocity_on_every_protocol(rig):
    speed = 1.0  # [rad/s]

    def settled(s):
        return all(abs(j["velocity"] - speed) < 0.15 for j in s["joints"])

    status, enable, can0, can1 = run(rig, "drive_velocity", {n: (0.0, speed) for n in TARGETS}, settled)
    assert status["fault"] is None, "the supervised position is the velocity's integral, not the client's 0"
    mit = [MIT_DB.decode_message("MitCommand", bytes(f.data)) for f in can0 if f.arbitration_id == 1 and f.dlc == 8
           and bytes(f.data[:7]) != b"\xff" * 7]
    assert mit and all(m["Kp"] == 0 and abs(m["Kd"] - 2.0) < 0.002 for m in mit[-20:])
    assert abs(mit[-1]["Velocity"] - speed) < 0.04
    vel = odrive_decoded(can1, "Set_Input_Vel")
    assert vel and abs(vel[-1]["Input_Vel"] * 2 * math.pi - speed) < 1e-5
    assert not odrive_decoded(enable, "Set_Pos_Gain"), "velocity mode sends no position gain"
    mode, rpdos = rpdos_by_canopen(rig, can1)
    assert mode == 9
    velocities = [r["Target velocity"] for r in rpdos if "Target velocity" in r]
    assert velocities and abs(velocities[-1] / 65536 * 2 * math.pi - speed) < 1e-3


# --- the planar2 arm: drive-side position control with and without the model's feedforward ---

URDF = REPO / "tests" / "data" / "urdf" / "planar2.urdf"
# Gravity in the arm's plane; AK10-9 actuators (their 65 N m lift the arm through horizontal).
# It starts at rest hanging down (a horizontal start would swing for tens of seconds).
ROBOT = f"urdf={URDF},ids=1:2,gravity=0:-9.81:0,viscous=0.5,model=AK10-9,position=-1.5707963:0"
ARM_JOINTS = ("shoulder", "elbow")
LIFT = (1.0, 0.6)  # [rad] from where the arm hangs


def arm_config(socket: str, csv: Path, feedforward: str) -> str:
    text = f"""
[loop]
rate_hz = 500
feedback_timeout_ms = 400
[socket]
path = "{socket}"
[telemetry]
csv = "{csv}"
[buses.can0]
interface = "vcan0"
"""
    for node, name in enumerate(ARM_JOINTS, start=1):
        text += joint_table(name, "can0", "mit", node, "AK10-9", 3.14, 20.0, 60.0, 100)
        text += f"""[joints.{name}.trajectory]
max_velocity = 1.5
max_acceleration = 6.0
max_jerk = 60.0
"""
    return text + f"""
[groups.arm]
joints = {list(ARM_JOINTS)}
[groups.arm.controller]
type = "drive_position"
feedforward = "{feedforward}"
kp = [200.0, 200.0]
kd = [4.0, 4.0]
urdf = "{URDF}"
gravity = [0.0, -9.81, 0.0]
"""


def lift(rig, feedforward: str) -> tuple[float, dict]:
    """The largest |setpoint - position| of either joint over the lift (from the telemetry CSV),
    and the status once settled."""
    rig.sim = subprocess.Popen([tool_path("servoloop-sim"), "--bus", "vcan0", "--robot", ROBOT],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wait_for_output(rig.sim, "ready on vcan0 (motors: 2)", 30)
    csv = rig.workdir / f"arm-{feedforward}.csv"
    config = rig.workdir / f"arm-{feedforward}.toml"
    config.write_text(arm_config(rig.socket, csv, feedforward))
    rig.start_daemon_with(config)
    start = {j["name"]: j["position"] for j in rig.status()["joints"]}
    targets = {name: start[name] + d for name, d in zip(ARM_JOINTS, LIFT)}
    with rig.client() as c:
        for name, target in targets.items():
            c.request("set", joint=name, position=target)

    # The move is over once the setpoint stands at the target; without feedforward the arm sags
    # below it (kp e = g) and the lightly damped PD (kd is capped by AK10-9's 0..5 field) rings.
    def settled(s):
        return all(abs(j["setpoint"] - targets[j["name"]]) < 1e-4 for j in s["joints"])

    rig.wait_status(settled, timeout=60, what=f"the arm lifted (feedforward {feedforward})")
    time.sleep(1.0)  # the setpoint's last approach (qdd_d != 0) is over
    status = rig.status()
    # The stop sequence that follows lets the arm down (damp): only the cycles up to here count.
    last_cycle = status["cycle"]
    rig.terminate(rig.daemon)
    rig.terminate(rig.sim)
    with csv.open(newline="") as f:
        rows = list(csvlib.DictReader(f))
    rows = [r for r in rows if int(r["cycle"]) <= last_cycle]
    worst = max(abs(float(r[f"{n}.setpoint"]) - float(r[f"{n}.position"])) for r in rows for n in ARM_JOINTS)
    if trace_dir := os.environ.get("SERVOLOOP_TRACE_DIR"):  # tools/plot_control_modes.py --vcan
        with (Path(trace_dir) / f"vcan-{feedforward}.csv").open("w", newline="") as f:
            out = csvlib.writer(f)
            out.writerow(["t_s"] + [f"{n}_{c}" for n in ARM_JOINTS for c in ("setpoint", "position")])
            t0 = float(rows[0]["t_s"])
            for r in rows:
                out.writerow([float(r["t_s"]) - t0] + [r[f"{n}.{c}"] for n in ARM_JOINTS for c in ("setpoint", "position")])
    return worst, status


def test_the_arm_tracks_its_lift_better_with_inverse_dynamics_feedforward(rig):
    worst_none, _ = lift(rig, "none")
    worst_full, status = lift(rig, "inverse_dynamics")
    print(f"planar2 lift on vcan: max tracking error none {worst_none:.4f} rad, inverse_dynamics {worst_full:.4f} rad")
    assert worst_full < 0.5 * worst_none, (worst_full, worst_none)  # the margin docs/control-modes.md states
    # At rest the feedforward is the arm's gravity at the setpoint: Pinocchio on the same URDF.
    model = pin.buildModelFromUrdf(str(URDF))
    model.gravity.linear = np.array([0.0, -9.81, 0.0])
    joints = sorted(status["joints"], key=lambda j: ARM_JOINTS.index(j["name"]))
    g = pin.computeGeneralizedGravity(model, model.createData(), np.array([j["setpoint"] for j in joints]))
    for i, j in enumerate(joints):
        assert abs(j["command"] - g[i]) < 1e-6, (j, g)
    assert abs(g[0]) > 5.0, g
