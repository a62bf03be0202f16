"""How the vehicle stores mission and fence items, per profile.

`ardupilot-plane` packs items the way ArduPlane's AP_Mission does
(libraries/AP_Mission/AP_Mission.cpp, ``mavlink_int_to_mission_cmd`` on upload and
``mission_cmd_to_mavlink_int`` on download), so that what is read back is what
ArduPlane would return. `generic` keeps every field as sent.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .wire import mavlink

PROFILES = ("ardupilot-plane", "generic")

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE

# Capacity, home included: commands of 15 bytes each (ArduPilot's packed Mission_Command)
# behind a 4-byte header in the mission area. On 16 KiB-storage boards StorageManager.cpp's
# plane layout gives the mission 2506 + 2132 + 5204 = 9,842 bytes: 655 commands
# (AP_Mission::num_commands_max; that file's comment says 724, from an older layout).
MISSION_CAPACITY = (2506 + 2132 + 5204 - 4) // 15  # 655
# Fence: the plane layout's StorageFence areas, 160 + 256 + 256 = 672 bytes; at most 672 / 8 = 84
# items (AC_PolyFence_loader::max_items), and the fence must fit the bytes as
# fence_storage_space_required counts them (see check_fence).
FENCE_BYTES = 160 + 256 + 256
FENCE_CAPACITY = FENCE_BYTES // 8  # 84

# Location.alt is a 24-bit field in centimetres (AP_Mission LOCATION_ALT_MAX_M).
ALT_MAX_M = 83000

C = mavlink  # short alias for the MAV_CMD_* constants below

NAV_WITH_LOCATION = {
    C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TURNS,
    C.MAV_CMD_NAV_LOITER_TIME, C.MAV_CMD_NAV_LAND, C.MAV_CMD_NAV_TAKEOFF,
    C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT, C.MAV_CMD_NAV_LOITER_TO_ALT,
    C.MAV_CMD_DO_SET_HOME, C.MAV_CMD_DO_LAND_START,
}
PLANE_COMMANDS = NAV_WITH_LOCATION | {
    C.MAV_CMD_NAV_RETURN_TO_LAUNCH, C.MAV_CMD_CONDITION_DELAY, C.MAV_CMD_CONDITION_DISTANCE,
    C.MAV_CMD_DO_JUMP, C.MAV_CMD_DO_CHANGE_SPEED, C.MAV_CMD_DO_SET_SERVO,
}
FENCE_COMMANDS = {
    C.MAV_CMD_NAV_FENCE_RETURN_POINT, C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
    C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
}
ABSOLUTE_FRAMES = {C.MAV_FRAME_GLOBAL, C.MAV_FRAME_MISSION, C.MAV_FRAME_GLOBAL_INT}
RELATIVE_FRAMES = {C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
TERRAIN_FRAMES = {C.MAV_FRAME_GLOBAL_TERRAIN_ALT, C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}


class ItemRejected(Exception):
    """An item the vehicle refuses; `result` is the MAV_MISSION_RESULT to send back."""

    def __init__(self, result: int, reason: str):
        super().__init__(reason)
        self.result = result
        self.reason = reason


@dataclass(frozen=True)
class Item:
    """One mission or fence item as MISSION_ITEM_INT carries it (x/y = degrees * 1e7)."""

    seq: int
    command: int
    frame: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MISSION
    autocontinue: int = 1

    @classmethod
    def from_msg(cls, msg) -> "Item":
        """From MISSION_ITEM_INT, or legacy MISSION_ITEM (float degrees, converted as
        AP_Mission::convert_MISSION_ITEM_to_MISSION_ITEM_INT does, in float32)."""
        if msg.get_type() == "MISSION_ITEM":
            # `not <=` so NaN is refused too (AP_Mission's check_lat/check_lng).
            if not abs(msg.x) <= 90:
                raise ItemRejected(C.MAV_MISSION_INVALID_PARAM5_X, f"latitude {msg.x} out of range")
            if not abs(msg.y) <= 180:
                raise ItemRejected(C.MAV_MISSION_INVALID_PARAM6_Y, f"longitude {msg.y} out of range")
            x = int(np.float32(msg.x) * np.float32(1e7))
            y = int(np.float32(msg.y) * np.float32(1e7))
        else:
            x, y = int(msg.x), int(msg.y)
        return cls(seq=msg.seq, command=msg.command, frame=msg.frame, param1=msg.param1,
                   param2=msg.param2, param3=msg.param3, param4=msg.param4, x=x, y=y, z=msg.z,
                   mission_type=getattr(msg, "mission_type", MISSION),
                   autocontinue=msg.autocontinue)

    def to_item_int(self, target_system: int, target_component: int, current: int = 0):
        return mavlink.MAVLink_mission_item_int_message(
            target_system, target_component, self.seq, self.frame, self.command, current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4,
            self.x, self.y, self.z, self.mission_type)

    def to_item(self, target_system: int, target_component: int, current: int = 0):
        """Legacy MISSION_ITEM (float degrees), as AP_Mission converts for MISSION_REQUEST."""
        return mavlink.MAVLink_mission_item_message(
            target_system, target_component, self.seq, self.frame, self.command, current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4,
            self.x * 1e-7, self.y * 1e-7, self.z, self.mission_type)

    @property
    def lat(self) -> float:
        return self.x * 1e-7

    @property
    def lon(self) -> float:
        return self.y * 1e-7


def store(item: Item, profile: str) -> Item:
    """What the vehicle keeps (and later returns) for an uploaded item.

    Raises ItemRejected with the MAV_MISSION_RESULT ArduPilot would send.
    """
    _check_params(item)
    if item.mission_type == FENCE:
        return _store_fence(item)
    if profile == "generic":
        if item.command not in mavlink.enums["MAV_CMD"]:
            raise ItemRejected(C.MAV_MISSION_UNSUPPORTED, f"unknown command {item.command}")
        if item.command in NAV_WITH_LOCATION:
            _check_location(item)
        return item
    return _store_plane(item)


def home_item(lat: float, lon: float, alt_m: float) -> Item:
    """Item 0 as ArduPlane returns it: the vehicle's own home, frame GLOBAL (absolute)."""
    return Item(seq=0, command=C.MAV_CMD_NAV_WAYPOINT, frame=C.MAV_FRAME_GLOBAL,
                x=int(round(lat * 1e7)), y=int(round(lon * 1e7)), z=_f32(alt_m))


