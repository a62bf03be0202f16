"""Plan figures: PNG/SVG bytes, labels per the paper's l-indexing, axes kinds, flown overlay."""
from __future__ import annotations

import argparse
import io
import math
import xml.etree.ElementTree as ET

import matplotlib.image as mpimg
import pytest

from gcs.commands import plot as plot_cmd
from gcs.session.inputs import load_input
from gcs.frame import Frame
from gcs.session.log import SessionWriter, location_fix
from gcs.plan import ArcSegment, Intercept, LineSegment, Plan
from gcs.errors import PlotError
from gcs.outputs.plot import figure, render_plan


def _airspace(frame: Frame, name: str, x: float, y: float, r: float, clear: float) -> dict:
    lat, lon = frame.latlon((x, y))
    return {"name": name, "x": x, "y": y, "radius": r, "clearance_radius": clear, "tour_radius": clear,
            "lat": lat, "lon": lon, "radius_m": r, "margin_m": clear - r}


def hand_plan(geo: bool = False) -> Plan:
    """An ex2c-shaped plan (R, S, R, S, L, S, then an exit turn) integrated from its lengths.

    geo=True places it as a wgs84 plan in metres (x1000) on a stereographic frame.
    """
    k = 1000.0 if geo else 1.0
    frame = Frame.stereographic(23.0, 90.0, 1000.0) if geo else Frame.local(0.0, 0.0, 100.0, 1.0)
    steps = [("R", 2.04, 1, "start-turn", None), ("S", 11.33, 0, "path", None),
             ("R", 5.85, 4, "airspace", "a1"), ("S", 2.07, 0, "path", None),
             ("L", 1.24, 4, "airspace", "a2"), ("S", 12.66, 0, "path", None), ("R", 6.0, 1, "exit", None)]
    x = y = t = 0.0
    th, v = math.pi, 7.0 * k
    segs = []
    for turn, length, r, role, asp in steps:
        length, r = length * k, r * k
        ll = lambda p: frame.latlon(p)  # noqa: E731
        if turn == "S":
            e = (x + length * math.cos(th), y + length * math.sin(th))
            segs.append(LineSegment(start=(x, y), end=e, length=length, heading=th, t_start=t,
                                    t_end=t + length / v, role=role, start_latlon=ll((x, y)), end_latlon=ll(e)))
        else:
            sg = 1 if turn == "L" else -1
            c = (x - sg * r * math.sin(th), y + sg * r * math.cos(th))
            a1 = math.atan2(y - c[1], x - c[0]) + sg * length / r
            e = (c[0] + r * math.cos(a1), c[1] + r * math.sin(a1))
            segs.append(ArcSegment(start=(x, y), end=e, center=c, radius=r, turn=turn, length=length,
                                   start_heading=th, end_heading=th + sg * length / r, t_start=t,
                                   t_end=t + length / v, role=role, airspace=asp, start_latlon=ll((x, y)),
                                   end_latlon=ll(e), center_latlon=ll(c), radius_m=r * frame.unit_m))
            th += sg * length / r
        x, y = e
        t = segs[-1].t_end
    path = segs[:-1]
    T = path[-1].t_end
    ix, iy = path[-1].end
    lat, lon = frame.latlon((ix, iy))
    tl = 2.0 * k * T
    lengths = [0, 2.04, 11.33, 0, 5.85, 2.07, 1.24, 0, 12.66]
    return Plan(status="ok", mode="tour", route="RS+RS+LS+S_T",
                intercept=Intercept(time_s=T, x=ix, y=iy, lat=lat, lon=lon),
                pursuer_length=v * T, target_length=tl, f=v * T + tl,
                lengths=[n * k for n in lengths] + [tl], segments=segs, frame=frame.doc(),
                pursuer={"x": 0.0, "y": 0.0, "theta": math.pi, "speed": v, "min_turn_radius": k,
                         "lat": frame.lat0, "lon": frame.lon0, "alt_m": 100.0, "heading_deg": 270.0,
                         "speed_mps": v, "min_turn_radius_m": k},
                target={"x": ix, "y": iy + tl, "theta": 1.5 * math.pi, "speed": 2.0 * k,
                        "lat": frame.latlon((ix, iy + tl))[0], "lon": frame.latlon((ix, iy + tl))[1],
                        "heading_deg": 180.0, "speed_mps": 2.0 * k},
                airspaces=[_airspace(frame, name, x * k, y_ * k, 4 * k, 4.2 * k)
                           for name, x, y_ in (("a1", 6, 8), ("a2", 15, 15))],
                verification={"ok": True}, scenario={"name": "hand", "frame": "wgs84" if geo else "local"})


