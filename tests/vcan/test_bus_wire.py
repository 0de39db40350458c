"""The bus-load planner against a simulated 1 Mbit/s wire (servoloop-sim --wire) with the real
daemon at 1 kHz: a bus the planner accepts carries every frame; one it refuses (forced with
max_load_percent = 1000, simulation only) loses frames and the daemon misses replies.
The assertions hold whatever rate the loaded guest lets the daemon cycle at: the accepted case
checks per-frame wire time and lost frames, not a load figure that depends on the cycle rate.

What the wire model decides (frames lost to a full transmit queue or replaced in a mailbox) is
asserted exactly: it depends on frame times and arbitration, not on when the guest wakes. The
daemon's missed replies also count the User-Mode Linux guest's late wake-ups, so the accepted
case allows a few of those. The guest's stalls of several milliseconds also make the daemon send
a few cycles' commands at once, which Linux's default transmit queue of 10 frames can overflow
(docs/can.md shows it); the accepted case gives the host a queue of 64 so that only the bus
decides."""

from __future__ import annotations

import pytest

from wire_rig import run


def test_a_bus_the_planner_accepts_carries_every_frame(tmp_path):
    r = run(tmp_path, joints=2, txqueuelen=64)
    assert r.predicted_worst_percent == pytest.approx(2 * 2 * 135e-6 * 1000 * 100)  # 54 %
    assert r.host_queue_overflows == 0 and r.replaced == 0, r
    assert r.daemon_state == "running", r
    # Every frame is an 8-byte command or reply: 111 bits without stuff bits, 135 at most.
    assert 111e-6 <= r.wire_busy_s / r.wire_frames <= 135e-6, r
    # Under the planned worst case; the daemon sees every frame of this bus: the same share.
    assert 0 < r.measured_percent <= r.predicted_worst_percent, r
    assert r.daemon_percent == pytest.approx(r.measured_percent, abs=10), r


def test_a_bus_the_planner_refuses_loses_frames_and_replies(tmp_path):
    r = run(tmp_path, joints=8)
    assert r.predicted_worst_percent > 200, r  # 216 %: refused without the override
    # The wire is busy whenever the daemon runs; the guest's stalls (tens of ms under a loaded
    # host, when the daemon offers nothing) idle it: 89.98 % was seen once with a parallel build.
    assert r.measured_percent > 75, r
    # MIT replies (id 0) win arbitration over the commands (ids 1..8), which pile up in the
    # host's queue and are dropped; drives without a command send no reply.
    assert r.host_queue_overflows > 0, r
    assert r.missed_fraction > 0.2, r
