"""Mission builder: a Plan becomes MAVLink mission items (ArduPilot conventions).

Layout of a mission: item 0 = home (the pursuer's start), item 1 = DO_CHANGE_SPEED to
the planned airspeed, then the path, the exit leg (segments with role "exit") and a
final NAV_LOITER_UNLIM. Arcs are encoded either as LOITER_TURNS (`arc_mode="loiter"`:
tangent exit before a straight, exit on the turn count before another arc, so holds fly
as loiters too) or densified into waypoints (`arc_mode="waypoints"`); the profile
(gcs/mavlink/profiles.py) decides what the vehicle can store, and every arc it cannot store
exactly falls back to waypoints with a line in `Mission.report`. The planned (true)
airspeed is commanded as equivalent airspeed, TAS / k (gcs/mavlink/airdata.py). The rules
and the ArduPilot sources behind them are in docs/mavlink.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs import densify
from gcs.airmass import drift_cos, ground_factor
from gcs.errors import ScenarioError
from gcs.frame import Frame, line_vertices
from gcs.plan import ArcSegment, LineSegment, Plan
from gcs.vehicle import VehicleLimits
from gcs.mavlink.airdata import AirspeedRatio, resolve
from gcs.mavlink.enclose import enclose
from gcs.mavlink.items import FENCE, MissionItem, f32
from gcs.mavlink.profiles import (ARDUPLANE_L1_DAMPING, ARDUPLANE_L1_PERIOD_S, ARDUPLANE_ROLL_LIMIT_DEG, GRAVITY, Profile,
                                  get_profile)

ARC_MODES = ("loiter", "waypoints")
MIN_SEGMENT_M = 1e-3  # shorter segments carry no geometry worth an item
# ArduPlane (navigation.cpp update_loiter) flies a loiter radius of 1 m or less as WP_LOITER_RAD.
SMALLEST_RADIUS_M = 1.0
# A loiter followed by another arc exits toward an aim waypoint AIM_AHEAD_M along the tangent
# where the arcs meet, "reached" within AIM_ACCEPT_M, i.e. at once (_aim).
AIM_AHEAD_M = 120.0
AIM_ACCEPT_M = 255.0  # the largest acceptance radius ArduPlane stores (a uint8)
# That loiter's count stops this much short, and the next arc's count runs this much longer,
# so the bank reversal between them (about 2 s on ArduPlane SITL) starts before the point where
# the arcs meet: its delayed case arrived 0.70 s late without it, 0.55 s with it (5 deg: 0.45 s,
# but the mock, which reverses its bank in a fraction of a second, then cut the corners of the
# paper cases and arrived up to 0.75 s early). It also stays well inside the 10 deg heading check
# less the few degrees a metres-wide exit turns the aim point's bearing.
AIM_LEAD = math.radians(2.5)
# An arc that ends a path or exit leg exits toward a waypoint at its own end: a count that ran
# past that point would leave the waypoint behind and circle again, so it stops this much short
# (more than the few degrees a late start of the count costs) and the heading check, which
# accepts the bearing to a point 2 x 10 deg ahead, finishes it on a chord of at most this arc.
END_LEAD = math.radians(5.0)


@dataclass
class Mission:
    items: list[MissionItem]
    report: list[str]
    arc_mode: str
    profile: str
    intercept_seq: int | None = None  # the NAV_WAYPOINT at the intercept point
    ground_speed_mps: float | None = None
    airspeed_mps: float | None = None
    fallbacks: int = 0  # arcs that could not be loiters
    eas2tas: AirspeedRatio | None = None  # k: airspeed_mps = ground_speed_mps / k

    def to_dict(self) -> dict[str, Any]:
        out = {"arc_mode": self.arc_mode, "profile": self.profile,
               "intercept_seq": self.intercept_seq, "ground_speed_mps": self.ground_speed_mps,
               "airspeed_mps": self.airspeed_mps, "fallbacks": self.fallbacks,
               "items": [i.to_dict() for i in self.items], "report": list(self.report)}
        if self.eas2tas is not None:
            out["eas2tas"] = self.eas2tas.to_dict()
        return out


@dataclass(frozen=True)
class BuildOptions:
    acceptance_max_m: float = 5.0  # waypoint acceptance radius cap (param2)
    max_step_deg: float = 12.0  # densification: at most this much arc per waypoint...
    max_sag_m: float = 2.0  # ...and chords no more than this inside the arc
    radius_tolerance_m: float = 0.6  # flown loiter radius vs plan, when the vehicle scales radii
    lim_bank_deg: float = 0.0  # the vehicle's NAVL1_LIM_BANK
    home_amsl_m: float | None = None  # home elevation above sea level (None: unknown, sea level assumed)
    eas2tas: AirspeedRatio | None = None  # the ratio to command with (default: ISA at home + alt)
    max_items: int | None = None  # at most this many items (and never more than the profile stores)
    # The airframe's turn (docs/mavlink.md "Turn deficit"): lateral acceleration achieved over
    # g tan(roll), measured on the vehicle; below 1 loiters are commanded tighter so they fly as planned.
    turn_gain: float = 1.0
    l1_period_s: float = ARDUPLANE_L1_PERIOD_S  # the vehicle's NAVL1_PERIOD
    roll_limit_deg: float | None = None  # the vehicle's ROLL_LIMIT_DEG: tighter turns are refused


def _options(options: dict[str, Any]) -> BuildOptions:
    known = BuildOptions.__dataclass_fields__
    bad = [k for k in options if k not in known]
    if bad:
        raise ScenarioError([(k, f"unknown mission option; known: {', '.join(known)}") for k in bad])
    opts = BuildOptions(**options)
    for name in ("acceptance_max_m", "max_step_deg", "max_sag_m", "radius_tolerance_m"):
        v = getattr(opts, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ScenarioError([(name, "must be a positive number")])
    if opts.max_items is not None and not (isinstance(opts.max_items, int) and opts.max_items > 0):
        raise ScenarioError([("max_items", "must be a positive integer")])
    if opts.home_amsl_m is not None and not (isinstance(opts.home_amsl_m, (int, float))
                                             and -500.0 <= opts.home_amsl_m <= 11000.0):
        raise ScenarioError([("home_amsl_m", "must be a number of metres within -500..11,000 (the ISA "
                                             "troposphere ArduPilot's EAS2TAS model covers)")])
    if opts.eas2tas is not None and not (isinstance(opts.eas2tas, AirspeedRatio)
                                         and 0.9 <= opts.eas2tas.ratio <= 1.5):
        raise ScenarioError([("eas2tas", "must be an AirspeedRatio within 0.9..1.5")])
    return opts


class _Context:
    """What every encoder needs: the frame, altitude, speeds and the profile."""

    def __init__(self, plan: Plan, profile: Profile, opts: BuildOptions):
        if plan.frame is None:
            raise ScenarioError([("frame", "the plan has no frame: it cannot be placed on the Earth")])
        if plan.pursuer is None:
            raise ScenarioError([("pursuer", "the plan has no pursuer: no speed, altitude or turn radius")])
        self.frame = Frame.from_doc(plan.frame)
        self.unit = self.frame.unit_m
        p = plan.pursuer
        self.alt = round(float(p.alt_m), 2)
        speed, r_min = p.speed_mps, p.min_turn_radius_m
        if not speed > 0:
            raise ScenarioError([("pursuer.speed_mps", "the plan's pursuer speed must be positive")])
        if not r_min > 0:
            raise ScenarioError([("pursuer.min_turn_radius_m", "the plan's turn radius must be positive")])
        self.speed = float(speed)  # true airspeed (= ground speed in still air)
        # The commanded (equivalent) airspeed: AP_L1_Control::loiter_radius takes TECS's target
        # airspeed, which is EAS.
        self.airspeed = self.speed / (profile.eas2tas if profile.eas2tas is not None else 1.0)
        self.r_min = float(r_min)
        self.profile = profile
        self.opts = opts
        self.wind = plan.wind
        self.capacity = min(profile.item_capacity, opts.max_items or profile.item_capacity)
        self.count = 3  # home, DO_CHANGE_SPEED and the final loiter

    def reserve(self, n: int, what: str) -> None:
        """Count items before they are made: a densified arc can ask for millions."""
        self.count += n
        if self.count > self.capacity:
            raise ScenarioError([("mission", f"{what} would take the mission past {self.capacity} items, "
                                             f"the most {self._whom()} (docs/mavlink.md)")])

    def _whom(self) -> str:
        if self.capacity < self.profile.item_capacity:
            return "this service returns"
        return f"the {self.profile.name} profile stores"

    def latlon_ints(self, p, latlon=None) -> tuple[int, int]:
        lat, lon = latlon if latlon is not None else self.frame.latlon(p)
        return round(lat * 1e7), round(lon * 1e7)

    def acceptance(self, spacing_m: float) -> float:
        # Whole metres (ArduPlane keeps param2 as an integer); never 0, which would
        # mean "use WP_RADIUS" (50 m by default) and reach the waypoint early.
        a = min(self.opts.acceptance_max_m, spacing_m / 4.0, self.r_min / 10.0)
        return float(max(1, math.floor(a)))

    def waypoint(self, point, latlon, eta: float, spacing_m: float) -> MissionItem:
        x, y = self.latlon_ints(point, latlon)
        return MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0.0,
                           self.acceptance(spacing_m), 0.0, 0.0, x, y, f32(self.alt), eta_s=eta)


def _sweep(arc: ArcSegment) -> float:
    return arc.length / arc.radius if arc.radius > 0 else 0.0


def _radius_m(ctx: _Context, arc: ArcSegment) -> float:
    return float(arc.radius_m) if arc.radius_m else arc.radius * ctx.unit


def _densify(ctx: _Context, arc: ArcSegment) -> list[MissionItem]:
    """Arc -> waypoints every `step` of arc, step = min(12 deg, chord sag <= max_sag_m)."""
    r_m = _radius_m(ctx, arc)
    step = math.radians(ctx.opts.max_step_deg)
    ratio = ctx.opts.max_sag_m / r_m
    if ratio < 2.0:
        step = min(step, 2.0 * math.acos(1.0 - ratio))
    sweep = _sweep(arc)
    # Counted and reserved before any item is made: a huge arc must be refused, not allocated.
    n = densify.count(sweep, step) if math.isfinite(sweep / step) else 2**62
    ctx.reserve(n, f"an arc of {r_m:.0f} m radius as {n} waypoints")
    points = densify.segment(arc, n)
    chord_m = 2.0 * r_m * math.sin(sweep / n / 2.0)
    out = []
    for k in range(1, n + 1):
        eta = arc.t_start + (arc.t_end - arc.t_start) * k / n
        if k == n:  # the declared end exactly, with its own lat/lon
            out.append(ctx.waypoint(arc.end, arc.end_latlon, eta, chord_m))
        else:
            out.append(ctx.waypoint(tuple(points[k]), None, eta, chord_m))
    return out


def _widening_speed(ctx: _Context, arc: ArcSegment) -> float | None:
    """The speed at which the calm-air widening equals an arc's in the plan's wind (None in calm).

    L1 asks for Vg^2 / r + Kx x (+ Kv x') across the ground track; the airframe delivers turn_gain of
    it across its air velocity, beta (the drift angle) off the track's normal, so it settles where
    turn_gain cos(beta) (Kx x + Vg^2 / r) = Vg^2 / r: c(chi) = Vg^2 (1 / (turn_gain cos beta) - 1) / Kx,
    wider downwind (Vg large) and crosswind (beta large) than the calm c = Va^2 (1 / turn_gain - 1) / Kx
    (docs/mavlink.md "Turn deficit"). Over the arc, timed at dt = r dchi / Vg, the mean offset is that
    of the time-weighted mean of c; the speed returned gives that c in the calm formula. Vg and beta
    are the wind triangle's (gcs.airmass, which the planner times its paths with)."""
    w, sweep, g = ctx.wind, _sweep(arc), ctx.profile.turn_gain
    if w is None or w.speed_mps <= 0.0 or sweep <= 0.0 or g >= 1.0:
        return None
    d = 1.0 if arc.turn == "L" else -1.0  # L: course counter-clockwise
    phi = arc.start_heading - w.toward + d * sweep * (np.arange(256) + 0.5) / 256
    k = w.speed_mps / w.airspeed_mps
    cos_beta, vg = drift_cos(k, phi), w.airspeed_mps * ground_factor(k, phi)
    c = vg ** 2 * (1.0 / (g * cos_beta) - 1.0)
    mean_c = (c / vg).sum() / (1.0 / vg).sum()
    return float(math.sqrt(mean_c / (1.0 / g - 1.0)))


def _loiter_radius(ctx: _Context, planned_m: float, ground_mps: float | None = None) -> tuple[float | None, str]:
    """Commanded radius whose stored and flown radius equals the plan, or (None, why); `ground_mps`:
    the speed the loiter is widened at over its arc (`_widening_speed`), else the true airspeed.

    Where no storable radius flies the arc's widening within the tolerance (10 m steps above 255 m),
    the radius is chosen as in calm air, where the planner put the circle (`VehicleLimits.planned_radius`
    at the true airspeed), and the report says how far the arc flies off it."""
    if ground_mps is None or ctx.profile.turn_gain >= 1.0:
        return _commanded(ctx, planned_m, None)
    def flown(c: float) -> float:
        return ctx.profile.flown_radius(c, ctx.alt, ctx.airspeed, ground_mps)

    radius, note = _commanded(ctx, planned_m, ground_mps)
    if radius is None or abs(flown(radius) - planned_m) > min(ctx.opts.radius_tolerance_m, 0.01 * planned_m):
        radius, note = _commanded(ctx, planned_m, None)
        if radius is not None:
            note += (f"; over its courses, at {ground_mps:.2f} m/s over the ground, it flies {flown(radius):.2f} m "
                     f"({flown(radius) - planned_m:+.2f} m), which 10 m steps cannot compensate")
    return radius, note


def _commanded(ctx: _Context, planned_m: float, ground_mps: float | None) -> tuple[float | None, str]:
    prof = ctx.profile

    def flown(c: float) -> float:
        return prof.flown_radius(c, ctx.alt, ctx.airspeed, ground_mps)

    scale = flown(planned_m) / planned_m  # flown / commanded
    exact = planned_m / scale
    for _ in range(8):  # the widening is not a pure scale: iterate to the radius that flies the plan
        exact *= planned_m / flown(exact)
    candidates = set(prof.candidate_radii(exact)) | set(prof.candidate_radii(planned_m))
    if not candidates:
        return None, f"radius {planned_m:.1f} m cannot be stored (LOITER_TURNS radius is at most 2,550 m)"
    best = min(candidates, key=lambda c: abs(flown(c) - planned_m))
    _refuse_tiny(ctx, best, f"a loiter of {planned_m:.2f} m")
    if abs(scale - 1.0) < 1e-12:
        if abs(best - planned_m) > 1e-3:
            return None, (f"radius {planned_m:.2f} m is not storable exactly (whole metres up to "
                          "255 m, tens of metres up to 2,550 m)")
        return best, ""
    # Absolute cap for large circles, 1 % for small ones (a 0.5 m plan must not fly 1 m).
    tolerance = min(ctx.opts.radius_tolerance_m, 0.01 * planned_m)
    widening = f", turn gain {prof.turn_gain:g} at NAVL1_PERIOD {prof.l1_period_s:g} s" if prof.turn_gain < 1 else ""
    if widening and ground_mps:
        widening += f", over its courses at {ground_mps:.2f} m/s over the ground"
    why = (f"x{scale:.4f} (EAS2TAS^2, k = {prof.eas2tas_at(ctx.alt):.4f}, NAVL1_LIM_BANK={prof.lim_bank_deg:g}"
           f"{widening})")
    off = ""
    if abs(flown(best) - planned_m) > tolerance:
        # An airframe that flies loiters wide cannot be compensated exactly in ArduPlane's 10 m
        # steps above 255 m: the storable radius flown nearest the plan and not inside it (by more
        # than the tolerance) is at most a step wide, where waypoint circles fly 20 m wide and late.
        outside = [c for c in candidates if flown(c) >= planned_m - tolerance]
        near = min(outside, key=flown) if outside and prof.turn_gain < 1.0 else None
        if near is None:
            return None, (f"radius {planned_m:.2f} m: the nearest storable radius {best:.0f} m would fly "
                          f"as {flown(best):.2f} m (x{scale:.4f} scaling), more than {tolerance:.2f} m off")
        best, off = near, f", {flown(near) - planned_m:+.2f} m off: the nearest storable radius not inside it"
    note = f"radius {planned_m:.2f} m commanded as {best:.0f} m: the vehicle enlarges loiters {why} and flies " \
           f"{flown(best):.2f} m{off}"
    return best, note


def _refuse_tiny(ctx: _Context, commanded_m: float, what: str) -> None:
    if abs(commanded_m) <= SMALLEST_RADIUS_M:
        raise ScenarioError([("pursuer.min_turn_radius", (
            f"{what} would be commanded as {abs(commanded_m):g} m, and a loiter radius of "
            f"{SMALLEST_RADIUS_M:g} m or less means 'use WP_LOITER_RAD' to ArduPlane: the plan's lengths "
            f"look like abstract units (unit_m = {ctx.unit:g}); set the scenario's unit_m to the metres "
            "per unit (e.g. \"unit_m\": 100)"))])


def _loiter(ctx: _Context, arc: ArcSegment, idx: int, report: list[str],
            lead: float = 0.0, early: float = 0.0) -> list[MissionItem] | None:
    """Arc -> LOITER_TURNS at its centre, or None (with the reason reported) if not storable.

    The last item exits on the tangent (param4 = 1): once its turns are done ArduPlane waits
    for the heading to line up with the next waypoint, so the fraction is rounded down and
    the heading check finishes it at the tangent point. `lead` (radians) shortens the count
    further (to 0 turns at least: then the heading check alone ends it): END_LEAD for an arc
    that ends at its own waypoint, AIM_LEAD for one that exits toward an aim waypoint (`_aim`).
    `early` lengthens the count of an arc entered that much before its start (AIM_LEAD after
    an aim waypoint), since the count starts where the aircraft takes up the loiter.
    """
    prof = ctx.profile
    planned_m = _radius_m(ctx, arc)
    shortened = lead > 0.0
    turns = max(0.0, _sweep(arc) - lead + early) / (2.0 * math.pi)
    label = f"arc {idx} ({arc.turn}, {planned_m:.1f} m, {math.degrees(_sweep(arc)):.1f} deg)"
    radius, note = _loiter_radius(ctx, planned_m, _widening_speed(ctx, arc))
    if radius is None:
        report.append(f"{label}: {note}; encoded as waypoints")
        return None
    if note:
        report.append(f"{label}: {note}")
    signed = radius if arc.turn == "R" else -radius  # ArduPilot: positive = clockwise
    x, y = ctx.latlon_ints(arc.center, arc.center_latlon)
    duration = arc.t_end - arc.t_start

    def item(n_turns: float, exit_flag: float, eta: float) -> MissionItem:
        return MissionItem(0, mavlink.MAV_CMD_NAV_LOITER_TURNS, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                           f32(n_turns), 0.0, f32(signed), exit_flag, x, y, f32(ctx.alt), eta_s=eta)

    if not prof.quantised or (shortened and turns < 1.0 / 256.0):
        ctx.reserve(1, f"{label} as a loiter")
        return [item(turns if not prof.quantised else 0.0, 1.0, arc.t_end)]
    whole = math.floor(turns + 1e-9)
    # Short of the plan, never past it (the 1e-6 step absorbs float noise on exact values).
    frac = math.floor((turns - whole) * 256.0 + 1e-6) / 256.0
    if whole > 255:
        report.append(f"{label}: {whole} turns exceed ArduPlane's 255; encoded as waypoints")
        return None
    if whole == 0 and frac == 0.0:
        report.append(f"{label}: less than 1/256 turn; encoded as waypoints")
        return None
    out = []
    ctx.reserve(bool(whole) + bool(frac), f"{label} as a loiter")
    if whole:
        # The next item has the same centre (closer than WP_LOITER_RAD): ArduPlane goes on to
        # it as soon as the whole turns are done (verify_loiter_heading).
        out.append(item(whole, 0.0 if frac else 1.0, arc.t_start + duration * min(1.0, 2 * math.pi * whole
                                                                                  / _sweep(arc))))
    if frac:
        out.append(item(frac, 1.0, arc.t_end))
    return out


def _aim(ctx: _Context, arc: ArcSegment, idx: int) -> MissionItem:
    """The waypoint a loiter exits toward when another arc follows it.

    ArduPlane leaves a loiter once its turns are done and its course is within 10 deg of the
    bearing to the next waypoint (verify_loiter_heading, ModeLoiter::isHeadingLinedUp). The
    next arc's centre lies across the turn, so the builder aims the exit at a point on the
    tangent where the arcs meet, AIM_AHEAD_M ahead: far enough that a few metres of
    cross-track at the exit turn the bearing by a few degrees only (a point 7.5 m ahead
    turned it by 28 deg for 4 m, so the exit was missed and a whole circle flown). Its
    acceptance radius AIM_ACCEPT_M is larger than its distance from any exit point, so it is
    reached at the next mission update and the next loiter starts where the arcs meet.
    """
    d = AIM_AHEAD_M / ctx.unit
    ahead = (arc.end[0] + d * math.cos(arc.end_heading), arc.end[1] + d * math.sin(arc.end_heading))
    ctx.reserve(1, f"the waypoint joining arc {idx} to the next arc")
    x, y = ctx.latlon_ints(ahead)
    return MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0.0,
                       AIM_ACCEPT_M, 0.0, 0.0, x, y, f32(ctx.alt), eta_s=arc.t_end)


