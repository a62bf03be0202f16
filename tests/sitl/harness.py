"""Fly a gcs plan on ArduPlane SITL from a state the aircraft really reaches in flight.

The flight, all in simulated time:
  1. take off (home + NAV_TAKEOFF + a far waypoint along the runway heading, AUTO, arm) and
     wait until the aircraft is straight and level on the far leg;
  2. predict the state `lead_s` ahead on that leg, build the scenario from it, plan with gcs
     (the simulation slowed to SLOW_SPEEDUP meanwhile, so planning does not eat the lead);
  3. upload the plan's mission with gcs on its own link (SERIAL1), without starting it,
     its airspeed commanded with the ratio `FlightSetup.airspeed_ratio` names (below);
  4. send the MISSION_SET_CURRENT message (item 1) as the aircraft passes the predicted
     start point, and record the track through the intercept, the exit leg and part of the
     final loiter;
  5. score it (tests/sitl/score.py) with mission time 0 at the moment the aircraft passed
     the planned start point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.frame import GEOD
from gcs.mavlink.airdata import MEASURED, AirspeedRatio
from gcs.mavlink.link import Vehicle
from gcs.mavlink.profiles import get_profile
from gcs.mavlink.session import VehicleSession
from gcs.mavlink.items import MissionItem
from gcs.plan import Plan
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario

from .process import Sitl, SitlError
from .score import FlightReport, score

NAV_WAYPOINT, NAV_TAKEOFF = mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_TAKEOFF
FRAME_GLOBAL, FRAME_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
MAV_CMD_DO_SET_MODE, MAV_CMD_ARM = 176, 400
AUTO = 10
SLOW_SPEEDUP = 2.0  # while planning and uploading
FAR_LEG_M = 40_000.0
TAKEOFF_SIM_S = 150.0
SETTLE_S = 8.0  # straight and level this long before the start state is predicted
LEAD_S = 15.0  # the planned start lies this far (simulated seconds) ahead of the aircraft
SITL_AIRSPEED_MIN_MPS, SITL_AIRSPEED_MAX_MPS = 10.0, 30.0  # plane.parm AIRSPEED_MIN / AIRSPEED_MAX
LIM_BANK_DEG = 80.0  # NAVL1_LIM_BANK with the "commanded" ratio: no loiter radius scaling above ~11 m
RATIO_SAMPLE_S, RATIO_SETTLE_S, RATIO_ROUNDS = 10.0, 20.0, 2  # commanded_ratio
START_TRIES = 3  # a start point passed before the upload finished is predicted again
# The SITL airframe's turn (docs/mavlink.md "Turn deficit"): it reaches 0.73 of the lateral
# acceleration its bank implies, g tan(roll) (median over 1,700 samples of seven paper-case flights,
# VFR_HUD/ATTITUDE/GLOBAL_POSITION_INT at 10 Hz, 20-60 deg of bank, airspeed held within 1 m/s at
# 73-80 % throttle), so L1 flies every loiter wide: 150 m at 22 m/s by 6.5 m, 100 m at 28 m/s by
# 17 m. NAVL1_PERIOD and ROLL_LIMIT_DEG are plane.parm's.
SITL_TURN = {"turn_gain": 0.73, "l1_period_s": 15.0, "roll_limit_deg": 65.0}


@dataclass(frozen=True)
class Start:
    """The predicted start state: where the aircraft will be, and when (boot time)."""

    lat: float
    lon: float
    heading_deg: float  # course over ground at the start point
    ground_speed_mps: float
    alt_m: float
    boot_ms: float


@dataclass
class FlightSetup:
    speed_mps: float = 22.0  # AIRSPEED_CRUISE, and the plan's speed
    alt_m: float = 100.0
    arc_mode: str = "loiter"
    wind_mps: float = 0.0  # SIM_WIND_SPD (full strength from SIM_WIND_T_ALT, 60 m, up: fly higher)
    wind_from_deg: float = 0.0  # SIM_WIND_DIR
    plan_wind: bool = True  # plan in that wind; False: the same scenario planned as if in still air
    params: dict[str, float] = field(default_factory=dict)  # any further parameters
    loiter_turns_after: float = 1.0  # final-loiter circles recorded after the exit leg
    # The ratio k the mission's airspeed is commanded with (planned TAS / k):
    #  "commanded": measured by the harness on the settled far leg as true airspeed over the
    #     airspeed the aircraft was told to hold (AIRSPEED_CRUISE). This SITL's airspeed sensor
    #     model applies EAS2TAS twice (its README): TECS holds the commanded EAS on a reading
    #     VFR_HUD does not show, so the aircraft flies EAS x EAS2TAS^2 while TAS / VFR_HUD.airspeed
    #     gives EAS2TAS (+0.3 % at 100 m, 8 % at 1,600 m). On a real aircraft the two agree.
    #     With this ratio the harness also sets NAVL1_LIM_BANK (LIM_BANK_DEG) and tells gcs so:
    #     ArduPlane then flies loiter radii as commanded, since its radius scaling uses its own
    #     EAS2TAS, not the doubled one this k measures.
    #  "link": gcs measures TAS / VFR_HUD.airspeed itself on its link (the product's rule).
    airspeed_ratio: str = "commanded"
    # Plan for the vehicle's limits (as `gcs plan --profile ardupilot-plane`): circles on radii it
    # stores as loiters. In wind the enlarged turn radius then lands on one (planner._turn_radius).
    vehicle_limits: bool = False
    # Tell gcs the airframe's turn (SITL_TURN): loiters commanded tighter so they fly as planned,
    # turns past the roll limit refused. False: as before, every loiter flown wide.
    airframe: bool = True


@dataclass
class Flight:
    plan: Plan
    mission: object  # gcs.mavlink.mission.Mission
    start: Start
    track: list[dict]
    report: FlightReport
    texts: list[str]
    wind_estimate: tuple[float, float] | None = None  # the autopilot's WIND (from deg, m/s) when planning


def relative_scenario(start: Start, *, speed_mps: float, turn_radius_m: float,
                      target: tuple[float, float, float, float],
                      airspaces: list[tuple[float, float, float]] = (), **extra) -> dict:
    """A wgs84 scenario placed relative to the start state.

    target = (ahead m, right m, heading relative to the start course deg, speed m/s);
    airspaces = [(ahead m, right m, radius m)].
    """
    def place(ahead: float, right: float) -> tuple[float, float]:
        bearing = start.heading_deg + math.degrees(math.atan2(right, ahead))
        lon, lat, _ = GEOD.fwd(start.lon, start.lat, bearing, math.hypot(ahead, right))
        return float(lat), float(lon)

    tlat, tlon = place(target[0], target[1])
    out = {"frame": "wgs84", "mode": "avoid",
           "pursuer": {"lat": start.lat, "lon": start.lon, "alt_m": start.alt_m,
                       "heading_deg": start.heading_deg % 360.0, "speed_mps": speed_mps,
                       "min_turn_radius_m": turn_radius_m},
           "target": {"lat": tlat, "lon": tlon, "heading_deg": (start.heading_deg + target[2]) % 360.0,
                      "speed_mps": target[3]},
           "airspaces": [dict(zip(("lat", "lon"), place(a, r)), radius_m=rad) for a, r, rad in airspaces]}
    out.update(extra)
    return out


# --- gcs on its own link: every upload goes through here --------------------------------

def upload_items(url: str, items: list[MissionItem]) -> None:
    with Vehicle.connect(url, timeout_s=20.0) as v:
        v.upload(items)


def plan_for(scenario: dict, home_amsl_m: float, lim_bank_deg: float = 0.0, vehicle_limits: bool = True,
             time_budget_s: float | None = None, airframe: bool = False) -> Plan:
    """The scenario planned, for ArduPlane's limits at its altitude when `vehicle_limits`
    (`time_budget_s`: tests on a busy machine give more than the scenario's); `airframe`: SITL's
    (SITL_TURN), so circles land on radii whose widened flight is a stored loiter."""
    scn = parse_scenario(scenario)
    limits = None
    if vehicle_limits:
        turn = {k: SITL_TURN[k] for k in ("turn_gain", "l1_period_s")} if airframe else {}
        prof = get_profile("ardupilot-plane", lim_bank_deg=lim_bank_deg, home_amsl_m=home_amsl_m, **turn)
        limits = prof.limits(scn.altitude_m(), airspeed_min_mps=SITL_AIRSPEED_MIN_MPS,
                             airspeed_max_mps=SITL_AIRSPEED_MAX_MPS, speed_mps=scenario["pursuer"]["speed_mps"])
    return plan_scenario(scn, limits=limits, time_budget_s=time_budget_s)


def upload_for_flight(url: str, plan: Plan, arc_mode: str, home_amsl_m: float,
                      eas2tas: AirspeedRatio | None = None, airframe: bool = True):
    """The plan's mission, uploaded and read back by gcs; not started. Returns the Mission."""
    extra = {"eas2tas": eas2tas, "lim_bank_deg": LIM_BANK_DEG} if eas2tas is not None else {}
    extra.update(SITL_TURN if airframe else {})
    with VehicleSession.for_plan(plan, arc_mode=arc_mode, home_amsl_m=home_amsl_m, **extra) as session:
        return session.connect(url, timeout_s=20.0).run(verify=True, start=False).mission


# --- the flight --------------------------------------------------------------------------

def wait_ready(sitl: Sitl) -> None:
    for _ in range(30):  # ask again until the telemetry comes (the first requests may be early)
        sitl.request_streams()
        try:
            sitl.wait(lambda: sitl.tm.boot_ms > 0, 60.0, "waiting for the first telemetry", wall_s=2.0)
            break
        except SitlError:
            if sitl.proc.poll() is not None:
                raise
    else:
        raise SitlError(f"no telemetry from SITL within 60 s of asking: {sitl.output_tail()}")
    tm = sitl.tm
    sitl.wait(lambda: tm.fix_type >= 3 and tm.ekf_gps and tm.custom_mode != 16, 120.0,
              "waiting for a GPS fix and the EKF to use it")
    # Asked again once initialised: the rates asked for while it boots are not all kept (positions
    # came at 1 Hz, not 10), and the score and the roll traces want 10 Hz.
    sitl.request_streams()


def take_off(sitl: Sitl, setup: FlightSetup) -> None:
    """Parameters, takeoff mission, AUTO, arm; returns once settled on the far leg."""
    params = {"ARMING_CHECK": 0, "AIRSPEED_CRUISE": setup.speed_mps,
              "AIRSPEED_MAX": max(30.0, setup.speed_mps + 5.0),
              "SIM_WIND_SPD": setup.wind_mps, "SIM_WIND_DIR": setup.wind_from_deg,
              **({"NAVL1_LIM_BANK": LIM_BANK_DEG} if setup.airspeed_ratio == "commanded" else {}), **setup.params}
    for name, value in params.items():
        sitl.set_param(name, value)
    lat, lon, alt, hdg = sitl.home
    flon, flat, _ = GEOD.fwd(lon, lat, hdg, FAR_LEG_M)

    def e7(v: float) -> int:
        return round(v * 1e7)

    items = [MissionItem(0, NAV_WAYPOINT, FRAME_GLOBAL, 0, 0, 0, 0, e7(lat), e7(lon), alt),
             MissionItem(1, NAV_TAKEOFF, FRAME_RELATIVE_ALT_INT, 15, 0, 0, 0, e7(lat), e7(lon), setup.alt_m),
             MissionItem(2, NAV_WAYPOINT, FRAME_RELATIVE_ALT_INT, 0, 0, 0, 0, e7(flat), e7(flon), setup.alt_m)]
    upload_items(sitl.gcs_url, items)
    sitl.command(MAV_CMD_DO_SET_MODE, 1, AUTO, what="set mode AUTO")
    sitl.command(MAV_CMD_ARM, 1, what="arm")
    tm = sitl.tm
    sitl.wait(lambda: tm.mission_current == 2, TAKEOFF_SIM_S, "taking off")
    history: list[dict] = []
    stats: dict[str, float] = {}

    def settled() -> bool:
        p = tm.position
        if p is not None and (not history or p["time_boot_ms"] > history[-1]["time_boot_ms"]):
            history.append(p)
        recent = [q for q in history if q["time_boot_ms"] >= history[-1]["time_boot_ms"] - 1000 * SETTLE_S]
        if not history or history[-1]["time_boot_ms"] - history[0]["time_boot_ms"] < 1000 * SETTLE_S:
            return False
        course = np.degrees(np.unwrap(np.radians([math.degrees(math.atan2(q["ve"], q["vn"])) for q in recent])))
        speed = [math.hypot(q["ve"], q["vn"]) for q in recent]
        alt_err = max(abs(q["alt_m"] - setup.alt_m) for q in recent)
        stats.update(alt_error_m=alt_err, course_spread_deg=np.ptp(course), speed_spread_mps=np.ptp(speed),
                     ground_speed_mps=speed[-1])
        return alt_err < 3.0 and stats["course_spread_deg"] < 1.5 and stats["speed_spread_mps"] < 0.8

    try:
        sitl.wait(settled, 120.0, "settling on the far leg (straight and level)")
    except SitlError as err:
        raise SitlError(f"{err}; over the last {SETTLE_S:g} s: "
                        + ", ".join(f"{k} {v:.2f}" for k, v in stats.items())) from None


def true_airspeed(p: dict, wind: tuple[float, float]) -> float:
    """|ground velocity - wind| from a position report and the simulated wind (from deg, m/s).

    The simulation's own wind, not the autopilot's WIND estimate: with this SITL's airspeed
    sensor model the estimate absorbs the sensor's error (1.8 m/s of "tailwind" at 1,600 m
    in still air), and ground speed minus it gives back the sensor's airspeed.
    """
    frm, spd = wind
    wn, we = -spd * math.cos(math.radians(frm)), -spd * math.sin(math.radians(frm))
    return math.hypot(p["vn"] - wn, p["ve"] - we)


def mean_true_airspeed(sitl: Sitl, setup: FlightSetup, sim_s: float) -> float:
    """Mean true airspeed over the next sim_s simulated seconds."""
    seen: dict[int, float] = {}

    def collect() -> bool:
        p = sitl.tm.position
        if p is not None:
            seen.setdefault(p["time_boot_ms"], true_airspeed(p, (setup.wind_from_deg, setup.wind_mps)))
        return len(seen) > 1 and max(seen) - min(seen) >= 1000.0 * sim_s

    sitl.wait(collect, sim_s + 5.0, "measuring the true airspeed on the far leg")
    return float(np.mean(list(seen.values())))


def commanded_ratio(sitl: Sitl, setup: FlightSetup) -> AirspeedRatio | None:
    """The ratio setup.airspeed_ratio names (None: gcs measures its own on its link).

    "commanded": k = true airspeed / AIRSPEED_CRUISE on the far leg, measured once at the
    cruise speed, then again after AIRSPEED_CRUISE is set to planned TAS / k, so the final k is
    measured at the mission's own airspeed (the airframe's throttle and the sensor model are
    not quite linear) and the aircraft reaches the start point at the planned speed.
    """
    if setup.airspeed_ratio == "link":
        return None
    if setup.airspeed_ratio != "commanded":
        raise ValueError(f"airspeed_ratio must be 'commanded' or 'link', not {setup.airspeed_ratio!r}")
    cruise = setup.speed_mps
    tas = mean_true_airspeed(sitl, setup, RATIO_SAMPLE_S)
    for _ in range(RATIO_ROUNDS):
        cruise = setup.speed_mps * cruise / tas
        sitl.set_param("AIRSPEED_CRUISE", cruise)
        sitl.sleep_sim(RATIO_SETTLE_S, "settling on the new cruise airspeed")
        tas = mean_true_airspeed(sitl, setup, RATIO_SAMPLE_S)
    k = tas / cruise
    return AirspeedRatio(k, MEASURED, f"true airspeed {tas:.3f} m/s over the commanded AIRSPEED_CRUISE "
                                      f"{cruise:.3f} m/s on the settled far leg (the SITL harness: this SITL's "
                                      "airspeed sensor model applies EAS2TAS twice)")


def predict(sitl: Sitl, lead_s: float, alt_m: float) -> Start:
    p = sitl.tm.position
    course = math.degrees(math.atan2(p["ve"], p["vn"]))
    gs = math.hypot(p["ve"], p["vn"])
    lon, lat, back = GEOD.fwd(p["lon"], p["lat"], course, gs * lead_s)
    return Start(float(lat), float(lon), (float(back) + 180.0) % 360.0, gs, alt_m,
                 p["time_boot_ms"] + 1000.0 * lead_s)


def along(start: Start, p: dict) -> float:
    """Signed distance of p past the start point along the start course (m)."""
    az, _, d = GEOD.inv(start.lon, start.lat, p["lon"], p["lat"])
    return d * math.cos(math.radians(az - start.heading_deg))


def fly(sitl: Sitl, scenario_at: Callable[[Start], dict], setup: FlightSetup,
        home_amsl_m: float | None = None) -> Flight:
    """Take off, plan from the predicted start, fly the plan, and score it."""
    home_amsl_m = sitl.home[2] if home_amsl_m is None else home_amsl_m
    wait_ready(sitl)
    take_off(sitl, setup)
    ratio = commanded_ratio(sitl, setup)
    tm = sitl.tm
    for _ in range(START_TRIES):
        sitl.set_param("SIM_SPEEDUP", SLOW_SPEEDUP)
        start = predict(sitl, LEAD_S, setup.alt_m)
        scenario = scenario_at(start)
        if setup.plan_wind and setup.wind_mps > 0:
            scenario["wind"] = {"speed_mps": setup.wind_mps, "from_deg": setup.wind_from_deg}
        wind_estimate = tm.wind
        lim_bank = LIM_BANK_DEG if setup.airspeed_ratio == "commanded" else 0.0
        plan = plan_for(scenario, home_amsl_m, lim_bank, setup.vehicle_limits, airframe=setup.airframe)
        if not plan.ok:
            raise SitlError(f"gcs could not plan the scenario: {plan.status}: {plan.reason}")
        mission = upload_for_flight(sitl.gcs_url, plan, setup.arc_mode, home_amsl_m, ratio, setup.airframe)
        sitl.pump()
        if along(start, tm.position) < -2.0 * start.ground_speed_mps:
            break
        # The upload finished too close to (or past) the start point: predict again.
    else:
        raise SitlError(f"the aircraft reached the predicted start point before the upload finished, "
                        f"{START_TRIES} times")
    sitl.set_param("SIM_SPEEDUP", sitl.speedup)
    tm.track.clear()
    tm.recording = True
    if tm.mission_current != 2:
        raise SitlError(f"the uploaded mission moved the aircraft off its leg (item {tm.mission_current})")
    half_step = 0.05 * start.ground_speed_mps  # half a position report at 10 Hz
    sitl.wait(lambda: along(start, tm.position) >= -half_step, 3.0 * LEAD_S + 30.0,
              "flying to the predicted start point")
    texts_before = len(tm.texts)
    sitl.set_current(1)
    sitl.wait(lambda: any(t.startswith("Mission: 2") for t in tm.texts[texts_before:]), 10.0,
              "starting the mission with MISSION_SET_CURRENT")
    started_ms = tm.boot_ms  # when the autopilot said it started the first path item

    exit_end = mission.items[-2].seq
    loiter_r = abs(mission.items[-1].param3) or plan.pursuer.min_turn_radius_m
    flight_s = plan.intercept.time_s + (plan.exit.length if plan.exit else 0.0) / setup.speed_mps
    reached = lambda: any(seq >= exit_end for seq, _ in tm.reached)  # noqa: E731
    try:
        sitl.wait(reached, 2.0 * flight_s + 60.0, "flying the mission to the end of its exit leg")
        sitl.sleep_sim(setup.loiter_turns_after * 2 * math.pi * loiter_r / setup.speed_mps,
                       "flying the final loiter")
    finally:
        tm.recording = False
    t0 = passed_start_ms(start, tm.track)
    report = score(plan, tm.track, t0, exit_flown=reached(), start_delay_s=(started_ms - t0) / 1000.0)
    return Flight(plan, mission, start, list(tm.track), report, list(tm.texts), wind_estimate)


def passed_start_ms(start: Start, track: list[dict]) -> float:
    """Boot time at which the track crossed the start point's normal (interpolated)."""
    s = np.array([along(start, p) for p in track])
    t = np.array([p["time_boot_ms"] for p in track], dtype=float)
    k = int(np.argmax(s >= 0.0))
    if s[k] < 0.0 or k == 0:
        raise SitlError("the recorded track does not cross the predicted start point")
    return float(t[k - 1] + (t[k] - t[k - 1]) * (-s[k - 1]) / (s[k] - s[k - 1]))
