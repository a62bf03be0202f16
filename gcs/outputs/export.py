"""Plan exports for operators: GeoJSON, a CSV segment table, QGroundControl `.plan`, QGC WPL 110.

The segment table labels each segment with the paper's l-index (see `ell_indices`), so
a CSV row, a plot label and the plan's `lengths` vector all name a segment the same way.
The mission formats are written from `gcs.mavlink.mission.build_mission`, so a file loaded into
QGroundControl or Mission Planner holds exactly the items `gcs upload` would send.
"""
from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.errors import ExportError
from gcs.mavlink.items import FLOAT_FRAME, MissionItem
from gcs.frame import split_antimeridian
from gcs.plan import ArcSegment, Plan

FORMATS = ("qgc", "waypoints", "geojson", "csv")
SUFFIX = {"qgc": ".plan", "waypoints": ".waypoints", "geojson": ".geojson", "csv": ".csv"}
MEDIA_TYPE = {"qgc": "application/json", "waypoints": "text/plain",
              "geojson": "application/geo+json", "csv": "text/csv"}

# Role of segments flown after the intercept; they are not part of the paper's l-vector.
# ("hold" is the delay turn at the start of the path and belongs to the first pair.)
AFTER_INTERCEPT = ("exit",)


# --- the paper's l-indexing -------------------------------------------------------------

def ell_indices(plan: Plan) -> list[int | None]:
    """The paper's l-index of every segment (1-based), None for segments after the intercept.

    The pursuer's path is a chain of CS pairs j = 1..n+1; pair j's curve is a left arc
    (l_{3j-2}) then a right arc (l_{3j-1}), its straight is l_{3j}. Zero-length pieces are
    usually omitted from `segments`, so a pair is closed by its straight, or by an arc
    that cannot follow the previous one in the same curve (R then L, a repeated turn, or
    an arc about a different circle).
    """
    if all(seg.ell is not None or seg.role in AFTER_INTERCEPT for seg in plan.segments):
        # the planner writes each segment's index; the rules below are for documents without it
        return [None if seg.role in AFTER_INTERCEPT else seg.ell for seg in plan.segments]
    out: list[int | None] = []
    j = 1
    last: ArcSegment | None = None  # previous arc of the current pair
    for seg in plan.segments:
        if seg.role in AFTER_INTERCEPT:
            out.append(None)
            continue
        if seg.type == "line":
            out.append(3 * j)
            j += 1
            last = None
            continue
        idx = 3 * j - 2 if seg.turn == "L" else 3 * j - 1
        if last is not None and (idx <= out[-1] or seg.airspace != last.airspace or seg.role != last.role):
            j += 1
            idx = 3 * j - 2 if seg.turn == "L" else 3 * j - 1
        out.append(idx)
        last = seg
    return out


def target_index(plan: Plan) -> int:
    """l-index of the target's straight: the last entry of the 3n+4 vector."""
    if plan.lengths:
        return len(plan.lengths)
    n = len(plan.airspaces or [])
    return 3 * n + 4


def ell_label(i: int, ascii: bool = False) -> str:
    """"ℓ3" for figures; "l3" where plain ASCII travels better (CSV for spreadsheets)."""
    return f"l{i}" if ascii else f"ℓ{i}"


# --- segment table, CSV and GeoJSON -----------------------------------------------------

@dataclass(frozen=True)
class SegmentRow:
    index: int
    ell: str
    type: str
    turn: str
    role: str
    length: float
    start_x: float
    start_y: float
    end_x: float
    end_y: float
    start_lat: float | None
    start_lon: float | None
    end_lat: float | None
    end_lon: float | None
    t_start: float
    t_end: float


CSV_COLUMNS = tuple(SegmentRow.__dataclass_fields__)


def segment_table(plan: Plan) -> list[SegmentRow]:
    """One row per pursuer segment, then one for the target's straight to the intercept."""
    _require_ok(plan)
    rows = []
    for i, (seg, ell) in enumerate(zip(plan.segments, ell_indices(plan)), start=1):
        s_ll = seg.start_latlon or (None, None)
        e_ll = seg.end_latlon or (None, None)
        rows.append(SegmentRow(
            index=i, ell=ell_label(ell, ascii=True) if ell else "", type=seg.type,
            turn=seg.turn if seg.type == "arc" else "S", role=seg.role, length=seg.length,
            start_x=seg.start[0], start_y=seg.start[1], end_x=seg.end[0], end_y=seg.end[1],
            start_lat=s_ll[0], start_lon=s_ll[1], end_lat=e_ll[0], end_lon=e_ll[1],
            t_start=seg.t_start, t_end=seg.t_end))
    if plan.target and plan.intercept:
        tg, ic = plan.target, plan.intercept
        rows.append(SegmentRow(
            index=len(rows) + 1, ell=ell_label(target_index(plan), ascii=True), type="line", turn="S",
            role="target", length=plan.target_length if plan.target_length is not None
            else math.hypot(ic.x - tg.x, ic.y - tg.y),
            start_x=tg.x, start_y=tg.y, end_x=ic.x, end_y=ic.y,
            start_lat=tg.lat, start_lon=tg.lon, end_lat=ic.lat, end_lon=ic.lon,
            t_start=0.0, t_end=ic.time_s))
    return rows