def _same_circle(a: ArcSegment, b: ArcSegment) -> bool:
    tol = 1e-9 * max(1.0, a.radius)
    return (a.turn == b.turn and abs(a.radius - b.radius) <= tol
            and math.dist(a.center, b.center) <= tol and math.dist(a.end, b.start) <= 1e-6 * max(1.0, a.radius))


def _merge_arcs(segments: list) -> list:
    """Consecutive arcs on one circle (a hold and the turn it extends) as one arc."""
    out: list = []
    for seg in segments:
        prev = out[-1] if out else None
        if isinstance(seg, ArcSegment) and isinstance(prev, ArcSegment) and _same_circle(prev, seg):
            out[-1] = prev.model_copy(update={"end": seg.end, "end_latlon": seg.end_latlon,
                                              "length": prev.length + seg.length, "end_heading": seg.end_heading,
                                              "t_end": seg.t_end})
        else:
            out.append(seg)
    return out


def _encode(ctx: _Context, segments: list, arc_mode: str, report: list[str],
            counts: dict[str, int]) -> list[MissionItem]:
    out: list[MissionItem] = []
    segments = _merge_arcs(segments) if arc_mode == "loiter" else segments
    early = 0.0  # the previous arc's loiter exited this much before this arc starts
    for i, seg in enumerate(segments):
        if isinstance(seg, LineSegment):
            ctx.reserve(1, "a straight segment")
            out.append(ctx.waypoint(seg.end, seg.end_latlon, seg.t_end, seg.length * ctx.unit))
            early = 0.0
            continue
        items = None
        entered_early, early = early, 0.0
        if arc_mode == "loiter":
            nxt = segments[i + 1] if i + 1 < len(segments) else None
            if nxt is not None and not isinstance(nxt, LineSegment):
                items = _loiter(ctx, seg, i, report, lead=AIM_LEAD, early=entered_early)
                if items is not None:
                    items.append(_aim(ctx, seg, i))
                    early = AIM_LEAD
                    report.append(f"arc {i}: another arc follows; its loiter exits {math.degrees(AIM_LEAD):g} deg "
                                  f"early toward a waypoint {AIM_AHEAD_M:g} m ahead on the tangent where the arcs "
                                  f"meet, reached at once (acceptance {AIM_ACCEPT_M:g} m)")
            elif nxt is not None:
                items = _loiter(ctx, seg, i, report, early=entered_early)
            else:
                # The last arc ends at a point that must be a waypoint (the intercept, or
                # the end of the exit leg before the final loiter).
                items = _loiter(ctx, seg, i, report, lead=END_LEAD, early=entered_early)
                if items is not None:
                    ctx.reserve(1, f"the waypoint ending arc {i}")
                    items.append(ctx.waypoint(seg.end, seg.end_latlon, seg.t_end,
                                              _radius_m(ctx, seg) * END_LEAD))
            counts["fallbacks"] += items is None
        out.extend(items if items is not None else _densify(ctx, seg))
    return out


