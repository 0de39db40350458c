"""Client for servoloopd's control socket (newline-delimited JSON over a Unix socket).

Three ways a request fails, each naming the socket path: :class:`DaemonConnectionError` (no daemon
there, no permission, the connection broke), :class:`DaemonTimeoutError` (no reply in time) and
:class:`DaemonError` (the daemon answered and refused). With the compiled core installed they are
:class:`servoloop.Error` s like every other servoloop exception; without it, the client still works.
"""

from __future__ import annotations

import builtins
import errno
import json
import os
import socket
import time
import warnings
from pathlib import Path
from typing import Any

try:  # the pure-Python client works without the extension, with builtin bases instead
    from ._core import Error as _Error
    from ._core import TimeoutError as _TimeoutError
except ImportError:  # pragma: no cover - exercised only where the extension is not built
    _Error = RuntimeError
    _TimeoutError = builtins.TimeoutError

DEFAULT_SOCKET = "/run/servoloop/servoloopd.sock"

# What a failed connect() means here, said so that the user knows what to change.
_CONNECT_HINTS = {
    errno.ENOENT: "no socket there: is servoloopd running, and with this socket "
                  "([socket].path in its config, servoloopd --socket, $SERVOLOOP_RUNTIME_DIR)?",
    errno.ENOTDIR: "a part of the path is not a directory",
    errno.EACCES: "permission denied: the socket admits root, servoloopd's own user and members of "
                  "its [socket].group (docs/security.md)",
    errno.ECONNREFUSED: "nothing listens there: a socket file left by a servoloopd that is gone",
    errno.ENOTSOCK: "the path is not a socket",
}


def default_socket_path() -> str:
    """The daemon's default socket path ($SERVOLOOP_RUNTIME_DIR/servoloopd.sock when set)."""
    runtime_dir = os.environ.get("SERVOLOOP_RUNTIME_DIR")
    return str(Path(runtime_dir) / "servoloopd.sock") if runtime_dir else DEFAULT_SOCKET


class DaemonError(_Error):
    """The daemon answered a request with ok = false; the message is the daemon's reason."""


class DaemonConnectionError(_Error, builtins.ConnectionError):
    """servoloopd could not be reached at `path`, or it closed the connection; `errno` is the
    cause (None when the daemon hung up). Also a ConnectionError, so an OSError."""

    def __init__(self, path: str, message: str, err: int | None = None):
        super().__init__(message)
        self.path = path
        self.errno = err
        self.strerror = os.strerror(err) if err is not None else None

    def __str__(self) -> str:
        return str(self.args[0])


class DaemonTimeoutError(_TimeoutError, builtins.TimeoutError):
    """servoloopd did not answer within the client's timeout [s]; also the builtin TimeoutError."""


def _errno_name(err: int | None) -> str:
    return errno.errorcode.get(err, str(err)) if err is not None else "?"


def connect(path: str, timeout: float) -> socket.socket:
    """A Unix stream socket connected to servoloopd at `path` within `timeout` [s]; raises
    DaemonConnectionError naming the path and the cause, or DaemonTimeoutError."""
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(timeout)
    try:
        sock.connect(path)
    except builtins.TimeoutError:
        sock.close()
        raise DaemonTimeoutError(f"servoloopd at {path} did not accept the connection within {timeout:g} s") from None
    except OSError as exc:
        sock.close()
        hint = _CONNECT_HINTS.get(exc.errno, exc.strerror or str(exc))
        raise DaemonConnectionError(
            path, f"cannot reach servoloopd at {path}: {hint} ({_errno_name(exc.errno)})", exc.errno) from None
    return sock


