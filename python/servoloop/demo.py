"""`servoloop demo`: one simulated MIT-mode motor held under closed-loop control over real SocketCAN.

The run has two halves. `run_session` needs vcan: it starts servoloop-sim and servoloopd as
separate processes on vcan0, commands a step of the joint through the control socket, and
leaves the daemon's telemetry CSV and final status in the output folder. `analyze` reads them
back and computes the report and the plot; it runs on the host, after the harness returns.
"""

from __future__ import annotations

import csv
import json
import math
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from . import client

JOINT = "joint1"
STEP_RAD = 1.0
HOLD_BEFORE_S = 0.5
RECORD_AFTER_S = 2.5
SETTLE_BAND = 0.02  # settled = within 2 % of the step

CONFIG_TEMPLATE = """\
# Written by servoloop: one AK80-6 under PID position control.
[loop]
rate_hz = {rate_hz}
feedback_timeout_ms = {feedback_timeout_ms}

[socket]
path = "{socket}"

[telemetry]
csv = "{csv}"

[buses.can0]
interface = "{iface}"

[joints.{joint}]
bus = "can0"
protocol = "mit"
node_id = {node_id}
model = "AK80-6"
position_limits = [-3.0, 3.0]
velocity_limit = 30.0
torque_limit = 6.0
initial_setpoint = 0.0

[joints.{joint}.drive]
timeout_ms = {drive_timeout_ms}

[joints.{joint}.controller]
type = "pid"
kp = 25.0
ki = 10.0
kd = 1.2
derivative = "measured"
anti_windup = "back_calculation"
"""


def demo_config(socket: str | Path, csv: str | Path, *, joint: str = JOINT, rate_hz: float = 1000,
                feedback_timeout_ms: int = 200, drive_timeout_ms: int = 100, iface: str = "vcan0",
                node_id: int = 1) -> str:
    """The demo's servoloopd config (TOML). The default feedback timeout is generous: the
    User-Mode Linux guest stalls for milliseconds at times. drive_timeout_ms states the simulated
    drive's own command timeout (servoloop-sim's default, 100 ms), which MIT drives cannot report.
    The vcan tests and tools/candump-demo.sh use it too."""
    return CONFIG_TEMPLATE.format(socket=socket, csv=csv, joint=joint, rate_hz=rate_hz,
                                  feedback_timeout_ms=feedback_timeout_ms, drive_timeout_ms=drive_timeout_ms,
                                  iface=iface, node_id=node_id)


SIM_MOTOR = "id=1,model=AK80-6,load_inertia=0.01,viscous=0.05,coulomb=0.05"


def tool_path(name: str) -> str:
    """An installed servoloop executable: next to this Python first (venv bin/), then PATH."""
    beside = Path(sys.executable).parent / name
    if beside.exists():
        return str(beside)
    found = shutil.which(name)
    if not found:
        raise FileNotFoundError(f"{name} not found: install servoloop with `pip install .` (README.md)")
    return found


def wait_for_output(proc: subprocess.Popen, needle: str, timeout: float) -> str:
    """Read proc's stdout until needle appears; return what was read. The process keeps running.

    Reads the pipe's file descriptor directly with select(), so a silent process cannot block
    the caller past the timeout.
    """
    fd = proc.stdout.fileno()
    deadline = time.monotonic() + timeout
    seen = b""
    while time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.05)
        if ready:
            chunk = os.read(fd, 65536)
            if not chunk:  # EOF: the process closed stdout (it exited)
                break
            seen += chunk
            if needle.encode() in seen:
                return seen.decode(errors="replace")
        elif proc.poll() is not None:
            break
    raise TimeoutError(f"{proc.args[0]}: no '{needle}' within {timeout} s (exit status {proc.poll()}); "
                       f"output:\n{seen.decode(errors='replace')}")


def _stop(proc: subprocess.Popen, timeout: float = 10.0) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out or ""


