"""VehicleLimits: built by the vehicle profiles, accepted by the planner."""
from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from gcs.errors import ScenarioError
from gcs.mavlink.profiles import eas2tas_sq, get_profile
from gcs.planning.planner import plan_scenario
from gcs.scenario import load_scenario

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_ardupilot_plane_limits():
    lim = get_profile("ardupilot-plane", home_amsl_m=584.0).limits(100.0)
    assert lim.mission_items == 655 and (lim.fence_items, lim.fence_bytes) == (84, 672)  # docs/mavlink.md "Item capacity"
    assert (lim.airspeed_min_mps, lim.airspeed_max_mps) == (9.0, 22.0)
    assert lim.loiter_radius_scale == pytest.approx(eas2tas_sq(684.0)) and lim.loiter_radius_scale > 1.06
    assert lim.max_loiter_radius_m == 2550.0
    assert [r for r in (1, 150, 255, 256, 260, 300, 2550, 2560) if lim.storable_radius(r)] == [1, 150, 255, 260,
                                                                                                  300, 2550]
    assert not lim.storable_radius(150.5) and lim.storable_radius(-150.0)


def test_lim_bank_disables_the_radius_scale():
    assert get_profile("ardupilot-plane", lim_bank_deg=45.0, home_amsl_m=584.0).limits(100.0).loiter_radius_scale == 1.0


def test_storable_radii_agree_with_the_profiles_storage_model():
    prof = get_profile("ardupilot-plane")
    lim = prof.limits()
    for r in [x * 0.5 for x in range(1, 6000)]:
        assert lim.storable_radius(r) == prof.radius_representable(r), r


def test_generic_limits_are_open():
    lim = get_profile("generic").limits(airspeed_max_mps=300.0)
    assert lim.loiter_radius_steps is None and lim.storable_radius(10001.03) and lim.loiter_radius_scale == 1.0
    assert lim.mission_items is None and lim.airspeed_min_mps is None and lim.airspeed_max_mps == 300.0


def test_limits_are_frozen():
    lim = get_profile("ardupilot-plane").limits()
    with pytest.raises(ValidationError, match="frozen"):
        lim.mission_items = 10


def test_plan_scenario_accepts_limits_and_refuses_an_airspeed_the_vehicle_cannot_hold():
    scn = load_scenario(EXAMPLES / "bangladesh.json")  # 222 m/s
    assert plan_scenario(scn, limits=get_profile("generic").limits()).ok
    assert plan_scenario(scn, limits=get_profile("ardupilot-plane").limits(airspeed_max_mps=250.0)).ok
    with pytest.raises(ScenarioError) as err:
        plan_scenario(scn, limits=get_profile("ardupilot-plane").limits())
    assert err.value.issues[0][0] == "pursuer.speed_mps" and "AIRSPEED_MAX of 22" in err.value.issues[0][1]
