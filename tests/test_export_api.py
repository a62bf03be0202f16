"""Outputs over HTTP: the plan figure and export files of a stored plan (in-process app)."""
from __future__ import annotations

import csv
import io
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from api.config import Settings
from api.main import create_app
from gcs.session.log import SessionWriter, location_fix
from gcs.mavlink.mission import build_mission
from gcs.plan import Plan

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.fixture(scope="module")
def app_and_plan(tmp_path_factory):
    data = tmp_path_factory.mktemp("data")
    with TestClient(create_app(Settings(data_dir=data))) as client:
        r = client.post("/v1/plans", json=json.loads((EXAMPLES / "bangladesh.json").read_text()))
        assert r.status_code == 201, r.text
        yield client, r.json(), data


def test_plot_svg_is_served_for_a_stored_plan(app_and_plan):
    client, plan, _ = app_and_plan
    r = client.get(f"/v1/plans/{plan['id']}/plot.svg")
    assert r.status_code == 200 and r.headers["content-type"] == "image/svg+xml"
    ET.fromstring(r.text)
    assert "Narail" in r.text and "ℓ3 = " in r.text
    r = client.get(f"/v1/plans/{plan['id']}/plot.svg", params={"axes": "local"})
    assert "km, local plane" in r.text
    assert client.get(f"/v1/plans/{plan['id']}/plot.png").content[:4] == b"\x89PNG"


def test_plot_overlays_the_flown_track_once_the_log_has_positions(app_and_plan):
    client, plan, data = app_and_plan
    assert "flown track" not in client.get(f"/v1/plans/{plan['id']}/plot.svg").text
    log = data / "sessions" / f"{plan['id']}.mcap"
    with SessionWriter(log) as w:  # what an upload appends: the old messages, then fixes
        w.copy_from(log)
        for i, s in enumerate(plan["segments"]):
            w.write("/vehicle/fix", location_fix(i, *s["start_latlon"], 1000.0))
    assert "flown track" in client.get(f"/v1/plans/{plan['id']}/plot.svg").text
    assert "flown track" not in client.get(f"/v1/plans/{plan['id']}/plot.svg", params={"flown": False}).text


@pytest.mark.parametrize("fmt", ["qgc", "waypoints", "geojson", "csv"])
def test_export_serves_each_format_as_an_attachment(app_and_plan, fmt):
    client, plan, _ = app_and_plan
    r = client.get(f"/v1/plans/{plan['id']}/export", params={"format": fmt, "arc_mode": "waypoints"})
    assert r.status_code == 200, r.text
    assert r.headers["content-disposition"].startswith('attachment; filename="bangladesh-')
    mission = build_mission(Plan.model_validate(plan), arc_mode="waypoints")
    if fmt == "qgc":
        doc = r.json()
        assert [it["command"] for it in doc["mission"]["items"]] == [it.command for it in mission.items[1:]]
        assert len(doc["geoFence"]["circles"]) == 2
    elif fmt == "waypoints":
        lines = r.text.splitlines()
        assert lines[0] == "QGC WPL 110" and len(lines) == len(mission.items) + 1
    elif fmt == "geojson":
        assert r.json() == plan["geojson"]
    else:
        rows = list(csv.DictReader(io.StringIO(r.text)))
        assert rows[-1]["ell"] == "l10" and rows[-1]["role"] == "target"
        path = [r for r in rows if r["role"] not in ("exit", "hold", "target")]
        assert all(r["ell"] for r in path) and sum(float(r["length"]) for r in path) == \
            pytest.approx(plan["pursuer_length"], rel=1e-9)
        assert [r["ell"] for r in rows if r["role"] == "exit"] == [""]  # past the intercept: no l-index


def test_export_rejects_unknown_formats_and_plans(app_and_plan):
    client, plan, _ = app_and_plan
    r = client.get(f"/v1/plans/{plan['id']}/export", params={"format": "kml"})
    assert r.status_code == 422 and "format" in r.text
    assert client.get(f"/v1/plans/{'0' * 32}/plot.svg").status_code == 404
