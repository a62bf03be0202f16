"""The same gcs plans flown on ArduPlane SITL and on the mock, figures side by side.

    ARDUPLANE=../shared/ardupilot-sitl/arduplane python bench/flight_matrix.py \
        [--cases crossing,tail-chase,ex1a,...] [--arc loiter,waypoints] [--elev 0,1500] \
        [--wind 0,5@270,10@0] [--plans wind,still] [--jobs 2] [--speedup 50] [--mock-only]
        [--mock calibrated|default] [--ratio commanded|link] [--airframe on|off] [--paper-mps 20]
        [--trace DIR]

Each row: SITL takes off, settles on a straight leg, plans from its predicted start state
and flies the plan (tests/sitl/harness.py); the mock (sitl_mock.MockVehicle, in process)
then flies the very same plan from its start state, in the same wind. Paper cases are scaled as
tests/test_flight_acceptance.py scales them (x100 lengths, x5 speeds, 15 m margin) and
re-placed at the start state (flown at PAPER_SITL_MPS, 20 m/s, every speed scaled alike: same
paths; tests/sitl/cases.py says why);
the geographic cases (tests/sitl/cases.py GEO_CASES) likewise. Wind rows (`SPEED@FROM_DEG`,
SIM_WIND_SPD / SIM_WIND_DIR, flown 100 m above ground where SITL's wind is at full strength)
fly two plans: the wind-aware one (`wind`) and the same scenario planned as if in still air
(`still`). The mock is configured with SITL's own parameters: NAVL1_PERIOD 15 s and
WP_LOITER_RAD 80 m (plane.parm), its airframe's turn limit at ROLL_LIMIT_DEG 65, and
(`--mock calibrated`, the default) its roll response and turn deficit
(sitl_mock.SITL_CALIBRATION); `--mock default` flies the kinder default mock. `--ratio` picks
how SITL's airspeed is commanded (tests/sitl/harness.py FlightSetup.airspeed_ratio); with
"commanded" both vehicles fly NAVL1_LIM_BANK 80 (no radius scaling above ~11 m).
`--mock-only` flies the mock alone, from a start state on an eastbound leg (no SITL needed).
Wind rows and paper cases are planned for ArduPlane's limits (tests/sitl/harness.py plan_for):
circles on radii it stores as loiters, the enlarged turn radius in wind included. `--airframe on`
(the default) tells gcs SITL's airframe (harness.SITL_TURN: its turn gain 0.73, NAVL1_PERIOD,
ROLL_LIMIT_DEG) for both vehicles' missions and plans: loiters commanded tighter so they fly the
planned circles, turns it cannot fly refused (docs/mavlink.md "Turn deficit"); `off` builds them as
before. `--trace DIR` writes each SITL track with VFR_HUD airspeed, throttle and ATTITUDE roll.
"""
from __future__ import annotations

import argparse
import csv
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

from sitl.cases import CASES, CRUISE_MPS, GEO_CASES, PAPER_SITL_MPS, paper_at  # noqa: E402
from sitl.harness import LIM_BANK_DEG, FlightSetup, fly, plan_for  # noqa: E402
from sitl.mock import MOCK_START, fly_mock  # noqa: E402
from sitl.process import Sitl, binary_from_env, check_binary, free_instance  # noqa: E402
from test_flight_acceptance import PAPER_CASES  # noqa: E402

FIGURES = ("at_planned_m", "closest_m", "time_error_s", "xtrack_max_m", "clearance_m")
HEAD = ("at planned time m", "closest m", "time error s", "max cross-track m", "min clearance m")


def scenario_for(case: str, paper_mps: float = PAPER_SITL_MPS):
    if case in CASES or case in GEO_CASES:
        return {**CASES, **GEO_CASES}[case], CRUISE_MPS
    return paper_at(case, paper_mps)


