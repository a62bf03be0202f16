"""Vehicle profiles: what an autopilot stores of each mission item, and how it flies loiters.

`ardupilot-plane` models ArduPlane (see docs/mavlink.md for the source files):
  - LOITER_TURNS turns: strictly between 0 and 1 kept in steps of 1/256 (rounded down);
    1 or more truncated to a whole number, at most 255 (AP_Mission.cpp / AP_Mission.h
    `get_loiter_turns`).
  - LOITER_TURNS radius: whole metres up to 255 m, tens of metres (truncated) above, at
    most 2,550 m; the sign (direction) survives; param4 is reduced to a 0/1 flag.
  - NAV_WAYPOINT: only the acceptance radius (param2) and pass-by distance (param3)
    are kept, each as a whole number of metres up to 255.
  - Loiter radii are flown enlarged by EAS2TAS^2 unless NAVL1_LIM_BANK > 0
    (AP_L1_Control.cpp `loiter_radius`).
  - An airframe that turns less than its bank implies (`turn_gain` < 1, measured: the lateral
    acceleration it achieves over g tan(roll)) flies every loiter wide: L1's circle law
    (AP_L1_Control.cpp `update_loiter`) makes up the shortfall from the radial error, with gain
    (2 pi / NAVL1_PERIOD)^2, so a commanded radius r0 is flown at r = (r0 + sqrt(r0^2 + 4c)) / 2,
    c = V^2 (1 / turn_gain - 1) / (2 pi / NAVL1_PERIOD)^2 (docs/mavlink.md "Turn deficit").
`generic` keeps every MAVLink field exactly (as float32 on the wire) and flies radii as sent.

`Profile.limits` states the same facts as a `gcs.vehicle.VehicleLimits` for the planner.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.mavlink.items import FENCE, NAV_COMMANDS, MissionItem, f32
from gcs.vehicle import RadiusStep, VehicleLimits

GRAVITY = 9.80665
# ISA troposphere (AP_Baro uses the same lapse-rate model for EAS2TAS).
ISA_T0_K = 288.15
ISA_LAPSE_K_PER_M = 0.0065
ISA_DENSITY_EXPONENT = GRAVITY / (287.05287 * ISA_LAPSE_K_PER_M) - 1.0  # 4.2559

PROFILE_NAMES = ("ardupilot-plane", "generic")

# Mission items a vehicle stores, home (item 0) included. ArduPlane keeps each item in a 15-byte
# record after a 4-byte version word, so it holds (mission area - 4) // 15 items
# (AP_Mission.cpp `num_commands_max`). On 16 KiB-storage boards (Pixhawk-class, the layouts with
# STORAGE_NUM_AREAS 15 in StorageManager.cpp) the plane layout gives the mission
# 2506 + 2132 + 5204 = 9842 bytes: 655 items (that file's comment still says 724, from an
# older layout). Boards with 32 KiB store more and an SD card (BRD_SD_MISSION) more again;
# this is the common floor. `generic` is bounded by the MAVLink protocol itself
# (MISSION_COUNT and seq are uint16).
ARDUPLANE_MISSION_ITEMS = (2506 + 2132 + 5204 - 4) // 15  # 655
MAVLINK_ITEM_CAPACITY = 65535
# Fence storage on the same boards: the fixed-wing layout's StorageFence areas, 160 + 256 + 256 =
# 672 bytes; AC_PolyFence_loader::max_items() allows 672 / 8 = 84 items (its comment: "84 items on
# PixHawk"), and fence_storage_space_required() must fit the bytes (gcs.mavlink.mission.fence_bytes).
ARDUPLANE_FENCE_BYTES = 160 + 256 + 256
ARDUPLANE_FENCE_ITEMS = ARDUPLANE_FENCE_BYTES // 8  # 84
# ArduPlane's defaults for AIRSPEED_MIN / AIRSPEED_MAX (ARSPD_FBW_MIN / _MAX before 4.5).
ARDUPLANE_AIRSPEED_MIN = 9.0
ARDUPLANE_AIRSPEED_MAX = 22.0
# ArduPlane's defaults for ROLL_LIMIT_DEG (LIM_ROLL_CD before 4.5) and NAVL1_PERIOD.
ARDUPLANE_ROLL_LIMIT_DEG = 45.0
ARDUPLANE_L1_PERIOD_S = 17.0
ARDUPLANE_L1_DAMPING = 0.75  # NAVL1_DAMPING
ARDUPLANE_RADIUS_STEPS = (RadiusStep(step_m=1.0, up_to_m=255.0), RadiusStep(step_m=10.0, up_to_m=2550.0))


def eas2tas_sq(alt_amsl_m: float) -> float:
    """Density ratio rho0 / rho at an altitude in the ISA troposphere."""
    t = ISA_T0_K - ISA_LAPSE_K_PER_M * min(max(alt_amsl_m, -500.0), 11000.0)
    return (t / ISA_T0_K) ** (-ISA_DENSITY_EXPONENT)


@dataclass(frozen=True)
class Profile:
    name: str
    quantised: bool  # stores items the ArduPlane way
    lim_bank_deg: float = 0.0  # NAVL1_LIM_BANK; 0 (default) = radius scaled with altitude
    home_amsl_m: float = 0.0  # home ground elevation: mission altitudes are relative to it
    # The vehicle's EAS2TAS at the mission altitude when known (measured on the link, see
    # gcs/mavlink/airdata.py); None: ISA at home_amsl_m + the altitude.
    eas2tas: float | None = None
    # The airframe's turn: lateral acceleration achieved over g tan(roll), in steady turns (1: as
    # a coordinated turn; measured on the vehicle, e.g. 0.73 for ArduPlane SITL's plane model).
    turn_gain: float = 1.0
    l1_period_s: float = ARDUPLANE_L1_PERIOD_S  # NAVL1_PERIOD
    roll_limit_deg: float = ARDUPLANE_ROLL_LIMIT_DEG  # ROLL_LIMIT_DEG
    auto_mode: int = 10  # custom_mode of AUTO (ArduPlane)
    item_capacity: int = MAVLINK_ITEM_CAPACITY  # mission items it stores, home included

    # --- how the vehicle flies a loiter ---------------------------------------------
    def scales_radius(self) -> bool:
        return self.quantised

    def eas2tas_at(self, alt_rel_m: float) -> float:
        return self.eas2tas if self.eas2tas is not None else math.sqrt(eas2tas_sq(self.home_amsl_m + alt_rel_m))

    def flown_radius(self, commanded_m: float, alt_rel_m: float, airspeed_mps: float,
                     ground_speed_mps: float | None = None) -> float:
        """Radius flown for a commanded loiter radius (AP_L1_Control::loiter_radius), widened by
        the airframe's turn deficit (`widened`) at `ground_speed_mps` (L1 turns on the ground
        velocity; in wind the arc's `arc_widening_speed`), by default the true airspeed."""
        r = self._l1_radius(commanded_m, alt_rel_m, airspeed_mps)
        if not self.quantised:
            return r
        return self.widened(r, ground_speed_mps or airspeed_mps * self.eas2tas_at(alt_rel_m))

    def widened(self, radius_m: float, speed_mps: float) -> float:
        """Where L1 settles circling `radius_m` at `speed_mps` (true airspeed; ground speed in calm).

        In steady state on a circle the aircraft is x outside it, with turn_gain x (Kx x + V^2 / r)
        = V^2 / r and r = radius + x (update_loiter: PD on the radial error plus V^2 / (radius + x)),
        so r^2 - radius r - c = 0 with c = V^2 (1 / turn_gain - 1) / Kx, Kx = (2 pi / NAVL1_PERIOD)^2.
        """
        if self.turn_gain >= 1.0 or radius_m <= 0.0:
            return radius_m
        c = self._widening_m2(speed_mps)
        return 0.5 * (radius_m + math.sqrt(radius_m * radius_m + 4.0 * c))

    def _widening_m2(self, speed_mps: float) -> float:
        if self.turn_gain >= 1.0:
            return 0.0
        return speed_mps ** 2 * (1.0 / self.turn_gain - 1.0) / (2.0 * math.pi / self.l1_period_s) ** 2

    def bank_deg(self, radius_m: float, speed_mps: float) -> float:
        """The bank this airframe holds on a circle of `radius_m` at `speed_mps` over the ground:
        atan(V^2 / (g R turn_gain)), what ROLL_LIMIT_DEG must allow."""
        return math.degrees(math.atan(speed_mps ** 2 / (GRAVITY * radius_m * min(self.turn_gain, 1.0))))

    def l1_min_radius(self, speed_mps: float) -> float | None:
        """The tightest circle L1 holds when it flies outside its commanded circle (turn_gain < 1):
        there it demands the smaller of its circle and capture accelerations, and the capture one is
        4 pi zeta V / NAVL1_PERIOD at most (update_loiter, K_L1 V^2 / L1 with L1 = zeta P V / pi), of
        which the airframe achieves turn_gain. None when loiters are flown as commanded."""
        if self.turn_gain >= 1.0 or not self.quantised:
            return None
        return speed_mps * self.l1_period_s / (4.0 * math.pi * ARDUPLANE_L1_DAMPING * self.turn_gain)

    def _l1_radius(self, commanded_m: float, alt_rel_m: float, airspeed_mps: float) -> float:
        r = abs(commanded_m)
        if not self.scales_radius():
            return r
        e2 = self.eas2tas_at(alt_rel_m) ** 2  # AP_L1_Control uses the AHRS's own EAS2TAS
        bank = min(max(self.lim_bank_deg, 0.0), 89.0)
        lat_acc = math.tan(math.radians(bank)) * GRAVITY
        if bank == 0.0 or airspeed_mps <= 0.0 or lat_acc == 0.0:
            return r * e2
        sea_level_radius = airspeed_mps ** 2 / lat_acc
        if sea_level_radius > r:
            return r * e2
        return max(sea_level_radius * e2, r)

    def limits(self, alt_rel_m: float = 0.0, *, airspeed_min_mps: float | None = None,
               airspeed_max_mps: float | None = None, speed_mps: float | None = None) -> VehicleLimits:
        """What the planner must know about this vehicle flying at `alt_rel_m` above home.

        Airspeed limits default to ArduPlane's parameter defaults for `ardupilot-plane`
        (pass the vehicle's own AIRSPEED_MIN / AIRSPEED_MAX when known) and to none for `generic`.
        With a turn deficit (turn_gain < 1) and the planned true airspeed `speed_mps`, the limits
        carry the loiter widening, so circles are planned on radii that fly as stored loiters.
        """
        if not self.quantised:
            return VehicleLimits(profile=self.name, airspeed_min_mps=airspeed_min_mps,
                                 airspeed_max_mps=airspeed_max_mps)
        scale = self.eas2tas_at(alt_rel_m) ** 2 if self.lim_bank_deg == 0.0 else 1.0
        return VehicleLimits(
            profile=self.name, loiter_radius_steps=ARDUPLANE_RADIUS_STEPS, loiter_radius_scale=scale,
            loiter_widening_m2=self._widening_m2(speed_mps) if speed_mps else 0.0,
            mission_items=ARDUPLANE_MISSION_ITEMS, fence_items=ARDUPLANE_FENCE_ITEMS,
            fence_bytes=ARDUPLANE_FENCE_BYTES,
            airspeed_min_mps=ARDUPLANE_AIRSPEED_MIN if airspeed_min_mps is None else airspeed_min_mps,
            airspeed_max_mps=ARDUPLANE_AIRSPEED_MAX if airspeed_max_mps is None else airspeed_max_mps)

    # --- what the vehicle stores ----------------------------------------------------
    def stored_turns(self, turns: float) -> float:
        if not self.quantised:
            return f32(turns)
        if 0.0 < turns < 1.0:
            return _u8(turns * 256.0) / 256.0
        return float(_u8(turns))

    def stored_radius(self, radius_m: float) -> float:
        """Signed loiter radius as read back."""
        if not self.quantised:
            return f32(radius_m)
        a = abs(radius_m)
        stored = float(_u8(a)) if a <= 255.0 else float(_u8(a * 0.1) * 10)
        return math.copysign(stored, radius_m) if stored else 0.0

    def radius_representable(self, radius_m: float) -> bool:
        return radius_m != 0.0 and self.stored_radius(radius_m) == f32(radius_m)

    def candidate_radii(self, approx_m: float) -> list[float]:
        """Storable radii around `approx_m` (the nearest below and above)."""
        if not self.quantised:
            return [f32(approx_m)]
        out = set()
        for step in (s.step_m for s in ARDUPLANE_RADIUS_STEPS):  # whole metres to 255 m, tens above
            lo = math.floor(approx_m / step) * step
            out |= {lo, lo + step}
        top = ARDUPLANE_RADIUS_STEPS[-1].up_to_m
        return sorted(r for r in out if 0 < r <= top and self.radius_representable(r))

    def stored(self, item: MissionItem) -> MissionItem:
        """The item as a download from this vehicle returns it (home excepted)."""
        p = [f32(item.param1), f32(item.param2), f32(item.param3), f32(item.param4)]
        frame, z = item.frame, f32(item.z)
        if item.mission_type == FENCE:
            # Fences keep position and radius only (AC_PolyFence_loader).
            return replace(item, frame=mavlink.MAV_FRAME_GLOBAL, param1=p[0], param2=0.0, param3=0.0, param4=0.0,
                           z=0.0, current=0, autocontinue=1)
        if self.quantised:
            # AP_Mission keeps altitude in whole centimetres (float32 metres * 100, truncated).
            z = f32(int(np.float32(item.z) * np.float32(100.0)) * 0.01)
            if item.command == mavlink.MAV_CMD_NAV_LOITER_TURNS:
                p = [self.stored_turns(p[0]), 0.0, self.stored_radius(p[2]), 1.0 if p[3] > 0 else 0.0]
            elif item.command == mavlink.MAV_CMD_NAV_WAYPOINT:
                p = [0.0, float(_u8(p[1])), float(_u8(p[2])), 0.0]
            elif item.command == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
                r = float(min(65535, int(abs(p[2]))))
                p = [0.0, 0.0, -r if p[2] < 0 else r, 0.0]
            elif item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
                p = [float(_u8(p[0])), p[1], p[2], 0.0]
            if item.command not in NAV_COMMANDS:  # no location: returned as zeros, frame GLOBAL
                return replace(item, frame=mavlink.MAV_FRAME_GLOBAL, param1=p[0], param2=p[1], param3=p[2], param4=p[3],
                               x=0, y=0, z=0.0, current=0, autocontinue=1)
        return replace(item, frame=frame, param1=p[0], param2=p[1], param3=p[2], param4=p[3], z=z,
                       current=0)


