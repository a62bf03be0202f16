"""Replay a live session: re-run the loop's decisions from its recorded inputs and compare.

The log holds, in the order the loop saw them, every vehicle state, every observation
(with its receipt time) and every decision. Replaying feeds them to a fresh InterceptLoop
through a `ReplayLink` and asks it to decide at each recorded check: the action and reason,
the gate's verdict on each observation, each re-plan's scenario and plan must come out the
same. What depended on wall time is taken from the log, not re-run: the loop-clock times of
planning, upload and activation, and a planning failure (a timeout, say).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gcs.errors import GcsError, LogError
from gcs.live.loop import InterceptLoop, VehicleState, options_from_record
from gcs.live.observations import Observation
from gcs.mavlink.airdata import SEA_LEVEL, AirspeedRatio
from gcs.plan import Plan
from gcs.planning.planner import plan_scenario
from gcs.vehicle import VehicleLimits
from gcs.scenario import parse_scenario
from gcs.session.log import iter_messages

TOPICS = ["/vehicle/state", "/target/observation", "/live/decision", "/live/upload", "/live/status",
          "/scenario", "/plan"]
PLAN_FIELDS = ("status", "route", "intercept", "segments", "f")


@dataclass
class LiveReplay:
    decisions: int = 0
    plans: int = 0
    observations: int = 0
    differences: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.differences


def is_live(path: str | Path) -> bool:
    """Whether a session file was written by the live loop."""
    return any(True for _ in iter_messages(path, ["/live/status"]))


class ReplayLink:
    """The recorded vehicle: its latest state, the observations since the last take, the recorded times."""

    def __init__(self):
        self.t: float | None = None
        self._state: VehicleState | None = None
        self.pending: list[tuple[float, Observation]] = []
        self.upload_record: dict | None = None

    def poll(self, duration_s: float) -> None:  # the log drives time
        pass

    def now(self):
        return self.t

    def state(self):
        return self._state

    def observations(self):
        out, self.pending = self.pending, []
        return out

    def upload(self, mission, fence):
        self.t = self.upload_record["t_uploaded"]

    def activate(self, mission, first, first_seq):
        self.t = self.upload_record["t"]

    def reached(self):
        return []

    def air(self, alt_rel_m):
        """The ratio the loop used (measured on the live link, so it is taken from the log)."""
        logged = (self.upload_record or {}).get("eas2tas")
        if logged is None:  # a log from before the ratio was recorded: the speed was the airspeed
            return AirspeedRatio(1.0, SEA_LEVEL, "not in the log")
        return AirspeedRatio(logged["ratio"], logged["source"], logged["detail"])


class _Recorded:
    """The replay's planner: the recorded outcome where it depended on wall time, else plan_scenario."""

    def __init__(self, link: ReplayLink, out: LiveReplay):
        self.link, self.out = link, out
        self.scenario: dict | None = None
        self.plan: dict | None = None
        self.failure: str | None = None

    def __call__(self, scn: dict) -> Plan:
        if self.failure is not None:
            raise GcsError(self.failure)  # taken from the log (e.g. a planning timeout)
        # for the limits the logged plan was made for (none in logs from before the loop planned for them)
        limits = None if self.plan is None or self.plan.get("limits") is None else VehicleLimits.model_validate(
            self.plan["limits"])
        plan = plan_scenario(parse_scenario(scn), limits=limits)
        self.out.plans += 1
        if self.scenario is not None and parse_scenario(scn).model_dump() != parse_scenario(self.scenario).model_dump():
            self.out.differences.append(f"plan {self.out.plans}: the scenario differs from the logged one")
        got = plan.model_dump(mode="json")
        for name in PLAN_FIELDS:
            if self.plan is not None and got.get(name) != self.plan.get(name):
                self.out.differences.append(f"plan {self.out.plans}: {name} differs from the logged plan")
        self.link.t = self.link.upload_record["t_planned"]
        return plan


def replay_live(path: str | Path) -> LiveReplay:
    records = [(topic, obj) for topic, _, obj in iter_messages(path, TOPICS)]
    starts = [obj for topic, obj in records if topic == "/live/status" and obj.get("phase") == "started"]
    if not starts or "options" not in starts[0]:
        raise LogError(f"{path} has no live session start (options and airspaces)")
    out = LiveReplay()
    link = ReplayLink()
    planner = _Recorded(link, out)
    loop = InterceptLoop(link, None, starts[0].get("airspaces") or [], options_from_record(starts[0]["options"]),
                         planner=planner)
    for i, (topic, obj) in enumerate(records):
        if topic == "/vehicle/state":
            link._state = _state(obj)
            link.t = obj["t"]
        elif topic == "/target/observation":
            out.observations += 1
            obs = Observation(**{k: obj[k] for k in ("time", "lat", "lon", "alt_m", "heading_deg", "speed_mps",
                                                     "sigma_m") if k in obj})
            accepted, dropped = loop.gate.accepted, dict(loop.gate.dropped)
            link.pending.append((obj["t"], obs))
            loop.take(obj["t"])
            why = None if loop.gate.accepted > accepted else next(
                k for k, n in loop.gate.dropped.items() if n > dropped[k])
            if why != obj.get("dropped"):
                out.differences.append(f"observation at {obj['t']}: gate says {why}, the log {obj.get('dropped')}")
        elif topic == "/live/decision" and obj["action"] != "stop" and "planning failed" not in obj["reason"]:
            out.decisions += 1
            action, reason = loop.check(obj["t"])
            if (action, reason) != (obj["action"], obj["reason"]):
                out.differences.append(f"decision at {obj['t']}: {action} ({reason}); logged {obj['action']} "
                                       f"({obj['reason']})")
            if action == "replan" and obj["action"] == "replan":
                _prepare(planner, link, records, i)
                if planner.failure is None and link.upload_record is None:
                    out.differences.append(f"decision at {obj['t']}: a re-plan with no logged upload")
                    continue
                if not loop.replan(obj["t"], reason) and planner.failure is None:
                    out.differences.append(f"decision at {obj['t']}: planning failed on replay, not in the log")
    return out


def _prepare(planner: _Recorded, link: ReplayLink, records: list[tuple[str, Any]], i: int) -> None:
    """Find what the re-plan at records[i] led to in the log: its scenario, plan and upload, or its failure."""
    planner.scenario = planner.plan = planner.failure = link.upload_record = None
    for topic, obj in records[i + 1:]:
        if topic == "/scenario" and planner.scenario is None:
            planner.scenario = obj
        elif topic == "/plan" and planner.plan is None:
            planner.plan = obj
        elif topic == "/live/upload":
            link.upload_record = obj
            return
        elif topic == "/live/decision":
            if "planning failed" in obj["reason"]:
                planner.failure = obj["reason"].split("planning failed: ", 1)[1]
            return


def _state(obj: dict) -> VehicleState:
    return VehicleState(t=obj["t"], lat=obj["lat"], lon=obj["lon"], alt_m=obj["alt_m"], home_amsl_m=obj["home_amsl_m"],
                        ve=obj["ve_mps"], vn=obj["vn_mps"], heading_deg=obj["heading_deg"],
                        armed=obj.get("armed", False), airspeed_mps=obj.get("airspeed_mps"),
                        wind_from_deg=obj.get("wind_from_deg"), wind_mps=obj.get("wind_mps"))
