"""`gcs upload SCENARIO` plans for the vehicle it uploads to: in wind, its circles are stored loiters.

A real link to the mock (UDP on 127.0.0.1), the mission read back from it item by item.
"""
from __future__ import annotations

import json

import pytest

from sitl.cases import crossing
from sitl.mock import MOCK_START
from test_link import assert_read_back_equal

from gcs.cli import main
from gcs.mavlink.airdata import isa_eas2tas
from gcs.mavlink.items import MissionItem
from gcs.mavlink.link import Vehicle
from gcs.mavlink.mission import build_mission
from gcs.plan import Plan
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario
from gcs.session.log import read_session
from sitl_mock import MockVehicle

MOCK_HOME_AMSL_M = 584.0  # sitl_mock's default home: loiters are flown x EAS2TAS^2 = x1.068 at 100 m above it


def test_a_wind_scenario_uploaded_to_the_mock_is_planned_for_it_and_flies_every_circle_as_a_loiter(tmp_path, capsys):
    scn = {**crossing(MOCK_START), "wind": {"speed_mps": 10.0, "from_deg": 270.0}}
    path, log = tmp_path / "crossing.json", tmp_path / "crossing.mcap"
    path.write_text(json.dumps(scn))
    with MockVehicle("udpin:127.0.0.1:0", speedup=10.0, wind_mps=10.0, wind_from_deg=270.0) as v:
        url = f"udpout:127.0.0.1:{v.port}"
        assert main(["upload", str(path), "--connect", url, "--log", str(log), "--json"]) == 0
        doc = json.loads(capsys.readouterr().out)
        with Vehicle.connect(url, timeout_s=5) as link:
            held = link.download()
    sent = [MissionItem.from_dict(d) for d in doc["mission"]["items"]]
    assert_read_back_equal(sent, held)  # what the vehicle stores is what was sent, to the bit
    assert doc["verified"] is True and doc["mission"]["fallbacks"] == 0

    plan = Plan.model_validate(read_session(log).last("/plan"))
    scale = plan.limits.loiter_radius_scale
    assert plan.limits.profile == "ardupilot-plane"
    assert scale == pytest.approx(isa_eas2tas(MOCK_HOME_AMSL_M + 100.0) ** 2, rel=2e-3)  # ISA or measured there
    (note,) = plan.notes
    assert note.startswith("planned for the ardupilot-plane vehicle's limits") and "684 m AMSL" in note
    arcs = [s for s in plan.segments if s.type == "arc" and s.role != "exit"]
    loiters = [i for i in sent if i.command == 18]  # LOITER_TURNS
    assert len(arcs) >= 2 and len(loiters) == len(arcs)
    for arc, item in zip(arcs, loiters):  # the enlarged 317.4 m turns: commanded in tens of metres, flown scaled
        assert abs(item.param3) % 10 == 0 and abs(item.param3) * scale == pytest.approx(arc.radius_m, abs=0.6)
        assert arc.radius_m >= 150.0 * (32.0 / 22.0) ** 2

    # The same scenario planned with no vehicle: those turns are no stored loiter on this one.
    loose = plan_scenario(parse_scenario(scn))
    assert build_mission(loose, home_amsl_m=MOCK_HOME_AMSL_M).fallbacks >= 2


def test_an_http_upload_of_a_plan_made_without_the_vehicles_limits_says_how_to_plan_for_them(tmp_path):
    from fastapi.testclient import TestClient

    from api.config import Settings
    from api.main import create_app
    from upload_wait import finished
    scn = {**crossing(MOCK_START), "wind": {"speed_mps": 10.0, "from_deg": 270.0}}
    hint = "the plan was not made for the ardupilot-plane vehicle's limits: POST /v1/plans?profile=ardupilot-plane"
    with MockVehicle("udpin:127.0.0.1:0", speedup=50.0, wind_mps=10.0, wind_from_deg=270.0) as v:
        settings = Settings(data_dir=tmp_path, plan_executor="thread", link_timeout_s=5,
                            vehicles=[{"name": "mock", "connect": f"udpout:127.0.0.1:{v.port}"}])
        with TestClient(create_app(settings), raise_server_exceptions=False) as c:
            outcome = {}
            # (an HTTP upload builds its mission before contacting the vehicle, for home at sea level,
            # so the plan is made for that too)
            for query in ("", "?profile=ardupilot-plane"):
                r = c.post(f"/v1/plans{query}", json=scn)
                assert r.status_code == 201, r.text
                up = c.post(f"/v1/plans/{r.json()['id']}/uploads", json={"vehicle": "mock"})
                assert up.status_code == 202, up.text
                outcome[query] = finished(lambda path: c.get(path).json(), up.json()["id"])
    loose, planned = outcome.values()
    assert loose["state"] == planned["state"] == "done"
    assert any(x.startswith(hint) for x in loose["report"]) and any("encoded as waypoints instead of loiters" in x for x in loose["report"])
    assert not any("waypoints instead of loiters" in x or x.startswith(hint[:40]) for x in planned["report"]), planned["report"]
