"""`servoloop record`, `servoloop status --watch` and `Client.stream()` against a real
`servoloopd --simulate` (no CAN anywhere): two joints on two buses (an MIT actuator on can0, a
CiA 402 drive on can1), each held at its own setpoint. Every format is read back by its own peer:
the mcap reader (every message checked against its channel's JSON schema with jsonschema),
pyarrow for Parquet, the csv module for CSV, python-can's BLF/ASC/candump readers and cantools
for the raw frames; servoloop.telemetry.load() must read the same. Bad input: an existing output,
Ctrl-C, a full disk, a subscriber that never reads, bad subscribe arguments."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import signal
import socket
import subprocess
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pytest

from servoloop import client, telemetry
from servoloop.demo import tool_path
from test_daemon_simulate import JOINT_KEYS, PID, SimDaemon

mcap_reader = pytest.importorskip("mcap.reader")
jsonschema = pytest.importorskip("jsonschema")
pq = pytest.importorskip("pyarrow.parquet")
can = pytest.importorskip("can")
cantools = pytest.importorskip("cantools")

RATE_HZ = 500
TELEMETRY_DECIMATION = 2
HELD = {"mit1": 0.5, "cia5": -0.4}

# TPDO1 of CiA 402 node 5 as the daemon maps it (docs/protocols/cia402.md): statusword 6041h, then
# position actual 6064h in increments, 65536 a revolution (608Fh default) -> rad.
CIA_TPDO1_DBC = f"""VERSION ""
BU_: Master Drive5
BO_ 389 TPDO1_node5: 6 Drive5
 SG_ Statusword : 0|16@1+ (1,0) [0|65535] "" Master
 SG_ Position_actual : 16|32@1- ({2 * np.pi / 65536!r},0) [0|0] "rad" Master
"""


def two_bus_config(sock: Path) -> str:
    return f"""
