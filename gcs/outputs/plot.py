"""Plan figure: the paper's interception diagram, drawn for an operator.

Geometry is sampled in the plan's plane and mapped to the axes at the end, so one
drawing routine serves both axis kinds: lon/lat (wgs84 plans, the default) and the
local plane in km (or in the scenario's own units when one unit is not one metre).
The Agg canvas is attached to each figure here rather than selected globally, so
importing this module never changes pyplot's backend and the API can render from
worker threads.
"""
from __future__ import annotations

import io
import math
import threading
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

from gcs import densify
from gcs.errors import PlotError
from gcs.outputs.export import ell_indices, ell_label, target_index
from gcs.frame import GEOD, Frame, wrap_lon
from gcs.plan import ArcSegment, Plan

AXES = ("auto", "lonlat", "local")
FORMATS = ("png", "svg")
FIG_SIZE_IN = (12.0, 8.5)
DPI = 110  # 1320 x 935 px

# One colour per meaning; arcs and straights differ in colour and width so they read
# apart in greyscale prints too.
C_ARC = "#1565c0"
C_LINE = "#0d2b52"
C_EXIT = "#7b1fa2"
C_TARGET = "#c62828"
C_AIRSPACE = "#ef9a9a"
C_CLEAR = "#b71c1c"
C_TURN = "#78909c"
C_FLOWN = "#ff8f00"
C_IGNORED = "#9e9e9e"


_RC_LOCK = threading.Lock()