def to_csv(plan: Plan) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for row in segment_table(plan):
        writer.writerow(["" if v is None else (repr(float(v)) if isinstance(v, float) else v)
                         for v in (getattr(row, c) for c in CSV_COLUMNS)])
    return buf.getvalue()


def to_geojson(plan: Plan) -> str:
    _require_ok(plan)
    if not plan.geojson:
        raise ExportError("plan has no geojson FeatureCollection to export")
    # Plans stored before lines were cut at the antimeridian are cut here (no-op otherwise).
    return json.dumps(split_antimeridian(plan.geojson), indent=1) + "\n"


def _require_ok(plan: Plan) -> None:
    if not plan.ok:
        raise ExportError(f"plan status is {plan.status!r}, not 'ok': {plan.reason or 'no path'}")


# --- mission files ----------------------------------------------------------------------

# Commands whose item carries a position and altitude: QGroundControl writes the
# Altitude/AltitudeMode keys only for these (SimpleMissionItem::save, specifiesAltitude).
POSITION_COMMANDS = frozenset({
    mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TURNS,
    mavlink.MAV_CMD_NAV_LOITER_TIME, mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_TAKEOFF,
    mavlink.MAV_CMD_NAV_LOITER_TO_ALT, mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF,
    mavlink.MAV_CMD_NAV_VTOL_LAND})
FENCE_CIRCLES = (mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION)
# QGroundControl's AltMode enum (QGroundControlQmlGlobal.h): Mixed 0, Relative 1, Absolute 2.
QGC_ALT_RELATIVE, QGC_ALT_ABSOLUTE = 1, 2
QGC_HOVER_SPEED = 5.0  # QGroundControl's default; unused by fixed-wing vehicles


def _param(v: float) -> float | None:
    # QGroundControl stores NaN ("unset", e.g. yaw) as JSON null (JsonHelper::saveNaN).
    return None if isinstance(v, float) and math.isnan(v) else v


def _alt_mode(frame: int) -> int:
    return QGC_ALT_ABSOLUTE if qgc_frame(frame) == mavlink.MAV_FRAME_GLOBAL else QGC_ALT_RELATIVE


# QGroundControl stores positions as degrees and writes the plain frames in a .plan
# (GLOBAL 0, GLOBAL_RELATIVE_ALT 3, GLOBAL_TERRAIN_ALT 10); it switches to the _INT
# twins itself when it sends MISSION_ITEM_INT. Same meaning, so map ours on export.
# ArduPilot reads missions back in the plain frames too, and MAVProxy and Mission Planner
# write them in .waypoints files; every reader accepts either.
def qgc_frame(frame: int) -> int:
    return FLOAT_FRAME.get(int(frame), int(frame))


def qgc_mission_items(doc: dict) -> list:
    """The mission items a .plan holds, as they go over MAVLink (item 0, home, excluded).

    Position items get their _INT frame back, as QGroundControl sends MISSION_ITEM_INT;
    seq is the doJumpId; NaN params come back from null.
    """
    back = {v: k for k, v in FLOAT_FRAME.items()}
    out = []
    for it in doc["mission"]["items"]:
        p = [math.nan if v is None else v for v in it["params"]]
        frame = back.get(it["frame"], it["frame"]) if it["command"] in POSITION_COMMANDS else it["frame"]
        out.append(MissionItem(it["doJumpId"], it["command"], frame, p[0], p[1], p[2], p[3],
                               round(p[4] * 1e7), round(p[5] * 1e7), p[6], 0, int(it["autoContinue"])))
    return out


def qgc_item(item, jump_id: int) -> dict:
    """One mission item as a QGroundControl SimpleItem (MissionItem::save)."""
    out: dict[str, Any] = {
        "autoContinue": bool(item.autocontinue),
        "command": int(item.command),
        "doJumpId": jump_id,
        "frame": qgc_frame(item.frame),
        "params": [_param(item.param1), _param(item.param2), _param(item.param3), _param(item.param4),
                   item.x / 1e7, item.y / 1e7, item.z],
        "type": "SimpleItem",
    }
    if item.command in POSITION_COMMANDS:
        out.update({"AMSLAltAboveTerrain": None, "Altitude": item.z, "AltitudeMode": _alt_mode(item.frame)})
    return dict(sorted(out.items()))


def qgc_circle(item) -> dict:
    if item.command not in FENCE_CIRCLES:
        raise ExportError(f"fence item {item.seq}: command {item.command} is not a fence circle")
    return {"circle": {"center": [item.x / 1e7, item.y / 1e7], "radius": item.param1},
            "inclusion": item.command == mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, "version": 1}


