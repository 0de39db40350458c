"""Telemetry of a running servoloopd as numpy records: streamed live from its socket
(:func:`stream`, :func:`stream_frames`) or read back from a recording (:func:`load`).

A streamed or recorded telemetry record has the fields of :func:`record_dtype`: ``t_ns`` (the
cycle's deadline on CLOCK_MONOTONIC [ns]), ``cycle``, ``wake_latency_us``, ``compute_us``, ``state``
and ``fault`` by name, then per joint ``<joint>.setpoint`` ... ``<joint>.feedback_age`` and per bus
``<bus>.load_percent`` -- the columns of the daemon's own CSV. Frames (:data:`FRAME_DTYPE`) carry
the same clock. The run header (:func:`run_header`) says which clock, the daemon's config and its
hash, the joints and the units. docs/workflow.md shows recording and reading back.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import socket
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterator

import numpy as np

#: Per-joint fields of a record, in order, with their units (the daemon's CSV columns).
JOINT_FIELDS = (("setpoint", "rad"), ("position", "rad"), ("velocity", "rad/s"), ("torque", "N m"),
                ("command", "N m"), ("feedback_age", "cycles"))
#: Loop states by number (the daemon's CSV writes them as numbers).
STATE_NAMES = ("starting", "running", "fault", "stopping", "stopped", "recovering")
#: Fields of a CAN frame: when (CLOCK_MONOTONIC [ns]), on which bus, sent ("tx") or received ("rx");
#: the first len of the 64 data bytes are the payload (frame_payload()).
FRAME_DTYPE = np.dtype([("t_ns", "i8"), ("bus", "U32"), ("dir", "U2"), ("id", "u4"), ("extended", "?"),
                        ("rtr", "?"), ("fd", "?"), ("brs", "?"), ("len", "u1"), ("data", "u1", (64,))])
#: The recording formats :func:`load` reads, by suffix.
TELEMETRY_SUFFIXES = (".mcap", ".parquet", ".csv")
FRAME_SUFFIXES = (".blf", ".asc", ".log")
HEADER_FORMAT = "servoloop.recording/1"


def record_dtype(joints: list[str], buses: list[str]) -> np.dtype:
    """The numpy dtype of one telemetry record of a daemon with these joints and buses."""
    fields: list[tuple[str, str]] = [("t_ns", "i8"), ("cycle", "u8"), ("wake_latency_us", "f8"),
                                     ("compute_us", "f8"), ("state", "U12"), ("fault", "U24")]
    for j in joints:
        fields += [(f"{j}.{name}", "u4" if name == "feedback_age" else "f8") for name, _ in JOINT_FIELDS]
    fields += [(f"{b}.load_percent", "f4") for b in buses]
    return np.dtype(fields)


def units(joints: list[str], buses: list[str]) -> dict[str, str]:
    """Each field of record_dtype(joints, buses) and its unit ("" for names and counts)."""
    out = {"t_ns": "ns", "cycle": "", "wake_latency_us": "us", "compute_us": "us", "state": "", "fault": ""}
    for j in joints:
        out.update({f"{j}.{name}": unit for name, unit in JOINT_FIELDS})
    out.update({f"{b}.load_percent": "%" for b in buses})
    return out


def config_sha256(config: Any) -> str:
    """SHA-256 of the config as the daemon normalizes it, in canonical JSON (sorted keys, no spaces)."""
    canonical = json.dumps(config, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(canonical.encode()).hexdigest()


def _package_version() -> str:
    try:
        from importlib.metadata import version
        return version("servoloop")
    except Exception:  # not installed as a distribution (a source tree on sys.path)
        return "unknown"


def run_header(daemon_header: dict, subscribed: dict) -> dict:
    """The header every recording starts with, from the daemon's subscribe reply."""
    joints = [j["name"] for j in daemon_header["joints"]]
    buses = [b["name"] for b in daemon_header["buses"]]
    offset = int(daemon_header["realtime_ns"]) - int(daemon_header["monotonic_ns"])
    started = datetime.fromtimestamp(int(daemon_header["realtime_ns"]) / 1e9, tz=timezone.utc)
    return {
        "format": HEADER_FORMAT,
        "servoloop_version": _package_version(),
        "started_utc": started.isoformat(timespec="microseconds").replace("+00:00", "Z"),
        "clock": daemon_header["clock"],
        "clock_note": "t_ns is CLOCK_MONOTONIC of the daemon's host; t_ns + realtime_offset_ns is UTC [ns]",
        "realtime_offset_ns": offset,
        "subscribed_monotonic_ns": int(daemon_header["monotonic_ns"]),
        "rate_hz": daemon_header["rate_hz"],
        "telemetry_decimation": daemon_header["telemetry_decimation"],
        "subscription": subscribed,
        "joints": daemon_header["joints"],
        "buses": daemon_header["buses"],
        "units": units(joints, buses),
        "config": daemon_header["config"],
        "config_sha256": config_sha256(daemon_header["config"]),
    }


