"""A live interception running on its own thread, for the service: state, events, observations, abort.

    s = LiveSession("udpout:127.0.0.1:14550", airspaces, LoopOptions(), adsb_icao=0xC0FFEE, log=path)
    s.start();  s.observe([obs, ...]);  s.state();  s.events_since(0);  s.abort("rtl")

`on_change(session)` is called (on the session's thread) whenever the phase, the number
of re-plans or the error changes, and at the end: the service saves its record then.
`plans` holds every mission's plan (index, reason, loop-clock time it became active, the
plan document).

Observations posted by HTTP carry UTC times; they are moved onto the loop clock (the
vehicle's boot time) by the offset between the two measured when they arrive, so they are
meaningful on a real vehicle (or a mock at speed-up 1).
"""
from __future__ import annotations

import itertools
import math
import threading
import time
from collections import deque
from contextlib import nullcontext
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gcs.errors import GcsError
from gcs.live.link import MavlinkLink
from gcs.live.loop import InterceptLoop, LoopOptions, Status
from gcs.live.observations import Observation
from gcs.session.log import SessionWriter
from gcs.session.recorder import SessionRecorder

MAX_EVENTS = 5000
MAX_PENDING = 1000


class PostedSource:
    """Observations from HTTP, queued until the loop takes them (thread-safe)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._queue: deque[tuple[float, Observation]] = deque(maxlen=MAX_PENDING)
        self.offset: float | None = None  # loop clock - UTC, at the last poll

    def post(self, obs: list[Observation]) -> int:
        wall = time.time()
        with self._lock:
            self._queue.extend((wall, o) for o in obs)
        return len(obs)

    def due(self, now: float) -> list[Observation]:
        self.offset = now - time.time()
        with self._lock:
            items, self._queue = list(self._queue), deque(maxlen=MAX_PENDING)
        return [o.model_copy(update={"time": o.time + self.offset}) for _, o in items]


def target_estimate(p, manoeuvring: bool) -> dict:
    """The estimate for a map: position, velocity (east, north), and the 1-sigma position ellipse
    (semi-axes in metres, the major axis as a compass bearing)."""
    vals, vecs = np.linalg.eigh(np.asarray(p.P, dtype=float)[:2, :2])
    e, n = vecs[:, 1]
    return {"t": p.t, "lat": p.lat, "lon": p.lon, "heading_deg": p.heading_deg, "speed_mps": p.speed_mps,
            "ve_mps": float(p.x[2]), "vn_mps": float(p.x[3]), "manoeuvring": bool(manoeuvring),
            "sigma": {"major_m": math.sqrt(max(vals[1], 0.0)), "minor_m": math.sqrt(max(vals[0], 0.0)),
                      "bearing_deg": math.degrees(math.atan2(e, n)) % 180.0}}


class LiveSession:
    _ids = itertools.count(1)

    def __init__(self, connect: str, airspaces: list[dict], options: LoopOptions, *, adsb_icao: int | None = None,
                 first: Observation | None = None, log: Path | None = None, vehicle: str = "",
                 label: str = "", upload_deadline_s: float | None = None,
                 on_change: Callable[["LiveSession"], None] | None = None):
        self.id = f"i{next(self._ids)}-{int(time.time())}"
        self.created = time.time()
        self.on_change = on_change
        self.plans: list[dict] = []
        self._active = None
        self.connect, self.airspaces, self.options = connect, airspaces, options
        self.adsb_icao, self.log, self.vehicle, self.label = adsb_icao, log, vehicle, label
        self.upload_deadline_s = upload_deadline_s
        self.source = PostedSource()
        if first is not None:
            self.source.post([first])
        self._abort = threading.Event()
        self._abort_action: str | None = None
        self._lock = threading.Lock()
        self._events: deque[dict] = deque(maxlen=MAX_EVENTS)
        self._seq = 0
        self._state: dict[str, Any] = {"id": self.id, "vehicle": vehicle, "phase": "connecting", "replans": 0,
                                       "plan": None, "predicted_intercept": None, "error": None}
        self._last_key = None
        self.thread = threading.Thread(target=self._run, name=f"intercept-{self.id}", daemon=True)

    # --- control ------------------------------------------------------------------------
    def start(self) -> "LiveSession":
        self.thread.start()
        return self

    def observe(self, obs: list[Observation]) -> int:
        return self.source.post(obs)

    def abort(self, action: str | None = None) -> None:
        """Stop the loop; `action` ("loiter" or "rtl") overrides the session's abort option."""
        self._abort_action = action
        self._abort.set()

    def _asked(self) -> bool | str:
        return (self._abort_action or True) if self._abort.is_set() else False

    @property
    def done(self) -> bool:
        return self.thread.ident is not None and not self.thread.is_alive()

    def state(self) -> dict:
        with self._lock:
            return dict(self._state)

    def events_since(self, seq: int) -> list[dict]:
        with self._lock:
            return [e for e in self._events if e["seq"] > seq]

    # --- the thread ---------------------------------------------------------------------------
    def _emit(self, kind: str, data: dict) -> None:
        with self._lock:
            self._seq += 1
            self._events.append({"seq": self._seq, "event": kind, "data": data})

    def _update(self, **changes) -> None:
        with self._lock:
            self._state.update(changes)
            snapshot = dict(self._state)
        key = (snapshot["phase"], snapshot["replans"], snapshot["error"])
        if key != self._last_key:
            self._last_key = key
            self._emit("state", snapshot)
            self._changed()

    def _changed(self) -> None:
        if self.on_change is not None:
            try:
                self.on_change(self)
            except Exception as err:  # a record that cannot be saved must not stop the vehicle's loop
                with self._lock:
                    self._state["record_error"] = f"{type(err).__name__}: {err}"

    def _on_status(self, status: Status, loop: InterceptLoop) -> None:
        active = loop.active
        predicted = None
        if active is not None and active is not self._active:
            self._active = active
            self.plans.append({"index": len(self.plans), "reason": status.reason, "t_active": active.t_active,
                               "plan": active.plan.model_dump(mode="json")})
        if active is not None:
            i = active.plan.intercept
            predicted = {"lat": i.lat, "lon": i.lon, "drift_m": status.drift_m,
                         "time_to_intercept_s": status.time_to_intercept_s}
        self._update(phase=status.phase, replans=status.replans, reason=status.reason, predicted_intercept=predicted,
                     plan=None if active is None else {"index": status.replans, "route": active.plan.route},
                     observations=loop.gate.counts())
        v, est = loop.link.state(), loop.estimate
        pos = {}
        if v is not None:
            pos["vehicle"] = {"lat": v.lat, "lon": v.lon, "alt_m": v.alt_m}
        if est is not None:
            pos["target"] = target_estimate(est.predict(est.t), est.manoeuvring(est.t))
        if pos:
            self._emit("position", pos)

    def _run(self) -> None:
        try:
            with (SessionWriter(self.log) if self.log else nullcontext()) as log:
                rec = SessionRecorder(log)
                link = MavlinkLink(self.connect, adsb_icao=self.adsb_icao, on_message=rec, label=self.label,
                                   upload_deadline_s=self.upload_deadline_s)
                try:
                    loop = InterceptLoop(link, self.source, self.airspaces, self.options, recorder=rec,
                                         on_status=self._on_status, abort=self._asked)
                    loop.run()
                finally:
                    link.close()
        except GcsError as err:
            self._update(phase="failed", error={"code": err.code, "reason": err.reason})
        except Exception as err:  # a bug: the session ends and says so
            self._update(phase="failed", error={"code": "internal", "reason": f"internal error ({type(err).__name__})"})
        finally:
            self._emit("end", self.state())
            self._changed()