def test_png_is_a_real_image_of_readable_size():
    png = render_plan(hand_plan())
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(io.BytesIO(png))
    assert img.shape[1] >= 800 and img.shape[0] >= 600


def test_svg_labels_segments_with_the_papers_l_indices():
    svg = render_plan(hand_plan(), fmt="svg").decode()
    ET.fromstring(svg)  # well-formed XML
    for label in ("ℓ2 = 2.04", "ℓ3 = 11.33", "ℓ5 = 5.85", "ℓ6 = 2.07", "ℓ7 = 1.24", "ℓ9 = 12.66", "ℓ10 = "):
        assert label in svg
    assert "ℓ1 =" not in svg and "ℓ4 =" not in svg  # zero-length arcs are not drawn
    assert "exit leg" in svg


def test_geographic_plan_defaults_to_lonlat_axes_and_local_option_gives_km():
    plan = hand_plan(geo=True)
    ax = figure(plan).axes[0]
    assert "longitude" in ax.get_xlabel() and "latitude" in ax.get_ylabel()
    lon0, lon1 = ax.get_xlim()
    assert lon0 < 90.0 < lon1  # the frame is centred on 90 E; the path spans both sides
    ax = figure(plan, axes="local").axes[0]
    assert "km" in ax.get_xlabel()
    x0, x1 = ax.get_xlim()
    assert -5 < x0 < 0 and 20 < x1 < 35  # the path spans about -1..25 km
    svg = render_plan(plan, fmt="svg").decode()
    assert "ℓ3 = 11.33" in svg  # metre plans are labelled in km


def test_local_plan_keeps_its_own_units():
    ax = figure(hand_plan()).axes[0]
    assert "units" in ax.get_xlabel()


def test_flown_track_is_overlaid():
    plan = hand_plan(geo=True)
    flown = [(s.start_latlon[0], s.start_latlon[1]) for s in plan.segments]
    ax = figure(plan, flown=flown).axes[0]
    lines = [ln for ln in ax.get_lines() if ln.get_label().startswith("flown")]
    assert len(lines) == 1 and len(lines[0].get_xdata()) == len(flown)


def test_bad_inputs_raise_plot_errors():
    with pytest.raises(PlotError, match="ok plan"):
        figure(Plan(status="infeasible", reason="no path"))
    with pytest.raises(PlotError, match="axes"):
        figure(hand_plan(), axes="polar")
    with pytest.raises(PlotError, match="format"):
        render_plan(hand_plan(), fmt="jpg")


def _run_plot(argv):
    parser = argparse.ArgumentParser()
    plot_cmd.register(parser.add_subparsers())
    args = parser.parse_args(["plot", *argv])
    return args.func(args)


def test_plot_command_draws_a_session_log_with_its_flown_track(tmp_path):
    plan = hand_plan(geo=True)
    log = tmp_path / "session.mcap"
    fixes = [(s.end_latlon[0], s.end_latlon[1]) for s in plan.segments]
    with SessionWriter(log) as w:
        w.write("/plan", plan.model_dump(mode="json"))
        for i, (lat, lon) in enumerate(fixes):
            w.write("/vehicle/fix", location_fix(i * 10**9, lat, lon, 1000.0))
    src = load_input(log)
    assert src.source == "session"
    assert len(src.flown) == len(fixes)
    for got, want in zip(src.flown, fixes):
        assert got == pytest.approx(want)
    out = tmp_path / "fig.svg"
    assert _run_plot([str(log), "--out", str(out)]) == 0
    assert "flown track" in out.read_text()
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(plan.model_dump_json())
    assert _run_plot([str(plan_file), "--out", str(tmp_path / "fig.png"), "--axes", "local"]) == 0
    assert mpimg.imread(str(tmp_path / "fig.png")).shape[0] >= 600


