"""The typed records of a session log: one model per channel, whose JSON Schema is the channel's schema.

Every writer of sessions (the service, `gcs upload`, the demo) records through
gcs/session/recorder.py with these models, so every session has the same shapes.
`upload_status` reads /upload/status records back, including the shapes older logs hold.
"""
from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from gcs.errors import TransferFailure
from gcs.mavlink.items import MissionItem
from gcs.mavlink.mission import Mission
from gcs.plan import Plan
from gcs.scenario import Scenario
from gcs.vehicle import L1Period, RollLimit, TurnGain, airframe_of


class Record(BaseModel):
    """A record as written: unset optional fields are omitted (see SessionWriter.write)."""

    model_config = ConfigDict(extra="forbid")


# --- the plan ---------------------------------------------------------------------------
class GeoJSON(Record):
    """foxglove.GeoJSON: Foxglove's map panel draws it; the GeoJSON travels as a string."""

    model_config = ConfigDict(title="foxglove.GeoJSON")
    geojson: str = Field(description="GeoJSON data encoded as a UTF-8 string")


# --- the mission as built -------------------------------------------------------------
class MissionRecord(Record):
    model_config = ConfigDict(title="gcs.Mission")
    arc_mode: str
    profile: str
    intercept_seq: int | None = None
    ground_speed_mps: float | None = None
    airspeed_mps: float | None = None
    fallbacks: int = 0
    items: list[MissionItem]
    report: list[str] = Field(default_factory=list, description="the mission builder's report")
    eas2tas: dict[str, Any] | None = Field(None, description="k = TAS / EAS the airspeed was commanded with: "
                                           "ratio, source (measured / home position / --home-amsl / assumed "
                                           "sea level), detail")

    @classmethod
    def of(cls, m: Mission) -> "MissionRecord":
        return cls(arc_mode=m.arc_mode, profile=m.profile, intercept_seq=m.intercept_seq,
                   ground_speed_mps=m.ground_speed_mps, airspeed_mps=m.airspeed_mps, fallbacks=m.fallbacks,
                   items=m.items, report=m.report, eas2tas=m.eas2tas.to_dict() if m.eas2tas else None)


class FenceRecord(Record):
    model_config = ConfigDict(title="gcs.Fence")
    items: list[MissionItem] = Field(description="fence items: MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION (one per circle zone) "
                                                 "and MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION (one per polygon "
                                                 "vertex, param1 = the vertex count)")


# --- the link ---------------------------------------------------------------------------
class MavlinkRecord(Record):
    """One MAVLink message as sent or received."""

    model_config = ConfigDict(title="gcs.MavlinkMessage")
    name: str
    msg_id: int
    sysid: int
    compid: int
    seq: int
    fields: dict[str, Any]
    raw: str = Field(description="the wire frame, base64")


class Time(Record):
    model_config = ConfigDict(title="time")
    sec: int = Field(ge=0)
    nsec: int = Field(ge=0, le=999_999_999)


class LocationFix(Record):
    """foxglove.LocationFix: a position of the vehicle (GLOBAL_POSITION_INT)."""

    model_config = ConfigDict(title="foxglove.LocationFix")
    timestamp: Time
    frame_id: str = "vehicle"
    latitude: float
    longitude: float
    altitude: float = Field(description="metres above mean sea level")
    position_covariance: list[float] = Field(default_factory=lambda: [0.0] * 9, min_length=9, max_length=9)
    position_covariance_type: int = Field(0, ge=0, le=3, description="0 = unknown (MAVLink has none)")


# --- uploads ----------------------------------------------------------------------------

class UploadOptions(Record):
    """What an upload does: where to, how the mission is built, what follows the transfer."""

    model_config = ConfigDict(frozen=True)
    connect: str = Field(description="connection string; for a configured vehicle, vehicle:NAME in the log")
    vehicle: str | None = Field(None, description="the configured vehicle's name (its URL is not recorded)")
    arc_mode: Literal["loiter", "waypoints"] = "loiter"
    fence: bool = False
    start: bool = False
    verify: bool = True
    profile: Literal["ardupilot-plane", "generic"] = "ardupilot-plane"
    track_s: float = Field(0.0, description="after start: record telemetry this long, or until the last item")
    timeout_s: float = Field(10.0, description="heartbeat wait when connecting")
    connect_timeout_s: float = Field(5.0, description="TCP connect")
    deadline_s: float | None = Field(None, description="connect, transfers, verify and start end within this")
    lim_bank_deg: float = Field(0.0, description="the vehicle's NAVL1_LIM_BANK (mission builder)")
    home_amsl_m: float | None = Field(None, description="home elevation above sea level (mission builder; "
                                      "the vehicle's HOME_POSITION wins; unset: sea level unless the vehicle says)")
    source_component: int = Field(190, description="our MAVLink component id")
    # The airframe's turn (docs/mavlink.md "Turn deficit"), for the planner's limits and the builder.
    turn_gain: TurnGain = None
    l1_period_s: L1Period = None
    roll_limit_deg: RollLimit = None

    def airframe(self) -> dict[str, float]:
        """The airframe options that are set, as build_mission takes them."""
        return airframe_of(self)