def build_mission(plan: Plan, arc_mode: str = "loiter", profile: str = "ardupilot-plane",
                  **options: Any) -> Mission:
    if arc_mode not in ARC_MODES:
        raise ScenarioError([("arc_mode", f"must be one of {', '.join(ARC_MODES)}, not {arc_mode!r}")])
    if not plan.ok:
        raise ScenarioError([("status", f"plan is not ok ({plan.status}: {plan.reason})")])
    opts = _options(options)
    if plan.pursuer is None:
        raise ScenarioError([("pursuer", "the plan has no pursuer: no speed, altitude or turn radius")])
    air = opts.eas2tas
    if air is None:
        air, _ = resolve(float(plan.pursuer.alt_m), home_amsl_m=opts.home_amsl_m)
    prof = get_profile(profile, lim_bank_deg=opts.lim_bank_deg, home_amsl_m=opts.home_amsl_m or 0.0,
                       eas2tas=air.ratio, turn_gain=opts.turn_gain, l1_period_s=opts.l1_period_s,
                       roll_limit_deg=opts.roll_limit_deg or ARDUPLANE_ROLL_LIMIT_DEG)
    ctx = _Context(plan, prof, opts)
    segs = [s for s in plan.segments if s.length * ctx.unit > MIN_SEGMENT_M]
    if not segs:
        raise ScenarioError([("segments", "the plan has no path segments")])
    path = [s for s in segs if s.role != "exit"]
    exit_leg = [s for s in segs if s.role == "exit"]

    eas = ctx.airspeed
    hx, hy = ctx.latlon_ints(None, (plan.pursuer.lat, plan.pursuer.lon))
    items = [MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL, 0.0, 0.0, 0.0, 0.0,
                         hx, hy, f32(prof.home_amsl_m), eta_s=0.0),
             # Speed type 0 (airspeed): ArduPlane holds it; type 1 only sets a minimum.
             # Frame GLOBAL: a command without a position ignores it, and ArduPilot
             # stores and returns it that way, so the read-back compares equal.
             MissionItem(0, mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_GLOBAL, 0.0, f32(eas),
                         -1.0, 0.0, 0, 0, 0.0, eta_s=0.0)]
    report = _speed_report(ctx, air, eas) + _bank_report(ctx, plan, segs)
    counts = {"fallbacks": 0}
    items += _encode(ctx, path, arc_mode, report, counts)
    intercept_index = len(items) - 1
    if exit_leg:
        items += _encode(ctx, exit_leg, arc_mode, report, counts)
    else:
        report.append("the plan has no exit leg: the mission ends loitering at the intercept point")
    items.append(_final_loiter(ctx, plan, items[-1], report))
    items = [_with_seq(it, n) for n, it in enumerate(items)]
    if counts["fallbacks"] and arc_mode == "loiter":
        report.append(f"{counts['fallbacks']} arc(s) encoded as waypoints instead of loiters")
    return Mission(items, report, arc_mode, prof.name, intercept_seq=intercept_index,
                   ground_speed_mps=ctx.speed, airspeed_mps=f32(eas),
                   fallbacks=counts["fallbacks"], eas2tas=air)