def write_trace(path: Path, flight) -> None:
    """SITL's recorded track (10 Hz) with VFR_HUD airspeed and throttle and ATTITUDE roll, as CSV,
    and the plan beside it: what the airframe did in each turn."""
    keys = ("time_boot_ms", "lat", "lon", "alt_m", "vn", "ve", "airspeed", "throttle", "roll_deg")
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys)
        w.writerows([q.get(k) for k in keys] for q in flight.track)
    path.with_suffix(".plan.json").write_text(flight.plan.model_dump_json())
    path.with_suffix(".start.txt").write_text(f"{flight.report.start_delay_s} {flight.start}\n")


def run_row(binary: Path | None, row: tuple, speedup: float, scratch: Path, mock: str, ratio: str,
            trace: Path | None = None, airframe: bool = True, paper_mps: float = PAPER_SITL_MPS) -> dict:
    case, arc, elev, (wind, wind_from), model = row
    build, speed = scenario_for(case, paper_mps)
    # Paper cases, like the wind rows, are planned for the vehicle's limits (their airspace arcs on
    # radii it stores as loiters); the harness cases as they always were.
    paper = case not in CASES and case not in GEO_CASES
    setup = FlightSetup(speed_mps=speed, arc_mode=arc, wind_mps=wind, wind_from_deg=wind_from,
                        plan_wind=model == "wind", airspeed_ratio=ratio, vehicle_limits=wind > 0 or paper,
                        airframe=airframe)
    out = {"row": row}
    name = f"{case}/{arc}/{elev:g} m/wind {wind:g}@{wind_from:g}/{model}"
    work = Path(tempfile.mkdtemp(prefix=f"{case}-", dir=scratch))
    t = time.monotonic()
    try:
        if binary is None:
            scenario = build(MOCK_START)
            if setup.plan_wind and wind > 0:
                scenario["wind"] = {"speed_mps": wind, "from_deg": wind_from}
            plan = plan_for(scenario, elev, LIM_BANK_DEG if ratio == "commanded" else 0.0, setup.vehicle_limits,
                            airframe=airframe)
        else:
            with Sitl(binary, work, instance=free_instance(), home=(47.0, 8.0, elev, 90.0),
                      speedup=speedup) as sitl:
                flight = fly(sitl, build, setup)
            if trace is not None:
                trace.mkdir(parents=True, exist_ok=True)
                write_trace(trace / f"{case}-{arc}-{elev:g}-{wind:g}at{wind_from:g}-{model}.csv", flight)
            out["sitl"], plan = flight.report, flight.plan
            est = "" if flight.wind_estimate is None else \
                f", its WIND {flight.wind_estimate[1]:.1f} m/s from {flight.wind_estimate[0]:.0f}"
            print(f"{name}: SITL {flight.report.line()}, start {flight.report.start_delay_s:+.2f} s{est}",
                  file=sys.stderr)
        out["mock"] = fly_mock(plan, arc, elev, (wind, wind_from), calibrated=mock == "calibrated",
                               lim_bank_deg=LIM_BANK_DEG if ratio == "commanded" else 0.0, airframe=airframe)
        print(f"{name}: mock {out['mock'].line()}", file=sys.stderr)
    except Exception as err:  # a row that fails is reported, the matrix goes on
        out["error"] = f"{type(err).__name__}: {err}"[:700]
    out["wall_s"] = time.monotonic() - t
    shutil.rmtree(work, ignore_errors=True)
    return out


AGREE = ("at_planned_m", "closest_m", "xtrack_max_m")  # issue 18's figures for "errors of the same size"


def agree(sitl, mock) -> str:
    """Whether each AGREE figure of the mock is within +-50 % or +-5 m of SITL's ("3/3")."""
    ok = sum(abs(getattr(mock, f) - getattr(sitl, f)) <= max(5.0, 0.5 * abs(getattr(sitl, f))) for f in AGREE)
    return f"{ok}/{len(AGREE)}"


def cell(report, name: str) -> str:
    v = getattr(report, name)
    return "n/a" if v is None or not math.isfinite(v) else (f"{v:+.2f}" if name == "time_error_s" else f"{v:.1f}")


