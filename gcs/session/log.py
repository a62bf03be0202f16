"""MCAP session logs: one file per session (a plan and everything done with it).

Messages are JSON with JSON Schemas (schema encoding "jsonschema", message encoding
"json"), so Foxglove and the `mcap` CLI read them without our code. Each channel's
schema is the JSON Schema of its record model (gcs/session/records.py). Two topics use
Foxglove's schema names so its map panel draws them: `/vehicle/fix`
(foxglove.LocationFix) and `/plan/geojson` (foxglove.GeoJSON), with the fields of
foxglove/schemas `schemas/jsonschema/LocationFix.json` and `GeoJSON.json`.

A file is written as `NAME.mcap.part` and renamed over `NAME.mcap` only after the
writer's `finish()` (summary and index) and an fsync, so a reader never sees a file
without its summary and a crash leaves the previous version of the session intact.
Appending to a finished session (an upload after the plan) copies its messages into
a new part file first: MCAP has no in-place append, and a rewrite keeps the rename
atomic. See docs/logs.md.
"""
from __future__ import annotations

import base64
import fcntl
import json
import math
import os
import struct
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import Writer
from pydantic import BaseModel

from gcs import __version__
from gcs.errors import LogError, SessionBusyError
from gcs.session.records import TOPICS, LocationFix, MavlinkRecord, Record, Time

PROFILE = "gcs-session"
SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"
# What the mcap reader raises on a truncated or foreign file.
_READ_ERRORS = (McapError, ValueError, EOFError, struct.error, KeyError)


