"""Unknown scenario fields are refused at their path; the documented annotations are not."""
import json
from pathlib import Path

import pytest

from gcs.errors import ScenarioError
from gcs.scenario import UNKNOWN_FIELD, parse_scenario

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "examples").glob("*.json")) + [ROOT / "gcs" / "data" / "bangladesh.json"]
PAPER = ROOT.parent / "shared" / "reference" / "paper-cases.json"
LOCAL = json.loads((ROOT / "examples" / "ex1a.json").read_text())
GEO = json.loads((ROOT / "gcs" / "data" / "bangladesh.json").read_text())


def issues(data):
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data)
    return err.value.issues


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_parses(path):
    parse_scenario(json.loads(path.read_text()))


@pytest.mark.skipif(not PAPER.exists(), reason="paper cases not present")
def test_every_paper_case_parses():
    for case in json.loads(PAPER.read_text())["cases"]:
        parse_scenario(case)


@pytest.mark.parametrize("data, path", [
    ({**LOCAL, "wnd": {"speed": 1, "from_theta": 0}}, "wnd"),
    ({**LOCAL, "pursuer": {**LOCAL["pursuer"], "spead": 6}}, "pursuer.spead"),
    ({**LOCAL, "airspaces": [{**LOCAL["airspaces"][0], "radius_m": 2}]}, "airspaces[0].radius_m"),
    ({**LOCAL, "wind": {"speed": 1, "from_theta": 0, "from_deg": 90}}, "wind.from_deg"),
    ({**GEO, "wind": {"speed_mps": 5, "from_deg": 270, "speed_kt": 10}}, "wind.speed_kt"),
    ({**GEO, "target": {**GEO["target"], "heading": 10}}, "target.heading"),
    ({**GEO, "origin": {"lat": 0, "lon": 0}}, "origin"),  # a local-frame field in a wgs84 scenario
])
def test_unknown_field_is_refused_with_its_path(data, path):
    assert (path, UNKNOWN_FIELD) in issues(data)


def test_annotations_are_accepted_at_every_level_and_not_kept():
    data = {**LOCAL, "note": "n", "_source": {"any": ["thing"]}, "paper_reported": {"f": 1},
            "pursuer": {**LOCAL["pursuer"], "name": "p", "note": "x", "_id": 3},
            "target": {**LOCAL["target"], "name": "t"},
            "airspaces": [{**LOCAL["airspaces"][0], "note": "a", "_r": 1}],
            "wind": {"speed": 1, "from_theta": 0, "_measured": "WIND msg"}}
    scn = parse_scenario(data)
    dumped = scn.model_dump(mode="json")
    assert "note" not in dumped and "_source" not in dumped and "paper_reported" not in dumped
    assert "_measured" not in dumped["wind"] and "name" not in dumped["pursuer"]
    assert dumped["name"] == LOCAL.get("name")


def test_annotations_are_still_bounded():
    assert issues({**LOCAL, "note": "x" * 300})[0][0] == "note"
    assert issues({**LOCAL, "_x": "\ud800"})[0][0] == "_x"


def test_wind_at_or_above_the_airspeed_is_refused_at_its_field():
    speed = 22.0
    geo = {**GEO, "pursuer": {**GEO["pursuer"], "speed_mps": speed}}
    (path, msg), = issues({**geo, "wind": {"speed_mps": speed, "from_deg": 90}})
    assert path == "wind.speed_mps" and "airspeed" in msg
    (path, _), = issues({**LOCAL, "wind": {"speed": LOCAL["pursuer"]["speed"] + 1, "from_theta": 0}})
    assert path == "wind.speed"
    parse_scenario({**geo, "wind": {"speed_mps": speed * 0.99, "from_deg": 90}})


def test_the_service_refuses_unknown_fields_and_plans_in_wind(tmp_path):
    from fastapi.testclient import TestClient

    from api.config import Settings
    from api.main import create_app
    with TestClient(create_app(Settings(data_dir=tmp_path / "data", plan_executor="thread"))) as client:
        r = client.post("/v1/plans", json={**LOCAL, "wind": {"speed": 1, "from_theta": 0}, "wnd": 3})
        assert r.status_code == 422 and {i["loc"] for i in r.json()["issues"]} == {"wnd"}
        r = client.post("/v1/plans", json={**LOCAL, "wind": {"speed": 1.5, "from_theta": 0}, "_why": "gusty"})
        assert r.status_code == 201, r.text
        plan = r.json()
        assert plan["wind"]["speed"] == 1.5 and plan["verification"]["ok"] and "_why" not in plan["scenario"]
        assert all("ground_speed_start_mps" in s for s in plan["segments"])
