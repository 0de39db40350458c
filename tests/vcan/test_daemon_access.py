"""Who may command the real daemon, tried as a hostile local user would: a client process running
as uid 65534 (nobody) against a socket file left at mode 0666 is refused with one error line and
moves nothing; as a member of socket.group it may command; as a member of socket.read_only_group
it may only ask for status. The refusals are counted in status."""

from __future__ import annotations

import grp
import json
import os
import shutil
import socket
import tempfile
from pathlib import Path

import pytest

NOBODY = 65534

def _as_user(socket_path: str, *requests: dict, gid: int, groups: list[int]) -> list[dict]:
    """Every reply a client running as uid 65534 with these groups reads: a forked child drops
    its credentials, connects, sends the requests and passes the replies back through a pipe
    (an interpreter it would exec may live where uid 65534 cannot read)."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        code = 1
        try:
            os.close(read_end)
            os.setgroups(groups)
            os.setgid(gid)
            os.setuid(NOBODY)
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                s.settimeout(20)
                s.connect(socket_path)
                try:
                    s.sendall("".join(json.dumps(r) + "\n" for r in requests).encode())
                except (BrokenPipeError, ConnectionResetError):
                    pass  # a refused client may be closed before it has sent: read what it was told
                data = b""
                while data.count(b"\n") < len(requests):
                    chunk = s.recv(65536)
                    if not chunk:
                        break
                    data += chunk
            os.write(write_end, data)
            code = 0
        except BaseException as e:  # noqa: BLE001 - reported to the parent as text
            os.write(write_end, f"<child: {e!r}>".encode())
        finally:
            os._exit(code)
    os.close(write_end)
    with os.fdopen(read_end, "rb") as f:
        out = f.read().decode()
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0, out
    return [json.loads(line) for line in out.splitlines()]


@pytest.fixture
def open_rig(rig):
    """The rig with its socket in a directory everyone may pass through (pytest's own temporary
    directories are 0700), so that only the daemon's own check stands between another uid and
    the socket."""
    if os.geteuid() != 0:
        pytest.skip("needs root to run clients as uid 65534")
    public = Path(tempfile.mkdtemp(prefix="servoloop-access-", dir="/tmp"))
    os.chmod(public, 0o755)
    rig.socket = str(public / "servoloopd.sock")
    yield rig
    rig.close()
    shutil.rmtree(public, ignore_errors=True)


def _start(rig, socket_keys: str) -> None:
    rig.start_sim()
    config = rig.write_config()
    config.write_text(config.read_text().replace("[socket]\n", "[socket]\n" + socket_keys, 1))
    rig.start_daemon_with(config)


SET = {"cmd": "set", "joint": "j1", "position": 0.5}
STOP = {"cmd": "stop"}


def test_another_uid_is_refused_even_with_mode_0666_and_moves_nothing(open_rig):
    rig = open_rig
    _start(rig, 'mode = "0666"\n')
    assert os.stat(rig.socket).st_mode & 0o777 == 0o666
    before = rig.status()["joints"][0]["setpoint"]
    replies = _as_user(rig.socket, SET, STOP, gid=NOBODY, groups=[])
    assert len(replies) == 1, replies
    assert replies[0]["ok"] is False
    assert replies[0]["error"].startswith("permission denied: uid 65534 (pid "), replies
    assert "allowed are root, the daemon's uid 0" in replies[0]["error"]
    st = rig.status()
    assert st["state"] == "running" and st["joints"][0]["setpoint"] == before
    assert st["server"]["refused"] == 1
    assert rig.daemon.poll() is None, "the daemon is still running"


def test_a_member_of_socket_group_may_command_and_owns_the_socket_file(open_rig):
    rig = open_rig
    nogroup = grp.getgrnam("nogroup").gr_gid
    _start(rig, 'group = "nogroup"\n')
    st = os.stat(rig.socket)
    assert st.st_gid == nogroup and st.st_mode & 0o777 == 0o660
    # nobody, with the group only as a supplementary one.
    users = grp.getgrnam("users").gr_gid
    replies = _as_user(rig.socket, SET, {"cmd": "status"}, gid=users, groups=[nogroup])
    assert replies[0] == {"ok": True}
    assert replies[1]["ok"] is True and replies[1]["server"]["refused"] == 0
    rig.wait_status(lambda st: st["joints"][0]["setpoint"] == 0.5, 10, "the member's setpoint in the loop")


def test_the_read_only_group_may_only_ask_for_status(open_rig):
    rig = open_rig
    users = grp.getgrnam("users").gr_gid
    _start(rig, 'mode = "0666"\nread_only_group = "users"\n')
    replies = _as_user(rig.socket, {"cmd": "status"}, SET, STOP, gid=users, groups=[])
    assert replies[0]["ok"] is True and replies[0]["state"] == "running"
    for reply, cmd in zip(replies[1:], ["set", "stop"]):
        assert reply["ok"] is False
        assert reply["error"].startswith(f"permission denied: '{cmd}' needs operator access; uid 65534"), reply
    st = rig.status()
    assert st["state"] == "running" and st["server"]["refused_requests"] == 2
    assert rig.daemon.poll() is None, "the read-only client's stop did not stop it"
