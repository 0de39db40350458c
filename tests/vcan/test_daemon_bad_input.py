"""Bad input never crashes the daemon or moves the motor unsafely; it is refused or counted."""

from __future__ import annotations

import socket
import time

import pytest


def _raw_socket(path: str) -> socket.socket:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.settimeout(5)
    s.connect(path)
    return s


def test_malformed_requests_get_errors_and_the_daemon_keeps_running(rig):
    rig.start_sim()
    rig.start_daemon()
    with rig.client() as c:
        for line, needle in [
            ("not json", "not valid JSON"),
            ("[1, 2]", "must be a JSON object"),
            ('{"cmd": 7}', "\"cmd\" must be a string"),
            ('{"cmd": "status", "cmd": "stop"}', "duplicate key \"cmd\""),  # the last would win
            ('{"cmd": "set", "joint": "j1", "position": 0.5, "velocty": 1}', "did you mean \"velocity\"?"),
            ('{"cmd": "fly"}', "unknown cmd"),
            ('{"cmd": "set", "joint": "nope", "position": 0.1}', "unknown joint"),
            ('{"cmd": "set", "joint": "j1"}', "needs \"position\""),
            ('{"cmd": "set", "joint": "j1", "position": "high"}', "must be a number"),
            ('{"cmd": "set", "joint": "j1", "position": NaN}', "not valid JSON"),  # JSON has no NaN
            ('{"cmd": "set", "joint": "j1", "position": 1e400}', "not valid JSON"),  # nor infinity
            ('{"cmd": "set", "joint": "j1", "position": 10.0}', "outside the limits"),
        ]:
            reply = c.raw(line)
            assert reply["ok"] is False, line
            assert needle in reply["error"], (line, reply)
        assert c.status()["joints"][0]["setpoint"] == 0.0, "no refused request changed the setpoint"
    # An oversized request line is refused and that client dropped; others are unaffected.
    s = _raw_socket(rig.socket)
    s.sendall(b"x" * (200 * 1024))
    reply = s.recv(4096)
    assert b"longer than" in reply
    s.close()
    assert rig.status()["state"] == "running"


def _rss_kib(pid: int) -> int:
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


def test_a_client_that_never_reads_is_dropped_and_the_daemons_memory_stays_bounded(rig):
    rig.start_sim()
    rig.start_daemon()
    rss_before = _rss_kib(rig.daemon.pid)
    hog = _raw_socket(rig.socket)
    hog.settimeout(0.5)
    request = b'{"cmd": "status"}\n'
    sent = 0
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and sent < 200_000:  # up to about 600 MB of replies asked for
            hog.sendall(request)
            sent += 1
    except (BrokenPipeError, ConnectionResetError, TimeoutError, socket.timeout):
        pass  # dropped (or the daemon no longer reads from it: it was dropped just now)
    status = rig.wait_status(lambda s: s["server"]["dropped_unread"] >= 1, timeout=30, what="the hog dropped")
    hog.close()
    grown_kib = _rss_kib(rig.daemon.pid) - rss_before
    print(f"hog sent {sent} requests; daemon RSS grew by {grown_kib} KiB")
    assert status["state"] == "running" and status["fault"] is None
    assert status["server"]["max_clients"] == 16
    # One client's unread replies are capped at socket.max_unread_bytes (256 KiB) plus the
    # kernel's socket buffer; the bound here leaves room for the allocator.
    assert grown_kib < 16 * 1024, f"daemon RSS grew by {grown_kib} KiB"


def test_malformed_frames_and_unknown_node_ids_are_counted_not_fatal(rig, python_can_bus):
    can = pytest.importorskip("can")
    rig.start_sim()
    rig.start_daemon()
    before = rig.status()["counters"]
    # Frames for node ids nobody drives, and short garbage that claims to come from our motor.
    for i in range(20):
        python_can_bus.send(can.Message(arbitration_id=0x055, data=[i] * 6, is_extended_id=False))
        python_can_bus.send(can.Message(arbitration_id=0x1ABCDE, data=[1, 2, 3], is_extended_id=True))
    time.sleep(0.5)
    after = rig.wait_status(lambda s: s["counters"]["rx_unrouted"] >= before["rx_unrouted"] + 40,
                            timeout=10, what="unknown frames counted")
    assert after["state"] == "running" and after["fault"] is None
    assert rig.daemon.poll() is None
