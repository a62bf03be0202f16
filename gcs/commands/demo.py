"""The end-to-end demo: plan, upload to the mock vehicle, fly it fast, write every output.

One session, in order: plan the scenario; start `sitl_mock.MockVehicle` in this process
on a loopback port chosen by the OS; on one vehicle session (gcs.mavlink.session), recorded
by the one session recorder (gcs.session.recorder), upload mission and fence, read them
back and compare, start the mission and record the flight until the intercept waypoint;
then write the plan, its exports, the figure with the flown track and the MCAP session
log, and measure how far the aircraft was from the target when the plan said it would
intercept it.

The mock flies the plan's own start state (position, course, height, speed), so
"mission time" is time since it was armed; the target moves on the WGS84 geodesic
from its start along its initial course, as the scenario describes it.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.commands import options, wind_from
from gcs.commands.files import write_output
from gcs.errors import DemoError, LinkError
from gcs.outputs.export import build_for_export, to_qgc, to_waypoints
from gcs.frame import GEOD, target_position
from gcs.session.log import SessionWriter
from gcs.plan import Plan
from gcs.session.recorder import SessionRecorder, UploadOptions
from gcs.session.records import TrackRecord
from gcs.vehicle import turn_limits

DEFAULT_SPEEDUP = 100.0
# The simulated airframe turns a little tighter than the planning limit, as a real one
# must: L1 guidance needs some authority left over to correct onto a minimum-radius arc.
TURN_HEADROOM = 0.8
FLIGHT_MARGIN = 3.0  # wall-time allowance for the flight, as a multiple of the planned time
MAX_FLIGHT_WALL_S = 45.0  # keeps the whole demo under a minute whatever the speedup
AFTER_INTERCEPT_SIM_S = 5.0  # keep recording a little past the intercept to interpolate there
TRACKING_FLOOR_M = 50.0  # misses below this are guidance noise at any scale
REDRAW_S = 0.1  # progress bar redraw interval on a terminal

FILES = ("plan.json", "plan.geojson", "mission.plan", "mission.waypoints", "plot.png", "plot.svg",
         "session.mcap")


@dataclass(frozen=True)
class DemoOptions:
    out_dir: Path = Path("gcs-demo")
    scenario: Path | None = None  # None: the embedded Bangladesh case
    zones: Path | None = None  # a zone file merged into the scenario's airspaces
    speedup: float = DEFAULT_SPEEDUP
    arc_mode: str = "loiter"
    profile: str = "ardupilot-plane"
    # The airframe's turn (docs/mavlink.md "Turn deficit"), by build_mission's names (turn_gain,
    # l1_period_s, roll_limit_deg): planned and built for, and the mock flies with that turn gain.
    airframe: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Miss:
    """Flown track against the target, both at the same mission time."""

    at_intercept_m: float | None  # at the planned intercept time (interpolated)
    closest_m: float  # over every recorded position
    closest_t_s: float


@dataclass
class DemoResult:
    plan: Plan
    files: dict[str, Path]
    upload: Any  # gcs.mavlink.session.UploadResult
    positions: list[dict]
    miss: Miss | None
    reached: bool
    plan_s: float
    flight_wall_s: float
    speedup: float
    report: list[str] = field(default_factory=list)


# --- progress on stderr ---------------------------------------------------------------

class ProgressBar:
    """A plain-text bar: redrawn in place on a terminal, a line per tenth otherwise."""

    def __init__(self, stream: TextIO | None = None, width: int = 30):
        self.stream = stream or sys.stderr
        self.width = width
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._label = ""
        self._tenth = -1
        self._drawn = 0.0

    def update(self, label: str, frac: float, detail: str = "") -> None:
        frac = min(1.0, max(0.0, frac))
        if label != self._label:
            self.finish()
            self._label, self._tenth = label, -1
        tenth, now = int(frac * 10), time.monotonic()
        if self.tty:
            # Redraw at most ten times a second (callbacks come per message), always at 100 %.
            if frac < 1.0 and now - self._drawn < REDRAW_S and self._tenth >= 0:
                return
        elif tenth == self._tenth:
            return
        self._tenth, self._drawn = tenth, now
        n = int(round(frac * self.width))
        line = f"{label:<16} [{'#' * n}{'.' * (self.width - n)}] {frac * 100:3.0f}% {detail}"
        self.stream.write(("\r" + line + "\x1b[K") if self.tty else line + "\n")
        self.stream.flush()

    def finish(self) -> None:
        if self.tty and self._label:
            self.stream.write("\n")
            self.stream.flush()
        self._label = ""


# --- the session recorder -------------------------------------------------------------

def target_at(plan: Plan, t_s):
    """The target's (lat, lon) at mission time(s) t: geodesic from its start along its course."""
    tg = plan.target
    return target_position(tg.lat, tg.lon, tg.heading_deg, tg.speed_mps, t_s)


