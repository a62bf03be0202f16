"""Lateral guidance as ArduPlane's L1 controller computes it (pure functions).

Transcribed from libraries/AP_L1_Control/AP_L1_Control.cpp (update_waypoint,
update_loiter, loiter_radius, turn_distance). Vectors here are (east, north) in
metres; the helpers convert to ArduPilot's (north, east) conventions, so the
returned lateral acceleration is ArduPilot's: positive = turn right (clockwise).
`vel` is the ground velocity, as ArduPilot's `_groundspeed_vector`, wind or not.
The cross-track integrator (NAVL1_XTRACK_I) is left out: it corrects trim errors,
which the mock has none of. A steady wind needs none either: on a straight line L1
steers the ground course (Nu2), so the crab into a crosswind carries no standing
cross-track error for the integrator to take up (tests/test_mock_wind.py: < 0.5 m).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

GRAVITY = 9.80665


@dataclass(frozen=True)
class L1Params:
    period_s: float = 17.0  # NAVL1_PERIOD
    damping: float = 0.75  # NAVL1_DAMPING
    lim_bank_deg: float = 0.0  # NAVL1_LIM_BANK: 0 scales loiter radii with altitude


def _cross(a, b) -> float:
    """ArduPilot's Vector2f `a % b` with (north, east) components, from (east, north) tuples."""
    return a[1] * b[0] - a[0] * b[1]


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1]


def _norm(a) -> float:
    return math.hypot(a[0], a[1])


def l1_distance(p: L1Params, ground_speed: float) -> float:
    return 0.3183099 * p.damping * p.period_s * ground_speed


def waypoint_accel(p: L1Params, pos, vel, prev_wp, next_wp) -> float:
    """Lateral acceleration demand tracking the line prev_wp -> next_wp (update_waypoint)."""
    speed = max(_norm(vel), 0.1)
    l1 = l1_distance(p, speed)
    k_l1 = 4.0 * p.damping * p.damping
    ab = (next_wp[0] - prev_wp[0], next_wp[1] - prev_wp[1])
    ab_len = _norm(ab)
    if ab_len < 1e-6:
        ab = (next_wp[0] - pos[0], next_wp[1] - pos[1])
        if _norm(ab) < 1e-6:
            ab = (vel[0] / speed, vel[1] / speed)
    n = _norm(ab)
    ab = (ab[0] / n, ab[1] / n)
    a_air = (pos[0] - prev_wp[0], pos[1] - prev_wp[1])
    wp_a_dist = _norm(a_air)
    along = _dot(a_air, ab)
    if wp_a_dist > l1 and along / max(wp_a_dist, 1.0) < -0.7071:
        # Behind waypoint A: fly to A first.
        u = (-a_air[0] / wp_a_dist, -a_air[1] / wp_a_dist)
        nu = math.atan2(_cross(vel, u), _dot(vel, u))
    elif along > ab_len + speed * 3.0:
        # More than 3 s past B: head back to B.
        b_air = (pos[0] - next_wp[0], pos[1] - next_wp[1])
        d = max(_norm(b_air), 1e-6)
        u = (-b_air[0] / d, -b_air[1] / d)
        nu = math.atan2(_cross(vel, u), _dot(vel, u))
    else:
        nu2 = math.atan2(_cross(vel, ab), _dot(vel, ab))
        sine_nu1 = max(-0.7071, min(0.7071, _cross(a_air, ab) / max(l1, 0.1)))
        nu = math.asin(sine_nu1) + nu2
    nu = max(-1.5708, min(1.5708, nu))
    return k_l1 * speed * speed / l1 * math.sin(nu)


@dataclass(frozen=True)
class LoiterDemand:
    accel: float  # lateral acceleration, positive = right
    on_circle: bool  # ArduPilot's _WPcircle: circle tracking rather than capture


def loiter_accel(p: L1Params, pos, vel, center, radius: float, direction: int) -> LoiterDemand:
    """Lateral acceleration demand circling `center` (update_loiter); direction +1 = clockwise.

    `radius` is the already scaled radius (see `loiter_radius`).
    """
    omega = 2.0 * math.pi / p.period_s
    kx, kv = omega * omega, 2.0 * p.damping * omega
    k_l1 = 4.0 * p.damping * p.damping
    speed = max(_norm(vel), 1.0)
    l1 = l1_distance(p, speed)
    a_air = (pos[0] - center[0], pos[1] - center[1])
    d = _norm(a_air)
    if d > 0.1:
        u = (a_air[0] / d, a_air[1] / d)
    else:
        u = (vel[0] / speed, vel[1] / speed)
    xtrack_vel_cap = _cross(u, vel)
    ltrack_vel_cap = -_dot(vel, u)
    nu = max(-math.pi / 2, min(math.pi / 2, math.atan2(xtrack_vel_cap, ltrack_vel_cap)))
    acc_cap = k_l1 * speed * speed / l1 * math.sin(nu)
    xtrack_vel_circ = -ltrack_vel_cap
    xtrack_err_circ = d - radius
    acc_pd = xtrack_err_circ * kx + xtrack_vel_circ * kv
    vel_tangent = xtrack_vel_cap * direction
    if ltrack_vel_cap < 0.0 and vel_tangent < 0.0:
        acc_pd = max(acc_pd, 0.0)
    acc_ctr = vel_tangent * vel_tangent / max(0.5 * radius, radius + xtrack_err_circ)
    acc_circ = direction * (acc_pd + acc_ctr)
    if xtrack_err_circ > 0.0 and direction * acc_cap < direction * acc_circ:
        return LoiterDemand(acc_cap, False)
    return LoiterDemand(acc_circ, True)


def loiter_radius(p: L1Params, radius: float, airspeed: float, eas2tas: float) -> float:
    """The radius ArduPlane actually flies for a commanded loiter radius (loiter_radius())."""
    eas2tas_sq = eas2tas * eas2tas
    bank = max(0.0, min(89.0, p.lim_bank_deg))
    lat_accel_sl = math.tan(math.radians(bank)) * GRAVITY
    if bank == 0.0 or airspeed == 0.0 or lat_accel_sl == 0.0:
        return radius * eas2tas_sq
    sea_level_radius = airspeed * airspeed / lat_accel_sl
    if sea_level_radius > radius:
        return radius * eas2tas_sq
    return max(sea_level_radius * eas2tas_sq, radius)


def turn_distance(p: L1Params, wp_radius: float, turn_angle_deg: float, ground_speed: float,
                  eas2tas: float) -> float:
    """Default waypoint acceptance distance (AP_L1_Control::turn_distance)."""
    distance_90 = min(wp_radius * eas2tas * eas2tas, l1_distance(p, ground_speed))
    a = abs(turn_angle_deg)
    return distance_90 if a >= 90.0 else distance_90 * a / 90.0


def eas2tas(alt_amsl_m: float) -> float:
    """True/equivalent airspeed ratio in the ISA troposphere: sqrt(rho0 / rho(h))."""
    h = max(-1000.0, min(alt_amsl_m, 11000.0))
    sigma = (1.0 - 0.0065 * h / 288.15) ** 4.2558797
    return 1.0 / math.sqrt(sigma)
