"""One vehicle session: a mission (and fence) built once, one connection, and everything done on it.

    session = VehicleSession.for_plan(plan, fence=True)      # the fence is built; the mission waits
    with session.connect("udpout:127.0.0.1:14550"):          # the one Vehicle; the mission is built
        result = session.run(verify=True, start=True)         # upload, verify, start
        session.track(session.mission.intercept_seq, 60.0)    # telemetry, same socket

The mission's commanded airspeed depends on the vehicle's EAS2TAS (gcs/mavlink/airdata.py),
so a session made `for_plan` builds its mission once, on connecting: after the HEARTBEAT
it asks for HOME_POSITION and the air-data streams for up to `air_window_s` and builds
with the measured ratio (or ISA at the vehicle's home). Reading `session.mission` before
connecting builds it from the options alone (`home_amsl_m`, else sea level assumed).

The `gcs upload` command, the HTTP upload route (through gcs/session/recorder.py), the
demo and `gcs replay --resend` all upload this way: a second connection would be a
second MAVLink peer (its own source port) that the vehicle answers separately.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import partial
from typing import Any, Callable

from gcs.errors import LinkError
from gcs.mavlink import airdata
from gcs.mavlink import transfer as tr
from gcs.mavlink.link import CONNECT_TIMEOUT_S, GCS_COMPONENT, GCS_SYSTEM, OnMessage, Progress, TransferResult, Vehicle
from gcs.mavlink.items import FENCE, MISSION, MissionItem
from gcs.mavlink.mission import Fence, Mission, build_mission, plan_fence
from gcs.mavlink.profiles import get_profile
from gcs.plan import Plan

AIR_WINDOW_S = 3.0  # at 10 Hz, 20 steady samples (2 s) and the replies' latency


@dataclass
class UploadResult:
    items_acked: int
    retries: int
    duration_s: float
    verified: bool | None
    mission: Mission
    fence_items: list[MissionItem] = field(default_factory=list)
    started: bool = False
    report: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"items_acked": self.items_acked, "retries": self.retries,
                "duration_s": round(self.duration_s, 3), "verified": self.verified,
                "mission": self.mission.to_dict(), "fence_items": [i.to_dict() for i in self.fence_items],
                "started": self.started, "report": list(self.report)}


class VehicleSession:
    """A built mission and fence, and (once `connect`ed) the one Vehicle they go to.

    `on_message` (direction, pymavlink message) sees every message both ways and
    `progress` (stage, done, total) every step; both may be changed between steps.
    """

    def __init__(self, mission: Mission | None, fence: list[MissionItem] | Fence | None = None, *,
                 on_message: OnMessage | None = None, progress: Progress | None = None,
                 build: Callable[..., Mission] | None = None, alt_rel_m: float = 0.0,
                 home_amsl_m: float | None = None, profile: str = "ardupilot-plane"):
        if mission is None and build is None:
            raise ValueError("a session needs a mission or a way to build one")
        self._mission = mission
        self._profile = mission.profile if mission is not None else profile
        self._build = build  # build(**options) -> Mission, called once
        self._alt_rel_m = alt_rel_m
        self._home_amsl_m = home_amsl_m
        # A built Fence brings its report (the zones it left out) into the session's.
        self.built_fence = fence if isinstance(fence, Fence) else None
        self.fence = list(fence.items if isinstance(fence, Fence) else fence or [])
        self.on_message = on_message
        self.progress = progress
        self.vehicle: Vehicle | None = None
        self.report = (list(mission.report) if mission is not None else []) + \
            (list(self.built_fence.report) if self.built_fence is not None else [])
        self.results: list[TransferResult] = []
        # The wind a plan was made for: true airspeed is measured against it (airdata), so the
        # commanded EAS flies the planned airspeed in the wind the plan assumes.
        self._plan_wind: tuple[float, float] | None = None
        self.verified: bool | None = None
        self.started = False
        self._t0 = 0.0

    @classmethod
    def for_plan(cls, plan: Plan | dict, *, arc_mode: str = "loiter", fence: bool = False,
                 profile: str = "ardupilot-plane", on_message: OnMessage | None = None,
                 progress: Progress | None = None, **mission_options: Any) -> "VehicleSession":
        """A session for a plan: the fence is built now, the mission on connecting (module docstring),
        unless `eas2tas` is given among the mission options."""
        if isinstance(plan, dict):
            plan = Plan.model_validate(plan)
        build = partial(build_mission, plan, arc_mode=arc_mode, profile=profile, **mission_options)
        alt = float(plan.pursuer.alt_m) if plan.pursuer is not None else 0.0
        built = plan_fence(plan, get_profile(profile).limits(alt)) if fence else None
        if mission_options.get("eas2tas") is not None:
            mission = build()  # the ratio is given: nothing to learn from the vehicle
            return cls(mission, built, on_message=on_message, progress=progress)
        session = cls(None, built, on_message=on_message, progress=progress, build=build, alt_rel_m=alt,
                      home_amsl_m=mission_options.get("home_amsl_m"), profile=profile)
        if plan.wind is not None:
            session._plan_wind = (plan.wind.speed_mps, plan.wind.from_deg)
        session._build_from_options_check()
        return session

    # --- the mission ----------------------------------------------------------------------
    @property
    def mission(self) -> Mission:
        """The mission, built now if it has not been (from the options: no vehicle has been asked)."""
        if self._mission is None:
            self._finish_build(self._build(home_amsl_m=self._home_amsl_m))
        return self._mission

    def _build_from_options_check(self) -> None:
        # A plan the builder refuses (tiny radii, too many items) is refused before any
        # vehicle is contacted, with the builder's own error; the items uploaded are built
        # once, on connecting. (Refusals do not depend on the ratio: radii of a metre or less
        # and item counts do not change with a few per cent of loiter scaling.)
        self._build(home_amsl_m=self._home_amsl_m)

    def _finish_build(self, mission: Mission) -> None:
        self._mission = mission
        self.report = list(mission.report) + self.report

    def _build_with_link(self, window_s: float) -> None:
        seen = self._vehicle().air_data(window_s, wind=self._plan_wind)
        air, home = airdata.resolve(self._alt_rel_m, measured=seen.measured,
                                    home_position_amsl_m=seen.home_amsl_m, home_amsl_m=self._home_amsl_m)
        if seen.home_amsl_m is not None and self._home_amsl_m is not None \
                and abs(seen.home_amsl_m - self._home_amsl_m) > 5.0:
            self.report.append(f"home elevation: the vehicle's HOME_POSITION says {seen.home_amsl_m:.0f} m, "
                               f"--home-amsl {self._home_amsl_m:.0f} m; the vehicle's is used")
        if seen.measured is not None and self._plan_wind is not None:
            self.report.append(f"airspeed ratio measured against the planned wind, {self._plan_wind[0]:.1f} m/s "
                               f"from {self._plan_wind[1]:.0f} deg, not the vehicle's WIND estimate")
        if seen.measured is None:
            self.report.append(f"airspeed ratio not measured on the link ({seen.samples} samples in "
                               f"{window_s:g} s, not {airdata.STEADY_SAMPLES} in a row in steady flight)")
        self._finish_build(self._build(home_amsl_m=home, eas2tas=air))

    # --- the connection -----------------------------------------------------------------
    def connect(self, url: str, *, timeout_s: float = 10.0, timing: tr.Timing | None = None,
                source_system: int = GCS_SYSTEM, source_component: int = GCS_COMPONENT,
                connect_timeout_s: float = CONNECT_TIMEOUT_S, deadline_s: float | None = None,
                label: str = "", air_window_s: float = AIR_WINDOW_S) -> "VehicleSession":
        """One Vehicle (see Vehicle.connect: `deadline_s` bounds everything but tracking).

        A mission not yet built is built now, from what the vehicle reports within
        `air_window_s` (0: from the options alone).
        """
        if self.vehicle is not None:
            raise LinkError("this session is already connected")
        self._t0 = time.monotonic()
        self._progress("connect", 0, 1)
        self.vehicle = Vehicle.connect(url, timeout_s=timeout_s, on_message=self._message, timing=timing,
                                       profile=self._profile, source_system=source_system,
                                       source_component=source_component, connect_timeout_s=connect_timeout_s,
                                       deadline_s=deadline_s, label=label)
        self._progress("connect", 1, 1)
        if self._mission is None:
            try:
                if air_window_s > 0:
                    self._build_with_link(air_window_s)
                else:
                    _ = self.mission
            except BaseException:
                self.close()
                raise
        return self

    def close(self) -> None:
        if self.vehicle is not None:
            self.vehicle.close()

    def __enter__(self) -> "VehicleSession":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _message(self, direction: str, msg: Any) -> None:
        if self.on_message:
            self.on_message(direction, msg)

    def _progress(self, stage: str, done: int, total: int) -> None:
        if self.progress:
            self.progress(stage, done, total)

    def _vehicle(self) -> Vehicle:
        if self.vehicle is None:
            raise LinkError("the session is not connected (call connect first)")
        return self.vehicle

    def _transfers(self) -> list[tuple[list[MissionItem], int]]:
        return [(self.mission.items, MISSION)] + ([(self.fence, FENCE)] if self.fence else [])

    # --- the steps ----------------------------------------------------------------------
    def upload(self) -> None:
        """Upload the mission, then the fence (if any)."""
        v = self._vehicle()
        for items, mt in self._transfers():
            r = v.upload(items, mt, self._progress)
            self.results.append(r)
            if r.confirmed_by_download:
                self.report.append(f"{tr.MISSION_TYPE_NAMES[mt]}: the final MISSION_ACK was lost; "
                                   "the read-back confirms the upload")

    def verify(self) -> bool:
        """Read everything back and compare item by item (TransferError on a difference)."""
        v = self._vehicle()
        for items, mt in self._transfers():
            self._progress(f"verify {tr.MISSION_TYPE_NAMES[mt]}", 0, len(items))
            v.verify(items, mt, self._progress)  # counts up to the vehicle's MISSION_COUNT
        self.verified = True
        return True

    def start(self) -> None:
        """AUTO, arm, MISSION_START."""
        self._vehicle().start()
        self.started = True

    def track(self, until_seq: int, timeout_s: float,
              on_position: Callable[[dict], None] | None = None) -> list[dict]:
        """Positions until the vehicle reports reaching item `until_seq`, or `timeout_s`."""
        return self._vehicle().track(until_seq, timeout_s, on_position)

    @property
    def reached(self) -> list[int]:
        return list(self.vehicle.reached) if self.vehicle else []

    def result(self) -> UploadResult:
        return UploadResult(items_acked=sum(r.items_acked for r in self.results),
                            retries=sum(r.retries for r in self.results),
                            duration_s=time.monotonic() - self._t0, verified=self.verified,
                            mission=self.mission, fence_items=self.fence, started=self.started,
                            report=list(self.report))

    def run(self, *, verify: bool = True, start: bool = False) -> UploadResult:
        """Upload, then optionally verify and start; the outcome so far."""
        self.upload()
        if verify:
            self.verify()
        if start:
            self.start()
        return self.result()
