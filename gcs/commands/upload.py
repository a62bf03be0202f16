"""`gcs upload SCENARIO_OR_PLAN.json --connect URL`: build the mission, upload, verify, start.

A file with a "segments" key is a plan document; anything else is a scenario and is
planned first. Progress goes to stderr, the summary to stdout. The upload is recorded
in a session log (gcs/session/recorder.py): `--log FILE`, by default NAME-upload.mcap
in the current directory after the input file, never over an existing file.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from pydantic import ValidationError

from gcs.commands import options, wind_from
from gcs.errors import ScenarioError, SessionDamagedError, UsageError
from gcs.mavlink.link import GCS_COMPONENT
from gcs.mavlink.mission import ARC_MODES
from gcs.plan import Plan
from gcs.mavlink.profiles import PROFILE_NAMES
from gcs.mavlink.session import AIR_WINDOW_S
from gcs.scenario import GeoScenario, issues_from, parse_scenario, read_json
from gcs.session.recorder import UploadOptions, record_upload
from gcs.vehicle import turn_limits


def register(sub):
    p = sub.add_parser("upload", help="upload a plan's mission (and fence) to a vehicle")
    p.add_argument("input", metavar="SCENARIO_OR_PLAN.json",
                   help="a plan document (has 'segments') or a scenario to plan first")
    # Required: an upload changes what an aircraft will fly, so the aircraft is named, never
    # assumed (udpout:127.0.0.1:14550 is where ground stations, not vehicles, usually listen).
    p.add_argument("--connect", required=True, type=options.connection, metavar="URL",
                   help="the vehicle: udpout:HOST:PORT (e.g. udpout:127.0.0.1:5760 for sitl_mock --listen "
                        "udpin:127.0.0.1:5760), udpin:HOST:PORT, tcp:HOST:PORT or serial:/dev/PORT[:BAUD] (a real serial port; see docs/mavlink.md)")
    p.add_argument("--arc-mode", choices=ARC_MODES, default="loiter",
                   help="arcs as LOITER_TURNS with tangent exit (default) or as waypoints")
    p.add_argument("--profile", choices=PROFILE_NAMES, default="ardupilot-plane",
                   help="the vehicle's kind: a scenario is planned for its limits (arcs on radii it stores as "
                        "loiters), the mission built as it stores items (default: ardupilot-plane)")
    p.add_argument("--fence", action="store_true", help="also upload the airspaces as exclusion circles")
    p.add_argument("--start", action="store_true", help="set AUTO, arm and start the mission")
    p.add_argument("--verify", action=argparse.BooleanOptionalAction, default=True,
                   help="download and compare item by item (default: on)")
    p.add_argument("--timeout", type=options.positive, default=10.0, metavar="S", help="wait this long for a HEARTBEAT")
    p.add_argument("--deadline", type=options.positive, default=300.0, metavar="S",
                   help="connect, upload, verify and start end within this, whatever the vehicle does "
                        "(default 300; --track comes after it)")
    p.add_argument("--lim-bank", type=options.bounded(0, 89), default=0.0, metavar="DEG",
                   help="the vehicle's NAVL1_LIM_BANK (0 = loiter radii scale with altitude)")
    p.add_argument("--home-amsl", type=options.finite, default=None, metavar="M",
                   help="home elevation above sea level, for the airspeed (EAS) and loiter radius scaling "
                        "when the vehicle reports neither its HOME_POSITION nor a measurable airspeed ratio "
                        "(default: sea level)")
    options.airframe(p)
    p.add_argument("--source-component", type=options.integer(1, 255), default=GCS_COMPONENT, metavar="ID",
                   help="our MAVLink component id (distinct ids let two ground stations share a vehicle)")
    p.add_argument("--track", type=options.bounded(0, 86400), default=0.0, metavar="S",
                   help="with --start: record the flight this long (or until the last item)")
    log = p.add_mutually_exclusive_group()
    log.add_argument("--log", type=Path, metavar="FILE",
                     help="session log to write (appended to if it exists; default: NAME-upload.mcap "
                          "in the current directory, NAME-upload-2.mcap etc. if taken)")
    log.add_argument("--no-log", action="store_true", help="write no session log")
    p.add_argument("--json", action="store_true", help="print the full result (mission items included) as JSON")
    wind_from.add_options(p)
    p.set_defaults(func=run)


def load_plan(path: str, args) -> Plan:
    """The plan document, or the scenario planned for the vehicle's limits (`--profile`, `--lim-bank`,
    `--home-amsl`, the airframe's `--turn-gain` and `--l1-period`; gcs.mavlink.profiles `upload_limits`)
    and in its wind with `args.wind_from`."""
    data = read_json(path)
    wind_asked = args.wind_from is not None
    if isinstance(data, dict) and "segments" in data:
        if wind_asked:
            raise UsageError(f"--wind-from plans a scenario in the vehicle's wind, but {path} is a plan "
                             "document (already planned): give the scenario")
        try:
            return Plan.model_validate(data)
        except ValidationError as err:
            raise ScenarioError(issues_from(err)) from None
    scn, notes = wind_from.apply(args, parse_scenario(data)) if wind_asked else (parse_scenario(data), [])
    plan, note = _for_vehicle(args, scn)
    return wind_from.noted(plan, notes + [note])


def _for_vehicle(args, scn) -> tuple[Plan, str]:
    """`scn` planned for the vehicle's limits, and the note saying which.

    A vehicle that scales loiter radii (ardupilot-plane with NAVL1_LIM_BANK 0) flies them
    x EAS2TAS^2, which the mission builder takes from the vehicle once connected (its
    HOME_POSITION and measured ratio): planned for another ratio, the radii are no longer
    stored loiters and the arcs fall back to waypoints. So after planning for --home-amsl
    (else sea level) and checking the mission builds (a plan it refuses is refused before
    any vehicle is contacted), gcs asks the vehicle on a short connection (as --wind-from
    reads its wind) and plans again if its ratio differs. A vehicle that does not answer
    keeps the first plan; the upload then reports the link.
    """
    from gcs.errors import LinkError
    from gcs.mavlink import airdata
    from gcs.mavlink.link import Vehicle
    from gcs.mavlink.mission import build_mission
    from gcs.mavlink.profiles import get_profile, upload_limits
    from gcs.planning.planner import plan_scenario
    profile, lim_bank, home = args.profile, args.lim_bank, args.home_amsl
    alt, airframe = scn.altitude_m(), options.airframe_options(args)
    turn = turn_limits(airframe, scn)
    limits = upload_limits(profile, alt, lim_bank_deg=lim_bank, home_amsl_m=home or 0.0, **turn)
    plan = plan_scenario(scn, limits=limits)
    if lim_bank > 0 or not get_profile(profile).scales_radius():
        return plan, f"{limits.note()} (loiter radii flown as commanded)"
    build_mission(plan, arc_mode=args.arc_mode, profile=profile, home_amsl_m=home, **airframe)
    seen = None
    try:
        with Vehicle.connect(args.connect, timeout_s=args.timeout, source_component=args.source_component) as v:
            seen = v.air_data(AIR_WINDOW_S, wind=_wind(scn))
    except LinkError as err:
        print(f"gcs upload: the vehicle did not answer before planning ({err.reason}); planned for home "
              f"at {home or 0.0:g} m AMSL", file=sys.stderr)
    air, at = airdata.resolve(alt, measured=seen.measured if seen else None,
                              home_position_amsl_m=seen.home_amsl_m if seen else None, home_amsl_m=home)
    theirs = upload_limits(profile, alt, home_amsl_m=at or 0.0, eas2tas=air.ratio, **turn)
    if not math.isclose(theirs.loiter_radius_scale, limits.loiter_radius_scale, rel_tol=1e-6):
        limits, plan = theirs, plan_scenario(scn, limits=theirs)
    return plan, f"{limits.note()} (EAS2TAS {air.ratio:.4f}: {air.detail})"


def _wind(scn) -> tuple[float, float] | None:
    """The scenario's wind as (m/s, compass degrees it blows from): the airspeed ratio is measured against it."""
    w = scn.wind
    if w is None:
        return None
    if isinstance(scn, GeoScenario):
        return w.speed_mps, w.from_deg
    return w.speed * scn.unit_m, (90.0 - math.degrees(w.from_theta)) % 360.0