def test_concurrent_renders_give_identical_svg_with_text():
    from concurrent.futures import ThreadPoolExecutor

    plan = hand_plan(geo=True)
    with ThreadPoolExecutor(4) as pool:
        out = list(pool.map(lambda fmt: render_plan(plan, fmt), ["svg", "png", "svg", "png", "svg"]))
    svgs = out[::2]
    assert len(set(svgs)) == 1 and "ℓ3 = 11.33" in svgs[0].decode()


def _planned(**changes) -> Plan:
    import json
    from pathlib import Path

    from gcs.planning.planner import plan_scenario
    from gcs.scenario import parse_scenario
    data = json.loads((Path(__file__).parents[1] / "examples" / "ex1a.json").read_text())
    return plan_scenario(parse_scenario({**data, **changes}))


def test_lonlat_axes_at_the_antimeridian_get_a_scale_bar_inside_the_axes():
    # origin lon 180: the bar's end came back from the geodesic at -180, a 360-degree bar on
    # a 0.001-degree axis, and FreeType overflowed drawing its label.
    plan = _planned(origin={"lat": 80.0, "lon": 180.0})
    fig = figure(plan, axes="lonlat")
    ax = fig.axes[0]
    (bar,) = [a for a in ax.artists if hasattr(a, "size_bar")]
    width = bar.size_bar.get_children()[0].get_width()
    x0, x1 = ax.get_xlim()
    assert 0 < width < (x1 - x0)
    image = mpimg.imread(io.BytesIO(render_plan(plan, fmt="png", axes="lonlat")), format="png")
    assert image.shape[0] > 100 and image.shape[1] > 100


def test_a_renderer_failure_is_a_plot_error_with_its_reason(monkeypatch):
    from matplotlib.figure import Figure

    def overflow(*_a, **_k):
        raise RuntimeError("FT_Render_Glyph failed with error 0x62: raster overflow")
    monkeypatch.setattr(Figure, "savefig", overflow)
    with pytest.raises(PlotError, match=r"could not be drawn \(RuntimeError: FT_Render_Glyph"):
        render_plan(_planned(), fmt="png")


def test_polygon_zones_are_drawn_as_polygons_with_their_rounded_clearance():
    from matplotlib.patches import Polygon as Patch
    from shapely.geometry import Polygon as Shape

    from gcs.planning.planner import plan_scenario
    from gcs.scenario import parse_scenario

    ell = [{"x": 3, "y": -1}, {"x": 5, "y": -1}, {"x": 5, "y": 0}, {"x": 4, "y": 0}, {"x": 4, "y": 2},
           {"x": 3, "y": 2}]
    plan = plan_scenario(parse_scenario({
        "frame": "local", "safety_margin": 0.2, "airspaces": [{"name": "L", "polygon": ell}],
        "pursuer": {"x": 0, "y": 0, "theta": 0, "speed": 5, "min_turn_radius": 1},
        "target": {"x": 10, "y": 0, "theta": 1.5, "speed": 1}}))
    assert plan.ok
    fig = figure(plan)
    ax = fig.axes[0]
    zone = next(p for p in ax.patches if isinstance(p, Patch) and p.get_label() == "restricted airspace")
    drawn = Shape(zone.get_xy())
    assert drawn.area == pytest.approx(Shape([(v["x"], v["y"]) for v in ell]).area, rel=1e-6)  # not a circle
    (clear,) = [ln for ln in ax.lines if ln.get_label() == "clearance (zone + margin)"]
    rounded = Shape(list(zip(*clear.get_data())))
    assert rounded.area == pytest.approx(Shape([(v["x"], v["y"]) for v in ell]).buffer(0.2).area, rel=1e-3)
    assert "L" in [t.get_text() for t in ax.texts]
