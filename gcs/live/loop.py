"""The live interception loop: observe, estimate, plan, upload, activate, watch, re-plan.

    loop = InterceptLoop(link, source, airspaces, LoopOptions(...), recorder=...)
    outcome = loop.run()           # "intercept", "aborted" or "timeout"

Time is the loop's clock: the vehicle's boot time from GLOBAL_POSITION_INT (simulated
time on a sped-up mock), so plans, latencies and thresholds are in the vehicle's seconds
whatever the speed-up. Inputs come through `link` (vehicle state, ADS-B, uploads) and
`source` (observations), so a recorded session can drive the same decisions.

Each plan starts where the vehicle *will be* when the new mission is active: its current
position moved along the path it is flying (the active plan's, else a straight line) by
the measured plan + upload + activation time, against the target's predicted state at
that time. The first mission is started (AUTO, arm, MISSION_START); later ones are
uploaded while the vehicle flies AUTO and started with the MISSION_SET_CURRENT message at
the new path's first item (see docs/live.md for why not the command).

Re-plan policy, checked at every accepted observation: the predicted intercept drift is
the distance between the target's predicted position at the vehicle's predicted arrival
at the intercept point (from its progress along the path) and that point. Re-plan when
it exceeds the bar on `confirm` checks in a row, or when the estimate has sharpened
(position sigma at the intercept halved, from above the threshold). Far from the intercept
the bar is max(`threshold_m` (default R_min / 4), 2 sigma of the prediction); over the last
`late_s` before the cutoff it shrinks linearly to max(`final_threshold_m` (default
R_min / 10), 1 sigma): a drift left standing then is the miss. Never within
`min_interval_s` of the last activation, except once, the last re-plan, when waiting out
the interval would pass the cutoff; never when the intercept is nearer than `cutoff_s`
plus twice the latency; never with a plan that failed verification. Every check is
recorded with its reason.

The planned speed is true airspeed (the vehicle's EAS times the EAS2TAS ratio the link
measures, `Link.air`), commanded as EAS by the mission builder with the same ratio. An
abort leaves the vehicle loitering clear of every airspace (circles and polygons) or in RTL (`leave`, abort.py).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.errors import GcsError, VerificationError
from gcs.live.abort import ACTIONS, Geometry, clear_loiter, loiter_mission, rtl_blocked
from gcs.live.estimate import FilterOptions, Predicted, TargetEstimate
from gcs.live.observations import Gate, Observation
from gcs.live.path import PlanPath, extrapolate_straight, ground_distance
from gcs.mavlink.airdata import AirspeedRatio
from gcs.mavlink.mission import Mission, build_mission, plan_fence
from gcs.mavlink.profiles import get_profile, upload_limits
from gcs.plan import Plan
from gcs.planning.planner import plan_scenario
from gcs.scenario import default_margin, parse_scenario
from gcs.session import records as rec_models
from gcs.session.log import location_fix
from gcs.vehicle import AIRFRAME_OPTIONS, airframe_of, turn_limits


WIND_MIN_MPS = 0.5  # a reported wind below this is planned as still air
LOITERS = (mavlink.MAV_CMD_NAV_LOITER_TURNS, mavlink.MAV_CMD_NAV_LOITER_TIME, mavlink.MAV_CMD_NAV_LOITER_TO_ALT)


@dataclass
class VehicleState:
    t: float
    lat: float
    lon: float
    alt_m: float  # above home
    home_amsl_m: float
    ve: float
    vn: float
    heading_deg: float
    armed: bool = False
    airspeed_mps: float | None = None
    wind_from_deg: float | None = None
    wind_mps: float | None = None

    @property
    def groundspeed(self) -> float:
        return math.hypot(self.ve, self.vn)

    @property
    def course_deg(self) -> float:
        return math.degrees(math.atan2(self.ve, self.vn)) % 360.0 if self.groundspeed > 0.5 else self.heading_deg


class Link(Protocol):
    """The vehicle as the loop sees it."""

    def poll(self, duration_s: float) -> None: ...  # receive for a while (feeds state and ADS-B)
    def now(self) -> float | None: ...  # the loop clock, None before the first telemetry
    def state(self) -> VehicleState | None: ...
    def observations(self) -> list[tuple[float, Observation]]: ...  # (receipt time, fix) since last call
    def upload(self, mission: Mission, fence: list | None) -> None: ...
    def activate(self, mission: Mission, first: bool, first_seq: int) -> None: ...
    def reached(self) -> list[int]: ...  # MISSION_ITEM_REACHED seqs since the last upload
    def air(self, alt_rel_m: float) -> AirspeedRatio: ...  # EAS2TAS at that height above home
    def home(self) -> tuple[float, float] | None: ...  # the vehicle's home (HOME_POSITION), if known
    def rtl(self) -> None: ...  # RTL mode


class Source(Protocol):
    def due(self, now: float) -> list[Observation]: ...


@dataclass
class LoopOptions:
    min_turn_radius_m: float = 100.0
    speed_mps: float | None = None  # planned true airspeed; default: the vehicle's, measured at the start
    threshold_m: float | None = None  # default R_min / 4
    final_threshold_m: float | None = None  # the bar at the cutoff; default R_min / 10
    late_s: float = 60.0  # the bar shrinks over this long before the cutoff (0: never)
    nominal_sigma: bool = True  # judge drift by the unboosted prediction's sigma (estimate.predict)
    confirm: int = 2
    min_interval_s: float = 8.0
    cutoff_s: float = 6.0
    initial_latency_s: float = 2.0
    timeout_s: float = 900.0
    time_budget_s: float = 2.0
    safety_margin_m: float | None = None
    exit_leg_m: float | None = None
    fence: bool = True
    mode: str = "avoid"
    profile: str = "ardupilot-plane"
    lim_bank_deg: float = 0.0
    # The airframe's turn (docs/mavlink.md "Turn deficit"); None: a coordinated turn, ArduPlane's
    # NAVL1_PERIOD, no roll limit checked.
    turn_gain: float | None = None
    l1_period_s: float | None = None
    roll_limit_deg: float | None = None
    arc_mode: str = "loiter"
    filter: FilterOptions = field(default_factory=FilterOptions)
    max_target_speed_mps: float = 150.0
    stale_s: float = 30.0
    wind: bool = True  # plan in the wind the vehicle reports (WIND), when it reports one
    abort: str = "loiter"  # or "rtl" (gcs/live/abort.py)
    loiter_radius_m: float | None = None  # the abort loiter's radius; default R_min


@dataclass
class Active:
    """The mission the vehicle flies and what it was planned on."""

    plan: Plan
    mission: Mission
    path: PlanPath
    t_active: float
    s: float = 0.0  # the vehicle's last located progress along the path, metres
    sigma_m: float = 0.0  # target position sigma at the planned intercept, when planned
    last: bool = False  # planned inside the minimum interval, as the last re-plan before the cutoff


@dataclass
class Status:
    phase: str = "waiting"
    replans: int = 0
    drift_m: float | None = None
    time_to_intercept_s: float | None = None
    reason: str | None = None
    latencies: list[float] = field(default_factory=list)


class InterceptLoop:
    def __init__(self, link: Link, source: Source | None, airspaces: list[dict], options: LoopOptions | None = None,
                 *, recorder: Any = None, planner: Callable[[dict], Plan] | None = None,
                 on_status: Callable[[Status, "InterceptLoop"], None] | None = None,
                 abort: Callable[[], bool | str] | None = None):
        self.link, self.source, self.airspaces = link, source, list(airspaces)
        self.opt = options or LoopOptions()
        self.rec = recorder
        self.planner = planner or self._plan
        self.on_status = on_status
        self.abort = abort or (lambda: False)
        self.gate = Gate(self.opt.max_target_speed_mps, self.opt.stale_s)
        self.estimate: TargetEstimate | None = None
        self.active: Active | None = None
        self.status = Status()
        self.latency_s = self.opt.initial_latency_s
        self.threshold_m = self.opt.threshold_m or self.opt.min_turn_radius_m / 4.0
        final = self.opt.final_threshold_m or self.opt.min_turn_radius_m / 10.0
        self.final_m = min(final, self.threshold_m)  # an infinite threshold stays infinite only far out
        self._over = 0
        self._last_call = False
        self._failed_t: float | None = None  # when planning last failed
        self._trigger_t: float | None = None
        self._speed = self.opt.speed_mps
        self.fence_report: list[str] = []  # the first upload's fence: zones simplified or left out
        self._home_amsl_m: float = 0.0
        self._air: AirspeedRatio | None = None

    # --- inputs -------------------------------------------------------------------------
    def take(self, now: float) -> bool:
        """Feed every new observation through the gate into the estimate; True if one was used."""
        fresh = [(t, o, "adsb") for t, o in self.link.observations()]
        if self.source is not None:
            fresh += [(now, o, "track") for o in self.source.due(now)]
        used = False
        for t, obs, kind in fresh:
            why = self.gate.check(obs, now=t)
            self._write("/target/observation", _obs_record(t, obs, kind, why))
            if why is not None:
                continue
            if self.estimate is None:
                self.estimate = TargetEstimate(obs, self.opt.filter)
            else:
                self.estimate.update(obs)
            self._write("/target/fix", _fix(obs.lat, obs.lon, obs.alt_m or 0.0, "target"))
            self._write_estimate(self.estimate.predict(self.estimate.t))
            used = True
            self._trigger_t = t
        return used

    # --- the decision ----------------------------------------------------------------------
    def check(self, now: float) -> tuple[str, str]:
        """("replan" | "skip" | "hold", reason) for the current estimate and vehicle."""
        state = self.link.state()
        if self.estimate is None or state is None:
            return "hold", "waiting for the target and the vehicle"
        if self.active is None:
            return self._decided(now, "replan", "first plan", {})
        a = self.active
        a.s, off = a.path.locate(state.lat, state.lon, near_s=a.s)
        # Off its path by more than half a turn radius the vehicle is not flying the mission as
        # planned (ArduPlane may fly a loiter's circle once more before it exits): its progress
        # says nothing about its arrival, so the cutoff below does not hold it to that mission.
        lost = off > self.opt.min_turn_radius_m / 2
        tti = a.path.time_to_intercept(a.s)
        t_arrive = now + tti
        # The drift is judged against the estimate's nominal sigma: while a manoeuvre boosts the
        # filter's process noise its long-range prediction balloons, and a bar of that size
        # would hold the old mission through the very turn that made it wrong.
        pred = self.estimate.predict(t_arrive, nominal=self.opt.nominal_sigma)
        drift = ground_distance(pred.lat, pred.lon, *_intercept_latlon(a.plan))
        sigma = pred.position_sigma_m
        self.status.drift_m, self.status.time_to_intercept_s = drift, tti
        t_cut = self.opt.cutoff_s + 2 * self.latency_s
        bar = self.bar(tti - t_cut, sigma)
        extra = {"drift_m": round(drift, 2), "time_to_intercept_s": round(tti, 2), "sigma_m": round(sigma, 2),
                 "bar_m": round(bar, 2) if math.isfinite(bar) else None}
        if tti < t_cut and not lost:
            return self._decided(now, "skip" if drift > bar else "hold",
                                 f"intercept in {tti:.1f} s: too close to replace the mission", extra)
        why = None
        self._over = self._over + 1 if drift > bar else 0
        if self._over >= self.opt.confirm:
            why = f"predicted intercept drifted {drift:.1f} m (threshold {bar:.1f} m)"
            if lost:
                why = f"off its path by {off:.0f} m; {why}"
        elif a.sigma_m > self.threshold_m and sigma < a.sigma_m / 2:
            why = f"estimate sharpened: sigma at intercept {sigma:.1f} m, was {a.sigma_m:.1f} m"
        if why is None:
            return self._decided(now, "hold", f"on course (drift {drift:.1f} m within {bar:.1f} m)"
                                 if drift <= bar else f"drift {drift:.1f} m, waiting for confirmation", extra)
        since = now - a.t_active
        if self._failed_t is not None and now - self._failed_t < self.opt.min_interval_s:
            # A planner out of time is out of time again a second later (and every try costs the
            # wall time it took): the mission stays until the interval has passed.
            return self._decided(now, "skip", f"{why}; planning failed {now - self._failed_t:.1f} s ago "
                                 f"(minimum {self.opt.min_interval_s:g} s)", extra)
        if since < self.opt.min_interval_s:
            # Waiting out the interval would pass the cutoff: this drift would be the miss. One
            # re-plan inside the interval corrects it; its mission is not replaced the same way.
            if self.opt.late_s > 0 and not a.last and tti - (self.opt.min_interval_s - since) < t_cut \
                    and why.startswith("predicted"):
                self._last_call = True
                return self._decided(now, "replan", f"{why}; the last re-plan before the cutoff "
                                     f"(last mission active {since:.1f} s ago)", extra)
            return self._decided(now, "skip", f"{why}; last mission active {since:.1f} s ago "
                                 f"(minimum {self.opt.min_interval_s:g} s)", extra)
        return self._decided(now, "replan", why, extra)

    def bar(self, to_cutoff_s: float, sigma: float) -> float:
        """The drift that calls for a re-plan, `to_cutoff_s` before the cutoff, with the prediction's
        sigma: far out the threshold or twice the sigma (drift within it is noise, and re-planning
        on it only shakes the path); over the last `late_s` it shrinks to the final threshold or
        one sigma, since a drift not corrected before the cutoff is the miss."""
        late = 0.0 if self.opt.late_s <= 0 else min(1.0, max(0.0, 1.0 - to_cutoff_s / self.opt.late_s))
        if not math.isfinite(self.threshold_m):
            return math.inf
        threshold = self.threshold_m + (self.final_m - self.threshold_m) * late
        return max(threshold, (2.0 - late) * sigma)

    def _decided(self, now, action, reason, extra) -> tuple[str, str]:
        self._write("/live/decision", {"t": now, "action": action, "reason": reason, **extra})
        return action, reason

    # --- planning ------------------------------------------------------------------------
    def scenario(self, now: float, air: AirspeedRatio | None = None) -> tuple[dict, float, Predicted]:
        """The scenario for a mission active at now + latency: the vehicle and target predicted then."""
        state = self.link.state()
        lead = self.latency_s
        t_a = now + lead
        if self._speed is None:
            # VFR_HUD.airspeed is EAS; the plan is flown at true airspeed, EAS x EAS2TAS.
            air = air or self.link.air(max(0.0, state.alt_m))
            self._speed = round(state.airspeed_mps * air.ratio if state.airspeed_mps else state.groundspeed, 2)
        if not state.armed:
            lat, lon, hdg = state.lat, state.lon, state.course_deg  # held until started
        elif self.active is not None and (here := self.active.path.locate(
                state.lat, state.lon, near_s=self.active.s))[1] <= self.opt.min_turn_radius_m / 2:
            lat, lon, hdg = self.active.path.at(here[0] + state.groundspeed * lead)
        else:  # before the first plan, or off the path it was given: along its own course
            lat, lon = extrapolate_straight(state.lat, state.lon, state.course_deg, state.groundspeed, lead)
            hdg = state.course_deg
        tgt = self.estimate.predict(t_a)
        scn = {"frame": "wgs84", "mode": self.opt.mode, "time_budget_s": self.opt.time_budget_s,
               "pursuer": {"lat": lat, "lon": lon, "alt_m": max(0.0, float(round(state.alt_m))), "heading_deg": hdg,
                           "speed_mps": self._speed, "min_turn_radius_m": self.opt.min_turn_radius_m},
               "target": {"lat": tgt.lat, "lon": tgt.lon, "heading_deg": tgt.heading_deg,
                          "speed_mps": min(tgt.speed_mps, 1000.0)},
               "airspaces": self.airspaces}
        if self.opt.wind and state.wind_mps is not None and state.wind_mps >= WIND_MIN_MPS:
            # The vehicle's own estimate (WIND): the planner times every segment through it,
            # and the pursuer's speed and heading are then air-relative (docs/planner.md "Wind").
            scn["wind"] = {"speed_mps": round(state.wind_mps, 2), "from_deg": round(state.wind_from_deg % 360.0, 1)}
        for key in ("safety_margin_m", "exit_leg_m"):
            if getattr(self.opt, key) is not None:
                scn[key] = getattr(self.opt, key)
        return scn, t_a, tgt

    def airframe(self) -> dict[str, float]:
        """The airframe options set, by build_mission's names."""
        return airframe_of(self.opt)

    def _plan(self, scn: dict) -> Plan:
        """Planned for the vehicle's limits at its home elevation and measured airspeed ratio, as
        the mission is built (`replan`): every arc, the wind's enlarged turns included, a stored loiter."""
        parsed = parse_scenario(scn)
        turn = turn_limits(self.airframe(), parsed)  # with the planned true airspeed: the loiter widening
        limits = upload_limits(self.opt.profile, parsed.altitude_m(), lim_bank_deg=self.opt.lim_bank_deg,
                               home_amsl_m=self._home_amsl_m, eas2tas=self._air.ratio if self._air else None, **turn)
        plan = plan_scenario(parsed, limits=limits)
        return plan.model_copy(update={"notes": list(plan.notes or []) + [limits.note()]})

    def replan(self, now: float, reason: str) -> bool:
        """Plan, upload and activate; False (recorded) if planning failed and the mission stays."""
        state = self.link.state()
        air = self.link.air(max(0.0, state.alt_m))
        scn, t_a, _ = self.scenario(now, air)
        self._home_amsl_m, self._air = state.home_amsl_m, air  # what _plan plans the limits for
        t0 = now
        try:
            plan = self.planner(scn)
            if not plan.ok or plan.verification is None or not plan.verification.ok:
                raise VerificationError(f"the plan is not verified clear ({plan.status})")
        except GcsError as err:
            self._last_call, self._failed_t = False, now
            self._decided(now, "skip", f"{reason}; planning failed: {err.code}: {err.reason}", {})
            return False
        mission = build_mission(plan, arc_mode=self.opt.arc_mode, profile=self.opt.profile,
                                lim_bank_deg=self.opt.lim_bank_deg, home_amsl_m=state.home_amsl_m, eas2tas=air,
                                **self.airframe())
        if self.rec is not None:
            self.rec.plan(plan)
            self._write("/mission", rec_models.MissionRecord.of(mission))
        t_planned = self._now(t0)
        first = self.active is None
        fence = None
        if first and self.opt.fence and plan.airspaces:
            # the zones simplified or left out are said, as gcs upload says them
            fence = plan_fence(plan, get_profile(self.opt.profile).limits())
            self.fence_report = list(fence.report)
            self._write("/fence", rec_models.FenceRecord(items=fence.items))
        self.link.upload(mission, None if fence is None else fence.items)
        t_uploaded = self._now(t_planned)
        first_seq = 1 if first else self._first_item(mission, t_uploaded - t_a)
        self.link.activate(mission, first, first_seq)
        t_active = self._now(t_uploaded)
        measured = t_active - t0
        # The next plan leads by what this one took (the larger of the last two: a slow
        # host is slow again, and arriving early costs less than a start behind the vehicle).
        self.latency_s = max(measured, 0.5 * (self.latency_s + measured))
        latency = t_active - (self._trigger_t if self._trigger_t is not None else t0)
        self.status.latencies.append(latency)
        path = PlanPath(plan)
        pred = self.estimate.predict(t_a + plan.intercept.time_s, nominal=self.opt.nominal_sigma)
        self.active = Active(plan, mission, path, t_active, sigma_m=pred.position_sigma_m, last=self._last_call)
        self._over = 0
        self._last_call = False
        index = self.status.replans + (0 if first else 1)
        if not first:
            self.status.replans += 1
        self._write("/live/upload", {
            "t": t_active, "index": index, "reason": reason, "t_decided": t0, "t_planned": t_planned,
            "t_uploaded": t_uploaded, "plan_s": t_planned - t0,
            "upload_s": t_uploaded - t_planned, "activate_s": t_active - t_uploaded, "latency_s": latency,
            "assumed_latency_s": t_a - t0, "first_seq": first_seq, "intercept_seq": mission.intercept_seq,
            "intercept_lat": plan.intercept.lat, "intercept_lon": plan.intercept.lon,
            "intercept_t": t_a + plan.intercept.time_s, "eas2tas": air.to_dict(),
            "fence_report": fence.report if fence is not None and fence.report else None})
        return True

    def _first_item(self, mission: Mission, late_s: float) -> int:
        """The item to start a replacing mission at, `late_s` after its plan's start (negative: early).

        ArduPlane leaves a loiter only when heading for the next waypoint: a vehicle already past
        the end of a short first arc when the mission becomes active would fly the whole circle
        again. So a leading loiter that ends within one latency of where the vehicle is expected
        is skipped: the vehicle flies its chord, straight to the next item (the speed is the last
        mission's, set by the same DO_CHANGE_SPEED)."""
        for k, item in enumerate(mission.items[2:]):
            if item.command not in LOITERS or (item.eta_s or 0.0) > late_s + self.latency_s:
                return 1 if k == 0 else item.seq
        return 1

    def _now(self, fallback: float) -> float:
        t = self.link.now()
        return fallback if t is None else t

    # --- the loop ------------------------------------------------------------------------
    def run(self, poll_s: float = 0.05) -> str:
        """Until intercept, abort or timeout; the outcome. LinkError if the vehicle goes quiet."""
        t_start = written = None
        self._write("/live/status", {"t": 0.0, "phase": "started", "reason": "connected",
                                     "options": options_record(self.opt), "airspaces": self.airspaces})
        self._status("started", "connected")
        while True:
            self.link.poll(poll_s)
            now = self.link.now()
            if now is None:
                continue
            t_start = now if t_start is None else t_start
            state = self.link.state()
            if state is not None and state.t != written:
                written = state.t
                self._write("/vehicle/state", _state_record(state))
            asked = self.abort()
            if asked:
                action = asked if isinstance(asked, str) else self.opt.abort
                try:
                    how = self.leave(action)
                except GcsError as err:
                    how = f"{action} failed ({err.code}: {err.reason}); the mission stays"
                return self._finish(now, "aborted", f"abort requested: {how}")
            if self.active is not None and self.active.mission.intercept_seq in self.link.reached():
                return self._finish(now, "intercept", "the vehicle reached the intercept point")
            if now - t_start > self.opt.timeout_s:
                return self._finish(now, "timeout", f"no intercept within {self.opt.timeout_s:g} s")
            if not self.take(now) and self.active is not None:
                continue
            action, reason = self.check(now)
            if action == "replan":
                self.replan(now, reason)
            self._status("flying" if self.active else "waiting", reason)

    def leave(self, action: str) -> str:
        """Put the vehicle clear on an abort: a loiter clear of every airspace, or RTL when its way
        home is clear (gcs/live/abort.py); what was done."""
        if action not in ACTIONS:
            raise ValueError(f"abort action {action!r} is not one of {', '.join(ACTIONS)}")
        state = self.link.state()
        if self.active is None or state is None or not state.armed:
            return "the vehicle was not started, nothing to leave"
        plan, mission = self.active.plan, self.active.mission
        radius = self.opt.loiter_radius_m or self.opt.min_turn_radius_m
        margin = self.opt.safety_margin_m if self.opt.safety_margin_m is not None else \
            default_margin(self.opt.min_turn_radius_m)
        # A turn at R_min through the air is up to ((Va + W) / Va)^2 wider over the ground (the
        # planner's rule, docs/planner.md "Wind").
        va, w = plan.pursuer.speed_mps, (state.wind_mps or 0.0) if self.opt.wind else 0.0
        r_turn = self.opt.min_turn_radius_m * ((va + w) / va) ** 2 if va > w else self.opt.min_turn_radius_m
        g = Geometry(state.lat, state.lon, state.course_deg, self.airspaces, r_turn, margin)
        refused = ""
        if action == "rtl":
            home = self.link.home()
            why = "the vehicle's home is not known" if home is None else rtl_blocked(g, *home, radius)
            if why is None:
                self.link.rtl()
                return "RTL (the way home and the loiter there are clear)"
            refused = f"RTL refused: {why}; "
        where = clear_loiter(g, radius)
        if where is None:
            return refused + ("no clear loiter near the vehicle: the mission stays (it ends in the planner's "
                              "clear loiter)")
        # ArduPlane flies a loiter radius scaled with altitude (EAS2TAS^2 unless NAVL1_LIM_BANK):
        # commanded so that the circle flown is the one checked, as the mission builder does.
        alt = float(plan.pursuer.alt_m)
        turn = {k: v for k, v in self.airframe().items() if k != "roll_limit_deg"}
        prof = get_profile(self.opt.profile, lim_bank_deg=self.opt.lim_bank_deg, home_amsl_m=state.home_amsl_m,
                           eas2tas=mission.eas2tas.ratio if mission.eas2tas else None, **turn)
        scale = prof.flown_radius(radius, alt, mission.airspeed_mps or va) / radius
        leave = loiter_mission(mission.items[0], where, alt, max(1.0, float(round(radius / scale))), radius,
                               self.opt.profile)
        self._write("/mission", rec_models.MissionRecord.of(leave))
        self.link.upload(leave, None)
        self.link.activate(leave, False, 1)
        return refused + leave.report[0].removeprefix("abort: ")

    def _finish(self, now: float, phase: str, reason: str) -> str:
        self._decided(now, "stop", reason, {})
        self.status.phase, self.status.reason = phase, reason
        self._write("/live/status", {"t": now, "phase": phase, "reason": reason, "replans": self.status.replans,
                                     "observations": self.gate.counts()})
        if self.on_status:
            self.on_status(self.status, self)
        return phase

    def _status(self, phase: str, reason: str) -> None:
        self.status.phase, self.status.reason = phase, reason
        if self.on_status:
            self.on_status(self.status, self)

    # --- records ------------------------------------------------------------------------------
    def _write(self, topic: str, record: Any) -> None:
        if self.rec is not None:
            self.rec.write(topic, _typed(topic, record))

    def _write_estimate(self, p: Predicted) -> None:
        if self.rec is None:
            return
        self._write("/target/estimate", {
            "t": p.t, "lat": p.lat, "lon": p.lon, "heading_deg": p.heading_deg, "speed_mps": p.speed_mps,
            "state": [float(v) for v in p.x], "covariance": [float(v) for v in p.P.ravel()],
            "nis": self.estimate.nis, "manoeuvring": self.estimate.manoeuvring(p.t)})


