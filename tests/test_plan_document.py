"""The typed plan document: omission of unset fields, old documents, immutability, its JSON Schema."""
from __future__ import annotations

import json
from pathlib import Path

import jsonschema_rs
import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError

from api.config import Settings
from api.main import create_app
from gcs.plan import Plan, schema, schema_text
from gcs.planning.planner import plan_scenario
from gcs.scenario import load_scenario
from gcs.session.log import read_session
from gcs.session.replay import compare

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"


def nulls(doc, path=""):
    """Paths of explicit nulls in a JSON document."""
    if isinstance(doc, dict):
        return [p for k, v in doc.items() for p in nulls(v, f"{path}.{k}")]
    if isinstance(doc, list):
        return [p for i, v in enumerate(doc) for p in nulls(v, f"{path}[{i}]")]
    return [path] if doc is None else []


@pytest.fixture(scope="module")
def ex2d() -> Plan:
    return plan_scenario(load_scenario(ROOT / "examples" / "ex2d.json"))


def test_unset_optional_fields_are_omitted(ex2d):
    assert ex2d.delay is None
    doc = json.loads(ex2d.model_dump_json())
    assert "delay" not in doc and "reason" not in doc
    assert "delay" not in ex2d.model_dump(mode="json")
    first = doc["segments"][0]
    assert first["role"] == "start-turn" and "airspace" not in first
    # the only nulls left are the scenario's own, kept as received
    assert all(p.startswith(".scenario.") for p in nulls(doc)), nulls(doc)


def test_a_delayed_plan_carries_its_delay():
    # the target leaves an airspace after the pursuer could have arrived: the pursuer must wait
    plan = plan_scenario({"frame": "local", "mode": "avoid",
                          "pursuer": {"x": 0, "y": 0, "theta": 0, "speed": 5, "min_turn_radius": 1},
                          "target": {"x": 12, "y": 0, "theta": 1.5707963267948966, "speed": 1},
                          "airspaces": [{"x": 12, "y": 0, "radius": 3}]})
    doc = plan.model_dump(mode="json")
    assert doc["delay"]["needed"] is True and doc["delay"]["delay_s"] > 0


def test_an_older_document_with_nulls_parses_and_matches_the_current_planner():
    logged = read_session(DATA / "ex2d.mcap").last("/plan")
    assert logged["delay"] is None and logged["reason"] is None  # written before omission
    plan = Plan.model_validate(logged)
    assert plan.delay is None and plan.verification.ok and plan.exit.loiter.turn == "L"
    again = plan.model_dump(mode="json")
    assert "delay" not in again
    assert compare(logged, again) == []
    # a value against an absent field is still a difference
    assert [d.path for d in compare({**logged, "delay": {"delay_s": 1.0}}, again)] == ["delay"]


def test_the_document_is_immutable(ex2d):
    with pytest.raises(ValidationError, match="frozen"):
        ex2d.status = "infeasible"
    with pytest.raises(ValidationError, match="frozen"):
        ex2d.verification.ok = False
    with pytest.raises(ValidationError, match="frozen"):
        ex2d.segments[0].radius = 0.1


def test_a_document_missing_a_typed_field_is_refused_by_field():
    doc = read_session(DATA / "ex2d.mcap").last("/plan")
    del doc["pursuer"]["speed_mps"]
    with pytest.raises(ValidationError, match=r"pursuer\.speed_mps"):
        Plan.model_validate(doc)


def test_the_schema_file_is_up_to_date():
    # regenerate with: python -m gcs.plan > docs/plan-schema.json
    assert (ROOT / "docs" / "plan-schema.json").read_text() == schema_text()


def test_plans_validate_against_the_schema(ex2d):
    validator = jsonschema_rs.validator_for(schema())
    for path in (DATA / "ex2d.mcap", DATA / "bangladesh.mcap"):
        validator.validate(read_session(path).last("/plan"))
    validator.validate(ex2d.model_dump(mode="json"))
    bad = ex2d.model_dump(mode="json")
    bad["exit"]["loiter"]["turn"] = "up"
    assert not validator.is_valid(bad)


def test_schema_route_serves_the_plan_schema(tmp_path):
    with TestClient(create_app(Settings(data_dir=tmp_path, plan_executor="thread"))) as c:
        r = c.get("/v1/schema/plan")
        assert r.status_code == 200 and r.json() == schema()
        made = c.post("/v1/plans", json=json.loads((ROOT / "examples" / "ex2d.json").read_text()))
        assert made.status_code == 201, made.text
        body = made.json()
        assert "delay" not in body and "reason" not in body
        assert all(p.startswith(".scenario.") for p in nulls(body)), nulls(body)
        assert c.get(f"/v1/plans/{body['id']}").json() == body


def test_replay_reads_the_logged_plan_typed_and_names_a_broken_one(tmp_path):
    from gcs.errors import GcsError
    from gcs.session.log import SessionWriter
    from gcs.session.replay import summarise

    good = read_session(DATA / "ex2d.mcap")
    s = summarise(good)
    assert s["status"] == "ok" and s["route"] == good.last("/plan")["route"]
    assert s["intercept"] == good.last("/plan")["intercept"]
    path = tmp_path / "broken.mcap"
    with SessionWriter(path) as log:
        log.write("/plan", {**good.last("/plan"), "segments": [{"type": "arc"}]})
    with pytest.raises(GcsError, match=r"/plan is not a plan document .* first at segments\.0"):
        summarise(read_session(path))
