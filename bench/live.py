"""Live interception on the mock (sped up): re-plans, observation-to-active latency and the miss.

    python bench/live.py [--speedup K] [--case turn|speed|both|straight ...] [--sitl [--wind SPEED,FROM_DEG]]

Each case flies the loop against the mock's scripted ADS-B target (1 Hz, 10 m noise,
1 s latency) and prints the re-plans with their reasons, the latency from the observation
that caused each plan to the mission being active (vehicle seconds, and wall seconds),
the closest approach to the true target and any fence breach; then the same case planned
once without the loop (the first plan only) for comparison. With --sitl (ARDUPLANE set) the
same cases fly on ArduPlane SITL at sea level instead (tests/sitl/live.py; R_min 150 m,
default speed-up 5), with the loop and planned once.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from live_cases import CASES, fly  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--speedup", type=float, default=None, help="default 4 on the mock, 5 on SITL")
    p.add_argument("--case", action="append", choices=sorted(CASES), default=None)
    p.add_argument("--sitl", action="store_true", help="fly on ArduPlane SITL (the ARDUPLANE binary)")
    p.add_argument("--wind", type=lambda t: tuple(float(v) for v in t.split(",")), default=(0.0, 0.0),
                   metavar="SPEED,FROM_DEG", help="SITL's wind (SIM_WIND_SPD, SIM_WIND_DIR)")
    args = p.parse_args()
    if args.sitl:
        return sitl(args.case or ["turn", "speed", "both"], args.speedup or 5.0, args.wind)
    args.speedup = args.speedup or 4.0
    for name in args.case or ["turn", "speed", "both"]:
        for loop in (True, False):
            t0 = time.monotonic()
            r = fly(CASES[name], speedup=args.speedup, replan=loop)
            wall = time.monotonic() - t0
            label = "loop" if loop else "once"
            print(f"{name:8s} {label}: outcome {r.outcome}, closest approach {r.closest_m:.1f} m at "
                  f"t={r.closest_t:.1f} s, fence breaches {r.breaches}, re-plans {r.replans}, "
                  f"observations {r.observations}, {wall:.1f} s wall")
            for u in r.uploads:
                print(f"    plan {u['index']} at t={u['t']:.1f} s: {u['reason']}; latency {u['latency_s']:.2f} s "
                      f"vehicle time ({u['latency_s'] / args.speedup:.2f} s wall), assumed "
                      f"{u['assumed_latency_s']:.2f} s")
    return 0


def sitl(cases: list[str], speedup: float, wind: tuple[float, float]) -> int:
    import tempfile

    from sitl.harness import FlightSetup
    from sitl.live import LIVE_CASES, fly_live
    from sitl.process import Sitl, binary_from_env, check_binary, free_instance

    binary = binary_from_env()
    if binary is None:
        print("ARDUPLANE is not set (the ArduPlane SITL binary)", file=sys.stderr)
        return 2
    check_binary(binary)
    for name in cases:
        for loop in (True, False):
            t0 = time.monotonic()
            with tempfile.TemporaryDirectory() as work, \
                    Sitl(binary, Path(work), instance=free_instance(), home=(47.0, 8.0, 0.0, 90.0),
                         speedup=speedup) as s:
                f = fly_live(s, LIVE_CASES[name], replan=loop,
                             setup=FlightSetup(wind_mps=wind[0], wind_from_deg=wind[1]))
            print(f"SITL {name:8s} {'loop' if loop else 'once'}: {f.line()}, closest at t={f.closest_t:.1f} s, "
                  f"{time.monotonic() - t0:.0f} s wall (speed-up {speedup:g})"
                  + (f", SITL wind {wind[0]:g} m/s from {wind[1]:g}°" if wind[0] else ""))
            for u in f.uploads:
                print(f"    plan {u.index} at t={u.t:.1f} s: {u.reason}; latency {u.latency_s:.2f} s vehicle time "
                      f"({u.latency_s / speedup:.2f} s wall), plan {u.plan_s:.2f} upload {u.upload_s:.2f} "
                      f"activate {u.activate_s:.2f}, intercept at t={u.intercept_t:.1f} s"
                      + (f", planned in wind {f.winds[u.index][0]:.1f} m/s from {f.winds[u.index][1]:.0f}°"
                         if u.index < len(f.winds) and f.winds[u.index] else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
