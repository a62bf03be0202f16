"""Exports: the paper's l-indexing, the CSV segment table, GeoJSON, and input loading."""
from __future__ import annotations

import csv
import io
import json
import math

import pytest

from gcs.errors import ExportError, InputError, ScenarioError
from gcs.outputs.export import CSV_COLUMNS, ell_indices, export_plan, qgc_mission_items, segment_table
from gcs.session.inputs import load_input
from gcs.frame import Frame
from gcs.mavlink.mission import build_fence, build_mission
from gcs.plan import ArcSegment, Intercept, LineSegment, Plan


def arc(turn, airspace=None, role="airspace", length=1.0):
    return ArcSegment(start=(0, 0), end=(1, 1), center=(0, 1), radius=1.0, turn=turn, length=length,
                      start_heading=0.0, end_heading=1.0, t_start=0, t_end=1, role=role, airspace=airspace)


def line(length=1.0, role="path"):
    return LineSegment(start=(0, 0), end=(length, 0), length=length, heading=0.0, t_start=0, t_end=1, role=role)


def chain(*segs, n_airspaces=2):
    return Plan(status="ok", segments=list(segs), lengths=[0.0] * (3 * n_airspaces + 4))


def test_ell_indices_follow_the_paper_numbering():
    # ex2c: RS+RS+LS+S_T -> l2 l3 | l5 l6 | l7 l9, target l10
    p = chain(arc("R", role="start-turn"), line(), arc("R", "a1"), line(), arc("L", "a2"), line())
    assert ell_indices(p) == [2, 3, 5, 6, 7, 9]
    # An LR start curve stays in one pair; an exit leg after the intercept has no index.
    p = chain(arc("L", role="start-turn"), arc("R", role="start-turn"), line(), arc("R", role="exit"),
              n_airspaces=0)
    assert ell_indices(p) == [1, 2, 3, None]


def test_ell_indices_open_a_new_pair_when_a_straight_has_zero_length():
    # Two airspace arcs back to back (l6 = 0 omitted): the second arc is pair 3, not pair 2.
    p = chain(arc("R", role="start-turn"), line(), arc("R", "a1"), arc("R", "a2"), line())
    assert ell_indices(p) == [2, 3, 5, 8, 9]
    # R then L about different airspaces: also two pairs.
    p = chain(line(), arc("R", "a1"), arc("L", "a2"), line())
    assert ell_indices(p) == [3, 5, 7, 9]


def small_plan() -> Plan:
    fr = Frame.stereographic(23.0, 90.0, 500.0)
    ll = fr.latlon
    a = ArcSegment(start=(0, 0), end=(1000, 1000), center=(0, 1000), radius=1000.0, turn="L",
                   length=math.pi * 500, start_heading=0.0, end_heading=math.pi / 2, t_start=0.0,
                   t_end=math.pi * 500 / 50, role="start-turn", start_latlon=ll((0, 0)),
                   end_latlon=ll((1000, 1000)), center_latlon=ll((0, 1000)), radius_m=1000.0)
    s = LineSegment(start=(1000, 1000), end=(1000, 3000), length=2000.0, heading=math.pi / 2,
                    t_start=a.t_end, t_end=a.t_end + 40, role="path", start_latlon=ll((1000, 1000)),
                    end_latlon=ll((1000, 3000)))
    lat, lon = ll((1000, 3000))
    tlat, tlon = ll((3000, 3000))
    geo = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"role": "path"},
         "geometry": {"type": "LineString", "coordinates": [[ll((0, 0))[1], ll((0, 0))[0]], [lon, lat]]}}]}
    return Plan(status="ok", mode="avoid", route="LS+S_T", segments=[a, s], frame=fr.doc(),
                intercept=Intercept(time_s=s.t_end, x=1000, y=3000, lat=lat, lon=lon),
                pursuer_length=a.length + s.length, target_length=2000.0, f=a.length + s.length + 2000.0,
                lengths=[a.length, 0, 2000.0, 2000.0], geojson=geo,
                pursuer={"x": 0, "y": 0, "theta": 0.0, "speed": 50.0, "speed_mps": 50.0, "alt_m": 120.0,
                         "min_turn_radius": 1000.0, "min_turn_radius_m": 1000.0, "lat": ll((0, 0))[0],
                         "lon": ll((0, 0))[1], "heading_deg": 90.0},
                target={"x": 3000, "y": 3000, "theta": math.pi, "speed": 2000 / s.t_end, "lat": tlat, "lon": tlon,
                        "heading_deg": 270.0, "speed_mps": 2000 / s.t_end},
                airspaces=[{"name": "zone", "x": 2500.0, "y": 1000.0, "radius": 600.0, "clearance_radius": 670.0,
                            "tour_radius": 670.0, "lat": ll((2500, 1000))[0], "lon": ll((2500, 1000))[1],
                            "radius_m": 600.0, "margin_m": 70.0}])