[loop]
rate_hz = {RATE_HZ}
feedback_timeout_ms = 400
[telemetry]
decimation = {TELEMETRY_DECIMATION}
[socket]
path = "{sock}"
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
[joints.cia5]
bus = "can1"
protocol = "cia402"
node_id = 5
{JOINT_KEYS}[joints.cia5.controller]
{PID}
"""


def start_daemon(folder: Path) -> SimDaemon:
    config = folder / "rec.toml"
    config.write_text(two_bus_config(folder / "rec.sock"))
    d = SimDaemon(config, folder / "rec.sock")
    with client.Client(d.socket) as c:
        for joint, position in HELD.items():
            c.set_setpoint(joint, position)
    d.wait_positions(HELD, 0.02, 30)
    # The buses' load is measured over whole seconds: the first is in once it is non-zero.
    assert wait_until(lambda: all(b["load_percent"] > 0 for b in d.status()["buses"]))
    return d


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    d = start_daemon(tmp_path_factory.mktemp("record"))
    yield d
    d.kill()


def record(d: SimDaemon, *args, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([tool_path("servoloop"), "record", "--socket", d.socket, *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


def start_recording(d: SimDaemon, *args) -> subprocess.Popen:
    return subprocess.Popen([tool_path("servoloop"), "record", "--socket", d.socket, *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_until(what, timeout: float = 30, every: float = 0.05):
    deadline = time.monotonic() + timeout
    while True:
        got = what()
        if got or time.monotonic() > deadline:
            return got
        time.sleep(every)


def check_run_header(h: dict) -> None:
    """What every recording's header says, each checked against the daemon or computed apart."""
    assert h["format"] == "servoloop.recording/1"
    assert h["servoloop_version"] == version("servoloop")
    assert h["clock"] == "CLOCK_MONOTONIC"
    assert h["config"]["loop"]["rate_hz"] == RATE_HZ
    assert h["config"]["joints"]["cia5"]["controller"]["kp"] == 25.0
    canonical = json.dumps(h["config"], sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    assert h["config_sha256"] == hashlib.sha256(canonical.encode()).hexdigest()
    assert [j["name"] for j in h["joints"]] == ["mit1", "cia5"]
    assert [(j["protocol"], j["bus"], j["node_id"]) for j in h["joints"]] == [("mit", "can0", 1), ("cia402", "can1", 5)]
    assert [b["name"] for b in h["buses"]] == ["can0", "can1"]
    assert h["units"]["mit1.position"] == "rad" and h["units"]["cia5.velocity"] == "rad/s"
    assert h["units"]["cia5.torque"] == "N m" and h["units"]["t_ns"] == "ns"
    assert h["telemetry_decimation"] == TELEMETRY_DECIMATION
    # started_utc is the daemon's CLOCK_REALTIME at subscription; the offset maps t_ns onto it.
    started = time.mktime(time.strptime(h["started_utc"][:19], "%Y-%m-%dT%H:%M:%S")) - time.timezone
    assert abs(started - time.time()) < 600
    assert abs((h["subscribed_monotonic_ns"] + h["realtime_offset_ns"]) * 1e-9 - started) < 2


def check_held_records(rec: np.ndarray, step: int, h: dict, duration_s: float) -> None:
    assert len(rec) > 0
    cycles = rec["cycle"].astype(np.int64)
    assert (np.diff(cycles) == step).all(), f"every {step}th cycle, none lost: {np.unique(np.diff(cycles))}"
    assert (np.diff(rec["t_ns"]) == step * 1_000_000_000 // RATE_HZ).all()
    assert rec["t_ns"][-1] < h["subscribed_monotonic_ns"] + duration_s * 1e9, "--duration on the daemon's clock"
    assert set(rec["state"]) == {"running"} and set(rec["fault"]) == {"none"}
    for joint, position in HELD.items():
        assert (rec[f"{joint}.setpoint"] == position).all()
        assert np.abs(rec[f"{joint}.position"] - position).max() < 0.02
    assert (rec["can1.load_percent"] > 0).all()


# --- telemetry: each format by its own reader --------------------------------------------------


def test_mcap_opens_with_the_mcap_reader_and_every_message_is_valid_under_its_json_schema(daemon, tmp_path):
    out = tmp_path / "run.mcap"
    r = record(daemon, "--duration", 1, "-o", out)
    assert r.returncode == 0, r.stderr
    assert "1 s recorded" in r.stderr
    with open(out, "rb") as f:
        reader = mcap_reader.make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "the file has its summary and footer"
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == {"/joint_states", "/setpoints", "/commands", "/timing", "/bus_health", "/faults"}
        assert {summary.schemas[c.schema_id].name for c in topics.values()} >= {"foxglove.Log"}
        assert all(c.message_encoding == "json" for c in topics.values())
        assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
        schemas = {sid: json.loads(s.data) for sid, s in summary.schemas.items()}
        for s in schemas.values():
            jsonschema.Draft202012Validator.check_schema(s)
        (meta,) = [m for m in reader.iter_metadata() if m.name == "servoloop.header"]
        header = json.loads(meta.metadata["json"])
        assert meta.metadata["config_sha256"] == header["config_sha256"]
        by_topic: dict[str, list] = {t: [] for t in topics}
        for schema, channel, message in reader.iter_messages():
            msg = json.loads(message.data)
            jsonschema.validate(msg, schemas[schema.id])
            stamp = msg["timestamp"]
            assert stamp["sec"] * 1_000_000_000 + stamp["nsec"] == message.log_time
            by_topic[channel.topic].append((message.log_time, msg))
    check_run_header(header)
    timing = by_topic["/timing"]
    n = len(timing)
    assert all(len(by_topic[t]) == n for t in ("/joint_states", "/setpoints", "/commands", "/bus_health"))
    assert [m["state"] for _, m in timing] == ["running"] * n
    assert all(log_time - header["realtime_offset_ns"] == m["t_ns"] for log_time, m in timing), "log time is UTC"
    assert len(by_topic["/faults"]) == 1, "one foxglove.Log: the state at the start"
    assert by_topic["/faults"][0][1]["message"].startswith("state running, fault none")
    positions = np.array([m["joints"]["mit1"]["position"] for _, m in by_topic["/joint_states"]])
    # servoloop.telemetry.load reads the same records.
    loaded = telemetry.load(out)
    assert loaded.header == header
    check_held_records(loaded.records, TELEMETRY_DECIMATION, header, 1.0)
    assert list(loaded.records["cycle"]) == [m["cycle"] for _, m in timing]
    np.testing.assert_array_equal(loaded.records["mit1.position"], positions)


def test_parquet_reads_back_with_pyarrow_with_names_for_states_and_the_run_header(daemon, tmp_path):
    out = tmp_path / "run.parquet"
    r = record(daemon, "--duration", 1, "--decimation", 5, "-o", out)
    assert r.returncode == 0, r.stderr
    table = pq.read_table(out)
    header = json.loads(table.schema.metadata[b"servoloop.header"])
    check_run_header(header)
    assert header["subscription"]["decimation"] == 5
    assert table.column_names[:6] == ["t_ns", "cycle", "wake_latency_us", "compute_us", "state", "fault"]
    assert {"mit1.position", "cia5.torque", "cia5.feedback_age", "can0.load_percent"} <= set(table.column_names)
    assert set(table.column("state").to_pylist()) == {"running"}
    assert str(table.schema.field("t_ns").type) == "int64"
    assert table.num_rows > 0
    loaded = telemetry.load(out)
    check_held_records(loaded.records, 5 * TELEMETRY_DECIMATION, header, 1.0)
    np.testing.assert_array_equal(loaded.records["cia5.position"], table.column("cia5.position").to_numpy())
    assert list(loaded.records["cycle"]) == table.column("cycle").to_pylist()


def test_csv_reads_back_with_the_csv_module(daemon, tmp_path):
    out = tmp_path / "run.csv"
    r = record(daemon, "--duration", 1, "--json", "-o", out)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    with open(out, newline="") as f:
        first = f.readline()
        assert first.startswith("# ")
        header = json.loads(first[2:])
        rows = list(csv.DictReader(f))
    check_run_header(header)
    assert rows and {r["state"] for r in rows} == {"running"} and {r["fault"] for r in rows} == {"none"}
    assert {float(r["cia5.setpoint"]) for r in rows} == {HELD["cia5"]}
    loaded = telemetry.load(out)
    check_held_records(loaded.records, TELEMETRY_DECIMATION, header, 1.0)
    assert [int(r["cycle"]) for r in rows] == list(loaded.records["cycle"])
    assert [float(r["mit1.torque"]) for r in rows] == list(loaded.records["mit1.torque"])
    assert result == {"path": str(out), "records": len(rows), "first_cycle": int(rows[0]["cycle"]),
                      "last_cycle": int(rows[-1]["cycle"]), "missed": 0, "stopped": "1 s recorded"}


def test_the_daemons_own_telemetry_csv_reads_back_too(tmp_path):
    d = start_daemon_with_csv(tmp_path)
    try:
        assert wait_until(lambda: d.status()["cycle"] > 200)
        with client.Client(d.socket) as c:
            c.stop()
        d.finish()
    finally:
        d.kill()
    loaded = telemetry.load(tmp_path / "daemon.csv")
    assert [j["name"] for j in loaded.header["joints"]] == ["mit1", "cia5"]
    assert "running" in set(loaded.records["state"])
    assert (np.diff(loaded.records["cycle"].astype(np.int64)) == TELEMETRY_DECIMATION).all()


def start_daemon_with_csv(folder: Path) -> SimDaemon:
    text = two_bus_config(folder / "rec.sock").replace("[telemetry]\n", f"[telemetry]\ncsv = \"{folder / 'daemon.csv'}\"\n")
    config = folder / "rec.toml"
    config.write_text(text)
    return SimDaemon(config, folder / "rec.sock")


# --- raw CAN frames -------------------------------------------------------------------------------


@pytest.mark.parametrize("suffix, reader", [(".blf", "BLFReader"), (".asc", "ASCReader"), (".log", "LogReader")])
def test_can_logs_read_back_with_python_can_and_decode_with_cantools(daemon, tmp_path, suffix, reader):
    out = tmp_path / f"frames{suffix}"
    r = record(daemon, "--can", "--duration", 1, "-o", out)
    assert r.returncode == 0, r.stderr
    header = json.loads(Path(f"{out}.header.json").read_text())
    check_run_header(header)
    msgs = list(getattr(can, reader)(str(out)))
    assert msgs, "frames were written"
    bus_of = {m.channel: header["channels"][str(m.channel)] for m in msgs}
    assert set(bus_of.values()) == {"can0", "can1"}
    on = lambda bus, can_id: [m for m in msgs if bus_of[m.channel] == bus and m.arbitration_id == can_id]
    syncs, tpdo1, mit_cmds = on("can1", 0x080), on("can1", 0x185), on("can0", 1)
    assert syncs and all(m.dlc == 0 for m in syncs)
    assert mit_cmds and all(m.dlc == 8 for m in mit_cmds)
    db = cantools.database.load_string(CIA_TPDO1_DBC, "dbc")
    assert tpdo1
    for m in tpdo1:
        sig = db.decode_message(m.arbitration_id, m.data)
        assert sig["Statusword"] & 0x6F == 0x27, "operation enabled"
        assert abs(sig["Position_actual"] - HELD["cia5"]) < 0.02
    assert not any(m.is_rx for m in syncs + mit_cmds) and all(m.is_rx for m in tpdo1), "direction kept"
    stamps = [m.timestamp for m in msgs]
    assert stamps == sorted(stamps)
    loaded = telemetry.load(out)
    assert len(loaded.records) == len(msgs)
    assert loaded.records["t_ns"][0] == header["first_frame_t_ns"]
    assert loaded.records["t_ns"][-1] < header["subscribed_monotonic_ns"] + 1e9
    assert {(b, i) for b, i in zip(loaded.records["bus"], loaded.records["id"])} >= {("can1", 0x185), ("can0", 1)}
    got = [telemetry.frame_payload(f) for f in loaded.records[loaded.records["id"] == 0x185]]
    assert got == [bytes(m.data) for m in tpdo1]


def test_frames_and_records_recorded_together_are_on_one_clock(daemon, tmp_path):
    frames, records = tmp_path / "f.blf", tmp_path / "r.csv"
    p_frames = start_recording(daemon, "--can", "--duration", 6, "-o", frames)
    # Its header beside it is written once the daemon has taken the subscription.
    assert wait_until(lambda: Path(f"{frames}.header.json").exists())
    p_records = start_recording(daemon, "--duration", 1, "-o", records)
    for p in (p_records, p_frames):
        _, err = p.communicate(timeout=60)
        assert p.returncode == 0, err
    f, r = telemetry.load(frames).records, telemetry.load(records).records
    # The records' second lies inside the frames' six, on the daemon's one CLOCK_MONOTONIC.
    assert f["t_ns"][0] < r["t_ns"][0] and r["t_ns"][-1] < f["t_ns"][-1]


# --- bad input -------------------------------------------------------------------------------------


def test_an_existing_output_is_refused_unless_force(daemon, tmp_path):
    out = tmp_path / "run.csv"
    out.write_text("keep me\n")
    r = record(daemon, "--duration", 0.2, "-o", out)
    assert r.returncode == 2
    assert f"{out} exists; not replacing it (use --force to replace it)" in r.stderr
    assert out.read_text() == "keep me\n"
    r = record(daemon, "--duration", 0.2, "--json", "-o", out)
    assert r.returncode == 2 and json.loads(r.stdout) == {
        "error": f"{out} exists; not replacing it (use --force to replace it)", "code": 2}
    r = record(daemon, "--duration", 0.2, "--force", "-o", out)
    assert r.returncode == 0, r.stderr
    assert out.read_text().startswith("# {")
    # A CAN log's header beside it counts as the output too.
    blf = tmp_path / "f.blf"
    Path(f"{blf}.header.json").write_text("{}")
    r = record(daemon, "--can", "--duration", 0.2, "-o", blf)
    assert r.returncode == 2 and "exists; not replacing it" in r.stderr
    assert not blf.exists()


def test_a_suffix_that_picks_no_format_and_a_missing_daemon_are_said(daemon, tmp_path):
    r = record(daemon, "--duration", 1, "-o", tmp_path / "run.blf")
    assert r.returncode == 2 and "(CAN logs need --can)" in r.stderr
    r = record(daemon, "--can", "--duration", 1, "-o", tmp_path / "run.mcap")
    assert r.returncode == 2 and "--can records CAN frames: the output must end in .blf, .asc, .log" in r.stderr
    r = subprocess.run([tool_path("servoloop"), "record", "--socket", str(tmp_path / "none.sock"), "-o",
                        str(tmp_path / "x.csv")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 3 and "cannot reach servoloopd" in r.stderr
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("suffix, sig", [(".mcap", signal.SIGINT), (".parquet", signal.SIGINT), (".csv", signal.SIGTERM)])
def test_ctrl_c_closes_the_file_whole(daemon, tmp_path, suffix, sig):
    out = tmp_path / f"run{suffix}"
    p = start_recording(daemon, "--quiet", "-o", out)
    try:
        # Past the first unit (committed after a second): the file holds records already.
        assert wait_until(lambda: out.exists() and time.sleep(1.5) is None, timeout=30)
        p.send_signal(sig)
        _, err = p.communicate(timeout=30)
    finally:
        p.kill()
    assert p.returncode == 0, err
    assert ("interrupted" if sig == signal.SIGINT else "stopped by SIGTERM") in err
    if suffix == ".mcap":
        with open(out, "rb") as f:
            reader = mcap_reader.make_reader(f)
            assert reader.get_summary() is not None, "summary and footer written"
            n = sum(1 for _, c, _ in reader.iter_messages() if c.topic == "/timing")
    elif suffix == ".parquet":
        n = pq.read_table(out).num_rows
    else:
        text = out.read_text()
        assert text.endswith("\n")
        n = len(text.splitlines()) - 2
    assert n > 0
    loaded = telemetry.load(out)
    assert len(loaded.records) == n
    assert (np.diff(loaded.records["cycle"].astype(np.int64)) == TELEMETRY_DECIMATION).all()
    assert not list(tmp_path.glob(".*reserve")), "the disk reserve is removed"


def test_the_daemons_stop_ends_the_recording_with_the_stop_sequence_in_it(tmp_path):
    d = start_daemon(tmp_path)
    out = tmp_path / "run.mcap"
    try:
        p = start_recording(d, "--quiet", "-o", out)
        assert wait_until(lambda: out.exists() and time.sleep(0.5) is None)
        with client.Client(d.socket) as c:
            c.stop()
        _, err = p.communicate(timeout=30)
        d.finish()
    finally:
        d.kill()
    assert p.returncode == 0, err
    assert "the daemon ended the stream: servoloopd is stopping" in err
    states = telemetry.load(out).records["state"]
    assert states[0] == "running" and states[-1] in ("stopping", "stopped"), set(states)


@pytest.mark.parametrize("suffix", [".csv", ".mcap"])
def test_a_full_disk_stops_the_recording_with_a_clear_error_and_a_valid_file(daemon, tmp_path, suffix):
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=720k", "tmpfs", str(disk)], capture_output=True).returncode:
        pytest.skip("a small tmpfs cannot be mounted here (needs root)")
    try:
        out = disk / f"run{suffix}"
        r = record(daemon, "--quiet", "--duration", 120, "-o", out, timeout=180)
        assert r.returncode == 1, r.stderr
        assert f"the disk holding {out} is full" in r.stderr and "recording stopped" in r.stderr
        assert f"{out} is closed and holds" in r.stderr
        loaded = telemetry.load(out)
        assert len(loaded.records) > 0
        assert (np.diff(loaded.records["cycle"].astype(np.int64)) == TELEMETRY_DECIMATION).all()
        if suffix == ".mcap":
            with open(out, "rb") as f:
                assert mcap_reader.make_reader(f).get_summary() is not None
        assert not list(disk.glob(".*reserve"))
    finally:
        subprocess.run(["umount", str(disk)], check=True)


# --- the stream itself --------------------------------------------------------------------------


def test_client_stream_yields_numpy_records_and_bad_arguments_are_refused(daemon):
    with client.Client(daemon.socket) as c:
        with c.stream(decimation=25) as s:
            assert s.subscription == {"records": True, "frames": False, "decimation": 25,
                                      "records_per_s": RATE_HZ / TELEMETRY_DECIMATION / 25}
            it = iter(s)
            recs = [next(it) for _ in range(5)]
        assert all(isinstance(r, np.record) for r in recs)
        assert np.diff([int(r["cycle"]) for r in recs]).tolist() == [50] * 4
        assert {str(r["state"]) for r in recs} == {"running"}
        assert abs(recs[-1]["mit1.position"] - HELD["mit1"]) < 0.02
        with c.stream(records=False, frames=True) as s:
            frames = [f for _, f in s.poll(5.0)]
        assert frames and frames[0].dtype == telemetry.FRAME_DTYPE
        with pytest.raises(telemetry.StreamError, match=r"'decimation' must be an integer from 1 to 1000000, got number 0"):
            c.stream(decimation=0)
        with pytest.raises(telemetry.StreamError, match="would stream nothing"):
            c.stream(records=False)
        assert c.status()["state"] == "running", "the client's own connection is unaffected"


def test_a_subscriber_that_never_reads_is_dropped_while_another_and_the_loop_go_on(daemon):
    before = daemon.status()
    hog = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    hog.connect(daemon.socket)
    hog.sendall(b'{"cmd":"subscribe","frames":true}\n')
    cycles: list[int] = []
    with client.Client(daemon.socket) as c, c.stream() as s:
        deadline = time.monotonic() + 90
        st = before
        while st["server"]["dropped_stalled"] == before["server"]["dropped_stalled"] and time.monotonic() < deadline:
            cycles += [int(r["cycle"]) for _, r in s.poll(0.5)]
            st = c.status()
        assert st["server"]["dropped_stalled"] == before["server"]["dropped_stalled"] + 1, st["server"]
        at_drop = len(cycles)
        while len(cycles) < at_drop + 100:
            cycles += [int(r["cycle"]) for _, r in s.poll(5.0)]
        st = c.status()
        (mine,) = [x for x in st["server"]["subscriptions"] if x["pid"] == os.getpid()]
    assert st["state"] == "running" and st["fault"] is None
    assert st["counters"]["telemetry_dropped"] == before["counters"]["telemetry_dropped"]
    assert st["server"]["stream_dropped"] > before["server"]["stream_dropped"], "the hog's lines were dropped first"
    assert mine["dropped"] == 0
    assert (np.diff(cycles) == TELEMETRY_DECIMATION).all(), "the reader lost nothing"
    hog.settimeout(10)
    while hog.recv(1 << 16):
        pass  # what its socket buffer held, then the end: the daemon closed it
    hog.close()


def test_status_watch_shows_the_joints_live_and_ends_on_ctrl_c(daemon):
    p = subprocess.Popen([tool_path("servoloop"), "status", "--watch", "--interval", "0.2", "--socket", daemon.socket],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "COLUMNS": "160"})
    try:
        # It is watching once its client is connected (ours makes the second).
        assert wait_until(lambda: daemon.status()["server"]["clients"] >= 2, timeout=30)
        time.sleep(0.5)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
    finally:
        p.kill()
    assert p.returncode == 0, err
    assert "servoloopd: running" in out and "mit1" in out and "cia5" in out and "can1" in out, out
