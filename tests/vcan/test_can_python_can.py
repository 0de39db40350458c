"""servoloop's SocketCanBus against the real python-can on a real kernel vcan.

python-can is the independent peer: every frame servoloop sends must reach python-can byte for
byte, and every frame python-can sends must reach servoloop. Runs where vcan0 exists (inside the
vcan harness: ``tools/vcan-run -- python -m pytest tests/vcan``); skips elsewhere.
"""

from __future__ import annotations

import os
import random
import time

import pytest

can = pytest.importorskip("can", reason="python-can is not installed (pip install python-can)")

CHANNEL = "vcan0"
pytestmark = [
    pytest.mark.vcan,
    pytest.mark.skipif(
        not os.path.exists(f"/sys/class/net/{CHANNEL}"),
        reason=f"no {CHANNEL} here: run through the vcan harness (tools/vcan-run -- pytest tests/vcan)",
    ),
]

from servoloop import _core  # noqa: E402  (after the skip marks: importing needs the build)

FD_LENGTHS = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64]
DEADLINE_S = 5.0  # generous: syscalls in the UML guest are slow


@pytest.fixture
def peer():
    """python-can on the same interface, FD-capable, not seeing its own frames."""
    bus = can.Bus(interface="socketcan", channel=CHANNEL, fd=True)
    yield bus
    bus.shutdown()


@pytest.fixture
def ours():
    with _core.SocketCanBus(CHANNEL, fd=True) as bus:
        yield bus


def to_message(f: _core.Frame) -> can.Message:
    return can.Message(
        arbitration_id=f.id,
        is_extended_id=f.extended,
        is_remote_frame=f.rtr,
        is_fd=f.fd,
        bitrate_switch=f.brs,
        dlc=f.len,
        data=None if f.rtr else f.data,
    )


def assert_same(msg: can.Message, f: _core.Frame) -> None:
    """Field by field, as python-can decoded the kernel's bytes."""
    assert msg is not None, f"python-can received nothing for {f!r}"
    assert not msg.is_error_frame
    got = (msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame, msg.is_fd, msg.bitrate_switch, msg.dlc)
    assert got == (f.id, f.extended, f.rtr, f.fd, f.brs, f.len), f"{msg} vs {f!r}"
    if not f.rtr:
        assert bytes(msg.data) == f.data, f"{msg} vs {f!r}"


def receive_ours(bus, count: int, deadline_s: float = DEADLINE_S) -> list:
    frames: list = []
    end = time.monotonic() + deadline_s
    while len(frames) < count and time.monotonic() < end:
        if bus.wait_readable(timeout_s=0.1):
            frames += bus.receive(max_frames=64)
    return frames


def receive_peer(bus, count: int) -> list:
    msgs = []
    while len(msgs) < count:
        msg = bus.recv(timeout=DEADLINE_S)
        if msg is None:
            break
        msgs.append(msg)
    return msgs


def random_frame(rng: random.Random) -> _core.Frame:
    extended = rng.random() < 0.5
    ident = rng.randrange(0x20000000 if extended else 0x800)
    if rng.random() < 0.5:
        n = rng.choice(FD_LENGTHS)
        return _core.Frame(ident, rng.randbytes(n), extended=extended, fd=True, brs=rng.random() < 0.5)
    if rng.random() < 0.1:
        return _core.Frame(ident, extended=extended, rtr=True, len=rng.randrange(9))
    return _core.Frame(ident, rng.randbytes(rng.randrange(9)), extended=extended)


KNOWN = {
    "classic standard": _core.Frame(0x123, bytes.fromhex("DEADBEEF01020304")),
    "classic extended 29-bit": _core.Frame(0x1ABCDEF5, b"\x11\x22\x33", extended=True),
    "max extended id": _core.Frame(0x1FFFFFFF, b"\xff", extended=True),
    "standard id 0": _core.Frame(0x000, b"\x00"),
    "RTR standard": _core.Frame(0x7FF, rtr=True, len=3),
    "RTR extended": _core.Frame(0x18FF0001, extended=True, rtr=True, len=8),
    "zero-length": _core.Frame(0x456, b""),
    "FD 12 bytes BRS": _core.Frame(0x321, bytes(range(12)), fd=True, brs=True),
    "FD 64 bytes BRS": _core.Frame(0x10, bytes(range(0xC0, 0x100)), fd=True, brs=True),
    "FD 64 bytes extended": _core.Frame(0x1234567, bytes(range(64)), extended=True, fd=True),
    "FD 5 bytes": _core.Frame(0x55, b"abcde", fd=True),
}