class Client:
    """A connection to servoloopd. Use as a context manager."""

    def __init__(self, path: str | None = None, timeout: float = 5.0):
        """Connect to the socket at `path` (default_socket_path() when None); `timeout` [s] bounds
        the connect and every reply. Raises DaemonConnectionError or DaemonTimeoutError."""
        self.path = path or default_socket_path()
        self.timeout = timeout
        self._buf = b""
        self._sock = connect(self.path, timeout)

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def request(self, cmd: str, **fields: Any) -> dict:
        """Send one request and return the reply; raises DaemonError when ok is false."""
        reply = self.raw(json.dumps({"cmd": cmd, **fields}))
        if not reply.get("ok", False):
            raise DaemonError(reply.get("error", "request failed"))
        return reply

    def raw(self, line: str) -> dict:
        """Send one raw request line and return the parsed reply, whatever it says."""
        try:
            self._sock.sendall(line.encode() + b"\n")
            while b"\n" not in self._buf:
                chunk = self._sock.recv(65536)
                if not chunk:
                    raise DaemonConnectionError(self.path, f"servoloopd at {self.path} closed the connection")
                self._buf += chunk
        except builtins.TimeoutError:
            raise DaemonTimeoutError(f"servoloopd at {self.path} did not answer within {self.timeout:g} s") from None
        except DaemonConnectionError:
            raise
        except OSError as exc:  # EPIPE, ECONNRESET: the daemon went away mid-request
            raise DaemonConnectionError(
                self.path, f"the connection to servoloopd at {self.path} broke: {exc.strerror or exc} "
                           f"({_errno_name(exc.errno)})", exc.errno) from None
        line_bytes, self._buf = self._buf.split(b"\n", 1)
        return json.loads(line_bytes)

    def status(self) -> dict:
        """The daemon's state, cycle, fault, every joint and the loop timing (docs/daemon.md)."""
        return self.request("status")

    def set_setpoint(self, joint: str, position: float, velocity: float = 0.0, torque_ff: float = 0.0) -> dict:
        """Command `joint`: position [rad], velocity [rad/s] and torque feed-forward [N m] (the
        daemon's set_setpoint, checked against the joint's limits); returns the daemon's reply."""
        return self.request("set", joint=joint, position=position, velocity=velocity, torque_ff=torque_ff)

    def set_position(self, joint: str, position: float, velocity: float = 0.0, torque_ff: float = 0.0) -> dict:
        """Deprecated name of set_setpoint."""
        warnings.warn("Client.set_position is deprecated: use Client.set_setpoint", DeprecationWarning, stacklevel=2)
        return self.set_setpoint(joint, position, velocity, torque_ff)

    def reset(self) -> dict:
        """Re-enable the drives and clear a latched fault; returns once the loop runs again (the
        reply's "cleared" is the fault), raises DaemonError naming the drive that is not ready."""
        return self.request("reset")

    def stop(self) -> dict:
        """Stop the daemon (it disables every drive, then exits); returns the daemon's reply."""
        return self.request("stop")

    def stream(self, decimation: int = 1, *, records: bool = True, frames: bool = False):
        """Subscribe on a connection of its own (docs/daemon.md "Streaming"): a
        servoloop.telemetry.Stream whose iteration yields every decimation-th telemetry record
        (numpy records, fields telemetry.record_dtype) or, with frames=True, CAN frames. Use it as
        a context manager; raises telemetry.StreamError when the daemon refuses the subscription."""
        from .telemetry import Stream

        return Stream(self.path, decimation=decimation, records=records, frames=frames, connect_timeout=self.timeout)


def wait_for_socket(path: str, timeout: float, proc=None) -> None:
    """Wait up to timeout [s] until a daemon answers on path; raises DaemonTimeoutError (a
    TimeoutError) naming the last failure, or RuntimeError if proc died first."""
    deadline = time.monotonic() + timeout
    last: Exception | None = None
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"servoloopd exited with status {proc.returncode} before its socket came up")
        try:
            with Client(path, timeout=2.0) as c:
                c.status()
                return
        except (OSError, DaemonError, ValueError) as exc:
            last = exc
            time.sleep(0.05)
    raise DaemonTimeoutError(f"servoloopd did not answer on {path} within {timeout} s ({last})")
