"""Airspace entries as circles or polygons, with vertical limits and active times."""
import math

import pytest

from gcs.errors import ScenarioError
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario

BASE = {"frame": "local", "pursuer": {"x": 0, "y": 0, "theta": 0, "speed": 5, "min_turn_radius": 1},
        "target": {"x": 10, "y": 0, "theta": 1.5, "speed": 1}}
SQUARE = [{"x": 3, "y": 3}, {"x": 4, "y": 3}, {"x": 4, "y": 4}, {"x": 3, "y": 4}]


def issues(data) -> list[tuple[str, str]]:
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data)
    return err.value.issues


def test_polygon_closing_vertex_dropped_and_unset_fields_omitted():
    scn = parse_scenario({**BASE, "airspaces": [{"polygon": SQUARE + [SQUARE[0]]}, {"x": 5, "y": 0, "radius": 1}]})
    dumped = scn.model_dump(mode="json")
    assert dumped["airspaces"][0] == {"name": "airspace-1", "polygon": [{"x": 3.0, "y": 3.0}, {"x": 4.0, "y": 3.0},
                                                                       {"x": 4.0, "y": 4.0}, {"x": 3.0, "y": 4.0}]}
    assert dumped["airspaces"][1] == {"name": "airspace-2", "x": 5.0, "y": 0.0, "radius": 1.0}
    assert "start_time" not in dumped and "home_amsl_m" not in dumped


@pytest.mark.parametrize("zone, where, words", [
    ({"polygon": [{"x": 0, "y": 0}, {"x": 1, "y": 1}, {"x": 1, "y": 0}, {"x": 0, "y": 1}]}, "airspaces[0].polygon", "crosses itself"),
    ({"polygon": [{"x": 0, "y": 0}, {"x": 1, "y": 1}, {"x": 0, "y": 0}]}, "airspaces[0].polygon", "at least 3"),
    ({"polygon": [{"x": 0, "y": 0}, {"x": 1, "y": 1}, {"x": 2, "y": 2}]}, "airspaces[0].polygon", "no area"),
    ({"polygon": [{"x": 0, "y": 0}, {"x": 1, "y": "1"}, {"x": 2, "y": 0}]}, "airspaces[0].polygon[1].y", "number"),
    ({"x": 1, "y": 1, "radius": 1, "reference": "AMSL", "upper_m": 300}, "airspaces[0].reference", "home_amsl_m"),
    ({"x": 1, "y": 1, "radius": 1, "lower_m": 100, "upper_m": 50}, "airspaces[0]", "upper_m"),
    ({"x": 1, "y": 1, "radius": 1, "active": [{"start": "2026-01-01T00:00:00", "end": "2026-01-02T00:00:00Z"}]},
     "airspaces[0].active[0].start", "timezone"),
    ({"x": 1, "y": 1, "radius": 1, "active": [{"start": "2026-01-02T00:00:00Z", "end": "2026-01-01T00:00:00Z"}]},
     "airspaces[0].active[0]", "end must be after start"),
    ({"x": 1, "y": 1, "radius": 1, "active": [{"start": "0001-01-01T00:00:00+00:01", "end": "2026-01-01T00:00:00Z"}]},
     "airspaces[0].active[0].start", "out of range"),
])
def test_bad_zones_are_refused_by_field(zone, where, words):
    found = issues({**BASE, "airspaces": [zone]})
    assert any(loc == where and words in msg for loc, msg in found), found


@pytest.mark.parametrize("when", ["0001-01-01T00:00:00+00:01", "9999-12-31T23:59:00-01:00"])
def test_a_start_time_that_leaves_the_calendar_in_utc_is_refused_at_its_field(when):
    assert any(loc == "start_time" and "out of range" in msg for loc, msg in issues({**BASE, "start_time": when}))


def test_zones_outside_the_band_or_inactive_are_ignored_with_reasons():
    scn = {**BASE, "start_time": "2026-12-15T12:00:00+01:00", "home_amsl_m": 200.0, "airspaces": [
        {"name": "high", "x": 5, "y": 0.3, "radius": 0.5, "reference": "AMSL", "lower_m": 400},  # 200 m above home
        {"name": "low", "x": 5, "y": 0.3, "radius": 0.5, "upper_m": 60},  # band 70..130 m
        {"name": "later", "x": 5, "y": 0.3, "radius": 0.5,
         "active": [{"start": "2026-12-15T12:00:00Z", "end": "2026-12-15T13:00:00Z"}]},
        {"name": "now", "x": 5, "y": -0.3, "radius": 0.5, "lower_m": 120,
         "active": [{"start": "2026-12-15T10:00:00Z", "end": "2026-12-15T13:00:00Z"}]},
    ]}
    plan = plan_scenario(scn)
    assert [a.name for a in plan.airspaces] == ["now"]
    reasons = {i.name: i.reason for i in plan.ignored_airspaces}
    assert set(reasons) == {"high", "low", "later"}
    assert "lower limit (200 m above home) is above" in reasons["high"]
    assert "upper limit (60 m above home) is below" in reasons["low"]
    assert "not active at the start time 2026-12-15T11:00:00+00:00" in reasons["later"]
    assert "ignored_airspaces" not in plan_scenario({**BASE, "airspaces": scn["airspaces"][3:]}).model_dump()


def test_polygon_vertices_are_bounded_in_all():
    from gcs.scenario import MAX_TOTAL_VERTICES, MAX_VERTICES
    ring = [{"x": 100 + 10 * math.cos(2 * math.pi * k / MAX_VERTICES), "y": 10 * math.sin(2 * math.pi * k / MAX_VERTICES)}
            for k in range(MAX_VERTICES)]
    zones = [{"polygon": [{"x": v["x"] + 30 * i, "y": v["y"]} for v in ring]}
             for i in range(MAX_TOTAL_VERTICES // MAX_VERTICES + 1)]
    found = issues({**BASE, "airspaces": zones})
    assert found == [("airspaces", f"{len(zones) * MAX_VERTICES} polygon vertices in all: at most "
                                   f"{MAX_TOTAL_VERTICES} per scenario")]