@pytest.mark.parametrize("name", list(KNOWN))
def test_python_can_receives_what_we_send(ours, peer, name):
    frame = KNOWN[name]
    assert frame.is_valid()
    assert ours.send(frame) == _core.SendStatus.ok
    assert_same(peer.recv(timeout=DEADLINE_S), frame)


@pytest.mark.parametrize("name", list(KNOWN))
def test_we_receive_what_python_can_sends(ours, peer, name):
    frame = KNOWN[name]
    peer.send(to_message(frame))
    got = receive_ours(ours, 1)
    assert got == [frame]
    assert got[0].data == (b"" if frame.rtr else frame.data)  # __eq__ aside, the bytes themselves


def test_random_frames_both_ways(ours, peer):
    rng = random.Random(20240611)
    frames = [random_frame(rng) for _ in range(400)]
    for start in range(0, len(frames), 25):  # chunks stay far below the socket buffers
        chunk = frames[start : start + 25]
        assert ours.send_batch(chunk) == len(chunk)
        msgs = receive_peer(peer, len(chunk))
        assert len(msgs) == len(chunk)
        for frame, msg in zip(chunk, msgs):
            assert_same(msg, frame)
        for frame in chunk:
            peer.send(to_message(frame))
        assert receive_ours(ours, len(chunk)) == chunk
    counters = ours.counters()
    assert counters["tx_frames"] == len(frames)
    assert counters["rx_frames"] == len(frames)
    assert counters["rx_overflow"] == 0


def passes(msg: can.Message) -> bool:
    """The filters below, written out independently of servoloop's Filter."""
    if msg.is_extended_id:
        return msg.arbitration_id & 0x1FFFFF00 == 0x18DA0000
    return msg.arbitration_id & 0x7F0 == 0x100


def test_kernel_filters_drop_non_matching_frames(peer):
    filters = [_core.Filter(0x100, 0x7F0), _core.Filter(0x18DA00F1, 0x1FFFFF00, extended=True)]
    rng = random.Random(7)
    msgs = [
        can.Message(arbitration_id=0x105, is_extended_id=False, data=b"\x01"),
        can.Message(arbitration_id=0x105, is_extended_id=True, data=b"\x02"),  # std filter: no
        can.Message(arbitration_id=0x205, is_extended_id=False, data=b"\x03"),
        can.Message(arbitration_id=0x18DA0012, is_extended_id=True, data=b"\x04"),
        can.Message(arbitration_id=0x18DB0012, is_extended_id=True, data=b"\x05"),
        can.Message(arbitration_id=0x10F, is_extended_id=False, is_remote_frame=True, dlc=2),
        can.Message(arbitration_id=0x100, is_extended_id=False, is_fd=True, data=bytes(20)),
    ]
    for _ in range(150):
        ext = rng.random() < 0.5
        if rng.random() < 0.5:  # near the filters, so that about half pass
            ident = (0x18DA0000 | rng.randrange(0x100)) if ext else (0x100 | rng.randrange(0x10))
        else:
            ident = rng.randrange(0x20000000 if ext else 0x800)
        data = rng.randbytes(rng.randrange(9))
        msgs.append(can.Message(arbitration_id=ident, is_extended_id=ext, data=data))
    expected = [m for m in msgs if passes(m)]
    assert 20 < len(expected) < len(msgs) - 20, "the sample must exercise both outcomes"
    with _core.SocketCanBus(CHANNEL, fd=True, filters=filters) as bus:
        for start in range(0, len(msgs), 25):
            for m in msgs[start : start + 25]:
                peer.send(m)
        got = receive_ours(bus, len(expected))
        assert not bus.wait_readable(timeout_s=0.3), "a frame the filters should drop arrived"
    assert len(got) == len(expected)
    for frame, msg in zip(got, expected):
        assert (frame.id, frame.extended, frame.rtr, frame.fd) == (
            msg.arbitration_id,
            msg.is_extended_id,
            msg.is_remote_frame,
            msg.is_fd,
        )
        if not msg.is_remote_frame:
            assert frame.data == bytes(msg.data)


