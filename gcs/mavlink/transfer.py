"""Sans-IO MAVLink mission protocol: upload, download, clear and command state machines.

Each operation is fed the vehicle's messages (`on_message`) and the passing of time
(`tick`) and answers with the messages to send; it never touches a socket or sleeps.
Time comes from an injected clock, so tests step it. The messages are small
wire-neutral dataclasses; gcs/mavlink/link.py converts them to and from pymavlink at the wire.

Timeouts and retries follow https://mavlink.io/en/services/mission.html: MISSION_COUNT
is re-sent when no request follows it; during the items the vehicle drives the
transfer, so the client waits for it to ask again (a repeated request counts as a
retry); a MISSION_ACK with an error ends the transfer with its MAV_MISSION_RESULT. A
MAV_MISSION_NO_SPACE refusal of the count (ArduPlane says so while it initialises,
10-20 s after boot) is retried with back-off within a window. Every operation ends
within an overall bound.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Callable, Union

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.errors import TransferError, TransferFailure
from gcs.mavlink.items import MissionItem

Clock = Callable[[], float]


# --- wire-neutral messages -------------------------------------------------------------
@dataclass(frozen=True)
class Count:
    count: int
    mission_type: int = 0


@dataclass(frozen=True)
class Request:
    seq: int
    mission_type: int = 0


@dataclass(frozen=True)
class Item:
    item: MissionItem


@dataclass(frozen=True)
class Ack:
    result: int  # MAV_MISSION_RESULT
    mission_type: int = 0


@dataclass(frozen=True)
class RequestList:
    mission_type: int = 0


@dataclass(frozen=True)
class ClearAll:
    mission_type: int = 0


@dataclass(frozen=True)
class Command:
    command: int
    params: tuple[float, ...] = (0.0,) * 7
    confirmation: int = 0


@dataclass(frozen=True)
class CommandAck:
    command: int
    result: int  # MAV_RESULT


Message = Union[Count, Request, Item, Ack, RequestList, ClearAll, Command, CommandAck]


# --- results ---------------------------------------------------------------------------
class Result(enum.Enum):
    SUCCESS = "success"
    UNCONFIRMED = "unconfirmed"  # every item sent, the final MISSION_ACK never came
    TIMEOUT = "timeout"
    PROTOCOL_ERROR = "protocol_error"  # wrong sequence, impossible request
    ERROR = "error"
    UNSUPPORTED_FRAME = "unsupported_frame"
    UNSUPPORTED = "unsupported"
    NO_SPACE = "no_space"
    INVALID = "invalid"
    INVALID_PARAM = "invalid_param"
    INVALID_SEQUENCE = "invalid_sequence"
    DENIED = "denied"
    CANCELLED = "cancelled"
    REJECTED = "temporarily_rejected"
    FAILED = "failed"


MISSION_ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
MISSION_NO_SPACE = mavlink.MAV_MISSION_NO_SPACE
# MAV_MISSION_RESULT code -> (name, Result): the one table for MISSION_ACK.
MISSION_RESULTS: dict[int, tuple[str, Result]] = {
    0: ("MAV_MISSION_ACCEPTED", Result.SUCCESS),
    1: ("MAV_MISSION_ERROR", Result.ERROR),
    2: ("MAV_MISSION_UNSUPPORTED_FRAME", Result.UNSUPPORTED_FRAME),
    3: ("MAV_MISSION_UNSUPPORTED", Result.UNSUPPORTED),
    4: ("MAV_MISSION_NO_SPACE", Result.NO_SPACE),
    5: ("MAV_MISSION_INVALID", Result.INVALID),
    6: ("MAV_MISSION_INVALID_PARAM1", Result.INVALID_PARAM),
    7: ("MAV_MISSION_INVALID_PARAM2", Result.INVALID_PARAM),
    8: ("MAV_MISSION_INVALID_PARAM3", Result.INVALID_PARAM),
    9: ("MAV_MISSION_INVALID_PARAM4", Result.INVALID_PARAM),
    10: ("MAV_MISSION_INVALID_PARAM5_X", Result.INVALID_PARAM),
    11: ("MAV_MISSION_INVALID_PARAM6_Y", Result.INVALID_PARAM),
    12: ("MAV_MISSION_INVALID_PARAM7", Result.INVALID_PARAM),
    13: ("MAV_MISSION_INVALID_SEQUENCE", Result.INVALID_SEQUENCE),
    14: ("MAV_MISSION_DENIED", Result.DENIED),
    15: ("MAV_MISSION_OPERATION_CANCELLED", Result.CANCELLED),
}
# MAV_RESULT code -> (name, Result), for COMMAND_ACK.
COMMAND_RESULTS: dict[int, tuple[str, Result]] = {
    0: ("MAV_RESULT_ACCEPTED", Result.SUCCESS),
    1: ("MAV_RESULT_TEMPORARILY_REJECTED", Result.REJECTED),
    2: ("MAV_RESULT_DENIED", Result.DENIED),
    3: ("MAV_RESULT_UNSUPPORTED", Result.UNSUPPORTED),
    4: ("MAV_RESULT_FAILED", Result.FAILED),
    6: ("MAV_RESULT_CANCELLED", Result.CANCELLED),
}
COMMAND_IN_PROGRESS = mavlink.MAV_RESULT_IN_PROGRESS
FINAL_ACK_TRIES = 3  # offers of the last item before an upload is left to a download
UPLOAD_RESTARTS = 2  # fresh starts after the vehicle cancels a transfer it timed out
MISSION_TYPE_NAMES = {mavlink.MAV_MISSION_TYPE_MISSION: "mission", mavlink.MAV_MISSION_TYPE_FENCE: "fence",
                      mavlink.MAV_MISSION_TYPE_RALLY: "rally"}


def mission_result_name(code: int) -> str:
    return MISSION_RESULTS.get(code, (f"MAV_MISSION_RESULT {code}", Result.ERROR))[0]


def failure_of(result: Result | None) -> TransferFailure:
    """The typed failure of an operation that ended with `result` (anything refused is a NACK)."""
    if result in (None, Result.TIMEOUT, Result.UNCONFIRMED):
        return TransferFailure.TIMEOUT
    if result is Result.PROTOCOL_ERROR:
        return TransferFailure.SEQUENCE
    if result is Result.CANCELLED:
        return TransferFailure.CANCELLED
    return TransferFailure.NACK


@dataclass(frozen=True)
class Timing:
    timeout_s: float = 1.5  # per step (the mission protocol's default)
    count_retries: int = 8  # MISSION_COUNT / REQUEST_LIST / CLEAR_ALL resends
    item_retries: int = 10  # consecutive repeats or silences without progress
    busy_window_s: float = 30.0  # keep retrying a NO_SPACE refusal this long
    backoff_s: float = 1.0  # first back-off after NO_SPACE, doubled up to 4 s
    overall_s: float | None = None  # default: 60 s + 3 s per item


# --- operations ------------------------------------------------------------------------
@dataclass
class Operation:
    """Common bookkeeping: one result, set once; retries counted; an overall deadline."""

    clock: Clock
    timing: Timing = field(default_factory=Timing)
    mission_type: int = 0

    def __post_init__(self):
        self.result: Result | None = None
        self.detail = ""
        self.mission_result: str | None = None  # the MAV_MISSION_RESULT name of a MISSION_ACK that ended it
        self.retries = 0
        # The deadline of everything on the connection (absolute clock time, set by the
        # caller before start): the operation's own bound never extends past it.
        self.deadline: float | None = None
        self._deadline = 0.0
        self._last = 0.0  # time of the last send or useful receive

    name = "operation"

    @property
    def done(self) -> bool:
        return self.result is not None

    def _begin(self, n_items: int = 0) -> None:
        now = self.clock()
        overall = self.timing.overall_s or (60.0 + 3.0 * n_items)
        self._extend(now + overall)
        self._last = now

    def _extend(self, until: float) -> None:
        self._deadline = until if self.deadline is None else min(until, self.deadline)

    def _finish(self, result: Result, detail: str = "", mission_result: str | None = None) -> list[Message]:
        if self.result is None:
            self.result, self.detail, self.mission_result = result, detail, mission_result
        return []

    def _overdue(self) -> bool:
        if self.clock() > self._deadline:
            self._finish(Result.TIMEOUT, "the upload's deadline passed" if self._deadline == self.deadline
                         else "overall time bound exceeded")
            return True
        return False

    def _silent_for(self) -> float:
        return self.clock() - self._last

    def error(self) -> TransferError:
        kind = MISSION_TYPE_NAMES.get(self.mission_type, str(self.mission_type))
        res = self.result.value if self.result else "unfinished"
        return TransferError(f"{kind} {self.name} failed ({res}): {self.detail}", failure_of(self.result),
                             self.mission_result)

    def start(self) -> list[Message]:
        raise NotImplementedError

    def on_message(self, msg: Message) -> list[Message]:
        raise NotImplementedError

    def tick(self) -> list[Message]:
        raise NotImplementedError


class Upload(Operation):
    name = "upload"

    def __init__(self, items: list[MissionItem], clock: Clock, timing: Timing | None = None,
                 mission_type: int = 0):
        super().__init__(clock, timing or Timing(), mission_type)
        for i, it in enumerate(items):
            if it.seq != i:
                raise TransferError(f"upload: item {i} has seq {it.seq}; items must be numbered 0..n-1",
                                    TransferFailure.SEQUENCE)
            if it.mission_type != mission_type:
                raise TransferError(f"upload: item {i} is mission type {it.mission_type}, "
                                    f"not {mission_type}", TransferFailure.SEQUENCE)
        self.items = list(items)
        self._state = "idle"
        self._requested: set[int] = set()
        self._stalls = 0  # MISSION_COUNT resends without an answer
        self._repeats = 0  # requests in a row for items already sent
        self._silences = 0  # timeouts in a row without any request
        self._restarts = 0
        self._backoff = self.timing.backoff_s
        self._retry_at = 0.0
        self._busy_until = 0.0
        self._quiet = 0  # silent timeouts after the last item went out
        self._resent_last = False

    @property
    def items_acked(self) -> int:
        return len(self.items) if self.result is Result.SUCCESS else len(self._requested)

    def start(self) -> list[Message]:
        self._begin(len(self.items))
        self._busy_until = self.clock() + self.timing.busy_window_s
        return self._send_count()

    def _send_count(self) -> list[Message]:
        self._state = "count"
        self._last = self.clock()
        return [Count(len(self.items), self.mission_type)]

    def _stall(self, counter: str, what: str) -> list[Message]:
        """Count a retry; too many in a row of one kind (repeats, silences) ends the upload."""
        self.retries += 1
        n = getattr(self, counter) + 1
        setattr(self, counter, n)
        if n > self.timing.item_retries:
            return self._finish(Result.TIMEOUT, what)
        return []

    def on_message(self, msg: Message) -> list[Message]:
        if self.done or getattr(msg, "mission_type", self.mission_type) != self.mission_type:
            return []
        if isinstance(msg, Request) and self._state in ("count", "items"):
            return self._on_request(msg.seq)
        if isinstance(msg, Ack):
            return self._on_ack(msg.result)
        return []

    def _on_request(self, seq: int) -> list[Message]:
        n = len(self.items)
        if not 0 <= seq < n:
            return self._finish(Result.PROTOCOL_ERROR,
                                f"vehicle requested item {seq} of a {n}-item upload")
        self._state = "items"
        self._last = self.clock()
        self._quiet = self._silences = 0
        if seq in self._requested:
            self._stall("_repeats", f"vehicle kept re-requesting item {seq}")
            if self.done:
                return []
        else:
            self._requested.add(seq)
            self._repeats = 0
        return [Item(self.items[seq])]

    def _on_ack(self, code: int) -> list[Message]:
        name, result = MISSION_RESULTS.get(code, (f"MAV_MISSION_RESULT {code}", Result.ERROR))
        if result is Result.SUCCESS:
            if len(self._requested) == len(self.items):
                return self._finish(Result.SUCCESS)
            return []  # a stale or duplicated ACK from an earlier exchange
        if result is Result.NO_SPACE and not self._requested:
            if self._state == "backoff":
                return []  # a duplicate of the refusal we are already backing off from
            if self.clock() < self._busy_until:
                self.retries += 1
                self._state = "backoff"
                self._retry_at = self.clock() + self._backoff
                self._backoff = min(4.0, self._backoff * 2.0)
                return []
            return self._finish(result, f"{name}: the vehicle refused the upload for "
                                        f"{self.timing.busy_window_s:.0f} s (no room, or still initialising)",
                                name)
        if result is Result.CANCELLED and self._restarts < UPLOAD_RESTARTS and (
                self._state == "items" or (self._state == "count" and self._restarts)):
            # The vehicle gave up waiting (ArduPilot: 8 s without an item, e.g. under
            # heavy loss): start again from MISSION_COUNT, a bounded number of times.
            # In the count state this is a late copy of the NACK that caused a restart.
            if self._state == "items":
                self._restarts += 1
                self.retries += 1
                self._requested.clear()
                self._repeats = self._silences = 0
                return self._send_count()
            return []
        if result is Result.INVALID_SEQUENCE and self._state == "items":
            # ArduPilot NACKs a duplicated or reordered item this way but keeps the
            # transfer open and asks for the item it wants again.
            self.retries += 1  # the overall bound limits how often
            return []
        if self._resent_last and len(self._requested) == len(self.items):
            # A refusal of the repeated last item: the vehicle had finished; its copy decides.
            return self._finish(Result.UNCONFIRMED, f"vehicle answered {name} to the repeated last item")
        return self._finish(result, f"vehicle answered {name}"
                                    + (f" after item {max(self._requested)}" if self._requested else ""), name)

    def tick(self) -> list[Message]:
        if self.done or self._overdue():
            return []
        now = self.clock()
        if self._state == "backoff":
            return self._send_count() if now >= self._retry_at else []
        if self._silent_for() <= self.timing.timeout_s:
            return []
        if self._state == "count":
            self.retries += 1
            self._stalls += 1
            if self._stalls > self.timing.count_retries:
                return self._finish(Result.TIMEOUT, f"no MISSION_REQUEST after {self._stalls} "
                                                    "MISSION_COUNT messages")
            return self._send_count()
        # Items: the vehicle drives; wait for it to ask again.
        self._last = now
        if len(self._requested) == len(self.items):
            # Every item went out and the vehicle is quiet: either the last item or the
            # ACK was lost. Offering the last item again completes the first case and
            # draws a repeated ACK in the second; a download settles the rest.
            self._quiet += 1
            self.retries += 1
            if self._quiet > FINAL_ACK_TRIES:
                return self._finish(Result.UNCONFIRMED, "every item was sent but no MISSION_ACK came")
            self._resent_last = True
            return [Item(self.items[-1])]
        return self._stall("_silences", f"the vehicle stopped requesting items after "
                           f"{len(self._requested)} of {len(self.items)} (restarted, or link lost)")


class Download(Operation):
    name = "download"

    def __init__(self, clock: Clock, timing: Timing | None = None, mission_type: int = 0,
                 capacity: int = 65535):
        super().__init__(clock, timing or Timing(), mission_type)
        self.capacity = capacity  # the most items the vehicle can hold (its profile's)
        self.items: list[MissionItem] = []
        self._count: int | None = None
        self._stalls = 0

    def start(self) -> list[Message]:
        self._begin()
        self._last = self.clock()
        return [RequestList(self.mission_type)]

    @property
    def expected(self) -> int | None:
        """The vehicle's MISSION_COUNT, once it has answered."""
        return self._count

    def _request_next(self) -> list[Message]:
        self._last = self.clock()
        return [Request(len(self.items), self.mission_type)]

    def on_message(self, msg: Message) -> list[Message]:
        if self.done or getattr(msg, "mission_type", self.mission_type) != self.mission_type:
            return []
        if isinstance(msg, Count) and self._count is None:
            if msg.count > self.capacity:
                # No vehicle of this profile holds that many: downloading them would take
                # up to 3 s each (hours for 65535) for a read-back that cannot match.
                return self._finish(Result.PROTOCOL_ERROR, f"vehicle reports {msg.count} items, more than "
                                    f"the {self.capacity} the profile can hold")
            self._count = msg.count
            self._extend(max(self._deadline, self.clock() + 60.0 + 3.0 * msg.count))
            self._stalls = 0
            if msg.count == 0:
                self._finish(Result.SUCCESS)
                return [Ack(MISSION_ACCEPTED, self.mission_type)]
            return self._request_next()
        if isinstance(msg, Item) and self._count is not None:
            if msg.item.mission_type != self.mission_type or msg.item.seq != len(self.items):
                return []  # duplicate or out of order: the request for the right one stands
            bad = [k for k in ("x", "y", "z") if not math.isfinite(getattr(msg.item, k))]
            if bad:  # params may be NaN in MAVLink ("use the default"); a position may not
                return self._finish(Result.PROTOCOL_ERROR, f"item {msg.item.seq} has a non-finite "
                                    f"{', '.join(bad)} ({', '.join(repr(getattr(msg.item, k)) for k in bad)})")
            self.items.append(msg.item)
            self._stalls = 0
            if len(self.items) == self._count:
                self._finish(Result.SUCCESS)
                return [Ack(MISSION_ACCEPTED, self.mission_type)]
            return self._request_next()
        if isinstance(msg, Ack) and msg.result != MISSION_ACCEPTED:
            name, result = MISSION_RESULTS.get(msg.result, (mission_result_name(msg.result), Result.ERROR))
            return self._finish(result, f"vehicle answered {name}", name)
        return []

    def tick(self) -> list[Message]:
        if self.done or self._overdue() or self._silent_for() <= self.timing.timeout_s:
            return []
        self.retries += 1
        self._stalls += 1
        limit = self.timing.count_retries if self._count is None else self.timing.item_retries
        if self._stalls > limit:
            what = ("no MISSION_COUNT answered MISSION_REQUEST_LIST" if self._count is None
                    else f"item {len(self.items)} of {self._count} never came")
            return self._finish(Result.TIMEOUT, what)
        if self._count is None:
            self._last = self.clock()
            return [RequestList(self.mission_type)]
        return self._request_next()


