"""servoloopd speaks systemd's notify protocol (share/systemd/servoloopd.service is Type=notify):
the real daemon on vcan, with NOTIFY_SOCKET pointing at a datagram socket bound here as systemd
binds its own, and WATCHDOG_USEC set as systemd sets it for WatchdogSec=.

READY=1 comes only after the drive was enabled (its enter-motor-mode frame, captured with
python-can, is older), WATCHDOG=1 at half the watchdog timeout while the control thread cycles,
STOPPING=1 once a SIGTERM has begun the stop, and no WATCHDOG=1 after it. The byte format and the
rate limit against a given clock are tested in tests/cpp/daemon/test_sd_notify.cpp."""

from __future__ import annotations

import os
import socket
import threading
import time

import pytest

ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
WATCHDOG_S = 1.0  # WATCHDOG_USEC as WatchdogSec=1s gives it: a ping every 0.5 s
RUN_S = 3.0


class FakeSystemd:
    """A datagram socket where the daemon's notifications arrive, each kept with its arrival time."""

    def __init__(self, path: str):
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(path)
        self.sock.settimeout(0.05)
        self.messages: list[tuple[float, str]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._receive, daemon=True)
        self._thread.start()

    def _receive(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.sock.recv(4096)
            except socket.timeout:
                continue
            self.messages.append((time.time(), data.decode()))

    def close(self) -> list[tuple[float, str]]:
        self._stop.set()
        self._thread.join()
        self.sock.close()
        return self.messages


def _first_enable_frame_time(bus, deadline_s: float, seen: list) -> None:
    """The kernel timestamp of the daemon's first enter-motor-mode frame to node 1, into seen."""
    deadline = time.monotonic() + deadline_s
    while time.monotonic() < deadline:
        msg = bus.recv(timeout=0.05)
        if msg is not None and bytes(msg.data) == ENTER_MOTOR_MODE:
            seen.append(msg.timestamp)
            return


def test_ready_after_enable_watchdog_while_running_and_stopping_on_sigterm(rig, tmp_path):
    can = pytest.importorskip("can")
    rig.start_sim()
    systemd = FakeSystemd(str(tmp_path / "notify.sock"))
    bus = can.Bus(interface="socketcan", channel="vcan0",
                  can_filters=[{"can_id": 1, "can_mask": 0x7FF, "extended": False}])
    enabled_at: list[float] = []
    watcher = threading.Thread(target=_first_enable_frame_time, args=(bus, 60, enabled_at), daemon=True)
    watcher.start()
    env = dict(os.environ, NOTIFY_SOCKET=systemd.path, WATCHDOG_USEC=str(int(WATCHDOG_S * 1e6)))
    try:
        rig.start_daemon_with(rig.write_config(), env=env)
        watcher.join()
        time.sleep(RUN_S)
        out = rig.terminate(rig.daemon)
        exit_code = rig.daemon.returncode
        time.sleep(0.3)  # anything still in flight has arrived
    finally:
        bus.shutdown()
        messages = systemd.close()
    assert exit_code == 0, out
    texts = [m for _, m in messages]
    assert enabled_at, "the daemon never sent its drive the enter-motor-mode frame"
    ready = [i for i, m in enumerate(texts) if m.startswith("READY=1")]
    assert len(ready) == 1, texts
    t_ready = messages[ready[0]][0]
    assert texts[ready[0]] == (f"READY=1\nSTATUS=running 1 joint(s) at 1000 Hz; socket {rig.socket}\n"
                               f"MAINPID={rig.daemon.pid}")
    assert t_ready > enabled_at[0], "READY=1 before the drive was enabled"
    assert ready[0] == 0, f"nothing comes before READY=1: {texts}"

    stopping = [i for i, m in enumerate(texts) if m == "STOPPING=1"]
    assert len(stopping) == 1 and stopping[0] == len(texts) - 1, \
        f"STOPPING=1 is the last message, no WATCHDOG=1 after it: {texts}"
    pings = [t for t, m in messages[ready[0] + 1:stopping[0]] if m == "WATCHDOG=1"]
    assert len(pings) == stopping[0] - ready[0] - 1, f"only WATCHDOG=1 between READY and STOPPING: {texts}"
    # systemd kills a unit whose pings are WATCHDOG_USEC apart; the daemon pings every half of it.
    gaps = [b - a for a, b in zip([t_ready] + pings, pings)]
    assert pings and max(gaps) < WATCHDOG_S, f"gaps between pings {gaps}"
    running_s = messages[stopping[0]][0] - t_ready
    expected = running_s / (WATCHDOG_S / 2)
    assert expected - 2 <= len(pings) <= expected + 2, f"{len(pings)} pings in {running_s:.2f} s"
