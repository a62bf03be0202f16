"""The same plan flown by the mock (sitl_mock, in process) configured as the SITL airframe, scored as SITL is.

Used by bench/flight_matrix.py (side by side with SITL) and by the wind acceptance tests.
"""
from __future__ import annotations

import math

from gcs.commands.demo import mission_start_ms
from gcs.mavlink.session import VehicleSession
from sitl_mock import SITL_CALIBRATION, MockVehicle

from .harness import SITL_TURN, Start
from .score import FlightReport, score

SITL_L1_PERIOD_S, SITL_ROLL_LIMIT_DEG = 15.0, 65.0  # plane.parm
MOCK_SPEEDUP = 100.0
MOCK_START = Start(47.0, 8.05, 90.0, 22.0, 100.0, 0.0)  # an eastbound leg at 47 N 8 E, 100 m up


def fly_mock(plan, arc_mode: str, home_amsl_m: float, wind: tuple[float, float] = (0.0, 0.0),
             speedup: float = MOCK_SPEEDUP, *, calibrated: bool = False, lim_bank_deg: float = 0.0,
             airframe: bool | None = None) -> FlightReport:
    """The plan flown by the mock from its start state, in `wind` (m/s, compass from) whatever the plan assumed.

    `calibrated` flies sitl_mock.SITL_CALIBRATION (SITL's roll response and turn deficit); otherwise the
    default mock with SITL's NAVL1_PERIOD and WP_LOITER_RAD. `lim_bank_deg` as NAVL1_LIM_BANK (0: off).
    `airframe`: the mission built for SITL's airframe (harness.SITL_TURN), as the harness builds it
    (default: when `calibrated`, the mock then flying that airframe)."""
    p = plan.pursuer
    airframe = calibrated if airframe is None else airframe
    turn = p.speed_mps ** 2 / (9.80665 * math.tan(math.radians(SITL_ROLL_LIMIT_DEG)))
    like_sitl = SITL_CALIBRATION if calibrated else {"l1_period_s": SITL_L1_PERIOD_S, "loiter_radius_m": 80.0}
    with MockVehicle("udpin:127.0.0.1:0", home=(p.lat, p.lon, home_amsl_m), heading_deg=p.heading_deg,
                     start_alt_m=p.alt_m, airspeed_mps=p.speed_mps, turn_radius_m=turn,
                     wind_mps=wind[0], wind_from_deg=wind[1], lim_bank_deg=lim_bank_deg,
                     speedup=speedup, position_rate_hz=10.0, max_wall_rate_hz=1000.0, **like_sitl) as v:
        url = f"udpout:127.0.0.1:{v.port}"
        # One connection: upload, verify, start and track, as gcs's own commands do.
        with VehicleSession.for_plan(plan, arc_mode=arc_mode, home_amsl_m=home_amsl_m, lim_bank_deg=lim_bank_deg,
                                     **(SITL_TURN if airframe else {})) as session:
            mission = session.connect(url, timeout_s=5).run(verify=True, start=True).mission
            exit_end = mission.items[-2].seq
            slowest = p.speed_mps - wind[0]  # the exit leg may be flown into the wind
            flight_s = plan.intercept.time_s + plan.exit.length / slowest
            loiter_s = 2 * math.pi * abs(mission.items[-1].param3) / slowest
            track = session.track(until_seq=exit_end, timeout_s=3.0 * flight_s / speedup + 10.0)
            track += session.track(until_seq=10 ** 6, timeout_s=loiter_s / speedup + 0.5)
            reached = session.reached
    track = [dict(q, vn=q["vx_mps"], ve=q["vy_mps"]) for q in track]
    return score(plan, track, mission_start_ms(plan, track), exit_flown=exit_end in reached)