def _speed_report(ctx: _Context, air: AirspeedRatio, eas: float) -> list[str]:
    out = [f"speed: plan true airspeed {ctx.speed:.2f} m/s (its ground speed in still air), commanded as "
           f"equivalent airspeed {f32(eas):.2f} m/s = TAS / k with k = EAS2TAS {air.ratio:.4f} ({air.source}: "
           f"{air.detail}); DO_CHANGE_SPEED type 0, which ArduPlane holds; wind makes the ground speed differ"]
    issue = ctx.profile.limits(ctx.alt).airspeed_issue(round(f32(eas), 2))
    if issue:
        out.append(f"WARNING: commanded airspeed {issue} (the profile's defaults unless the vehicle's are "
                   "given): ArduPlane ignores a DO_CHANGE_SPEED outside AIRSPEED_MIN..AIRSPEED_MAX and "
                   "keeps its current speed, so the plan's timing will not be flown")
    return out


def _bank_report(ctx: _Context, plan: Plan, segs: list) -> list[str]:
    """What the tightest turn asks of the airframe; refused past what the vehicle gives.

    Rules (docs/mavlink.md "Turn deficit"): a ground circle of radius R flown at ground speed V (its
    highest in wind) needs atan(V^2 / (g R turn_gain)) of bank, and ArduPlane clamps its roll demand
    at ROLL_LIMIT_DEG; and a loiter commanded tighter than planned (turn_gain < 1) is flown outside
    its commanded circle, where L1 demands at most its capture acceleration 4 pi zeta V / NAVL1_PERIOD
    (AP_L1_Control::update_loiter), so it holds no circle tighter than V NAVL1_PERIOD / (4 pi zeta
    turn_gain). A turn past either is flown wide and late whatever the encoding."""
    arcs = [(i, s) for i, s in enumerate(segs) if isinstance(s, ArcSegment) and s.radius > 0]
    if not arcs:
        return []
    prof, speed = ctx.profile, plan.wind.ground_speed_max_mps if plan.wind is not None else ctx.speed
    i, arc = min(arcs, key=lambda a: _radius_m(ctx, a[1]))
    r_m = _radius_m(ctx, arc)
    bank = prof.bank_deg(r_m, speed)
    limit = ctx.opts.roll_limit_deg
    gain = f" at turn gain {prof.turn_gain:g}" if prof.turn_gain < 1.0 else ""
    need = (f"the tightest turn (segment {i}, {r_m:.1f} m at {speed:.2f} m/s over the ground) needs "
            f"{bank:.1f} deg of bank{gain}")
    l1_m = prof.l1_min_radius(speed)
    if limit is not None and bank > limit:
        widest = speed ** 2 / (GRAVITY * min(prof.turn_gain, 1.0) * math.tan(math.radians(limit)))
        why = (f"more than the vehicle's ROLL_LIMIT_DEG of {limit:g} deg: ArduPlane clamps its roll there",
               widest)
    elif l1_m is not None and r_m < l1_m:
        why = (f"and L1, flying outside the tighter circle commanded for it, demands at most "
               f"{4 * math.pi * ARDUPLANE_L1_DAMPING * speed / prof.l1_period_s:.1f} m/s^2 there (NAVL1_PERIOD "
               f"{prof.l1_period_s:g} s): the tightest circle it holds is {l1_m:.1f} m", l1_m)
    else:
        if limit is None and bank > ARDUPLANE_ROLL_LIMIT_DEG:
            return [f"WARNING: {need}, more than ArduPlane's default ROLL_LIMIT_DEG of "
                    f"{ARDUPLANE_ROLL_LIMIT_DEG:g} deg; give the vehicle's roll limit to check it"]
        return [f"turns: {need}" + (f", within ROLL_LIMIT_DEG {limit:g} deg" if limit is not None else "")]
    raise ScenarioError([("pursuer.min_turn_radius", (
        f"{need}, {why[0]}, and flies the turn wide and late; plan turns of at least {math.ceil(why[1])} m "
        "at this speed, or a lower speed (docs/mavlink.md \"Turn deficit\")"))])