def test_csv_has_one_row_per_segment_and_the_target():
    text = export_plan(small_plan(), "csv")
    rows = list(csv.DictReader(io.StringIO(text)))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert [r["ell"] for r in rows] == ["l1", "l3", "l4"]
    assert [r["turn"] for r in rows] == ["L", "S", "S"]
    assert float(rows[0]["length"]) == pytest.approx(math.pi * 500)
    assert float(rows[1]["end_y"]) == 3000.0
    assert rows[2]["role"] == "target" and float(rows[2]["t_end"]) == pytest.approx(small_plan().intercept.time_s)
    assert float(rows[1]["end_lat"]) == pytest.approx(small_plan().intercept.lat, abs=1e-9)


def test_geojson_is_the_plans_feature_collection():
    plan = small_plan()
    assert json.loads(export_plan(plan, "geojson")) == plan.geojson


def test_bad_requests_are_clear_errors():
    with pytest.raises(ExportError, match="format must be one of"):
        export_plan(small_plan(), "kml")
    with pytest.raises(ExportError, match="not 'ok'"):
        segment_table(Plan(status="infeasible", reason="target outruns pursuer"))
    with pytest.raises(ExportError, match="no geojson"):
        export_plan(small_plan().model_copy(update={"geojson": None}), "geojson")


def test_load_input_reads_plans_and_reports_bad_files(tmp_path):
    f = tmp_path / "plan.json"
    f.write_text(small_plan().model_dump_json())
    assert load_input(f).plan == small_plan()
    f.write_text("{not json")
    with pytest.raises(InputError, match="not JSON"):
        load_input(f)
    f.write_text(json.dumps({"status": "ok", "segments": [{"type": "arc", "start": [0, 0]}]}))
    with pytest.raises(ScenarioError, match=r"segments\.0"):
        load_input(f)
    with pytest.raises(InputError, match="cannot read"):
        load_input(tmp_path / "missing.json")


@pytest.mark.parametrize("arc_mode", ["loiter", "waypoints"])
def test_qgc_plan_holds_the_missions_items_home_and_fence(arc_mode):
    plan = small_plan()
    mission = build_mission(plan, arc_mode=arc_mode)
    doc = json.loads(export_plan(plan, "qgc", arc_mode=arc_mode))
    assert (doc["fileType"], doc["version"], doc["groundStation"]) == ("Plan", 1, "QGroundControl")
    m = doc["mission"]
    assert (m["version"], m["firmwareType"], m["vehicleType"], m["globalPlanAltitudeMode"]) == (2, 3, 1, 1)
    assert m["cruiseSpeed"] == 50.0 and m["hoverSpeed"] > 0
    home = mission.items[0]
    assert m["plannedHomePosition"] == [home.x / 1e7, home.y / 1e7, home.z]
    # QGC writes the plain twin of an _INT frame (6 -> 3) and sends the _INT one again
    assert qgc_mission_items(doc) == mission.items[1:]
    assert {it["frame"] for it in m["items"] if it["command"] in (16, 17, 18)} == {3}
    for it in m["items"]:
        assert it["type"] == "SimpleItem" and len(it["params"]) == 7
        if it["command"] == 16:  # NAV_WAYPOINT carries the altitude keys
            assert it["AMSLAltAboveTerrain"] is None and it["Altitude"] == it["params"][6]
            assert it["AltitudeMode"] == 1
    fence = build_fence(plan)
    assert doc["geoFence"] == {"version": 2, "polygons": [], "circles": [
        {"circle": {"center": [f.x / 1e7, f.y / 1e7], "radius": f.param1}, "inclusion": False, "version": 1}
        for f in fence]}
    assert doc["rallyPoints"] == {"points": [], "version": 2}


@pytest.mark.parametrize("arc_mode", ["loiter", "waypoints"])
def test_waypoints_file_loads_in_pymavlink_as_the_same_items(tmp_path, arc_mode):
    from pymavlink import mavwp

    plan = small_plan()
    mission = build_mission(plan, arc_mode=arc_mode)
    path = tmp_path / "m.waypoints"
    path.write_text(export_plan(plan, "waypoints", arc_mode=arc_mode))
    frames = {line.split("\t")[2] for line in path.read_text().splitlines()[2:]}
    assert "3" in frames and "6" not in frames
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(mission.items)
    for it, wp in zip(mission.items, (loader.wp(i) for i in range(loader.count()))):
        # Written in the plain frame ArduPilot and MAVProxy use (3, not 6; 0 stays 0).
        assert (wp.seq, wp.current, wp.frame, wp.command, wp.autocontinue) == \
            (it.seq, it.current, {5: 0, 6: 3}.get(it.frame, it.frame), it.command, it.autocontinue)
        for name in ("param1", "param2", "param3", "param4", "z"):
            a, b = getattr(wp, name), getattr(it, name)
            assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-9, abs=1e-9), name
        assert (round(wp.x * 1e7), round(wp.y * 1e7)) == (it.x, it.y)