def _u8(v: float) -> int:
    """C float -> uint8 as MIN(255, v) stores it: truncated, negatives saturate to 0."""
    return int(min(255.0, max(0.0, v)))


def get_profile(name: str = "ardupilot-plane", *, lim_bank_deg: float = 0.0,
                home_amsl_m: float = 0.0, eas2tas: float | None = None, turn_gain: float = 1.0,
                l1_period_s: float = ARDUPLANE_L1_PERIOD_S,
                roll_limit_deg: float = ARDUPLANE_ROLL_LIMIT_DEG) -> Profile:
    from gcs.errors import ScenarioError
    if name not in PROFILE_NAMES:
        raise ScenarioError([("profile", f"unknown vehicle profile {name!r}; "
                                         f"choose one of {', '.join(PROFILE_NAMES)}")])
    if not 0.0 <= lim_bank_deg <= 89.0:
        raise ScenarioError([("lim_bank_deg", "NAVL1_LIM_BANK must be within 0..89 degrees")])
    if not 0.3 <= turn_gain <= 1.0:
        raise ScenarioError([("turn_gain", "the airframe's turn gain (lateral acceleration achieved over "
                                           "g tan(roll)) must be within 0.3..1")])
    if not 1.0 <= l1_period_s <= 60.0:
        raise ScenarioError([("l1_period_s", "NAVL1_PERIOD must be within 1..60 s")])
    if not 5.0 <= roll_limit_deg <= 89.0:
        raise ScenarioError([("roll_limit_deg", "ROLL_LIMIT_DEG must be within 5..89 degrees")])
    plane = name == "ardupilot-plane"
    return Profile(name, quantised=plane, lim_bank_deg=lim_bank_deg, home_amsl_m=home_amsl_m, eas2tas=eas2tas,
                   turn_gain=turn_gain, l1_period_s=l1_period_s, roll_limit_deg=roll_limit_deg,
                   item_capacity=ARDUPLANE_MISSION_ITEMS if plane else MAVLINK_ITEM_CAPACITY)