def _final_loiter(ctx: _Context, plan: Plan, last: MissionItem, report: list[str]) -> MissionItem:
    """NAV_LOITER_UNLIM on the planner's clear exit loiter, else at the last point."""
    circle = plan.exit.loiter if plan.exit is not None and plan.exit.available else None
    if circle is not None:
        radius_m, sign = circle.radius_m, (-1.0 if circle.turn == "L" else 1.0)
        x, y = ctx.latlon_ints(None, circle.center_latlon)
        where = "the planner's clear exit loiter"
    else:
        radius_m, sign, x, y = ctx.r_min, 1.0, last.x, last.y
        where = "the last path point"
    scale = ctx.profile.flown_radius(radius_m, ctx.alt, ctx.airspeed) / radius_m
    # Whole metres (stored so), compensated for the vehicle's radius scaling.
    commanded = float(min(65535, round(radius_m / scale)))
    _refuse_tiny(ctx, commanded, f"the final loiter of {radius_m:.2f} m")
    report.append(f"mission ends in NAV_LOITER_UNLIM on {where}: radius {radius_m:.1f} m, "
                  f"commanded {commanded:.0f} m {'counter-clockwise' if sign < 0 else 'clockwise'}")
    return MissionItem(0, mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0.0, 0.0,
                       f32(sign * commanded), 0.0, x, y, f32(ctx.alt), eta_s=last.eta_s)


