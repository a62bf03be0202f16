"""Flight modes and mission execution, following ArduPlane's AUTO logic.

Sources: ArduPlane/commands_logic.cpp (verify_nav_wp, do_loiter_turns,
verify_loiter_turns, verify_loiter_heading, do_change_speed), ArduPlane/navigation.cpp
(update_loiter, loiter_angle_update) and AP_Mission (advance_current_nav_cmd).

- Waypoints: L1 tracking of the line from the previous waypoint; reached within the
  acceptance radius (param2 if > 0, else WP_RADIUS scaled like turn_distance()), or
  once past the line through the waypoint perpendicular to the track.
- Loiters: L1 circle tracking at the (altitude-scaled) radius; the turn count starts
  once the aircraft is on the circle; the loiter ends when the turns are done and the
  course is within 10 degrees of the bearing to the next waypoint (10 degrees wider for
  every further full circle), or at once when that waypoint is within WP_LOITER_RAD
  + 5 % of the centre; the tangent-exit flag (param4) only makes the next leg start at the exit
  point instead of the centre.
- Airspeed is equivalent airspeed (EAS), as ArduPlane's is: DO_CHANGE_SPEED type 0 and
  AIRSPEED_CRUISE set it, and the aircraft flies the true airspeed EAS x EAS2TAS of the
  ISA atmosphere at its altitude above sea level (the physical ratio a real airspeed
  sensor gives; not ArduPlane SITL's doubled one). Type 1 (ground speed) only sets a
  minimum ground speed (the airspeed is raised by the shortfall, as ArduPlane's
  groundspeed_undershoot does).
- Wind (SIM_WIND_SPD, SIM_WIND_DIR: the compass direction it blows from) moves the air
  mass: the aircraft flies its true airspeed through it, and guidance, as ArduPlane's L1,
  works on the ground velocity and the ground course.
- When the last item is done the mission is complete and the aircraft flies home
  in RTL and circles there.
Until it is armed the aircraft is held at its start state (position, course,
height, cruise speed), so a mission is flown from a known start.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from . import aircraft, guidance
from .geo import LocalPlane, bearing_cd, dist, wrap_180_cd
from .storage import Item, polygons
from .wire import mavlink

C = mavlink

MODES = {"MANUAL": 0, "CIRCLE": 1, "STABILIZE": 2, "TRAINING": 3, "ACRO": 4, "FBWA": 5,
         "FBWB": 6, "CRUISE": 7, "AUTOTUNE": 8, "AUTO": 10, "RTL": 11, "LOITER": 12,
         "TAKEOFF": 13, "GUIDED": 15, "INITIALISING": 16}
MODE_NAMES = {v: k for k, v in MODES.items()}
LOITERING_MODES = {MODES["CIRCLE"], MODES["LOITER"], MODES["GUIDED"]}
NAV_LAST = 95  # AP_Mission::is_nav_cmd: ids up to MAV_CMD_NAV_LAST are navigation
RTL_ALT_REL_M = 100.0  # ALT_HOLD_RTL default
# Fastest airspeed the mock flies. ArduPlane ignores a DO_CHANGE_SPEED outside its
# AIRSPEED_MIN..AIRSPEED_MAX; the mock has no such parameters, and a speed much
# above this would carry the aircraft off the Earth in minutes of simulated time.
AIRSPEED_MAX_MPS = 1000.0


@dataclass
class NavSettings:
    """Autopilot parameters (also exposed as MAVLink PARAMs by the vehicle)."""

    profile: str = "ardupilot-plane"
    airspeed: float = 22.0  # AIRSPEED_CRUISE, m/s
    wp_radius: float = 50.0  # WP_RADIUS, m
    loiter_radius: float = 60.0  # WP_LOITER_RAD, m
    min_turn_radius: float = 50.0  # aircraft limit (SIM_TURN_RAD), m
    roll_tau_s: float = 0.3
    roll_rate_dps: float = 0.0  # 0: no limit
    turn_gain: float = 1.0
    wind_speed: float = 0.0  # SIM_WIND_SPD, m/s, at every height
    wind_from_deg: float = 0.0  # SIM_WIND_DIR, compass direction it blows from
    l1: guidance.L1Params = field(default_factory=guidance.L1Params)


@dataclass
class _Loiter:
    direction: int  # +1 clockwise, -1 counter-clockwise
    radius: float  # commanded (unscaled), m
    total_cd: float = 0.0
    sum_cd: float = 0.0
    old_bearing_cd: float = 0.0
    started_at: float | None = None  # sim time the aircraft reached the circle
    primary_done: bool = False
    xtrack: bool = False
    hold_s: float = 0.0  # LOITER_TIME


class Autopilot:
    def __init__(self, plane: LocalPlane, home: tuple[float, float, float],
                 start: aircraft.AircraftState, nav: NavSettings):
        self.plane = plane
        self.home = home  # lat, lon, alt (AMSL)
        self.nav = nav
        self._start = start
        self.events: list[tuple] = []  # ("reached", seq) | ("text", severity, text) | ("current", seq)
        self.items: list[Item] = []  # seq 1..n at index 0..n-1
        self.fence: list[Item] = []
        self._polygons: list[tuple[int, list]] = []
        self.reset()

    # -- lifecycle --------------------------------------------------------------------

    def reset(self) -> None:
        """Back to the start state, disarmed (after boot or a restart)."""
        s = self._start
        self.state = aircraft.AircraftState(s.e, s.n, s.alt, s.psi, self.nav.airspeed * guidance.eas2tas(s.alt))
        self._hold_start()
        self.t = 0.0
        self.armed = False
        self.mode = MODES["MANUAL"]
        self.current_seq = 1
        self.running = False  # a nav command is loaded and the mission is active
        self.completed = False
        self._kind: int | None = None
        self.prev_wp = self.state.pos
        self.next_wp = self.state.pos
        self.target_alt = self.state.alt
        self._loiter: _Loiter | None = None
        self._wp_accept = 0.0
        self._wp_passby = 0.0
        self._next_turn_deg = 90.0
        self._jumps: dict[int, int] = {}
        self.airspeed = self.nav.airspeed
        self.min_groundspeed = 0.0
        self._breached: set[int] = set()
        self.breach_count = 0

    def set_mission(self, items: list[Item]) -> None:
        """A new mission was stored: flying AUTO carries on at the current item if it
        still exists; otherwise the mission (re)starts from its first item."""
        self.items = list(items)
        self._jumps.clear()
        if self.running and self.mode == MODES["AUTO"] and 1 <= self.current_seq <= len(self.items):
            self._advance(self.current_seq)
            return
        was_flying = self.running and self.mode == MODES["AUTO"]
        self.running = False
        self.completed = False
        self.current_seq = 1
        if was_flying:
            self._enter_auto()  # the current item is gone: start the new mission

    def set_fence(self, items: list[Item]) -> None:
        self.fence = list(items)
        self._breached.clear()
        # exclusion polygons in east/north metres, computed once (the fence is tested every step)
        self._polygons = [(seq, [self._item_en(v) for v in run]) for seq, run in polygons(self.fence)
                          if run[0].command == C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION]

    # -- commands from the ground ----------------------------------------------------------

    def set_mode(self, mode: int) -> bool:
        if mode not in MODE_NAMES or mode == MODES["INITIALISING"]:
            return False
        entering_auto = mode == MODES["AUTO"] and self.mode != MODES["AUTO"]
        self.mode = mode
        if mode == MODES["RTL"]:
            self._begin_loiter_at(self._home_en(), self.nav.loiter_radius, 1)
            self.target_alt = self.home[2] + RTL_ALT_REL_M
        elif mode in LOITERING_MODES:
            self._begin_loiter_at(self.state.pos, self.nav.loiter_radius, 1)
        if entering_auto:
            self._enter_auto()
        return True

    def _enter_auto(self) -> None:
        # ModeAuto: start_or_resume() carries on from the current item, or from the
        # start once the mission has completed; with no mission ArduPlane goes to RTL.
        if not self.items:
            self.events.append(("text", C.MAV_SEVERITY_INFO, "Aircraft in auto without a running mission"))
            self.set_mode(MODES["RTL"])
            return
        if self.completed:
            self.current_seq, self.completed = 1, False
            self._jumps.clear()
        self.next_wp = self.state.pos  # AUTO starts its first leg from here
        self._advance(self.current_seq)

    def arm(self, on: bool) -> None:
        self.armed = on

    def start_mission(self, first: int = 1) -> None:
        """MAV_CMD_MISSION_START: switch to AUTO, which starts (or resumes) the mission.

        Already flying the mission in AUTO, it carries on; a completed mission starts
        again from `first`.
        """
        if self.mode == MODES["AUTO"] and self.running:
            return
        if self.mode == MODES["AUTO"] or self.completed:
            self.current_seq, self.completed = max(1, first), False
            self._jumps.clear()
        self.mode = MODES["AUTO"]
        self._enter_auto()

    def set_current(self, seq: int, reset_origin: bool = False) -> bool:
        """Make `seq` the current item. `reset_origin` (the MISSION_SET_CURRENT message, as
        ArduPlane handles it): the new leg is tracked from where the aircraft is, not from the
        waypoint it was flying to, as MAV_CMD_DO_SET_MISSION_CURRENT does."""
        if not 1 <= seq <= len(self.items):
            return False
        self.current_seq = seq
        if self.mode == MODES["AUTO"]:
            if reset_origin:
                self.next_wp = self.state.pos
            self._advance(seq)
        else:
            self.events.append(("current", seq))
        return True

    def change_speed(self, speed_type: int, speed: float) -> bool:
        """A speed <= 0 leaves the speed as it is; False (refused) for one too fast to fly."""
        if speed > AIRSPEED_MAX_MPS:
            return False
        if speed <= 0:
            return True
        if speed_type == 0:
            self.airspeed = speed
        elif speed_type == 1:
            self.min_groundspeed = speed
        return True

    # -- simulation ----------------------------------------------------------------------

    def step(self, dt: float) -> None:
        self.t += dt
        if not self.armed:
            self._hold_start()
            return
        s = self.state
        self._blow(s)
        s.speed = self.airspeed * self._eas2tas()
        shortfall = self.min_groundspeed - s.ground_speed
        if shortfall > 0:
            s.speed += shortfall
        accel = self._guidance()
        lim = aircraft.Limits(self.nav.min_turn_radius, self.nav.roll_tau_s, self.nav.roll_rate_dps,
                              turn_gain=self.nav.turn_gain)
        aircraft.step(s, lim, dt, accel, self.target_alt)
        self._check_fence()

    def _blow(self, s: aircraft.AircraftState) -> None:
        """The wind vector from SIM_WIND_SPD / SIM_WIND_DIR (they may change at any time)."""
        if self.nav.wind_speed == 0:
            s.wind_e = s.wind_n = 0.0  # exactly calm (WIND then reports -180 degrees, as ArduPlane)
            return
        towards = math.radians(90.0 - self.nav.wind_from_deg) + math.pi  # maths angle it blows towards
        s.wind_e = self.nav.wind_speed * math.cos(towards)
        s.wind_n = self.nav.wind_speed * math.sin(towards)

    def _hold_start(self) -> None:
        """Disarmed: held at the start state, its ground course the start course in the current wind."""
        s = self.state
        self._blow(s)
        s.crab_into_wind(self._start.psi)

    def _guidance(self) -> float:
        mode = self.mode
        if mode == MODES["AUTO"]:
            if not self.running:
                return 0.0
            return self._auto()
        if mode == MODES["RTL"] or mode in LOITERING_MODES:
            return self._loiter_nav(self._loiter, self.next_wp)
        return 0.0  # manual and stabilised modes: wings level

    # -- AUTO ---------------------------------------------------------------------------

    def _advance(self, seq: int) -> None:
        """Run DO items from `seq` on and load the next navigation item (advance_current_nav_cmd)."""
        hops = 0
        while 1 <= seq <= len(self.items):
            item = self.items[seq - 1]
            if item.command == C.MAV_CMD_DO_JUMP:
                target, times = int(item.param1), int(item.param2)
                if not 1 <= target <= len(self.items) or hops > 64:
                    break
                done = self._jumps.get(seq, 0)
                if times < 0 or done < times:
                    self._jumps[seq] = done + 1
                    hops += 1
                    seq = target
                else:
                    seq += 1
                continue
            if item.command <= NAV_LAST:
                self._start_nav(seq, item)
                return
            self._do(item)
            self.events.append(("reached", seq))
            seq += 1
        self._complete()

    def _start_nav(self, seq: int, item: Item) -> None:
        self.current_seq = seq
        self.running = True
        self._kind = item.command
        self.events.append(("current", seq))
        if item.command == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.running = False
            self.set_mode(MODES["RTL"])
            return
        loc = self._item_en(item)
        # set_next_WP: the new leg starts where the last one was aimed.
        self.prev_wp, self.next_wp = self.next_wp, loc
        self.target_alt = self._item_alt(item)
        self._loiter = None
        cmd = item.command
        if cmd == C.MAV_CMD_NAV_WAYPOINT:
            self._wp_accept = item.param2
            self._wp_passby = item.param3
            self._next_turn_deg = self._turn_angle(seq, loc)
        elif cmd == C.MAV_CMD_NAV_LOITER_TURNS:
            lo = _Loiter(-1 if item.param3 < 0 else 1, abs(item.param3), xtrack=item.param4 > 0)
            lo.total_cd = item.param1 * 36000.0
            self._loiter = lo
        elif cmd == C.MAV_CMD_NAV_LOITER_UNLIM:
            self._loiter = _Loiter(-1 if item.param3 < 0 else 1, abs(item.param3))
        elif cmd == C.MAV_CMD_NAV_LOITER_TIME:
            self._loiter = _Loiter(-1 if item.param3 < 0 else 1, 0.0, xtrack=item.param4 > 0,
                                   hold_s=item.param1)
        elif cmd == C.MAV_CMD_NAV_LOITER_TO_ALT:
            self._loiter = _Loiter(-1 if item.param2 < 0 else 1, abs(item.param2), xtrack=item.param4 > 0)

    def _auto(self) -> float:
        cmd = self._kind
        if cmd == C.MAV_CMD_NAV_WAYPOINT or cmd == C.MAV_CMD_NAV_LAND:
            accel, done = self._waypoint()
        elif cmd in (C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT):
            accel = guidance.waypoint_accel(self.nav.l1, self.state.pos, self.state.vel,
                                            self.prev_wp, self.next_wp)
            done = abs(self.state.alt - self.target_alt) < 5.0
        elif self._loiter is not None:
            accel = self._loiter_nav(self._loiter, self.next_wp)
            done = self._loiter_done(self._loiter)
        else:
            accel, done = 0.0, True
        if done:
            seq = self.current_seq
            self.events.append(("reached", seq))
            if cmd == C.MAV_CMD_NAV_LAND:
                self.events.append(("text", C.MAV_SEVERITY_INFO, "Landed"))
                self.armed = False
                self.running = False
                return 0.0
            self._advance(seq + 1)
        return accel

    def _waypoint(self) -> tuple[float, bool]:
        s = self.state
        target = self.next_wp
        if self._wp_passby > 0 and dist(self.prev_wp, target) > 0:
            d = dist(self.prev_wp, target)
            ux, uy = (target[0] - self.prev_wp[0]) / d, (target[1] - self.prev_wp[1]) / d
            target = (target[0] + ux * self._wp_passby, target[1] + uy * self._wp_passby)
        accel = guidance.waypoint_accel(self.nav.l1, s.pos, s.vel, self.prev_wp, target)
        if self._wp_accept > 0:
            accept = self._wp_accept
        elif self._wp_passby == 0:
            accept = guidance.turn_distance(self.nav.l1, self.nav.wp_radius, self._next_turn_deg,
                                            s.ground_speed, self._eas2tas())
        else:
            accept = 0.0
        d = dist(s.pos, target)
        seq = self.current_seq
        if d <= accept:
            self.events.append(("text", C.MAV_SEVERITY_INFO, f"Reached waypoint #{seq} dist {d:.0f}m"))
            return accel, True
        if _proportion(s.pos, self.prev_wp, target) >= 1.0:
            self.events.append(("text", C.MAV_SEVERITY_INFO, f"Passed waypoint #{seq} dist {d:.0f}m"))
            return accel, True
        return accel, False

    def _turn_angle(self, seq: int, loc) -> float:
        """Course change at this waypoint, for the default acceptance distance; 90 if unknown."""
        nxt = self._next_nav_location(seq + 1)
        if nxt is None or dist(loc, nxt) < 1e-3 or dist(self.prev_wp, loc) < 1e-3:
            return 90.0
        return abs(wrap_180_cd(bearing_cd(loc, nxt) - bearing_cd(self.prev_wp, loc))) / 100.0

    def _next_nav_location(self, seq: int):
        while 1 <= seq <= len(self.items):
            item = self.items[seq - 1]
            if item.command <= NAV_LAST:
                if item.x == 0 and item.y == 0:
                    return None
                return self._item_en(item)
            seq += 1
        return None

    # -- loiters ----------------------------------------------------------------------------

    def _begin_loiter_at(self, center, radius: float, direction: int) -> None:
        self.prev_wp, self.next_wp = self.state.pos, center
        self._loiter = _Loiter(direction, radius)

    def _loiter_nav(self, lo: _Loiter | None, center) -> float:
        """update_loiter(): head for the circle along the track while far, then circle it."""
        s = self.state
        if lo is None:
            return 0.0
        radius = lo.radius if lo.radius > 1 else abs(self.nav.loiter_radius)
        if lo.started_at is None and dist(s.pos, center) > 3.0 * radius:
            accel = guidance.waypoint_accel(self.nav.l1, s.pos, s.vel, self.prev_wp, center)
            on_circle = False
        else:
            flown = self.flown_radius(radius)
            demand = guidance.loiter_accel(self.nav.l1, s.pos, s.vel, center, flown, lo.direction)
            accel, on_circle = demand.accel, demand.on_circle
        if lo.started_at is None and (on_circle or _proportion(s.pos, self.prev_wp, center) > 1.0):
            lo.started_at = self.t
        self._loiter_angle_update(lo, center, on_circle)
        return accel

    def flown_radius(self, radius: float) -> float:
        """The radius actually flown for a commanded one (L1 loiter_radius scaling)."""
        if self.nav.profile != "ardupilot-plane":
            return radius
        return guidance.loiter_radius(self.nav.l1, radius, self.airspeed, self._eas2tas())

    def _loiter_angle_update(self, lo: _Loiter, center, on_circle: bool) -> None:
        bearing = bearing_cd(self.state.pos, center)
        if lo.sum_cd == 0 and not on_circle:
            delta = 0.0  # counting starts on the circle
        elif lo.sum_cd == 0:
            delta = 1.0
        else:
            delta = wrap_180_cd(bearing - lo.old_bearing_cd)
        lo.old_bearing_cd = bearing
        lo.sum_cd += delta * lo.direction

    def _loiter_done(self, lo: _Loiter) -> bool:
        cmd = self._kind
        if cmd == C.MAV_CMD_NAV_LOITER_UNLIM:
            return False
        if not lo.primary_done:
            if cmd == C.MAV_CMD_NAV_LOITER_TURNS:
                primary = lo.sum_cd > lo.total_cd and lo.sum_cd > 1
            elif cmd == C.MAV_CMD_NAV_LOITER_TIME:
                primary = lo.started_at is not None and self.t - lo.started_at >= lo.hold_s
            else:  # LOITER_TO_ALT
                primary = lo.started_at is not None and abs(self.state.alt - self.target_alt) < 5.0
            if not primary:
                return False
            lo.primary_done = True
            return self._loiter_heading(lo, init=True)
        return self._loiter_heading(lo, init=False)

    def _loiter_heading(self, lo: _Loiter, init: bool) -> bool:
        """verify_loiter_heading(): leave once pointing at the next waypoint.

        Every loiter waits for the heading, whatever param4 says; the flag (loiter_xtrack)
        only decides where the next leg is tracked from: the exit point, or the loiter's centre.
        """
        nxt = self._next_nav_location(self.current_seq + 1)
        # ModeLoiter::isHeadingLinedUp: a next waypoint within WP_LOITER_RAD + 5 % of the centre
        # could never be pointed at from the circle, so the loiter ends at once.
        if nxt is None or dist(self.next_wp, nxt) < 1.05 * abs(self.nav.loiter_radius):
            return True
        s = self.state
        bearing = bearing_cd(s.pos, nxt)
        heading = math.degrees(math.atan2(s.vel[0], s.vel[1])) * 100.0
        err = wrap_180_cd(bearing - heading)
        if init:
            lo.sum_cd = 0.0
        widened = 1000.0 * (lo.sum_cd // 36000.0)
        if abs(err) <= 1000.0 + widened:
            if lo.xtrack:
                self.next_wp = s.pos  # the next leg is tracked from the exit point
            return True
        return False

    # -- DO items, completion, fence ----------------------------------------------------

    def _do(self, item: Item) -> None:
        if item.command == C.MAV_CMD_DO_CHANGE_SPEED:
            self.change_speed(int(item.param1), item.param2)

    def _complete(self) -> None:
        self.running = False
        self.completed = True
        self.events.append(("text", C.MAV_SEVERITY_INFO, "Mission complete, changing mode to RTL"))
        self.set_mode(MODES["RTL"])

    def _check_fence(self) -> None:
        """Exclusion circles and polygons, as AC_PolyFence_loader::breached tests them; a breach
        and its clearing are announced once each (STATUSTEXT), by the zone's first item."""
        zones = [(seq, "circle", dist(self.state.pos, self._item_en(item)) < item.param1)
                 for seq, item in enumerate(self.fence) if item.command == C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION]
        zones += [(seq, "polygon", _inside(self.state.pos, ring)) for seq, ring in self._polygons]
        for seq, kind, inside in zones:
            if inside and seq not in self._breached:
                self._breached.add(seq)
                self.breach_count += 1
                self.events.append(("text", C.MAV_SEVERITY_WARNING, f"fence breach: {kind} {seq}"))
            elif not inside and seq in self._breached:
                self._breached.discard(seq)
                self.events.append(("text", C.MAV_SEVERITY_INFO, f"fence breach cleared: {kind} {seq}"))

    @property
    def breached(self) -> bool:
        return bool(self._breached)

    # -- helpers -----------------------------------------------------------------------------

    def _eas2tas(self) -> float:
        return guidance.eas2tas(self.state.alt)

    @property
    def eas(self) -> float:
        """Equivalent airspeed now (VFR_HUD.airspeed): true airspeed / EAS2TAS."""
        return self.state.speed / self._eas2tas()

    def _home_en(self):
        return self.plane.to_en(self.home[0], self.home[1])

    def _item_en(self, item: Item):
        if item.x == 0 and item.y == 0:
            return self.state.pos  # ArduPilot: lat/lon 0 means "here"
        return self.plane.to_en(item.lat, item.lon)

    def _item_alt(self, item: Item) -> float:
        if item.frame in (C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT, C.MAV_FRAME_MISSION):
            return item.z
        return self.home[2] + item.z  # relative (terrain treated as flat ground at home)


def _proportion(pos, a, b) -> float:
    """Location::line_path_proportion: how far along a->b the aircraft is (1 = abeam b)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    d2 = dx * dx + dy * dy
    if d2 < 1e-9:
        return 1.0
    return ((pos[0] - a[0]) * dx + (pos[1] - a[1]) * dy) / d2


def _inside(p: tuple[float, float], ring: list[tuple[float, float]]) -> bool:
    """Even-odd rule (AP_Math's Polygon_outside, on east/north metres here)."""
    x, y = p
    inside = False
    for (x1, y1), (x2, y2) in zip(ring, ring[1:] + ring[:1]):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside
