"""Point-mass kinematics of a fixed-wing aircraft flying through a steady air mass.

Lateral acceleration (of the air velocity: what the bank produces, g tan(bank)) is limited
to Va^2 / R_min, so the heading turns at most at Va / R_min whatever the wind. It follows
`turn_gain` of the demand through a first-order lag, the bank it takes changing at most
`roll_rate_dps` fast: ArduPlane's roll loop and airframe (calibrated against ArduPlane SITL,
docs/sitl_mock.md). The aircraft flies its true airspeed along its heading through the air;
the air mass moves with the wind, so the ground velocity is air velocity + wind, and a
ground circle needs more bank downwind, where the ground speed is higher. Height moves
toward its target at a bounded climb rate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

GRAVITY = 9.80665


@dataclass
class AircraftState:
    e: float  # metres east of home
    n: float  # metres north of home
    alt: float  # metres above mean sea level
    psi: float  # heading through the air, maths angle (CCW from east), radians
    speed: float  # true airspeed, m/s (EAS x EAS2TAS)
    accel: float = 0.0  # lateral acceleration achieved, m/s^2, positive = right turn
    climb: float = 0.0  # m/s
    wind_e: float = 0.0  # wind velocity (where it blows towards), m/s east ...
    wind_n: float = 0.0  # ... and north

    @property
    def pos(self) -> tuple[float, float]:
        return (self.e, self.n)

    @property
    def vel(self) -> tuple[float, float]:
        """Ground velocity (east, north): air velocity + wind."""
        return (self.speed * math.cos(self.psi) + self.wind_e, self.speed * math.sin(self.psi) + self.wind_n)

    @property
    def ground_speed(self) -> float:
        return math.hypot(*self.vel)

    def crab_into_wind(self, course: float) -> None:
        """Set the heading so that the ground course is `course` (maths angle), if the airspeed allows."""
        # Wind across the course (positive from the right, pushing left) must be cancelled by the air velocity.
        across = -self.wind_e * math.sin(course) + self.wind_n * math.cos(course)
        if self.speed > abs(across):
            self.psi = math.remainder(course - math.asin(across / self.speed), 2.0 * math.pi)


@dataclass(frozen=True)
class Limits:
    min_turn_radius: float  # metres, in still air at the current true airspeed
    roll_tau_s: float = 0.3
    roll_rate_dps: float = 0.0  # the fastest bank change, deg/s (0: no limit)
    turn_gain: float = 1.0  # lateral acceleration achieved per unit demanded, in steady state
    climb_rate: float = 5.0  # m/s, up and down


def step(s: AircraftState, lim: Limits, dt: float, accel_demand: float, target_alt: float) -> None:
    """Advance `s` by dt seconds, in place."""
    a_max = s.speed * s.speed / lim.min_turn_radius
    demand = max(-a_max, min(a_max, accel_demand * lim.turn_gain))
    k = 1.0 if lim.roll_tau_s <= 0 else min(1.0, dt / lim.roll_tau_s)
    accel = s.accel + (demand - s.accel) * k
    if lim.roll_rate_dps > 0:  # the bank it takes, g tan(bank) = accel, changes at most this fast
        bank, most = math.atan(s.accel / GRAVITY), math.radians(lim.roll_rate_dps) * dt
        accel = GRAVITY * math.tan(max(bank - most, min(bank + most, math.atan(accel / GRAVITY))))
    s.accel = max(-a_max, min(a_max, accel))
    rate = -s.accel / max(s.speed, 0.1)  # heading rate through the air; positive accel turns right = clockwise
    psi_mid = s.psi + 0.5 * rate * dt
    s.e += (s.speed * math.cos(psi_mid) + s.wind_e) * dt
    s.n += (s.speed * math.sin(psi_mid) + s.wind_n) * dt
    s.psi = math.remainder(s.psi + rate * dt, 2.0 * math.pi)
    dz = target_alt - s.alt
    s.climb = max(-lim.climb_rate, min(lim.climb_rate, dz / dt)) if dt > 0 else 0.0
    s.alt += s.climb * dt
