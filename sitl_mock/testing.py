"""A tiny ground-station end for tests: a real UDP socket speaking to the mock.

Deliberately independent of gcs.mavlink.link, so the vehicle is tested on its own.
Every wait has a timeout.
"""
from __future__ import annotations

import socket
import time

from .storage import MISSION, Item
from .wire import mavlink


class GroundClient:
    def __init__(self, port: int, sysid: int = 255, compid: int = 190, host: str = "127.0.0.1"):
        self.addr = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # Room for bursts of telemetry at high speed-up, so loopback does not drop them.
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind((host, 0))
        self.sock.settimeout(0.05)
        self.mav = mavlink.MAVLink(_Out(self), srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.inbox: list = []

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> "GroundClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def send(self, msg) -> None:
        self.mav.send(msg)

    def poll(self) -> None:
        try:
            data, _ = self.sock.recvfrom(65536)
        except (socket.timeout, BlockingIOError):
            return
        except ConnectionRefusedError:
            return
        for m in self.mav.parse_buffer(data) or []:
            if m.get_type() != "BAD_DATA":
                self.inbox.append(m)

    def recv(self, types, timeout: float = 2.0, where=None):
        """The first queued or arriving message of one of `types` (satisfying `where`), else None."""
        types = {types} if isinstance(types, str) else set(types)
        deadline = time.monotonic() + timeout
        while True:
            for i, m in enumerate(self.inbox):
                if m.get_type() in types and (where is None or where(m)):
                    del self.inbox[i]
                    return m
            if time.monotonic() > deadline:
                return None
            self.poll()

    def drain(self, types=None) -> list:
        """Remove and return queued messages (of `types` if given)."""
        self.poll()
        keep, out = [], []
        for m in self.inbox:
            (out if types is None or m.get_type() in types else keep).append(m)
        self.inbox = keep
        return out

    def hello(self, timeout: float = 10.0):
        """Announce ourselves (udpin vehicles answer the last sender) and wait for a HEARTBEAT."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                                        0, 0, 0, 3))
            hb = self.recv("HEARTBEAT", timeout=0.5)
            if hb is not None:
                return hb
        return None

    def upload(self, items: list[Item], mission_type: int = MISSION, timeout: float = 10.0,
               use_int: bool = True, quiet_s: float = 1.0) -> int:
        """Answer MISSION_REQUESTs until the final ACK; returns its MAV_MISSION_RESULT (-1 on timeout).

        After `quiet_s` of silence it repeats MISSION_COUNT (nothing asked yet) or the
        last item sent (its ACK may be lost), so it survives a lossy link.
        """
        self.drain(("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"))
        count = mavlink.MAVLink_mission_count_message(1, 1, len(items), mission_type)
        self.send(count)
        last = None
        self.requests: list[int] = []
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            m = self.recv(("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"), timeout=quiet_s,
                          where=lambda m: m.mission_type == mission_type)
            if m is None:
                self.send(count if last is None else last)
                continue
            if m.get_type() == "MISSION_ACK":
                if m.type == mavlink.MAV_MISSION_INVALID_SEQUENCE:
                    continue  # the vehicle keeps the transfer open
                return m.type
            self.requests.append(m.seq)
            if m.seq < len(items):
                it = items[m.seq]
                last = it.to_item_int(1, 1) if use_int else it.to_item(1, 1)
                self.send(last)
        return -1

    def download(self, mission_type: int = MISSION, timeout: float = 10.0,
                 retry_s: float = 0.5) -> list[Item] | None:
        self.drain(("MISSION_COUNT", "MISSION_ITEM_INT"))
        deadline = time.monotonic() + timeout
        count = None
        while count is None and time.monotonic() < deadline:
            self.send(mavlink.MAVLink_mission_request_list_message(1, 1, mission_type))
            m = self.recv("MISSION_COUNT", timeout=retry_s, where=lambda m: m.mission_type == mission_type)
            count = None if m is None else m.count
        if count is None:
            return None
        items: list[Item] = []
        while len(items) < count and time.monotonic() < deadline:
            seq = len(items)
            self.send(mavlink.MAVLink_mission_request_int_message(1, 1, seq, mission_type))
            m = self.recv("MISSION_ITEM_INT", timeout=retry_s,
                          where=lambda m: m.seq == seq and m.mission_type == mission_type)
            if m is not None:
                items.append(Item.from_msg(m))
        self.send(mavlink.MAVLink_mission_ack_message(1, 1, mavlink.MAV_MISSION_ACCEPTED, mission_type))
        return items if len(items) == count else None

    def set_param(self, name: str, value: float, timeout: float = 2.0):
        """PARAM_SET; the PARAM_VALUE the vehicle answers with (its value after the set), else None."""
        self.send(mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))
        return self.recv("PARAM_VALUE", timeout=timeout, where=lambda m: m.param_id == name)

    def command(self, command: int, *params: float, timeout: float = 2.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(1, 1, command, 0, *p))
        ack = self.recv("COMMAND_ACK", timeout=timeout, where=lambda m: m.command == command)
        return None if ack is None else ack.result


class _Out:
    def __init__(self, client: GroundClient):
        self.client = client

    def write(self, data: bytes) -> None:
        try:
            self.client.sock.sendto(bytes(data), self.client.addr)
        except OSError:
            pass