# -- ardupilot-plane packing -------------------------------------------------------

def _store_plane(item: Item) -> Item:
    cmd = item.command
    if cmd not in PLANE_COMMANDS:
        raise ItemRejected(C.MAV_MISSION_UNSUPPORTED, f"command {_cmd_name(cmd)} is not supported")
    p = (0.0, 0.0, 0.0, 0.0)
    if cmd == C.MAV_CMD_NAV_WAYPOINT:
        # Plane keeps acceptance radius (param2) and pass-by distance (param3) as
        # one byte each; the hold time (param1) is not stored.
        p = (0.0, float(_u8(item.param2)), float(_u8(item.param3)), 0.0)
    elif cmd == C.MAV_CMD_NAV_LOITER_TURNS:
        p = (_loiter_turns(item.param1), 0.0, _loiter_radius(item.param3),
             1.0 if item.param4 > 0 else 0.0)
    elif cmd == C.MAV_CMD_NAV_LOITER_UNLIM:
        r = float(min(int(abs(item.param3)), 0xFFFF))
        p = (0.0, 0.0, -r if item.param3 < 0 else r, 0.0)
    elif cmd == C.MAV_CMD_NAV_LOITER_TIME:
        p = (float(_u16(item.param1)), 0.0, -1.0 if item.param3 < 0 else 1.0,
             1.0 if item.param4 > 0 else 0.0)
    elif cmd == C.MAV_CMD_NAV_LOITER_TO_ALT:
        r = float(_u16(abs(item.param2)))
        p = (0.0, -r if item.param2 < 0 else r, 0.0, 1.0 if item.param4 > 0 else 0.0)
    elif cmd == C.MAV_CMD_NAV_LAND:
        p = (float(_u16(item.param1)), 0.0, 0.0, -1.0 if item.param4 < 0 else 1.0)
    elif cmd in (C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT, C.MAV_CMD_DO_SET_HOME):
        p = (float(_u16(item.param1)), 0.0, 0.0, 0.0)
    elif cmd == C.MAV_CMD_DO_CHANGE_SPEED:
        # speed_type is a byte; target speed and throttle are floats.
        p = (float(_u8(item.param1)), _f32(item.param2), _f32(item.param3), 0.0)
    elif cmd == C.MAV_CMD_DO_JUMP:
        p = (float(_u16(item.param1)), float(int(np.clip(item.param2, -32768, 32767))), 0.0, 0.0)
    elif cmd in (C.MAV_CMD_CONDITION_DELAY, C.MAV_CMD_CONDITION_DISTANCE):
        p = (_f32(item.param1), 0.0, 0.0, 0.0)
    elif cmd == C.MAV_CMD_DO_SET_SERVO:
        p = (float(_u8(item.param1)), float(_u16(item.param2)), 0.0, 0.0)
    if cmd in NAV_WITH_LOCATION:
        frame, x, y, z = _plane_location(item)
    else:
        frame, x, y, z = C.MAV_FRAME_GLOBAL, 0, 0, 0.0
    return Item(seq=item.seq, command=cmd, frame=frame, param1=p[0], param2=p[1], param3=p[2],
                param4=p[3], x=x, y=y, z=z, mission_type=MISSION, autocontinue=1)