def table(results: list[dict]) -> str:
    head = (["case", "arcs", "home m", "wind", "plan"] + [f"SITL {h}" for h in HEAD] + [f"mock {h}" for h in HEAD]
            + ["mock within ±50 % / ±5 m"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in results:
        case, arc, elev, (wind, wfrom), model = r["row"]
        left = [case, arc, f"{elev:g}", "calm" if wind == 0 else f"{wind:g} m/s from {wfrom:g}°",
                "-" if wind == 0 else {"wind": "wind-aware", "still": "as if still air"}[model]]
        if "error" in r:
            lines.append("| " + " | ".join(left + [r["error"]] + [""] * (2 * len(HEAD))) + " |")
            continue
        sitl = [cell(r["sitl"], f) for f in FIGURES] if "sitl" in r else ["(not flown)"] + [""] * 4
        same = agree(r["sitl"], r["mock"]) if "sitl" in r else ""
        lines.append("| " + " | ".join(left + sitl + [cell(r["mock"], f) for f in FIGURES] + [same]) + " |")
    return "\n".join(lines)


def parse_wind(text: str) -> tuple[float, float]:
    speed, _, frm = text.partition("@")
    return float(speed), float(frm or 0.0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default=",".join(list(CASES) + list(GEO_CASES) + list(PAPER_CASES)))
    ap.add_argument("--arc", default="loiter,waypoints")
    ap.add_argument("--elev", default="0,1500", help="home elevations above sea level, m")
    eight = ",".join(f"{w}@{d}" for w in (5, 10) for d in range(0, 360, 45))
    ap.add_argument("--wind", default="0," + eight, help="SPEED[@FROM_DEG],... m/s, compass (default: calm, "
                    "5 and 10 m/s from 8 directions)")
    ap.add_argument("--plans", default="wind,still", help="wind rows: the wind-aware plan, the still-air one, or both")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--speedup", type=float, default=50.0)
    ap.add_argument("--mock-only", action="store_true", help="fly the mock alone (no SITL)")
    ap.add_argument("--mock", choices=("calibrated", "default"), default="calibrated")
    ap.add_argument("--ratio", choices=("commanded", "link"), default="commanded")
    ap.add_argument("--airframe", choices=("on", "off"), default="on", help="tell gcs the SITL airframe's turn "
                    "(tests/sitl/harness.py SITL_TURN: loiters commanded tighter, turns past its roll limit refused)")
    ap.add_argument("--paper-mps", type=float, default=PAPER_SITL_MPS, help="the scaled paper cases' "
                    "pursuer speed on both vehicles (every speed scaled alike)")
    ap.add_argument("--trace", type=Path, default=None, help="write each SITL track (airspeed, throttle, roll) "
                    "as CSV into this directory")
    args = ap.parse_args()
    binary = None if args.mock_only else binary_from_env()
    if binary is None and not args.mock_only:
        print("ARDUPLANE not set: point it at the ArduPlane SITL binary (or use --mock-only)", file=sys.stderr)
        return 2
    if binary is not None:
        check_binary(binary)
    rows = list(itertools.product(args.cases.split(","), args.arc.split(","),
                                  [float(e) for e in args.elev.split(",")],
                                  [parse_wind(w) for w in args.wind.split(",")], args.plans.split(",")))
    # Wind and elevation are varied one at a time: calm rows at every elevation, windy at 0;
    # a calm row is flown once (both plans are the same).
    rows = [r for r in rows if (r[2] == 0.0 or r[3][0] == 0.0) and (r[3][0] > 0 or r[4] == rows[0][4])]
    scratch = Path(tempfile.mkdtemp(prefix="flight-matrix-"))
    t = time.monotonic()
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(pool.map(lambda r: run_row(binary, r, args.speedup, scratch, args.mock, args.ratio,
                                                          args.trace, args.airframe == "on", args.paper_mps), rows))
    shutil.rmtree(scratch, ignore_errors=True)
    print(table(results))
    print(f"\n{len(rows)} rows in {time.monotonic() - t:.0f} s wall")
    return 1 if any("error" in r for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
