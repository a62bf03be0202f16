"""Fault injection for one direction of a datagram link (sans-IO).

Feed datagrams in with `push(data, now)`, take those due with `due(now)`.
Each datagram is dropped with probability `loss`, sent twice with probability
`duplicate`, held back and sent after the next one with probability `reorder`,
and delayed by `delay_s`. A seeded `random.Random` makes runs repeatable.
"""
from __future__ import annotations

import heapq
import itertools
import random
from dataclasses import dataclass


HOLD_MAX_S = 0.2


@dataclass(frozen=True)
class Faults:
    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name}: probability {p} is outside 0..1")
        if self.delay_s < 0:
            raise ValueError(f"delay: {self.delay_s} s is negative")

    @property
    def active(self) -> bool:
        return any((self.loss, self.duplicate, self.reorder, self.delay_s))


class FaultyPipe:
    """One direction of the link with the configured impairments."""

    def __init__(self, faults: Faults, rng: random.Random):
        self.faults = faults
        self._rng = rng
        self._held: tuple | None = None  # datagram waiting for the next one (reorder)
        self._queue: list = []  # heap of (due time, tiebreak, item)
        self._tie = itertools.count()
        self.dropped = 0

    def push(self, item, now: float) -> None:
        f = self.faults
        if not f.active:
            self._schedule(item, now)
            return
        if self._rng.random() < f.loss:
            self.dropped += 1
            return
        copies = 2 if self._rng.random() < f.duplicate else 1
        if self._held is None and self._rng.random() < f.reorder:
            self._held = (item, copies, now)
            return
        for _ in range(copies):
            self._schedule(item, now + f.delay_s)
        self._release_held(now)

    def _release_held(self, now: float) -> None:
        if self._held is not None:
            held, copies, _ = self._held
            self._held = None
            for _ in range(copies):
                self._schedule(held, now + self.faults.delay_s)

    def due(self, now: float) -> list:
        # A held datagram that nothing followed is let go after HOLD_MAX_S, so a
        # reordered last message is late rather than lost.
        if self._held is not None and now - self._held[2] > HOLD_MAX_S:
            self._release_held(now)
        out = []
        while self._queue and self._queue[0][0] <= now:
            out.append(heapq.heappop(self._queue)[2])
        return out

    def next_due(self) -> float | None:
        return self._queue[0][0] if self._queue else None

    def _schedule(self, item, when: float) -> None:
        heapq.heappush(self._queue, (when, next(self._tie), item))