class UploadStarted(Record):
    model_config = ConfigDict(title="gcs.UploadStarted")
    state: Literal["started"] = "started"
    connect: str
    options: UploadOptions | None = None


class UploadProgress(Record):
    model_config = ConfigDict(title="gcs.UploadProgress")
    state: Literal["progress"] = "progress"
    stage: str = Field(description="connect, upload mission, upload fence, verify mission, ...")
    done: int
    total: int


class TrackRecord(Record):
    """The flight recorded after MISSION_START."""

    positions: int
    duration_s: float
    until_seq: int
    reached: bool | None = Field(None, description="the vehicle reported reaching item until_seq")
    error: str | None = Field(None, description="the telemetry was lost (the upload still stands)")


class UploadDone(Record):
    model_config = ConfigDict(title="gcs.UploadDone")
    state: Literal["done"] = "done"
    connect: str
    items_acked: int
    retries: int
    duration_s: float
    verified: bool | None = None
    started: bool = False
    report: list[str] = Field(default_factory=list)
    track: TrackRecord | None = None
    messages: dict[str, int] = Field(default_factory=dict, description="MAVLink messages tx/rx, fixes")


class UploadFailed(Record):
    model_config = ConfigDict(title="gcs.UploadFailed")
    state: Literal["failed"] = "failed"
    connect: str
    code: str
    error: str
    failure: TransferFailure | None = Field(None, description="for transfer failures: how it failed")
    mission_result: str | None = Field(None, description="for a NACK: the MAV_MISSION_RESULT name")
    messages: dict[str, int] = Field(default_factory=dict)


UploadStatus = Annotated[Union[UploadStarted, UploadProgress, UploadDone, UploadFailed],
                         Field(discriminator="state")]
_STATUS = TypeAdapter(UploadStatus)


def upload_status(obj: dict) -> UploadStarted | UploadProgress | UploadDone | UploadFailed | None:
    """A /upload/status record read back, or None if it is no known state.

    Older logs: the demo nested the outcome under "result" (with the mission items);
    "done" records carried the items' count fields only at the top level in the service's
    logs. Both read as UploadDone; fields the models do not know are dropped.
    """
    if not isinstance(obj, dict):
        return None
    flat = {**obj.get("result", {}), **{k: v for k, v in obj.items() if k != "result"}} \
        if isinstance(obj.get("result"), dict) else dict(obj)
    model = {"started": UploadStarted, "progress": UploadProgress, "done": UploadDone,
             "failed": UploadFailed}.get(flat.get("state"))
    if model is None:
        return None
    known = {k: v for k, v in flat.items() if k in model.model_fields}
    if model is UploadDone and isinstance(known.get("track"), dict):
        known["track"] = {k: v for k, v in known["track"].items() if k in TrackRecord.model_fields}
    try:
        return _STATUS.validate_python(known)
    except ValidationError:
        return None


# --- live interception (gcs/live) ---------------------------------------------------------
# `t` is the loop's clock (seconds): the vehicle's boot time from its telemetry.
class TargetObservationRecord(Record):
    model_config = ConfigDict(title="gcs.TargetObservation")
    t: float = Field(description="when the loop received it")
    source: str = Field(description="'adsb' or 'track'")
    time: float = Field(description="when the target was there")
    lat: float
    lon: float
    alt_m: float | None = None
    heading_deg: float | None = None
    speed_mps: float | None = None
    sigma_m: float | None = None
    dropped: str | None = Field(None, description="why the gate dropped it; absent when used")


