"""Uploads on their own bounded thread pool.

An upload holds its thread for the whole transfer and, with start and track_s, the
flight that follows (minutes). On the shared pool that runs every sync route, a few of
them would starve the rest of the API, so they get their own slots; when all are taken
a new upload is refused with 503 at once rather than queued behind flights.
"""
from __future__ import annotations

import asyncio
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable

from gcs.errors import OverloadedError


class UploadRunner:
    def __init__(self, slots: int):
        self.slots = slots
        self.pool = ThreadPoolExecutor(slots, thread_name_prefix="upload")
        # Released by the worker thread when the upload really ends, not when the request
        # does (a client that disconnects does not stop the link).
        self._free = threading.BoundedSemaphore(slots)

    async def run(self, fn: Callable[..., Any], *args: Any) -> Any:
        if not self._free.acquire(blocking=False):
            raise OverloadedError(f"{self.slots} uploads are already in progress")

        def job():
            try:
                return fn(*args)
            finally:
                self._free.release()

        return await asyncio.get_running_loop().run_in_executor(self.pool, job)

    def close(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)
