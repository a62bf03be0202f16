"""The PARAMs the mock exposes, mapped onto its navigation settings."""
from __future__ import annotations

from dataclasses import replace

from .autopilot import NavSettings


def _set_l1(field: str, positive: bool):
    def setter(nav: NavSettings, value: float) -> bool:
        if positive and value <= 0:
            return False
        nav.l1 = replace(nav.l1, **{field: value})
        return True
    return setter


def _set(field: str, minimum: float | None):
    def setter(nav: NavSettings, value: float) -> bool:
        if minimum is not None and value <= minimum:
            return False
        setattr(nav, field, value)
        return True
    return setter


# name -> (getter, setter returning False for a value the vehicle refuses)
TABLE = {
    "WP_RADIUS": (lambda n: n.wp_radius, _set("wp_radius", -1e-9)),
    "WP_LOITER_RAD": (lambda n: n.loiter_radius, _set("loiter_radius", None)),
    "AIRSPEED_CRUISE": (lambda n: n.airspeed, _set("airspeed", 0.0)),
    "NAVL1_LIM_BANK": (lambda n: n.l1.lim_bank_deg, _set_l1("lim_bank_deg", positive=False)),
    "NAVL1_PERIOD": (lambda n: n.l1.period_s, _set_l1("period_s", positive=True)),
    "NAVL1_DAMPING": (lambda n: n.l1.damping, _set_l1("damping", positive=True)),
    "SIM_TURN_RAD": (lambda n: n.min_turn_radius, _set("min_turn_radius", 0.0)),
}
NAMES = tuple(TABLE)


def get(nav: NavSettings, name: str) -> float:
    return float(TABLE[name][0](nav))


def set_value(nav: NavSettings, name: str, value: float) -> bool:
    return TABLE[name][1](nav, value)