def _loiter_turns(turns: float) -> float:
    """Turns in 0 < N < 1 are kept as N*256 in a byte (flag bit 1); others as a whole byte."""
    if 0.0 < turns < 1.0:
        return _u8(turns * 256.0) / 256.0
    return float(_u8(turns))


def _loiter_radius(radius: float) -> float:
    """Whole metres up to 255 m; above that tens of metres (flag bit 0), at most 2550 m."""
    a = abs(radius)
    stored = _u8(a) if a <= 255 else _u8(a * 0.1) * 10
    return -float(stored) if radius < 0 else float(stored)


def _plane_location(item: Item) -> tuple[int, int, int, float]:
    _check_location(item)
    if item.frame in ABSOLUTE_FRAMES:
        frame = C.MAV_FRAME_GLOBAL
    elif item.frame in RELATIVE_FRAMES:
        frame = C.MAV_FRAME_GLOBAL_RELATIVE_ALT
    elif item.frame in TERRAIN_FRAMES:
        frame = C.MAV_FRAME_GLOBAL_TERRAIN_ALT
    else:
        raise ItemRejected(C.MAV_MISSION_UNSUPPORTED_FRAME, f"frame {item.frame} is not supported")
    # Altitude is kept in whole centimetres (float32 metres * 100, truncated).
    alt_cm = int(np.float32(item.z) * np.float32(100.0))
    return frame, item.x, item.y, _f32(alt_cm * 0.01)