def header_joints(header: dict) -> list[str]:
    return [j["name"] for j in header["joints"]]


def header_buses(header: dict) -> list[str]:
    return [b["name"] for b in header["buses"]]


# --- streaming ------------------------------------------------------------------------------


class StreamError(ConnectionError):
    """The daemon refused the subscription or closed the stream."""


def _socket_path(source: Any) -> str:
    if isinstance(source, (str, os.PathLike)):
        return os.fspath(source)
    if source is None:
        from .client import default_socket_path
        return default_socket_path()
    return source.path  # a servoloop.client.Client: a stream gets its own connection


class Stream:
    """A subscription on servoloopd's socket: iterate it for numpy records (np.record). Use as a
    context manager; the daemon drops a subscriber that stops reading (docs/daemon.md)."""

    def __init__(self, source: Any = None, *, decimation: int = 1, records: bool = True,
                 frames: bool = False, connect_timeout: float = 5.0):
        from .client import connect
        self.path = _socket_path(source)
        self._sock = connect(self.path, connect_timeout)  # DaemonConnectionError names path and cause
        self._buf = b""
        self.ended: str | None = None  #: the daemon's reason once it ended the stream
        request = {"cmd": "subscribe", "decimation": decimation, "records": records, "frames": frames}
        self._sock.sendall(json.dumps(request).encode() + b"\n")
        reply = self._next_line(connect_timeout)
        if reply is None or not reply.get("ok", False):
            self.close()
            raise StreamError((reply or {}).get("error", "servoloopd sent no reply to subscribe"))
        self.subscription: dict = reply["subscribed"]
        self.daemon_header: dict = reply["header"]
        self.header: dict = run_header(self.daemon_header, self.subscription)
        self.joints = header_joints(self.header)
        self.buses = header_buses(self.header)
        self.dtype = record_dtype(self.joints, self.buses)

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> "Stream":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _next_line(self, timeout: float | None) -> dict | None:
        """The next line as JSON, or None when none came within timeout [s]."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while b"\n" not in self._buf:
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                return None
            self._sock.settimeout(left)
            try:
                chunk = self._sock.recv(1 << 16)
            except socket.timeout:
                return None
            if not chunk:
                raise StreamError("servoloopd closed the stream" + (f" ({self.ended})" if self.ended else ""))
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return json.loads(line)

    def poll(self, timeout: float | None = None) -> list[tuple[str, np.record]]:
        """What arrives within timeout [s] (None: wait for one line): ("record"|"frame", np.record)
        pairs, at least one unless the time ran out or the daemon ended the stream (see ended)."""
        kinds: list[str] = []
        rows: dict[str, list[tuple]] = {"record": [], "frame": []}
        line = self._next_line(timeout) if self.ended is None else None
        while line is not None:
            kind = line.get("kind")
            if kind == "record":
                rows[kind].append(self._record_row(line))
            elif kind == "frame":
                rows[kind].append(_frame_line_row(line))
            elif kind == "end":
                self.ended = line.get("reason", "ended")
                break
            else:
                kind = None  # a reply to a request sent on this connection
            if kind is not None:
                kinds.append(kind)
            line = self._next_line(0) if b"\n" in self._buf else None
        # One array per kind for the lot (much cheaper than one per line), handed out record by record.
        arrays = {k: iter(np.array(v, dtype=self.dtype if k == "record" else FRAME_DTYPE).view(np.recarray))
                  for k, v in rows.items() if v}
        return [(k, next(arrays[k])) for k in kinds]

    def __iter__(self) -> Iterator[np.record]:
        """Every record (or frame, for a frames-only stream) until the daemon ends the stream."""
        while self.ended is None:
            for _, item in self.poll(None):
                yield item

    def _record_row(self, line: dict) -> tuple:
        values: list[Any] = [line["t_ns"], line["cycle"], line["wake_latency_us"], line["compute_us"],
                             line["state"], line["fault"]]
        joints = line["joints"]
        for j in self.joints:
            s = joints[j]
            values += [_number(s[name]) for name, _ in JOINT_FIELDS]
        load = line["bus_load_percent"]
        values += [load.get(b, 0.0) for b in self.buses]
        return tuple(values)


def _number(v: Any) -> Any:
    return float("nan") if v is None else v  # the daemon's JSON writes a non-finite number as null


def _frame_row(t_ns: int, bus: str, direction: str, can_id: int, extended: bool, rtr: bool, fd: bool, brs: bool,
               data: bytes) -> tuple:
    return (t_ns, bus, direction, can_id, extended, rtr, fd, brs, len(data), tuple(data.ljust(64, b"\0")))


def frame_payload(frame: np.record) -> bytes:
    """The payload bytes of a FRAME_DTYPE record."""
    return bytes(frame["data"][: int(frame["len"])])


def _frame_line_row(line: dict) -> tuple:
    return _frame_row(line["t_ns"], line["bus"], line["dir"], line["id"], line["extended"], line["rtr"], line["fd"],
                      line["brs"], bytes.fromhex(line["data"]))


def stream(source: Any = None, decimation: int = 1) -> Stream:
    """Subscribe to the telemetry of the daemon at source (a socket path or a Client; None: the
    default socket): every decimation-th record the daemon drains, as numpy records."""
    return Stream(source, decimation=decimation)


def stream_frames(source: Any = None) -> Stream:
    """Subscribe to the CAN frames the daemon's loop sends and receives (FRAME_DTYPE records)."""
    return Stream(source, records=False, frames=True)