FENCE_VERTICES = (mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                  mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION)


def qgc_geofence(fence: list) -> dict:
    """Fence items as QGroundControl's geoFence: circles, and polygons from runs of vertex items
    (param1 = the vertex count, as MAVLink sends them; QGCFencePolygon::saveToJson)."""
    circles, polygons, k = [], [], 0
    while k < len(fence):
        item = fence[k]
        if item.command not in FENCE_VERTICES:
            circles.append(qgc_circle(item))
            k += 1
            continue
        n = int(item.param1)
        run = fence[k:k + n]
        if n < 3 or len(run) < n or any(v.command != item.command or int(v.param1) != n for v in run):
            raise ExportError(f"fence item {item.seq}: a polygon of {n} vertices is not {n} vertex items in a row")
        polygons.append({"inclusion": item.command == mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                         "polygon": [[v.x / 1e7, v.y / 1e7] for v in run], "version": 1})
        k += n
    return {"circles": circles, "polygons": polygons, "version": 2}


def to_qgc(plan: Plan, mission, fence: list) -> str:
    """A QGroundControl `.plan` file (docs/en/qgc-dev-guide/file_formats/plan.md).

    Item 0 of a MAVLink mission is home; QGroundControl keeps it out of `items` as
    `plannedHomePosition` and numbers the rest from doJumpId 1, as it does on save.
    """
    items = list(mission.items)
    if not items:
        raise ExportError("mission has no items (not even home)")
    home, rest = items[0], items[1:]
    speed = plan.pursuer.speed_mps if plan.pursuer else None
    doc = {
        "fileType": "Plan",
        "geoFence": qgc_geofence(fence),
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": speed,
            "firmwareType": mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            "globalPlanAltitudeMode": QGC_ALT_RELATIVE,
            "hoverSpeed": QGC_HOVER_SPEED,
            "items": [qgc_item(it, i) for i, it in enumerate(rest, start=1)],
            "plannedHomePosition": [home.x / 1e7, home.y / 1e7, home.z],
            "vehicleType": mavlink.MAV_TYPE_FIXED_WING,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return json.dumps(doc, indent=4, allow_nan=False) + "\n"


def _num(v: float) -> str:
    # 10 significant digits round-trip MAVLink's float32 params; "NaN" is what .NET
    # (Mission Planner) and Python both parse.
    return "NaN" if math.isnan(v) else format(float(v), ".10g")


def to_waypoints(mission) -> str:
    """QGC WPL 110 text, as Mission Planner and MAVProxy (pymavlink.mavwp) load it.

    Tab-separated: seq, current, frame, command, param1-4, lat, lon, alt, autocontinue.
    Eight decimals of a degree keep the 1e-7 integer MAVLink sends exactly. Frames are the
    plain ones (3 GLOBAL_RELATIVE_ALT, not 6), as ArduPilot reads back and MAVProxy saves.
    """
    lines = ["QGC WPL 110"]
    for it in mission.items:
        lines.append("\t".join([
            str(it.seq), str(it.current), str(qgc_frame(it.frame)), str(it.command),
            _num(it.param1), _num(it.param2), _num(it.param3), _num(it.param4),
            f"{it.x / 1e7:.8f}", f"{it.y / 1e7:.8f}", _num(it.z), str(it.autocontinue)]))
    return "\n".join(lines) + "\n"


def build_for_export(plan: Plan, arc_mode: str = "loiter", profile: str = "ardupilot-plane",
                     **options: Any):
    """The mission and fence (a gcs.mavlink.mission.Fence: items and report) `gcs upload` would send."""
    from gcs.mavlink.mission import build_mission, plan_fence
    from gcs.mavlink.profiles import get_profile
    _require_ok(plan)
    mission = build_mission(plan, arc_mode=arc_mode, profile=profile, **options)
    return mission, plan_fence(plan, get_profile(profile).limits(float(plan.pursuer.alt_m)))


def export_plan(plan: Plan, fmt: str, arc_mode: str = "loiter", profile: str = "ardupilot-plane",
                report: list[str] | None = None, **mission_options: Any) -> str:
    """The plan in one of FORMATS, as text. Mission options go to gcs.mavlink.mission.build_mission;
    `report` (when given) receives the fence's lines (zones left out of a QGC fence)."""
    if fmt == "geojson":
        return to_geojson(plan)
    if fmt == "csv":
        return to_csv(plan)
    if fmt in ("qgc", "waypoints"):
        mission, fence = build_for_export(plan, arc_mode, profile, **mission_options)
        if report is not None and fmt == "qgc":
            report += fence.report
        return to_qgc(plan, mission, fence.items) if fmt == "qgc" else to_waypoints(mission)
    raise ExportError(f"format must be one of {', '.join(FORMATS)}, not {fmt!r}")
