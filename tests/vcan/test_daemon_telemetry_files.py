"""Telemetry files with the real daemon on vcan: a restart on the same config renames the previous
run's CSV aside, byte for byte, and records the new run at the configured path; status reports
the writer's counters, and a fault fsyncs the file while the daemon runs on; a symlink at the CSV
path makes servoloopd exit 3 naming it, with neither the link nor its target touched. The guest
is slow: deadlines are generous."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

from servoloop.demo import tool_path


def _stop(rig) -> dict:
    """SIGTERM the daemon; the final status it prints (checked for a clean exit)."""
    out = rig.terminate(rig.daemon, timeout=60)
    assert rig.daemon.returncode == 0, out
    assert "servoloopd: stopped; drives disabled; telemetry records" in out, out
    return json.loads(out.strip().splitlines()[-1])


def _rotated_name(path) -> str:
    """The name the daemon gives a previous CSV: <stem>.<mtime UTC>.csv."""
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(path.stat().st_mtime))
    return f"{path.stem}.{stamp}{path.suffix}"


def _rows_written(n: int):
    return lambda s: s["telemetry"]["rows_written"] >= n


def test_a_restart_keeps_the_previous_csv_renamed_and_byte_identical(rig):
    rig.start_sim()
    rig.start_daemon()
    status = rig.wait_status(_rows_written(100), 120, "100 rows written")
    assert status["telemetry"]["path"] == str(rig.csv)
    assert status["telemetry"]["rotated_to"] is None, "nothing was there before"
    first = _stop(rig)["telemetry"]
    assert first["rows_written"] == first["records"] >= 100, first
    assert (first["rows_lost"], first["write_errors"], first["last_error"]) == (0, 0, None), first
    assert first["fsyncs"] >= 1, "synced on stop"
    previous = rig.csv.read_bytes()
    assert len(previous) == first["bytes_written"]
    rotated = rig.workdir / _rotated_name(rig.csv)

    rig.start_daemon_with(rig.workdir / "rig.toml")  # the same config, the same csv path
    status = rig.wait_status(_rows_written(20), 120, "20 rows written by the second run")
    assert status["telemetry"]["rotated_to"] == str(rotated)
    assert rotated.read_bytes() == previous
    second = _stop(rig)["telemetry"]
    lines = rig.csv.read_text().splitlines()
    assert lines[0] == previous.decode().splitlines()[0], "the new file starts with the header"
    assert len(lines) == 1 + second["rows_written"] and second["rows_written"] >= 20
    assert sorted(p.name for p in rig.workdir.glob("telemetry*")) == sorted([rig.csv.name, rotated.name])


def test_a_fault_is_synced_to_disk_while_the_daemon_runs_on(rig):
    rig.start_sim()
    rig.start_daemon()
    before = rig.wait_status(_rows_written(50), 120, "50 rows written")["telemetry"]
    assert before["fsyncs"] == 0, "no fsync per row"
    rig.sim.send_signal(signal.SIGKILL)  # the drive falls silent: feedback_timeout
    rig.sim.wait()
    status = rig.wait_status(lambda s: s["state"] == "fault" and s["telemetry"]["fsyncs"] >= 1, 120,
                             "the fault and its fsync")
    assert status["fault"]["reason"] == "feedback_timeout"
    faults = [line.split(",")[5] for line in rig.csv.read_text().splitlines()[1:]]
    assert "feedback_timeout" in faults, "the fault's rows are in the file before any stop"
    final = _stop(rig)["telemetry"]
    assert final["fsyncs"] == status["telemetry"]["fsyncs"] + 1, "and once more on stop"


def test_a_symlink_at_the_csv_path_exits_3_and_touches_nothing(rig):
    target = rig.workdir / "precious.txt"
    target.write_bytes(b"not telemetry\n")
    rig.csv.symlink_to(target)
    config = rig.write_config()
    proc = subprocess.run([tool_path("servoloopd"), "--config", str(config)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 3, proc.stdout + proc.stderr
    assert f"servoloopd: telemetry: '{rig.csv}' is a symbolic link; not following it" in proc.stderr, proc.stderr
    assert rig.csv.is_symlink() and os.readlink(rig.csv) == str(target)
    assert target.read_bytes() == b"not telemetry\n"
    assert sorted(p.name for p in rig.workdir.iterdir()) == ["precious.txt", "rig.toml", "telemetry.csv"]