def _with_seq(item: MissionItem, seq: int) -> MissionItem:
    return replace(item, seq=seq)


# ArduPlane's fence storage (AC_PolyFence_loader::fence_storage_space_required): a 4-byte header and
# an end marker, a type byte and a count byte plus 8 bytes per polygon vertex, 13 bytes per circle.
FENCE_HEADER_BYTES, FENCE_END_BYTES = 4, 1
MAX_POLYGON_VERTICES = 255  # ArduPilot stores the vertex count in one byte (with its fence storage limits)


def fence_bytes(vertices: int) -> int:
    """Storage a zone takes: a polygon of `vertices`, or a circle (0)."""
    return 2 + 8 * vertices if vertices else 13


@dataclass
class Fence:
    items: list[MissionItem]
    report: list[str]
    left_out: list[str]  # names of the zones not in the fence
    simplified: list[str] = field(default_factory=list)  # polygon zones sent as a polygon containing them


def _vertices(a) -> list:
    """A polygon zone's vertices (lat, lon), as given; [] for a circle (and for plans made before polygons)."""
    return list(getattr(a, "polygon_latlon", None) or [])


def _zone_items(frame: Frame, a) -> list[MissionItem]:
    if _vertices(a):
        return _polygon_items(_vertices(a))
    return [MissionItem(0, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, mavlink.MAV_FRAME_GLOBAL,
                        f32(a.radius_m), 0.0, 0.0, 0.0, round(a.lat * 1e7), round(a.lon * 1e7), 0.0,
                        mission_type=FENCE)]