class TargetEstimateRecord(Record):
    model_config = ConfigDict(title="gcs.TargetEstimate")
    t: float
    lat: float
    lon: float
    heading_deg: float
    speed_mps: float
    state: list[float] = Field(description="plane e, n (m), ve, vn (m/s)")
    covariance: list[float] = Field(description="4x4 row-major, of state")
    nis: float | None = Field(None, description="normalised innovation squared of the last fix")
    manoeuvring: bool = False


class VehicleStateRecord(Record):
    model_config = ConfigDict(title="gcs.VehicleState")
    t: float
    lat: float
    lon: float
    alt_m: float = Field(description="above home")
    home_amsl_m: float
    ve_mps: float
    vn_mps: float
    heading_deg: float
    airspeed_mps: float | None = None
    wind_from_deg: float | None = None
    wind_mps: float | None = None
    armed: bool = False


class DecisionRecord(Record):
    model_config = ConfigDict(title="gcs.LiveDecision")
    t: float
    action: Literal["replan", "skip", "hold", "stop"]
    reason: str
    drift_m: float | None = None
    time_to_intercept_s: float | None = None
    sigma_m: float | None = None
    bar_m: float | None = Field(None, description="the drift that calls for a re-plan at this check")


class LiveUploadRecord(Record):
    model_config = ConfigDict(title="gcs.LiveUpload")
    t: float = Field(description="when the mission became active")
    index: int = Field(description="0 for the first mission, then one more per re-plan")
    reason: str
    t_decided: float
    t_planned: float
    t_uploaded: float
    plan_s: float = Field(description="loop-clock seconds spent planning")
    upload_s: float
    activate_s: float
    latency_s: float = Field(description="from the observation that caused it to the mission being active")
    assumed_latency_s: float = Field(description="the latency the plan's start was extrapolated by")
    first_seq: int
    intercept_seq: int
    intercept_lat: float
    intercept_lon: float
    intercept_t: float = Field(description="planned intercept on the loop clock")
    eas2tas: dict[str, Any] | None = Field(None, description="the EAS2TAS ratio the mission's airspeed is commanded "
                                                             "with: ratio, source, detail")
    fence_report: list[str] | None = Field(None, description="the fence uploaded with the first mission: the zones "
                                                             "simplified or left out (as gcs upload reports them)")


class LiveStatusRecord(Record):
    model_config = ConfigDict(title="gcs.LiveStatus")
    t: float
    phase: Literal["started", "intercept", "aborted", "timeout", "failed"]
    reason: str | None = None
    replans: int = 0
    observations: dict[str, int] = Field(default_factory=dict)
    options: dict[str, Any] | None = Field(None, description="the loop's options (on 'started')")
    airspaces: list[dict[str, Any]] | None = Field(None, description="the airspaces planned around (on 'started')")


def _schema(name: str, model: Any) -> tuple[str, dict]:
    adapter = model if isinstance(model, TypeAdapter) else TypeAdapter(model)
    return name, {**adapter.json_schema(), "title": name}


# The channels only a live interception (gcs/live) writes; empty in other sessions.
LIVE_TOPICS = frozenset({"/vehicle/state", "/target/fix", "/target/observation", "/target/estimate",
                         "/live/decision", "/live/upload", "/live/status"})

# topic -> (schema name, JSON Schema): the channels of every session file.
TOPICS: dict[str, tuple[str, dict]] = {
    "/scenario": _schema("gcs.Scenario", Scenario),
    "/plan": _schema("gcs.Plan", Plan),
    "/plan/geojson": _schema("foxglove.GeoJSON", GeoJSON),
    "/mission": _schema("gcs.Mission", MissionRecord),
    "/fence": _schema("gcs.Fence", FenceRecord),
    "/mavlink/tx": _schema("gcs.MavlinkMessage", MavlinkRecord),
    "/mavlink/rx": _schema("gcs.MavlinkMessage", MavlinkRecord),
    "/upload/status": _schema("gcs.UploadStatus", _STATUS),
    "/vehicle/fix": _schema("foxglove.LocationFix", LocationFix),
    "/vehicle/state": _schema("gcs.VehicleState", VehicleStateRecord),
    "/target/fix": _schema("foxglove.LocationFix", LocationFix),
    "/target/observation": _schema("gcs.TargetObservation", TargetObservationRecord),
    "/target/estimate": _schema("gcs.TargetEstimate", TargetEstimateRecord),
    "/live/decision": _schema("gcs.LiveDecision", DecisionRecord),
    "/live/upload": _schema("gcs.LiveUpload", LiveUploadRecord),
    "/live/status": _schema("gcs.LiveStatus", LiveStatusRecord),
}
