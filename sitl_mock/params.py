"""The PARAMs the mock exposes, mapped onto its navigation settings.

Each has the range ArduPilot documents for it (its parameter metadata); a PARAM_SET
outside the range is refused and the value kept. ArduPilot itself stores such a
value, but the mock's flight model cannot fly it (an L1 period of 1e-30 s or an
airspeed of 1e38 m/s overflows the telemetry it encodes).
"""
from __future__ import annotations

from dataclasses import replace

from .autopilot import AIRSPEED_MAX_MPS, NavSettings


def _set_l1(field: str, low: float, high: float):
    def setter(nav: NavSettings, value: float) -> bool:
        if not low <= value <= high:
            return False
        nav.l1 = replace(nav.l1, **{field: value})
        return True
    return setter


def _set(field: str, low: float, high: float, low_open: bool = False):
    def setter(nav: NavSettings, value: float) -> bool:
        if not (low < value if low_open else low <= value) or not value <= high:
            return False
        setattr(nav, field, value)
        return True
    return setter


# name -> (getter, setter returning False for a value the vehicle refuses)
TABLE = {
    "WP_RADIUS": (lambda n: n.wp_radius, _set("wp_radius", 0.0, 32767.0)),
    "WP_LOITER_RAD": (lambda n: n.loiter_radius, _set("loiter_radius", -32767.0, 32767.0)),
    "AIRSPEED_CRUISE": (lambda n: n.airspeed, _set("airspeed", 0.0, AIRSPEED_MAX_MPS, low_open=True)),
    "NAVL1_LIM_BANK": (lambda n: n.l1.lim_bank_deg, _set_l1("lim_bank_deg", 0.0, 89.0)),
    "NAVL1_PERIOD": (lambda n: n.l1.period_s, _set_l1("period_s", 1.0, 60.0)),
    "NAVL1_DAMPING": (lambda n: n.l1.damping, _set_l1("damping", 0.6, 1.0)),
    "SIM_TURN_RAD": (lambda n: n.min_turn_radius, _set("min_turn_radius", 0.0, 100_000.0, low_open=True)),
    # SITL documents no range for these; the mock keeps the wind below any airspeed it flies.
    "SIM_WIND_SPD": (lambda n: n.wind_speed, _set("wind_speed", 0.0, 100.0)),
    "SIM_WIND_DIR": (lambda n: n.wind_from_deg, _set("wind_from_deg", -360.0, 360.0)),
}
NAMES = tuple(TABLE)


def get(nav: NavSettings, name: str) -> float:
    return float(TABLE[name][0](nav))


def set_value(nav: NavSettings, name: str, value: float) -> bool:
    return TABLE[name][1](nav, value)