def _distances_m(plan: Plan, frame: Frame) -> list[float]:
    """Each airspace's distance from the flown path (path and exit leg), metres on the plane."""
    from shapely.geometry import LineString, Point, Polygon

    track = [p for f in (plan.geojson or {}).get("features", [])
             if f["properties"].get("role") in ("pursuer", "exit") for p in line_vertices(f["geometry"])]
    if len(track) < 2:
        return [0.0] * len(plan.airspaces or [])
    x, y = frame.forward([p[1] for p in track], [p[0] for p in track])
    path = LineString(list(zip(x, y)))
    out = []
    for a in plan.airspaces or []:
        shape = Polygon(a.polygon) if getattr(a, "polygon", None) else Point(a.x, a.y).buffer(a.radius, 64)
        out.append(path.distance(shape) * frame.unit_m)
    return out


def _ring(frame: Frame, a) -> list[tuple[float, float]]:
    """A polygon zone's boundary (lat, lon) with straight edges between points: the planner's
    plane vertices (geodesic edges densified) where the plan has them, else the vertices as given."""
    if getattr(a, "polygon", None):
        lat, lon = frame.inverse([p[0] for p in a.polygon], [p[1] for p in a.polygon])
        return [(float(la), float(lo)) for la, lo in zip(lat, lon)]
    return [(float(la), float(lo)) for la, lo in _vertices(a)]


