"""The same gcs plans flown on ArduPlane SITL and on the mock, figures side by side.

    ARDUPLANE=../shared/ardupilot-sitl/arduplane python bench/flight_matrix.py \
        [--cases crossing,tail-chase,ex1a,...] [--arc loiter,waypoints] [--elev 0,1500] \
        [--wind 0,5@270,10@0] [--jobs 2] [--speedup 50] [--mock calibrated|default] [--ratio commanded|link]

Each row: SITL takes off, settles on a straight leg, plans from its predicted start state
and flies the plan (tests/sitl/harness.py); the mock (sitl_mock.MockVehicle, in process)
then flies the very same plan from its start state. Paper cases are scaled as
tests/test_flight_acceptance.py scales them (x100 lengths, x5 speeds, 15 m margin) and
re-placed at the start state (those faster than SITL_MAX_LEVEL_MPS flown slower, same paths). Wind rows (`SPEED@FROM_DEG`) fly the still-air plan (gcs has no
wind model yet); the mock has no wind, so it flies those rows in still air. The mock is
configured with SITL's own parameters: NAVL1_PERIOD 15 s and WP_LOITER_RAD 80 m (plane.parm),
its airframe's turn limit at ROLL_LIMIT_DEG 65, and (`--mock calibrated`, the default) its roll
response and turn deficit (sitl_mock.SITL_CALIBRATION); `--mock default` flies the kinder
default mock. `--ratio` picks how SITL's airspeed is commanded (tests/sitl/harness.py
FlightSetup.airspeed_ratio); with "commanded" both vehicles fly NAVL1_LIM_BANK 80 (no radius scaling above ~11 m).
"""
from __future__ import annotations

import argparse
import itertools
import math
import shutil
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from gcs.commands.demo import mission_start_ms  # noqa: E402
from gcs.mavlink.session import VehicleSession  # noqa: E402
from sitl.cases import CASES, CRUISE_MPS, local_at  # noqa: E402
from sitl.harness import LIM_BANK_DEG, FlightSetup, fly  # noqa: E402
from sitl.process import Sitl, binary_from_env, check_binary, free_instance  # noqa: E402
from sitl.score import score  # noqa: E402
from sitl_mock import SITL_CALIBRATION, MockVehicle  # noqa: E402
from test_flight_acceptance import PAPER_CASES, scaled_paper_case  # noqa: E402

SITL_L1_PERIOD_S, SITL_ROLL_LIMIT_DEG = 15.0, 65.0  # plane.parm
# The SITL airframe cannot hold 35 m/s level (29.8 m/s at full throttle, sinking): the ex2 cases
# (7 units x 5) are flown at 28 m/s instead, every speed scaled alike.
SITL_MAX_LEVEL_MPS = 28.0
MOCK_SPEEDUP = 100.0
FIGURES = ("at_planned_m", "closest_m", "time_error_s", "xtrack_max_m", "clearance_m")
HEAD = ("at planned time m", "closest m", "time error s", "max cross-track m", "min clearance m")


def scenario_for(case: str):
    if case in CASES:
        return CASES[case], CRUISE_MPS
    local = scaled_paper_case(case)
    if local["pursuer"]["speed"] > SITL_MAX_LEVEL_MPS:
        # Same geometry, slower clock: every speed scaled alike keeps the paths.
        k = SITL_MAX_LEVEL_MPS / local["pursuer"]["speed"]
        for body in (local["pursuer"], local["target"]):
            body["speed"] *= k
    return local_at(local), local["pursuer"]["speed"]


def fly_mock(plan, arc_mode: str, home_amsl_m: float, *, calibrated: bool = True, lim_bank_deg: float = 0.0):
    p = plan.pursuer
    turn = p.speed_mps ** 2 / (9.80665 * math.tan(math.radians(SITL_ROLL_LIMIT_DEG)))
    like_sitl = SITL_CALIBRATION if calibrated else {"l1_period_s": SITL_L1_PERIOD_S, "loiter_radius_m": 80.0}
    with MockVehicle("udpin:127.0.0.1:0", home=(p.lat, p.lon, home_amsl_m), heading_deg=p.heading_deg,
                     start_alt_m=p.alt_m, airspeed_mps=p.speed_mps, turn_radius_m=turn, lim_bank_deg=lim_bank_deg,
                     speedup=MOCK_SPEEDUP, position_rate_hz=10.0, max_wall_rate_hz=1000.0, **like_sitl) as v:
        url = f"udpout:127.0.0.1:{v.port}"
        # One connection: upload, verify, start and track, as gcs's own commands do.
        with VehicleSession.for_plan(plan, arc_mode=arc_mode, home_amsl_m=home_amsl_m,
                                     lim_bank_deg=lim_bank_deg) as session:
            mission = session.connect(url, timeout_s=5).run(verify=True, start=True).mission
            exit_end = mission.items[-2].seq
            flight_s = plan.intercept.time_s + plan.exit.length / p.speed_mps
            loiter_s = 2 * math.pi * abs(mission.items[-1].param3) / p.speed_mps
            track = session.track(until_seq=exit_end, timeout_s=3.0 * flight_s / MOCK_SPEEDUP + 10.0)
            track += session.track(until_seq=10 ** 6, timeout_s=loiter_s / MOCK_SPEEDUP + 0.5)
            reached = session.reached
    track = [dict(q, vn=q["vx_mps"], ve=q["vy_mps"]) for q in track]
    return score(plan, track, mission_start_ms(plan, track), exit_flown=exit_end in reached)


