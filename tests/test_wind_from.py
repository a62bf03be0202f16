"""The wind from the vehicle: WIND read on a real link (the mock over UDP), put into the scenario, said in the plan.

A vehicle that sends no WIND message leaves the wind unknown: that is an error with
that reason, never a calm.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from gcs.cli import main
from gcs.errors import EXIT_CODES, LinkError, UsageError
from gcs.mavlink.airdata import mean_wind
from gcs.mavlink.link import Vehicle
from gcs.commands.wind_from import with_wind
from gcs.scenario import load_scenario
from sitl_mock import MockVehicle

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _mock(**kw) -> MockVehicle:
    return MockVehicle("udpin:127.0.0.1:0", speedup=10.0, **kw)


def test_mean_wind_averages_vectors_across_north():
    r = mean_wind([(179.0, 10.0), (-179.0, 10.0)], "test")
    assert r.from_deg == pytest.approx(180.0, abs=1e-9) and r.speed_mps == pytest.approx(10 * math.cos(math.radians(1)))
    r = mean_wind([(-90.0, 4.0), (-90.0, 6.0)], "test")  # ArduPilot's -90 is from the west
    assert (r.from_deg, r.speed_mps, r.spread_mps) == (pytest.approx(270.0), pytest.approx(5.0), pytest.approx(1.0))
    calm = mean_wind([(-180.0, 0.0)], "test")
    assert (calm.speed_mps, calm.from_deg) == (0.0, 0.0)
    with pytest.raises(ValueError):
        mean_wind([], "test")


def test_the_vehicles_wind_is_read_on_the_link():
    with _mock(wind_mps=7.0, wind_from_deg=250.0) as v, Vehicle.connect(f"udpout:127.0.0.1:{v.port}",
                                                                        timeout_s=5) as link:
        r = link.read_wind(3.0)
    assert r.speed_mps == pytest.approx(7.0, abs=1e-4) and r.from_deg == pytest.approx(250.0, abs=1e-3)
    assert r.samples == 10 and r.spread_mps < 1e-4


def test_calm_is_a_reading_of_zero_and_no_wind_message_is_an_error():
    with _mock() as v, Vehicle.connect(f"udpout:127.0.0.1:{v.port}", timeout_s=5) as link:
        assert link.read_wind(3.0).speed_mps == 0.0
    with _mock(wind_message=False) as v, Vehicle.connect(f"udpout:127.0.0.1:{v.port}", timeout_s=5) as link:
        with pytest.raises(LinkError, match="no WIND message from .* within 0.5 s: the wind is unknown, not calm"):
            link.read_wind(0.5)


def test_gcs_plan_wind_from_plans_in_the_vehicles_wind_and_says_so(tmp_path, capsys):
    out = tmp_path / "plan.json"
    with _mock(wind_mps=7.0, wind_from_deg=250.0) as v:
        url = f"udpout:127.0.0.1:{v.port}"
        assert main(["plan", str(EXAMPLES / "bangladesh.json"), "--wind-from", url, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    plan = json.loads(out.read_text())
    assert plan["scenario"]["wind"] == {"speed_mps": pytest.approx(7.0, abs=1e-4),
                                        "from_deg": pytest.approx(250.0, abs=1e-3)}
    assert len(plan["notes"]) == 1 and plan["notes"][0].startswith("wind 7.0 m/s from 250 deg: the vehicle's WIND")
    assert url in plan["notes"][0] and plan["notes"][0] in err


def test_gcs_plan_without_wind_has_no_notes(tmp_path):
    out = tmp_path / "plan.json"
    assert main(["plan", str(EXAMPLES / "ex1a.json"), "--out", str(out)]) == 0
    assert "notes" not in json.loads(out.read_text())


def test_a_vehicle_without_wind_fails_the_plan_with_the_reason(capsys):
    with _mock(wind_message=False) as v:
        code = main(["plan", str(EXAMPLES / "bangladesh.json"), "--wind-from", f"udpout:127.0.0.1:{v.port}",
                     "--wind-window", "0.5"])
    assert code == EXIT_CODES[LinkError]
    err = capsys.readouterr().err
    assert "the wind is unknown, not calm" in err and "Traceback" not in err


def test_wind_from_refuses_a_plan_document_and_a_scenario_that_has_a_wind(tmp_path, capsys):
    plan = tmp_path / "plan.json"
    assert main(["plan", str(EXAMPLES / "ex1a.json"), "--out", str(plan)]) == 0
    code = main(["upload", str(plan), "--connect", "udpout:127.0.0.1:9", "--wind-from", "udpout:127.0.0.1:9",
                 "--no-log"])
    assert code == EXIT_CODES[UsageError]
    assert "is a plan document (already planned): give the scenario" in capsys.readouterr().err
    windy = load_scenario(EXAMPLES / "bangladesh.json").model_copy(update={"wind": None})
    windy = with_wind(windy, mean_wind([(0.0, 3.0)], "test"))
    with pytest.raises(UsageError, match="already gives a wind"):
        with_wind(windy, mean_wind([(0.0, 3.0)], "test"))


def test_a_local_scenario_gets_the_wind_in_its_own_units():
    scn = load_scenario(EXAMPLES / "ex1a.json")
    got = with_wind(scn.model_copy(update={"unit_m": 100.0}), mean_wind([(-90.0, 5.0)], "test"))
    # From the west = from -x in the local plane (x east); 5 m/s = 0.05 units of 100 m per second.
    assert got.wind.speed == pytest.approx(0.05) and math.cos(got.wind.from_theta) == pytest.approx(-1.0)


def test_gcs_upload_wind_from_plans_the_scenario_in_that_wind_and_says_so(capsys):
    with _mock(wind_mps=2.0, wind_from_deg=0.0) as v:
        url = f"udpout:127.0.0.1:{v.port}"
        assert main(["upload", str(EXAMPLES / "ex1a.json"), "--connect", url, "--wind-from", url, "--no-log"]) == 0
    out = capsys.readouterr().out
    assert "  - plan: wind 2.0 m/s from 0 deg: the vehicle's WIND estimate" in out


def test_a_reported_wind_the_aircraft_cannot_fly_in_is_refused_with_its_field(capsys):
    # ex1a's pursuer flies 6 units/s (m/s at unit_m 1): a 7 m/s wind is at least its airspeed.
    with _mock(wind_mps=7.0, wind_from_deg=0.0) as v:
        code = main(["plan", str(EXAMPLES / "ex1a.json"), "--wind-from", f"udpout:127.0.0.1:{v.port}"])
    err = capsys.readouterr().err
    assert code == 2 and "wind" in err and "Traceback" not in err