def mission_start_ms(plan: Plan, positions: list[dict]) -> float | None:
    """Boot time (ms) at which the aircraft left the plan's start point.

    The mock holds the aircraft at the start until armed; the first position away from
    it and its distance from the start, flown at the planned speed, place the arming
    instant between two position reports. In wind the ground speed is not the planned
    (true air) speed: the report's own ground velocity is used when it has one.
    """
    lat0, lon0 = plan.pursuer.lat, plan.pursuer.lon
    for p in positions:
        _, _, d = GEOD.inv(lon0, lat0, p["lon"], p["lat"])
        if d > 0.5:
            speed = plan.pursuer.speed_mps
            if plan.wind is not None and "vx_mps" in p:
                speed = math.hypot(p["vx_mps"], p["vy_mps"]) or speed
            return p["time_boot_ms"] - 1000.0 * d / speed
    return None


MISS_STEP_S = 0.1  # resolution of the closest-approach search between position reports


def miss_distance(plan: Plan, positions: list[dict]) -> Miss | None:
    """Distance from the flown track to the target at the same mission time.

    The track is interpolated linearly between reports (a second or two apart, so the
    error is metres) on a fine time grid; the target is placed exactly at each time.
    """
    t0 = mission_start_ms(plan, positions)
    if t0 is None:
        return None
    t = np.array([(p["time_boot_ms"] - t0) / 1000.0 for p in positions])
    keep = t >= 0
    if keep.sum() < 2:
        return None
    t = t[keep]
    lat = np.array([p["lat"] for p in positions])[keep]
    # Unwrapped so a track across the antimeridian interpolates the short way.
    lon = np.degrees(np.unwrap(np.radians([p["lon"] for p in positions])))[keep]
    grid = np.union1d(t, np.arange(t[0], t[-1], MISS_STEP_S))
    T = plan.intercept.time_s
    if t[0] <= T <= t[-1]:
        grid = np.union1d(grid, [T])
    flat, flon = np.interp(grid, t, lat), np.interp(grid, t, lon)
    tlat, tlon = target_at(plan, grid)
    d = np.asarray(GEOD.inv(flon, flat, tlon, tlat)[2])
    k = int(np.argmin(d))
    at = float(d[np.searchsorted(grid, T)]) if t[0] <= T <= t[-1] else None
    return Miss(at, float(d[k]), float(grid[k]))


# --- the demo -------------------------------------------------------------------------

def load_demo_scenario(path: Path | None, zones: Path | None = None):
    from gcs.zones import load_scenario
    scenario, notes = load_scenario(path, zones)
    for note in notes:
        print(f"gcs demo: zones: {note}", file=sys.stderr)
    return scenario


def _vehicle_config(plan: Plan, speedup: float, airframe: dict[str, float] | None = None) -> dict:
    p = plan.pursuer
    wind = {} if plan.wind is None else dict(wind_mps=plan.wind.speed_mps, wind_from_deg=plan.wind.from_deg)
    turn = {k: v for k, v in (airframe or {}).items() if k in ("turn_gain", "l1_period_s")}
    return dict(home=(p.lat, p.lon, 0.0), heading_deg=p.heading_deg, start_alt_m=p.alt_m,
                airspeed_mps=p.speed_mps, turn_radius_m=TURN_HEADROOM * p.min_turn_radius_m,
                speedup=speedup, **wind, **turn)  # the mock flies in the wind the scenario gives, with its airframe