def upload_limits(name: str, alt_rel_m: float, *, lim_bank_deg: float = 0.0, home_amsl_m: float = 0.0,
                  eas2tas: float | None = None, turn_gain: float = 1.0, l1_period_s: float = ARDUPLANE_L1_PERIOD_S,
                  speed_mps: float | None = None) -> VehicleLimits:
    """The limits a plan made for an upload to this vehicle is planned for (`gcs upload` and
    `gcs demo` with a scenario, the live loop): the profile's loiter radius steps and scaling
    and its storage, so every arc, the wind's enlarged turns included, is a stored loiter.

    No airspeed bounds: the profile's are ArduPlane's parameter defaults, not the vehicle's
    own AIRSPEED_MIN / AIRSPEED_MAX, so the speed is not refused here; the mission report
    warns when the commanded airspeed is outside them (gcs.mavlink.mission `_speed_report`).
    With a turn deficit (`turn_gain` < 1) and the planned true airspeed `speed_mps`, circles are
    planned on the radii stored loiters settle at (`Profile.limits`).
    """
    prof = get_profile(name, lim_bank_deg=lim_bank_deg, home_amsl_m=home_amsl_m, eas2tas=eas2tas,
                       turn_gain=turn_gain, l1_period_s=l1_period_s)
    limits = prof.limits(alt_rel_m, speed_mps=speed_mps)
    return limits.model_copy(update={"airspeed_min_mps": None, "airspeed_max_mps": None})