def run_session(out_dir: Path) -> dict:
    """Run sim + daemon on vcan0, step the joint, and return the daemon's final status."""
    out_dir.mkdir(parents=True, exist_ok=True)
    runtime_dir = Path(os.environ.get("SERVOLOOP_RUNTIME_DIR") or tempfile.mkdtemp(prefix="servoloop-"))
    socket_path = runtime_dir / "demo.sock"
    csv_path = out_dir / "telemetry.csv"
    config_path = out_dir / "demo.toml"
    config_path.write_text(demo_config(socket_path, csv_path.resolve()))

    sim = subprocess.Popen([tool_path("servoloop-sim"), "--bus", "vcan0", "--motor", SIM_MOTOR],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    daemon = None
    try:
        wait_for_output(sim, "ready", timeout=20)
        daemon = subprocess.Popen([tool_path("servoloopd"), "--config", str(config_path)],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        client.wait_for_socket(str(socket_path), timeout=20, proc=daemon)
        with client.Client(str(socket_path)) as c:
            time.sleep(HOLD_BEFORE_S)
            c.set_setpoint(JOINT, STEP_RAD)
            time.sleep(RECORD_AFTER_S)
            status = c.status()
        daemon_out = _stop(daemon)
        sim_out = _stop(sim)
    finally:
        for p in (daemon, sim):
            if p is not None and p.poll() is None:
                p.kill()
    (out_dir / "status.json").write_text(json.dumps(status, indent=2))
    (out_dir / "servoloopd.log").write_text(daemon_out)
    (out_dir / "servoloop-sim.log").write_text(sim_out)
    return status


@dataclass
class Report:
    step_rad: float
    final_error_rad: float
    overshoot_pct: float
    rise_time_s: float
    settling_time_s: float
    settled: bool
    cycles: int
    wake_latency_mean_us: float
    wake_latency_p99_us: float
    wake_latency_max_us: float
    compute_mean_us: float
    compute_max_us: float
    overruns: int
    missed_replies: int
    telemetry_dropped: int
    fault: str | None


# Telemetry columns that hold text: the fault by its status name ("none", "feedback_timeout", ...).
TEXT_COLUMNS = ("fault",)


def _read_csv(path: Path) -> dict[str, list[float]]:
    """The numeric columns of servoloopd's telemetry CSV (docs/daemon.md "Telemetry")."""
    with path.open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise RuntimeError(f"{path} holds no telemetry")
    return {k: [float(r[k]) for r in rows] for k in rows[0] if k not in TEXT_COLUMNS}


def step_metrics(t: list[float], setpoint: list[float], position: list[float]) -> tuple[float, float, float, float]:
    """(final error, overshoot %, 10-90 % rise time, 2 % settling time) of the last setpoint step."""
    steps = [i for i in range(1, len(setpoint)) if setpoint[i] != setpoint[i - 1]]
    change = steps[-1] if steps else 0
    y0, r = position[change], setpoint[-1]
    step = r - y0
    ys = position[change:]
    ts = [x - t[change] for x in t[change:]]
    final_error = r - position[-1]
    if step == 0:
        return final_error, 0.0, 0.0, 0.0
    normalized = [(y - y0) / step for y in ys]
    overshoot = max(0.0, (max(normalized) - 1.0) * 100.0)
    t10 = next((ts[i] for i, v in enumerate(normalized) if v >= 0.1), math.nan)
    t90 = next((ts[i] for i, v in enumerate(normalized) if v >= 0.9), math.nan)
    outside = [i for i, v in enumerate(normalized) if abs(v - 1.0) > SETTLE_BAND]
    settling = ts[outside[-1] + 1] if outside and outside[-1] + 1 < len(ts) else (0.0 if not outside else math.nan)
    return final_error, overshoot, t90 - t10, settling


def analyze(out_dir: Path, plot: bool = True) -> Report:
    data = _read_csv(out_dir / "telemetry.csv")
    status = json.loads((out_dir / "status.json").read_text())
    t, sp, pos = data["t_s"], data[f"{JOINT}.setpoint"], data[f"{JOINT}.position"]
    final_error, overshoot, rise, settling = step_metrics(t, sp, pos)
    timing, counters = status["timing"], status["counters"]
    step = sp[-1] - sp[0]
    settled = (not math.isnan(settling)) and abs(final_error) <= SETTLE_BAND * abs(step) and status["fault"] is None
    report = Report(
        step_rad=step, final_error_rad=final_error, overshoot_pct=overshoot, rise_time_s=rise,
        settling_time_s=settling, settled=settled, cycles=status["cycle"],
        wake_latency_mean_us=timing["wake_latency"]["mean_us"], wake_latency_p99_us=timing["wake_latency"]["p99_us"],
        wake_latency_max_us=timing["wake_latency"]["max_us"], compute_mean_us=timing["compute"]["mean_us"],
        compute_max_us=timing["compute"]["max_us"], overruns=timing["overruns"],
        missed_replies=counters["missed_replies"], telemetry_dropped=counters["telemetry_dropped"],
        fault=None if status["fault"] is None else status["fault"]["reason"])
    (out_dir / "report.json").write_text(json.dumps(asdict(report), indent=2))
    if plot:
        plot_run(data, out_dir / "demo.png")
    return report


def plot_run(data: dict[str, list[float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = data["t_s"]
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    ax1.plot(t, data[f"{JOINT}.setpoint"], "--", label="setpoint")
    ax1.plot(t, data[f"{JOINT}.position"], label="position (drive reply)")
    ax1.set_ylabel("position [rad]")
    ax1.legend(loc="lower right")
    ax1.grid(True)
    ax2.plot(t, data[f"{JOINT}.command"], label="commanded torque")
    ax2.plot(t, data[f"{JOINT}.torque"], label="drive-reported torque", alpha=0.7)
    ax2.set_ylabel("torque [N m]")
    ax2.set_xlabel("time [s]")
    ax2.legend(loc="upper right")
    ax2.grid(True)
    fig.suptitle("servoloop demo: AK80-6 (simulated) over SocketCAN vcan0, PID at 1 kHz")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def format_report(r: Report) -> str:
    rows = [
        ("step", f"{r.step_rad:.3f} rad"),
        ("final error", f"{r.final_error_rad * 1e3:.2f} mrad"),
        ("overshoot", f"{r.overshoot_pct:.1f} %"),
        ("rise time (10-90 %)", f"{r.rise_time_s * 1e3:.0f} ms"),
        ("settling time (2 %)", f"{r.settling_time_s * 1e3:.0f} ms"),
        ("cycles", f"{r.cycles}"),
        ("wake-up latency", f"mean {r.wake_latency_mean_us:.0f} us, p99 {r.wake_latency_p99_us:.0f} us, max {r.wake_latency_max_us:.0f} us"),
        ("compute per cycle", f"mean {r.compute_mean_us:.0f} us, max {r.compute_max_us:.0f} us"),
        ("overruns", f"{r.overruns}"),
        ("missed replies", f"{r.missed_replies} joint-cycles"),
        ("telemetry dropped", f"{r.telemetry_dropped}"),
        ("fault", r.fault or "none"),
        ("result", "SETTLED" if r.settled else "NOT SETTLED"),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def main(out_dir: str, inside: bool = False, quiet: bool = False) -> tuple[int, dict | None]:
    """Run the demo: (exit status, the report as a dict, or None when the run on vcan failed).
    Prints the report unless quiet; `inside` is the half that runs on vcan (no report)."""
    from . import vcan

    out = Path(out_dir).resolve()
    if inside or vcan.has_vcan(["vcan0"]):
        run_session(out)
        if inside:
            return 0, None
    else:
        rc = vcan.run([sys.executable, "-m", "servoloop.cli", "demo", "--inside", "--out", str(out)], count=1,
                      timeout=300)
        if rc != 0:
            if not quiet:
                print(f"servoloop demo: the run on vcan failed (exit {rc})", file=sys.stderr)
            return rc, None
    report = analyze(out)
    if not quiet:
        print("servoloop demo: one MIT-mode motor (servoloop-sim) under servoloopd over SocketCAN")
        print(format_report(report))
        print(f"  files: {out}/telemetry.csv, {out}/demo.png, {out}/report.json")
    return (0 if report.settled else 1), asdict(report)
