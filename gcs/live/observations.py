"""Target observations: typed fixes from a file or from MAVLink ADSB_VEHICLE, and the gate they pass.

An observation is a timestamped fix of the target (`time` in seconds on the loop's
clock: unix seconds for files and the service, the vehicle's boot time for a mock).
`Gate.check` decides whether the estimator may use one; duplicates, out-of-order,
stale and absurd fixes are dropped and counted, never raised.
"""
from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from gcs.errors import InputError
from gcs.frame import GEOD
from gcs.scenario import issues_from

MAX_TRACK_BYTES = 16 * 1024 * 1024


class Observation(BaseModel):
    """One fix: where the target was at `time`. Heading is compass degrees."""

    model_config = ConfigDict(extra="ignore", allow_inf_nan=False, frozen=True)
    time: float = Field(description="seconds (unix time, or ISO 8601 UTC on input)")
    lat: float = Field(ge=-90, le=90)
    lon: float = Field(ge=-180, le=180)
    alt_m: float | None = Field(None, ge=-1000, le=50000)
    heading_deg: float | None = Field(None, ge=-360, le=360)
    speed_mps: float | None = Field(None, ge=0, le=1000)
    sigma_m: float | None = Field(None, gt=0, le=100000, description="1-sigma horizontal error")

    @field_validator("time", mode="before")
    @classmethod
    def _time(cls, v: Any) -> Any:
        if isinstance(v, str):
            text = v.strip()
            try:
                return float(text)
            except ValueError:
                pass
            try:
                stamp = datetime.fromisoformat(text.replace("Z", "+00:00"))
            except ValueError:
                raise ValueError(f"{v!r} is neither unix seconds nor an ISO 8601 time") from None
            if stamp.tzinfo is None:
                raise ValueError(f"{v!r} has no time zone (write Z or +00:00 for UTC)")
            return stamp.timestamp()
        return v


def parse_observation(data: Any, where: str = "") -> Observation:
    """One observation from a dict; InputError naming `where` and the field otherwise."""
    try:
        return Observation.model_validate(data)
    except ValidationError as err:
        raise InputError([(f"{where}{'.' if where and loc else ''}{loc}", msg)
                          for loc, msg in issues_from(err)]) from None


def read_track(path: str | Path) -> list[Observation]:
    """Fixes from a JSON-lines file (one object a line) or a CSV file with a header row."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_TRACK_BYTES + 1)
    except OSError as err:
        raise InputError([("", f"cannot read {path}: {err.strerror or err}")]) from None
    if len(raw) > MAX_TRACK_BYTES:
        raise InputError([("", f"{path} is larger than {MAX_TRACK_BYTES // 2**20} MiB")])
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputError([("", f"{path} is not UTF-8 text (byte {err.start})")]) from None
    first = text.lstrip()[:1]
    rows = _json_lines(text, path) if first == "{" else _csv_rows(text, path)
    if not rows:
        raise InputError([("", f"{path} holds no observations")])
    return [parse_observation(row, f"{path}:{line}") for line, row in rows]


def _json_lines(text: str, path) -> list[tuple[int, Any]]:
    out = []
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            out.append((n, json.loads(line)))
        except json.JSONDecodeError as err:
            raise InputError([(f"{path}:{n}", f"not JSON: {err.msg}")]) from None
    return out


def _csv_rows(text: str, path) -> list[tuple[int, Any]]:
    reader = csv.DictReader(io.StringIO(text))
    missing = {"time", "lat", "lon"} - set(reader.fieldnames or [])
    if missing:
        raise InputError([(f"{path}:1", f"the CSV header lacks {', '.join(sorted(missing))}")])
    out = []
    for row in reader:
        values: dict[str, Any] = {}
        for key, value in row.items():
            if key is None or value is None or value.strip() == "":
                continue
            if key == "time":
                values[key] = value
                continue
            try:
                values[key] = float(value)
            except ValueError:
                values[key] = value  # the model names the field and why
        out.append((reader.line_num, values))
    return out


def from_adsb(msg: Any, icao: int, receipt_time: float) -> Observation | None:
    """An ADSB_VEHICLE message for `icao` as an observation (time = receipt - tslc), else None."""
    if msg.ICAO_address != icao:
        return None
    import pymavlink.dialects.v20.ardupilotmega as mav

    flags = msg.flags
    if not flags & mav.ADSB_FLAGS_VALID_COORDS:
        return None
    kw: dict[str, Any] = {"time": receipt_time - float(msg.tslc), "lat": msg.lat / 1e7, "lon": msg.lon / 1e7}
    if flags & mav.ADSB_FLAGS_VALID_ALTITUDE:
        kw["alt_m"] = msg.altitude / 1e3
    if flags & mav.ADSB_FLAGS_VALID_HEADING:
        kw["heading_deg"] = msg.heading / 100
    if flags & mav.ADSB_FLAGS_VALID_VELOCITY:
        kw["speed_mps"] = msg.hor_velocity / 100
    try:
        return Observation(**kw)
    except ValidationError:
        return None  # a report that is not a position on the Earth is no observation


DROP_REASONS = ("duplicate", "out_of_order", "stale", "absurd")


@dataclass
class Gate:
    """Which observations the estimator takes. Counts what it drops, by reason.

    - duplicate: same time and position as the last accepted one;
    - out_of_order: older than the last accepted one (arrived late);
    - stale: older than `max_age_s` when it arrives (the estimate has moved past it);
    - absurd: reaching it from the last accepted fix needs more than `max_speed_mps`
      (allowing three sigma of position error at each end); a different position at the
      same time is absurd too.
    """

    max_speed_mps: float = 150.0
    max_age_s: float = 30.0
    default_sigma_m: float = 10.0
    last: Observation | None = None
    accepted: int = 0
    dropped: dict[str, int] = field(default_factory=lambda: dict.fromkeys(DROP_REASONS, 0))

    def check(self, obs: Observation, now: float | None = None) -> str | None:
        """None if `obs` is accepted (and becomes the last), else the reason it is dropped."""
        reason = self._reason(obs, now)
        if reason is None:
            self.last = obs
            self.accepted += 1
        else:
            self.dropped[reason] += 1
        return reason

    def _reason(self, obs: Observation, now: float | None) -> str | None:
        if now is not None and now - obs.time > self.max_age_s:
            return "stale"
        last = self.last
        if last is None:
            return None
        if obs.time == last.time:
            return "duplicate" if (obs.lat, obs.lon) == (last.lat, last.lon) else "absurd"
        if obs.time < last.time:
            return "out_of_order"
        _, _, d = GEOD.inv(last.lon, last.lat, obs.lon, obs.lat)
        slack = 3.0 * ((last.sigma_m or self.default_sigma_m) + (obs.sigma_m or self.default_sigma_m))
        if max(0.0, d - slack) / (obs.time - last.time) > self.max_speed_mps:
            return "absurd"
        return None

    def counts(self) -> dict[str, int]:
        return {"accepted": self.accepted, **self.dropped}