class ProgressLine:
    """Upload progress on stderr: one line per stage ("verify mission   10/10").

    On a terminal the line counts up in place; anywhere else (a pipe, a log file) each
    stage is written once, as a whole line, when it ends, with the count it reached.
    """

    def __init__(self, stream=None):
        # sys.stderr looked up now, not when the module was imported (it may have been replaced since)
        self.stream = stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.last: tuple[str, int, int] | None = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if self.last == (stage, done, total):
            return
        if self.last and self.last[0] != stage:
            self._end()
        self.last = (stage, done, total)
        if self.tty:
            self.stream.write(f"\r{self._text()}")
            self.stream.flush()

    def _text(self) -> str:
        stage, done, total = self.last
        return f"{stage:<16} {done:>4}/{total}"

    def _end(self) -> None:
        self.stream.write("\n" if self.tty else self._text() + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.last:
            self._end()
            self.last = None


def default_log(input_path: str, directory: Path = Path(".")) -> Path:
    """NAME-upload.mcap after the input file, or the first free NAME-upload-N.mcap."""
    stem = Path(input_path).stem or "session"
    path, n = directory / f"{stem}-upload.mcap", 1
    while path.exists() or path.with_name(path.name + ".part").exists():
        n += 1
        path = directory / f"{stem}-upload-{n}.mcap"
    return path


def run(args) -> int:
    if args.track and not args.start:
        raise UsageError("--track records the flight after --start; add --start or drop --track")
    plan = load_plan(args.input, args)
    log = None if args.no_log else (args.log or default_log(args.input))
    note = ""
    if log is not None and args.log is None and log.name != f"{Path(args.input).stem}-upload.mcap":
        note = f" ({Path(args.input).stem}-upload.mcap exists)"
    opts = UploadOptions(connect=args.connect, arc_mode=args.arc_mode, fence=args.fence, start=args.start,
                         verify=args.verify, profile=args.profile, track_s=args.track, timeout_s=args.timeout,
                         deadline_s=args.deadline,
                         lim_bank_deg=args.lim_bank, home_amsl_m=args.home_amsl,
                         source_component=args.source_component, **options.airframe_options(args))
    progress = ProgressLine()
    try:
        done = record_upload(log, plan, opts, progress)
    except SessionDamagedError:
        print(f"session log: {log} (damaged: not changed)", file=sys.stderr)
        raise
    except BaseException:
        progress.close()
        if log is not None and log.exists():  # the failure is recorded there
            print(f"session log: {log}{note}", file=sys.stderr)
        raise
    progress.close()
    res = done.result
    if args.json:
        doc = {**done.to_dict(), "log": None if log is None else str(log)}
        sys.stdout.write(json.dumps(doc, indent=1) + "\n")
        return 0
    m = res.mission
    verified = {True: "yes", False: "NO", None: "not checked"}[res.verified]
    print(f"uploaded {len(m.items)} mission items"
          + (f" + {len(res.fence_items)} fence items" if res.fence_items else "")
          + f" to {args.connect} ({m.arc_mode}, {m.profile})")
    print(f"retries {res.retries}, time {res.duration_s:.2f} s, verified {verified}, "
          f"started {'yes' if res.started else 'no'}")
    print(f"intercept waypoint: item {m.intercept_seq}; arcs as waypoints instead of loiters: {m.fallbacks}")
    for line in plan.notes or []:
        print(f"  - plan: {line}")
    for line in res.report:
        print(f"  - {line}")
    if done.track is not None:
        t = done.track
        print(f"track: {t.positions} positions in {t.duration_s:.1f} s"
              + (f", item {t.until_seq} reached" if t.reached else "") + (f" ({t.error})" if t.error else ""))
    if log is not None:
        print(f"session log: {log}{note}")
    return 0