# --- reading recordings ---------------------------------------------------------------------


@dataclass
class Recording:
    """A recording read back: its run header and its records (a numpy structured array)."""
    header: dict
    records: np.ndarray
    path: Path = field(default_factory=Path)

    def to_pandas(self):
        """The records as a pandas DataFrame (needs pandas: pip install pandas)."""
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError("Recording.to_pandas needs pandas: pip install pandas") from exc
        return pd.DataFrame.from_records(self.records)

    @property
    def t_s(self) -> np.ndarray:
        """Time since the first record [s]."""
        t = self.records["t_ns"]
        return (t - t[0]) * 1e-9 if len(t) else np.zeros(0)


def _records_from_columns(columns: dict[str, Any], dtype: np.dtype) -> np.ndarray:
    n = len(next(iter(columns.values()))) if columns else 0
    out = np.zeros(n, dtype=dtype)
    for name in dtype.names:
        if name in columns:
            out[name] = np.asarray(columns[name])
    return out


def _dtype_of(header: dict) -> np.dtype:
    return record_dtype(header_joints(header), header_buses(header))


def load(path: str | os.PathLike) -> Recording:
    """Read a recording back: .mcap, .parquet or .csv telemetry (ours, or the daemon's
    telemetry.csv), or .blf/.asc/.log CAN frames (FRAME_DTYPE, header from FILE.header.json)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".mcap":
        return _load_mcap(p)
    if suffix == ".parquet":
        return _load_parquet(p)
    if suffix == ".csv":
        return _load_csv(p)
    if suffix in FRAME_SUFFIXES:
        return _load_frames(p)
    raise ValueError(f"{p}: unknown recording format '{suffix}' (accepted: "
                     + ", ".join(TELEMETRY_SUFFIXES + FRAME_SUFFIXES) + ")")


def need_package(module: str, package: str, what: str, error: type[Exception] = ImportError):
    """`module` imported, or `error` saying that `what` needs the PyPI `package` and how to get it."""
    import importlib
    try:
        return importlib.import_module(module)
    except ImportError:
        raise error(f"{what} needs the Python package '{package}', which is not installed: "
                    f"pip install {package}") from None


def _load_csv(p: Path) -> Recording:
    with open(p, newline="") as f:
        first = f.readline()
        header: dict = {}
        if first.startswith("# "):
            header = json.loads(first[2:])
        else:
            f.seek(0)
        rows = list(csv.DictReader(f))
    if not header:  # the daemon's own CSV: t_s and state as a number; names from its columns
        return _load_daemon_csv(p, rows)
    dtype = _dtype_of(header)
    columns = {name: [r[name] for r in rows] for name in dtype.names}
    return Recording(header, _records_from_columns(columns, dtype), p)


def _load_daemon_csv(p: Path, rows: list[dict]) -> Recording:
    names = list(rows[0].keys()) if rows else []
    joints = list(dict.fromkeys(n.rsplit(".", 1)[0] for n in names if n.endswith(".setpoint")))
    buses = [n[: -len(".load_percent")] for n in names if n.endswith(".load_percent")]
    header = {"format": "servoloopd telemetry.csv", "clock": "seconds since the first row (t_s)",
              "joints": [{"name": j} for j in joints], "buses": [{"name": b} for b in buses],
              "units": units(joints, buses)}
    dtype = record_dtype(joints, buses)
    columns: dict[str, Any] = {n: [r[n] for r in rows] for n in dtype.names if n in names}
    columns["t_ns"] = [round(float(r["t_s"]) * 1e9) for r in rows]
    columns["state"] = [STATE_NAMES[int(r["state"])] if r["state"].isdigit() else r["state"] for r in rows]
    return Recording(header, _records_from_columns(columns, dtype), p)


def _load_parquet(p: Path) -> Recording:
    pq = need_package("pyarrow.parquet", "pyarrow", "reading .parquet")
    table = pq.read_table(p)
    meta = table.schema.metadata or {}
    header = json.loads(meta[b"servoloop.header"])
    dtype = _dtype_of(header)
    columns = {name: table.column(name).to_numpy(zero_copy_only=False) for name in dtype.names}
    return Recording(header, _records_from_columns(columns, dtype), p)


def _load_mcap(p: Path) -> Recording:
    reader_mod = need_package("mcap.reader", "mcap", "reading .mcap")
    with open(p, "rb") as f:
        reader = reader_mod.make_reader(f)
        header = None
        for m in reader.iter_metadata():
            if m.name == "servoloop.header":
                header = json.loads(m.metadata["json"])
        if header is None:
            raise ValueError(f"{p}: no servoloop.header metadata (not a servoloop recording)")
        f.seek(0)
        reader = reader_mod.make_reader(f)
        rows: dict[int, dict[str, Any]] = {}
        joints, buses = header_joints(header), header_buses(header)
        for _schema, channel, message in reader.iter_messages():
            msg = json.loads(message.data)
            if "cycle" not in msg:
                continue  # /faults (foxglove.Log)
            row = rows.setdefault(msg["cycle"], {"cycle": msg["cycle"]})
            topic = channel.topic
            if topic == "/timing":
                row.update({k: msg[k] for k in ("t_ns", "wake_latency_us", "compute_us", "state", "fault")})
            elif topic == "/joint_states":
                for j in joints:
                    s = msg["joints"][j]
                    row.update({f"{j}.position": s["position"], f"{j}.velocity": s["velocity"],
                                f"{j}.torque": s["torque"], f"{j}.feedback_age": s["feedback_age"]})
            elif topic == "/setpoints":
                row.update({f"{j}.setpoint": msg["joints"][j]["setpoint"] for j in joints})
            elif topic == "/commands":
                row.update({f"{j}.command": msg["joints"][j]["command"] for j in joints})
            elif topic == "/bus_health":
                row.update({f"{b}.load_percent": msg["buses"][b]["load_percent"] for b in buses})
    dtype = _dtype_of(header)
    ordered = [rows[c] for c in sorted(rows)]
    columns = {name: [r.get(name, 0) for r in ordered] for name in dtype.names}
    return Recording(header, _records_from_columns(columns, dtype), p)


def _load_frames(p: Path) -> Recording:
    can = need_package("can", "python-can", "reading CAN logs")
    side = Path(str(p) + ".header.json")
    header = json.loads(side.read_text()) if side.exists() else {}
    out = []
    first_ts = None
    first_ns = int(header.get("first_frame_t_ns") or 0)
    channels = header.get("channels", {})
    for m in can.LogReader(str(p)):
        data = bytes(m.data)
        # Some formats keep times relative to the file's start (.asc) or its start at ms (.blf):
        # each frame's offset from the first one, added to the header's first_frame_t_ns, gives
        # back the daemon's CLOCK_MONOTONIC for all of them.
        first_ts = m.timestamp if first_ts is None else first_ts
        out.append(_frame_row(first_ns + round((m.timestamp - first_ts) * 1e9), channels.get(str(m.channel), str(m.channel)),
                              "rx" if m.is_rx else "tx", m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.is_fd,
                              m.bitrate_switch, data))
    return Recording(header, np.array(out, dtype=FRAME_DTYPE), p)


__all__ = ["FRAME_DTYPE", "JOINT_FIELDS", "STATE_NAMES", "Recording", "Stream", "StreamError", "config_sha256",
           "frame_payload", "load", "record_dtype", "run_header", "stream", "stream_frames", "units"]
