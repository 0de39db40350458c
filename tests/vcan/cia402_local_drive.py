"""A CiA 402 drive built from the Python canopen library's LocalNode: an independent slave for our
C++ master (tests/vcan/test_cia402_local_node.py).

canopen's LocalNode brings the object dictionary (from our EDS), the SDO server, NMT and the
heartbeat producer. The "little glue" here adds what LocalNode leaves to the application: RPDO
reception per the mapping the master configured (applied at the next SYNC for synchronous
transmission types), TPDOs on SYNC, the CiA 402 state machine written from the profile's
transition table, and an ideal plant whose actual value is the latched target.
"""
from __future__ import annotations

import struct
import threading
import types

import can
import canopen

STATUSWORD = {  # state -> statusword (remote bit 9 set), from the profile's table
    "SWITCH ON DISABLED": 0x0240,
    "READY TO SWITCH ON": 0x0231,
    "SWITCHED ON": 0x0233,
    "OPERATION ENABLED": 0x0237,
    "QUICK STOP ACTIVE": 0x0217,
    "FAULT": 0x0208,
}


def next_state(state: str, cw: int, last_cw: int) -> str:
    """The state after controlword cw (CiA 402 transitions 2..12, 15, 16)."""
    if state == "FAULT":
        return "SWITCH ON DISABLED" if (cw & 0x80) and not (last_cw & 0x80) else state
    if cw & 0x80:
        return state
    if not cw & 0x02:  # disable voltage
        return "SWITCH ON DISABLED"
    if not cw & 0x04:  # quick stop
        return "QUICK STOP ACTIVE" if state == "OPERATION ENABLED" else "SWITCH ON DISABLED"
    if not cw & 0x01:  # shutdown
        return "READY TO SWITCH ON" if state in ("SWITCH ON DISABLED", "SWITCHED ON", "OPERATION ENABLED") else state
    if cw & 0x08:  # enable operation
        return "OPERATION ENABLED" if state in ("SWITCHED ON", "QUICK STOP ACTIVE", "OPERATION ENABLED") else state
    # switch on / disable operation
    return "SWITCHED ON" if state in ("READY TO SWITCH ON", "OPERATION ENABLED", "SWITCHED ON") else state


class Cia402LocalDrive:
    """LocalNode + glue on a SocketCAN interface; close() when done."""

    def __init__(self, channel: str, node_id: int, eds: str):
        self.node_id = node_id
        self.lock = threading.RLock()
        self.state = "SWITCH ON DISABLED"
        self.states_seen = [self.state]
        self.last_cw = 0
        self.syncs = 0
        self.rpdos = 0
        self.pending: dict[int, bytes] = {}
        bus = can.Bus(interface="socketcan", channel=channel)
        # The vcan harness's guest has no CAN_BCM module: send the heartbeat from a thread instead.
        bus._send_periodic_internal = types.MethodType(can.BusABC._send_periodic_internal, bus)
        self.network = canopen.Network(bus)
        self.network.connect()
        self.node = canopen.LocalNode(node_id, eds)
        self.network.add_node(self.node)
        self.node.add_write_callback(self._on_write)
        self.node.add_read_callback(self._on_read)
        self.network.subscribe(0x080, self._on_sync)
        for n in range(4):
            self.network.subscribe(0x200 + 0x100 * n + node_id, self._on_rpdo)
        self.put(0x6041, 0, STATUSWORD[self.state])
        self.node.nmt.send_command(0x81)  # -> INITIALISING: boot-up message
        self.node.nmt.send_command(0x80)  # -> PRE-OPERATIONAL: heartbeat starts (1017h)

    # -- dictionary access -----------------------------------------------------------------
    def _var(self, index: int, sub: int):
        obj = self.node.object_dictionary[index]
        return obj if isinstance(obj, canopen.objectdictionary.ODVariable) else obj[sub]

    def get(self, index: int, sub: int = 0) -> int:
        return self._var(index, sub).decode_raw(self.node.get_data(index, sub))

    def put(self, index: int, sub: int, value: int) -> None:
        self.node.set_data(index, sub, self._var(index, sub).encode_raw(value))

    def _mapping(self, map_index: int) -> list[tuple[int, int, int]]:
        entries = []
        for k in range(1, self.get(map_index, 0) + 1):
            v = self.get(map_index, k)
            entries.append((v >> 16, (v >> 8) & 0xFF, v & 0xFF))
        return entries

    # -- callbacks (canopen's network thread) ------------------------------------------------
    def _on_read(self, index, subindex, od, **kwargs):
        if index == 0x6061:
            return self.get(0x6060)
        return None

    def _on_write(self, index, subindex, od, data, **kwargs):
        if index != 0x6040:
            return
        with self.lock:
            cw = struct.unpack("<H", data)[0]
            new = next_state(self.state, cw, self.last_cw)
            self.last_cw = cw
            if new != self.state:
                if new == "OPERATION ENABLED":
                    self.node.data_store.setdefault(0x607A, {})[0] = self.node.get_data(0x6064, 0)
                self.state = new
                self.states_seen.append(new)
            self.put(0x6041, 0, STATUSWORD[self.state])

    def _on_rpdo(self, can_id, data, timestamp):
        n = (can_id - 0x200 - self.node_id) // 0x100
        cob = self.get(0x1400 + n, 1)
        if cob & 0x80000000 or (cob & 0x7FF) != can_id or self.node.nmt.state != "OPERATIONAL":
            return
        with self.lock:
            self.rpdos += 1
            if self.get(0x1400 + n, 2) <= 240:
                self.pending[n] = bytes(data)
            else:
                self._apply_rpdo(n, bytes(data))

    def _apply_rpdo(self, n: int, data: bytes) -> None:
        at = 0
        for index, sub, bits in self._mapping(0x1600 + n):
            self.node.set_data(index, sub, data[at:at + bits // 8])
            at += bits // 8

    def _on_sync(self, can_id, data, timestamp):
        if self.node.nmt.state != "OPERATIONAL":
            return
        with self.lock:
            self.syncs += 1
            for n, payload in sorted(self.pending.items()):
                self._apply_rpdo(n, payload)
            self.pending.clear()
            if self.state == "OPERATION ENABLED":  # the ideal plant follows its target
                self.put(0x6064, 0, self.get(0x607A))
                self.put(0x606C, 0, self.get(0x60FF))
                self.put(0x6077, 0, self.get(0x6071))
            frames = []
            for n in range(4):
                cob = self.get(0x1800 + n, 1)
                if cob & 0x80000000 or not 1 <= self.get(0x1800 + n, 2) <= 240:
                    continue
                payload = b"".join(self.node.get_data(i, s) for i, s, _ in self._mapping(0x1A00 + n))
                frames.append((cob & 0x7FF, payload))
        for cob, payload in frames:
            self.network.send_message(cob, payload)

    def close(self) -> None:
        self.node.nmt.stop_heartbeat()
        self.network.disconnect()