def jsonable(value: Any) -> Any:
    """Plain JSON values: NaN/inf become null (MAVLink uses NaN for 'unset'), bytes base64."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (bytes, bytearray)):
        return base64.b64encode(bytes(value)).decode("ascii")
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return jsonable(value.item())
    return value


def mavlink_record(msg: Any) -> MavlinkRecord:
    """A pymavlink message as a /mavlink/* record: name, ids, fields and raw frame."""
    fields = msg.to_dict()
    fields.pop("mavpackettype", None)
    raw = msg.get_msgbuf()
    return MavlinkRecord(name=msg.get_type(), msg_id=int(msg.get_msgId()), sysid=int(msg.get_srcSystem()),
                         compid=int(msg.get_srcComponent()), seq=int(msg.get_seq()), fields=jsonable(fields),
                         raw=base64.b64encode(bytes(raw or b"")).decode("ascii"))


def location_fix(t_ns: int, lat: float, lon: float, alt_m: float, frame_id: str = "vehicle") -> LocationFix:
    """foxglove.LocationFix with unknown covariance (MAVLink position has none)."""
    return LocationFix(timestamp=Time(sec=t_ns // 1_000_000_000, nsec=t_ns % 1_000_000_000),
                       frame_id=frame_id, latitude=float(lat), longitude=float(lon), altitude=float(alt_m))


class SessionWriter:
    """Context manager around `mcap.writer.Writer`; finish() and the rename always run.

    Log times never go backwards within a file (a wall clock can step back; Foxglove and
    the replay expect ordered times), so each time is clamped to the previous one + 1 ns.
    The writer is locked because link callbacks may come from another thread.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.part = self.path.with_name(self.path.name + ".part")
        self._lock = threading.Lock()
        self._channels: dict[str, int] = {}
        self._last_ns = 0
        self._closed = False
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # The part file is locked while it is written: a second writer of the same session
        # (another server process) is refused, and clean-up can tell live files from
        # leftovers of a dead process (whose lock the kernel has released).
        self._file = os.fdopen(os.open(self.part, os.O_RDWR | os.O_CREAT, 0o644), "r+b")
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._file.close()
            raise SessionBusyError(f"{self.path.name} is being written by another process") from None
        self._file.truncate(0)  # only now: a refused writer must not clobber the live file
        self._writer = Writer(self._file)
        self._writer.start(profile=PROFILE, library=f"gcs/{__version__}")
        schema_ids: dict[str, int] = {}
        for topic, (name, schema) in TOPICS.items():
            if name not in schema_ids:
                schema_ids[name] = self._writer.register_schema(
                    name=name, encoding=SCHEMA_ENCODING, data=json.dumps(schema).encode())
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=schema_ids[name])

    def write(self, topic: str, obj: Record | BaseModel | dict, t_ns: int | None = None) -> int:
        """Add one message; returns the log time used (ns since the Unix epoch).

        A Record is written without its unset optional fields; another model (the plan)
        as it dumps itself; a dict (a message copied from another file) as it is.
        """
        if topic not in self._channels:
            raise LogError(f"unknown topic {topic!r}; known: {', '.join(TOPICS)}")
        if isinstance(obj, BaseModel):
            obj = obj.model_dump(mode="json", exclude_none=isinstance(obj, Record))
        data = json.dumps(jsonable(obj), allow_nan=False, separators=(",", ":")).encode()
        with self._lock:
            if self._closed:
                raise LogError(f"{self.path.name} is already closed")
            t = max(int(t_ns if t_ns is not None else time.time_ns()), self._last_ns + 1)
            self._last_ns = t
            self._writer.add_message(channel_id=self._channels[topic], log_time=t, data=data,
                                     publish_time=t)
        return t

    def copy_from(self, path: str | Path) -> int:
        """Re-add every message of an existing session file (to append to it). Returns the count."""
        n = 0
        for topic, t_ns, obj in iter_messages(path):
            if topic in self._channels:
                self.write(topic, obj, t_ns)
                n += 1
        return n

    def close(self) -> Path:
        with self._lock:
            if self._closed:
                return self.path
            self._closed = True
            try:
                self._writer.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
            finally:
                self._file.close()
        os.replace(self.part, self.path)
        return self.path

    def __enter__(self) -> "SessionWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def remove_stale_parts(directory: str | Path, min_age_s: float = 1.0) -> list[Path]:
    """Delete part files no live writer holds (left by a crash); returns what was removed.

    A writer locks its part file right after opening it, so an unlocked part file older
    than `min_age_s` cannot belong to one.
    """
    removed = []
    for part in Path(directory).glob("*.mcap.part"):
        try:
            if time.time() - part.stat().st_mtime < min_age_s:
                continue
            with open(part, "ab") as f:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                part.unlink()
                removed.append(part)
        except OSError:
            continue  # locked by a live writer, or already gone
    return removed


def iter_messages(path: str | Path, topics: list[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """(topic, log_time ns, decoded JSON) in log-time order."""
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            for _schema, channel, message in reader.iter_messages(topics=topics):
                yield channel.topic, message.log_time, json.loads(message.data)
    except OSError as err:
        raise LogError(f"cannot read {path}: {err.strerror}") from None
    except _READ_ERRORS as err:
        raise LogError(f"{path} is not a readable MCAP session log: {err}") from None


@dataclass
class SessionLog:
    """A session file read back: messages per topic plus the registered channel list."""

    path: Path
    channels: list[str]
    schemas: dict[str, str]
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)

    def counts(self) -> Counter:
        return Counter({t: len(m) for t, m in self.messages.items()})

    def last(self, topic: str) -> Any | None:
        msgs = self.messages.get(topic) or []
        return msgs[-1][1] if msgs else None

    def all(self, topic: str) -> list[Any]:
        return [obj for _, obj in self.messages.get(topic, [])]


def read_session(path: str | Path) -> SessionLog:
    """Read a whole session file; LogError if it is missing, truncated or not MCAP."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except OSError as err:
        raise LogError(f"cannot read {path}: {err.strerror}") from None
    except _READ_ERRORS as err:
        raise LogError(f"{path} is not a readable MCAP session log: {err}") from None
    if summary is None:
        raise LogError(f"{path} has no MCAP summary (the session was not finished)")
    channels = sorted(c.topic for c in summary.channels.values())
    schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()
               if c.schema_id in summary.schemas}
    log = SessionLog(path, channels, schemas, {t: [] for t in channels})
    for topic, t_ns, obj in iter_messages(path):
        log.messages.setdefault(topic, []).append((t_ns, obj))
    return log