def options_record(opt: LoopOptions) -> dict:
    """The options as JSON (a non-finite number as its text: "inf" disables re-planning; the airframe's
    options only when set, as older logs have none)."""
    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        return str(v) if isinstance(v, float) and not math.isfinite(v) else v
    return clean({k: v for k, v in asdict(opt).items() if not (k in AIRFRAME_OPTIONS and v is None)})


def options_from_record(d: dict) -> LoopOptions:
    def num(v):
        return float(v) if v in ("inf", "-inf", "nan") else v
    d = {k: num(v) for k, v in d.items()}
    d.setdefault("wind", False)  # a log from before the loop planned in wind
    d.setdefault("late_s", 0.0)  # a log from before the bar shrank toward the cutoff ...
    d.setdefault("nominal_sigma", False)  # ... and was judged by the unboosted sigma
    return LoopOptions(**{**d, "filter": FilterOptions(**{k: num(v) for k, v in d["filter"].items()})})


def _intercept_latlon(plan: Plan) -> tuple[float, float]:
    return plan.intercept.lat, plan.intercept.lon


def _obs_record(t: float, obs: Observation, kind: str, dropped: str | None) -> dict:
    return {"t": t, "source": kind, **obs.model_dump(exclude_none=True), "dropped": dropped}


def _state_record(s: VehicleState) -> dict:
    return {"t": s.t, "lat": s.lat, "lon": s.lon, "alt_m": s.alt_m, "home_amsl_m": s.home_amsl_m, "ve_mps": s.ve, "vn_mps": s.vn,
            "heading_deg": s.heading_deg, "airspeed_mps": s.airspeed_mps, "wind_from_deg": s.wind_from_deg,
            "wind_mps": s.wind_mps, "armed": s.armed}


def _fix(lat: float, lon: float, alt: float, frame_id: str):
    return location_fix(time.time_ns(), lat, lon, alt, frame_id)


def _typed(topic: str, record: Any):
    r = rec_models
    models = {"/target/observation": r.TargetObservationRecord, "/target/estimate": r.TargetEstimateRecord,
              "/vehicle/state": r.VehicleStateRecord, "/live/decision": r.DecisionRecord,
              "/live/upload": r.LiveUploadRecord, "/live/status": r.LiveStatusRecord}
    if isinstance(record, dict) and topic in models:
        return models[topic].model_validate({k: v for k, v in record.items() if v is not None})
    return record
