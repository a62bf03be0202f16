"""The mock's roll response and turn deficit: the settings SITL_CALIBRATION fits to ArduPlane SITL
change how it flies in the ways they claim (bank rate, loiters flown wide), and the defaults do not."""
from __future__ import annotations

import math

import pytest

from gcs.mavlink.profiles import get_profile
from sitl_mock import SITL_CALIBRATION
from sitl_mock.aircraft import GRAVITY, AircraftState, Limits, step
from sitl_mock.guidance import L1Params, loiter_accel

DT = 0.02


def _bank_deg(s: AircraftState) -> float:
    return math.degrees(math.atan(s.accel / GRAVITY))


def test_the_bank_changes_no_faster_than_the_roll_rate_limit():
    s = AircraftState(0.0, 0.0, 100.0, 0.0, 22.0)
    lim = Limits(min_turn_radius=20.0, roll_tau_s=0.1, roll_rate_dps=20.0)
    banks = []
    for _ in range(50):  # 1 s demanding a 60 deg bank to the right
        step(s, lim, DT, GRAVITY * math.tan(math.radians(60.0)), 100.0)
        banks.append(_bank_deg(s))
    assert banks[-1] == pytest.approx(20.0, abs=0.5)  # 20 deg/s for 1 s
    assert max(b - a for a, b in zip(banks, banks[1:])) <= 20.0 * DT + 1e-9


def test_without_a_rate_limit_the_bank_follows_its_lag():
    s = AircraftState(0.0, 0.0, 100.0, 0.0, 22.0)
    lim = Limits(min_turn_radius=20.0, roll_tau_s=0.3)
    for _ in range(15):  # one time constant
        step(s, lim, DT, GRAVITY * math.tan(math.radians(30.0)), 100.0)
    assert _bank_deg(s) == pytest.approx(30.0 * (1 - math.exp(-1)), abs=1.5)


def _loiter_radius_flown(turn_gain: float, roll_tau_s: float, radius: float = 150.0, speed: float = 22.0) -> float:
    """Circle a loiter with ArduPlane's L1 law for 3 minutes; mean distance from the centre over the last one."""
    l1 = L1Params(period_s=15.0)
    s = AircraftState(0.0, -radius, 100.0, 0.0, speed)  # on the circle, heading east: counter-clockwise
    lim = Limits(min_turn_radius=25.0, roll_tau_s=roll_tau_s, turn_gain=turn_gain)
    flown = []
    for k in range(int(180.0 / DT)):
        demand = loiter_accel(l1, s.pos, s.vel, (0.0, 0.0), radius, -1)
        step(s, lim, DT, demand.accel, 100.0)
        if k * DT > 120.0:
            flown.append(math.hypot(s.e, s.n))
    return sum(flown) / len(flown)


def test_the_default_mock_flies_a_loiter_on_its_radius():
    assert _loiter_radius_flown(1.0, 0.3) == pytest.approx(150.0, abs=0.5)


def test_the_calibrated_mock_flies_a_loiter_wide_as_sitl_does():
    # ArduPlane SITL flew a 150 m loiter at 22 m/s at 156.5 m in steady state: its airframe reaches
    # 0.73 of the turn its bank implies (measured, tests/sitl/harness.py SITL_TURN) and L1's PD term
    # makes up the rest from the radial error. The calibrated mock does the same, and the mission
    # builder's model of it (Profile.widened, which it compensates) predicts where it settles.
    flown = _loiter_radius_flown(SITL_CALIBRATION["turn_gain"], SITL_CALIBRATION["roll_tau_s"])
    assert flown == pytest.approx(156.5, abs=0.3)
    model = get_profile(turn_gain=SITL_CALIBRATION["turn_gain"], l1_period_s=15.0).widened(150.0, 22.0)
    assert model == pytest.approx(flown, abs=0.3)
    # Commanded at r0 = 150 - c / 150 (c = model (model - 150): r^2 - r0 r - c = 0 at r = 150), it flies 150 m.
    commanded = 150.0 - model * (model - 150.0) / 150.0
    assert _loiter_radius_flown(SITL_CALIBRATION["turn_gain"], SITL_CALIBRATION["roll_tau_s"],
                                radius=commanded) == pytest.approx(150.0, abs=0.3)