@dataclass(frozen=True)
class View:
    """How plane coordinates become axis coordinates."""

    kind: str  # "lonlat" or "local"
    frame: Frame
    scale: float  # axis units per plane unit (local axes)
    unit: str  # axis unit name for labels and the scale bar
    step: float  # a short plane distance for finding directions on the axes

    def direction(self, at, vec) -> float:
        """On-screen angle (radians) of plane direction `vec` at plane point `at`."""
        n = np.hypot(vec[0], vec[1]) or 1.0
        x0, y0 = self.xy(at[0], at[1])
        x1, y1 = self.xy(at[0] + self.step * vec[0] / n, at[1] + self.step * vec[1] / n)
        return math.atan2(float(y1 - y0) * _aspect(self), float(x1 - x0))

    def xy(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if self.kind == "local":
            return x * self.scale, y * self.scale
        lat, lon = self.frame.inverse(x, y)
        # Keep a plan that straddles the antimeridian continuous on the axes.
        return wrap_lon(lon, self.frame.lon0), np.asarray(lat)

    def from_latlon(self, lat, lon) -> tuple[np.ndarray, np.ndarray]:
        if self.kind == "lonlat":
            return wrap_lon(lon, self.frame.lon0), np.asarray(lat, dtype=float)
        x, y = self.frame.forward(lat, lon)
        return self.xy(x, y)


def make_view(plan: Plan, axes: str = "auto") -> View:
    if axes not in AXES:
        raise PlotError(f"axes must be one of {', '.join(AXES)}, not {axes!r}")
    if plan.frame is None:
        raise PlotError("plan has no frame: cannot place it on axes")
    frame = Frame.from_doc(plan.frame)
    geographic = frame.kind == "projected"
    kind = ("lonlat" if geographic else "local") if axes == "auto" else axes
    step = 1e-3 * max(1e-9, sum(s.length for s in plan.segments))
    if geographic or frame.unit_m != 1.0:
        return View(kind, frame, frame.unit_m / 1000.0, "km", step)
    # Abstract paper units: keep them, a kilometre axis would read 0.025 km.
    return View(kind, frame, 1.0, "units", step)


# --- sampling in the plane --------------------------------------------------------------

ARC_STEP_DEG = 2.0
LINE_PIECES = 23  # lines densified so a straight in the plane maps to the right curve on lon/lat axes
CIRCLE_PIECES = 180


def line_points(p, q) -> np.ndarray:
    return densify.line(p, q, LINE_PIECES)


def circle_points(cx: float, cy: float, r: float) -> np.ndarray:
    return densify.circle((cx, cy), r, CIRCLE_PIECES)


def segment_points(seg) -> np.ndarray:
    if seg.type == "line":
        return line_points(seg.start, seg.end)
    return densify.segment(seg, densify.count(math.degrees(seg.length / seg.radius), ARC_STEP_DEG))


# --- the figure -------------------------------------------------------------------------

def figure(plan: Plan, flown: Sequence[tuple[float, float]] | None = None, axes: str = "auto") -> Figure:
    """Draw `plan` (and an optional flown track of (lat, lon) pairs) on a new Figure."""
    if not plan.ok or not plan.segments:
        raise PlotError(f"only an ok plan with segments can be drawn (status {plan.status!r})")
    view = make_view(plan, axes)
    fig = Figure(figsize=FIG_SIZE_IN, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    plot = lambda pts, **kw: ax.plot(*view.xy(pts[:, 0], pts[:, 1]), **kw)  # noqa: E731

    _airspaces(ax, plan, view)
    _ignored(ax, plan, view)
    _turn_circles(plan, plot)
    _path(ax, plan, view, plot)
    _target(ax, plan, view, plot)
    if flown:
        lat, lon = zip(*flown)
        ax.plot(*view.from_latlon(lat, lon), color=C_FLOWN, lw=1.4, alpha=0.9, zorder=6,
                label="flown track (log)")

    _frame_axes(ax, plan, view)
    _labels(ax, plan, view)
    _scale_bar(ax, view)
    _north_arrow(ax, view)
    _length_table(ax, plan)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, frameon=False)
    ax.set_title(_title(plan), fontsize=12, loc="left")
    return fig


def render_plan(plan: Plan, fmt: str = "png", flown: Sequence[tuple[float, float]] | None = None,
                axes: str = "auto") -> bytes:
    """The plan figure as PNG or SVG bytes."""
    if fmt not in FORMATS:
        raise PlotError(f"format must be one of {', '.join(FORMATS)}, not {fmt!r}")
    buf = io.BytesIO()
    # SVG keeps text as text (searchable, small); no date, so equal plans give equal files.
    meta = {"Date": None} if fmt == "svg" else {}
    # rcParams are process-wide: the lock keeps concurrent renders (API worker threads)
    # from restoring each other's settings mid-save.
    try:
        fig = figure(plan, flown=flown, axes=axes)
        with _RC_LOCK, rc_context({"svg.fonttype": "none", "svg.hashsalt": "gcs"}):
            fig.savefig(buf, format=fmt, metadata=meta)
    except (ArithmeticError, RuntimeError, ValueError) as err:
        # matplotlib and FreeType fail this way on degenerate geometry (a glyph or a path
        # beyond the rasteriser's range): a plot error with the reason, never a traceback.
        raise PlotError(f"the figure could not be drawn ({type(err).__name__}: {err})") from None
    return buf.getvalue()


def _zone_outlines(a) -> tuple[np.ndarray, np.ndarray | None]:
    """The zone and its clearance outline (plane units): a circle and the circle plus margin, or a
    polygon and the rounded polygon that keeps the margin (polygon + disc, arcs at the convex corners)."""
    margin = a.clearance_radius - a.radius
    if not getattr(a, "polygon", None):
        clear = circle_points(a.x, a.y, a.clearance_radius) if margin > a.radius * 1e-6 else None
        return circle_points(a.x, a.y, a.radius), clear
    from shapely.geometry import Polygon as Shape

    zone = np.asarray(a.polygon, dtype=float)
    if margin <= 0:
        return zone, None
    rounded = Shape(zone).buffer(margin, quad_segs=16)
    return zone, np.asarray(rounded.exterior.coords)


def _airspaces(ax, plan: Plan, view: View) -> None:
    for i, a in enumerate(plan.airspaces or []):
        zone, clear = _zone_outlines(a)
        ax.add_patch(Polygon(np.column_stack(view.xy(zone[:, 0], zone[:, 1])), closed=True,
                             facecolor=C_AIRSPACE, edgecolor=C_CLEAR, lw=1.0, alpha=0.55, zorder=1,
                             label="restricted airspace" if i == 0 else None))
        if clear is not None:
            ax.plot(*view.xy(clear[:, 0], clear[:, 1]), color=C_CLEAR, lw=0.8, ls=(0, (1, 1.5)), zorder=2,
                    label="clearance (zone + margin)" if i == 0 else None)
        n = len(plan.airspaces)
        if n <= LABELLED_ZONES:
            # Many zones: the name's first word (a zone file's identifier) in a smaller type.
            text = a.name if n <= FULL_NAMES else a.name.split()[0]
            ax.annotate(text, view.xy(*_label_point(a, zone)), ha="center",
                        va="center", fontsize=9 if n <= FULL_NAMES else 6.5, color="#5d1010", zorder=3)


def _ignored(ax, plan: Plan, view: View) -> None:
    """Zones the planner left out (outside the altitude band, not active), dashed grey, from the
    scenario the plan echoes; they do not widen the figure."""
    zones = {z.get("name"): z for z in (plan.scenario or {}).get("airspaces", [])}
    drawn = 0
    for item in plan.ignored_airspaces or []:
        z = zones.get(item.name)
        if z is None:
            continue
        if "polygon" in z:
            ring = z["polygon"] + z["polygon"][:1]
            x, y = (view.from_latlon([p["lat"] for p in ring], [p["lon"] for p in ring]) if "lat" in ring[0]
                    else view.xy([p["x"] for p in ring], [p["y"] for p in ring]))
        elif "radius_m" in z:
            az = np.linspace(0.0, 360.0, 73)
            lon, lat, _ = GEOD.fwd(np.full(73, z["lon"]), np.full(73, z["lat"]), az, np.full(73, z["radius_m"]))
            x, y = view.from_latlon(lat, lon)
        else:
            pts = circle_points(z["x"], z["y"], z["radius"])
            x, y = view.xy(pts[:, 0], pts[:, 1])
        ax.plot(x, y, color=C_IGNORED, lw=0.9, ls=(0, (3, 2)), zorder=1, scalex=False, scaley=False,
                label="zone left out (altitude band, active time)" if drawn == 0 else None)
        drawn += 1


FULL_NAMES = 12  # zones named in full; up to LABELLED_ZONES by their first word; past that unnamed
LABELLED_ZONES = 80


def _label_point(a, zone: np.ndarray) -> tuple[float, float]:
    if not getattr(a, "polygon", None):
        return a.x, a.y
    from shapely.geometry import Polygon as Shape

    p = Shape(zone).representative_point()  # inside the zone, also when it is concave
    return p.x, p.y


def _turn_circles(plan: Plan, plot: Callable) -> None:
    seen: set[tuple[float, float, float]] = set()
    for seg in plan.segments:
        if seg.type != "arc":
            continue
        key = (round(seg.center[0], 6), round(seg.center[1], 6), round(seg.radius, 6))
        if key in seen:
            continue
        seen.add(key)
        plot(circle_points(seg.center[0], seg.center[1], seg.radius), color=C_TURN, lw=0.8,
             ls=(0, (5, 4)), zorder=2, label="turning circle" if len(seen) == 1 else None)


def _path(ax, plan: Plan, view: View, plot: Callable) -> None:
    labelled: set[str] = set()

    def once(name: str) -> str | None:
        if name in labelled:
            return None
        labelled.add(name)
        return name

    for seg in plan.segments:
        pts = segment_points(seg)
        if seg.role == "exit":
            plot(pts, color=C_EXIT, lw=2.0, ls=(0, (3, 2)), zorder=4, label=once(f"{seg.role} leg (after intercept)"))
        elif seg.type == "arc":
            plot(pts, color=C_ARC, lw=3.0, zorder=5, solid_capstyle="butt", label=once("pursuer arc (C)"))
        else:
            plot(pts, color=C_LINE, lw=1.8, zorder=5, label=once("pursuer straight (S)"))
    # Tangent points: where the pursuer leaves one circle (exit) and joins the next (entry).
    exits, entries = [], []
    segs = plan.segments
    for a, b in zip(segs, segs[1:]):
        if a.type == "arc" and b.type == "line":
            exits.append(b.start)
        elif a.type == "line" and b.type == "arc":
            entries.append(b.start)
    if exits:
        ax.scatter(*view.xy(*np.array(exits).T), s=34, marker="o", facecolor="white", edgecolor=C_LINE,
                   lw=1.4, zorder=7, label="exit tangent point")
    if entries:
        ax.scatter(*view.xy(*np.array(entries).T), s=34, marker="o", color=C_LINE, zorder=7,
                   label="entry tangent point")
    if plan.pursuer is not None:
        p = plan.pursuer
        _pose(ax, view, p.x, p.y, p.theta, C_LINE, "pursuer start")
    else:
        _pose(ax, view, segs[0].start[0], segs[0].start[1], _start_heading(segs[0]), C_LINE, "pursuer start")


def _start_heading(seg) -> float:
    return seg.start_heading if seg.type == "arc" else seg.heading


def _target(ax, plan: Plan, view: View, plot: Callable) -> None:
    ic, tg = plan.intercept, plan.target
    if tg:
        pts = line_points((tg.x, tg.y), (ic.x, ic.y))
        plot(pts, color=C_TARGET, lw=1.8, ls=(0, (6, 2, 1, 2)), zorder=4, label="target track")
        ax.scatter(*view.xy(tg.x, tg.y), s=60, marker="s", color=C_TARGET, zorder=7, label="target start")
        # Arrowhead half-way along the track shows the direction of travel.
        mid = pts[len(pts) // 3]  # not at the middle, where the l-label sits
        d = view.direction(mid, (ic.x - tg.x, ic.y - tg.y))
        ax.annotate("", tuple(float(v) for v in view.xy(*mid)), xytext=(-14 * math.cos(d), -14 * math.sin(d)),
                    textcoords="offset points", zorder=4,
                    arrowprops=dict(arrowstyle="-|>", color=C_TARGET, lw=1.5, mutation_scale=18,
                                    shrinkA=0, shrinkB=0))
    ax.scatter(*view.xy(ic.x, ic.y), s=220, marker="*", color="#ffd600", edgecolor="black", lw=0.8,
               zorder=8, label=f"intercept, t = {ic.time_s:.1f} s\n{_where(plan, view)}")


def _where(plan: Plan, view: View) -> str:
    """The intercept point as an operator reads it: lat/lon, or x, y for abstract local plans."""
    ic = plan.intercept
    if view.unit == "units":
        return f"x = {ic.x:.2f}, y = {ic.y:.2f}"
    return _latlon_text(ic.lat, ic.lon)


def _latlon_text(lat: float, lon: float) -> str:
    return f"{abs(lat):.4f}° {'N' if lat >= 0 else 'S'}, {abs(lon):.4f}° {'E' if lon >= 0 else 'W'}"


def _pose(ax, view: View, x: float, y: float, theta: float, color: str, label: str) -> None:
    """A start marker with a heading arrow of fixed on-screen length."""
    ax.scatter(*view.xy(x, y), s=60, marker="s", color=color, zorder=7, label=label)
    x0, y0 = view.xy(x, y)
    d = view.direction((x, y), (math.cos(theta), math.sin(theta)))
    # "<|-" puts the head at the text end: the arrow starts at the pose and points ahead.
    # Above the l-labels (zorder 9), which may sit on the start turn.
    ax.annotate("", (float(x0), float(y0)), xytext=(38 * math.cos(d), 38 * math.sin(d)),
                textcoords="offset points", zorder=10,
                arrowprops=dict(arrowstyle="<|-", color=color, lw=1.6, mutation_scale=14, shrinkA=0, shrinkB=0))


def _aspect(view: View) -> float:
    """Display units per axis unit of y relative to x (1 on local axes)."""
    if view.kind == "local":
        return 1.0
    return 1.0 / math.cos(math.radians(view.frame.lat0))


def _frame_axes(ax, plan: Plan, view: View) -> None:
    ax.set_aspect(_aspect(view), adjustable="datalim")
    ax.grid(True, color="#e0e0e0", lw=0.6, zorder=0)
    ax.set_axisbelow(True)
    if view.kind == "lonlat":
        ax.set_xlabel("longitude (° E)")
        ax.set_ylabel("latitude (° N)")
    else:
        ax.set_xlabel(f"x east ({view.unit}, local plane)")
        ax.set_ylabel(f"y north ({view.unit}, local plane)")
    ax.margins(0.06)


def _labels(ax, plan: Plan, view: View) -> None:
    """l-labels at each segment's midpoint, pushed off the path on the outside of turns."""
    unit, scale = _length_unit(plan)
    tiny = 1e-6 * sum(seg.length for seg in plan.segments)  # zero-length pieces get no label
    for k, (seg, ell) in enumerate(zip(plan.segments, ell_indices(plan))):
        if ell is None or seg.length <= tiny:
            continue
        at, normal, offset = _label_place(ax, view, seg, first=k == 0)
        _label(ax, view, at, normal, offset, f"{ell_label(ell)} = {seg.length * scale:.2f}",
               C_ARC if seg.type == "arc" else C_LINE)
    ic, tg = plan.intercept, plan.target
    if tg and plan.target_length is not None:
        mid = np.array([(tg.x + ic.x) / 2, (tg.y + ic.y) / 2])
        n = np.array([math.sin(tg.theta), -math.cos(tg.theta)])
        _label(ax, view, mid, n, LABEL_OFFSET_PT, f"{ell_label(target_index(plan))} = {plan.target_length * scale:.2f}",
               C_TARGET)


LABEL_OFFSET_PT = 14.0


def _label_place(ax, view: View, seg, first: bool):
    """Anchor (plane), direction (plane) and offset (points) of a segment's l-label."""
    mid = segment_points(seg)[len(segment_points(seg)) // 2]
    if seg.type == "line":
        return mid, (-math.sin(seg.heading), math.cos(seg.heading)), LABEL_OFFSET_PT
    outward = np.subtract(mid, seg.center)
    if not first:
        return mid, outward, LABEL_OFFSET_PT
    # The first arc starts under the heading arrow. Inside a large circle is empty space;
    # for a small circle, beside the start on the side away from the circle.
    if _radius_pt(ax, view, seg) > 45.0:
        return mid, -outward, LABEL_OFFSET_PT
    h = seg.start_heading
    away = 1.0 if seg.turn == "R" else -1.0  # an R turn's centre is on the right: go left
    return seg.start, (-away * math.sin(h), away * math.cos(h)), 2.6 * LABEL_OFFSET_PT


def _radius_pt(ax, view: View, seg: ArcSegment) -> float:
    """Approximate on-screen radius of an arc's circle, in points, at the current limits."""
    x0, y0 = view.xy(*seg.center)
    x1, y1 = view.xy(seg.center[0], seg.center[1] + seg.radius)
    lo, hi = ax.get_ylim()
    height_pt = ax.get_position().height * ax.figure.get_figheight() * 72.0
    return abs(float(y1 - y0)) / (hi - lo) * height_pt


def _label(ax, view: View, at, normal, offset_pt: float, text: str, color: str) -> None:
    x0, y0 = view.xy(*at)
    d = view.direction(at, normal)
    ax.annotate(text, (float(x0), float(y0)), xytext=(offset_pt * math.cos(d), offset_pt * math.sin(d)),
                textcoords="offset points", ha="center", va="center", fontsize=9, color=color, zorder=9,
                bbox=dict(boxstyle="round,pad=0.2", fc="white", ec=color, lw=0.6, alpha=0.9))


MAX_TABLE_ROWS = 16  # beyond this the side panel has no room; the labels still carry the values


def _length_table(ax, plan: Plan) -> None:
    """The paper's l-vector and f beside the axes, as in its result tables."""
    if not plan.lengths or len(plan.lengths) > MAX_TABLE_ROWS:
        return
    unit, scale = _length_unit(plan)
    names = [ell_label(i) for i in range(1, len(plan.lengths) + 1)]
    values = [f"{v * scale:.2f}" for v in plan.lengths]
    if plan.f is not None:
        names.append("f")
        values.append(f"{plan.f * scale:.2f}")
    # Two columns (names left, values right-aligned): DejaVu Sans Mono has no ℓ glyph.
    style = dict(transform=ax.transAxes, va="top", fontsize=9, linespacing=1.3, clip_on=False)
    ax.text(1.03, 0.64, f"lengths ({unit})\n" + "\n".join(names), ha="left", **style)
    ax.text(1.03 + 0.13, 0.64, "\n" + "\n".join(values), ha="right", **style)


def _length_unit(plan: Plan) -> tuple[str, float]:
    """Unit the l-labels are printed in: km for metre plans, the scenario's own units otherwise."""
    frame = plan.frame
    if frame is not None and (frame.kind == "projected" or frame.unit_m != 1.0):
        return "km", frame.unit_m / 1000.0
    return "units", 1.0


def _nice(x: float) -> float:
    """Largest 1, 2 or 5 times a power of ten not above x."""
    p = 10 ** math.floor(math.log10(x))
    return max(m * p for m in (1, 2, 5) if m * p <= x)


def _scale_bar(ax, view: View) -> None:
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    if view.kind == "local":
        length = _nice((x1 - x0) / 5)
        size = length
    else:
        # Ground distance across the axes at mid-latitude, then back to degrees of longitude.
        lat = (y0 + y1) / 2
        _, _, width_m = GEOD.inv(x0, lat, x1, lat)
        unit_m = view.frame.unit_m if view.unit == "km" else 1.0
        length = _nice(width_m / 5 / (1000.0 if view.unit == "km" else unit_m))
        lon2, _, _ = GEOD.fwd((x0 + x1) / 2, lat, 90.0, length * (1000.0 if view.unit == "km" else 1.0))
        # GEOD.fwd answers in [-180, 180]: near the antimeridian the difference wraps by 360
        # degrees, and a 360-degree bar on a 0.001-degree axis overflowed the rasteriser.
        size = (lon2 - (x0 + x1) / 2 + 180.0) % 360.0 - 180.0
    label = f"{length:g} {view.unit}"
    # Beside the axes, under the legend, where it can never hide part of the path.
    bar = AnchoredSizeBar(ax.transData, size, label, loc="lower left", pad=0.4, borderpad=0.0,
                          sep=4, frameon=False, size_vertical=0, color="black",
                          fontproperties={"size": 10}, bbox_to_anchor=(1.03, 0.02),
                          bbox_transform=ax.transAxes)
    bar.set_clip_on(False)
    ax.add_artist(bar)


def _north_arrow(ax, view: View) -> None:
    """Arrow to true north at the middle of the view (grid north differs on local axes)."""
    if view.kind == "lonlat":
        d = math.pi / 2
    else:
        x0, x1 = ax.get_xlim()
        y0, y1 = ax.get_ylim()
        cx, cy = (x0 + x1) / 2 / view.scale, (y0 + y1) / 2 / view.scale
        lat, lon = view.frame.latlon((cx, cy))
        d = view.frame.plane_angle(lat, lon, 0.0)
    tip = (1.07, 0.2)
    ax.annotate("N", xy=tip, xycoords="axes fraction", xytext=(-30 * math.cos(d), -30 * math.sin(d)),
                annotation_clip=False,
                textcoords="offset points", ha="center", va="center", fontsize=11, fontweight="bold",
                arrowprops=dict(arrowstyle="-|>", color="black", lw=1.6, mutation_scale=18, shrinkA=6),
                zorder=10)


def _title(plan: Plan) -> str:
    name = plan.name or "plan"
    unit, scale = _length_unit(plan)
    parts = [f"{name}: {plan.route or 'route'}"]
    if plan.f is not None:
        parts.append(f"f = {plan.f * scale:.2f} {unit}")
    if plan.intercept:
        parts.append(f"intercept t = {plan.intercept.time_s:.1f} s")
    return "   ".join(parts)