def run_demo(opts: DemoOptions, bar: ProgressBar | None = None) -> DemoResult:
    """Everything `gcs demo` does; returns what the summary needs. Always stops the vehicle."""
    if not (math.isfinite(opts.speedup) and 1.0 <= opts.speedup <= 1000.0):
        raise DemoError(f"speedup must be between 1 and 1000, not {opts.speedup:g}")
    MockVehicle = _mock_class()
    from gcs.mavlink.profiles import upload_limits
    from gcs.planning.planner import plan_scenario

    bar = bar or ProgressBar()
    scenario = load_demo_scenario(opts.scenario, opts.zones)
    bar.update("plan", 0.0)
    t = time.monotonic()
    # for the vehicle flown (home at sea level, as _vehicle_config places it): its arcs are stored loiters
    turn = turn_limits(opts.airframe, scenario)
    limits = upload_limits(opts.profile, scenario.altitude_m(), **turn)
    plan = plan_scenario(scenario, limits=limits)
    plan = wind_from.noted(plan, [limits.note()])
    plan_s = time.monotonic() - t
    bar.update("plan", 1.0, f"{plan.route} in {plan_s:.2f} s")
    bar.finish()

    out = Path(opts.out_dir)
    files = {name: out / name for name in FILES}  # write_output makes the directory
    mission, fence = build_for_export(plan, opts.arc_mode, opts.profile, **opts.airframe)
    write_output(files["plan.json"], plan.model_dump_json(indent=1) + "\n")
    write_output(files["plan.geojson"], json.dumps(plan.geojson, indent=1) + "\n")
    write_output(files["mission.plan"], to_qgc(plan, mission, fence.items))
    write_output(files["mission.waypoints"], to_waypoints(mission))

    vehicle = MockVehicle(listen="udpin:127.0.0.1:0", profile=opts.profile,
                          **_vehicle_config(plan, opts.speedup, opts.airframe))
    with SessionWriter(files["session.mcap"]) as log:
        rec = SessionRecorder(log)
        rec.plan(plan)
        try:
            vehicle.start()
        except OSError as err:
            raise LinkError(f"cannot start the mock vehicle on 127.0.0.1: {err}") from None
        upload_opts = UploadOptions(connect=f"udpout:127.0.0.1:{vehicle.port}", arc_mode=opts.arc_mode,
                                    fence=True, start=True, verify=True, profile=opts.profile, **opts.airframe)
        try:
            with rec.upload(plan, upload_opts, lambda stage, done, total: bar.update(stage, done / max(1, total)),
                            built=(mission, fence)) as session:
                upload = session.run(verify=True, start=False)
                bar.finish()
                track, flight_wall_s = _fly(plan, session, rec, bar, opts)
                upload.started = session.started  # the duration stays the upload's own
        finally:
            vehicle.stop()
        rec.done(upload, track)

    _write_figures(plan, rec.positions, files, bar)
    return DemoResult(plan, files, upload, list(rec.positions), miss_distance(plan, rec.positions),
                      bool(track.reached), plan_s, flight_wall_s, opts.speedup,
                      list(upload.report))


def _mock_class():
    # From the submodule: an editable install made before sitl_mock/__init__.py existed
    # maps the package as a namespace, whose top level exports nothing.
    try:
        from sitl_mock.vehicle import MockVehicle  # the mock is only needed here
    except ImportError as err:
        raise DemoError(f"the mock vehicle (sitl_mock) cannot be imported: {err}") from None
    return MockVehicle


def _fly(plan: Plan, session, rec: SessionRecorder, bar: ProgressBar,
         opts: DemoOptions) -> tuple[TrackRecord, float]:
    """Start the uploaded mission and record it until the intercept waypoint (and a little past).

    Returns the track (reached: the intercept waypoint was) and the wall time the flight took.
    """
    mission = session.mission
    planned = plan.intercept.time_s
    # Generous (a loaded host slows the simulation down) but bounded.
    timeout = min(MAX_FLIGHT_WALL_S, max(30.0, FLIGHT_MARGIN * planned / opts.speedup + 5.0))
    first_ms: list[float] = []

    def show(pos: dict) -> None:
        first_ms[:] = first_ms or [pos["time_boot_ms"]]
        t = (pos["time_boot_ms"] - first_ms[0]) / 1000.0
        bar.update("fly", t / planned, f"t = {t:6.0f} s of {planned:.0f} s")

    rec.positions.clear()  # the upload's reports are of the aircraft held at the start
    t0 = time.monotonic()
    session.start()  # AUTO, arm, MISSION_START
    rec.on_position = show
    session.track(until_seq=mission.intercept_seq, timeout_s=timeout)
    reached = any(seq >= mission.intercept_seq for seq in session.reached)
    session.track(until_seq=len(mission.items) + 1, timeout_s=max(0.2, AFTER_INTERCEPT_SIM_S / opts.speedup))
    rec.on_position = None
    bar.finish()
    wall = time.monotonic() - t0
    return TrackRecord(positions=len(rec.positions), duration_s=round(wall, 3), until_seq=mission.intercept_seq,
                       reached=reached), wall


