"""The one session recorder: a plan and everything done with it, as typed records in one MCAP file.

The service, `gcs upload` and the demo all record through `SessionRecorder`:
`plan` writes the scenario, the plan and its GeoJSON; `upload` (a context manager)
records an upload on one VehicleSession - the mission and fence as built, every MAVLink
message sent and received, the vehicle's position as foxglove.LocationFix, progress -
and a failure inside it (recorded with its typed failure, then raised again); `done`
records the outcome. `record_upload` is the whole upload as the service and
`gcs upload` do it.
"""
from __future__ import annotations

import json
import time
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

from gcs.errors import GcsError, LinkError
from gcs.plan import Plan
from gcs.session.log import SessionWriter, check_session, location_fix, mavlink_record
from gcs.session.records import (FenceRecord, GeoJSON, MissionRecord, Record, TrackRecord, UploadDone,
                                 UploadFailed, UploadOptions, UploadProgress, UploadStarted)

__all__ = ["RecordedUpload", "SessionRecorder", "UploadOptions", "record_plan", "record_upload"]

Progress = Callable[[str, int, int], None]


@dataclass
class RecordedUpload:
    """What `record_upload` returns: the session's UploadResult plus what the log saw."""

    result: Any  # gcs.mavlink.session.UploadResult
    track: TrackRecord | None
    messages: dict[str, int]

    def to_dict(self) -> dict:
        return {**self.result.to_dict(), "track": self.track.model_dump(exclude_none=True) if self.track else None,
                "messages": dict(self.messages)}


class SessionRecorder:
    """Writes a session's records to `log` (None: records nothing, counts still kept).

    It is also the vehicle session's on_message hook: every message to /mavlink/*,
    positions to /vehicle/fix, kept in `positions` (time_boot_ms, lat, lon, alt_m) for
    whoever measures the flight and passed to `on_position` as they arrive.
    """

    def __init__(self, log: SessionWriter | None, on_position: Callable[[dict], None] | None = None):
        self.log = log
        self.on_position = on_position
        self.positions: list[dict] = []
        self.counts = {"tx": 0, "rx": 0, "fix": 0}
        self._connect = ""  # where the upload in progress goes, as recorded

    def write(self, topic: str, record: Record | dict, t_ns: int | None = None) -> int:
        if self.log is None:
            return time.time_ns() if t_ns is None else t_ns
        return self.log.write(topic, record, t_ns)

    def __call__(self, direction: str, msg: Any) -> None:
        if direction not in ("tx", "rx") or msg.get_type() == "BAD_DATA":
            return
        t = self.write(f"/mavlink/{direction}", mavlink_record(msg))
        self.counts[direction] += 1
        if direction == "rx" and msg.get_type() == "GLOBAL_POSITION_INT":
            pos = {"time_boot_ms": msg.time_boot_ms, "lat": msg.lat / 1e7, "lon": msg.lon / 1e7,
                   "alt_m": msg.alt / 1000.0}
            self.write("/vehicle/fix", location_fix(t, pos["lat"], pos["lon"], pos["alt_m"]), t)
            self.counts["fix"] += 1
            self.positions.append(pos)
            if self.on_position:
                self.on_position(pos)

    def plan(self, plan: Plan) -> None:
        self.write("/scenario", plan.scenario or {})
        self.write("/plan", plan.model_dump(mode="json"))
        if plan.geojson is not None:
            self.write("/plan/geojson", GeoJSON(geojson=json.dumps(plan.geojson)))

    def started(self, plan: Plan, opts: UploadOptions) -> None:
        """The "started" record of an upload (and the plan's GeoJSON again)."""
        shown = _shown(opts)
        self._connect = shown.connect
        self.write("/upload/status", UploadStarted(connect=shown.connect, options=shown))
        if plan.geojson is not None:
            # Again at the upload: a map panel shows the latest GeoJSON before the playhead,
            # and the plan may be hours older than the flight that follows.
            self.write("/plan/geojson", GeoJSON(geojson=json.dumps(plan.geojson)))

    @contextmanager
    def upload(self, plan: Plan, opts: UploadOptions, progress: Progress | None = None,
               built: tuple[Any, list] | None = None, announced: bool = False) -> Iterator[Any]:
        """Build (or take the `built` (mission, fence)), record, connect: yields the VehicleSession.

        The "started" record comes first unless `announced` (already written ahead). Any
        exception inside (building, connecting, or whatever the caller does with the session)
        is recorded as the failed outcome and raised again.
        """
        from gcs.mavlink.session import VehicleSession  # pymavlink: keep log readers light

        if announced:
            self._connect = _shown(opts).connect
        else:
            self.started(plan, opts)
        try:
            if built is None:
                session = VehicleSession.for_plan(plan, arc_mode=opts.arc_mode, fence=opts.fence,
                                                  profile=opts.profile, lim_bank_deg=opts.lim_bank_deg,
                                                  home_amsl_m=opts.home_amsl_m, **opts.airframe())
            else:
                session = VehicleSession(*built)
            session.on_message, session.progress = self, _Progress(self, progress)
            # The mission is built on connecting (with the vehicle's EAS2TAS), so recorded after.
            with session.connect(opts.connect, timeout_s=opts.timeout_s, source_component=opts.source_component,
                                 connect_timeout_s=opts.connect_timeout_s, deadline_s=opts.deadline_s,
                                 label=f"vehicle {opts.vehicle!r}" if opts.vehicle else ""):
                self.write("/mission", MissionRecord.of(session.mission))
                if session.fence:
                    self.write("/fence", FenceRecord(items=session.fence))
                yield session
        except GcsError as err:
            self._failed(err.code, err.reason, getattr(err, "failure", None), getattr(err, "mission_result", None))
            raise
        except Exception as err:  # a bug: the vehicle may have been contacted, so it is recorded too
            self._failed("internal", f"internal error ({type(err).__name__})")
            raise

    def _failed(self, code: str, error: str, failure=None, mission_result=None) -> None:
        self.write("/upload/status", UploadFailed(connect=self._connect, code=code, error=error, failure=failure,
                                                  mission_result=mission_result, messages=dict(self.counts)))

    def done(self, result: Any, track: TrackRecord | None = None) -> UploadDone:
        """Record the outcome of the upload (a gcs.mavlink.session.UploadResult)."""
        rec = UploadDone(connect=self._connect, items_acked=result.items_acked, retries=result.retries,
                         duration_s=round(result.duration_s, 3), verified=result.verified,
                         started=result.started, report=result.report, track=track, messages=dict(self.counts))
        self.write("/upload/status", rec)
        return rec