class Clear(Operation):
    name = "clear"

    def __post_init__(self):
        super().__post_init__()
        self._stalls = 0

    def start(self) -> list[Message]:
        self._begin()
        return [ClearAll(self.mission_type)]

    def on_message(self, msg: Message) -> list[Message]:
        if self.done or not isinstance(msg, Ack) or msg.mission_type != self.mission_type:
            return []
        name, result = MISSION_RESULTS.get(msg.result, (mission_result_name(msg.result), Result.ERROR))
        if result is Result.SUCCESS:
            return self._finish(result)
        return self._finish(result, f"vehicle answered {name}", name)

    def tick(self) -> list[Message]:
        if self.done or self._overdue() or self._silent_for() <= self.timing.timeout_s:
            return []
        self.retries += 1
        self._stalls += 1
        if self._stalls > self.timing.count_retries:
            return self._finish(Result.TIMEOUT, "no MISSION_ACK answered MISSION_CLEAR_ALL")
        self._last = self.clock()
        return [ClearAll(self.mission_type)]


class CommandOp(Operation):
    """COMMAND_LONG until its COMMAND_ACK; re-sent with confirmation + 1 on timeout."""

    name = "command"

    def __init__(self, command: int, params: tuple[float, ...], clock: Clock,
                 timing: Timing | None = None, label: str = ""):
        super().__init__(clock, timing or Timing())
        self.command = command
        self.params = tuple(params) + (0.0,) * (7 - len(params))
        self.label = label or f"MAV_CMD {command}"
        self.name = self.label
        self._retry_at: float | None = None
        self._busy_until = 0.0
        self._timeouts = 0

    def _send(self) -> list[Message]:
        self._last = self.clock()
        self._retry_at = None
        return [Command(self.command, self.params, min(self.retries, 255))]

    def start(self) -> list[Message]:
        self._begin()
        self._busy_until = self.clock() + self.timing.busy_window_s
        return self._send()

    def on_message(self, msg: Message) -> list[Message]:
        if self.done or not isinstance(msg, CommandAck) or msg.command != self.command:
            return []
        if msg.result == COMMAND_IN_PROGRESS:
            self._last = self.clock()
            return []
        name, result = COMMAND_RESULTS.get(msg.result, (f"MAV_RESULT {msg.result}", Result.FAILED))
        if result is Result.REJECTED and self.clock() < self._busy_until:
            # "Temporarily rejected" (e.g. still initialising): ask again after a pause.
            self.retries += 1
            self._retry_at = self.clock() + self.timing.backoff_s
            return []
        return self._finish(result, "" if result is Result.SUCCESS else f"vehicle answered {name}")

    def tick(self) -> list[Message]:
        if self.done or self._overdue():
            return []
        if self._retry_at is not None:
            return self._send() if self.clock() >= self._retry_at else []
        if self._silent_for() <= self.timing.timeout_s:
            return []
        self.retries += 1
        self._timeouts += 1
        if self._timeouts > self.timing.count_retries:
            return self._finish(Result.TIMEOUT, "no COMMAND_ACK came")
        return self._send()

    def error(self) -> TransferError:
        # A COMMAND_ACK refusal carries a MAV_RESULT, named in the reason; there is no MAV_MISSION_RESULT.
        return TransferError(f"{self.label} failed ({self.result.value if self.result else '?'}): "
                             f"{self.detail}", failure_of(self.result))
