"""A session: one plan and everything done with it, recorded in one MCAP file.

`record_plan` starts the file with the scenario, the plan and its GeoJSON.
`record_upload` appends an upload to it: the mission and fence as built, every
MAVLink message sent and received (through the link's `on_message` hook), the
vehicle's position as foxglove.LocationFix, and the upload's outcome - a failed
upload is recorded too, then its error is raised again.
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Literal

from gcs.errors import GcsError, LinkError
from gcs.session.log import SessionWriter, location_fix, mavlink_record
from gcs.plan import Plan

ArcMode = Literal["loiter", "waypoints"]
Profile = Literal["ardupilot-plane", "generic"]


@dataclass(frozen=True)
class UploadOptions:
    connect: str
    arc_mode: ArcMode = "loiter"
    fence: bool = False
    start: bool = False
    verify: bool = True
    profile: Profile = "ardupilot-plane"
    track_s: float = 0.0  # after start: record telemetry this long, or until the last item
    timeout_s: float = 10.0  # heartbeat wait when connecting


@dataclass
class RecordedUpload:
    """What `record_upload` returns: the link's UploadResult plus what the log saw."""

    result: Any  # gcs.mavlink.link.UploadResult
    track: dict | None
    messages: dict[str, int]

    def to_dict(self) -> dict:
        return {**self.result.to_dict(), "track": self.track, "messages": dict(self.messages)}


def record_plan(path: str | Path, plan: Plan) -> Path:
    """Write a new session file for `plan` (replacing any file at `path`)."""
    with SessionWriter(path) as log:
        log.write("/scenario", plan.scenario or {})
        log.write("/plan", plan.model_dump(mode="json"))
        if plan.geojson is not None:
            log.write("/plan/geojson", {"geojson": json.dumps(plan.geojson)})
    return Path(path)


class Recorder:
    """The link's on_message hook: every message to /mavlink/*, positions to /vehicle/fix.

    Positions are also kept (time_boot_ms, lat, lon, alt_m) for whoever measures the
    flight, and passed to `on_position` as they arrive.
    """

    def __init__(self, log: SessionWriter, on_position: Callable[[dict], None] | None = None):
        self.log = log
        self.on_position = on_position
        self.positions: list[dict] = []
        self.counts = {"tx": 0, "rx": 0, "fix": 0}

    def __call__(self, direction: str, msg: Any) -> None:
        if direction not in ("tx", "rx") or msg.get_type() == "BAD_DATA":
            return
        t = self.log.write(f"/mavlink/{direction}", mavlink_record(msg))
        self.counts[direction] += 1
        if direction == "rx" and msg.get_type() == "GLOBAL_POSITION_INT":
            pos = {"time_boot_ms": msg.time_boot_ms, "lat": msg.lat / 1e7, "lon": msg.lon / 1e7,
                   "alt_m": msg.alt / 1000.0}
            self.log.write("/vehicle/fix", location_fix(t, pos["lat"], pos["lon"], pos["alt_m"]), t)
            self.counts["fix"] += 1
            self.positions.append(pos)
            if self.on_position:
                self.on_position(pos)


class _Progress:
    """The link's progress hook: a /upload/status "progress" record whenever the stage or
    the count changes (the link reports every poll, which would flood the log)."""

    def __init__(self, log: SessionWriter, forward: Callable[[str, int, int], None] | None):
        self.log, self.forward, self.last = log, forward, None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if (stage, done) != self.last:
            self.last = (stage, done)
            self.log.write("/upload/status", {"state": "progress", "stage": stage, "done": done, "total": total})
        if self.forward:
            self.forward(stage, done, total)


def record_upload(path: str | Path, plan: Plan, opts: UploadOptions,
                  progress: Callable[[str, int, int], None] | None = None):
    """Upload `plan` to the vehicle at `opts.connect`, appending everything to the session file.

    Returns a RecordedUpload; raises LinkError/TransferError (after recording the failure).
    """
    from gcs.mavlink.link import Vehicle, upload_plan  # the link pulls in pymavlink; keep log readers light
    from gcs.mavlink.mission import build_fence, build_mission

    path = Path(path)
    with SessionWriter(path) as log:
        if path.exists():
            log.copy_from(path)
        rec = Recorder(log)
        log.write("/upload/status", {"state": "started", "connect": opts.connect, "options": asdict(opts)})
        if plan.geojson is not None:
            # Again at the upload: a map panel shows the latest GeoJSON before the playhead,
            # and the plan may be hours older than the flight that follows.
            log.write("/plan/geojson", {"geojson": json.dumps(plan.geojson)})
        try:
            # Built here as well as inside upload_plan so the log holds the mission even when
            # the transfer fails; building is deterministic, so both are the same items.
            mission = build_mission(plan, arc_mode=opts.arc_mode, profile=opts.profile)
            log.write("/mission", mission.to_dict())
            if opts.fence:
                log.write("/fence", {"items": [i.to_dict() for i in build_fence(plan)]})
            result = upload_plan(plan, opts.connect, arc_mode=opts.arc_mode, fence=opts.fence,
                                 start=opts.start, verify=opts.verify, profile=opts.profile,
                                 on_message=rec, progress=_Progress(log, progress), timeout_s=opts.timeout_s)
            track = None
            if opts.start and opts.track_s > 0:
                track = _track(Vehicle, opts, len(mission.items) - 1, rec)
        except GcsError as err:
            log.write("/upload/status", {"state": "failed", "connect": opts.connect, "code": err.code,
                                         "error": err.reason, "messages": dict(rec.counts)})
            raise
        done = RecordedUpload(result, track, dict(rec.counts))
        # The items are on /mission and /fence already; the status keeps the outcome.
        outcome = {k: v for k, v in done.to_dict().items() if k not in ("mission", "fence_items")}
        log.write("/upload/status", {"state": "done", "connect": opts.connect, **outcome})
    return done


def _track(vehicle_cls, opts: UploadOptions, last_seq: int, rec: Recorder) -> dict:
    """Record the flight after MISSION_START until the last item is reached or track_s passes."""
    t0 = time.monotonic()
    try:
        with vehicle_cls.connect(opts.connect, timeout_s=opts.timeout_s, on_message=rec,
                                profile=opts.profile) as vehicle:
            points = vehicle.track(until_seq=last_seq, timeout_s=opts.track_s)
    except LinkError as err:
        # The mission is on the vehicle and started: losing the telemetry afterwards does
        # not undo that, so it is reported with the outcome rather than failing the upload.
        return {"positions": 0, "duration_s": round(time.monotonic() - t0, 3), "until_seq": last_seq,
                "error": err.reason}
    return {"positions": len(points), "duration_s": round(time.monotonic() - t0, 3),
            "until_seq": last_seq}