class _Progress:
    """The session's progress hook: a /upload/status "progress" record whenever the stage or
    the count changes (the link reports every poll, which would flood the log)."""

    def __init__(self, rec: SessionRecorder, forward: Progress | None):
        self.rec, self.forward, self.last = rec, forward, None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if (stage, done) != self.last:
            self.last = (stage, done)
            self.rec.write("/upload/status", UploadProgress(stage=stage, done=done, total=total))
        if self.forward:
            self.forward(stage, done, total)


def _shown(opts: UploadOptions) -> UploadOptions:
    """The options as recorded: a configured vehicle by its name, never its URL (viewers read logs)."""
    return opts.model_copy(update={"connect": f"vehicle:{opts.vehicle}"}) if opts.vehicle else opts


def record_plan(path: str | Path, plan: Plan) -> Path:
    """Write a new session file for `plan` (replacing any file at `path`)."""
    with SessionWriter(path) as log:
        SessionRecorder(log).plan(plan)
    return Path(path)


def record_upload(path: str | Path | None, plan: Plan, opts: UploadOptions,
                  progress: Progress | None = None, on_position: Callable[[dict], None] | None = None,
                  built: tuple[Any, list] | None = None) -> RecordedUpload:
    """Upload `plan` to the vehicle at `opts.connect` on one connection, recording it.

    The upload is appended to the session file at `path`; where there is none, a new
    session starts there with the plan. None records nothing. The "started" record is
    written ahead (the file finished and renamed) before the vehicle is contacted, so a
    process killed during the upload leaves it. A session file that cannot be read whole
    is kept and refused (SessionDamagedError) before anything is written. `progress` and
    `on_position` see the steps and the vehicle's positions as they happen; `built` is the
    (mission, fence) when the caller has built them already. Raises LinkError or
    TransferError after recording the failure.
    """
    path = Path(path) if path is not None else None
    if path is not None:
        existing = path.exists()
        if existing:
            check_session(path)
        with SessionWriter(path) as log:
            rec = SessionRecorder(log)
            if existing:
                log.copy_from(path)
            else:
                rec.plan(plan)
            rec.started(plan, opts)
    with (SessionWriter(path) if path is not None else nullcontext()) as log:
        rec = SessionRecorder(log, on_position)
        if path is not None:
            log.copy_from(path)
        with rec.upload(plan, opts, progress, built, announced=path is not None) as session:
            result = session.run(verify=opts.verify, start=opts.start)
            track = _track(session, opts.track_s) if opts.start and opts.track_s > 0 else None
        rec.done(result, track)
    return RecordedUpload(result, track, dict(rec.counts))


def _track(session, track_s: float) -> TrackRecord:
    """Record the flight after MISSION_START until the last item is reached or track_s passes."""
    t0, last_seq = time.monotonic(), len(session.mission.items) - 1
    try:
        points = session.track(until_seq=last_seq, timeout_s=track_s)
    except LinkError as err:
        # The mission is on the vehicle and started: losing the telemetry afterwards does
        # not undo that, so it is reported with the outcome rather than failing the upload.
        return TrackRecord(positions=0, duration_s=round(time.monotonic() - t0, 3), until_seq=last_seq,
                           error=err.reason)
    return TrackRecord(positions=len(points), duration_s=round(time.monotonic() - t0, 3), until_seq=last_seq,
                       reached=any(seq >= last_seq for seq in session.reached))