def run_row(binary: Path, row: tuple, speedup: float, scratch: Path, mock: str, ratio: str) -> dict:
    case, arc, elev, (wind, wind_from) = row
    build, speed = scenario_for(case)
    setup = FlightSetup(speed_mps=speed, arc_mode=arc, wind_mps=wind, wind_from_deg=wind_from, airspeed_ratio=ratio)
    out = {"row": row}
    work = Path(tempfile.mkdtemp(prefix=f"{case}-", dir=scratch))
    t = time.monotonic()
    try:
        with Sitl(binary, work, instance=free_instance(), home=(47.0, 8.0, elev, 90.0), speedup=speedup) as sitl:
            flight = fly(sitl, build, setup)
        out["sitl"] = flight.report
        print(f"{case}/{arc}/{elev:g} m/wind {wind:g}@{wind_from:g}: SITL {flight.report.line()}, "
              f"start {flight.report.start_delay_s:+.2f} s", file=sys.stderr)
        out["mock"] = fly_mock(flight.plan, arc, elev, calibrated=mock == "calibrated",
                               lim_bank_deg=LIM_BANK_DEG if ratio == "commanded" else 0.0)
        print(f"{case}/{arc}/{elev:g} m: mock {out['mock'].line()}", file=sys.stderr)
    except Exception as err:  # a row that fails is reported, the matrix goes on
        out["error"] = f"{type(err).__name__}: {err}"[:700]
    out["wall_s"] = time.monotonic() - t
    shutil.rmtree(work, ignore_errors=True)
    return out


def cell(report, name: str) -> str:
    v = getattr(report, name)
    return "n/a" if v is None or not math.isfinite(v) else (f"{v:+.2f}" if name == "time_error_s" else f"{v:.1f}")


def table(results: list[dict]) -> str:
    head = ["case", "arcs", "home m", "wind"] + [f"SITL {h}" for h in HEAD] + [f"mock {h}" for h in HEAD]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in results:
        case, arc, elev, (wind, wfrom) = r["row"]
        left = [case, arc, f"{elev:g}", "calm" if wind == 0 else f"{wind:g} m/s from {wfrom:g}°"]
        if "error" in r:
            lines.append("| " + " | ".join(left + [r["error"]] + [""] * (2 * len(HEAD) - 1)) + " |")
            continue
        mock = [cell(r["mock"], f) for f in FIGURES] if wind == 0 else ["(no wind model)"] + [""] * 4
        lines.append("| " + " | ".join(left + [cell(r["sitl"], f) for f in FIGURES] + mock) + " |")
    return "\n".join(lines)


def parse_wind(text: str) -> tuple[float, float]:
    speed, _, frm = text.partition("@")
    return float(speed), float(frm or 0.0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default=",".join(list(CASES) + list(PAPER_CASES)))
    ap.add_argument("--arc", default="loiter,waypoints")
    ap.add_argument("--elev", default="0,1500", help="home elevations above sea level, m")
    ap.add_argument("--wind", default="0,5@270,10@0,10@135", help="SPEED[@FROM_DEG],... m/s, compass")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--speedup", type=float, default=50.0)
    ap.add_argument("--mock", choices=("calibrated", "default"), default="calibrated")
    ap.add_argument("--ratio", choices=("commanded", "link"), default="commanded")
    args = ap.parse_args()
    binary = binary_from_env()
    if binary is None:
        print("ARDUPLANE not set: point it at the ArduPlane SITL binary", file=sys.stderr)
        return 2
    check_binary(binary)
    rows = list(itertools.product(args.cases.split(","), args.arc.split(","),
                                  [float(e) for e in args.elev.split(",")],
                                  [parse_wind(w) for w in args.wind.split(",")]))
    # Wind and elevation are varied one at a time: calm rows at every elevation, windy at 0.
    rows = [r for r in rows if r[2] == 0.0 or r[3][0] == 0.0]
    scratch = Path(tempfile.mkdtemp(prefix="flight-matrix-"))
    t = time.monotonic()
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(pool.map(lambda r: run_row(binary, r, args.speedup, scratch, args.mock, args.ratio), rows))
    shutil.rmtree(scratch, ignore_errors=True)
    print(table(results))
    print(f"\n{len(rows)} rows in {time.monotonic() - t:.0f} s wall")
    return 1 if any("error" in r for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
