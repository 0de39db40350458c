"""`servoloop record` and `servoloop status --watch`: recordings of a running servoloopd.

Telemetry goes to .mcap (Foxglove opens it as is), .parquet or .csv, chosen by the suffix; raw CAN
frames (`--can`) go to .blf, .asc or .log through python-can's writers. Every file starts from
the daemon's run header (telemetry.run_header). Writes are committed in whole units (a CSV
batch, an MCAP chunk, a Parquet row group) so that a full disk or Ctrl-C leaves a valid file:
docs/workflow.md. The CLI wiring is add_record_parser / run_record and add_watch_arguments /
run_watch (python/servoloop/cli.py calls them).
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import client, telemetry
from .telemetry import FRAME_SUFFIXES, JOINT_FIELDS, TELEMETRY_SUFFIXES

#: Space set aside beside a recording while it runs [bytes]: freed when the disk fills, so that
#: the unit that did not fit and the file's end (footer, index) still can be written.
RESERVE_BYTES = 512 * 1024
#: A buffered unit is committed once it holds this much [bytes] (always below RESERVE_BYTES).
UNIT_BYTES = 128 * 1024
#: ... or once it is this old [s].
UNIT_SECONDS = 1.0

# The CLI's exit statuses (docs/cli.md).
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_UNREACHABLE = 0, 1, 2, 3


class RecordingError(RuntimeError):
    """The recording cannot go on; the message says why and what state the file is in."""


class DiskFull(RecordingError):
    """The disk filled: the recording stops with the file valid up to the last whole unit."""


def _require(module: str, package: str, what: str):
    return telemetry.need_package(module, package, what, RecordingError)


# --- a file written in whole units ----------------------------------------------------------


class CommitFile:
    """A binary output written in whole units: write() buffers, commit() puts the buffer on disk in
    one go. A failed commit cuts the file back to the last whole unit; on ENOSPC/EDQUOT it frees
    the reserve beside the file and tries once more, then raises DiskFull (the file can still be
    finished in the freed space). tell() counts buffered bytes too (the MCAP writer's offsets)."""

    def __init__(self, path: Path, force: bool = False):
        self.path = path
        flags = os.O_WRONLY | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW | (os.O_TRUNC if force else os.O_EXCL)
        try:
            self._fd = os.open(path, flags, 0o644)
        except FileExistsError:
            raise RecordingError(f"{path} exists; not replacing it (use --force to replace it)") from None
        except OSError as exc:
            raise RecordingError(f"cannot create {path}: {exc.strerror}") from None
        self._committed = 0
        self._buf = bytearray()
        self.closed = False
        self.disk_full: str | None = None
        self._reserve = path.with_name(f".{path.name}.reserve")
        try:
            with open(self._reserve, "wb") as f:
                f.write(bytes(RESERVE_BYTES))
        except OSError:
            self._reserve.unlink(missing_ok=True)
            os.close(self._fd)
            path.unlink(missing_ok=True)
            raise RecordingError(f"no room to start recording to {path}: "
                                 f"{RESERVE_BYTES // 1024} KiB must be free beside it") from None

    # io-like interface for the writers (mcap, pyarrow, csv text)
    def write(self, data: bytes) -> int:
        self._buf += data
        return len(data)

    def tell(self) -> int:
        return self._committed + len(self._buf)

    def flush(self) -> None:
        pass  # commit() decides when bytes reach the disk

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return False

    def readable(self) -> bool:
        return False

    @property
    def pending(self) -> int:
        return len(self._buf)

    def _put(self) -> None:
        view = memoryview(self._buf)
        done = 0
        try:
            while done < len(view):
                done += os.pwrite(self._fd, view[done:], self._committed + done)
        finally:
            view.release()

    def commit(self) -> None:
        if not self._buf:
            return
        try:
            self._put()
        except OSError as exc:
            os.ftruncate(self._fd, self._committed)
            if exc.errno not in (errno.ENOSPC, errno.EDQUOT) or not self._reserve.exists():
                self._buf.clear()
                raise RecordingError(f"writing {self.path} failed: {exc.strerror}; the file ends with the "
                                     f"last whole unit at {self._committed} bytes and may lack its end "
                                     "(index/footer)") from None
            self._reserve.unlink()
            self.disk_full = exc.strerror
            try:
                self._put()
            except OSError as again:
                os.ftruncate(self._fd, self._committed)
                self._buf.clear()
                raise RecordingError(f"{self.path}: the disk is full ({again.strerror}) even after freeing the "
                                     f"reserve; the file ends at {self._committed} bytes and may lack its end") from None
            self._committed += len(self._buf)
            self._buf.clear()
            raise DiskFull(f"the disk holding {self.path} is full ({exc.strerror}): recording stopped")
        self._committed += len(self._buf)
        self._buf.clear()

    def close(self) -> None:
        if self.closed:
            return
        try:
            self.commit()
        finally:
            self.closed = True
            os.close(self._fd)
            self._reserve.unlink(missing_ok=True)

    @property
    def size(self) -> int:
        return self._committed


# --- telemetry writers ----------------------------------------------------------------------


class _Writer:
    """A recording format: write(record) buffers, flush() commits a unit, close() ends the file."""

    def __init__(self, out: CommitFile, header: dict):
        self.out = out
        self.header = header
        self.joints = telemetry.header_joints(header)
        self.buses = telemetry.header_buses(header)
        self.rows = 0

    def write(self, rec: np.record) -> None:
        raise NotImplementedError

    def flush(self) -> None:
        self.out.commit()

    def close(self) -> None:
        self.out.close()

    @property
    def pending(self) -> int:
        return self.out.pending


def _cell(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


class CsvWriter(_Writer):
    """One comment line "# {run header JSON}", a column line, then one row per record."""

    def __init__(self, out: CommitFile, header: dict):
        super().__init__(out, header)
        names = telemetry.record_dtype(self.joints, self.buses).names
        out.write(("# " + json.dumps(header, separators=(",", ":")) + "\n" + ",".join(names) + "\n").encode())
        out.commit()

    def write(self, rec: np.record) -> None:
        self.out.write((",".join(_cell(v) for v in rec.tolist()) + "\n").encode())
        self.rows += 1


class ParquetWriter(_Writer):
    """Flat columns as in CSV (state and fault dictionary-encoded); the run header in the schema
    metadata under servoloop.header; one row group per unit."""

    def __init__(self, out: CommitFile, header: dict):
        super().__init__(out, header)
        self.pa = _require("pyarrow", "pyarrow", "recording to .parquet")
        pq = _require("pyarrow.parquet", "pyarrow", "recording to .parquet")
        dtype = telemetry.record_dtype(self.joints, self.buses)
        fields = []
        for name in dtype.names:
            kind = dtype[name]
            t = self.pa.dictionary(self.pa.int8(), self.pa.string()) if kind.kind == "U" else self.pa.from_numpy_dtype(kind)
            fields.append(self.pa.field(name, t))
        self.schema = self.pa.schema(fields, metadata={"servoloop.header": json.dumps(header)})
        self.dtype = dtype
        self._rows: list[tuple] = []
        self._row_bytes = dtype.itemsize
        self._writer = pq.ParquetWriter(self.pa.PythonFile(out, mode="w"), self.schema)

    def write(self, rec: np.record) -> None:
        self._rows.append(rec.tolist())
        self.rows += 1

    @property
    def pending(self) -> int:
        return len(self._rows) * self._row_bytes

    def flush(self) -> None:
        if self._rows:
            arr = np.array(self._rows, dtype=self.dtype)
            self._rows.clear()
            cols = []
            for f in self.schema:
                col = arr[f.name]
                cols.append(self.pa.array(col.tolist(), type=f.type) if col.dtype.kind == "U" else self.pa.array(col))
            self._writer.write_table(self.pa.Table.from_arrays(cols, schema=self.schema))
        self.out.commit()

    def close(self) -> None:
        try:
            self.flush()
        finally:
            self._writer.close()
            self.out.close()


def _stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


# Foxglove's well-known foxglove.Log in its JSON-schema encoding (time as {sec, nsec}).
_TIME_SCHEMA = {"type": "object", "title": "time", "properties": {"sec": {"type": "integer", "minimum": 0},
                                                                   "nsec": {"type": "integer", "minimum": 0}}}
FOXGLOVE_LOG_SCHEMA = {
    "title": "foxglove.Log", "description": "A log message", "type": "object",
    "properties": {
        "timestamp": dict(_TIME_SCHEMA, description="Timestamp of log message"),
        "level": {"title": "foxglove.LogLevel", "description": "Log level",
                  "oneOf": [{"title": t, "const": v} for t, v in
                            (("UNKNOWN", 0), ("DEBUG", 1), ("INFO", 2), ("WARNING", 3), ("ERROR", 4), ("FATAL", 5))]},
        "message": {"type": "string", "description": "Log message"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string", "description": "Filename"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
    },
}

#: MCAP topics: (topic, schema name, what each message holds). docs/workflow.md lists them.
MCAP_TOPICS = (
    ("/joint_states", "servoloop.JointStates", "measured position [rad], velocity [rad/s], torque [N m], feedback age"),
    ("/setpoints", "servoloop.JointSetpoints", "commanded position [rad]"),
    ("/commands", "servoloop.JointCommands", "torque commanded this cycle [N m]"),
    ("/timing", "servoloop.LoopTiming", "cycle, t_ns, wake latency and compute [us], state, fault"),
    ("/bus_health", "servoloop.BusHealth", "measured load of each bus [%]"),
    ("/faults", "foxglove.Log", "one message per change of loop state or fault"),
)


def _object(props: dict, title: str, description: str) -> dict:
    return {"title": title, "description": description, "type": "object", "properties": props}


def _per_name(names: list[str], fields: dict) -> dict:
    return {"type": "object", "properties": {n: {"type": "object", "properties": fields} for n in names}}


def _mcap_schemas(joints: list[str], buses: list[str]) -> dict[str, dict]:
    num = {"type": "number"}
    common = {"timestamp": _TIME_SCHEMA, "cycle": {"type": "integer"}}
    state = {"position": dict(num, description="[rad]"), "velocity": dict(num, description="[rad/s]"),
             "torque": dict(num, description="[N m]"), "feedback_age": {"type": "integer", "description": "[cycles]"}}
    return {
        "servoloop.JointStates": _object(dict(common, joints=_per_name(joints, state)), "servoloop.JointStates",
                                         "Each joint's measured state, by joint name"),
        "servoloop.JointSetpoints": _object(dict(common, joints=_per_name(joints, {"setpoint": dict(num, description="[rad]")})),
                                            "servoloop.JointSetpoints", "Each joint's commanded position"),
        "servoloop.JointCommands": _object(dict(common, joints=_per_name(joints, {"command": dict(num, description="[N m]")})),
                                           "servoloop.JointCommands", "Each joint's commanded torque"),
        "servoloop.LoopTiming": _object(dict(common, t_ns={"type": "integer", "description": "deadline [ns, CLOCK_MONOTONIC]"},
                                             wake_latency_us=dict(num, description="[us]"),
                                             compute_us=dict(num, description="[us]"),
                                             state={"type": "string"}, fault={"type": "string"}),
                                        "servoloop.LoopTiming", "The cycle's timing, loop state and fault by name"),
        "servoloop.BusHealth": _object(dict(common, buses=_per_name(buses, {"load_percent": dict(num, description="[%]")})),
                                       "servoloop.BusHealth", "Each bus's measured load"),
        "foxglove.Log": FOXGLOVE_LOG_SCHEMA,
    }


class McapWriter(_Writer):
    """JSON messages with JSON-schema schemas (MCAP_TOPICS); log time is UTC (t_ns plus the header's
    realtime_offset_ns). The run header is the metadata record servoloop.header."""

    def __init__(self, out: CommitFile, header: dict):
        super().__init__(out, header)
        writer_mod = _require("mcap.writer", "mcap", "recording to .mcap")
        self._w = writer_mod.Writer(out, chunk_size=UNIT_BYTES // 2)
        self._w.start(profile="", library=f"servoloop {header.get('servoloop_version', '')}")
        schemas = _mcap_schemas(self.joints, self.buses)
        self._channels = {}
        for topic, schema_name, _ in MCAP_TOPICS:
            sid = self._w.register_schema(schema_name, "jsonschema", json.dumps(schemas[schema_name]).encode())
            self._channels[topic] = self._w.register_channel(topic, "json", sid)
        self._w.add_metadata("servoloop.header", {
            "json": json.dumps(header), "servoloop_version": str(header.get("servoloop_version")),
            "config_sha256": header["config_sha256"], "started_utc": header["started_utc"],
            "clock": header["clock"], "realtime_offset_ns": str(header["realtime_offset_ns"])})
        self._offset = int(header["realtime_offset_ns"])
        self._last: tuple[str, str] | None = None
        out.commit()

        # Each topic's message as a template of JSON text and record fields (what json.dumps would
        # write, at a fraction of its cost: at 1 kHz a record is five messages).
        names = telemetry.record_dtype(self.joints, self.buses).names
        at = {n: i for i, n in enumerate(names)}
        js = lambda text: json.dumps(text)  # noqa: E731 - a quoted JSON string

        def per(items: list[str], fields: list[tuple[str, str]]) -> list:
            parts: list = []
            for k, item in enumerate(items):
                parts.append(("," if k else "") + js(item) + ":{")
                for f, (key, column) in enumerate(fields):
                    parts += [("," if f else "") + js(key) + ":", at[column.format(item)]]
                parts.append("}")
            return parts

        self._templates = {
            "/joint_states": ['"joints":{'] + per(self.joints, [("position", "{}.position"), ("velocity", "{}.velocity"),
                                                                ("torque", "{}.torque"),
                                                                ("feedback_age", "{}.feedback_age")]) + ["}"],
            "/setpoints": ['"joints":{'] + per(self.joints, [("setpoint", "{}.setpoint")]) + ["}"],
            "/commands": ['"joints":{'] + per(self.joints, [("command", "{}.command")]) + ["}"],
            "/timing": ['"t_ns":', at["t_ns"], ',"wake_latency_us":', at["wake_latency_us"], ',"compute_us":',
                        at["compute_us"], ',"state":', -at["state"] - 1, ',"fault":', -at["fault"] - 1],
            "/bus_health": ['"buses":{'] + per(self.buses, [("load_percent", "{}.load_percent")]) + ["}"],
        }

    def _put(self, topic: str, t: int, data: str) -> None:
        self._w.add_message(self._channels[topic], log_time=t, publish_time=t, data=data.encode())

    @staticmethod
    def _value(row: tuple, i: int) -> str:
        if i < 0:  # a text field
            return json.dumps(str(row[-i - 1]))
        text = repr(row[i])
        return "null" if "n" in text else text  # nan and inf are not JSON

    def write(self, rec: np.record) -> None:
        row = rec.tolist()
        t_ns = int(row[0])
        t = t_ns + self._offset
        base = f'{{"timestamp":{{"sec":{t // 1_000_000_000},"nsec":{t % 1_000_000_000}}},"cycle":{int(row[1])},'
        value = self._value
        for topic, parts in self._templates.items():
            self._put(topic, t, base + "".join(p if isinstance(p, str) else value(row, p) for p in parts) + "}")
        state, fault = str(rec["state"]), str(rec["fault"])
        if self._last != (state, fault):
            before = f"{self._last[0]} ({self._last[1]})" if self._last else "recording start"
            level = 4 if fault != "none" else 2
            self._put("/faults", t, json.dumps({
                "timestamp": _stamp(t), "level": level, "name": "servoloopd", "file": "", "line": 0,
                "message": f"state {state}, fault {fault} (was {before}) at cycle {int(row[1])}"}, separators=(",", ":")))
            self._last = (state, fault)
        self.rows += 1

    def flush(self) -> None:
        self._w.flush()  # ends the chunk: the file holds whole chunks only
        self.out.commit()

    def close(self) -> None:
        try:
            self._w.finish()
        finally:
            self.out.close()


TELEMETRY_WRITERS: dict[str, Callable[[CommitFile, dict], _Writer]] = {
    ".mcap": McapWriter, ".parquet": ParquetWriter, ".csv": CsvWriter}


# --- CAN frame writers (python-can) ---------------------------------------------------------


class FrameWriter:
    """CAN frames through python-can's writer for the suffix, timestamps in UTC seconds; the run
    header (with first_frame_t_ns and the channel of each bus) goes beside it in FILE.header.json."""

    def __init__(self, path: Path, header: dict, force: bool):
        self.can = _require("can", "python-can", "recording CAN frames")
        self.path = path
        self.side = Path(str(path) + ".header.json")
        for p in (path, self.side):
            if p.exists() or p.is_symlink():
                if not force:
                    raise RecordingError(f"{p} exists; not replacing it (use --force to replace it)")
                if not p.is_file() or p.is_symlink():
                    raise RecordingError(f"{p} is not a regular file; not replacing it")
        self.header = dict(header)
        self.buses = telemetry.header_buses(header)
        self.text_channels = path.suffix.lower() == ".log"  # candump logs name the interface
        # python-can numbers channels from 0 and writes them from 1 into BLF and ASC, as CANalyzer
        # counts: the first bus of the config is channel 1 in the file, 0 in python-can.
        self.header["channels"] = {(b if self.text_channels else str(i)): b for i, b in enumerate(self.buses)}
        self.header["first_frame_t_ns"] = None
        self._offset = int(header["realtime_offset_ns"])
        self._write_side()
        self._logger = self.can.Logger(str(path))
        self.rows = 0

    def _write_side(self) -> None:
        self.side.write_text(json.dumps(self.header, indent=1) + "\n")

    def write(self, f: np.record) -> None:
        t_ns = int(f["t_ns"])
        if self.header["first_frame_t_ns"] is None:
            self.header["first_frame_t_ns"] = t_ns
            self._write_side()
        bus = str(f["bus"])
        channel = bus if self.text_channels else self.buses.index(bus)
        data = telemetry.frame_payload(f)
        self._logger.on_message_received(self.can.Message(
            timestamp=(t_ns + self._offset) * 1e-9, arbitration_id=int(f["id"]), is_extended_id=bool(f["extended"]),
            is_remote_frame=bool(f["rtr"]), is_fd=bool(f["fd"]), bitrate_switch=bool(f["brs"]),
            dlc=int(f["len"]), data=data, channel=channel, is_rx=str(f["dir"]) == "rx"))
        self.rows += 1

    @property
    def pending(self) -> int:
        return 0

    def flush(self) -> None:
        self._logger.file.flush() if getattr(self._logger, "file", None) else None

    def close(self) -> None:
        self._logger.stop()


# --- the record verb ------------------------------------------------------------------------


def add_record_parser(subparsers: Any, parents: list | None = None) -> argparse.ArgumentParser:
    """Add `servoloop record` to the CLI's subparsers."""
    helptext = "record a running servoloopd's telemetry (.mcap, .parquet, .csv) or CAN frames (--can: .blf, .asc, .log)"
    p = subparsers.add_parser("record", parents=parents or [], help=helptext, description=helptext)
    p.add_argument("-o", "--output", required=True, type=Path,
                   help="file to write; its suffix picks the format")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds (default: Ctrl-C)")
    p.add_argument("--decimation", type=int, default=1, metavar="N",
                   help="record every Nth record the daemon publishes (default 1)")
    p.add_argument("--can", action="store_true", help="record the CAN frames the loop sends and receives")
    p.add_argument("--force", action="store_true", help="replace FILE if it exists")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument("--socket", default=None,
                   help="control socket path (default $SERVOLOOP_RUNTIME_DIR/servoloopd.sock, else /run/servoloop/servoloopd.sock)")
    p.set_defaults(func=run_record)
    return p


def _check_output(args: argparse.Namespace) -> str:
    suffix = args.output.suffix.lower()
    if args.can and suffix not in FRAME_SUFFIXES:
        raise RecordingError(f"--can records CAN frames: the output must end in {', '.join(FRAME_SUFFIXES)} "
                             f"(got '{args.output.name}')")
    if not args.can and suffix not in TELEMETRY_SUFFIXES:
        hint = " (CAN logs need --can)" if suffix in FRAME_SUFFIXES else ""
        raise RecordingError(f"the output's suffix picks the format: {', '.join(TELEMETRY_SUFFIXES)}; "
                             f"got '{args.output.name}'{hint}")
    if args.duration is not None and not args.duration > 0:
        raise RecordingError(f"--duration must be > 0 s, got {args.duration}")
    if args.output.is_symlink() or (args.output.exists() and not args.output.is_file()):
        raise RecordingError(f"{args.output} is not a regular file; not writing to it")
    if args.output.exists() and not args.force:
        raise RecordingError(f"{args.output} exists; not replacing it (use --force to replace it)")
    return suffix


class _Progress:
    """A one-line progress display on stderr (rich when installed and stderr is a terminal)."""

    def __init__(self, quiet: bool):
        self.live = None
        self.quiet = quiet or not sys.stderr.isatty()
        if not self.quiet:
            try:
                from rich.console import Console
                from rich.live import Live
                self.live = Live(console=Console(stderr=True), refresh_per_second=4, transient=False)
                self.live.start()
            except ImportError:
                self.live = None

    def update(self, text: str) -> None:
        if self.quiet:
            return
        if self.live is not None:
            self.live.update(text)
        else:
            print("\r" + text, end="", file=sys.stderr, flush=True)

    def stop(self) -> None:
        if self.live is not None:
            self.live.stop()
        elif not self.quiet:
            print(file=sys.stderr)


def _say(args: argparse.Namespace, message: str, code: int, result: dict | None = None,
         verb: str = "record") -> int:
    """The verb's last word: on stderr, and with --json as one JSON document on stdout (the
    result, or {"error", "code"} when it failed)."""
    print(f"servoloop {verb}: {message}", file=sys.stderr)
    if getattr(args, "json", False):
        print(json.dumps(result if code == EXIT_OK and result is not None else
                         dict(result or {}, error=message, code=code), indent=2))
    return code


def run_record(args: argparse.Namespace) -> int:
    """`servoloop record`: stream from the daemon into the file until --duration, Ctrl-C (SIGINT)
    or SIGTERM, the daemon's stop, or a full disk; the file is closed cleanly in every case."""
    try:
        suffix = _check_output(args)
        if not args.can:
            # Missing optional packages are named before anything is created.
            {".mcap": lambda: _require("mcap.writer", "mcap", "recording to .mcap"),
             ".parquet": lambda: _require("pyarrow.parquet", "pyarrow", "recording to .parquet"),
             ".csv": lambda: None}[suffix]()
        else:
            _require("can", "python-can", "recording CAN frames")
        sub = telemetry.Stream(args.socket, decimation=args.decimation, records=not args.can, frames=args.can)
    except RecordingError as exc:
        return _say(args, str(exc), EXIT_USAGE)
    except telemetry.StreamError as exc:  # the daemon answered and refused
        return _say(args, f"servoloopd refused the subscription: {exc}", EXIT_FAILED)
    except (client.DaemonConnectionError, client.DaemonTimeoutError) as exc:  # names the path and the cause
        return _say(args, str(exc), EXIT_UNREACHABLE)
    with sub:
        try:
            if args.can:
                writer: Any = FrameWriter(args.output, sub.header, args.force)
            else:
                writer = TELEMETRY_WRITERS[suffix](CommitFile(args.output, args.force), sub.header)
        except RecordingError as exc:
            return _say(args, str(exc), EXIT_USAGE)
        return _record_loop(args, sub, writer)


def _record_loop(args: argparse.Namespace, sub: telemetry.Stream, writer: Any) -> int:
    stop_reason = None
    failure = None
    # Ctrl-C and SIGTERM only raise a flag, seen within a poll (0.25 s): the writers are never cut
    # off mid-record, so the file is closed whole.
    signalled: list[str] = []
    previous = {sig: signal.signal(sig, lambda n, _f: signalled.append(signal.Signals(n).name))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    progress = _Progress(args.quiet)
    start = time.monotonic()
    last_unit = start
    # --duration is on the daemon's clock: records and frames from the subscription up to S later.
    # Should the stream stall, the wall clock ends it a little after that.
    end_ns = None if args.duration is None else int(sub.daemon_header["monotonic_ns"]) + round(args.duration * 1e9)
    wall_end = None if args.duration is None else start + args.duration + 5.0
    first_cycle = last_cycle = None
    step = int(sub.header["telemetry_decimation"]) * int(args.decimation)
    missing = 0
    what = "frames" if args.can else "records"
    try:
        while stop_reason is None:
            if signalled:
                stop_reason = "interrupted" if signalled[0] == "SIGINT" else f"stopped by {signalled[0]}"
                break
            if wall_end is not None and time.monotonic() >= wall_end:
                stop_reason = f"{args.duration:g} s passed, though the daemon sent less than that"
                break
            for _kind, item in sub.poll(0.25):
                if end_ns is not None and int(item["t_ns"]) >= end_ns:
                    stop_reason = f"{args.duration:g} s recorded"
                    break
                if not args.can:
                    cycle = int(item["cycle"])
                    if last_cycle is not None and cycle - last_cycle > step:
                        missing += (cycle - last_cycle) // step - 1
                    first_cycle = cycle if first_cycle is None else first_cycle
                    last_cycle = cycle
                writer.write(item)
            if sub.ended is not None and stop_reason is None:
                stop_reason = f"the daemon ended the stream: {sub.ended}"
            now = time.monotonic()
            if writer.pending >= UNIT_BYTES or now - last_unit >= UNIT_SECONDS:
                writer.flush()
                last_unit = now
            progress.update(f"recording {args.output}: {writer.rows} {what}, {now - start:.1f} s"
                            + (f", {missing} missed" if missing else ""))
    except DiskFull as exc:
        failure = str(exc)
    except (RecordingError, telemetry.StreamError, OSError) as exc:
        failure = str(exc)
    finally:
        progress.stop()
        try:
            writer.close()
        except DiskFull as exc:
            failure = failure or str(exc)
        except (RecordingError, OSError) as exc:
            failure = f"{failure}; {exc}" if failure else str(exc)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    span = f", cycles {first_cycle}..{last_cycle}" if first_cycle is not None else ""
    summary = f"{writer.rows} {what}{span}" + (f", {missing} missed (dropped by the daemon)" if missing else "")
    result = {"path": str(args.output), what: writer.rows, "first_cycle": first_cycle, "last_cycle": last_cycle,
              "missed": missing, "stopped": failure or stop_reason}
    if failure:
        return _say(args, f"{failure}; {args.output} is closed and holds {summary}", EXIT_FAILED, result)
    return _say(args, f"{stop_reason}; wrote {summary} to {args.output}", EXIT_OK, result)


# --- status --watch -------------------------------------------------------------------------


def add_watch_arguments(parser: argparse.ArgumentParser) -> None:
    """Add --watch and --interval to `servoloop status`."""
    parser.add_argument("--watch", action="store_true", help="a live view of the daemon's status (Ctrl-C ends it)")
    parser.add_argument("--interval", type=float, default=0.25, metavar="S", help="--watch refresh period (default 0.25 s)")


def status_table(st: dict):
    """The status reply as one rich renderable (the view of status --watch)."""
    from rich.console import Group
    from rich.table import Table
    fault = st.get("fault")
    title = f"servoloopd: {st['state']}, cycle {st['cycle']} at {st['rate_hz']:g} Hz" + (
        f"; fault {fault['reason']}" + (f" ({fault['joint']})" if fault.get("joint") else "") if fault else "")
    joints = Table(title=title, title_justify="left")
    for col in ("joint", "power", "setpoint [rad]", "position [rad]", "velocity [rad/s]", "torque [N m]",
                "command [N m]", "feedback age"):
        joints.add_column(col, justify="left" if col in ("joint", "power") else "right")
    for j in st["joints"]:
        joints.add_row(j["name"], j["drive"]["power"], f"{j['setpoint']:.4f}", f"{j['position']:.4f}",
                       f"{j['velocity']:.3f}", f"{j['torque']:.3f}", f"{j['command']:.3f}", str(j["feedback_age_cycles"]))
    buses = Table()
    for col in ("bus", "state", "load [%]", "tx errors", "rx errors", "tx dropped"):
        buses.add_column(col)
    for b in st["buses"]:
        buses.add_row(b["name"], b["state"], f"{b['load_percent']:.1f}", str(b["tx_error_count"]),
                      str(b["rx_error_count"]), str(b["tx_dropped"]))
    t = st["timing"]
    srv = st.get("server", {})
    line = (f"overruns {t['overruns']}; wake latency p99 {t['wake_latency']['p99_us']:.1f} us, max "
            f"{t['wake_latency']['max_us']:.1f} us; compute p99 {t['compute']['p99_us']:.1f} us; telemetry dropped "
            f"{st['counters']['telemetry_dropped']}; clients {srv.get('clients', 0)}, subscribers "
            f"{srv.get('subscribers', 0)}, stream lines dropped {srv.get('stream_dropped', 0)}")
    return Group(joints, buses, line)


def run_watch(args: argparse.Namespace) -> int:
    """`servoloop status --watch`: the status as a live table until Ctrl-C or the daemon goes."""
    if getattr(args, "json", False):
        return _say(args, "--watch is a live view for a terminal; --json prints one status (without --watch)",
                    EXIT_USAGE, verb="status")
    try:
        Console = telemetry.need_package("rich.console", "rich", "servoloop status --watch").Console
        Live = telemetry.need_package("rich.live", "rich", "servoloop status --watch").Live
    except ImportError as exc:
        print(exc, file=sys.stderr)
        return EXIT_USAGE
    path = args.socket or client.default_socket_path()
    try:
        with client.Client(path) as c, Live(console=Console(), refresh_per_second=max(1, round(1 / args.interval)),
                                            screen=False) as live:
            while True:
                live.update(status_table(c.status()))
                time.sleep(args.interval)
    except KeyboardInterrupt:
        return EXIT_OK
    except (client.DaemonConnectionError, client.DaemonTimeoutError) as exc:  # names the path and the cause
        print(f"servoloop status --watch: {exc}", file=sys.stderr)
        return EXIT_UNREACHABLE
    except client.DaemonError as exc:
        print(f"servoloop status --watch: {path}: {exc}", file=sys.stderr)
        return EXIT_FAILED


def main(argv: list[str] | None = None) -> int:
    """`python -m servoloop.record record ...` / `... watch`: the verbs without the servoloop CLI."""
    parser = argparse.ArgumentParser(prog="python -m servoloop.record")
    sub = parser.add_subparsers(dest="command", required=True)
    add_record_parser(sub)
    watch = sub.add_parser("watch", help="servoloop status --watch")
    add_watch_arguments(watch)
    watch.add_argument("--socket", default=None)
    watch.set_defaults(func=run_watch)
    args = parser.parse_args(argv)
    return args.func(args)



__all__ = ["CommitFile", "DiskFull", "RecordingError", "add_record_parser", "add_watch_arguments", "run_record",
           "main", "run_watch", "status_table"]


if __name__ == "__main__":
    sys.exit(main())
