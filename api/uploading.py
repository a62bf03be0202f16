"""Uploads (and plot renders) on their own bounded thread pools; uploads in the background,
each with its event history.

An upload holds its thread for the whole transfer and, with start and track_s, the
flight that follows (minutes). On the shared pool that runs every sync route, a few of
them would starve the rest of the API, so they get their own slots; when all are taken
a new upload is refused with 503 at once rather than queued behind flights. Plot renders
use the same class: `workers` threads draw, at most `slots` renders are running or waiting.

`POST /v1/plans/{id}/uploads` answers as soon as a slot is taken; what the upload does
from then on is a list of events (progress, position, then done or failed) kept in
memory and read by `GET /v1/uploads/{id}/events`. Events are produced on the upload's
thread and read on the event loop: `LiveUpload.publish` appends under a lock and wakes
the loop's readers with call_soon_threadsafe.
"""
from __future__ import annotations

import asyncio
import threading
import time
from collections import OrderedDict, deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Callable

from gcs.errors import OverloadedError

# Positions arrive at up to the vehicle's telemetry rate (100/s wall time from a fast
# mock); a map needs far fewer, so at most one per POSITION_EVERY_S goes to the events.
POSITION_EVERY_S = 0.2
# Memory bound per upload: past this the oldest events are dropped (a late reader starts there).
MAX_EVENTS = 5000
# Finished uploads whose events are kept for late readers (older ones answer with their outcome only).
KEEP_FINISHED = 32


@dataclass(frozen=True)
class Event:
    seq: int
    kind: str  # "progress", "position", "done", "failed"
    data: dict[str, Any]


class LiveUpload:
    """The events of one upload, appended by its thread and read by any number of streams."""

    def __init__(self, upload_id: int, plan_id: str, loop: asyncio.AbstractEventLoop):
        self.id, self.plan_id, self.loop = upload_id, plan_id, loop
        self.events: deque[Event] = deque(maxlen=MAX_EVENTS)
        self.finished = False
        self._lock = threading.Lock()
        self._seq = 0
        self._changed = asyncio.Event()  # touched on the loop only
        self._last_stage: tuple[str, int] | None = None
        self._last_position = float("-inf")  # the first position always goes out

    # --- the upload's thread ---------------------------------------------------------
    def publish(self, kind: str, data: dict[str, Any]) -> None:
        with self._lock:
            if self.finished:
                return
            self._seq += 1
            self.events.append(Event(self._seq, kind, data))
            self.finished = kind in ("done", "failed")
        try:
            self.loop.call_soon_threadsafe(self._wake)
        except RuntimeError:  # the loop has closed: the service is stopping, nobody reads
            pass

    def progress(self, stage: str, done: int, total: int) -> None:
        if (stage, done) != self._last_stage:  # the link reports every poll
            self._last_stage = (stage, done)
            self.publish("progress", {"stage": stage, "done": done, "total": total})

    def position(self, pos: dict) -> None:
        now = time.monotonic()
        if now - self._last_position >= POSITION_EVERY_S:
            self._last_position = now
            self.publish("position", pos)

    # --- the event loop --------------------------------------------------------------
    def _wake(self) -> None:
        self._changed.set()
        self._changed = asyncio.Event()

    def since(self, seq: int) -> list[Event]:
        with self._lock:
            return [e for e in self.events if e.seq > seq]

    async def wait(self, seq: int, timeout_s: float) -> list[Event]:
        """Events after `seq`, waiting up to `timeout_s` for one if there are none yet."""
        changed = self._changed  # taken before reading: a publish after the read sets it
        events = self.since(seq)
        if events or self.finished:
            return events
        try:
            await asyncio.wait_for(changed.wait(), timeout_s)
        except asyncio.TimeoutError:
            return []
        return self.since(seq)


class UploadRunner:
    def __init__(self, slots: int, what: str = "uploads", workers: int | None = None):
        self.slots = slots
        self.what = what
        self.pool = ThreadPoolExecutor(workers or slots, thread_name_prefix=what)
        # Released by the worker thread when the job really ends, not when the request
        # does (a client that disconnects does not stop the link).
        self._free = threading.BoundedSemaphore(slots)

    async def run(self, fn: Callable[..., Any], *args: Any) -> Any:
        if not self._free.acquire(blocking=False):
            raise OverloadedError(f"{self.slots} {self.what} are already in progress")

        def job():
            try:
                return fn(*args)
            finally:
                self._free.release()

        return await asyncio.get_running_loop().run_in_executor(self.pool, job)

    def close(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)


class BackgroundUploads(UploadRunner):
    """Uploads that outlive their request: `reserve` a slot, then `start` the job; its
    LiveUpload stays readable (`live`) while it runs and for a while after."""

    def __init__(self, slots: int, max_streams: int = 16):
        super().__init__(slots, "uploads")
        self._live: OrderedDict[int, LiveUpload] = OrderedDict()
        self._lock = threading.Lock()
        self.max_streams = max_streams
        self._streams = 0

    def reserve(self) -> None:
        """Take a slot now (OverloadedError if none is free); `start` then uses it."""
        if not self._free.acquire(blocking=False):
            raise OverloadedError(f"{self.slots} {self.what} are already in progress")

    def release(self) -> None:
        """Give back a reserved slot that `start` was not called for."""
        self._free.release()

    def start(self, upload_id: int, plan_id: str, fn: Callable[[LiveUpload], None]) -> LiveUpload:
        """Run `fn(live)` on a reserved slot in the background; it must publish done or failed."""
        live = LiveUpload(upload_id, plan_id, asyncio.get_running_loop())
        with self._lock:
            self._live[upload_id] = live
            finished = [k for k, v in self._live.items() if v.finished]
            for k in finished[:max(0, len(finished) - KEEP_FINISHED)]:
                del self._live[k]

        def job() -> None:
            try:
                fn(live)
            finally:
                self._free.release()

        self.pool.submit(job)
        return live

    def live(self, upload_id: int) -> LiveUpload | None:
        with self._lock:
            return self._live.get(upload_id)

    def open_stream(self) -> None:
        with self._lock:
            if self._streams >= self.max_streams:
                raise OverloadedError(f"{self.max_streams} event streams are already open")
            self._streams += 1

    def close_stream(self) -> None:
        with self._lock:
            self._streams -= 1