def _store_fence(item: Item) -> Item:
    if item.command not in FENCE_COMMANDS:
        raise ItemRejected(C.MAV_MISSION_UNSUPPORTED, f"command {_cmd_name(item.command)} is not a fence item")
    _check_location(item)
    circle = item.command in (C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
    if circle and not item.param1 > 0:
        raise ItemRejected(C.MAV_MISSION_INVALID_PARAM1, f"fence circle radius {item.param1} must be > 0")
    vertex = item.command in (C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                              C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
    return replace(item, frame=C.MAV_FRAME_GLOBAL, param1=_f32(item.param1) if (circle or vertex) else 0.0,
                   param2=0.0, param3=0.0, param4=0.0, z=0.0, autocontinue=1)


VERTEX_COMMANDS = (C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)


def polygons(items: list[Item]) -> list[tuple[int, list[Item]]]:
    """(first seq, vertices) of each polygon in a stored fence."""
    out, k = [], 0
    while k < len(items):
        n = int(items[k].param1) if items[k].command in VERTEX_COMMANDS else 1
        if items[k].command in VERTEX_COMMANDS:
            out.append((k, items[k:k + n]))
        k += max(1, n)
    return out


def check_fence(items: list[Item]) -> None:
    """A whole fence upload, checked as AC_PolyFence_loader::write_fence does before storing it:
    each polygon is `param1` (at least 3) vertex items of one command in a row, at most one return
    point, and the whole fits the storage bytes. Raises ItemRejected (MAV_MISSION_ERROR)."""
    size, k, returns = 4 + 1, 0, 0  # format header, end-of-storage marker
    while k < len(items):
        it = items[k]
        if it.command in VERTEX_COMMANDS:
            n = int(it.param1)
            if n < 3 or n > 255:
                raise ItemRejected(C.MAV_MISSION_ERROR, f"Invalid vertex count ({n})")
            run = items[k:k + n]
            if len(run) < n or any(v.command != it.command or int(v.param1) != n for v in run):
                raise ItemRejected(C.MAV_MISSION_ERROR, "Incorrect item count")
            size += 2 + 8 * n
            k += n
            continue
        if it.command == C.MAV_CMD_NAV_FENCE_RETURN_POINT:
            returns += 1
            if returns > 1:
                raise ItemRejected(C.MAV_MISSION_ERROR, "Multiple return points")
            size += 9
        else:
            size += 13
        k += 1
    if size > FENCE_BYTES:
        raise ItemRejected(C.MAV_MISSION_ERROR, "Fence exceeds storage size")


# -- checks and numeric helpers ------------------------------------------------------

def _check_params(item: Item) -> None:
    """NaN/inf parameters are refused as AP_Mission::sanity_check_params does
    (param4 may be NaN for waypoints, loiter-unlimited, land and take-off)."""
    nan_ok4 = item.command in (C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_UNLIM,
                               C.MAV_CMD_NAV_LAND, C.MAV_CMD_NAV_TAKEOFF)
    codes = (C.MAV_MISSION_INVALID_PARAM1, C.MAV_MISSION_INVALID_PARAM2,
             C.MAV_MISSION_INVALID_PARAM3, C.MAV_MISSION_INVALID_PARAM4)
    for i, (value, code) in enumerate(zip((item.param1, item.param2, item.param3, item.param4), codes)):
        if np.isinf(value) or (np.isnan(value) and not (i == 3 and nan_ok4)):
            raise ItemRejected(code, f"param{i + 1} is {value}")


def _check_location(item: Item) -> None:
    if abs(item.x) > 900_000_000:
        raise ItemRejected(C.MAV_MISSION_INVALID_PARAM5_X, f"latitude {item.x * 1e-7} out of range")
    if abs(item.y) > 1_800_000_000:
        raise ItemRejected(C.MAV_MISSION_INVALID_PARAM6_Y, f"longitude {item.y * 1e-7} out of range")
    if np.isnan(item.z) or abs(item.z) >= ALT_MAX_M:
        raise ItemRejected(C.MAV_MISSION_INVALID_PARAM7, f"altitude {item.z} out of range")


def _u8(v: float) -> int:
    """C float -> uint8 via MIN(255, v): truncates, negatives saturate to 0 (ARM)."""
    return int(min(255.0, max(0.0, float(v)))) if not np.isnan(v) else 0


def _u16(v: float) -> int:
    return int(min(65535.0, max(0.0, float(v)))) if not np.isnan(v) else 0


def _f32(v: float) -> float:
    return float(np.float32(v))


def _cmd_name(cmd: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(cmd)
    return entry.name if entry is not None else str(cmd)
