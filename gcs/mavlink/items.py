"""Mission items and the MAVLink numbers they carry.

Every command, frame and mission-type number comes from pymavlink's ardupilotmega
dialect (`mavlink.MAV_CMD_NAV_WAYPOINT`, ...); nothing here re-types one. The builder
(mission.py), the vehicle profiles (profiles.py), the transfer state machines and the
exporters all use this one item type.
"""
from __future__ import annotations

import struct
from dataclasses import asdict, dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.errors import ScenarioError

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
# Commands that carry a location (ArduPlane returns the others with zeros, frame GLOBAL).
NAV_COMMANDS = frozenset({mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_UNLIM,
                          mavlink.MAV_CMD_NAV_LOITER_TURNS})
# The *_INT frames describe the same datum as their float twins (degrees * 1e7 on the wire).
FLOAT_FRAME = {mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL,
               mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
               mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT}


def f32(v: float) -> float:
    """The value a MAVLink float field carries (IEEE single precision)."""
    return struct.unpack("<f", struct.pack("<f", float(v)))[0]


def same_frame(a: int, b: int) -> bool:
    return FLOAT_FRAME.get(a, a) == FLOAT_FRAME.get(b, b)


@dataclass(frozen=True)
class MissionItem:
    seq: int
    command: int
    frame: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int  # latitude * 1e7
    y: int  # longitude * 1e7
    z: float  # altitude, metres (relative to home in frame 6)
    current: int = 0
    autocontinue: int = 1
    mission_type: int = MISSION
    # Planned time the vehicle completes this item (s from mission start); exported
    # in documents only, never sent over MAVLink, and not part of equality.
    eta_s: float | None = field(default=None, compare=False)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        if d["eta_s"] is None:
            del d["eta_s"]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "MissionItem":
        names = cls.__dataclass_fields__
        unknown = set(d) - set(names)
        if unknown:
            raise ScenarioError([(k, "unknown mission item field") for k in sorted(unknown)])
        try:
            return cls(**d)
        except TypeError as err:
            raise ScenarioError([("", f"bad mission item: {err}")]) from None
