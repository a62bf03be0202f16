"""Replay a session file: re-plan its scenario, compare with the logged plan, summarise it.

Numbers are compared field path by field path with a relative tolerance of 1e-9 (plus
an absolute floor of 1e-12 so that values which are zero up to rounding compare equal);
wall-clock fields of the solver and verifier (`IGNORED`) are skipped because they
change from run to run without the plan changing. A field that is null on one side
and absent on the other is the same field unset: plans omit unset optional fields,
older logs wrote them as null.

`python tests/regenerate_data.py` re-records the reference sessions kept in tests/data.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from gcs.errors import GcsError, LogError
from gcs.plan import Plan
from gcs.session.log import SessionLog, read_session
from gcs.session.records import UploadDone, UploadFailed, upload_status

# What the summary shows of each upload's outcome.
UPLOAD_SUMMARY = {"state", "connect", "items_acked", "retries", "verified", "started", "code", "error",
                  "failure", "mission_result"}
REL_TOL = 1e-9
ABS_TOL = 1e-12
# Paths (dotted, list indices as [i]) never compared: they measure the run, not the plan; and the
# plan's `notes`, where its inputs came from (a wind or a vehicle read on a link), which re-planning
# the logged scenario and limits cannot say again.
IGNORED = re.compile(r"^(solver|verification)(\.[^.]+)*?\.(timings|solve_s|search_s|total_s"
                     r"|[a-z_]*(wall|elapsed|duration)[a-z_]*)(\.|\[|$)|^notes(\.|\[|$)")


@dataclass(frozen=True)
class Drift:
    path: str
    logged: Any
    replayed: Any

    def __str__(self) -> str:
        return f"{self.path or '(root)'}: logged {_short(self.logged)} != replayed {_short(self.replayed)}"


def _short(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 80 else s[:77] + "..."


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def compare(logged: Any, replayed: Any, path: str = "") -> list[Drift]:
    """Every difference between two JSON documents, by field path."""
    if IGNORED.match(path):
        return []
    if isinstance(logged, dict) and isinstance(replayed, dict):
        out: list[Drift] = []
        for key in sorted(set(logged) | set(replayed), key=str):
            sub = f"{path}.{key}" if path else str(key)
            if key not in logged or key not in replayed:
                if logged.get(key) is None and replayed.get(key) is None:
                    continue
                if not IGNORED.match(sub):
                    out.append(Drift(sub, logged.get(key, "<missing>"), replayed.get(key, "<missing>")))
                continue
            out.extend(compare(logged[key], replayed[key], sub))
        return out
    if isinstance(logged, list) and isinstance(replayed, list):
        if len(logged) != len(replayed):
            return [Drift(f"{path}.length" if path else "length", len(logged), len(replayed))]
        out = []
        for i, (a, b) in enumerate(zip(logged, replayed)):
            out.extend(compare(a, b, f"{path}[{i}]"))
        return out
    if _num(logged) and _num(replayed):
        a, b = float(logged), float(replayed)
        if math.isclose(a, b, rel_tol=REL_TOL, abs_tol=ABS_TOL):
            return []
        return [Drift(path, logged, replayed)]
    return [] if logged == replayed else [Drift(path, logged, replayed)]


@dataclass
class ReplayReport:
    path: Path
    summary: dict[str, Any]
    drift: list[Drift] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.drift


def _logged_plan(log: SessionLog) -> Plan | None:
    doc = log.last("/plan")
    if doc is None:
        return None
    try:
        return Plan.model_validate(doc)
    except ValidationError as err:
        raise LogError(f"{log.path}: /plan is not a plan document ({err.error_count()} errors, first at "
                       f"{'.'.join(str(p) for p in err.errors()[0]['loc'])})") from None


def summarise(log: SessionLog) -> dict[str, Any]:
    plan = _logged_plan(log)
    counts = log.counts()
    out: dict[str, Any] = {
        "file": str(log.path),
        "scenario": (log.last("/scenario") or {}).get("name"),
        "status": plan.status if plan else None,
        "route": plan.route if plan else None,
        "intercept": plan.intercept.model_dump(mode="json") if plan and plan.intercept else None,
        "f": plan.f if plan else None,
        "pursuer_length": plan.pursuer_length if plan else None,
        "target_length": plan.target_length if plan else None,
        "frame": plan.frame.kind if plan and plan.frame else None,  # "projected": lengths in metres
        "messages": {t: counts[t] for t in log.channels},
    }
    finals = [s for s in map(upload_status, log.all("/upload/status")) if isinstance(s, (UploadDone, UploadFailed))]
    out["uploads"] = [s.model_dump(mode="json", include=UPLOAD_SUMMARY, exclude_none=True) for s in finals]
    fixes = log.messages.get("/vehicle/fix", [])
    if fixes:
        lats = [m["latitude"] for _, m in fixes]
        lons = [m["longitude"] for _, m in fixes]
        # flight_s is the vehicle's own clock (GLOBAL_POSITION_INT.time_boot_ms): simulated
        # time on a sped-up SITL or mock; log_s is the wall-clock time the log spans.
        boot_ms = [m["fields"]["time_boot_ms"] for m in log.all("/mavlink/rx")
                   if m.get("name") == "GLOBAL_POSITION_INT" and "time_boot_ms" in m.get("fields", {})]
        out["telemetry"] = {"fixes": len(fixes), "flight_s": (max(boot_ms) - min(boot_ms)) / 1e3 if boot_ms else None,
                            "log_s": (fixes[-1][0] - fixes[0][0]) / 1e9,
                            "lat": [min(lats), max(lats)], "lon": [min(lons), max(lons)]}
    return out


def replan(scenario: dict, limits: dict | None = None) -> dict:
    """The plan document the current planner makes for `scenario` (for the vehicle limits the
    logged plan was made for, if any), or its error as a document."""
    from gcs.planning.planner import plan_scenario
    from gcs.scenario import parse_scenario
    from gcs.vehicle import VehicleLimits
    try:
        vehicle = None if limits is None else VehicleLimits.model_validate(limits)
        return plan_scenario(parse_scenario(scenario), limits=vehicle).model_dump(mode="json")
    except GcsError as err:
        return {"status": err.code, "reason": err.reason}
    except ValidationError as err:  # the logged plan's limits are not VehicleLimits
        return {"status": "bad_limits", "reason": f"the logged plan's limits: {err.errors()[0]['msg']}"}


def replay(path: str | Path) -> ReplayReport:
    log = read_session(path)
    scenario, logged = log.last("/scenario"), log.last("/plan")
    if scenario is None or logged is None:
        raise LogError(f"{path} has no /scenario or /plan message: not a plan session")
    report = ReplayReport(Path(path), summarise(log))
    replayed = replan(scenario, logged.get("limits"))
    if replayed.get("status") != logged.get("status"):
        report.drift = [Drift("status", logged.get("status"), f"{replayed.get('status')}: {replayed.get('reason')}")]
    else:
        report.drift = compare(logged, replayed)
    return report


def resend(path: str | Path, url: str, timeout_s: float = 10.0) -> dict[str, Any]:
    """Upload the logged mission (and fence, if one was logged) again, item for item.

    Returns the transfer result of each ("mission", "fence"). The read-back is not
    compared: the logged items are what the vehicle was sent, not what it stores.
    """
    from gcs.mavlink.items import MissionItem
    from gcs.mavlink.mission import Mission
    from gcs.mavlink.session import VehicleSession

    log = read_session(path)
    mission = log.last("/mission")
    if mission is None:
        raise LogError(f"{path} has no /mission message: nothing to resend")
    items = [MissionItem.from_dict(d) for d in mission["items"]]
    fence = [MissionItem.from_dict(d) for d in (log.last("/fence") or {}).get("items", [])]
    logged = Mission(items, [], mission.get("arc_mode", "loiter"), mission.get("profile", "ardupilot-plane"))
    with VehicleSession(logged, fence).connect(url, timeout_s=timeout_s) as session:
        session.upload()
    return dict(zip(("mission", "fence"), (r.to_dict() for r in session.results)))