def _polygon_items(latlon: list) -> list[MissionItem]:
    n = len(latlon)
    return [MissionItem(0, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, mavlink.MAV_FRAME_GLOBAL,
                        float(n), 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7), 0.0, mission_type=FENCE)
            for lat, lon in latlon]


def plan_fence(plan: Plan, limits: VehicleLimits | None = None) -> Fence:
    """Exclusion zones for the plan's airspaces at their true size (no margin): a circle is one
    MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, a polygon one MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    per vertex (param1 = the vertex count). When all of them exceed what `limits` says the vehicle
    stores (items, bytes), the zones nearest the path go up first. A polygon that does not fit
    (more vertices than a fence polygon holds, or than are left) goes up as the tightest polygon
    found that contains it in what is left (gcs/mavlink/enclose.py); the planner's clearance
    still uses the exact zone. The report names every zone simplified or left out."""
    if plan.frame is None:
        raise ScenarioError([("frame", "the plan has no frame: it cannot be placed on the Earth")])
    frame = Frame.from_doc(plan.frame)
    zones = list(plan.airspaces or [])
    max_items = limits.fence_items if limits is not None else None
    max_bytes = limits.fence_bytes if limits is not None else None
    need = [_zone_items(frame, a) for a in zones]
    total_items = sum(len(z) for z in need)
    total_bytes = FENCE_HEADER_BYTES + FENCE_END_BYTES + sum(
        fence_bytes(len(_vertices(a))) for a in zones)
    fits_all = (max_items is None or total_items <= max_items) and (max_bytes is None or total_bytes <= max_bytes)
    order = list(range(len(zones)))
    dist = [0.0] * len(zones)
    if not fits_all or (max_bytes is not None and any(len(_vertices(a)) > MAX_POLYGON_VERTICES for a in zones)):
        dist = _distances_m(plan, frame)
        order.sort(key=lambda i: dist[i])
    chosen, report, left, simplified = [], [], [], []
    items_used, bytes_used = 0, FENCE_HEADER_BYTES + FENCE_END_BYTES
    for i in order:
        a, n = zones[i], len(_vertices(zones[i]))
        why = _no_room(n, len(need[i]), items_used, bytes_used, max_items, max_bytes)
        if why is not None and n:
            room = min(MAX_POLYGON_VERTICES,
                       max_items - items_used if max_items is not None else MAX_POLYGON_VERTICES,
                       (max_bytes - bytes_used - 2) // 8 if max_bytes is not None
                       else MAX_POLYGON_VERTICES)
            enc = enclose(_ring(frame, a), room)
            if enc is not None:
                need[i] = _polygon_items(enc.latlon)
                simplified.append(a.name)
                report.append(f"fence: {a.name} ({dist[i]:.0f} m from the path; {why}) goes up as "
                              f"{enc.describe()}")
                why = None
            else:
                why += "; no polygon of 3 vertices or more fits what is left"
        if why is not None:
            left.append(a.name)
            report.append(f"fence: {a.name} ({dist[i]:.0f} m from the path) left out: {why}")
            continue
        chosen.append(i)
        items_used += len(need[i])
        bytes_used += fence_bytes(len(need[i]) if n else 0)
    if left or simplified:
        report.insert(0, f"fence: {len(chosen)} of {len(zones)} zones"
                         + (f" ({len(simplified)} simplified)" if simplified else "") + ", the nearest the path "
                         f"first ({items_used} items, {bytes_used} bytes of the vehicle's "
                         f"{max_items if max_items is not None else 'unlimited'} items, "
                         f"{max_bytes if max_bytes is not None else 'unlimited'} bytes)")
    items = [it for i in sorted(chosen) for it in need[i]]
    return Fence([replace(it, seq=k) for k, it in enumerate(items)], report, left, simplified)


def _no_room(n: int, items: int, items_used: int, bytes_used: int, max_items: int | None,
             max_bytes: int | None) -> str | None:
    """Why a zone of n polygon vertices (0: a circle) taking `items` does not fit what is left, or None."""
    if max_bytes is not None and n > MAX_POLYGON_VERTICES:
        return f"{n} vertices, more than the {MAX_POLYGON_VERTICES} a fence polygon holds"
    if max_items is not None and items_used + items > max_items:
        return f"{items} item(s) past the {max_items} fence items the vehicle stores"
    if max_bytes is not None and bytes_used + fence_bytes(n) > max_bytes:
        return f"{fence_bytes(n)} bytes past the {max_bytes} bytes of fence storage"
    return None


def build_fence(plan: Plan, profile: str = "ardupilot-plane") -> list[MissionItem]:
    """The fence items of `plan_fence` for what the profile's vehicle stores."""
    return plan_fence(plan, get_profile(profile).limits()).items