def _write_figures(plan: Plan, positions: list[dict], files: dict[str, Path], bar: ProgressBar) -> None:
    from gcs.outputs.plot import render_plan

    flown = [(p["lat"], p["lon"]) for p in positions]
    bar.update("plot", 0.0)
    write_output(files["plot.png"], render_plan(plan, "png", flown=flown))
    write_output(files["plot.svg"], render_plan(plan, "svg", flown=flown))
    bar.update("plot", 1.0)
    bar.finish()


# --- summary --------------------------------------------------------------------------

def latlon_text(lat: float, lon: float) -> str:
    """'23.100000 N, 90.200000 E'; S and W for negative latitude and longitude."""
    return f"{abs(lat):.6f} {'S' if lat < 0 else 'N'}, {abs(lon):.6f} {'W' if lon < 0 else 'E'}"


def _fence_text(items: list) -> str:
    circles = sum(1 for it in items if it.command == mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
    # a polygon of n vertices is n items, each with n in param1
    polygons = round(sum(1.0 / it.param1 for it in items
                         if it.command == mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION))
    return f"{circles} exclusion circles" + (f", {polygons} exclusion polygons" if polygons else "")


def summary(res: DemoResult) -> str:
    from gcs.outputs.table import format_table

    plan = res.plan
    ic = plan.intercept
    name = plan.name or "scenario"
    m = res.upload.mission
    lines = [
        f"{name}: {plan.mode} mode, route {plan.route}, planned in {res.plan_s:.2f} s, "
        f"verified {'yes' if plan.verification and plan.verification.ok else 'NO'}",
        "",
        format_table(plan),
        "",
        f"intercept: {latlon_text(ic.lat, ic.lon)} at t = {ic.time_s:.1f} s",
        f"mission: {len(m.items)} items ({m.arc_mode} arcs, {m.fallbacks} as waypoints), "
        f"fence: {_fence_text(res.upload.fence_items)}; {res.upload.items_acked} items acked, "
        f"{res.upload.retries} retries, read back {'equal' if res.upload.verified else 'not checked'}",
        f"flight: x{res.speedup:g} in {res.flight_wall_s:.1f} s wall, {len(res.positions)} positions, "
        + ("intercept waypoint reached" if res.reached else "intercept waypoint NOT reached"),
    ]
    lines += [line for line in res.report if line.startswith("fence:")]  # zones left out of the fence
    if res.miss is not None:
        at = "n/a" if res.miss.at_intercept_m is None else f"{res.miss.at_intercept_m:.0f} m"
        lines.append(f"miss distance: {at} from the target at the planned intercept time; closest "
                     f"approach {res.miss.closest_m:.0f} m at t = {res.miss.closest_t_s:.1f} s")
        path_m = plan.pursuer_length * plan.frame.unit_m
        if res.miss.at_intercept_m is None or res.miss.at_intercept_m > max(TRACKING_FLOOR_M, 0.02 * path_m):
            lines.append(f"note: the flight did not follow the plan (path {path_m:.0f} m, turn radius "
                         f"{plan.pursuer.min_turn_radius_m:g} m): the vehicle model cannot fly it at "
                         "this scale; see plot.png")
    lines.append("files:")
    lines += [f"  {p}" for p in res.files.values()]
    return "\n".join(lines)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo", help="plan, upload and fly the Bangladesh case (or --scenario) on the mock vehicle",
        description="Plan a scenario, start the mock fixed-wing vehicle on loopback, upload mission "
                    "and fence, fly it at high speed, and write plan.json, plan.geojson, mission.plan "
                    "(QGroundControl), mission.waypoints (QGC WPL 110), plot.png, plot.svg and "
                    "session.mcap; then print a summary with the miss distance in flight.")
    p.add_argument("--out", "-o", type=Path, default=Path("gcs-demo"), metavar="DIR",
                   help="output directory (default ./gcs-demo)")
    p.add_argument("--scenario", type=Path, metavar="FILE",
                   help="scenario JSON (default: the embedded Bangladesh case)")
    p.add_argument("--zones", type=Path, metavar="FILE",
                   help="zone file (GeoJSON or ED-269 JSON) merged into the scenario's airspaces")
    p.add_argument("--speedup", type=options.bounded(1, 1000), default=DEFAULT_SPEEDUP, metavar="K",
                   help=f"simulated seconds per wall second (default {DEFAULT_SPEEDUP:g})")
    p.add_argument("--arc-mode", choices=("loiter", "waypoints"), default="loiter")
    options.airframe(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    res = run_demo(DemoOptions(out_dir=args.out, scenario=args.scenario, zones=args.zones,
                               speedup=args.speedup,
                               arc_mode=args.arc_mode, airframe=options.airframe_options(args)))
    print(summary(res))
    return 0 if res.reached else 1
