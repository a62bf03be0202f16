"""Mission-protocol server (sans-IO): uploads, downloads and clears of mission and fence.

Modelled on ArduPilot's MissionItemProtocol (libraries/GCS_MAVLink/MissionItemProtocol.cpp):
- MISSION_COUNT starts an upload; items are asked for with legacy MISSION_REQUEST.
- While one client uploads, a MISSION_COUNT or item from another sysid/compid is
  refused with MAV_MISSION_DENIED, and downloads are refused too; the uploader itself
  may restart with a new MISSION_COUNT.
- An item that has not arrived 1 s after it was asked for is asked for again; 8 s
  without any item cancels the upload (MAV_MISSION_OPERATION_CANCELLED).
Two deliberate differences: items are collected in a staging list and replace the
stored mission only once the last one is accepted (ArduPilot writes them into the
mission as they arrive), so a failed, cancelled or interrupted upload leaves the
previous mission intact; and a repeat of the final item (its ACK was lost) is
answered with the same ACK again instead of MAV_MISSION_ERROR.

Feed messages with `handle(msg, peer, now)` and time with `tick(now)`; both return
a list of (message, peer) to send.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, NamedTuple

from .storage import (FENCE, FENCE_CAPACITY, MISSION, MISSION_CAPACITY, Item, ItemRejected, check_fence,
                      home_item, store)
from .wire import mavlink

REQUEST_RESEND_S = 1.0  # ArduPilot: wp_recv_timeout_ms = 1000 + stream slowdown
UPLOAD_TIMEOUT_S = 8.0  # ArduPilot: upload_timeout_ms = 8000

R = mavlink  # MAV_MISSION_* result codes


class Peer(NamedTuple):
    sysid: int
    compid: int
    addr: tuple  # (host, port) the message came from


Outgoing = list[tuple[object, Peer]]


@dataclass
class _Upload:
    peer: Peer
    count: int
    items: list[Item] = field(default_factory=list)
    last_rx: float = 0.0
    last_request: float = 0.0

    @property
    def next_seq(self) -> int:
        return len(self.items)


@dataclass
class _Finished:
    peer: Peer
    last_seq: int
    result: int
    at: float


class MissionServer:
    def __init__(self, profile: str, home: Callable[[], tuple[float, float, float]],
                 on_commit: Callable[[int, list[Item]], None] | None = None,
                 warn: Callable[[str], None] | None = None,
                 request_resend_s: float = REQUEST_RESEND_S, upload_timeout_s: float = UPLOAD_TIMEOUT_S):
        self.profile = profile
        self.request_resend_s = request_resend_s
        self.upload_timeout_s = upload_timeout_s
        self._home = home  # () -> (lat, lon, alt_m): item 0 always reads back as this
        self._on_commit = on_commit or (lambda mission_type, items: None)
        self._warn = warn or (lambda text: None)
        self.stored: dict[int, list[Item]] = {MISSION: [], FENCE: []}  # mission list excludes home
        self._uploads: dict[int, _Upload] = {}
        self._finished: dict[int, _Finished] = {}
        self.refuse_uploads = False  # set while the vehicle is initialising
        self._warned_request = False
        self.re_requests = 0  # items asked for again after a timeout

    # -- state ----------------------------------------------------------------------

    def receiving(self, mission_type: int) -> bool:
        return mission_type in self._uploads

    def count(self, mission_type: int) -> int:
        n = len(self.stored[mission_type])
        return n + 1 if mission_type == MISSION else n  # + home

    def item(self, mission_type: int, seq: int) -> Item:
        if mission_type == MISSION:
            if seq == 0:
                return home_item(*self._home())
            return self.stored[MISSION][seq - 1]
        return self.stored[FENCE][seq]

    def restart(self) -> None:
        """Power cycle: transfers in progress are lost, stored items are kept."""
        self._uploads.clear()
        self._finished.clear()

    # -- input ------------------------------------------------------------------------

    def handle(self, msg, peer: Peer, now: float) -> Outgoing:
        kind = msg.get_type()
        handler = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_ITEM": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request,
            "MISSION_CLEAR_ALL": self._on_clear,
        }.get(kind)
        if handler is None:
            return []
        if getattr(msg, "target_system", 1) not in (0, 1):
            return []  # addressed to another vehicle
        return handler(msg, peer, now)

    def tick(self, now: float) -> Outgoing:
        out: Outgoing = []
        for mtype, up in list(self._uploads.items()):
            if now - up.last_rx > self.upload_timeout_s:
                del self._uploads[mtype]
                self._warn("Mission upload timeout")
                out.append((_ack(up.peer, R.MAV_MISSION_OPERATION_CANCELLED, mtype), up.peer))
            elif now - up.last_request > self.request_resend_s:
                self.re_requests += 1
                out.append(self._request(up, mtype, now))
        return out

    # -- uploads -----------------------------------------------------------------------

    def _on_count(self, msg, peer: Peer, now: float) -> Outgoing:
        mtype = msg.mission_type
        if mtype not in (MISSION, FENCE):
            return [(_ack(peer, R.MAV_MISSION_UNSUPPORTED, mtype), peer)]
        if self.refuse_uploads:
            # ArduPlane refuses uploads this way while it initialises.
            return [(_ack(peer, R.MAV_MISSION_NO_SPACE, mtype), peer)]
        current = self._uploads.get(mtype)
        if current is not None and (peer.sysid, peer.compid) != (current.peer.sysid, current.peer.compid):
            return [(_ack(peer, R.MAV_MISSION_DENIED, mtype), peer)]
        capacity = MISSION_CAPACITY if mtype == MISSION else FENCE_CAPACITY
        if msg.count > capacity:
            self._warn(f"Only {capacity} items are supported")
            self._uploads.pop(mtype, None)
            return [(_ack(peer, R.MAV_MISSION_NO_SPACE, mtype), peer)]
        self._finished.pop(mtype, None)
        up = _Upload(peer, msg.count, last_rx=now)
        if msg.count == 0:
            self._uploads.pop(mtype, None)
            return self._complete(up, mtype, now)
        self._uploads[mtype] = up
        return [self._request(up, mtype, now)]

    def _on_item(self, msg, peer: Peer, now: float) -> Outgoing:
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype not in (MISSION, FENCE):
            return [(_ack(peer, R.MAV_MISSION_UNSUPPORTED, mtype), peer)]
        up = self._uploads.get(mtype)
        if up is None:
            done = self._finished.get(mtype)
            if (done is not None and done.peer[:2] == peer[:2] and msg.seq == done.last_seq
                    and now - done.at < self.upload_timeout_s):
                return [(_ack(peer, done.result, mtype), peer)]
            return [(_ack(peer, R.MAV_MISSION_ERROR, mtype), peer)]
        if msg.seq != up.next_seq:
            # As ArduPilot: NACK this item but keep the transfer open; the vehicle
            # asks for the expected item again.
            return [(_ack(peer, R.MAV_MISSION_INVALID_SEQUENCE, mtype), peer)]
        if (peer.sysid, peer.compid) != (up.peer.sysid, up.peer.compid):
            return [(_ack(peer, R.MAV_MISSION_DENIED, mtype), peer)]
        try:
            item = store(Item.from_msg(msg), self.profile)
        except ItemRejected as err:
            del self._uploads[mtype]
            self._warn(f"Mission item {msg.seq} rejected: {err.reason}")
            return [(_ack(peer, err.result, mtype), peer)]
        up.items.append(item)
        up.last_rx = now
        up.peer = peer  # follow the uploader if its address changed
        if up.next_seq < up.count:
            return [self._request(up, mtype, now)]
        del self._uploads[mtype]
        return self._complete(up, mtype, now)

    def _complete(self, up: _Upload, mtype: int, now: float) -> Outgoing:
        items = up.items[1:] if mtype == MISSION else up.items  # item 0 is home: never stored
        if mtype == FENCE:
            try:
                check_fence(items)
            except ItemRejected as err:
                # ArduPlane keeps its old fence and answers the last item with MAV_MISSION_ERROR.
                self._warn(err.reason)
                self._warn("Fence validation failed")
                self._finished[mtype] = _Finished(up.peer, up.count - 1, err.result, now)
                return [(_ack(up.peer, err.result, mtype), up.peer)]
        self.stored[mtype] = list(items)
        self._finished[mtype] = _Finished(up.peer, up.count - 1, R.MAV_MISSION_ACCEPTED, now)
        self._on_commit(mtype, self.stored[mtype])
        if mtype == MISSION:
            self._warn("Flight plan received")
        return [(_ack(up.peer, R.MAV_MISSION_ACCEPTED, mtype), up.peer)]

    def _request(self, up: _Upload, mtype: int, now: float):
        up.last_request = now
        req = mavlink.MAVLink_mission_request_message(up.peer.sysid, up.peer.compid, up.next_seq, mtype)
        return (req, up.peer)

    # -- downloads and clear -----------------------------------------------------------

    def _on_request_list(self, msg, peer: Peer, now: float) -> Outgoing:
        mtype = msg.mission_type
        if mtype not in (MISSION, FENCE):
            return [(_ack(peer, R.MAV_MISSION_UNSUPPORTED, mtype), peer)]
        if self.receiving(mtype):
            return [(_ack(peer, R.MAV_MISSION_DENIED, mtype), peer)]
        self._warned_request = False
        count = mavlink.MAVLink_mission_count_message(peer.sysid, peer.compid, self.count(mtype), mtype)
        return [(count, peer)]

    def _on_request(self, msg, peer: Peer, now: float) -> Outgoing:
        mtype = msg.mission_type
        if mtype not in (MISSION, FENCE):
            return [(_ack(peer, R.MAV_MISSION_UNSUPPORTED, mtype), peer)]
        if self.receiving(mtype):
            return [(_ack(peer, R.MAV_MISSION_DENIED, mtype), peer)]
        n = self.count(mtype)
        if msg.seq >= n and not (mtype == MISSION and msg.seq == 0):
            # ArduPilot tells the client the real size, then refuses.
            count = mavlink.MAVLink_mission_count_message(peer.sysid, peer.compid, n, mtype)
            return [(count, peer), (_ack(peer, R.MAV_MISSION_ERROR, mtype), peer)]
        item = self.item(mtype, msg.seq)
        if msg.get_type() == "MISSION_REQUEST":
            if not self._warned_request:
                self._warned_request = True
                self._warn("got MISSION_REQUEST; use MISSION_REQUEST_INT!")
            return [(item.to_item(peer.sysid, peer.compid), peer)]
        return [(item.to_item_int(peer.sysid, peer.compid), peer)]

    def _on_clear(self, msg, peer: Peer, now: float) -> Outgoing:
        mtype = msg.mission_type
        types = (MISSION, FENCE) if mtype == mavlink.MAV_MISSION_TYPE_ALL else (mtype,)
        if any(t not in (MISSION, FENCE) for t in types):
            return [(_ack(peer, R.MAV_MISSION_UNSUPPORTED, mtype), peer)]
        if any(self.receiving(t) for t in types):
            return [(_ack(peer, R.MAV_MISSION_ERROR, mtype), peer)]
        for t in types:
            self.stored[t] = []
            self._on_commit(t, [])
        return [(_ack(peer, R.MAV_MISSION_ACCEPTED, mtype), peer)]


def _ack(peer: Peer, result: int, mission_type: int):
    return mavlink.MAVLink_mission_ack_message(peer.sysid, peer.compid, result, mission_type)