def test_timestamps_match_python_can(ours, peer):
    """Both sockets read the kernel's one receive stamp of each frame."""
    before = time.time_ns()
    with can.Bus(interface="socketcan", channel=CHANNEL, fd=True) as other:
        for i in range(50):
            peer.send(can.Message(arbitration_id=0x200 + i, is_extended_id=False, data=bytes([i])))
        mine = receive_ours(ours, 50)
        theirs = receive_peer(other, 50)
    after = time.time_ns()
    assert len(mine) == len(theirs) == 50
    stamps = [f.timestamp_ns for f in mine]
    assert all(before - 1_000_000_000 <= t <= after for t in stamps), (before, stamps[:3], after)
    assert stamps == sorted(stamps), "receive stamps go forward"
    for f, m in zip(mine, theirs):
        assert f.id == m.arbitration_id
        assert abs(f.timestamp_ns * 1e-9 - m.timestamp) < 1e-5


def test_timestamps_can_be_off(peer):
    with _core.SocketCanBus(CHANNEL, timestamps=False) as bus:
        peer.send(can.Message(arbitration_id=0x42, is_extended_id=False, data=b"x"))
        got = receive_ours(bus, 1)
    assert [f.timestamp_ns for f in got] == [0]


def test_fd_frame_on_classic_bus_is_invalid(peer):
    with _core.SocketCanBus(CHANNEL) as classic:
        assert not classic.is_fd
        status = classic.send(_core.Frame(0x321, bytes(12), fd=True, brs=True))
        assert status == _core.SendStatus.invalid
        assert classic.counters()["tx_invalid"] == 1
        assert classic.last_error == 22  # EINVAL
        assert classic.send(_core.Frame(0x800, b"")) == _core.SendStatus.invalid  # 12-bit std id
    assert peer.recv(timeout=0.3) is None, "an invalid frame must not reach the bus"


def test_classic_bus_does_not_see_fd_frames(peer):
    with _core.SocketCanBus(CHANNEL) as classic:
        peer.send(can.Message(arbitration_id=0x1, is_extended_id=False, is_fd=True, data=bytes(16)))
        peer.send(can.Message(arbitration_id=0x2, is_extended_id=False, data=b"\x02"))
        got = receive_ours(classic, 1)
    assert got == [_core.Frame(0x2, b"\x02")]


def test_error_frames_are_counted_not_returned(ours, peer):
    peer.send(can.Message(arbitration_id=0x004, is_error_frame=True, is_extended_id=False, dlc=8, data=bytes(8)))
    peer.send(can.Message(arbitration_id=0x7, is_extended_id=False, data=b"\x07"))
    assert receive_ours(ours, 1) == [_core.Frame(0x7, b"\x07")]
    assert ours.counters()["rx_error_frames"] == 1


def test_receive_own_and_loopback(peer):
    frame = _core.Frame(0x66, b"own")
    with _core.SocketCanBus(CHANNEL, receive_own=True) as echo:
        assert echo.send(frame) == _core.SendStatus.ok
        assert receive_ours(echo, 1) == [frame]
        assert_same(peer.recv(timeout=DEADLINE_S), frame)
    with _core.SocketCanBus(CHANNEL, loopback=False) as silent:
        assert silent.send(frame) == _core.SendStatus.ok
    assert peer.recv(timeout=0.3) is None, "loopback=False: no local socket sees our frames"


def test_overflow_is_counted(peer):
    with _core.SocketCanBus(CHANNEL, rcvbuf_bytes=4096) as small:
        for i in range(300):
            peer.send(can.Message(arbitration_id=0x300, is_extended_id=False, data=i.to_bytes(2, "big")))
        got = small.receive(max_frames=1000)
        assert 0 < len(got) < 300
        assert [int.from_bytes(f.data, "big") for f in got] == list(range(len(got))), "oldest kept"
        assert small.counters()["rx_overflow"] == 300 - len(got)


def test_errors_are_clear():
    with pytest.raises(_core.CanError, match="'nosuchcan3' not found.*ip link add dev nosuchcan3 type vcan.*servoloop vcan"):
        _core.SocketCanBus("nosuchcan3")
    with pytest.raises(_core.CanError, match="'lo' is not a CAN interface"):
        _core.SocketCanBus("lo")
    with pytest.raises(_core.CanError, match="filter 0.*0x800"):
        _core.SocketCanBus(CHANNEL, filters=[_core.Filter(0x800, 0x7FF)])


def test_closed_bus_reports_error(peer):
    bus = _core.SocketCanBus(CHANNEL)
    assert bus.fileno() >= 0 and bus.is_open and bus.interface == CHANNEL
    bus.close()
    assert not bus.is_open and bus.fileno() == -1
    assert bus.send(_core.Frame(1, b"")) == _core.SendStatus.error
    assert bus.receive() == []
